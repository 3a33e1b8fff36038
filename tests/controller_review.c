/* What a newcomer integrating the exported controller from its docs ran into
 * (tests/test_controller_review.py builds it against `formation codegen`'s output, under
 * AddressSanitizer and UBSan where the compiler has them).
 *
 *   ./review before    obstacles_before is read only where the safety filter is on: with it
 *                      off, a pointer that is not NULL and points nowhere is never touched.
 *   ./review desired   a shape no law can hold (l <= 0; l-l's second distance, l-obstacle's
 *                      clearance <= 0) is refused with FORMATION_ERROR_DESIRED.
 *   ./review tick      a tick too long for the gains (alpha * tick >= 2) is a tick error.
 *   ./review defaults  formation_controller_defaults fills shared[] with the documented
 *                      defaults (then each number, a line each).
 * Each prints "name value" pairs. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <string.h>

#include "formation_controller.h"

static void review_follower(formation_follower* f, int config) {
  memset(f, 0, sizeof *f);
  f->config = config;
  f->gains[0] = 0.1;
  f->gains[1] = 1.0;
  f->gains[2] = 1.0;
  f->own_obstacle[FORMATION_OBSTACLE_X] = 3.0;
  f->own_obstacle[FORMATION_OBSTACLE_RADIUS] = 0.3;
  f->shared[FORMATION_SHARED_V_MAX] = 1.0;
  f->shared[FORMATION_SHARED_W_MAX] = 2.0;
  f->shared[FORMATION_SHARED_V_MIN] = -0.2;
  f->shared[FORMATION_SHARED_A_MAX] = 2.0;
  f->shared[FORMATION_SHARED_ALPHA_MAX] = 8.0;
  f->shared[FORMATION_SHARED_STOP_SPEED] = 0.02;
  f->shared[FORMATION_SHARED_DWELL] = 0.5;
  f->shared[FORMATION_SHARED_ENTER] = 0.5;
  f->shared[FORMATION_SHARED_EXIT] = 0.7;
  f->shared[FORMATION_SHARED_CLEARANCE] = 0.8;
  f->shared[FORMATION_SHARED_RAMP_RATE] = 1.0;
  f->shared[FORMATION_SHARED_RAMP_MIN] = 1.0;
  f->shared[FORMATION_SHARED_SINGULAR_ENTER] = 0.05;
  f->shared[FORMATION_SHARED_SINGULAR_EXIT] = 0.15;
  f->shared[FORMATION_SHARED_RADIUS] = 0.15;
  f->tick = 0.02;
}

static void review_measure(formation_measurement* m) {
  memset(m, 0, sizeof *m);
  m->pose[0] = -1.0;
  m->leader_pose[0][0] = 0.0;
  m->leader_pose[1][1] = -1.2;
  m->leader_velocity[0][0] = 0.5;
  m->leader_velocity[1][0] = 0.5;
  m->desired[0] = 1.0;
  m->desired[1] = 2.8;
}

/* One step from a fresh state. */
static int review_step(const formation_follower* f, const formation_measurement* m) {
  formation_state s;
  casadi_real c[2];
  int status = formation_controller_init(f, 1.0, &s);
  return status != FORMATION_OK ? status : formation_controller_step(f, &s, m, c);
}

static int review_before(void) {
  static const casadi_real disc[FORMATION_OBSTACLE] = {30.0, 30.0, 0.3, 0, 0, 0};
  formation_follower f;
  formation_measurement m;
  review_follower(&f, FORMATION_CONFIG_L_PSI_SWITCH_STOP);
  review_measure(&m);
  m.obstacles = disc;
  m.obstacle_count = 1;
  m.obstacles_before = (const casadi_real*)(uintptr_t)0x10; /* stale: the filter is off */
  printf("off %d ", review_step(&f, &m));
  f.filter[FORMATION_FILTER_ENABLED] = 1;
  f.filter[FORMATION_FILTER_MARGIN] = 0.05;
  f.filter[FORMATION_FILTER_GAIN] = 4.0;
  f.filter[FORMATION_FILTER_PROJECTION] = 0.05;
  f.filter[FORMATION_FILTER_RANGE] = FORMATION_NO_LIMIT;
  f.filter[FORMATION_FILTER_TURN] = 0.3;
  m.obstacles_before = NULL;
  printf("on %d ", review_step(&f, &m));
  m.obstacles_before = disc;
  printf("on_before %d\n", review_step(&f, &m));
  return 0;
}

