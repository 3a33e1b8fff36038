/* One follower's control at one tick: obstacle switching's decision among every obstacle, then
 * the follower's kernel (its law, switched to the obstacle law near an obstacle, the safety
 * guards, saturation and the acceleration limits). The rollout engine's driver calls this for
 * every follower; `formation codegen` exports this same text as the embeddable controller, so
 * what runs on the robot is what was simulated. It follows the generated kernels and the
 * dispatch table in one translation unit, and uses only casadi_real (double or float). */
#include <string.h>

static const casadi_real formation_no_time = 0;

static int formation_kernel_call(formation_scratch* wk, int (*f)(const casadi_real**,
    casadi_real**, casadi_int*, casadi_real*, int)) {
  return f(wk->arg, wk->res, wk->iw, wk->w, 0);
}

/* Switching: only where a configuration built switches, since only then does a follower's
 * memory hold its slots (FORMATION_DECISIONS may be fewer). */
#if FORMATION_SWITCHING
static const casadi_real formation_no_obstacle[FORMATION_OBSTACLE] = {0};
static const casadi_real formation_no_frame[FORMATION_FRAME] = {0}; /* none set */
#define FORMATION_FAR 1e30 /* m: the measure of an obstacle no longer measured */

/* Obstacle switching's decision among every obstacle, into `decisions` (its first
 * FORMATION_SWITCH_MEMORY slots; it reads a trail follower's frame). */
static int formation_switch_decision(formation_scratch* wk, const formation_spec* f,
    const formation_view* in, const casadi_real* h, casadi_real* decisions) {
  /* The held obstacle's measure; where it is no longer measured, far: the law lets it go. */
  casadi_real best = f->shared[FORMATION_SHARED_ENTER], nearest = 0, current = FORMATION_FAR, m;
  casadi_real decided[FORMATION_SWITCH_MEMORY];
  long long o;
  for (o = 0; o < in->count; ++o) {
    wk->arg[FORMATION_MEASURE_IN_POSE] = in->pose;
    wk->arg[FORMATION_MEASURE_IN_LEADER] = in->leader[0];
    wk->arg[FORMATION_MEASURE_IN_DESIRED] = in->desired;
    wk->arg[FORMATION_MEASURE_IN_D] = f->gains;
    wk->arg[FORMATION_MEASURE_IN_OBSTACLE] = in->obstacles + FORMATION_OBSTACLE * o;
    wk->arg[FORMATION_MEASURE_IN_SHARED] = f->shared;
    wk->res[FORMATION_MEASURE_OUT_MEASURE] = &m;
    if (formation_kernel_call(wk, formation_kernel_measure)) return 1;
    if (decisions[FORMATION_DECISION_MODE] == (casadi_real)(o + 1)) current = m;
    if (m < best) { best = m; nearest = (casadi_real)(o + 1); }
  }
  wk->arg[FORMATION_DECIDE_IN_DECISIONS] = decisions;
  wk->arg[FORMATION_DECIDE_IN_CURRENT] = &current;
  wk->arg[FORMATION_DECIDE_IN_NEAREST] = &nearest;
  wk->arg[FORMATION_DECIDE_IN_POSE] = in->pose;
  wk->arg[FORMATION_DECIDE_IN_LEADER] = in->leader[0];
  wk->arg[FORMATION_DECIDE_IN_DESIRED] = in->desired;
  wk->arg[FORMATION_DECIDE_IN_D] = f->gains;
  wk->arg[FORMATION_DECIDE_IN_SHARED] = f->shared;
  wk->arg[FORMATION_DECIDE_IN_H] = h;
  wk->arg[FORMATION_DECIDE_IN_FRAME] = formation_no_frame;
  if (formation_config_memory[f->kernel] > FORMATION_DECISION_FRAME)
    wk->arg[FORMATION_DECIDE_IN_FRAME] = decisions + FORMATION_DECISION_FRAME;
  wk->res[FORMATION_DECIDE_OUT_DECIDED] = decided;
  if (formation_kernel_call(wk, formation_kernel_decide)) return 1;
  memcpy(decisions, decided, sizeof(decided));
  return 0;
}

