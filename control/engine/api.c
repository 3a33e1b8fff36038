/* The embeddable controller's public calls (formation_controller.h): one follower, one control
 * tick a call. Every size, number and parameter is checked before the kernels see it, and a
 * tick that fails leaves the state as it was: the next good tick goes on as if the bad one had
 * not happened. */
#include <stdint.h>

/* By its bits, not by arithmetic: -ffast-math may assume that no number is NaN or infinite. */
static int formation_finite_number(casadi_real x) {
  if (sizeof(casadi_real) == sizeof(double)) {
    double d = (double)x;
    uint64_t bits;
    memcpy(&bits, &d, sizeof bits);
    return ((bits >> 52) & 0x7ff) != 0x7ff;
  } else {
    float f = (float)x;
    uint32_t bits;
    memcpy(&bits, &f, sizeof bits);
    return ((bits >> 23) & 0xff) != 0xff;
  }
}

/* Every one of `n` numbers finite and at most `bound` in magnitude. */
static int formation_within(const casadi_real* x, long long n, casadi_real bound) {
  long long i;
  for (i = 0; i < n; ++i)
    if (!formation_finite_number(x[i]) || !(x[i] <= bound && x[i] >= -bound)) return 0;
  return 1;
}

/* Whether `x` is FORMATION_NO_LIMIT, by its bits: under -ffast-math a NaN may compare equal. */
static int formation_no_limit(casadi_real x) {
  casadi_real none = (casadi_real)FORMATION_NO_LIMIT;
  return memcmp(&x, &none, sizeof x) == 0;
}

/* A limit: positive, and finite or FORMATION_NO_LIMIT (infinite in a float build). */
static int formation_limit(casadi_real x) {
  return formation_no_limit(x) || (formation_finite_number(x) && x > 0);
}

static int formation_obstacle_row(const casadi_real* row) {
  return formation_within(row, FORMATION_OBSTACLE, FORMATION_MAX_COORDINATE) &&
         row[FORMATION_OBSTACLE_RADIUS] >= 0 && row[FORMATION_OBSTACLE_HALF_LENGTH] >= 0 &&
         row[FORMATION_OBSTACLE_HALF_WIDTH] >= 0;
}

/* Whether `x` keeps `rule` (FORMATION_RULE_*: formation.control.interface.parameters.Rule). */
static int formation_keeps_rule(int rule, casadi_real x) {
  int bounded = formation_within(&x, 1, FORMATION_MAX_MAGNITUDE);
  switch (rule) {
    case FORMATION_RULE_LIMIT: return formation_no_limit(x) || (bounded && x > 0);
    case FORMATION_RULE_REVERSE: return formation_no_limit(-x) || (bounded && x <= 0);
    case FORMATION_RULE_NON_NEGATIVE: return bounded && x >= 0;
    case FORMATION_RULE_POSITIVE: return bounded && x > 0;
    case FORMATION_RULE_FLAG: return bounded && (x == 0 || x == 1);
    case FORMATION_RULE_FRACTION: return bounded && x > 0 && x < 1;
    default: return 0;
  }
}

/* Whether configuration `config` reads what `feature` (FORMATION_FEATURE_*) keeps. */
static int formation_reads(int config, int feature) {
  switch (feature) {
    case FORMATION_FEATURE_SWITCHING: return formation_config_switches[config];
    case FORMATION_FEATURE_STOP: return formation_config_stops[config];
    case FORMATION_FEATURE_GUARD: return formation_config_guards[config];
    default: return 1;
  }
}

/* The shared numbers: each finite or a limit's NO_LIMIT, and each the configuration reads
 * within its rule and ordered against the others (the generated formation_shared_* tables). */
static int formation_check_shared(int config, const casadi_real* p) {
  int k, a, b;
  for (k = 0; k < FORMATION_SHARED; ++k) {
    if (!formation_finite_number(p[k]) && !formation_no_limit(p[k]) && !formation_no_limit(-p[k]))
      return 0;
    if (formation_reads(config, formation_shared_feature[k]) &&
        !formation_keeps_rule(formation_shared_rule[k], p[k]))
      return 0;
  }
  for (k = 0; k < FORMATION_ORDERINGS; ++k) {
    a = formation_shared_above[k][0];
    b = formation_shared_above[k][1];
    if (formation_reads(config, formation_shared_feature[a]) && !(p[a] > p[b])) return 0;
  }
  return 1;
}

