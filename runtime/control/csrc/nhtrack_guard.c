/* Guarded evaluation and batch loop around the generated controller functions.
 *
 * Hand-written; compiled together with generated/nhtrack_controller.c by
 * runtime/control/build.py.  Sizes, orders and function names come from
 * nhtrack_layout.h, which build.py writes from generated/manifest.json.
 *
 * nht_guarded_<h>: a CasADi-compatible external function (same signature and
 *   metadata as CasADi-generated code, loaded with casadi.external and called
 *   through Function.buffer()).  Inputs: the controller's.  Outputs: the
 *   controller's, then the domain margins, then the status (a double).
 * nht_batch_<h>: the same guard for n points, rows of C-contiguous arrays,
 *   split over nthreads POSIX threads; called once through ctypes.
 *
 * The guard, in order: every input finite (a limit parameter may also be +inf,
 * NHT_IN_INF_OK), Ts >= 0, every domain margin holds,
 * then the law, then every output finite.  Until the law runs, outputs are
 * NaN; the status says why.  The generated functions use no static state
 * (SZ_W and SZ_IW are per-call stack arrays here), so threads need no locks.
 */
#include <math.h>
#include <pthread.h>
#include <stdint.h>

#include "nhtrack_layout.h"

typedef int (*nht_fn)(const casadi_real** arg, casadi_real** res, casadi_int* iw,
                      casadi_real* w, int mem);

static const int in_size[NHT_N_IN] = NHT_IN_SIZES;
static const int in_inf_ok[NHT_N_IN_TOTAL] = NHT_IN_INF_OK;
static const int out_size[NHT_N_OUT] = NHT_OUT_SIZES;
static const int dom_arg[NHT_N_DOM_IN] = NHT_DOM_ARG_MAP;
static const int margin_strict[NHT_N_MARGIN] = NHT_MARGIN_STRICT;
static const casadi_int scalar_sparsity[3] = {1, 1, 1};

static int all_finite(const casadi_real* x, int n) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(x[i])) return 0;
  return 1;
}

/* Finite, or +inf where the layout allows it (a torque limit set to "none"). */
static int all_valid(const casadi_real* x, int n, const int* inf_ok) {
  int i;
  for (i = 0; i < n; ++i)
    if (!isfinite(x[i]) && !(inf_ok[i] && x[i] == INFINITY)) return 0;
  return 1;
}

static void fill_nan(casadi_real* x, int n) {
  int i;
  for (i = 0; i < n; ++i) x[i] = NAN;
}

/* res[0..NHT_N_OUT-1]: controller outputs, res[NHT_N_OUT]: margins. */
static int guarded(nht_fn ctrl, const casadi_real** arg, casadi_real** res) {
  const casadi_real* a[NHT_SZ_ARG];
  casadi_real* r[NHT_SZ_RES];
  casadi_int iw[NHT_SZ_IW];
  casadi_real w[NHT_SZ_W];
  int i, off = 0, status = NHT_STATUS_OK;

  for (i = 0; i < NHT_N_IN; off += in_size[i], ++i)
    if (!all_valid(arg[i], in_size[i], in_inf_ok + off)) {
      status = NHT_STATUS_NONFINITE_INPUT;
      break;
    }
  if (status == NHT_STATUS_OK && !(arg[NHT_TS_INPUT][0] >= 0)) status = NHT_STATUS_NEGATIVE_TS;

  if (status == NHT_STATUS_OK) {
    for (i = 0; i < NHT_N_DOM_IN; ++i) a[i] = arg[dom_arg[i]];
    r[0] = res[NHT_N_OUT];
    NHT_DOMAIN(a, r, iw, w, 0);
    for (i = 0; i < NHT_N_MARGIN; ++i) {
      casadi_real m = res[NHT_N_OUT][i];
      if (!(margin_strict[i] ? m > 0 : m >= 0)) {
        status = NHT_DOMAIN_STATUS_BASE + i;
        break;
      }
    }
  } else {
    fill_nan(res[NHT_N_OUT], NHT_N_MARGIN);
  }

  if (status == NHT_STATUS_OK) {
    for (i = 0; i < NHT_N_IN; ++i) a[i] = arg[i];
    for (i = 0; i < NHT_N_OUT; ++i) r[i] = res[i];
    ctrl(a, r, iw, w, 0);
    for (i = 0; i < NHT_N_OUT; ++i)
      if (!all_finite(res[i], out_size[i])) {
        status = NHT_STATUS_NONFINITE_OUTPUT;
        break;
      }
  } else {
    for (i = 0; i < NHT_N_OUT; ++i) fill_nan(res[i], out_size[i]);
  }
  return status;
}

/* Scalar entry: the CasADi external interface.  Missing (NULL) outputs are
 * written to scratch space so that the guard always sees every output. */
static int guarded_external(nht_fn ctrl, const casadi_real** arg, casadi_real** res) {
  casadi_real scratch[NHT_N_OUT_TOTAL + NHT_N_MARGIN];
  casadi_real* r[NHT_N_OUT + 1];
  int i, off = 0, status;
  for (i = 0; i < NHT_N_OUT; ++i) {
    r[i] = res[i] ? res[i] : scratch + off;
    off += out_size[i];
  }
  r[NHT_N_OUT] = res[NHT_N_OUT] ? res[NHT_N_OUT] : scratch + off;
  status = guarded(ctrl, arg, r);
  if (res[NHT_N_OUT + 1]) res[NHT_N_OUT + 1][0] = (casadi_real)status;
  return 0;
}

