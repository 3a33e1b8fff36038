/* The rollout driver: walks a formation given as index arrays and calls the generated kernels
 * (they precede it in the same translation unit) for each follower in topological order, at
 * each RK4 stage of each step. Nothing here depends on a formation: the formation is data.
 *
 * Layouts (row-major): poses (R, 3) as [x, y, theta], velocities (R, 2) as [v, w], robot 0 the
 * lead robot; a follower's decisions as in formation.control.laws.slots.Decision (each follower
 * given the most slots any of its configurations carries, formation_config_memory), obstacles as
 * its Obstacle rows, desired shapes with their rates.
 * Outputs have one row per sample (steps + 1); those that may be NULL are not kept. A follower
 * kernel returns its mode code and obstacle index as doubles; they are stored as integers. */
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

enum {
  OBSTACLE = FORMATION_OBSTACLE, DESIRED = FORMATION_DESIRED,
  NOISE = FORMATION_NOISE, PER_LEADER = FORMATION_NOISE_PER_LEADER
};

/* formation_problem and formation_outputs precede this file: they are rendered from
 * formation.control.interface.structs, as their ctypes mirrors are. */

/* The robots by square cell of a pass's poses, for the safety filter's neighbour search: a
 * cell's robots hashed into one of `buckets` lists, each in increasing robot index. */
typedef struct {
  long long *cell, *bucket, *start, *members, *found; /* (R, 2), (R,), (buckets + 1,), (R,), (R,) */
  long long buckets, low[2], high[2];
  double size, inv; /* the cell's edge (m) and its inverse; 0: no grid, every robot a candidate */
} formation_grid;

typedef struct {
  formation_scratch scratch;
  double *u, *x, *k1, *k2, *k3, *k4, *decisions, *spare;
  long long memory; /* a follower's memory slots: the most any follower's configuration has */
  double* trig; /* (R, 2) cos and sin of each robot's heading at a pass's poses (a stage's x) */
  double* apart; /* (R) the sines of trig, apart: formation_headings' */
  /* (F, 2) cos and sin of each follower's desired bearing at a stage, of the bearing `angle`
   * (F,): computed again only when it changes. */
  double *bearing, *angle;
  /* Per follower, its stage kernel's arguments and result at the stages that decide nothing:
   * pointers into x, trig, u and decisions, fixed for the rollout but for the desired shape
   * and the obstacle, which each step's deciding pass sets. */
  const casadi_real** table;
  casadi_real** outs;
  double h, tau;
  /* Whether every follower decides by its deciding stage kernel from that table (exact
   * measurements, none switching, the safety filter off): formation_direct_pass. */
  int direct;
  /* The safety filter's: every robot's last applied command (R, 2), the lead robot's (its
   * decision, as a follower's is in its decisions) and whether a sampled leader holds it
   * (the filter changed it at the last tick); this step's obstacles and a step before. */
  double* applied;
  double* others; /* (R - 1, FORMATION_OTHER): the other robots as one robot's filter senses them */
  double* other_trig; /* (R - 1, 2): their headings' cos and sin, from trig */
  formation_grid grid;
  double leader_last[2];
  int leader_held;
  const double *now, *before;
  double obstacle_span;
} formation_work;

enum { ARGS = FORMATION_STAGE_ARGS, STAGE_RESULTS = FORMATION_STAGE_RESULTS };

/* The heading of an absent leader's zero pose. */
static const double formation_no_heading[2] = {1, 0};

#define FORMATION_API __attribute__((visibility("default")))

/* Row `n` of an output, NULL where the output is not kept. */
#define FORMATION_AT(ptr, n) ((ptr) ? (ptr) + (n) : NULL)

/* What sampled followers measure: poses (delay steps old and window steps before that), the
 * velocities heard (NULL: those driven in this pass) and the noise of both measurements. */
typedef struct {
  const double *measured, *earlier, *heard, *noise, *earlier_noise;
  double span;
} formation_sample;

static int formation_sense_leader(formation_work* wk, const double* own, const double* other,
    const double* noise, const double* d, double* out) {
  formation_scratch* s = &wk->scratch;
  s->arg[FORMATION_SENSE_IN_OWN] = own;
  s->arg[FORMATION_SENSE_IN_OTHER] = other;
  s->arg[FORMATION_SENSE_IN_NOISE] = noise;
  s->arg[FORMATION_SENSE_IN_D] = d;
  s->res[FORMATION_SENSE_OUT_SEEN] = out;
  return formation_kernel_call(s, formation_kernel_sense);
}

/* A leader's pose and velocity as sampled follower j measures them in slot `slot`. */
static int formation_observe(const formation_problem* p, formation_work* wk,
    const formation_sample* s, long long j, long long slot, double* pose, double* velocity) {
  long long me = j + 1, i = p->leaders[2 * j + slot], k;
  const double* d = p->gains + 3 * j;
  const double* noise = s->noise + NOISE * j + PER_LEADER * slot;
  double before[3];
  if (formation_sense_leader(wk, s->measured + 3 * me, s->measured + 3 * i, noise, d, pose))
    return 1;
  if (p->estimate) {
    if (formation_sense_leader(wk, s->earlier + 3 * me, s->earlier + 3 * i,
                               s->earlier_noise + NOISE * j + PER_LEADER * slot, d, before))
      return 1;
    wk->scratch.arg[FORMATION_ESTIMATE_IN_NOW] = pose;
    wk->scratch.arg[FORMATION_ESTIMATE_IN_BEFORE] = before;
    wk->scratch.arg[FORMATION_ESTIMATE_IN_SPAN] = &s->span;
    wk->scratch.res[FORMATION_ESTIMATE_OUT_ESTIMATE] = velocity;
    return formation_kernel_call(&wk->scratch, formation_kernel_estimate);
  }
  for (k = 0; k < 2; ++k)
    velocity[k] = (s->heard ? s->heard[2 * i + k] : wk->u[2 * i + k]) + noise[2 + k];
  return 0;
}

/* Every robot's velocity (into wk->u) at poses x, the followers in topological order; when
 * `decide`, also their decisions, l-l determinants, modes and obstacles (otherwise the
 * kernels skip those outputs). Exact followers read their leaders in place; sampled ones what
 * they measure. */
static int formation_filtering(const formation_problem* p) {
  return p->filter[FORMATION_FILTER_ENABLED] > 0.5;
}

/* The neighbour search's grid. The slack, in cells, covers the rounding of a pose's cell
 * (a range-wide cell is that much wider than the range); cell coordinates stay exact
 * integers below BOUND. */
#define FORMATION_CELL_SLACK 1e-3
#define FORMATION_CELL_BOUND 1099511627776.0 /* 2^40 */
enum { FORMATION_GRID_ROUNDS = 4 }; /* refinements of the cell towards a few robots each */