/* Whether slot `k` holds a value of its domain (formation_decision_*: generated from each
 * slot's Domain); `d` the follower's castor offset. Its finiteness is checked before. */
static int formation_in_domain(long long k, casadi_real x, casadi_real d) {
  casadi_real low = formation_decision_low[k], high = formation_decision_high[k];
  switch (formation_decision_check[k]) {
    case FORMATION_CHECK_WHOLE:
      return x >= low && x <= high && x == (casadi_real)(long long)x;
    case FORMATION_CHECK_RANGE: return x >= low && x <= high;
    case FORMATION_CHECK_REACH: return x >= low && x <= high + d;
    case FORMATION_CHECK_COMMAND:
      return x == (casadi_real)FORMATION_NO_COMMAND || (x >= -high && x <= high);
    default: return 1;
  }
}

/* The state as init and step leave it: its memory finite, each slot within its domain, a
 * command applied for both or neither of [v, w], and a switching configuration's mode one
 * that the obstacle last used agrees with (0: none; none while the stop hold holds; another
 * configuration's memory holds no mode, and it uses no obstacle). */
static int formation_check_state(const formation_follower* f, const formation_state* s) {
  long long k;
  if (!formation_within(s->decisions, FORMATION_DECISIONS, FORMATION_MAX_MEMORY) ||
      !formation_within(&s->obstacle, 1, FORMATION_MAX_OBSTACLES))
    return 0;
  for (k = 0; k < FORMATION_DECISIONS; ++k)
    if (!formation_in_domain(k, s->decisions[k], f->gains[0])) return 0;
  if ((s->decisions[FORMATION_DECISION_APPLIED_V] == (casadi_real)FORMATION_NO_COMMAND) !=
      (s->decisions[FORMATION_DECISION_APPLIED_W] == (casadi_real)FORMATION_NO_COMMAND))
    return 0;
#if FORMATION_SWITCHING
  /* The stop hold uses no obstacle while it holds, and switching's mode stays. */
  if (formation_config_switches[f->config])
    return s->obstacle == s->decisions[FORMATION_DECISION_MODE] - 1 ||
           (s->obstacle == -1 && formation_config_stops[f->config] &&
            s->decisions[FORMATION_DECISION_STOP] == 1);
#endif
  return s->obstacle == -1;
}

static casadi_real formation_clamp(casadi_real x, casadi_real low, casadi_real high) {
  return x < low ? low : (x > high ? high : x);
}

/* The command last applied, within the limits as they are now: a limit lowered since takes
 * effect at once (the engine's commands are always within them, so this changes none). */
static void formation_within_limits(const casadi_real* p, casadi_real* decisions) {
  casadi_real* v = decisions + FORMATION_DECISION_APPLIED_V;
  casadi_real* w = decisions + FORMATION_DECISION_APPLIED_W;
  if (*v == (casadi_real)FORMATION_NO_COMMAND) return;
  *v = formation_clamp(*v, p[FORMATION_SHARED_V_MIN], p[FORMATION_SHARED_V_MAX]);
  *w = formation_clamp(*w, -p[FORMATION_SHARED_W_MAX], p[FORMATION_SHARED_W_MAX]);
}

/* The safety filter's numbers: off (ENABLED 0), or on with every number in range. */
static int formation_check_filter(const casadi_real* p) {
  casadi_real on = p[FORMATION_FILTER_ENABLED], range = p[FORMATION_FILTER_RANGE];
  long long k;
  if (!formation_finite_number(on) || !(on == 0 || on == 1)) return 0;
  if (on == 0) return 1;
  for (k = 0; k < FORMATION_FILTER_PARAMS; ++k)
    if (k != FORMATION_FILTER_RANGE && !formation_within(p + k, 1, FORMATION_MAX_COORDINATE))
      return 0;
  return p[FORMATION_FILTER_MARGIN] >= 0 && p[FORMATION_FILTER_GAIN] > 0 &&
         p[FORMATION_FILTER_PROJECTION] > 0 && p[FORMATION_FILTER_TURN] > 0 &&
         formation_limit(range);
}

