/* The embeddable controller's public calls (formation_controller.h): one follower, one control
 * tick a call, every size and number checked before the kernels see it. */

static int formation_finite(const casadi_real* x, long long n) {
  long long i;
  for (i = 0; i < n; ++i)
    if (!(x[i] - x[i] == 0)) return 0;
  return 1;
}

static int formation_check_follower(const formation_follower* f) {
  if (!f) return FORMATION_ERROR_NULL;
  if (f->config < 0 || f->config >= FORMATION_CONFIGS) return FORMATION_ERROR_CONFIG;
  if (!(f->tick > 0) || !formation_finite(&f->tick, 1)) return FORMATION_ERROR_TICK;
  if (!formation_finite(f->gains, 3) || !(f->gains[0] > 0)) return FORMATION_ERROR_NUMBER;
  if (!formation_finite(f->own_obstacle, FORMATION_OBSTACLE)) return FORMATION_ERROR_NUMBER;
  return FORMATION_OK;
}

int formation_controller_init(const formation_follower* f, casadi_real held,
    formation_state* s) {
  long long k;
  int status = formation_check_follower(f);
  if (status != FORMATION_OK) return status;
  if (!s) return FORMATION_ERROR_NULL;
  for (k = 0; k < FORMATION_DECISIONS; ++k) s->decisions[k] = 0;
  s->decisions[FORMATION_DECISION_APPLIED_V] = FORMATION_NO_COMMAND;
  s->decisions[FORMATION_DECISION_APPLIED_W] = FORMATION_NO_COMMAND;
  if (formation_config_switches[f->config]) {
    s->decisions[FORMATION_DECISION_HELD] = held;
    s->decisions[FORMATION_DECISION_SINCE] = FORMATION_NO_RAMP;
  }
  s->sin_gap = 0;
  s->mode = 0;
  s->obstacle = -1;
  return FORMATION_OK;
}

int formation_controller_step(const formation_follower* f, formation_state* s,
    const formation_measurement* m, casadi_real command[2]) {
  formation_spec spec;
  formation_view view;
  formation_report report;
  int status = formation_check_follower(f);
  if (status != FORMATION_OK) return status;
  if (!s || !m || !command) return FORMATION_ERROR_NULL;
  if (m->obstacle_count < 0 || m->obstacle_count > FORMATION_MAX_OBSTACLES ||
      (m->obstacle_count > 0 && !m->obstacles))
    return FORMATION_ERROR_OBSTACLES;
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
  report.sin_gap = &s->sin_gap;
  report.mode = &s->mode;
  report.obstacle = &s->obstacle;
  report.used = 0;
  if (formation_follower_control(&s->work, &spec, &view, s->decisions, 1, f->tick, command,
                                 &report))
    return FORMATION_ERROR_KERNEL;
  return FORMATION_OK;
}
