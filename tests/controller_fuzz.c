/* An adversary for the exported step API (tests/test_controller_api.py builds it against
 * `formation codegen`'s output, under AddressSanitizer and UBSan, and with -ffast-math).
 *
 *   ./fuzz replay SEED TICKS   every configuration follows a leader on an arc; at random ticks a
 *                              measurement, a parameter, the tick or a pointer is corrupted. A
 *                              corrupted call must either be refused and change nothing, or be
 *                              harmless: its command and state equal the clean run's, bit for bit.
 *   ./fuzz random SEED STEPS   random numbers everywhere: a call that returns FORMATION_OK gives a
 *                              finite command within the limits; any other leaves the state as
 *                              it was.
 *   ./fuzz vanish              a switching follower near an obstacle that then disappears: it
 *                              must let the obstacle law go.
 *   ./fuzz limits              parameters a robot must not run with are refused by name.
 *   ./fuzz bounds              a memory no step makes and a heading past the scenarios' bound
 *                              are refused.
 *   ./fuzz slots TICKS         every configuration's own states over a long run are accepted;
 *                              each slot set outside its domain is refused, nothing changed.
 * Each prints one line of counts; any broken property exits 1. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "formation_controller.h"

static unsigned long long fuzz_state = 88172645463325252ULL;

static unsigned long long fuzz_next(void) {
  fuzz_state ^= fuzz_state << 13;
  fuzz_state ^= fuzz_state >> 7;
  fuzz_state ^= fuzz_state << 17;
  return fuzz_state;
}

static double fuzz_uniform(void) { return (double)(fuzz_next() >> 11) / 9007199254740992.0; }

static casadi_real fuzz_bad_number(void) {
  static const double bad[] = {0, 0, 0, 0, 1e308, -1e308, 1e20, -1e20, 1e12};
  unsigned long long k = fuzz_next() % 9;
  if (k == 0) return (casadi_real)NAN;
  if (k == 1) return (casadi_real)INFINITY;
  if (k == 2) return -(casadi_real)INFINITY;
  if (k == 3) return -(casadi_real)NAN;
  return (casadi_real)bad[k];
}

/* A follower as an engineer sets one up: every shared number named. */
static void fuzz_follower(formation_follower* f, int config) {
  memset(f, 0, sizeof *f);
  f->config = config;
  f->gains[0] = 0.2;
  f->gains[1] = 1.0;
  f->gains[2] = 1.0;
  f->own_obstacle[FORMATION_OBSTACLE_X] = 3.0;
  f->own_obstacle[FORMATION_OBSTACLE_Y] = 1.5;
  f->own_obstacle[FORMATION_OBSTACLE_RADIUS] = 0.3;
  f->shared[FORMATION_SHARED_V_MAX] = 1.0;
  f->shared[FORMATION_SHARED_W_MAX] = 2.0;
  f->shared[FORMATION_SHARED_V_MIN] = -0.5;
  f->shared[FORMATION_SHARED_A_MAX] = 2.0;
  f->shared[FORMATION_SHARED_ALPHA_MAX] = 8.0;
  f->shared[FORMATION_SHARED_ENTER] = 0.3;
  f->shared[FORMATION_SHARED_EXIT] = 0.5;
  f->shared[FORMATION_SHARED_CLEARANCE] = 0.6;
  f->shared[FORMATION_SHARED_RAMP_RATE] = 0.5;
  f->shared[FORMATION_SHARED_RAMP_MIN] = 0.5;
  f->shared[FORMATION_SHARED_STOP_SPEED] = 0.02;
  f->shared[FORMATION_SHARED_DWELL] = 0.5;
  f->shared[FORMATION_SHARED_SINGULAR_ENTER] = 0.05;
  f->shared[FORMATION_SHARED_SINGULAR_EXIT] = 0.15;
  f->shared[FORMATION_SHARED_RADIUS] = 0.15;
  f->tick = 0.02;
}

/* The world: two leaders on arcs side by side, one disc by their path, the follower a unicycle
 * driven by its own commands. */
typedef struct {
  double leader[2][3], follower[3], t;
  casadi_real obstacle[FORMATION_OBSTACLE];
} fuzz_world;

static void fuzz_start(fuzz_world* w) {
  memset(w, 0, sizeof *w);
  w->leader[1][1] = -1.2;
  w->follower[0] = -1.0;
  w->follower[1] = -0.4;
  w->obstacle[FORMATION_OBSTACLE_X] = 2.0;
  w->obstacle[FORMATION_OBSTACLE_Y] = 1.4;
  w->obstacle[FORMATION_OBSTACLE_RADIUS] = 0.3;
}

