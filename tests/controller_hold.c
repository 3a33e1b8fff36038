/* A switching follower with the stop hold, on the obstacle law, whose leader stops: the hold
 * uses no obstacle (obstacle -1) while switching's mode stays, and the step must take the
 * state it made itself. Prints "refused N" (steps not FORMATION_OK) over every such
 * configuration. cc -std=c99 controller_hold.c formation_controller.c -lm */
#include <stdio.h>
#include <string.h>
#include "formation_controller.h"

static int refused(int config) {
  formation_follower f;
  formation_state s;
  formation_real obstacle[FORMATION_OBSTACLE] = {0.3, 0.3, 0.2, 0, 0, 0}, command[2] = {0, 0};
  formation_measurement m;
  int k, count = 0;
  memset(&f, 0, sizeof f);
  memset(&m, 0, sizeof m);
  f.config = config;
  f.gains[0] = 0.15; f.gains[1] = 1; f.gains[2] = 1;
  formation_controller_defaults(&f);
  f.tick = 0.02;
  m.leader_pose[0][0] = 1.0; /* the leader 1 m ahead, at rest */
  m.desired[0] = 1.0; m.desired[1] = 3.0;
  m.obstacles = obstacle; m.obstacle_count = 1;
  if (formation_controller_init(&f, 1.0, &s)) return 1000;
  for (k = 0; k < 200; ++k)
    if (formation_controller_step(&f, &s, &m, command) != FORMATION_OK) ++count;
  return count;
}

int main(void) {
  int total = refused(FORMATION_CONFIG_L_PSI_SWITCH_STOP) +
              refused(FORMATION_CONFIG_L_PSI_SWITCH_STOP_GUARD);
  printf("refused %d\n", total);
  return 0;
}