static int formation_check_follower(const formation_follower* f) {
  if (!f) return FORMATION_ERROR_NULL;
  if (f->config < 0 || f->config >= FORMATION_CONFIGS) return FORMATION_ERROR_CONFIG;
  if (!formation_finite_number(f->tick) || !(f->tick > 0 && f->tick <= FORMATION_MAX_TICK))
    return FORMATION_ERROR_TICK;
  if (!formation_within(f->gains, 3, FORMATION_MAX_COORDINATE) || !(f->gains[0] > 0) ||
      !(f->gains[1] > 0) || !(f->gains[2] > 0))
    return FORMATION_ERROR_NUMBER;
  /* A gain's error dynamics over a tick held are e <- (1 - alpha tick) e: stable below 2, so
   * a tick too long for the gains is the tick's error (a stall), not the gains'. */
  if (!(f->gains[1] * f->tick < 2 && f->gains[2] * f->tick < 2)) return FORMATION_ERROR_TICK;
  if (!formation_obstacle_row(f->own_obstacle)) return FORMATION_ERROR_NUMBER;
  if (!formation_check_shared(f->config, f->shared)) return FORMATION_ERROR_PARAMETER;
  if (!formation_check_filter(f->filter)) return FORMATION_ERROR_PARAMETER;
  return FORMATION_OK;
}

/* A leader's pose within sane reach of the follower, and its velocity within sane speeds. */
static int formation_sane_leader(const casadi_real* pose, const casadi_real* leader,
    const casadi_real* velocity) {
  casadi_real dx = leader[0] - pose[0], dy = leader[1] - pose[1];
  return formation_within(leader, 3, FORMATION_MAX_COORDINATE) &&
         dx * dx + dy * dy <= (casadi_real)FORMATION_MAX_DISTANCE * FORMATION_MAX_DISTANCE &&
         velocity[0] <= FORMATION_MAX_SPEED && velocity[0] >= -FORMATION_MAX_SPEED &&
         velocity[1] <= FORMATION_MAX_TURN_RATE && velocity[1] >= -FORMATION_MAX_TURN_RATE &&
         formation_finite_number(velocity[0]) && formation_finite_number(velocity[1]);
}

static int formation_check_measurement(int config, const formation_measurement* m) {
  int j, leaders = formation_config_leaders[config];
  if (m->obstacle_count < 0 || m->obstacle_count > FORMATION_MAX_OBSTACLES ||
      (m->obstacle_count > 0 && !m->obstacles))
    return FORMATION_ERROR_OBSTACLES;
  if (!formation_within(m->pose, 3, FORMATION_MAX_COORDINATE))
    return FORMATION_ERROR_MEASUREMENT;
  for (j = 0; j < leaders; ++j)
    if (!formation_sane_leader(m->pose, m->leader_pose[j], m->leader_velocity[j]))
      return FORMATION_ERROR_MEASUREMENT;
  if (!formation_within(m->desired, FORMATION_DESIRED, FORMATION_MAX_DISTANCE))
    return FORMATION_ERROR_MEASUREMENT;
  for (j = 0; j < formation_config_distances[config]; ++j)
    if (!(m->desired[j] > 0)) return FORMATION_ERROR_DESIRED;
  for (j = 0; j < m->obstacle_count; ++j)
    if (!formation_obstacle_row(m->obstacles + (long long)FORMATION_OBSTACLE * j))
      return FORMATION_ERROR_MEASUREMENT;
  return FORMATION_OK;
}

/* What only the safety filter reads (never touched with it off): the other robots it senses,
 * a count in range, each a sane pose and command, and the obstacles a tick before (or NULL). */
static int formation_check_neighbours(const formation_measurement* m) {
  const casadi_real* row;
  int j;
  if (m->neighbour_count < 0 || m->neighbour_count > FORMATION_MAX_NEIGHBOURS ||
      (m->neighbour_count > 0 && !m->neighbours))
    return FORMATION_ERROR_NEIGHBOURS;
  for (j = 0; j < m->neighbour_count; ++j) {
    row = m->neighbours + (long long)FORMATION_OTHER * j;
    if (!formation_sane_leader(m->pose, row, row + 3)) return FORMATION_ERROR_MEASUREMENT;
  }
  for (j = 0; m->obstacles_before && j < m->obstacle_count; ++j)
    if (!formation_obstacle_row(m->obstacles_before + (long long)FORMATION_OBSTACLE * j))
      return FORMATION_ERROR_MEASUREMENT;
  return FORMATION_OK;
}