static long long formation_cell_bucket(const formation_grid* g, long long cx, long long cy) {
  unsigned long long h = (unsigned long long)cx * 0x9E3779B97F4A7C15ULL ^
                         (unsigned long long)cy * 0xC2B2AE3D27D4EB4FULL;
  return (long long)((h ^ (h >> 29)) & (unsigned long long)(g->buckets - 1));
}

/* The robots at `poses` by cells of edge `size` into the grid (counting sort: each bucket's
 * robots in increasing index); the number of buckets used, 0 and no grid where a pose's cell
 * is not an exact integer (a pose not finite, or far out). */
static long long formation_grid_fill(formation_grid* g, long long robots, const double* poses,
    double size) {
  long long i, k, b, used = 0;
  double c;
  g->size = size;
  g->inv = 1 / size;
  memset(g->start, 0, sizeof(long long) * (size_t)(g->buckets + 1));
  for (i = 0; i < robots; ++i) {
    for (k = 0; k < 2; ++k) {
      c = floor(poses[3 * i + k] * g->inv);
      if (!(fabs(c) < FORMATION_CELL_BOUND)) { g->size = 0; return 0; }
      g->cell[2 * i + k] = (long long)c;
      if (i == 0 || g->cell[2 * i + k] < g->low[k]) g->low[k] = g->cell[2 * i + k];
      if (i == 0 || g->cell[2 * i + k] > g->high[k]) g->high[k] = g->cell[2 * i + k];
    }
    b = g->bucket[i] = formation_cell_bucket(g, g->cell[2 * i], g->cell[2 * i + 1]);
    used += g->start[b]++ == 0;
  }
  for (b = 1; b < g->buckets; ++b) g->start[b] += g->start[b - 1];
  g->start[g->buckets] = robots;
  for (i = robots - 1; i >= 0; --i) g->members[--g->start[g->bucket[i]]] = i;
  return used;
}

/* The grid of a pass's poses for the filter's neighbour search: cells of a few robots each,
 * at most a range wide (none when the poses are all at one point, or when no robot has more
 * others than a filter senses: each is then a candidate, and the filter checks the range). */
static void formation_grid_build(const formation_problem* p, formation_work* wk,
    const double* poses) {
  formation_grid* g = &wk->grid;
  double range = p->filter[FORMATION_FILTER_RANGE], lo[2], hi[2], size, fill;
  long long r = p->robots, i, k, round;
  g->size = 0;
  if (!formation_filtering(p) || r - 1 <= FORMATION_NEIGHBOURS) return;
  for (k = 0; k < 2; ++k) {
    lo[k] = hi[k] = poses[k];
    for (i = 1; i < r; ++i) {
      lo[k] = fmin(lo[k], poses[3 * i + k]);
      hi[k] = fmax(hi[k], poses[3 * i + k]);
    }
  }
  size = fmax(sqrt((hi[0] - lo[0]) * (hi[1] - lo[1]) / (double)r),
              (hi[0] - lo[0] + hi[1] - lo[1]) / (double)r);
  if (range > 0 && isfinite(range * range))
    size = fmin(size, range * (1 + 2 * FORMATION_CELL_SLACK));
  for (round = 0; round < FORMATION_GRID_ROUNDS && size > 0 && isfinite(size); ++round) {
    fill = (double)r / (double)formation_grid_fill(g, r, poses, size);
    if (!g->size || fill <= 4) return;
    size *= sqrt(2 / fill); /* as many robots per cell as a plane's at two a cell */
  }
}

/* Robot me's squared distance to robot i at `poses`, as the filter computes it. */
static double formation_reach_of(const double* poses, long long me, long long i) {
  double dx = poses[3 * i] - poses[3 * me], dy = poses[3 * i + 1] - poses[3 * me + 1];
  return dx * dx + dy * dy;
}

/* The robots but `me` in the cells `ring` cells from (cx, cy) in either axis, appended to
 * the grid's found[n...); its new count. `nearest` keeps the FORMATION_NEIGHBOURS least
 * squared distances within `reach` seen (`seen` of them). */
static long long formation_ring(formation_grid* g, const double* poses, long long me,
    long long ring, long long n, double reach, double* nearest, long long* seen) {
  long long cx = g->cell[2 * me], cy = g->cell[2 * me + 1], dx, dy, b, m, i, k;
  double q;
  for (dx = -ring; dx <= ring; ++dx) {
    if (cx + dx < g->low[0] || cx + dx > g->high[0]) continue;
    for (dy = -ring; dy <= ring; dy += (dx == -ring || dx == ring || ring == 0) ? 1 : 2 * ring) {
      if (cy + dy < g->low[1] || cy + dy > g->high[1]) continue;
      b = formation_cell_bucket(g, cx + dx, cy + dy);
      for (m = g->start[b]; m < g->start[b + 1]; ++m) {
        i = g->members[m];
        if (i == me || g->cell[2 * i] != cx + dx || g->cell[2 * i + 1] != cy + dy) continue;
        g->found[n++] = i;
        q = formation_reach_of(poses, me, i);
        if (!(q <= reach)) continue;
        if (*seen < FORMATION_NEIGHBOURS) k = (*seen)++;
        else if (q < nearest[FORMATION_NEIGHBOURS - 1]) k = FORMATION_NEIGHBOURS - 1;
        else continue;
        for (; k > 0 && nearest[k - 1] > q; --k) nearest[k] = nearest[k - 1];
        nearest[k] = q;
      }
    }
  }
  return n;
}

static int formation_index_order(const void* a, const void* b) {
  long long i = *(const long long*)a, j = *(const long long*)b;
  return (i > j) - (i < j);
}

/* Indices `found` (n) in increasing order: by insertion where they are few. */
static void formation_sort_indices(long long* found, long long n) {
  long long a, b, i;
  if (n > 32) { qsort(found, (size_t)n, sizeof(long long), formation_index_order); return; }
  for (a = 1; a < n; ++a) {
    i = found[a];
    for (b = a; b > 0 && found[b - 1] > i; --b) found[b] = found[b - 1];
    found[b] = i;
  }
}

/* The robots but `me` that robot me's filter may pick, into the grid's found (increasing
 * index, so that the filter's order among them is its order among all): the rings of cells
 * out to the range, or to where FORMATION_NEIGHBOURS within it are nearer than any robot
 * farther out; -1: every robot (no grid, or more cells than robots to look in). */
