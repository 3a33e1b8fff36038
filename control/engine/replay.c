/* Replays a rollout through the exported controller and says how far its commands are from the
 * rollout's. measurements.bin: a header (replay_data.h's REPLAY_MAGIC, REPLAY_FORMAT, the ticks,
 * followers, obstacles and values a row, the rows' CRC-32; little-endian), then one row of
 * little-endian doubles a tick: t, the obstacles, the obstacles a step before, each follower's
 * measurement (then every other robot as its filter sensed it), each follower's command in the
 * rollout. The file is checked whole before anything runs. Then every follower
 * steps once a tick; its command goes to commands.csv (t, robot, v, w) and is compared with the
 * rollout's (expected.csv holds the same numbers). Exit 0: within the bound; 1: beyond it;
 * 2: a file that cannot be read or is not this replay's, or a controller that refused. Built for
 * the host (`make replay`) and for a Cortex-M4F under QEMU (`make arm`, semihosting). */
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <string.h>
#include "formation_controller.h"
#include "replay_data.h"

#ifndef REPLAY_IN
#define REPLAY_IN "measurements.bin"
#endif
#ifndef REPLAY_OUT
#define REPLAY_OUT "commands.csv"
#endif
#ifdef REPLAY_M4F
#define REPLAY_BOUND REPLAY_BOUND_M4F
#else
#define REPLAY_BOUND REPLAY_BOUND_HOST
#endif

enum {
  MEASURED = FORMATION_MEASURED,
  NEIGHBOUR_VALUES = REPLAY_NEIGHBOURS * FORMATION_OTHER,
  PER_FOLLOWER = MEASURED + NEIGHBOUR_VALUES,
  OBSTACLE_VALUES = REPLAY_OBSTACLES * FORMATION_OBSTACLE,
  EXPECTED = 1 + 2 * OBSTACLE_VALUES + REPLAY_FOLLOWERS * PER_FOLLOWER,
  ROW = EXPECTED + 2 * REPLAY_FOLLOWERS,
  HEADER = 8 + 6 * 4
};
enum { REPLAY_WITHIN = 0, REPLAY_BEYOND = 1, REPLAY_TROUBLE = 2 };

static double row[ROW];
static casadi_real obstacles[OBSTACLE_VALUES + 1], obstacles_before[OBSTACLE_VALUES + 1];
static casadi_real neighbours[NEIGHBOUR_VALUES + 1];
static formation_state state[REPLAY_FOLLOWERS];
static unsigned long crc_table[256];

/* Counts follower steps and, where the target has one, the time they took (replay_clock). */
#ifdef REPLAY_CLOCK
unsigned long replay_clock(void);
#define CLOCK() replay_clock()
#else
#define CLOCK() 0UL
#endif
unsigned long replay_ticks_spent = 0, replay_steps = 0;

/* One line on stderr, and the exit status of trouble. */
static int trouble(const char* format, ...) {
  va_list args;
  va_start(args, format);
  fputs("replay: ", stderr);
  vfprintf(stderr, format, args);
  fputc('\n', stderr);
  va_end(args);
  return REPLAY_TROUBLE;
}

/* CRC-32 as zlib computes it (reflected, polynomial 0xEDB88320). */
static void crc_init(void) {
  unsigned long c;
  int n, k;
  for (n = 0; n < 256; ++n) {
    c = (unsigned long)n;
    for (k = 0; k < 8; ++k) c = c & 1UL ? 0xEDB88320UL ^ (c >> 1) : c >> 1;
    crc_table[n] = c;
  }
}

static unsigned long crc_update(unsigned long crc, const unsigned char* p, size_t n) {
  crc ^= 0xFFFFFFFFUL;
  while (n--) crc = crc_table[(crc ^ *p++) & 0xFFUL] ^ (crc >> 8);
  return crc ^ 0xFFFFFFFFUL;
}

static unsigned long le32(const unsigned char* b) {
  return (unsigned long)b[0] | (unsigned long)b[1] << 8 | (unsigned long)b[2] << 16 |
         (unsigned long)b[3] << 24;
}

/* REPLAY_WITHIN when `in` holds the header replay_data.h was written with, its REPLAY_TICKS
 * rows of finite numbers, their checksum (kept in `sum`), and nothing after them; else a line
 * and trouble. */
static int check(FILE* in, unsigned long* sum) {
  unsigned char head[HEADER];
  const unsigned long want[5] = {REPLAY_FORMAT, REPLAY_TICKS, REPLAY_FOLLOWERS, REPLAY_OBSTACLES,
                                 ROW};
  unsigned long got[5], crc = 0;
  long tick, bad_tick = -1;
  int k, bad_value = 0;
  if (fread(head, 1, HEADER, in) != HEADER) return trouble("%s has no header", REPLAY_IN);
  if (memcmp(head, REPLAY_MAGIC, 8) != 0)
    return trouble("%s is not a formation replay recording", REPLAY_IN);
  for (k = 0; k < 5; ++k) got[k] = le32(head + 8 + 4 * k);
  if (got[0] != want[0])
    return trouble("%s is format %lu; this replay reads format %lu", REPLAY_IN, got[0], want[0]);
  if (memcmp(got, want, sizeof got) != 0)
    return trouble("%s holds %lu ticks of %lu followers among %lu obstacles (%lu values a tick), "
                   "replay_data.h %lu of %lu among %lu (%lu): write both with one codegen",
                   REPLAY_IN, got[1], got[2], got[3], got[4], want[1], want[2], want[3], want[4]);
  for (tick = 0; tick < REPLAY_TICKS; ++tick) {
    if (fread(row, sizeof(double), ROW, in) != ROW)
      return trouble("%s ends at tick %ld of %d", REPLAY_IN, tick, REPLAY_TICKS);
    crc = crc_update(crc, (const unsigned char*)row, sizeof row);
    for (k = 0; k < ROW && bad_tick < 0; ++k)
      if (!isfinite(row[k])) { bad_tick = tick; bad_value = k; }
  }
  if (fgetc(in) != EOF) return trouble("%s runs on past its %d ticks", REPLAY_IN, REPLAY_TICKS);
  *sum = le32(head + 28);
  if (crc != *sum)
    return trouble("%s is corrupted: its rows' CRC-32 is %08lx, its header's %08lx", REPLAY_IN,
                   crc, *sum);
  if (bad_tick >= 0)
    return trouble("%s holds a non-finite number (tick %ld, value %d)", REPLAY_IN, bad_tick,
                   bad_value);
  return fseek(in, HEADER, SEEK_SET) == 0 ? REPLAY_WITHIN : trouble("cannot rewind %s", REPLAY_IN);
}