int formation_controller_defaults(formation_follower* f) {
  long long k;
  if (!f) return FORMATION_ERROR_NULL;
  for (k = 0; k < FORMATION_SHARED; ++k) f->shared[k] = formation_shared_defaults[k];
  for (k = 0; k < FORMATION_FILTER_PARAMS; ++k) f->filter[k] = 0;
  return FORMATION_OK;
}

int formation_controller_init(const formation_follower* f, casadi_real held,
    formation_state* s) {
  long long k;
  int status = formation_check_follower(f);
  if (status != FORMATION_OK) return status;
  if (!s) return FORMATION_ERROR_NULL;
  if (!formation_finite_number(held) || !(held >= 0 && held <= FORMATION_MAX_DISTANCE))
    return FORMATION_ERROR_NUMBER;
  for (k = 0; k < FORMATION_DECISIONS; ++k) s->decisions[k] = 0;
  s->decisions[FORMATION_DECISION_APPLIED_V] = FORMATION_NO_COMMAND;
  s->decisions[FORMATION_DECISION_APPLIED_W] = FORMATION_NO_COMMAND;
#if FORMATION_SWITCHING
  if (formation_config_switches[f->config]) {
    s->decisions[FORMATION_DECISION_HELD] = held;
    s->decisions[FORMATION_DECISION_SINCE] = FORMATION_NO_RAMP;
  }
#endif
  s->sin_gap = 0;
  s->mode = 0;
  s->obstacle = -1;
  return FORMATION_OK;
}

int formation_controller_step(const formation_follower* f, formation_state* s,
    const formation_measurement* m, casadi_real command[2]) {
  formation_scratch work;
  formation_spec spec;
  formation_view view;
  formation_report report;
  formation_surroundings around;
  formation_state next;
  casadi_real out[2];
  int filtering;
  int status = formation_check_follower(f);
  if (status != FORMATION_OK) return status;
  if (!s || !m || !command) return FORMATION_ERROR_NULL;
  status = formation_check_measurement(f->config, m);
  if (status != FORMATION_OK) return status;
  filtering = f->filter[FORMATION_FILTER_ENABLED] == 1;
  if (filtering && (status = formation_check_neighbours(m)) != FORMATION_OK) return status;
  if (!formation_check_state(f, s)) return FORMATION_ERROR_STATE;
  next = *s;
  formation_within_limits(f->shared, next.decisions);
  spec.kernel = f->config;
  spec.switching = formation_config_switches[f->config];
  spec.gains = f->gains;
  spec.own_obstacle = f->own_obstacle;
  spec.shared = f->shared;
  view.pose = m->pose;
  view.leader[0] = m->leader_pose[0];
  view.leader[1] = m->leader_pose[1];
  view.velocity[0] = m->leader_velocity[0];
  view.velocity[1] = m->leader_velocity[1];
  view.desired = m->desired;
  view.obstacles = m->obstacles;
  view.count = m->obstacle_count;
  report.sin_gap = &next.sin_gap;
  report.mode = &next.mode;
  report.obstacle = &next.obstacle;
  report.used = 0;
  report.nominal = 0;
  report.filtered = 0;
  around.params = f->filter;
  around.pose = m->pose;
  around.others = m->neighbours;
  around.other_count = m->neighbour_count;
  around.obstacles = m->obstacles;
  around.before = m->obstacles_before ? m->obstacles_before : m->obstacles;
  around.count = m->obstacle_count;
  around.span = m->obstacles_before ? f->tick : 0;
  around.pose_trig = 0;
  around.other_trig = 0;
  if (formation_follower_control(&work, &spec, &view, next.decisions, 1, f->tick, out, &report,
                                 filtering ? &around : 0))
    return FORMATION_ERROR_KERNEL;
  if (!formation_within(out, 1, FORMATION_MAX_SPEED) ||
      !formation_within(out + 1, 1, FORMATION_MAX_TURN_RATE) ||
      !formation_within(next.decisions, FORMATION_DECISIONS, FORMATION_MAX_MEMORY))
    return FORMATION_ERROR_COMMAND;
  *s = next;
  command[0] = out[0];
  command[1] = out[1];
  return FORMATION_OK;
}