static long long formation_candidates(const formation_problem* p, formation_grid* g,
    const double* poses, long long me) {
  double range = p->filter[FORMATION_FILTER_RANGE], reach = range * range, edge;
  double nearest[FORMATION_NEIGHBOURS];
  long long n = 0, seen = 0, ring, cx, cy;
  if (!(g->size > 0)) return -1;
  cx = g->cell[2 * me];
  cy = g->cell[2 * me + 1];
  for (ring = 0;; ++ring) {
    if ((2 * ring + 1) * (2 * ring + 1) > 2 * p->robots + 16) return -1; /* cheaper: all */
    n = formation_ring(g, poses, me, ring, n, reach, nearest, &seen);
    if (cx - ring <= g->low[0] && cx + ring >= g->high[0] && cy - ring <= g->low[1] &&
        cy + ring >= g->high[1])
      break; /* every cell seen */
    if (ring == 0) continue;
    edge = ((double)ring - FORMATION_CELL_SLACK) * g->size; /* the nearest a robot unseen is */
    if (edge > range * (1 + 1e-9)) break;
    if (seen == FORMATION_NEIGHBOURS && nearest[seen - 1] < edge * edge * (1 - 1e-9)) break;
  }
  formation_sort_indices(g->found, n);
  return n;
}

/* What robot `me`'s filter senses at poses `poses` (the grid of those poses built), with
 * their headings' cos and sin `trig` (NULL: the filter computes them). */
static void formation_around(const formation_problem* p, formation_work* wk,
    const double* poses, const double* trig, long long me, formation_surroundings* around) {
  long long c, i, n = 0, k, count = formation_candidates(p, &wk->grid, poses, me);
  for (c = 0; c < (count < 0 ? p->robots : count); ++c) {
    i = count < 0 ? c : wk->grid.found[c];
    if (i == me) continue;
    for (k = 0; k < 3; ++k) wk->others[FORMATION_OTHER * n + k] = poses[3 * i + k];
    for (k = 0; k < 2; ++k) wk->others[FORMATION_OTHER * n + 3 + k] = wk->applied[2 * i + k];
    if (trig) for (k = 0; k < 2; ++k) wk->other_trig[2 * n + k] = trig[2 * i + k];
    ++n;
  }
  around->params = p->filter;
  around->pose = poses + 3 * me;
  around->others = wk->others;
  around->other_count = n;
  around->obstacles = wk->now;
  around->before = wk->before;
  around->count = p->obstacles;
  around->span = wk->obstacle_span;
  around->pose_trig = trig ? trig + 2 * me : NULL;
  around->other_trig = trig ? wk->other_trig : NULL;
}

/* The lead robot's command (into wk->u) from its plan's `lead`, filtered, `span` s after its
 * last (the poses' headings' cos and sin `trig`, NULL: none); when `decide`, it is its
 * applied command from now on. */
static int formation_lead(const formation_problem* p, formation_work* wk, const double* poses,
    const double* trig, const double* lead, double span, int decide, double* nominal,
    signed char* filtered) {
  formation_surroundings around;
  double status = 0;
  if (!formation_filtering(p)) { wk->u[0] = lead[0]; wk->u[1] = lead[1]; }
  else {
    formation_around(p, wk, poses, trig, 0, &around);
    if (formation_filter_command(&wk->scratch, p->shared, &around, lead, wk->leader_last, span,
                                 wk->u, &status))
      return 1;
  }
  if (decide) {
    wk->leader_last[0] = wk->applied[0] = wk->u[0];
    wk->leader_last[1] = wk->applied[1] = wk->u[1];
    if (nominal) { nominal[0] = lead[0]; nominal[1] = lead[1]; }
    if (filtered) *filtered = (signed char)status;
    wk->leader_held = status != 0;
  }
  return 0;
}

/* A stage kernel's poses at x (follower j's own and its leaders') with their headings' cos and
 * sin (wk->trig) and its leaders' velocities (wk->u), into its argument table t; an absent
 * leader is a zero pose heading along x. */
static void formation_stage_poses(const formation_problem* p, const formation_work* wk,
    const double* x, long long j, const casadi_real** t) {
  static const int pose[2] = {FORMATION_STAGE_IN_LEADER, FORMATION_STAGE_IN_SECOND_LEADER};
  static const int trig[2] = {FORMATION_STAGE_IN_LEADER_TRIG,
                              FORMATION_STAGE_IN_SECOND_LEADER_TRIG};
  static const int velocity[2] = {FORMATION_STAGE_IN_VELOCITY, FORMATION_STAGE_IN_SECOND_VELOCITY};
  long long slot, i, me = j + 1;
  t[FORMATION_STAGE_IN_POSE] = x + 3 * me;
  t[FORMATION_STAGE_IN_POSE_TRIG] = wk->trig + 2 * me;
  for (slot = 0; slot < 2; ++slot) {
    i = p->leaders[2 * j + slot];
    t[pose[slot]] = i < 0 ? formation_no_obstacle : x + 3 * i;
    t[trig[slot]] = i < 0 ? formation_no_heading : wk->trig + 2 * i;
    t[velocity[slot]] = i < 0 ? formation_no_obstacle : wk->u + 2 * i;
  }
}

static void formation_bearing(formation_work* wk, long long j, const double* want, double tau);
static void formation_headings(long long robots, const double* x, double* trig, double* apart);

/* Follower j's command (into wk->u) and decisions at poses x (their headings' cos and sin in
 * wk->trig) over a tick of h s, by its deciding stage kernel: for an exact follower that does
 * not switch, the safety filter off, what formation_follower_control computes. */
static int formation_direct(const formation_problem* p, formation_work* wk, const double* x,
    long long j, const double* want, double* decisions, double h, double* gap, double* code,
    double* index) {
  const double* arg[ARGS];
  double* res[FORMATION_RESULTS];
  double decided[FORMATION_DECISIONS], tau = 0;
  formation_stage_poses(p, wk, x, j, arg);
  formation_bearing(wk, j, want, tau);
  arg[FORMATION_STAGE_IN_DESIRED] = want;
  arg[FORMATION_STAGE_IN_BEARING] = wk->bearing + 2 * j;
  arg[FORMATION_STAGE_IN_GAINS] = p->gains + 3 * j;
  arg[FORMATION_STAGE_IN_OBSTACLE] = p->own_obstacle + OBSTACLE * j;
  arg[FORMATION_STAGE_IN_SHARED] = p->shared;
  arg[FORMATION_STAGE_IN_DECISIONS] = decisions + wk->memory * j;
  arg[FORMATION_STAGE_IN_H] = &h;
  arg[FORMATION_STAGE_IN_TAU] = &tau;
  res[FORMATION_OUT_COMMAND] = wk->u + 2 * (j + 1);
  res[FORMATION_OUT_SIN_GAP] = gap;
  res[FORMATION_OUT_DECIDED] = decided;
  res[FORMATION_OUT_MODE] = code;
  res[FORMATION_OUT_OBSTACLE_INDEX] = index;
  if (formation_decider_by_id(p->stage[j], arg, res, wk->scratch.iw, wk->scratch.w)) return 1;
  memcpy(decisions + wk->memory * j, decided,
         sizeof(double) * (size_t)formation_config_memory[p->kernel[j]]);
  return 0;
}

