/* A hand-written C rollout of l-psi followers, for comparison with the generated one: the same
 * math (RK4; per stage each follower's law from its leader's pose and velocity, in order),
 * written directly as a skilled user would: each robot's cos/sin once per stage (its heading
 * read once: one sincos), shared with its followers and its own slope, and the desired
 * bearings' cos/sin once. Followers are given in an order where leaders come first. */
#include <math.h>

static void rates(long long robots, const double* pose, const long long* leader,
                  const double* l_d, const double* cd, const double* sd, const double* gains,
                  double d, double v0, double w0, double* c, double* s, double* u,
                  double* dpose) {
  long long i;
  for (i = 0; i < robots; ++i) {
    double theta = pose[3 * i + 2];
    c[i] = cos(theta);
    s[i] = sin(theta);
  }
  u[0] = v0;
  u[1] = w0;
  for (i = 1; i < robots; ++i) {
    const double* me = pose + 3 * i;
    long long L = leader[i];
    const double* lead = pose + 3 * L;
    double cf = c[i], sf = s[i], cl = c[L], sl = s[L];
    double rx = me[0] + d * cf - lead[0], ry = me[1] + d * sf - lead[1];
    double l = sqrt(rx * rx + ry * ry);
    double along = rx * cl + ry * sl, across = ry * cl - rx * sl;
    double e_psi = atan2(sd[i] * along - cd[i] * across, cd[i] * along + sd[i] * across);
    double cpsi = along / l, spsi = across / l;
    double cg = (rx * cf + ry * sf) / l, sg = (ry * cf - rx * sf) / l;
    double vl = u[2 * L], wl = u[2 * L + 1];
    double a = gains[2 * i] * (l_d[i] - l) + vl * cpsi;
    double b = gains[2 * i + 1] * l * e_psi - vl * spsi + l * wl;
    u[2 * i] = a * cg - b * sg;
    u[2 * i + 1] = (a * sg + b * cg) / d;
  }
  for (i = 0; i < robots; ++i) {
    dpose[3 * i] = u[2 * i] * c[i];
    dpose[3 * i + 1] = u[2 * i] * s[i];
    dpose[3 * i + 2] = u[2 * i + 1];
  }
}

int reference_rollout(long long steps, long long robots, const double* pose0,
                      const long long* leader, const double* l_d, const double* psi_d,
                      const double* gains, double d, double v0, double w0, double h,
                      double* pose, double* work) {
  /* work: 21 * robots doubles; pose: (steps + 1) * 3 * robots */
  double *k1 = work, *k2 = k1 + 3 * robots, *k3 = k2 + 3 * robots, *k4 = k3 + 3 * robots;
  double *x = k4 + 3 * robots, *u = x + 3 * robots, *c = u + 2 * robots, *s = c + robots;
  double *cd = s + robots, *sd = cd + robots;
  long long k, j, n = 3 * robots;
  for (j = 0; j < n; ++j) pose[j] = pose0[j];
  for (j = 0; j < robots; ++j) {
    cd[j] = cos(psi_d[j]);
    sd[j] = sin(psi_d[j]);
  }
  for (k = 0; k < steps; ++k) {
    const double* p = pose + k * n;
    double* next = pose + (k + 1) * n;
    rates(robots, p, leader, l_d, cd, sd, gains, d, v0, w0, c, s, u, k1);
    for (j = 0; j < n; ++j) x[j] = p[j] + 0.5 * h * k1[j];
    rates(robots, x, leader, l_d, cd, sd, gains, d, v0, w0, c, s, u, k2);
    for (j = 0; j < n; ++j) x[j] = p[j] + 0.5 * h * k2[j];
    rates(robots, x, leader, l_d, cd, sd, gains, d, v0, w0, c, s, u, k3);
    for (j = 0; j < n; ++j) x[j] = p[j] + h * k3[j];
    rates(robots, x, leader, l_d, cd, sd, gains, d, v0, w0, c, s, u, k4);
    for (j = 0; j < n; ++j) next[j] = p[j] + h / 6 * (k1[j] + 2 * k2[j] + 2 * k3[j] + k4[j]);
  }
  return 0;
}
