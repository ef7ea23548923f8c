/* Fixed-step closed-loop rollout: a C loop around the generated RK4 step.
 *
 * Hand-written; compiled together with generated/nhtrack_rollout.c by
 * runtime/sim/rollout/ (through runtime/control/build.py's cache).  One call runs a
 * whole trajectory: no allocation per step, the state of step k+1 is written by the
 * step function straight into row k+1 of the caller's trajectory array, and
 * the loop stops at the first step whose start lies outside the controller's
 * domain (a failed margin) or whose result is not finite.
 *
 * nht_rollout_run(scheme, n_steps, x0, p, theta_plant, path_coef, ref, dt,
 *                 strict, xs, tau, margins, diag, done)
 *   scheme   0: continuous (rollout_step), 1: sampled-data (rollout_step_zoh)
 *   xs       (n_steps + 1) x NX, row k = state at t = k dt (row 0 = x0)
 *   tau      n_steps x NTAU, torques applied in step k (computed at its start)
 *   margins  (n_steps + 1) x NMARGIN, domain margins at state k
 *   diag     n_steps x n_diag (diagnostics at the start of step k) or NULL
 *   done     on return: the loop stopped at state *done; rows 0..*done of xs
 *            and margins and 0..*done-1 of tau and diag are valid
 *   returns  0: every state inside the domain (*done == n_steps);
 *            NHT_DOMAIN_BASE + i: margin i fails at state *done;
 *            NHT_NONFINITE (3): step *done gave a non-finite state or torque;
 *            -1: the step function needs more work space than provided.
 *
 * nht_rollout_run_table(scheme, n_steps, x0, p, theta_plant, table, n_int, h, period,
 *                       ref, dt, strict, xs, tau, margins, diag, done)
 *   the same loop on a tabulated path (rollout_step_poly / rollout_step_poly_zoh):
 *   table    n_int x 8: row i = c_0..c_7 of curv(i h + u) = sum_m c_m u^m, u in [0, h]
 *   period   the length of a closed path (s is taken modulo it), 0 for an open path
 *   returns  as above, or NHT_END_OF_PATH (4): state *done lies beyond the ends of
 *            an open path.
 *   Each step gets the interval that holds its starting s; a step that crosses into
 *   the next interval extrapolates that polynomial over the < dt |v1| it moves.
 *
 * The generated step functions use no static state, so threads may run
 * rollouts concurrently (the caller gives each its own arrays).
 */
#include <math.h>
#include <stdlib.h>

#include "nhtrack_rollout.h"

#define NHT_EXPORT __attribute__((visibility("default")))
/* Status codes shared with runtime/control/errors.py (Status, DOMAIN_STATUS_BASE). */
#define NHT_NONFINITE 3
#define NHT_END_OF_PATH 4
#define NHT_DOMAIN_BASE 16
#define NHT_MAX_WORK 4096

typedef int (*nht_step_fn)(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                           casadi_real* w, int mem);

/* NX: s d theta beta v1 v2 bhat chat what1 what2 (derive.rollout.STATE); NMARGIN: the
 * manifest's domain margins. nht_rollout_sizes lets the runtime check both. */
enum { NX = 10, NTAU = 2, NMARGIN = 11, N_IN = 6, N_OUT = 4, NPOLY = 9 };

static long numel(const casadi_int* sp) { return (long)(sp[0] * sp[1]); }

typedef const casadi_int* (*nht_sparsity_fn)(casadi_int i);
typedef int (*nht_work_fn)(casadi_int* sz_arg, casadi_int* sz_res, casadi_int* sz_iw,
                           casadi_int* sz_w);

/* A tabulated path (the scheme + 2 steps): n_int interval polynomials h apart. */
typedef struct {
  const casadi_real* table;
  long n_int;
  casadi_real h, period;
} nht_table;

/* Scheme codes: 0 continuous, 1 sampled data; + 2 for the tabulated-path steps. */
static nht_step_fn step_fn(int scheme) {
  switch (scheme) {
    case 0: return rollout_step;
    case 1: return rollout_step_zoh;
    case 2: return rollout_step_poly;
    default: return rollout_step_poly_zoh;
  }
}

static nht_work_fn work_fn(int scheme) {
  switch (scheme) {
    case 0: return rollout_step_work;
    case 1: return rollout_step_zoh_work;
    case 2: return rollout_step_poly_work;
    default: return rollout_step_poly_zoh_work;
  }
}

static nht_sparsity_fn sparsity_in(int scheme) {
  switch (scheme) {
    case 0: return rollout_step_sparsity_in;
    case 1: return rollout_step_zoh_sparsity_in;
    case 2: return rollout_step_poly_sparsity_in;
    default: return rollout_step_poly_zoh_sparsity_in;
  }
}

static nht_sparsity_fn sparsity_out(int scheme) {
  switch (scheme) {
    case 0: return rollout_step_sparsity_out;
    case 1: return rollout_step_zoh_sparsity_out;
    case 2: return rollout_step_poly_sparsity_out;
    default: return rollout_step_poly_zoh_sparsity_out;
  }
}

/* Sizes of inputs then outputs of the step of `scheme`, for the Python side to
 * check against the manifest; returns the number written (N_IN + N_OUT). */
