/* A structure-of-arrays C rollout of l-psi followers, the engine's computation written by hand
 * (see rollout_references.py): each robot's cos/sin once per RK4 stage, shared with its
 * followers and its own slope; the desired bearings' cos/sin once; saturation and acceleration
 * limits only where set; poses and commands stored at every sample in the engine's layout,
 * (steps + 1, R, 3) and (steps + 1, R, 2). `order` lists the followers' robot indices, leaders
 * first; limits are [v_max, w_max, v_min, a_max, alpha_max], +-1e300 where unset. */
#include <math.h>

#define UNSET 5e299

typedef struct {
  long long robots, followers;
  const long long *order, *leader;
  const double *l_d, *alpha, *cd, *sd, *limits;
  double d;
  int saturate_v, saturate_w, rate_v, rate_w;
  double *c, *s, *v, *w, *last_v, *last_w;
} soa_problem;

static double clamp(double lo, double hi, double u) { return fmax(lo, fmin(hi, u)); }

/* Commands (into p->v, p->w) and cos/sin (into p->c, p->s) at poses (x, y, th); `limited`:
 * moved from p->last_* by at most the acceleration limits over `span`. */
static void velocity(const soa_problem* p, const double* x, const double* y, const double* th,
                     const double* lead, double span, int limited) {
  long long n, i, L;
  double *c = p->c, *s = p->s, *v = p->v, *w = p->w, d = p->d;
  for (i = 0; i < p->robots; ++i) {
    double theta = th[i]; /* read once: the compiler makes cos and sin one sincos */
    c[i] = cos(theta);
    s[i] = sin(theta);
  }
  v[0] = lead[0];
  w[0] = lead[1];
  for (n = 0; n < p->followers; ++n) {
    i = p->order[n];
    L = p->leader[i];
    double cf = c[i], sf = s[i], cl = c[L], sl = s[L];
    double rx = x[i] + d * cf - x[L], ry = y[i] + d * sf - y[L];
    double l = sqrt(rx * rx + ry * ry);
    double along = rx * cl + ry * sl, across = ry * cl - rx * sl;
    double e = atan2(p->sd[i] * along - p->cd[i] * across, p->cd[i] * along + p->sd[i] * across);
    double cg = (rx * cf + ry * sf) / l, sg = (ry * cf - rx * sf) / l;
    double a = p->alpha[2 * i] * (p->l_d[i] - l) + v[L] * (along / l);
    double b = p->alpha[2 * i + 1] * l * e - v[L] * (across / l) + l * w[L];
    v[i] = a * cg - b * sg;
    w[i] = (a * sg + b * cg) / d;
  }
  if (p->saturate_v)
    for (i = 1; i < p->robots; ++i) v[i] = clamp(p->limits[2], p->limits[0], v[i]);
  if (p->saturate_w)
    for (i = 1; i < p->robots; ++i) w[i] = clamp(-p->limits[1], p->limits[1], w[i]);
  if (limited && p->rate_v) {
    double bound = p->limits[3] * span;
    for (i = 1; i < p->robots; ++i) v[i] = clamp(p->last_v[i] - bound, p->last_v[i] + bound, v[i]);
  }
  if (limited && p->rate_w) {
    double bound = p->limits[4] * span;
    for (i = 1; i < p->robots; ++i) w[i] = clamp(p->last_w[i] - bound, p->last_w[i] + bound, w[i]);
  }
}

static void slope(const soa_problem* p, double* k) {
  long long i, r = p->robots;
  for (i = 0; i < r; ++i) {
    k[i] = p->v[i] * p->c[i];
    k[r + i] = p->v[i] * p->s[i];
    k[2 * r + i] = p->w[i];
  }
}

static void stage(long long n, const double* x, double step, const double* k, double* out) {
  long long i;
  for (i = 0; i < n; ++i) out[i] = x[i] + step * k[i];
}

static void store(const soa_problem* p, const double* x, double* pose, double* control) {
  long long i, r = p->robots;
  for (i = 0; i < r; ++i) {
    pose[3 * i] = x[i];
    pose[3 * i + 1] = x[r + i];
    pose[3 * i + 2] = x[2 * r + i];
    control[2 * i] = p->v[i];
    control[2 * i + 1] = p->w[i];
  }
}

int soa_rollout(long long steps, long long robots, const long long* order,
                const long long* leader, const double* l_d, const double* psi_d,
                const double* alpha, double d, const double* limits, const double* lead,
                double h, const double* pose0, double* pose, double* control, double* work) {
  /* work: 26 * robots doubles */
  long long r = robots, n = 3 * robots, i, k;
  double *x = work, *xs = x + n, *k1 = xs + n, *k2 = k1 + n, *k3 = k2 + n, *k4 = k3 + n;
  double *cd = k4 + n, *sd = cd + r, *c = sd + r, *s = c + r, *v = s + r, *w = v + r;
  double *last_v = w + r, *last_w = last_v + r, half = 0.5 * h, sixth = h / 6;
  soa_problem p = {r, r - 1, order, leader, l_d, alpha, cd, sd, limits, d,
                   limits[0] < UNSET || limits[2] > -UNSET, limits[1] < UNSET,
                   limits[3] < UNSET, limits[4] < UNSET, c, s, v, w, last_v, last_w};
  for (i = 0; i < r; ++i) {
    cd[i] = cos(psi_d[i]);
    sd[i] = sin(psi_d[i]);
    x[i] = pose0[3 * i];
    x[r + i] = pose0[3 * i + 1];
    x[2 * r + i] = pose0[3 * i + 2];
  }
  for (k = 0; k < steps; ++k) {
    const double* at = lead + 6 * k;
    velocity(&p, x, x + r, x + 2 * r, at, h, k > 0);
    store(&p, x, pose + n * k, control + 2 * r * k);
    for (i = 0; i < r; ++i) {
      last_v[i] = v[i];
      last_w[i] = w[i];
    }
    slope(&p, k1);
    stage(n, x, half, k1, xs);
    velocity(&p, xs, xs + r, xs + 2 * r, at + 2, half, 1);
    slope(&p, k2);
    stage(n, x, half, k2, xs);
    velocity(&p, xs, xs + r, xs + 2 * r, at + 2, half, 1);
    slope(&p, k3);
    stage(n, x, h, k3, xs);
    velocity(&p, xs, xs + r, xs + 2 * r, at + 4, h, 1);
    slope(&p, k4);
    for (i = 0; i < n; ++i) x[i] += sixth * (k1[i] + 2 * k2[i] + 2 * k3[i] + k4[i]);
  }
  velocity(&p, x, x + r, x + 2 * r, lead + 6 * (steps - 1) + 4, 0.0, steps > 0);
  store(&p, x, pose + n * steps, control + 2 * r * steps);
  return 0;
}