static void fuzz_measure(const fuzz_world* w, formation_measurement* m) {
  int j, k;
  memset(m, 0, sizeof *m);
  for (k = 0; k < 3; ++k) m->pose[k] = (casadi_real)w->follower[k];
  for (j = 0; j < 2; ++j) {
    for (k = 0; k < 3; ++k) m->leader_pose[j][k] = (casadi_real)w->leader[j][k];
    m->leader_velocity[j][0] = 0.4;
    m->leader_velocity[j][1] = 0.1;
  }
  m->desired[0] = 1.0;
  m->desired[1] = 1.0;
  m->obstacles = w->obstacle;
  m->obstacle_count = 1;
}

static void fuzz_advance(fuzz_world* w, const casadi_real u[2], double h) {
  int j;
  for (j = 0; j < 2; ++j) {
    w->leader[j][0] += h * 0.4 * cos(w->leader[j][2]);
    w->leader[j][1] += h * 0.4 * sin(w->leader[j][2]);
    w->leader[j][2] += h * 0.1;
  }
  w->follower[0] += h * (double)u[0] * cos(w->follower[2]);
  w->follower[1] += h * (double)u[0] * sin(w->follower[2]);
  w->follower[2] += h * (double)u[1];
  w->t += h;
}

/* One corruption of a copy of the call's arguments; 1 if it must be refused. */
static int fuzz_corrupt(formation_follower* f, formation_measurement* m, casadi_real* row,
    int* null_state) {
  unsigned long long what = fuzz_next() % 12;
  casadi_real bad = fuzz_bad_number();
  int must = !(bad == 0) || bad != bad;
  if (what == 0) m->pose[fuzz_next() % 3] = bad;
  else if (what == 1) m->leader_pose[0][fuzz_next() % 3] = bad;
  else if (what == 2) m->leader_pose[1][fuzz_next() % 3] = bad, must = 0;
  else if (what == 3) m->leader_velocity[0][fuzz_next() % 2] = bad;
  else if (what == 4) m->desired[fuzz_next() % FORMATION_DESIRED] = bad;
  else if (what == 5) row[fuzz_next() % FORMATION_OBSTACLE] = bad;
  else if (what == 6) f->shared[fuzz_next() % FORMATION_SHARED] = (casadi_real)NAN, must = 1;
  else if (what == 7) f->tick = (fuzz_next() % 2) ? 0 : bad, must = 1;
  else if (what == 8) f->gains[fuzz_next() % 3] = bad;
  else if (what == 9) m->obstacle_count = (fuzz_next() % 2) ? -1 : FORMATION_MAX_OBSTACLES + 1,
                      must = 1;
  else if (what == 10) m->obstacles = 0, must = 1;
  else *null_state = 1, must = 1;
  return must;
}

static int fuzz_replay(unsigned long long seed, long ticks) {
  long refused = 0, harmless = 0, clean = 0, broken = 0, tick;
  int config;
  fuzz_state ^= seed * 2654435761ULL;
  for (config = 0; config < FORMATION_CONFIGS; ++config) {
    formation_follower f;
    formation_state s, before;
    fuzz_world w;
    fuzz_follower(&f, config);
    fuzz_start(&w);
    if (formation_controller_init(&f, 1.0, &s) != FORMATION_OK) return 1;
    for (tick = 0; tick < ticks; ++tick) {
      formation_measurement m, bad_m;
      formation_follower bad_f = f;
      casadi_real u[2], bad_u[2] = {7, 7}, row[FORMATION_OBSTACLE];
      int null_state = 0, must, status, bad_status;
      fuzz_measure(&w, &m);
      if (fuzz_uniform() < 0.3) {
        bad_m = m;
        memcpy(row, w.obstacle, sizeof row);
        bad_m.obstacles = row;
        must = fuzz_corrupt(&bad_f, &bad_m, row, &null_state);
        before = s;
        bad_status = formation_controller_step(&bad_f, null_state ? 0 : &s, &bad_m, bad_u);
        if (bad_status != FORMATION_OK) {
          ++refused;
          if (memcmp(&before, &s, sizeof s) || bad_u[0] != 7 || bad_u[1] != 7) ++broken;
          if (memcmp(&before, &s, sizeof s)) fprintf(stderr, "changed on refusal: %d\n", config);
        } else {
          formation_state clean_state = before;
          if (must) {
            ++broken;
            fprintf(stderr, "accepted a corrupted call: config %d tick %ld\n", config, tick);
          }
          status = formation_controller_step(&f, &clean_state, &m, u);
          if (status != FORMATION_OK || memcmp(&clean_state, &s, sizeof s) ||
              memcmp(u, bad_u, sizeof u)) {
            ++broken;
            fprintf(stderr, "a corruption changed config %d at tick %ld\n", config, tick);
          }
          ++harmless;
          fuzz_advance(&w, u, f.tick);
          continue;
        }
      }
      status = formation_controller_step(&f, &s, &m, u);
      if (status != FORMATION_OK) {
        fprintf(stderr, "clean tick refused: config %d tick %ld status %d\n", config, tick, status);
        return 1;
      }
      ++clean;
      fuzz_advance(&w, u, f.tick);
    }
  }
  printf("configs %d clean %ld refused %ld harmless %ld broken %ld\n", FORMATION_CONFIGS, clean,
         refused, harmless, broken);
  return broken != 0;
}