NHT_EXPORT int nht_rollout_sizes(int scheme, long* sizes) {
  int i;
  for (i = 0; i < N_IN; ++i) sizes[i] = numel(sparsity_in(scheme)(i));
  for (i = 0; i < N_OUT; ++i) sizes[N_IN + i] = numel(sparsity_out(scheme)(i));
  return N_IN + N_OUT;
}

static int all_finite(const casadi_real* x, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(x[i])) return 0;
  return 1;
}

/* The first failed margin of m (status), or 0. */
static int failed_margin(const casadi_real* m, const int* strict) {
  int i;
  for (i = 0; i < NMARGIN; ++i)
    if (!(strict[i] ? m[i] > 0 : m[i] >= 0)) return NHT_DOMAIN_BASE + i;
  return 0;
}

/* The interval polynomial of s (with its s_ref) into coef[0..8]; 0, or
 * NHT_END_OF_PATH beyond the ends of an open path. */
static int table_coef(casadi_real s, const nht_table* tab, casadi_real* coef) {
  casadi_real lap = 0, local = s;
  long i;
  int m;
  if (tab->period > 0) {
    lap = floor(s / tab->period) * tab->period;
    local = s - lap;
  } else if (!(local >= -1e-9 && local <= tab->n_int * tab->h + 1e-9)) {
    return NHT_END_OF_PATH;
  }
  i = (long)(local / tab->h);
  if (i >= tab->n_int) i = tab->n_int - 1;
  if (i < 0) i = 0;
  coef[0] = lap + i * tab->h;
  for (m = 0; m < 8; ++m) coef[1 + m] = tab->table[8 * i + m];
  return 0;
}

/* The loop of both entry points: `scheme` 0-3 picks the step; the step's path input is
 * `path_coef` (a closed-form family's coefficients) or, with `tab`, the interval
 * polynomial of each step's starting s. */
static int run(int scheme, long n_steps, const casadi_real* x0, const casadi_real* p,
               const casadi_real* theta_plant, const casadi_real* path_coef,
               const nht_table* tab, const casadi_real* ref, casadi_real dt,
               const int* strict, casadi_real* xs,
               casadi_real* tau, casadi_real* margins, casadi_real* diag, long* done) {
  nht_step_fn step = step_fn(scheme);
  const long ndiag = numel(sparsity_out(scheme)(3)); /* from the generated step */
  casadi_int sz_arg, sz_res, sz_iw, sz_w;
  const casadi_real* arg[64];
  casadi_real* res[64];
  casadi_int iw[64];
  casadi_real w[NHT_MAX_WORK], scratch[NX + NTAU], coef[NPOLY];
  long k;
  int i, status;
  work_fn(scheme)(&sz_arg, &sz_res, &sz_iw, &sz_w);
  *done = 0;
  if (sz_arg > 64 || sz_res > 64 || sz_iw > 64 || sz_w > NHT_MAX_WORK) return -1;
  for (i = 0; i < NX; ++i) xs[i] = x0[i];
  arg[1] = p;
  arg[2] = theta_plant;
  arg[3] = tab ? coef : path_coef;
  arg[4] = ref;
  arg[5] = &dt;
  for (k = 0; k < n_steps; ++k) {
    *done = k;
    if (tab && (status = table_coef(xs[k * NX], tab, coef))) return status;
    arg[0] = xs + k * NX;
    res[0] = xs + (k + 1) * NX;
    res[1] = tau + k * NTAU;
    res[2] = margins + k * NMARGIN;
    res[3] = diag ? diag + k * ndiag : 0;
    step(arg, res, iw, w, 0);
    if ((status = failed_margin(res[2], strict))) return status;
    if (!all_finite(res[0], NX) || !all_finite(res[1], NTAU)) return NHT_NONFINITE;
  }
  /* The final state's margins (one more step into scratch), so that every state
   * row has its margins and a final state outside the domain is reported too. */
  *done = n_steps;
  if (tab && (status = table_coef(xs[n_steps * NX], tab, coef))) return status;
  arg[0] = xs + n_steps * NX;
  res[0] = scratch;
  res[1] = scratch + NX;
  res[2] = margins + n_steps * NMARGIN;
  res[3] = 0;
  step(arg, res, iw, w, 0);
  return failed_margin(res[2], strict);
}

NHT_EXPORT int nht_rollout_run(int scheme, long n_steps, const casadi_real* x0,
                               const casadi_real* p, const casadi_real* theta_plant,
                               const casadi_real* path_coef, const casadi_real* ref,
                               casadi_real dt, const int* strict, casadi_real* xs,
                               casadi_real* tau, casadi_real* margins, casadi_real* diag,
                               long* done) {
  return run(scheme ? 1 : 0, n_steps, x0, p, theta_plant, path_coef, 0, ref, dt, strict, xs,
             tau, margins, diag, done);
}

NHT_EXPORT int nht_rollout_run_table(int scheme, long n_steps, const casadi_real* x0,
                                     const casadi_real* p, const casadi_real* theta_plant,
                                     const casadi_real* table, long n_int, casadi_real h,
                                     casadi_real period, const casadi_real* ref,
                                     casadi_real dt, const int* strict, casadi_real* xs,
                                     casadi_real* tau, casadi_real* margins,
                                     casadi_real* diag, long* done) {
  nht_table tab;
  tab.table = table;
  tab.n_int = n_int;
  tab.h = h;
  tab.period = period;
  return run(scheme ? 3 : 2, n_steps, x0, p, theta_plant, 0, &tab, ref, dt, strict, xs, tau,
             margins, diag, done);
}
