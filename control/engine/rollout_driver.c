/* The closed-loop rollout's step loop, around the CasADi-generated formation_step and
 * formation_controls functions that precede it in the same translation unit.
 *
 * Rows are written in place: state (steps+1, n_state), control (steps+1, n_control), sin_gap
 * (steps+1, n_gap) and modes (steps+1, n_mode). lead is (steps, 6): the leader's [v, w] at the
 * three RK4 stage times of each step; desired is (steps, 2F) with a row stride of
 * desired_stride doubles (0: the same row for every step). */
#include <stdlib.h>
#include <string.h>

static casadi_int formation_max(casadi_int a, casadi_int b) { return a > b ? a : b; }

CASADI_SYMBOL_EXPORT int formation_rollout(long long steps, long long n_state,
    long long n_control, long long n_gap, long long n_mode, const double* state0,
    const double* lead, const double* desired, long long desired_stride, const double* params,
    double h, double* state, double* control, double* sin_gap, double* modes) {
  casadi_int n_arg, n_res, n_iw, n_w, c_arg, c_res, c_iw, c_w;
  const casadi_real** arg;
  casadi_real** res;
  casadi_int* iw;
  casadi_real* w;
  long long k;
  int status = 0;
  formation_step_work(&n_arg, &n_res, &n_iw, &n_w);
  formation_controls_work(&c_arg, &c_res, &c_iw, &c_w);
  arg = malloc(sizeof(*arg) * formation_max(formation_max(n_arg, c_arg), 5));
  res = malloc(sizeof(*res) * formation_max(formation_max(n_res, c_res), 4));
  iw = malloc(sizeof(*iw) * formation_max(formation_max(n_iw, c_iw), 1));
  w = malloc(sizeof(*w) * formation_max(formation_max(n_w, c_w), 1));
  if (!arg || !res || !iw || !w) { status = 1; goto done; }
  memcpy(state, state0, sizeof(double) * n_state);
  for (k = 0; k < steps; ++k) {
    arg[0] = state + k * n_state;
    arg[1] = lead + k * 6;
    arg[2] = desired + k * desired_stride;
    arg[3] = params;
    arg[4] = &h;
    res[0] = state + (k + 1) * n_state;
    res[1] = control + k * n_control;
    res[2] = sin_gap + k * n_gap;
    res[3] = modes + k * n_mode;
    if (formation_step(arg, res, iw, w, 0)) { status = 2; goto done; }
  }
  arg[0] = state + steps * n_state;
  arg[1] = lead + (steps - 1) * 6 + 4;
  arg[2] = desired + (steps - 1) * desired_stride;
  arg[3] = params;
  res[0] = control + steps * n_control;
  res[1] = sin_gap + steps * n_gap;
  res[2] = modes + steps * n_mode;
  if (formation_controls(arg, res, iw, w, 0)) status = 2;
done:
  free(arg); free(res); free(iw); free(w);
  return status;
}