static casadi_real fuzz_any(void) {
  double x = fuzz_uniform();
  if (x < 0.004) return fuzz_bad_number();
  if (x < 0.008) return (casadi_real)((fuzz_uniform() - 0.5) * 1e6);
  return (casadi_real)((fuzz_uniform() - 0.5) * 6);
}

static int fuzz_random(unsigned long long seed, long steps) {
  long k, ok = 0, refused = 0, broken = 0;
  int j;
  casadi_real rows[3 * FORMATION_OBSTACLE];
  fuzz_state ^= seed * 2654435761ULL;
  for (k = 0; k < steps; ++k) {
    formation_follower f;
    formation_measurement m;
    formation_state s, before;
    casadi_real u[2] = {5, 5};
    casadi_real* all = (casadi_real*)&m;
    int status;
    fuzz_follower(&f, (int)(fuzz_next() % FORMATION_CONFIGS));
    if (fuzz_uniform() < 0.1) f.shared[fuzz_next() % FORMATION_SHARED] = fuzz_any();
    if (fuzz_uniform() < 0.05) f.tick = fuzz_any();
    if (formation_controller_init(&f, 1.0, &s) != FORMATION_OK) { ++refused; continue; }
    for (j = 0; j < FORMATION_DECISIONS; ++j)
      if (fuzz_uniform() < 0.05) s.decisions[j] = fuzz_any();
    memset(&m, 0, sizeof m);
    for (j = 0; j < 3 + 6 + 4 + FORMATION_DESIRED; ++j) all[j] = fuzz_any();
    /* A shape's distances > 0 but at one call in ten (FORMATION_ERROR_DESIRED otherwise). */
    if (fuzz_uniform() < 0.9)
      for (j = 3 + 6 + 4; j < 3 + 6 + 4 + 2; ++j) all[j] = (casadi_real)fabs((double)all[j]);
    for (j = 0; j < 3 * FORMATION_OBSTACLE; ++j) rows[j] = fuzz_any();
    m.obstacles = rows;
    m.obstacle_count = (int)(fuzz_next() % 4);
    before = s;
    status = formation_controller_step(&f, &s, &m, u);
    if (status == FORMATION_OK) {
      double v_max = (double)f.shared[FORMATION_SHARED_V_MAX];
      double w_max = (double)f.shared[FORMATION_SHARED_W_MAX];
      ++ok;
      if (!isfinite((double)u[0]) || !isfinite((double)u[1]) || fabs((double)u[1]) > w_max ||
          (double)u[0] > v_max || (double)u[0] < (double)f.shared[FORMATION_SHARED_V_MIN]) {
        ++broken;
        fprintf(stderr, "OK with command %g %g\n", (double)u[0], (double)u[1]);
      }
    } else {
      ++refused;
      if (memcmp(&before, &s, sizeof s) || u[0] != 5 || u[1] != 5) ++broken;
    }
  }
  printf("steps %ld ok %ld refused %ld broken %ld\n", steps, ok, refused, broken);
  return broken != 0;
}

static int fuzz_vanish(void) {
  formation_follower f;
  formation_state s;
  formation_measurement m;
  fuzz_world w;
  casadi_real u[2];
  long tick, switched_at = -1, released_at = -1;
  fuzz_follower(&f, FORMATION_CONFIG_L_PSI_SWITCH);
  fuzz_start(&w);
  if (formation_controller_init(&f, 1.0, &s) != FORMATION_OK) return 1;
  for (tick = 0; tick < 2000; ++tick) {
    fuzz_measure(&w, &m);
    if (switched_at >= 0) m.obstacle_count = 0;
    if (formation_controller_step(&f, &s, &m, u) != FORMATION_OK) return 1;
    if (switched_at < 0 && s.mode == FORMATION_MODE_L_OBSTACLE) switched_at = tick;
    if (switched_at >= 0 && released_at < 0 && s.mode != FORMATION_MODE_L_OBSTACLE)
      released_at = tick;
    fuzz_advance(&w, u, f.tick);
  }
  printf("switched %ld released %ld\n", switched_at, released_at);
  return !(switched_at >= 0 && released_at >= 0 && released_at - switched_at <= 2);
}

