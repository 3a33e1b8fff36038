/* The sampled-data rollout's step loop (followers measuring with noise and delay), around the
 * CasADi-generated formation_step that precedes it in the same translation unit.
 *
 * Rows are written in place: state (steps+1, n_state), control (steps+1, n_control), sin_gap
 * (steps+1, n_gap) and modes (steps+1, n_mode). lead is (steps, 6); desired (steps, 2F) with a
 * row stride of desired_stride doubles (0: one row); noise (steps+1, n_noise), row k the noise
 * of the measurement made at step k. A measurement at step k reads the state row k - delay
 * (its velocities from the control row k - delay, prior_velocity before the first), and the
 * velocity estimate the row window steps before that. The last row is the step function's
 * output at the final state. */
#include <stdlib.h>
#include <string.h>

static casadi_int formation_largest(casadi_int a, casadi_int b) { return a > b ? a : b; }

CASADI_SYMBOL_EXPORT int formation_rollout_sampled(long long steps, long long n_state,
    long long n_control, long long n_gap, long long n_mode, long long n_noise, long long delay,
    long long window, const double* state0, const double* lead, const double* desired,
    long long desired_stride, const double* params, double h, const double* noise,
    const double* prior_velocity, double* state, double* control, double* sin_gap,
    double* modes) {
  casadi_int n_arg, n_res, n_iw, n_w;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  double* scratch;
  double last[6];
  double span;
  long long k, m, e;
  int status = 0;
  formation_step_work(&n_arg, &n_res, &n_iw, &n_w);
  arg = malloc(sizeof(*arg) * formation_largest(n_arg, 11));
  res = malloc(sizeof(*res) * formation_largest(n_res, 4));
  iw = malloc(sizeof(*iw) * formation_largest(n_iw, 1));
  w = malloc(sizeof(*w) * formation_largest(n_w, 1));
  scratch = malloc(sizeof(*scratch) * formation_largest(n_state, 1));
  if (!arg || !res || !iw || !w || !scratch) { status = 1; goto done; }
  memcpy(state, state0, sizeof(double) * n_state);
  for (k = 0; k < 3; ++k) {
    last[2 * k] = lead[(steps - 1) * 6 + 4];
    last[2 * k + 1] = lead[(steps - 1) * 6 + 5];
  }
  for (k = 0; k <= steps; ++k) {
    m = k - delay > 0 ? k - delay : 0;
    e = m - window > 0 ? m - window : 0;
    span = (double)(m - e) * h;
    arg[0] = state + k * n_state;
    arg[1] = state + m * n_state;
    arg[2] = state + e * n_state;
    arg[3] = k - delay >= 0 && delay > 0 ? control + m * n_control : prior_velocity;
    arg[4] = noise + k * n_noise;
    arg[5] = noise + (k - window > 0 ? k - window : 0) * n_noise;
    arg[6] = &span;
    arg[7] = k < steps ? lead + k * 6 : last;
    arg[8] = desired + (k < steps ? k : steps - 1) * desired_stride;
    arg[9] = params;
    arg[10] = &h;
    res[0] = k < steps ? state + (k + 1) * n_state : scratch;
    res[1] = control + k * n_control;
    res[2] = sin_gap + k * n_gap;
    res[3] = modes + k * n_mode;
    if (formation_step(arg, res, iw, w, 0)) { status = 2; goto done; }
  }
done:
  free(arg); free(res); free(iw); free(w); free(scratch);
  return status;
}
