/* The compiled reference integrator: SUNDIALS CVODES (BDF, Newton, dense LU with the
 * generated Jacobian) over the generated closed loop of one model structure.
 *
 * Hand-written; compiled by runtime/sim/engine/_compiled.py together with the closed
 * loop's generated kernels (nht_engine_model.c) and the header that names them
 * (nht_engine_model.h).  Everything that changes from one scenario to the next (gains,
 * bounds, robot, path, speed, forces; a table path's interval polynomials) arrives as
 * arguments, so one library serves every scenario of its structure.
 *
 * One nht_engine holds a CVODES memory that is re-initialised by every run: a run is
 * a fresh solve from (t0, x0), as a new CasADi integrator call is.  Counters are read
 * after each run (CVodeReInit resets them), so they are per run by construction.
 */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_config.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>

#include "nht_engine_model.h"

#if SUNDIALS_VERSION_MAJOR < 6
#error "the engine driver needs SUNDIALS >= 6 (SUNContext)"
#endif
#if !defined(SUNDIALS_DOUBLE_PRECISION)
#error "the engine driver needs SUNDIALS built in double precision"
#endif

#ifndef NHT_EXPORT
#define NHT_EXPORT __attribute__((visibility("default")))
#endif

#define NHT_MSG 1024
#define NHT_NSTATS 8

/* Status codes besides SUNDIALS' own (negative) flags. */
#define NHT_OK 0
#define NHT_ERR_KERNEL (-1001) /* a generated kernel returned an error */
#define NHT_ERR_SETUP (-1002)  /* SUNDIALS could not be set up */

typedef struct {
    const double *p;
    const double *table; /* n_rows x NHT_TABLE_COLS, row-major, or NULL */
    long n_rows;
    double spacing, period; /* period 0: an open path (the end intervals extrapolate) */
    const casadi_real *arg[NHT_SZ_ARG];
    casadi_real *res[NHT_SZ_RES];
    casadi_int iw[NHT_SZ_IW];
    casadi_real w[NHT_SZ_W];
    double xdot[NHT_NX], tau[NHT_NTAU], sref;
    int kernel_failed;
} nht_eval;

typedef struct {
    SUNContext ctx;
    N_Vector y, yq;
    SUNMatrix A;
    SUNLinearSolver LS;
    void *cv;
    int initialised;
    nht_eval ev;
    char message[NHT_MSG];
    char warnings[NHT_MSG];
} nht_engine;

/* Bind an evaluation context to a run's parameters and path table (a run starts with
 * no failed kernel call). */
static void nht_eval_bind(nht_eval *ev, const double *p, const double *table, long n_rows,
                          double spacing, double period) {
    ev->p = p;
    ev->table = table;
    ev->n_rows = n_rows;
    ev->spacing = spacing;
    ev->period = period;
    ev->kernel_failed = 0;
}

/* The interval polynomial of a table path at s (runtime.sim.engine._geometry.table_row):
 * the row of the interval that holds s (modulo the period of a closed path) and the
 * abscissa the generated kernel subtracts from s.  floor() has a zero derivative, so
 * the generated Jacobian (row and sref fixed) is the polynomial's. */
static const double *nht_row(nht_eval *ev, double s) {
#if NHT_TABLE
    double sm = s, lap = 0.0;
    if (ev->period > 0.0) {
        lap = ev->period * floor(s / ev->period);
        sm = s - lap;
    }
    double i = floor(sm / ev->spacing);
    if (i < 0.0) i = 0.0;
    if (i > (double)(ev->n_rows - 1)) i = (double)(ev->n_rows - 1);
    ev->sref = s - (sm - i * ev->spacing);
    return ev->table + (long)i * NHT_TABLE_COLS;
#else
    (void)ev;
    (void)s;
    return NULL;
#endif
}

static void nht_args(nht_eval *ev, const double *t, const double *x) {
    ev->arg[0] = t;
    ev->arg[1] = x;
    ev->arg[2] = ev->p;
#if NHT_TABLE
    ev->arg[3] = nht_row(ev, x[NHT_S_INDEX]);
    ev->arg[4] = &ev->sref;
#endif
}

/* (t, x) -> (xdot, tau) */
static int nht_eval_rhs(nht_eval *ev, double t, const double *x, double *xdot, double *tau) {
    nht_args(ev, &t, x);
    ev->res[0] = xdot;
    ev->res[1] = tau;
    if (NHT_RHS(ev->arg, ev->res, ev->iw, ev->w, 0)) {
        ev->kernel_failed = 1;
        return -1;
    }
    return 0;
}

static int nht_f(sunrealtype t, N_Vector y, N_Vector ydot, void *ud) {
    nht_eval *ev = (nht_eval *)ud;
    return nht_eval_rhs(ev, t, N_VGetArrayPointer(y), N_VGetArrayPointer(ydot), ev->tau);
}

