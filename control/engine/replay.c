/* Replays a rollout through the exported controller: reads each tick's measurements
 * (measurements.bin: little-endian doubles, one row a tick as replay_data.h lays it out), steps
 * every follower once a tick and writes its command to commands.csv (t, robot, v, w). Built
 * for the host (`make replay`) and for a Cortex-M4F under QEMU (`make arm`, semihosting). */
#include <stdio.h>
#include "formation_controller.h"
#include "replay_data.h"

#ifndef REPLAY_IN
#define REPLAY_IN "measurements.bin"
#endif
#ifndef REPLAY_OUT
#define REPLAY_OUT "commands.csv"
#endif

enum {
  PER_FOLLOWER = 3 + 6 + 4 + FORMATION_DESIRED,
  OBSTACLE_VALUES = REPLAY_OBSTACLES * FORMATION_OBSTACLE,
  ROW = 1 + OBSTACLE_VALUES + REPLAY_FOLLOWERS * PER_FOLLOWER
};

static double row[ROW];
static casadi_real obstacles[OBSTACLE_VALUES + 1];
static formation_state state[REPLAY_FOLLOWERS];

/* Counts follower steps and, where the target has one, the time they took (replay_clock). */
#ifdef REPLAY_CLOCK
unsigned long replay_clock(void);
#define CLOCK() replay_clock()
#else
#define CLOCK() 0UL
#endif
unsigned long replay_ticks_spent = 0, replay_steps = 0;

static void load(const double* from, casadi_real* to, int n) {
  int k;
  for (k = 0; k < n; ++k) to[k] = (casadi_real)from[k];
}

static void measurement(const double* at, formation_measurement* m) {
  load(at, m->pose, 3);
  load(at + 3, m->leader_pose[0], 3);
  load(at + 6, m->leader_pose[1], 3);
  load(at + 9, m->leader_velocity[0], 2);
  load(at + 11, m->leader_velocity[1], 2);
  load(at + 13, m->desired, FORMATION_DESIRED);
  m->obstacles = obstacles;
  m->obstacle_count = REPLAY_OBSTACLES;
}

int replay(void) {
  FILE *in, *out;
  formation_measurement m;
  casadi_real command[2];
  unsigned long start;
  long tick;
  int j, status;
  in = fopen(REPLAY_IN, "rb");
  out = fopen(REPLAY_OUT, "w");
  if (!in || !out) { fprintf(stderr, "replay: cannot open %s or %s\n", REPLAY_IN, REPLAY_OUT); return 1; }
  for (j = 0; j < REPLAY_FOLLOWERS; ++j) {
    status = formation_controller_init(&replay_followers[j], replay_held[j], &state[j]);
    if (status != FORMATION_OK) { fprintf(stderr, "replay: init %d: %d\n", j, status); return 1; }
  }
  fprintf(out, "t,robot,v,w\n");
  for (tick = 0; tick < REPLAY_TICKS; ++tick) {
    if (fread(row, sizeof(double), ROW, in) != ROW) {
      fprintf(stderr, "replay: %s ends at tick %ld\n", REPLAY_IN, tick);
      return 1;
    }
    load(row + 1, obstacles, OBSTACLE_VALUES);
    for (j = 0; j < REPLAY_FOLLOWERS; ++j) {
      measurement(row + 1 + OBSTACLE_VALUES + PER_FOLLOWER * j, &m);
      start = CLOCK();
      status = formation_controller_step(&replay_followers[j], &state[j], &m, command);
      replay_ticks_spent += CLOCK() - start;
      ++replay_steps;
      if (status != FORMATION_OK) { fprintf(stderr, "replay: step %d: %d\n", j, status); return 1; }
      fprintf(out, "%.17g,%s,%.17g,%.17g\n", row[0], replay_names[j], (double)command[0],
              (double)command[1]);
    }
  }
  fclose(in);
  return fclose(out) != 0;
}

#ifndef REPLAY_NO_MAIN
int main(void) { return replay(); }
#endif