/* As formation_direct for every follower in topological order, at the poses wk->x, from the
 * stages' pointer table: wk->h and wk->tau set to this pass's h and 0, each follower's desired
 * shape set in place and its decisions read from a copy (the deciding kernel writes its
 * decisions straight into `decisions`, and a kernel's outputs may not be its inputs: at the
 * last sample `decisions` is wk->spare, a copy of wk->decisions, which is read instead); its
 * decisions, mode and obstacle kept as formation_pass keeps them. */
static int formation_direct_pass(const formation_problem* p, formation_work* wk,
    const double* wanted, double* decisions, double h, double* gap, signed char* mode,
    int* used, double* nominal, signed char* filtered) {
  const long long f = p->followers, memory = wk->memory, *order = p->order;
  const double obstacles = (double)p->obstacles;
  const double *want, *from = wk->decisions;
  double code = 0, index = -1, *mine;
  const double** arg;
  double* res[FORMATION_RESULTS];
  long long n, j, me;
  int status = 0;
  if (decisions != wk->spare) {
    memcpy(wk->spare, decisions, sizeof(double) * (size_t)(memory * f));
    from = wk->spare;
  }
  wk->h = h;
  wk->tau = 0;
  res[FORMATION_OUT_MODE] = &code;
  res[FORMATION_OUT_OBSTACLE_INDEX] = &index;
  for (n = 0; n < f && !status; ++n) {
    j = order[n];
    me = j + 1;
    want = wanted + DESIRED * j;
    mine = decisions + memory * j;
    arg = wk->table + ARGS * j;
    formation_bearing(wk, j, want, 0.0);
    arg[FORMATION_STAGE_IN_DESIRED] = want;
    arg[FORMATION_STAGE_IN_DECISIONS] = from + memory * j;
    res[FORMATION_OUT_COMMAND] = wk->u + 2 * me;
    res[FORMATION_OUT_SIN_GAP] = FORMATION_AT(gap, me);
    res[FORMATION_OUT_DECIDED] = mine;
    status = formation_decider_by_id(p->stage[j], arg, res, wk->scratch.iw, wk->scratch.w)
                 ? FORMATION_STATUS_KERNEL
                 : 0;
    arg[FORMATION_STAGE_IN_DECISIONS] = wk->decisions + memory * j;
    wk->applied[2 * me] = mine[FORMATION_DECISION_APPLIED_V];
    wk->applied[2 * me + 1] = mine[FORMATION_DECISION_APPLIED_W];
    if (nominal) { nominal[2 * me] = wk->u[2 * me]; nominal[2 * me + 1] = wk->u[2 * me + 1]; }
    /* Codes come back as doubles: range-checked before the conversion (NaN fails too). */
    if (!status &&
        (!(code >= 0 && code <= FORMATION_MODE_TRAIL) || !(index >= -1 && index < obstacles)))
      status = FORMATION_STATUS_CODE;
    if (status) break;
    mode[me] = (signed char)code;
    if (used) used[me] = (int)index;
    if (filtered) filtered[me] = 0;
  }
  wk->h = p->h;
  return status;
}

static int formation_pass(const formation_problem* p, formation_work* wk, const double* x,
    const formation_sample* s, const double* lead, const double* wanted,
    const double* obstacles, double* decisions, int decide, double h, double* gap,
    signed char* mode, int* used, double lead_span, double* nominal, signed char* filtered) {
  const double* zero = formation_no_obstacle;
  long long n, j, me, slot, i;
  double seen[6], heard[4], code = 0, index = -1, status = 0;
  const double *own, *obstacle = zero, *in[4];
  const double* poses = s ? s->measured : x;
  formation_spec spec;
  formation_view view;
  formation_report report;
  formation_surroundings around;
  spec.shared = p->shared;
  view.obstacles = obstacles;
  view.count = p->obstacles;
  report.mode = &code;
  report.obstacle = &index;
  report.used = &obstacle;
  formation_grid_build(p, wk, poses);
  /* Sampled, the measured poses' headings, for the filter (no RK4 stage reads wk->trig). */
  if (!s || formation_filtering(p)) formation_headings(p->robots, poses, wk->trig, wk->apart);
  if (formation_lead(p, wk, poses, wk->trig, lead, lead_span, decide, nominal, filtered))
    return FORMATION_STATUS_KERNEL;
  if (decide) {
    if (gap) gap[0] = 0.0;
    mode[0] = 0;
    if (used) used[0] = -1;
    if (!s && wk->direct && x == wk->x)
      return formation_direct_pass(p, wk, wanted, decisions, h, gap, mode, used, nominal,
                                   filtered);
  }
  for (n = 0; n < p->followers; ++n) {
    j = p->order[n];
    me = j + 1;
    view.desired = wanted + DESIRED * j;
    if (!s && !formation_filtering(p) && !p->switching[j]) {
      if (formation_direct(p, wk, x, j, view.desired, decisions, h, FORMATION_AT(gap, me),
                           &code, &index))
        return FORMATION_STATUS_KERNEL;
      obstacle = p->own_obstacle + OBSTACLE * j;
      if (nominal) { nominal[2 * me] = wk->u[2 * me]; nominal[2 * me + 1] = wk->u[2 * me + 1]; }
    } else {
      own = s ? s->measured + 3 * me : x + 3 * me;
      for (slot = 0; slot < 2; ++slot) {
        i = p->leaders[2 * j + slot];
        if (i < 0) {
          in[2 * slot] = zero;
          in[2 * slot + 1] = zero;
        } else if (s) {
          if (formation_observe(p, wk, s, j, slot, seen + 3 * slot, heard + 2 * slot))
            return FORMATION_STATUS_KERNEL;
          in[2 * slot] = seen + 3 * slot;
          in[2 * slot + 1] = heard + 2 * slot;
        } else {
          in[2 * slot] = x + 3 * i;
          in[2 * slot + 1] = wk->u + 2 * i;
        }
      }
      spec.kernel = p->kernel[j];
      spec.switching = p->switching[j];
      spec.gains = p->gains + 3 * j;
      spec.own_obstacle = p->own_obstacle + OBSTACLE * j;
      view.pose = own;
      view.leader[0] = in[0]; view.velocity[0] = in[1];
      view.leader[1] = in[2]; view.velocity[1] = in[3];
      report.sin_gap = FORMATION_AT(gap, me);
      report.nominal = FORMATION_AT(nominal, 2 * me);
      report.filtered = filtered ? &status : NULL;
      if (formation_filtering(p)) formation_around(p, wk, poses, wk->trig, me, &around);
      if (formation_follower_control(&wk->scratch, &spec, &view, decisions + wk->memory * j,
                                     decide, h, wk->u + 2 * me, &report,
                                     formation_filtering(p) ? &around : NULL))
        return FORMATION_STATUS_KERNEL;
    }
    if (decide) {
      wk->applied[2 * me] = decisions[wk->memory * j + FORMATION_DECISION_APPLIED_V];
      wk->applied[2 * me + 1] = decisions[wk->memory * j + FORMATION_DECISION_APPLIED_W];
    }
    if (decide) {
      /* Codes come back as doubles: range-checked before the conversion (NaN fails too). */
      if (!(code >= 0 && code <= FORMATION_MODE_TRAIL) ||
          !(index >= -1 && index < (double)p->obstacles) ||
          !(status >= 0 && status <= FORMATION_FILTER_STATUS_BRAKING))
        return FORMATION_STATUS_CODE;
      mode[me] = (signed char)code;
      if (used) used[me] = (int)index;
      if (filtered) filtered[me] = (signed char)status;
      if (!s) {
        wk->table[ARGS * j + FORMATION_STAGE_IN_DESIRED] = view.desired;
        wk->table[ARGS * j + FORMATION_STAGE_IN_OBSTACLE] = obstacle;
      }
    }
  }
  return 0;
}