typedef struct {
  nht_fn ctrl;
  long begin, end;
  const casadi_real* const* in;
  const long* in_stride;
  casadi_real* const* out;
  int32_t* status;
} nht_job;

static void* run_job(void* arg) {
  const nht_job* job = (const nht_job*)arg;
  const casadi_real* a[NHT_N_IN];
  casadi_real* r[NHT_N_OUT + 1];
  long j;
  int i;
  for (j = job->begin; j < job->end; ++j) {
    for (i = 0; i < NHT_N_IN; ++i) a[i] = job->in[i] + j * job->in_stride[i];
    for (i = 0; i < NHT_N_OUT; ++i) r[i] = job->out[i] + j * out_size[i];
    r[NHT_N_OUT] = job->out[NHT_N_OUT] + j * NHT_N_MARGIN;
    job->status[j] = guarded(job->ctrl, a, r);
  }
  return 0;
}

/* in[i]: input i for point j at in[i] + j*in_stride[i] (stride 0 broadcasts);
 * out[i]: C-contiguous (n, size) for each controller output, then margins.
 * Returns the number of threads used. */
static int batch(nht_fn ctrl, long n, const casadi_real* const* in, const long* in_stride,
                 casadi_real* const* out, int32_t* status, int nthreads) {
  nht_job jobs[NHT_MAX_THREADS];
  pthread_t tid[NHT_MAX_THREADS];
  int started[NHT_MAX_THREADS];
  int t;
  if (nthreads < 1) nthreads = 1;
  if (nthreads > NHT_MAX_THREADS) nthreads = NHT_MAX_THREADS;
  if (n < (long)nthreads * NHT_MIN_POINTS_PER_THREAD) nthreads = 1;
  for (t = 0; t < nthreads; ++t) {
    jobs[t].ctrl = ctrl;
    jobs[t].begin = n * t / nthreads;
    jobs[t].end = n * (t + 1) / nthreads;
    jobs[t].in = in;
    jobs[t].in_stride = in_stride;
    jobs[t].out = out;
    jobs[t].status = status;
  }
  for (t = 1; t < nthreads; ++t) started[t] = pthread_create(&tid[t], 0, run_job, &jobs[t]) == 0;
  run_job(&jobs[0]);
  for (t = 1; t < nthreads; ++t) {
    if (started[t])
      pthread_join(tid[t], 0);
    else
      run_job(&jobs[t]); /* no thread: do its share here */
  }
  return nthreads;
}

#define NHT_DEFINE_ENTRY_POINTS(key, fn)                                                      \
  NHT_EXPORT int nht_guarded_##key(const casadi_real** arg, casadi_real** res,                \
                                   casadi_int* iw, casadi_real* w, int mem) {                  \
    (void)iw;                                                                                   \
    (void)w;                                                                                    \
    (void)mem;                                                                                  \
    return guarded_external(fn, arg, res);                                                      \
  }                                                                                             \
  NHT_EXPORT casadi_int nht_guarded_##key##_n_in(void) { return NHT_N_IN; }                   \
  NHT_EXPORT casadi_int nht_guarded_##key##_n_out(void) { return NHT_N_OUT + 2; }             \
  NHT_EXPORT const char* nht_guarded_##key##_name_in(casadi_int i) { return fn##_name_in(i); }\
  NHT_EXPORT const char* nht_guarded_##key##_name_out(casadi_int i) {                         \
    if (i < NHT_N_OUT) return fn##_name_out(i);                                                \
    if (i == NHT_N_OUT) return NHT_DOMAIN_NAME_OUT(0);                                       \
    if (i == NHT_N_OUT + 1) return "status";                                                   \
    return 0;                                                                                   \
  }                                                                                             \
  NHT_EXPORT const casadi_int* nht_guarded_##key##_sparsity_in(casadi_int i) {                \
    return fn##_sparsity_in(i);                                                                 \
  }                                                                                             \
  NHT_EXPORT const casadi_int* nht_guarded_##key##_sparsity_out(casadi_int i) {               \
    if (i < NHT_N_OUT) return fn##_sparsity_out(i);                                            \
    if (i == NHT_N_OUT) return NHT_DOMAIN_SPARSITY_OUT(0);                                   \
    if (i == NHT_N_OUT + 1) return scalar_sparsity;                                            \
    return 0;                                                                                   \
  }                                                                                             \
  NHT_EXPORT int nht_guarded_##key##_work(casadi_int* sz_arg, casadi_int* sz_res,             \
                                          casadi_int* sz_iw, casadi_int* sz_w) {               \
    if (sz_arg) *sz_arg = NHT_N_IN;                                                            \
    if (sz_res) *sz_res = NHT_N_OUT + 2;                                                       \
    if (sz_iw) *sz_iw = 0;                                                                     \
    if (sz_w) *sz_w = 0;                                                                       \
    return 0;                                                                                   \
  }                                                                                             \
  NHT_EXPORT int nht_batch_##key(long n, const casadi_real* const* in, const long* in_stride, \
                                 casadi_real* const* out, int32_t* status, int nthreads) {     \
    return batch(fn, n, in, in_stride, out, status, nthreads);                                 \
  }

NHT_FOR_EACH_CONTROLLER(NHT_DEFINE_ENTRY_POINTS)