static int fuzz_limits(void) {
  static const int slots[] = {FORMATION_SHARED_V_MIN, FORMATION_SHARED_W_MAX,
                              FORMATION_SHARED_ALPHA_MAX, FORMATION_SHARED_V_MAX,
                              FORMATION_SHARED_A_MAX, FORMATION_SHARED_EXIT,
                              FORMATION_SHARED_V_MIN};
  const casadi_real values[] = {(casadi_real)INFINITY, -(casadi_real)INFINITY,
                                -(casadi_real)INFINITY, 0, -1, 0.1, 0.5};
  formation_follower f;
  formation_state s;
  int k, wrong = 0;
  for (k = 0; k < (int)(sizeof slots / sizeof slots[0]); ++k) {
    fuzz_follower(&f, FORMATION_CONFIG_L_PSI_SWITCH);
    f.shared[slots[k]] = values[k];
    if (formation_controller_init(&f, 1.0, &s) != FORMATION_ERROR_PARAMETER) ++wrong;
  }
  fuzz_follower(&f, FORMATION_CONFIG_L_PSI);
  f.shared[FORMATION_SHARED_V_MAX] = FORMATION_NO_LIMIT;
  f.shared[FORMATION_SHARED_W_MAX] = FORMATION_NO_LIMIT;
  f.shared[FORMATION_SHARED_A_MAX] = FORMATION_NO_LIMIT;
  f.shared[FORMATION_SHARED_ALPHA_MAX] = FORMATION_NO_LIMIT;
  f.shared[FORMATION_SHARED_V_MIN] = FORMATION_NO_LIMIT;
  if (formation_controller_init(&f, 1.0, &s) != FORMATION_ERROR_PARAMETER) ++wrong;
  f.shared[FORMATION_SHARED_V_MIN] = -FORMATION_NO_LIMIT;
  if (formation_controller_init(&f, 1.0, &s) != FORMATION_OK) ++wrong;
  /* A sign slip, or a gain the tick cannot hold (alpha * tick >= 2 diverges: the tick's). */
  for (k = 0; k < 4; ++k) {
    static const double gains[] = {-1, 0, -1e-9, 100};
    fuzz_follower(&f, FORMATION_CONFIG_L_PSI);
    f.gains[1 + k % 2] = (casadi_real)gains[k];
    if (formation_controller_init(&f, 1.0, &s) !=
        (k == 3 ? FORMATION_ERROR_TICK : FORMATION_ERROR_NUMBER))
      ++wrong;
  }
  printf("wrong %d\n", wrong);
  return wrong != 0;
}

/* A memory no step makes (a switching mode that is not a whole obstacle number, or that names
 * an obstacle the state did not use) and a heading beyond the scenarios' bound are refused;
 * the same calls within bounds are not. */
static int fuzz_bounds(void) {
  static const double modes[] = {77, 0.5, -1, 1e7};
  formation_follower f;
  formation_state s, bad;
  formation_measurement m;
  fuzz_world w;
  casadi_real u[2];
  int k, wrong = 0;
  fuzz_follower(&f, FORMATION_CONFIG_L_PSI_SWITCH);
  fuzz_start(&w);
  if (formation_controller_init(&f, 1.0, &s) != FORMATION_OK) return 1;
  fuzz_measure(&w, &m);
  for (k = 0; k < 4; ++k) {
    bad = s;
    bad.decisions[FORMATION_DECISION_MODE] = (casadi_real)modes[k];
    if (formation_controller_step(&f, &bad, &m, u) != FORMATION_ERROR_STATE) ++wrong;
  }
  fuzz_follower(&f, FORMATION_CONFIG_L_PSI);
  if (formation_controller_init(&f, 1.0, &s) != FORMATION_OK) return 1;
  bad = s;
  bad.decisions[FORMATION_DECISION_MODE] = 1;
  bad.obstacle = 0;
  if (formation_controller_step(&f, &bad, &m, u) != FORMATION_ERROR_STATE) ++wrong;
  m.pose[2] = (casadi_real)(2 * FORMATION_MAX_MAGNITUDE);
  if (formation_controller_step(&f, &s, &m, u) != FORMATION_ERROR_MEASUREMENT) ++wrong;
  m.pose[2] = (casadi_real)(FORMATION_MAX_MAGNITUDE / 2);
  if (formation_controller_step(&f, &s, &m, u) != FORMATION_OK) ++wrong;
  fuzz_follower(&f, FORMATION_CONFIG_L_PSI);
  f.shared[FORMATION_SHARED_V_MAX] = (casadi_real)(2 * FORMATION_MAX_MAGNITUDE);
  if (formation_controller_init(&f, 1.0, &s) != FORMATION_ERROR_PARAMETER) ++wrong;
  printf("wrong %d\n", wrong);
  return wrong != 0;
}

