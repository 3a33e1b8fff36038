/* The types of one follower's control (controller.c): its kernels' work arrays, what it is,
 * what it has at a tick, what a deciding call reports. */
#ifndef FORMATION_CONTROLLER_TYPES_H
#define FORMATION_CONTROLLER_TYPES_H
/* The kernels' argument and work arrays: one per caller, so the controller keeps no globals. */
typedef struct {
  const casadi_real* arg[FORMATION_SZ_ARG];
  casadi_real* res[FORMATION_SZ_RES];
  casadi_int iw[FORMATION_SZ_IW];
  casadi_real w[FORMATION_SZ_W];
} formation_scratch;

/* What a follower is, fixed over a run. */
typedef struct {
  long long kernel;                /* its configuration's index */
  long long switching;             /* 1: switches to the obstacle law near obstacles */
  const casadi_real* gains;        /* [d, alpha1, alpha2] */
  const casadi_real* own_obstacle; /* the l-obstacle law's obstacle row */
  const casadi_real* shared;       /* the numbers every follower shares */
} formation_spec;

/* What a follower has at one tick: its pose, its leaders' poses and velocities as it knows
 * them (a zero row for an absent second leader), its desired shape and rate, the obstacles. */
typedef struct {
  const casadi_real* pose;
  const casadi_real* leader[2];
  const casadi_real* velocity[2];
  const casadi_real* desired;
  const casadi_real* obstacles; /* (count, FORMATION_OBSTACLE) */
  long long count;
} formation_view;

/* What a robot's safety filter senses (controller.c's formation_filter_command): its own
 * pose, every other robot's pose and the command it last applied (NO_COMMAND: none), and
 * the obstacles now and `span` seconds before. */
#define FORMATION_OTHER 5 /* another robot's row: [x, y, theta, v, w] */
typedef struct {
  const casadi_real* params;   /* the filter's numbers (FORMATION_FILTER_*) */
  const casadi_real* pose;     /* its own */
  const casadi_real* others;   /* (other_count, FORMATION_OTHER) */
  long long other_count;
  const casadi_real* obstacles; /* (count, FORMATION_OBSTACLE) now */
  const casadi_real* before;    /* (count, FORMATION_OBSTACLE) span seconds before */
  long long count;
  casadi_real span;
  /* The cos and sin of its own heading (2) and of the others' (other_count, 2), as the
   * caller computed them; NULL: the filter computes them. */
  const casadi_real* pose_trig;
  const casadi_real* other_trig;
} formation_surroundings;

/* What a deciding call reports besides the command (NULL: not wanted). */
typedef struct {
  casadi_real* sin_gap;
  casadi_real* mode;
  casadi_real* obstacle;
  const casadi_real** used; /* the obstacle row the law ran on */
  casadi_real* nominal;     /* [v, w] the law asked for, before the safety filter */
  casadi_real* filtered;    /* what the filter did (FORMATION_FILTER_STATUS_*) */
} formation_report;
#endif