/* Shapes: [l, b] with b a bearing (l-psi, trail) or a length (l-l, l-obstacle). */
static void review_shapes(const char* name, int config, int lengths) {
  static const double bad_l[] = {0.0, -1.0, -1e-9, NAN, INFINITY};
  formation_follower f;
  formation_measurement m;
  int k, desired = 0, ok;
  review_follower(&f, config);
  review_measure(&m);
  ok = review_step(&f, &m) == FORMATION_OK;
  for (k = 0; k < 5; ++k) {
    review_measure(&m);
    m.desired[0] = (casadi_real)bad_l[k];
    /* A distance not > 0 is the shape's error; NaN and infinity any number's. */
    desired += review_step(&f, &m) ==
               (k < 3 ? FORMATION_ERROR_DESIRED : FORMATION_ERROR_MEASUREMENT);
  }
  review_measure(&m);
  m.desired[1] = lengths ? 0.0 : -2.8;
  printf("%s_ok %d %s_refused %d %s_second %d ", name, ok, name, desired, name,
         review_step(&f, &m));
}

static int review_desired(void) {
  review_shapes("l_psi", FORMATION_CONFIG_L_PSI, 0);
  review_shapes("trail", FORMATION_CONFIG_TRAIL_SWITCH, 0);
  review_shapes("l_l", FORMATION_CONFIG_L_L, 1);
  review_shapes("l_obstacle", FORMATION_CONFIG_L_OBSTACLE, 1);
  printf("ok %d desired %d\n", FORMATION_OK, FORMATION_ERROR_DESIRED);
  return 0;
}

static int review_tick(void) {
  formation_follower f;
  formation_measurement m;
  formation_state s;
  review_follower(&f, FORMATION_CONFIG_L_PSI);
  review_measure(&m);
  f.tick = 2.5; /* within FORMATION_MAX_TICK, but alpha * tick = 2.5 */
  printf("long %d ", review_step(&f, &m));
  f.gains[1] = 100; /* a gain the nominal tick cannot hold either */
  f.tick = 0.02;
  printf("gain %d ", formation_controller_init(&f, 1.0, &s));
  f.gains[1] = -1;
  printf("negative %d tick %d number %d\n", formation_controller_init(&f, 1.0, &s),
         FORMATION_ERROR_TICK, FORMATION_ERROR_NUMBER);
  return 0;
}

/* The documented defaults, then the robot's limits: a follower init takes. */
static int review_defaults(void) {
  formation_follower f;
  formation_state s;
  int k;
  memset(&f, 0, sizeof f);
  f.config = FORMATION_CONFIG_L_PSI_SWITCH_STOP;
  f.gains[0] = 0.1;
  f.gains[1] = f.gains[2] = 1.0;
  f.tick = 0.02;
  f.filter[FORMATION_FILTER_ENABLED] = 1;
  printf("null %d ok %d ", formation_controller_defaults(NULL) == FORMATION_ERROR_NULL,
         formation_controller_defaults(&f) == FORMATION_OK);
  /* In float too: a float that is FORMATION_NO_LIMIT compares equal to it. */
  printf("no_limit %d reverse %d filter_off %d ",
         f.shared[FORMATION_SHARED_V_MAX] == FORMATION_NO_LIMIT,
         f.shared[FORMATION_SHARED_V_MIN] == -FORMATION_NO_LIMIT,
         f.filter[FORMATION_FILTER_ENABLED] == 0);
  printf("init %d ", formation_controller_init(&f, 1.0, &s));
  f.shared[FORMATION_SHARED_V_MAX] = 1.0;
  f.shared[FORMATION_SHARED_W_MAX] = 2.0;
  printf("limited %d\n", formation_controller_init(&f, 1.0, &s));
  for (k = 0; k < FORMATION_SHARED; ++k) printf("%.17g\n", (double)f.shared[k]);
  return 0;
}

int main(int argc, char** argv) {
  if (argc == 2 && strcmp(argv[1], "before") == 0) return review_before();
  if (argc == 2 && strcmp(argv[1], "desired") == 0) return review_desired();
  if (argc == 2 && strcmp(argv[1], "tick") == 0) return review_tick();
  if (argc == 2 && strcmp(argv[1], "defaults") == 0) return review_defaults();
  fprintf(stderr, "usage: review before|desired|tick|defaults\n");
  return 2;
}