static void load(const double* from, casadi_real* to, int n) {
  int k;
  for (k = 0; k < n; ++k) to[k] = (casadi_real)from[k];
}

static void measurement(const double* at, formation_measurement* m) {
  load(at + FORMATION_MEASURED_POSE, m->pose, FORMATION_MEASURED_POSE_SIZE);
  load(at + FORMATION_MEASURED_LEADER, m->leader_pose[0], FORMATION_MEASURED_LEADER_SIZE);
  load(at + FORMATION_MEASURED_SECOND_LEADER, m->leader_pose[1],
       FORMATION_MEASURED_SECOND_LEADER_SIZE);
  load(at + FORMATION_MEASURED_VELOCITY, m->leader_velocity[0], FORMATION_MEASURED_VELOCITY_SIZE);
  load(at + FORMATION_MEASURED_SECOND_VELOCITY, m->leader_velocity[1],
       FORMATION_MEASURED_SECOND_VELOCITY_SIZE);
  load(at + FORMATION_MEASURED_DESIRED, m->desired, FORMATION_MEASURED_DESIRED_SIZE);
  load(at + MEASURED, neighbours, NEIGHBOUR_VALUES);
  m->obstacles = obstacles;
  m->obstacle_count = REPLAY_OBSTACLES;
  m->obstacles_before = obstacles_before;
  m->neighbours = neighbours;
  m->neighbour_count = REPLAY_NEIGHBOURS;
}

int replay(void) {
  FILE *in, *out;
  formation_measurement m;
  casadi_real command[2];
  double gap, largest = 0.0;
  unsigned long start, sum = 0, crc = 0;
  long tick, beyond = 0;
  int j, k, status;
  crc_init();
  in = fopen(REPLAY_IN, "rb");
  if (!in) return trouble("cannot open %s", REPLAY_IN);
  status = check(in, &sum);
  if (status != REPLAY_WITHIN) return status;
  for (j = 0; j < REPLAY_FOLLOWERS; ++j) {
    status = formation_controller_init(&replay_followers[j], replay_held[j], &state[j]);
    if (status != FORMATION_OK) return trouble("follower %d: init returned %d", j, status);
  }
  out = fopen(REPLAY_OUT, "w");
  if (!out) return trouble("cannot write %s", REPLAY_OUT);
  fprintf(out, "t,robot,v,w\n");
  for (tick = 0; tick < REPLAY_TICKS; ++tick) {
    if (fread(row, sizeof(double), ROW, in) != ROW) return trouble("cannot reread %s", REPLAY_IN);
    crc = crc_update(crc, (const unsigned char*)row, sizeof row);
    load(row + 1, obstacles, OBSTACLE_VALUES);
    load(row + 1 + OBSTACLE_VALUES, obstacles_before, OBSTACLE_VALUES);
    for (j = 0; j < REPLAY_FOLLOWERS; ++j) {
      measurement(row + 1 + 2 * OBSTACLE_VALUES + PER_FOLLOWER * j, &m);
      start = CLOCK();
      status = formation_controller_step(&replay_followers[j], &state[j], &m, command);
      replay_ticks_spent += CLOCK() - start;
      ++replay_steps;
      if (status != FORMATION_OK)
        return trouble("follower %d: step at tick %ld returned %d", j, tick, status);
      fprintf(out, "%.17g,%s,%.17g,%.17g\n", row[0], replay_names[j], (double)command[0],
              (double)command[1]);
      for (k = 0; k < 2; ++k) {
        gap = fabs((double)command[k] - row[EXPECTED + 2 * j + k]);
        if (!(gap <= REPLAY_BOUND)) ++beyond;
        if (!(gap <= largest)) largest = gap; /* a NaN command stays NaN */
      }
    }
  }
  fclose(in);
  if (fclose(out) != 0) return trouble("cannot write %s", REPLAY_OUT);
  if (crc != sum) return trouble("%s changed while it was replayed", REPLAY_IN);
  fprintf(beyond ? stderr : stdout,
          "replay: %s against expected.csv: %ld rows (%d ticks of %d followers), largest "
          "|difference| %.3g (bound %.3g)%s\n",
          REPLAY_OUT, (long)REPLAY_TICKS * REPLAY_FOLLOWERS, REPLAY_TICKS, REPLAY_FOLLOWERS,
          largest, (double)REPLAY_BOUND, beyond ? ": beyond it" : "");
  return beyond ? REPLAY_BEYOND : REPLAY_WITHIN;
}

#ifndef REPLAY_NO_MAIN
int main(void) { return replay(); }
#endif