static int nht_fq(sunrealtype t, N_Vector y, N_Vector yqdot, void *ud) {
    nht_eval *ev = (nht_eval *)ud;
    return nht_eval_rhs(ev, t, N_VGetArrayPointer(y), ev->xdot, N_VGetArrayPointer(yqdot));
}

static int nht_jac(sunrealtype t, N_Vector y, N_Vector fy, SUNMatrix J, void *ud, N_Vector t1,
                   N_Vector t2, N_Vector t3) {
    (void)fy;
    (void)t1;
    (void)t2;
    (void)t3;
    nht_eval *ev = (nht_eval *)ud;
    nht_args(ev, &t, N_VGetArrayPointer(y));
    ev->res[0] = SUNDenseMatrix_Data(J); /* column-major NX x NX, as the kernel writes it */
    if (NHT_JAC(ev->arg, ev->res, ev->iw, ev->w, 0)) {
        ev->kernel_failed = 1;
        return -1;
    }
    return 0;
}

static void nht_append(char *buf, const char *text) {
    size_t used = strlen(buf);
    if (used + 3 >= NHT_MSG) return;
    snprintf(buf + used, NHT_MSG - used, "%s%s", used ? "; " : "", text);
}

#if SUNDIALS_VERSION_MAJOR < 7
/* SUNDIALS 6 reports errors and warnings ("t + h = t") through this handler: keep
 * them for the caller instead of printing them. */
static void nht_err(int code, const char *module, const char *function, char *msg, void *data) {
    (void)module;
    (void)function;
    nht_engine *e = (nht_engine *)data;
    nht_append(code == CV_WARNING ? e->warnings : e->message, msg);
}
#endif

NHT_EXPORT void nht_engine_free(nht_engine *e) {
    if (!e) return;
    if (e->cv) CVodeFree(&e->cv);
    if (e->LS) SUNLinSolFree(e->LS);
    if (e->A) SUNMatDestroy(e->A);
    if (e->y) N_VDestroy(e->y);
    if (e->yq) N_VDestroy(e->yq);
    if (e->ctx) SUNContext_Free(&e->ctx);
    free(e);
}

NHT_EXPORT nht_engine *nht_engine_new(void) {
    nht_engine *e = (nht_engine *)calloc(1, sizeof(nht_engine));
    if (!e) return NULL;
#if SUNDIALS_VERSION_MAJOR >= 7
    if (SUNContext_Create(SUN_COMM_NULL, &e->ctx)) goto fail;
#else
    if (SUNContext_Create(NULL, &e->ctx)) goto fail;
#endif
    e->y = N_VNew_Serial(NHT_NX, e->ctx);
    e->yq = N_VNew_Serial(NHT_NTAU, e->ctx);
    e->A = SUNDenseMatrix(NHT_NX, NHT_NX, e->ctx);
    e->cv = CVodeCreate(CV_BDF, e->ctx);
    if (!e->y || !e->yq || !e->A || !e->cv) goto fail;
    e->LS = SUNLinSol_Dense(e->y, e->A, e->ctx);
    if (!e->LS) goto fail;
    return e;
fail:
    nht_engine_free(e);
    return NULL;
}

static void nht_stats(nht_engine *e, double *stats) {
    long v[NHT_NSTATS] = {0};
    CVodeGetNumSteps(e->cv, &v[0]);
    CVodeGetNumRhsEvals(e->cv, &v[1]);
    CVodeGetNumJacEvals(e->cv, &v[2]);
    CVodeGetNumLinSolvSetups(e->cv, &v[3]);
    CVodeGetNumErrTestFails(e->cv, &v[4]);
    CVodeGetNumNonlinSolvConvFails(e->cv, &v[5]);
    CVodeGetNumNonlinSolvIters(e->cv, &v[6]);
    CVodeGetQuadNumRhsEvals(e->cv, &v[7]);
    for (int i = 0; i < NHT_NSTATS; ++i) stats[i] = (double)v[i];
}

/* Integrate from (t0, x0) to the outputs t0 + k H, k = 1..m: X (m x NX) the states,
 * Q (m x NTAU) the integral of tau from t0.  Returns 0, or SUNDIALS' flag (negative)
 * with *done the outputs computed before it, flag_name and message filled; the
 * statistics of the run in stats (NHT_NSTATS). */
