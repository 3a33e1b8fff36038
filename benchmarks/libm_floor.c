/* The libm calls of an RK4 rollout of a star of l-psi followers, and nothing else
 * (libm_floor.py): at each of `samples` samples, `stages` times, the cos and sin of every
 * robot's heading (read once: one sincos) and one atan2 for each follower's bearing error, on
 * arguments recorded from a real rollout, (samples, robots) each. Results go to arrays of one
 * sample's size, as a rollout's work arrays, so that no call can be left out. */
#include <math.h>

void libm_floor(long long samples, long long stages, long long robots, const double* theta,
                const double* num, const double* den, double* c, double* s, double* e) {
  long long k, n, i;
  for (k = 0; k < samples; ++k) {
    const double *t = theta + robots * k, *y = num + robots * k, *x = den + robots * k;
    for (n = 0; n < stages; ++n) {
      for (i = 0; i < robots; ++i) {
        double angle = t[i];
        c[i] = cos(angle);
        s[i] = sin(angle);
      }
      for (i = 1; i < robots; ++i) e[i] = atan2(y[i], x[i]);
    }
  }
}