/* Each slot outside its domain (memory.py's Domain), tried on the states a long run makes. */
static int fuzz_slots(long ticks) {
  static const struct { int slot; double value; } bad[] = {
      {FORMATION_DECISION_APPLIED_V, 2 * FORMATION_MAX_SPEED}, {FORMATION_DECISION_APPLIED_V, -1e4},
      {FORMATION_DECISION_APPLIED_W, 2 * FORMATION_MAX_TURN_RATE}, {FORMATION_DECISION_STOP, 0.5},
      {FORMATION_DECISION_STOP, -1}, {FORMATION_DECISION_TIMER, -0.1}, {FORMATION_DECISION_FLAG, 3},
      {FORMATION_DECISION_FLAG, 0.5}, {FORMATION_DECISION_SIDE, 2}, {FORMATION_DECISION_SIDE, -0.5},
      {FORMATION_DECISION_MODE, 0.5}, {FORMATION_DECISION_MODE, -1}, {FORMATION_DECISION_HELD, -3},
      {FORMATION_DECISION_HELD, 1e6}, {FORMATION_DECISION_SINCE, -1},
      {FORMATION_DECISION_FRAME_SET, 0.5}, {FORMATION_DECISION_FRAME_SET, 2}};
  long tick, refused = 0, wrong = 0, clean = 0;
  int config, k;
  for (config = 0; config < FORMATION_CONFIGS; ++config) {
    formation_follower f;
    formation_state s, bad_s, kept;
    formation_measurement m;
    fuzz_world w;
    casadi_real u[2], bad_u[2] = {7, 7};
    fuzz_follower(&f, config);
    fuzz_start(&w);
    if (formation_controller_init(&f, 1.0, &s) != FORMATION_OK) return 1;
    for (tick = 0; tick < ticks; ++tick) {
      fuzz_measure(&w, &m);
      for (k = 0; tick % 25 == 0 && k < (int)(sizeof bad / sizeof bad[0]); ++k) {
        if (bad[k].slot >= FORMATION_DECISIONS) continue;
        bad_s = s;
        /* Without a command yet, a command in one slot only is the corruption. */
        bad_s.decisions[bad[k].slot] = bad[k].slot > FORMATION_DECISION_APPLIED_W ||
            s.decisions[0] != FORMATION_NO_COMMAND ? (casadi_real)bad[k].value : 0;
        kept = bad_s;
        if (formation_controller_step(&f, &bad_s, &m, bad_u) != FORMATION_ERROR_STATE ||
            bad_u[0] != 7 || memcmp(&bad_s, &kept, sizeof kept))
          ++wrong, fprintf(stderr, "config %d tick %ld slot %d\n", config, tick, bad[k].slot);
        ++refused;
      }
      if (formation_controller_step(&f, &s, &m, u) != FORMATION_OK) ++wrong;
      ++clean;
      fuzz_advance(&w, u, f.tick);
    }
  }
  printf("clean %ld refused %ld wrong %ld\n", clean, refused, wrong);
  return wrong != 0;
}

int main(int argc, char** argv) {
  const char* mode = argc > 1 ? argv[1] : "";
  unsigned long long seed = argc > 2 ? strtoull(argv[2], 0, 10) : 1;
  long count = argc > 3 ? strtol(argv[3], 0, 10) : 1000;
  if (!strcmp(mode, "replay")) return fuzz_replay(seed, count);
  if (!strcmp(mode, "random")) return fuzz_random(seed, count);
  if (!strcmp(mode, "vanish")) return fuzz_vanish();
  if (!strcmp(mode, "limits")) return fuzz_limits();
  if (!strcmp(mode, "bounds")) return fuzz_bounds();
  if (!strcmp(mode, "slots")) return fuzz_slots(argc > 2 ? strtol(argv[2], 0, 10) : 1000);
  fprintf(stderr, "usage: fuzz replay|random SEED COUNT, fuzz vanish|limits|bounds, fuzz slots TICKS\n");
  return 2;
}