/* A switching follower's obstacle (into `obstacle`: the one its mode names, or none), its
 * decision made first when `decide`. */
static int formation_switched(formation_scratch* wk, const formation_spec* f,
    const formation_view* in, casadi_real* decisions, int decide, const casadi_real* h,
    const casadi_real** obstacle) {
  casadi_real which;
  if (decide && formation_switch_decision(wk, f, in, h, decisions)) return 1;
  *obstacle = formation_no_obstacle;
  which = decisions[FORMATION_DECISION_MODE];
  /* Compared as a double first: the conversion is defined only in range. */
  if (which > 0 && which <= (casadi_real)in->count)
    *obstacle = in->obstacles + FORMATION_OBSTACLE * ((long long)which - 1);
  return 0;
}
#endif

/* The filter's fast path where no obstacle row is used, by the neighbour rows it keeps. */
static int (*const formation_clear_screens[FORMATION_NEIGHBOURS])(const casadi_real**,
    casadi_real**, casadi_int*, casadi_real*, int) = {
  formation_kernel_screen_clear_1, formation_kernel_screen_clear_2,
  formation_kernel_screen_clear_3, formation_kernel_screen_clear_4};

/* Whether (q, i) comes after (q0, i0): the order in which the filter senses the nearest. */
static int formation_after(casadi_real q, long long i, casadi_real q0, long long i0) {
  return q > q0 || (q == q0 && i > i0);
}

/* Whether both of a command's components are at most FORMATION_MODERATE in size (not a
 * number: no): a command the clear screens test as the screen does. */
#define FORMATION_MODERATE (sizeof(casadi_real) < sizeof(double) ? 1e30 : 1e290)
static int formation_moderate(const casadi_real* u) {
  return fabs((double)u[0]) <= FORMATION_MODERATE && fabs((double)u[1]) <= FORMATION_MODERATE;
}

/* The safety filter of a robot's `nominal` command, into `command` (it may be `nominal`)
 * and its status (FORMATION_FILTER_STATUS_*): the nearest FORMATION_NEIGHBOURS other robots
 * within range (by their centres' squared distance; the lower index first on a tie) and the
 * FORMATION_SENSED nearest obstacles within range (by the castor's clearance); `last` the
 * command applied `span` seconds ago. */
