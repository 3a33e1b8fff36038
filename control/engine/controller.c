/* One follower's control at one tick: obstacle switching's decision among every obstacle, then
 * the follower's kernel (its law, switched to the obstacle law near an obstacle, the safety
 * guards, saturation and the acceleration limits). The rollout engine's driver calls this for
 * every follower; `formation codegen` exports this same text as the embeddable controller, so
 * what runs on the robot is what was simulated. It follows the generated kernels and the
 * dispatch table in one translation unit, and uses only casadi_real (double or float). */
#include <string.h>

static const casadi_real formation_no_obstacle[FORMATION_OBSTACLE] = {0};
static const casadi_real formation_no_time = 0;
#define FORMATION_FAR 1e30 /* m: the measure of an obstacle no longer measured */

static int formation_kernel_call(formation_scratch* wk, int (*f)(const casadi_real**,
    casadi_real**, casadi_int*, casadi_real*, int)) {
  return f(wk->arg, wk->res, wk->iw, wk->w, 0);
}

/* Obstacle switching's decision among every obstacle, into `decisions`. */
static int formation_switch_decision(formation_scratch* wk, const formation_spec* f,
    const formation_view* in, const casadi_real* h, casadi_real* decisions) {
  /* The held obstacle's measure; where it is no longer measured, far: the law lets it go. */
  casadi_real best = f->shared[FORMATION_SHARED_ENTER], nearest = 0, current = FORMATION_FAR, m;
  casadi_real decided[FORMATION_DECISIONS];
  long long o;
  for (o = 0; o < in->count; ++o) {
    wk->arg[0] = in->pose; wk->arg[1] = in->leader[0]; wk->arg[2] = in->desired;
    wk->arg[3] = f->gains; wk->arg[4] = in->obstacles + FORMATION_OBSTACLE * o;
    wk->arg[5] = f->shared;
    wk->res[0] = &m;
    if (formation_kernel_call(wk, formation_kernel_measure)) return 1;
    if (decisions[FORMATION_DECISION_MODE] == (casadi_real)(o + 1)) current = m;
    if (m < best) { best = m; nearest = (casadi_real)(o + 1); }
  }
  wk->arg[0] = decisions; wk->arg[1] = &current; wk->arg[2] = &nearest; wk->arg[3] = in->pose;
  wk->arg[4] = in->leader[0]; wk->arg[5] = in->desired; wk->arg[6] = f->gains;
  wk->arg[7] = f->shared; wk->arg[8] = h;
  wk->res[0] = decided;
  if (formation_kernel_call(wk, formation_kernel_decide)) return 1;
  memcpy(decisions, decided, sizeof(decided));
  return 0;
}

/* The follower's command [v, w] into `command`; when `decide`, its decisions made over a tick
 * of `h` seconds (into `decisions`) and the report. */
static int formation_follower_control(formation_scratch* wk, const formation_spec* f,
    const formation_view* in, casadi_real* decisions, int decide, casadi_real h,
    casadi_real* command, const formation_report* report) {
  casadi_real decided[FORMATION_DECISIONS], which;
  const casadi_real* obstacle = f->own_obstacle;
  if (f->switching) {
    if (decide && formation_switch_decision(wk, f, in, &h, decisions)) return 1;
    obstacle = formation_no_obstacle;
    which = decisions[FORMATION_DECISION_MODE];
    /* Compared as a double first: the conversion is defined only in range. */
    if (which > 0 && which <= (casadi_real)in->count)
      obstacle = in->obstacles + FORMATION_OBSTACLE * ((long long)which - 1);
  }
  if (report->used) *report->used = obstacle;
  wk->arg[0] = in->pose; wk->arg[1] = in->leader[0]; wk->arg[2] = in->velocity[0];
  wk->arg[3] = in->leader[1]; wk->arg[4] = in->velocity[1]; wk->arg[5] = in->desired;
  wk->arg[6] = f->gains; wk->arg[7] = obstacle; wk->arg[8] = f->shared;
  wk->arg[9] = decisions; wk->arg[10] = &h; wk->arg[11] = &formation_no_time;
  wk->res[0] = command;
  wk->res[1] = decide ? report->sin_gap : NULL;
  wk->res[2] = decide ? decided : NULL;
  wk->res[3] = decide ? report->mode : NULL;
  wk->res[4] = decide ? report->obstacle : NULL;
  if (formation_kernel_by_id(2 * f->kernel + (decide ? 1 : 0), wk->arg, wk->res, wk->iw, wk->w))
    return 1;
  if (decide) memcpy(decisions, decided, sizeof(decided));
  return 0;
}