#ifdef __GLIBC__
/* glibc's (a GNU extension, undeclared under -std=c99): what gcc makes of a cos and a sin. */
__attribute__((visibility("default"))) void sincos(double angle, double* sine, double* cosine);
#endif

/* Each robot's cos and sin of its heading at poses x, into trig (R, 2): with glibc, by sincos
 * straight into the table; else the sines by way of `apart` (R): stored side by side at once,
 * the sincos they become would be read back from the stack as one 16-byte load of its two
 * 8-byte stores, which stalls (no store forwarding). */
static void formation_headings(long long robots, const double* x, double* trig, double* apart) {
  long long i;
#ifdef __GLIBC__
  (void)apart;
  for (i = 0; i < robots; ++i) sincos(x[3 * i + 2], trig + 2 * i + 1, trig + 2 * i);
#else
  double theta;
  for (i = 0; i < robots; ++i) { /* theta read once: cos and sin become one sincos */
    theta = x[3 * i + 2];
    trig[2 * i] = cos(theta);
    apart[i] = sin(theta);
  }
  for (i = 0; i < robots; ++i) trig[2 * i + 1] = apart[i];
#endif
}

/* Follower j's desired bearing's cos and sin at the stage `tau` s into the step (into
 * wk->bearing), the bearing as its stage kernel computes it from its desired shape `want`. */
static void formation_bearing(formation_work* wk, long long j, const double* want, double tau) {
  double angle = want[1] + tau * want[3];
  if (memcmp(&angle, wk->angle + j, sizeof angle) == 0) return; /* by its bits: -0 is not 0 */
  wk->angle[j] = angle;
  wk->bearing[2 * j] = cos(angle);
  wk->bearing[2 * j + 1] = sin(angle);
}

/* Every robot's velocity (into wk->u) at the poses wk->x, deciding nothing: exact followers at
 * the RK4 stages after the first, from the pointer table, each robot's heading's cos and sin
 * computed once (into wk->trig) for its followers and its own slope. */
static int formation_fast_pass(const formation_problem* p, formation_work* wk,
    const double* lead) {
  const long long f = p->followers, *order = p->order, *stage = p->stage;
  const casadi_real** table = wk->table;
  casadi_real** outs = wk->outs;
  const int filtering = formation_filtering(p);
  const double tau = wk->tau;
  long long n, j;
  double status;
  formation_surroundings around;
  formation_grid_build(p, wk, wk->x);
  formation_headings(p->robots, wk->x, wk->trig, wk->apart);
  if (formation_lead(p, wk, wk->x, wk->trig, lead, tau, 0, NULL, NULL)) return 1;
  for (n = 0; n < f; ++n) { /* the kernels write wk->u alone: what the loop reads stays put */
    j = order[n];
    formation_bearing(wk, j, table[ARGS * j + FORMATION_STAGE_IN_DESIRED], tau);
    if (formation_stage_by_id(stage[j], table + ARGS * j, outs + STAGE_RESULTS * j,
                              wk->scratch.iw, wk->scratch.w)) return 1;
    if (filtering) {
      formation_around(p, wk, wk->x, wk->trig, j + 1, &around);
      if (formation_filter_command(&wk->scratch, p->shared, &around, wk->u + 2 * (j + 1),
                                   wk->decisions + wk->memory * j + FORMATION_DECISION_APPLIED_V,
                                   wk->tau, wk->u + 2 * (j + 1), &status))
        return 1;
    }
  }
  return 0;
}

static void formation_rhs(long long robots, const double* x, const double* u, double* slope) {
  long long i;
  double theta;
  for (i = 0; i < robots; ++i) { /* theta read once: cos and sin become one sincos */
    theta = x[3 * i + 2];
    slope[3 * i] = u[2 * i] * cos(theta);
    slope[3 * i + 1] = u[2 * i] * sin(theta);
    slope[3 * i + 2] = u[2 * i + 1];
  }
}

/* As formation_rhs, the headings' cos and sin given (R, 2), and the next stage's poses
 * x + step * slope (into out) in the same loop. */
static void formation_rhs_stage(long long robots, const double* trig, const double* u,
    const double* x, double step, double* slope, double* out) {
  long long i;
  double a, b, c;
  for (i = 0; i < robots; ++i) {
    a = slope[3 * i] = u[2 * i] * trig[2 * i];
    b = slope[3 * i + 1] = u[2 * i] * trig[2 * i + 1];
    c = slope[3 * i + 2] = u[2 * i + 1];
    out[3 * i] = x[3 * i] + step * a;
    out[3 * i + 1] = x[3 * i + 1] + step * b;
    out[3 * i + 2] = x[3 * i + 2] + step * c;
  }
}

/* The step's RK4 combination from x (into out and also into `again`), its last slope k4
 * computed on the way from the headings trig and commands u, as formation_combine's. */
static void formation_rhs_combine(long long robots, const formation_work* wk, const double* x,
    double h, double* out, double* again) {
  long long i, k, m;
  double sixth = h / 6, k4[3];
  const double *u = wk->u, *trig = wk->trig;
  for (i = 0; i < robots; ++i) {
    k4[0] = u[2 * i] * trig[2 * i];
    k4[1] = u[2 * i] * trig[2 * i + 1];
    k4[2] = u[2 * i + 1];
    for (k = 0; k < 3; ++k) {
      m = 3 * i + k;
      again[m] = out[m] = x[m] + sixth * (wk->k1[m] + 2 * wk->k2[m] + 2 * wk->k3[m] + k4[k]);
    }
  }
}