static int formation_filter_command(formation_scratch* wk, const casadi_real* shared,
    const formation_surroundings* s, const casadi_real* nominal, const casadi_real* last,
    casadi_real span, casadi_real* command, casadi_real* status) {
  casadi_real rows[FORMATION_NEIGHBOURS * FORMATION_NEIGHBOUR] = {0};
  casadi_real now[FORMATION_SENSED * FORMATION_OBSTACLE] = {0};
  casadi_real then[FORMATION_SENSED * FORMATION_OBSTACLE] = {0};
  casadi_real used[FORMATION_SENSED] = {0}, wanted[2], gap, best, picked = -1, safe;
  casadi_real own[2], trig[2 * FORMATION_NEIGHBOURS]; /* headings' cos, sin; a padding row's 0 */
  casadi_real range = s->params[FORMATION_FILTER_RANGE], reach = range * range, dx, dy, q;
  const casadi_real* me = s->pose;
  const casadi_real* row;
  long long slot, i, found, last_i = -1, k, neighbours;
  int (*screen)(const casadi_real**, casadi_real**, casadi_int*, casadi_real*, int);
  own[0] = s->pose_trig ? s->pose_trig[0] : cos(me[2]);
  own[1] = s->pose_trig ? s->pose_trig[1] : sin(me[2]);
  for (slot = 0; slot < FORMATION_NEIGHBOURS; ++slot) { trig[2 * slot] = 1; trig[2 * slot + 1] = 0; }
  /* Each slot takes another robot: past other_count slots none is left to look for. */
  for (slot = 0; slot < FORMATION_NEIGHBOURS && slot < s->other_count; ++slot) {
    found = -1; best = 0;
    for (i = 0; i < s->other_count; ++i) {
      row = s->others + FORMATION_OTHER * i;
      dx = row[0] - me[0]; dy = row[1] - me[1];
      q = dx * dx + dy * dy;
      if (!(q <= reach) || (last_i >= 0 && !formation_after(q, i, picked, last_i))) continue;
      if (found < 0 || q < best) { found = i; best = q; }
    }
    if (found < 0) break;
    for (k = 0; k < FORMATION_OTHER; ++k)
      rows[FORMATION_NEIGHBOUR * slot + k] = s->others[FORMATION_OTHER * found + k];
    rows[FORMATION_NEIGHBOUR * slot + FORMATION_NEIGHBOUR_USED] = 1;
    row = s->others + FORMATION_OTHER * found;
    trig[2 * slot] = s->other_trig ? s->other_trig[2 * found] : cos(row[2]);
    trig[2 * slot + 1] = s->other_trig ? s->other_trig[2 * found + 1] : sin(row[2]);
    picked = best; last_i = found;
  }
  neighbours = slot;
  picked = -1; last_i = -1;
  for (slot = 0; slot < FORMATION_SENSED && slot < s->count; ++slot) {
    found = -1; best = 0;
    for (i = 0; i < s->count; ++i) {
      wk->arg[FORMATION_CLEARANCE_IN_POSE] = me;
      wk->arg[FORMATION_CLEARANCE_IN_OBSTACLE] = s->obstacles + FORMATION_OBSTACLE * i;
      wk->arg[FORMATION_CLEARANCE_IN_PARAMS] = s->params;
      wk->res[FORMATION_CLEARANCE_OUT_GAP] = &gap;
      if (formation_kernel_call(wk, formation_kernel_clearance)) return 1;
      if (!(gap <= range) || (last_i >= 0 && !formation_after(gap, i, picked, last_i))) continue;
      if (found < 0 || gap < best) { found = i; best = gap; }
    }
    if (found < 0) break;
    memcpy(now + FORMATION_OBSTACLE * slot, s->obstacles + FORMATION_OBSTACLE * found,
           sizeof(casadi_real) * FORMATION_OBSTACLE);
    memcpy(then + FORMATION_OBSTACLE * slot, s->before + FORMATION_OBSTACLE * found,
           sizeof(casadi_real) * FORMATION_OBSTACLE);
    used[slot] = 1;
    picked = best; last_i = found;
  }
  wanted[0] = nominal[0]; wanted[1] = nominal[1];
  wk->arg[FORMATION_FILTER_IN_POSE] = me;
  wk->arg[FORMATION_FILTER_IN_NOMINAL] = wanted;
  wk->arg[FORMATION_FILTER_IN_LAST] = last;
  wk->arg[FORMATION_FILTER_IN_SPAN] = &span;
  wk->arg[FORMATION_FILTER_IN_NEIGHBOURS] = rows;
  wk->arg[FORMATION_FILTER_IN_OBSTACLES] = now;
  wk->arg[FORMATION_FILTER_IN_BEFORE] = then;
  wk->arg[FORMATION_FILTER_IN_USED] = used;
  wk->arg[FORMATION_FILTER_IN_OBSTACLE_SPAN] = &s->span;
  wk->arg[FORMATION_FILTER_IN_SHARED] = shared;
  wk->arg[FORMATION_FILTER_IN_PARAMS] = s->params;
  wk->arg[FORMATION_FILTER_IN_POSE_TRIG] = own;
  wk->arg[FORMATION_FILTER_IN_NEIGHBOUR_TRIG] = trig;
  wk->res[FORMATION_SCREEN_OUT_COMMAND] = command;
  wk->res[FORMATION_SCREEN_OUT_STATUS] = status;
  wk->res[FORMATION_SCREEN_OUT_SAFE] = &safe;
  /* Rows fill in order: where no obstacle row is used, the screen of the neighbour rows used
   * (at least one: a pose that is not a number fails every row) computes the same, for a
   * nominal and a last command of moderate size: the command the screen tests lies between
   * them, and an unused row fails a command so large (or not a number) that its product with
   * the row reaches the row's bound, -1e300 (-inf in float). Compared as magnitudes: a
   * fast-math build may take isfinite as always true, not an infinity as moderate. */
  screen = formation_kernel_screen;
  if (used[0] != 1 && formation_moderate(nominal) && formation_moderate(last))
    screen = formation_clear_screens[neighbours > 1 ? neighbours - 1 : 0];
  if (formation_kernel_call(wk, screen)) return 1;
  if (safe == 1) return 0;
  /* The program's candidates, only where the nominal is not safe as it is. */
  wk->res[FORMATION_FILTER_OUT_COMMAND] = command;
  wk->res[FORMATION_FILTER_OUT_STATUS] = status;
  return formation_kernel_call(wk, formation_kernel_filter);
}