NHT_EXPORT int nht_engine_run(nht_engine *e, const double *p, const double *table, long n_rows,
                              double spacing, double period, double rtol, double atol,
                              long max_steps, const double *x0, double t0, double H, long m,
                              double *X, double *Q, long *done, double *stats, char *flag_name,
                              char *message, char *warnings) {
    nht_eval_bind(&e->ev, p, table, n_rows, spacing, period);
    e->message[0] = e->warnings[0] = '\0';
    flag_name[0] = '\0';
    *done = 0;
    memcpy(N_VGetArrayPointer(e->y), x0, sizeof(double) * NHT_NX);
    N_VConst(0.0, e->yq);
    int flag;
    if (!e->initialised) {
        flag = CVodeInit(e->cv, nht_f, t0, e->y);
        if (!flag) flag = CVodeSetLinearSolver(e->cv, e->LS, e->A);
        if (!flag) flag = CVodeSetJacFn(e->cv, nht_jac);
        /* A fresh Jacobian at every linear setup (as CasADi's integrator does): it costs
         * ~3 us, and a stale one costs Newton failures and steps on the stiff robust term. */
        if (!flag) flag = CVodeSetJacEvalFrequency(e->cv, 1);
        if (!flag) flag = CVodeQuadInit(e->cv, nht_fq, e->yq);
        if (!flag) flag = CVodeSetUserData(e->cv, &e->ev);
#if SUNDIALS_VERSION_MAJOR < 7
        if (!flag) flag = CVodeSetErrHandlerFn(e->cv, nht_err, e);
#endif
        if (flag) {
            snprintf(flag_name, 64, "setup");
            snprintf(message, NHT_MSG, "SUNDIALS setup failed (%d)", flag);
            return NHT_ERR_SETUP;
        }
        e->initialised = 1;
    } else {
        flag = CVodeReInit(e->cv, t0, e->y);
        if (!flag) flag = CVodeQuadReInit(e->cv, e->yq);
        if (flag) {
            snprintf(flag_name, 64, "setup");
            snprintf(message, NHT_MSG, "SUNDIALS re-initialisation failed (%d)", flag);
            return NHT_ERR_SETUP;
        }
    }
    CVodeSStolerances(e->cv, rtol, atol);
    CVodeSetMaxNumSteps(e->cv, max_steps);
    int status = NHT_OK;
    for (long k = 1; k <= m; ++k) {
        double tret = t0;
        flag = CVode(e->cv, t0 + (double)k * H, e->y, &tret, CV_NORMAL);
        if (flag < 0) {
            status = e->ev.kernel_failed ? NHT_ERR_KERNEL : flag;
            break;
        }
        CVodeGetQuad(e->cv, &tret, e->yq);
        memcpy(X + (k - 1) * NHT_NX, N_VGetArrayPointer(e->y), sizeof(double) * NHT_NX);
        memcpy(Q + (k - 1) * NHT_NTAU, N_VGetArrayPointer(e->yq), sizeof(double) * NHT_NTAU);
        *done = k;
    }
    nht_stats(e, stats);
    if (status != NHT_OK) {
        if (status == NHT_ERR_KERNEL) {
            snprintf(flag_name, 64, "kernel");
        } else {
            char *name = CVodeGetReturnFlagName(status);
            snprintf(flag_name, 64, "%s", name ? name : "unknown");
            free(name);
        }
        double tcur = t0, hcur = 0.0;
        CVodeGetCurrentTime(e->cv, &tcur);
        CVodeGetCurrentStep(e->cv, &hcur);
        char where[128];
        snprintf(where, sizeof where, "stopped at t = %.17g s with h = %.3g s", tcur, hcur);
        nht_append(e->message, where);
    }
    memcpy(message, e->message, NHT_MSG);
    memcpy(warnings, e->warnings, NHT_MSG);
    return status;
}

/* The closed loop's measured quantities at n points (t[k], X[k]): out (n x NHT_NMEAS),
 * the kernel's outputs concatenated.  Returns 0, or the index + 1 of a failed point. */
NHT_EXPORT long nht_engine_measure(const double *p, const double *table, long n_rows,
                                   double spacing, double period, long n, const double *t,
                                   const double *X, double *out) {
    nht_eval ev;
    memset(&ev, 0, sizeof ev);
    nht_eval_bind(&ev, p, table, n_rows, spacing, period);
    static const int offsets[] = NHT_MEAS_OFFSETS;
    for (long k = 0; k < n; ++k) {
        nht_args(&ev, &t[k], X + k * NHT_NX);
        for (int j = 0; j < NHT_MEAS_N_OUT; ++j) ev.res[j] = out + k * NHT_NMEAS + offsets[j];
        if (NHT_MEAS(ev.arg, ev.res, ev.iw, ev.w, 0)) return k + 1;
    }
    return 0;
}

/* The right-hand side and the torques at n points: xdot (n x NX), tau (n x NTAU). */
NHT_EXPORT long nht_engine_rhs(const double *p, const double *table, long n_rows, double spacing,
                               double period, long n, const double *t, const double *X,
                               double *xdot, double *tau) {
    nht_eval ev;
    memset(&ev, 0, sizeof ev);
    nht_eval_bind(&ev, p, table, n_rows, spacing, period);
    for (long k = 0; k < n; ++k) {
        if (nht_eval_rhs(&ev, t[k], X + k * NHT_NX, xdot + k * NHT_NX, tau + k * NHT_NTAU))
            return k + 1;
    }
    return 0;
}

/* The SUNDIALS version compiled against (for the results' metadata). */
NHT_EXPORT const char *nht_engine_sundials_version(void) { return SUNDIALS_VERSION; }