static void formation_stage(long long n, const double* x, double step, const double* slope,
    double* out) {
  long long i;
  for (i = 0; i < n; ++i) out[i] = x[i] + step * slope[i];
}

static void formation_combine(long long n, const formation_work* wk, const double* x, double h,
    double* out) {
  long long i;
  double sixth = h / 6;
  for (i = 0; i < n; ++i)
    out[i] = x[i] + sixth * (wk->k1[i] + 2 * wk->k2[i] + 2 * wk->k3[i] + wk->k4[i]);
}

static void formation_table(const formation_problem* p, formation_work* wk) {
  long long j;
  const casadi_real** t;
  casadi_real** o;
  for (j = 0; j < p->followers; ++j) {
    t = wk->table + ARGS * j;
    o = wk->outs + STAGE_RESULTS * j;
    formation_stage_poses(p, wk, wk->x, j, t);
    t[FORMATION_STAGE_IN_DESIRED] = p->desired + DESIRED * j;
    t[FORMATION_STAGE_IN_BEARING] = wk->bearing + 2 * j;
    t[FORMATION_STAGE_IN_GAINS] = p->gains + 3 * j;
    t[FORMATION_STAGE_IN_OBSTACLE] = p->own_obstacle + OBSTACLE * j;
    t[FORMATION_STAGE_IN_SHARED] = p->shared;
    t[FORMATION_STAGE_IN_DECISIONS] = wk->decisions + wk->memory * j;
    t[FORMATION_STAGE_IN_H] = &wk->h;
    t[FORMATION_STAGE_IN_TAU] = &wk->tau;
    wk->angle[j] = NAN;
    o[FORMATION_STAGE_OUT_COMMAND] = wk->u + 2 * (j + 1);
  }
}

static void formation_work_free(formation_work* wk) {
  if (wk) { free(wk->u); free(wk->table); free(wk->outs); free(wk->grid.cell); free(wk); }
}

static formation_work* formation_work_new(const formation_problem* p) {
  long long r = p->robots, f = p->followers, j, memory = 0;
  formation_work* wk = calloc(1, sizeof(formation_work));
  if (!wk) return NULL;
  for (j = 0; j < f; ++j)
    if (formation_config_memory[p->kernel[j]] > memory)
      memory = formation_config_memory[p->kernel[j]];
  wk->memory = memory;
  wk->u = calloc((size_t)(2 * r + 5 * 3 * r + 2 * memory * f + 2 * r + FORMATION_OTHER * r +
                          2 * r + 2 * r + r + 3 * f + 1),
                 sizeof(double));
  wk->table = calloc((size_t)(ARGS * f + 1), sizeof(*wk->table));
  wk->outs = calloc((size_t)(STAGE_RESULTS * f + 1), sizeof(*wk->outs));
  for (wk->grid.buckets = 1; wk->grid.buckets < 2 * r; wk->grid.buckets *= 2) continue;
  wk->grid.cell = calloc((size_t)(5 * r + wk->grid.buckets + 1), sizeof(long long));
  if (!wk->u || !wk->table || !wk->outs || !wk->grid.cell) {
    formation_work_free(wk);
    return NULL;
  }
  wk->grid.bucket = wk->grid.cell + 2 * r;
  wk->grid.members = wk->grid.bucket + r;
  wk->grid.found = wk->grid.members + r;
  wk->grid.start = wk->grid.found + r;
  wk->x = wk->u + 2 * r;
  wk->k1 = wk->x + 3 * r; wk->k2 = wk->k1 + 3 * r; wk->k3 = wk->k2 + 3 * r;
  wk->k4 = wk->k3 + 3 * r;
  wk->decisions = wk->k4 + 3 * r;
  wk->spare = wk->decisions + memory * f;
  wk->applied = wk->spare + memory * f;
  wk->others = wk->applied + 2 * r;
  wk->other_trig = wk->others + FORMATION_OTHER * r;
  wk->trig = wk->other_trig + 2 * r;
  wk->apart = wk->trig + 2 * r;
  wk->bearing = wk->apart + r;
  wk->angle = wk->bearing + 2 * f;
  wk->h = p->h;
  wk->direct = !formation_filtering(p);
  for (j = 0; j < f; ++j) wk->direct = wk->direct && !p->switching[j];
  memcpy(wk->decisions, p->decisions, sizeof(double) * memory * f);
  wk->leader_last[0] = wk->applied[0] = p->leader_command[0];
  wk->leader_last[1] = wk->applied[1] = p->leader_command[1];
  for (j = 0; j < f; ++j) {
    wk->applied[2 * (j + 1)] = p->decisions[wk->memory * j + FORMATION_DECISION_APPLIED_V];
    wk->applied[2 * (j + 1) + 1] = p->decisions[wk->memory * j + FORMATION_DECISION_APPLIED_W];
  }
  formation_table(p, wk);
  return wk;
}

/* Whether a sample leaves the bounds no formation comes near (formation.control.engine.
 * divergence: a pose or command not finite, farther than MAX_DISTANCE_M from the lead robot,
 * |v| above MAX_SPEED or |w| above MAX_TURN_RATE): the first robot's reason into `out`, in
 * the order formation.control.engine.divergence checks them. */
static int formation_insane(long long robots, const double* pose, const double* control,
    formation_outputs* out) {
  long long i;
  int why;
  double dx, dy, q2;
  const double near = 0.98 * FORMATION_MAX_DISTANCE * FORMATION_MAX_DISTANCE;
  for (i = 0; i < robots; ++i) {
    const double* q = pose + 3 * i;
    const double* u = control + 2 * i;
    dx = q[0] - pose[0];
    dy = q[1] - pose[1];
    q2 = dx * dx + dy * dy;
    /* Sane, as nearly every robot is: one test of them all (a NaN fails each comparison). */
    if ((fabs(q[0]) <= DBL_MAX) & (fabs(q[1]) <= DBL_MAX) & (fabs(q[2]) <= DBL_MAX) &
        (q2 < near) & (fabs(u[0]) <= FORMATION_MAX_SPEED) &
        (fabs(u[1]) <= FORMATION_MAX_TURN_RATE))
      continue;
    if (!isfinite(q[0]) || !isfinite(q[1]) || !isfinite(q[2]) || !isfinite(u[0]) ||
        !isfinite(u[1])) why = FORMATION_INSANE_NOT_FINITE;
    /* The root only near the bound: below 0.98 of its square, its root is below the bound. */
    else if (q2 >= near && sqrt(q2) > FORMATION_MAX_DISTANCE)
      why = FORMATION_INSANE_FAR;
    else if (fabs(u[0]) > FORMATION_MAX_SPEED) why = FORMATION_INSANE_FAST;
    else if (fabs(u[1]) > FORMATION_MAX_TURN_RATE) why = FORMATION_INSANE_SPINNING;
    else continue;
    out->diverged_robot = i;
    out->diverged_reason = why;
    return why;
  }
  return 0;
}