/* The follower's command [v, w] into `command`; when `decide`, its decisions made over a tick
 * of `h` seconds (into `decisions`: its configuration's memory slots) and the report. With
 * `around` (NULL: none) the command is the safety filter's (the law's into report->nominal,
 * the status into report->filtered) and it is the command the decisions record as applied. */
static int formation_follower_control(formation_scratch* wk, const formation_spec* f,
    const formation_view* in, casadi_real* decisions, int decide, casadi_real h,
    casadi_real* command, const formation_report* report, const formation_surroundings* around) {
  casadi_real decided[FORMATION_DECISIONS], nominal[2], status = 0;
  const casadi_real* obstacle = f->own_obstacle;
#if FORMATION_SWITCHING
  if (f->switching && formation_switched(wk, f, in, decisions, decide, &h, &obstacle)) return 1;
#endif
  if (report->used) *report->used = obstacle;
  wk->arg[FORMATION_IN_POSE] = in->pose;
  wk->arg[FORMATION_IN_LEADER] = in->leader[0];
  wk->arg[FORMATION_IN_VELOCITY] = in->velocity[0];
  wk->arg[FORMATION_IN_SECOND_LEADER] = in->leader[1];
  wk->arg[FORMATION_IN_SECOND_VELOCITY] = in->velocity[1];
  wk->arg[FORMATION_IN_DESIRED] = in->desired;
  wk->arg[FORMATION_IN_GAINS] = f->gains;
  wk->arg[FORMATION_IN_OBSTACLE] = obstacle;
  wk->arg[FORMATION_IN_SHARED] = f->shared;
  wk->arg[FORMATION_IN_DECISIONS] = decisions;
  wk->arg[FORMATION_IN_H] = &h;
  wk->arg[FORMATION_IN_TAU] = &formation_no_time;
  wk->res[FORMATION_OUT_COMMAND] = command;
  wk->res[FORMATION_OUT_SIN_GAP] = decide ? report->sin_gap : NULL;
  wk->res[FORMATION_OUT_DECIDED] = decide ? decided : NULL;
  wk->res[FORMATION_OUT_MODE] = decide ? report->mode : NULL;
  wk->res[FORMATION_OUT_OBSTACLE_INDEX] = decide ? report->obstacle : NULL;
  if (formation_kernel_by_id(2 * f->kernel + (decide ? 1 : 0), wk->arg, wk->res, wk->iw, wk->w))
    return 1;
  nominal[0] = command[0]; nominal[1] = command[1];
  if (around) {
    if (formation_filter_command(wk, f->shared, around, nominal,
                                 decisions + FORMATION_DECISION_APPLIED_V, h, command, &status))
      return 1;
    decided[FORMATION_DECISION_APPLIED_V] = command[0];
    decided[FORMATION_DECISION_APPLIED_W] = command[1];
  }
  if (report->nominal) { report->nominal[0] = nominal[0]; report->nominal[1] = nominal[1]; }
  if (report->filtered) *report->filtered = status;
  if (decide)
    memcpy(decisions, decided, sizeof(casadi_real) * (size_t)formation_config_memory[f->kernel]);
  return 0;
}