#define ROW(ptr, stride, k) ((ptr) + (stride) * (k))

/* The obstacles the filter senses at step k (the last step's past the end) and a step
 * before (at the first step obstacle_before, or the same: no velocity measured yet). */
static void formation_obstacles_at(const formation_problem* p, formation_work* wk,
    long long k) {
  long long row = k < p->steps ? k : p->steps - 1;
  wk->now = ROW(p->obstacle_rows, p->obstacle_stride, row);
  wk->before = ROW(p->obstacle_rows, p->obstacle_stride, row > 0 ? row - 1 : 0);
  wk->obstacle_span = row > 0 ? p->h : 0.0;
  if (row == 0 && p->obstacle_before) {
    wk->before = p->obstacle_before;
    wk->obstacle_span = p->h;
  }
}

/* The followers' decisions as they stand, into out->decisions (if wanted). */
static void formation_keep(const formation_problem* p, const formation_work* wk,
    formation_outputs* out) {
  if (out->decisions)
    memcpy(out->decisions, wk->decisions, sizeof(double) * wk->memory * p->followers);
}

/* Whether every row count and stride agrees with one row, or one per step. */
static int formation_rows(long long rows, long long stride, long long per_row, long long steps) {
  return (rows == 1 && stride == 0) || (rows == steps && stride == per_row);
}

/* The problem's sizes and indices, before anything is read: FORMATION_STATUS_OK or why not. */
static int formation_check(const formation_problem* p, int sampled) {
  long long f = p->followers, j, slot, i;
  if (p->size != (long long)sizeof(formation_problem)) return FORMATION_STATUS_SIZE;
  if (f < 0 || p->robots != f + 1 || p->obstacles < 0 || p->steps < 1)
    return FORMATION_STATUS_COUNT;
  if (!(p->h > 0) || !isfinite(p->h)) return FORMATION_STATUS_STEP;
  if (!formation_rows(p->desired_rows, p->desired_stride, DESIRED * f, p->steps) ||
      !formation_rows(p->obstacle_steps, p->obstacle_stride, OBSTACLE * p->obstacles, p->steps))
    return FORMATION_STATUS_ROWS;
  if (sampled && (p->delay < 0 || p->window < 0 || p->ticks < 1 ||
                  p->noise_rows != p->steps + 1))
    return FORMATION_STATUS_SAMPLING;
  for (j = 0; j < f; ++j) {
    if (p->order[j] < 0 || p->order[j] >= f || p->kernel[j] < 0 ||
        2 * p->kernel[j] + 1 >= FORMATION_KERNELS ||
        (p->switching[j] != 0 && p->switching[j] != 1) || p->stage[j] < 0 ||
        p->stage[j] >= FORMATION_STAGES || p->stage[j] / 2 != p->kernel[j])
      return FORMATION_STATUS_INDEX;
    for (slot = 0; slot < 2; ++slot) {
      i = p->leaders[2 * j + slot];
      if (i < -1 || i >= p->robots || i == j + 1) return FORMATION_STATUS_INDEX;
    }
  }
  return FORMATION_STATUS_OK;
}

FORMATION_API int formation_engine_version(void) { return FORMATION_VERSION; }

/* Exact measurements: every follower's control at every RK4 stage from the true poses. */
FORMATION_API int formation_engine_exact(const formation_problem* p,
    formation_outputs* out) {
  long long r = p->robots, n = 3 * p->robots, k, last = p->steps - 1;
  const double *wanted, *obstacles;
  double *x, *next;
  int status = formation_check(p, 0);
  formation_work* wk;
  if (status) return status;
  wk = formation_work_new(p);
  if (!wk) return FORMATION_STATUS_NO_MEMORY;
  out->samples = 0;
  out->diverged_robot = -1;
  out->diverged_reason = FORMATION_INSANE_NONE;
  memcpy(out->pose, p->pose0, sizeof(double) * n);
  for (k = 0; k < p->steps && !status; ++k) {
    x = out->pose + n * k;
    next = x + n;
    wanted = ROW(p->desired, p->desired_stride, k);
    obstacles = ROW(p->obstacle_rows, p->obstacle_stride, k);
    if (k == 0) memcpy(wk->x, x, sizeof(double) * n); /* then each step's combination's */
    formation_obstacles_at(p, wk, k);
    status = formation_pass(p, wk, wk->x, NULL, p->lead + 6 * k, wanted, obstacles,
                            wk->decisions, 1, p->h, FORMATION_AT(out->sin_gap, r * k),
                            out->mode + r * k, FORMATION_AT(out->obstacle, r * k), p->h,
                            FORMATION_AT(out->nominal, 2 * r * k),
                            FORMATION_AT(out->filtered, r * k));
    if (status) break;
    memcpy(out->control + 2 * r * k, wk->u, sizeof(double) * 2 * r);
    out->samples = k + 1;
    if (formation_insane(r, x, wk->u, out)) break;
    wk->tau = 0.5 * p->h; /* the pass's headings are of x */
    formation_rhs_stage(r, wk->trig, wk->u, x, wk->tau, wk->k1, wk->x);
    if (formation_fast_pass(p, wk, p->lead + 6 * k + 2)) status = FORMATION_STATUS_KERNEL;
    formation_rhs_stage(r, wk->trig, wk->u, x, wk->tau, wk->k2, wk->x);
    if (formation_fast_pass(p, wk, p->lead + 6 * k + 2)) status = FORMATION_STATUS_KERNEL;
    wk->tau = p->h;
    formation_rhs_stage(r, wk->trig, wk->u, x, wk->tau, wk->k3, wk->x);
    if (formation_fast_pass(p, wk, p->lead + 6 * k + 4)) status = FORMATION_STATUS_KERNEL;
    formation_rhs_combine(r, wk, x, p->h, next, wk->x);
  }
  if (!status && out->samples == p->steps) {
    memcpy(wk->spare, wk->decisions, sizeof(double) * wk->memory * p->followers);
    /* wk->x, the pointer table's poses, holds the last combination's: the last sample's */
    status = formation_pass(p, wk, wk->x, NULL, p->lead + 6 * last + 4,
                            ROW(p->desired, p->desired_stride, last),
                            ROW(p->obstacle_rows, p->obstacle_stride, last), wk->spare, 1, 0.0,
                            FORMATION_AT(out->sin_gap, r * p->steps), out->mode + r * p->steps,
                            FORMATION_AT(out->obstacle, r * p->steps), 0.0,
                            FORMATION_AT(out->nominal, 2 * r * p->steps),
                            FORMATION_AT(out->filtered, r * p->steps));
    memcpy(out->control + 2 * r * p->steps, wk->u, sizeof(double) * 2 * r);
    out->samples = p->steps + 1;
    formation_insane(r, out->pose + n * p->steps, wk->u, out);
  }
  formation_keep(p, wk, out);
  formation_work_free(wk);
  return status;
}

/* One control tick of the sampled followers at sample k: what each measures (delay steps old,
 * with noise) and the commands they apply until the next tick, decided over the tick's
 * length `tick`. */
static int formation_tick(const formation_problem* p, formation_work* wk, long long k,
    formation_sample* sample, const double* lead, double tick, formation_outputs* out) {
  long long r = p->robots, n = 3 * p->robots, last = p->steps - 1, m, e, row;
  m = k - p->delay > 0 ? k - p->delay : 0;
  e = m - p->window > 0 ? m - p->window : 0;
  row = k < p->steps ? k : last;
  sample->measured = out->pose + n * m;
  sample->earlier = out->pose + n * e;
  sample->heard = p->delay > 0 ? (k - p->delay >= 0 ? out->control + 2 * r * m
                                                     : p->prior_velocity)
                               : NULL;
  sample->noise = p->noise + NOISE * p->followers * k;
  sample->earlier_noise =
      p->noise + NOISE * p->followers * (k - p->window > 0 ? k - p->window : 0);
  sample->span = (double)(m - e) * p->h;
  formation_obstacles_at(p, wk, k);
  return formation_pass(p, wk, out->pose + n * k, sample, lead,
                        ROW(p->desired, p->desired_stride, row),
                        ROW(p->obstacle_rows, p->obstacle_stride, row), wk->decisions, 1, tick,
                        FORMATION_AT(out->sin_gap, r * k), out->mode + r * k,
                        FORMATION_AT(out->obstacle, r * k), tick,
                        FORMATION_AT(out->nominal, 2 * r * k), FORMATION_AT(out->filtered, r * k));
}

/* Sample k between control ticks: every kept series as at k - 1, the lead robot's nominal
 * command its plan's `lead`. */
static void formation_hold_row(const formation_problem* p, formation_outputs* out, long long k,
    const double* lead) {
  long long r = p->robots;
  memcpy(out->mode + r * k, out->mode + r * (k - 1), r);
  if (out->nominal) {
    memcpy(out->nominal + 2 * r * k, out->nominal + 2 * r * (k - 1), sizeof(double) * 2 * r);
    out->nominal[2 * r * k] = lead[0];
    out->nominal[2 * r * k + 1] = lead[1];
  }
  if (out->filtered) memcpy(out->filtered + r * k, out->filtered + r * (k - 1), r);
  if (out->sin_gap)
    memcpy(out->sin_gap + r * k, out->sin_gap + r * (k - 1), sizeof(double) * r);
  if (out->obstacle)
    memcpy(out->obstacle + r * k, out->obstacle + r * (k - 1), sizeof(int) * r);
}

/* A sampled lead robot's command between its ticks: its plan's `lead`, or the filtered
 * command it holds (the filter changed it at the last tick); its last applied command. */
static void formation_sampled_lead(formation_work* wk, const double* lead) {
  if (!wk->leader_held) {
    wk->leader_last[0] = wk->applied[0] = lead[0];
    wk->leader_last[1] = wk->applied[1] = lead[1];
  }
  wk->u[0] = wk->leader_last[0];
  wk->u[1] = wk->leader_last[1];
}

/* Sampled-data followers: each measures (with noise, delay steps old) at each control tick
 * (every `ticks` steps) and holds its control until the next; the lead robot's velocity
 * changes between stages. */
FORMATION_API int formation_engine_sampled(const formation_problem* p,
    formation_outputs* out) {
  long long r = p->robots, n = 3 * p->robots, k, last = p->steps - 1;
  long long ticks = p->ticks > 0 ? p->ticks : 1;
  double tick = p->h * (double)ticks;
  const double* stage[4];
  double final_lead[6], step;
  double* x;
  double** slopes;
  int status = formation_check(p, 1), s;
  formation_sample sample;
  formation_work* wk;
  double* ks[4];
  if (status) return status;
  wk = formation_work_new(p);
  if (!wk) return FORMATION_STATUS_NO_MEMORY;
  ks[0] = wk->k1; ks[1] = wk->k2; ks[2] = wk->k3; ks[3] = wk->k4;
  slopes = ks;
  out->samples = 0;
  out->diverged_robot = -1;
  out->diverged_reason = FORMATION_INSANE_NONE;
  for (s = 0; s < 3; ++s) {
    final_lead[2 * s] = p->lead[6 * last + 4];
    final_lead[2 * s + 1] = p->lead[6 * last + 5];
  }
  memcpy(out->pose, p->pose0, sizeof(double) * n);
  for (k = 0; k <= p->steps && !status; ++k) {
    if (k == p->steps) formation_keep(p, wk, out);
    stage[0] = k < p->steps ? p->lead + 6 * k : final_lead;
    if (k % ticks) { /* between ticks: every follower holds the command it last applied */
      formation_sampled_lead(wk, stage[0]);
      formation_hold_row(p, out, k, stage[0]);
    } else {
      status = formation_tick(p, wk, k, &sample, stage[0], tick, out);
      if (status) break;
    }
    x = out->pose + n * k;
    memcpy(out->control + 2 * r * k, wk->u, sizeof(double) * 2 * r);
    out->samples = k + 1;
    if (formation_insane(r, x, wk->u, out) || k == p->steps) break;
    stage[1] = stage[2] = stage[0] + 2;
    stage[3] = stage[0] + 4;
    for (s = 0; s < 4; ++s) {
      if (s > 0) formation_sampled_lead(wk, stage[s]);
      step = s == 0 ? 0.0 : (s == 3 ? p->h : 0.5 * p->h);
      if (s == 0) formation_rhs(r, x, wk->u, slopes[0]);
      else {
        formation_stage(n, x, step, slopes[s - 1], wk->x);
        formation_rhs(r, wk->x, wk->u, slopes[s]);
      }
    }
    formation_combine(n, wk, x, p->h, x + n);
  }
  if (out->samples <= p->steps) formation_keep(p, wk, out);
  formation_work_free(wk);
  return status;
}
