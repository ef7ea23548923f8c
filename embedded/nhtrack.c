/*
 * nhtrack C API: checks around the CasADi-generated controller. See nhtrack.h.
 *
 * The domain conditions are not re-implemented here: the generated domain
 * function computes the margins, and nhtrack_layout.h (written by
 * `python -m runtime.export` from generated/manifest.json) gives their order and
 * strictness. Only the finiteness checks and the parameter rules are hand-written.
 */
#include "nhtrack.h"

#include <math.h>
#include <stddef.h>

#ifdef NHTRACK_SINGLE_PRECISION
#include "nhtrack_controller_f32.h"
#define NHTRACK_R(x) x##f
#ifdef NHTRACK_H_IDENTITY
#define LAW nhtrack_controller_lin_f32
#define LAW_SZ_ARG nhtrack_controller_lin_f32_SZ_ARG
#define LAW_SZ_RES nhtrack_controller_lin_f32_SZ_RES
#define LAW_SZ_IW nhtrack_controller_lin_f32_SZ_IW
#define LAW_SZ_W nhtrack_controller_lin_f32_SZ_W
#else
#define LAW nhtrack_controller_f32
#define LAW_SZ_ARG nhtrack_controller_f32_SZ_ARG
#define LAW_SZ_RES nhtrack_controller_f32_SZ_RES
#define LAW_SZ_IW nhtrack_controller_f32_SZ_IW
#define LAW_SZ_W nhtrack_controller_f32_SZ_W
#endif
#define DOM nhtrack_controller_domain_f32
#define DOM_SZ_ARG nhtrack_controller_domain_f32_SZ_ARG
#define DOM_SZ_RES nhtrack_controller_domain_f32_SZ_RES
#define DOM_SZ_IW nhtrack_controller_domain_f32_SZ_IW
#define DOM_SZ_W nhtrack_controller_domain_f32_SZ_W
typedef casadi_real_f32 generated_real;
#else
#include "nhtrack_controller.h"
#define NHTRACK_R(x) x
#ifdef NHTRACK_H_IDENTITY
#define LAW nhtrack_controller_lin
#define LAW_SZ_ARG nhtrack_controller_lin_SZ_ARG
#define LAW_SZ_RES nhtrack_controller_lin_SZ_RES
#define LAW_SZ_IW nhtrack_controller_lin_SZ_IW
#define LAW_SZ_W nhtrack_controller_lin_SZ_W
#else
#define LAW nhtrack_controller
#define LAW_SZ_ARG nhtrack_controller_SZ_ARG
#define LAW_SZ_RES nhtrack_controller_SZ_RES
#define LAW_SZ_IW nhtrack_controller_SZ_IW
#define LAW_SZ_W nhtrack_controller_SZ_W
#endif
#define DOM nhtrack_controller_domain
#define DOM_SZ_ARG nhtrack_controller_domain_SZ_ARG
#define DOM_SZ_RES nhtrack_controller_domain_SZ_RES
#define DOM_SZ_IW nhtrack_controller_domain_SZ_IW
#define DOM_SZ_W nhtrack_controller_domain_SZ_W
typedef casadi_real generated_real;
#endif

/* C99 compile-time assertion. */
#define NHTRACK_STATIC_ASSERT(cond, name) typedef char nhtrack_assert_##name[(cond) ? 1 : -1]

/* The generated real type is the API's real type: the casts below are identities. */
NHTRACK_STATIC_ASSERT(sizeof(generated_real) == sizeof(nhtrack_real), real_type_matches);
/* Work arrays are sized from the generated constants and must hold our argument lists. */
NHTRACK_STATIC_ASSERT(LAW_SZ_ARG >= NHTRACK_N_IN && LAW_SZ_RES >= NHTRACK_N_OUT, law_work);
NHTRACK_STATIC_ASSERT(DOM_SZ_ARG >= NHTRACK_DOMAIN_N_IN && DOM_SZ_RES >= 1, domain_work);
/* The hand-written structs name every generated entry exactly once. */
NHTRACK_STATIC_ASSERT(NHTRACK_SIZE_P == 23, params_struct_complete);
NHTRACK_STATIC_ASSERT(NHTRACK_SIZE_DIAG == 19, diagnostics_struct_complete);
NHTRACK_STATIC_ASSERT(NHTRACK_N_MARGINS == 9, one_status_per_margin);
/* Status codes of the domain conditions follow the generated margin order. */
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_D_WITHIN_R == 1 + NHTRACK_MARGIN_D_WITHIN_R, st0);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_THETA_WITHIN_HALF_PI == 1 + NHTRACK_MARGIN_THETA_WITHIN_HALF_PI,
                      st1);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_BETA_WITHIN_HALF_PI == 1 + NHTRACK_MARGIN_BETA_WITHIN_HALF_PI,
                      st2);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_ONE_MINUS_CURV_D_POSITIVE
                      == 1 + NHTRACK_MARGIN_ONE_MINUS_CURV_D_POSITIVE, st3);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_V1_REF_AT_LEAST_EPS_V == 1 + NHTRACK_MARGIN_V1_REF_AT_LEAST_EPS_V,
                      st4);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_BHAT_ABOVE_B_L == 1 + NHTRACK_MARGIN_BHAT_ABOVE_B_L, st5);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_BHAT_BELOW_B_U == 1 + NHTRACK_MARGIN_BHAT_BELOW_B_U, st6);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_CHAT_ABOVE_C_L == 1 + NHTRACK_MARGIN_CHAT_ABOVE_C_L, st7);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_CHAT_BELOW_C_U == 1 + NHTRACK_MARGIN_CHAT_BELOW_C_U, st8);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_NONFINITE_INPUT == 1 + NHTRACK_N_MARGINS, st9);

/* Is margin i one of the estimate-interval conditions (state, not measurement)? */
static int is_estimate_margin(int i)
{
    return i == NHTRACK_MARGIN_BHAT_ABOVE_B_L || i == NHTRACK_MARGIN_BHAT_BELOW_B_U
        || i == NHTRACK_MARGIN_CHAT_ABOVE_C_L || i == NHTRACK_MARGIN_CHAT_BELOW_C_U;
}

static int all_finite(const nhtrack_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!isfinite(x[i])) {
            return 0;
        }
    }
    return 1;
}

/* Index of the first NaN or Inf in x[0..n-1], or n if there is none. */
static int first_nonfinite(const nhtrack_real *x, int n)
{
    int i = 0;
    while (i < n && isfinite(x[i])) {
        ++i;
    }
    return i;
}

static void pack_params(const nhtrack_params *prm, nhtrack_real p[NHTRACK_SIZE_P])
{
    p[NHTRACK_P_K2] = prm->k2;
    p[NHTRACK_P_K3] = prm->k3;
    p[NHTRACK_P_K4] = prm->k4;
    p[NHTRACK_P_KP11] = prm->kp11;
    p[NHTRACK_P_KP12] = prm->kp12;
    p[NHTRACK_P_KP22] = prm->kp22;
    p[NHTRACK_P_GAMMA1] = prm->gamma1;
    p[NHTRACK_P_GAMMA2] = prm->gamma2;
    p[NHTRACK_P_DELTA1] = prm->delta1;
    p[NHTRACK_P_DELTA2] = prm->delta2;
    p[NHTRACK_P_B0] = prm->b0;
    p[NHTRACK_P_C0] = prm->c0;
    p[NHTRACK_P_L_MIN] = prm->l_min;
    p[NHTRACK_P_L_MAX] = prm->l_max;
    p[NHTRACK_P_R_MIN] = prm->r_min;
    p[NHTRACK_P_R_MAX] = prm->r_max;
    p[NHTRACK_P_R] = prm->R;
    p[NHTRACK_P_EPS_V] = prm->eps_v;
    p[NHTRACK_P_LAMBDA_PAPER] = prm->lambda_paper;
    p[NHTRACK_P_M_MAX] = prm->m_max;
    p[NHTRACK_P_I_MAX] = prm->I_max;
    p[NHTRACK_P_IS_MAX] = prm->Is_max;
    p[NHTRACK_P_G_SLOPE_MAX] = prm->g_slope_max;
}

static void unpack_diag(const nhtrack_real g[NHTRACK_SIZE_DIAG], nhtrack_diagnostics *d)
{
    d->z2 = g[NHTRACK_DIAG_Z2];
    d->z3 = g[NHTRACK_DIAG_Z3];
    d->z4 = g[NHTRACK_DIAG_Z4];
    d->alpha5 = g[NHTRACK_DIAG_ALPHA5];
    d->u1 = g[NHTRACK_DIAG_U1];
    d->u_tilde1 = g[NHTRACK_DIAG_U_TILDE1];
    d->u_tilde2 = g[NHTRACK_DIAG_U_TILDE2];
    d->chi = g[NHTRACK_DIAG_CHI];
    d->V_known = g[NHTRACK_DIAG_V_KNOWN];
    d->Pi = g[NHTRACK_DIAG_PI];
    d->zeta2 = g[NHTRACK_DIAG_ZETA2];
    d->Lambda1 = g[NHTRACK_DIAG_LAMBDA1];
    d->Lambda2 = g[NHTRACK_DIAG_LAMBDA2];
    d->Delta1 = g[NHTRACK_DIAG_DELTA1];
    d->Delta2 = g[NHTRACK_DIAG_DELTA2];
    d->eta_dot_bound = g[NHTRACK_DIAG_ETA_DOT_BOUND];
    d->psi_dot_bound = g[NHTRACK_DIAG_PSI_DOT_BOUND];
    d->bhat_cut = g[NHTRACK_DIAG_BHAT_CUT];
    d->chat_cut = g[NHTRACK_DIAG_CHAT_CUT];
}

/* Safe output: zero torques and rates, estimates held, diagnostics zero. */
static void safe_output(nhtrack_output *out, const nhtrack_state *state, int keep_margins)
{
    const nhtrack_real zero = NHTRACK_R(0.0);
    nhtrack_diagnostics d0;
    int i;
    d0.z2 = d0.z3 = d0.z4 = d0.alpha5 = d0.u1 = d0.u_tilde1 = d0.u_tilde2 = zero;
    d0.chi = d0.V_known = d0.Pi = d0.zeta2 = d0.Lambda1 = d0.Lambda2 = zero;
    d0.Delta1 = d0.Delta2 = d0.eta_dot_bound = d0.psi_dot_bound = zero;
    d0.bhat_cut = d0.chat_cut = zero;
    out->tau1 = out->tau2 = zero;
    out->bhat_dot = out->chat_dot = zero;
    out->bhat_next = state != NULL ? state->bhat : zero;
    out->chat_next = state != NULL ? state->chat : zero;
    out->diag = d0;
    if (!keep_margins) {
        for (i = 0; i < NHTRACK_N_MARGINS; ++i) {
            out->margin[i] = zero;
        }
    }
}

/* The message for a NaN or Inf parameter: its name and its allowed range. */
static const char *const nonfinite_why[NHTRACK_SIZE_P] = {
    [NHTRACK_P_K2] = "k2 is not finite (must be > 0)",
    [NHTRACK_P_K3] = "k3 is not finite (must be > 0)",
    [NHTRACK_P_K4] = "k4 is not finite (must be > 0)",
    [NHTRACK_P_KP11] = "kp11 is not finite (Kp must be positive definite)",
    [NHTRACK_P_KP12] = "kp12 is not finite (Kp must be positive definite)",
    [NHTRACK_P_KP22] = "kp22 is not finite (Kp must be positive definite)",
    [NHTRACK_P_GAMMA1] = "gamma1 is not finite (must be > 0)",
    [NHTRACK_P_GAMMA2] = "gamma2 is not finite (must be > 0)",
    [NHTRACK_P_DELTA1] = "delta1 is not finite (must be > 0)",
    [NHTRACK_P_DELTA2] = "delta2 is not finite (must be > 0)",
    [NHTRACK_P_B0] = "b0 is not finite (must lie in [1/l_max, 1/l_min])",
    [NHTRACK_P_C0] = "c0 is not finite (must lie in [1/r_max, 1/r_min])",
    [NHTRACK_P_L_MIN] = "l_min is not finite (must satisfy 0 < l_min <= l_max)",
    [NHTRACK_P_L_MAX] = "l_max is not finite (must satisfy 0 < l_min <= l_max)",
    [NHTRACK_P_R_MIN] = "r_min is not finite (must satisfy 0 < r_min <= r_max)",
    [NHTRACK_P_R_MAX] = "r_max is not finite (must satisfy 0 < r_min <= r_max)",
    [NHTRACK_P_R] = "R is not finite (must be > 0)",
    [NHTRACK_P_EPS_V] = "eps_v is not finite (must be > 0)",
    [NHTRACK_P_LAMBDA_PAPER] = "lambda_paper is not finite (must lie in [0, 1])",
    [NHTRACK_P_M_MAX] = "m_max is not finite (must be >= 0)",
    [NHTRACK_P_I_MAX] = "I_max is not finite (must be >= 0)",
    [NHTRACK_P_IS_MAX] = "Is_max is not finite (must be >= 0)",
    [NHTRACK_P_G_SLOPE_MAX] = "g_slope_max is not finite (must be >= 0)",
};

nhtrack_status nhtrack_validate(const nhtrack_params *prm, const char **why)
{
    const char *bad = NULL;
    nhtrack_real p[NHTRACK_SIZE_P];
    int i;
    if (prm == NULL) {
        if (why != NULL) {
            *why = "params is NULL";
        }
        return NHTRACK_ERR_NULL_POINTER;
    }
    pack_params(prm, p);
    i = first_nonfinite(p, NHTRACK_SIZE_P);
    /* The negated comparisons also reject NaN. */
    if (i < NHTRACK_SIZE_P) {
        bad = nonfinite_why[i];
    } else if (!(prm->k2 > 0 && prm->k3 > 0 && prm->k4 > 0)) {
        bad = "k2, k3, k4 must be > 0";
    } else if (!(prm->kp11 > 0 && prm->kp11 * prm->kp22 - prm->kp12 * prm->kp12 > 0)) {
        bad = "Kp must be positive definite: kp11 > 0 and kp11*kp22 - kp12^2 > 0";
    } else if (!(prm->gamma1 > 0 && prm->gamma2 > 0)) {
        bad = "gamma1, gamma2 must be > 0";
    } else if (!(prm->delta1 > 0 && prm->delta2 > 0)) {
        bad = "delta1, delta2 must be > 0";
    } else if (!(prm->l_min > 0 && prm->l_min <= prm->l_max)) {
        bad = "wheelbase bounds must satisfy 0 < l_min <= l_max";
    } else if (!isfinite(NHTRACK_R(1.0) / prm->l_min)) {
        /* A subnormal l_min passes > 0, but b_u = 1/l_min would be inf. */
        bad = "l_min too small: 1/l_min (the bound b_u of bhat) must be finite";
    } else if (!(prm->r_min > 0 && prm->r_min <= prm->r_max)) {
        bad = "wheel radius bounds must satisfy 0 < r_min <= r_max";
    } else if (!isfinite(NHTRACK_R(1.0) / prm->r_min)) {
        bad = "r_min too small: 1/r_min (the bound c_u of chat) must be finite";
    } else if (!(prm->b0 >= NHTRACK_R(1.0) / prm->l_max
                 && prm->b0 <= NHTRACK_R(1.0) / prm->l_min)) {
        bad = "b0 must lie in [1/l_max, 1/l_min]";
    } else if (!(prm->c0 >= NHTRACK_R(1.0) / prm->r_max
                 && prm->c0 <= NHTRACK_R(1.0) / prm->r_min)) {
        bad = "c0 must lie in [1/r_max, 1/r_min]";
    } else if (!(prm->R > 0)) {
        bad = "R must be > 0";
    } else if (!(prm->eps_v > 0)) {
        bad = "eps_v must be > 0";
    } else if (!(prm->lambda_paper >= 0 && prm->lambda_paper <= 1)) {
        bad = "lambda_paper must lie in [0, 1]";
    } else if (!(prm->m_max >= 0 && prm->I_max >= 0 && prm->Is_max >= 0
                 && prm->g_slope_max >= 0)) {
        bad = "m_max, I_max, Is_max, g_slope_max must be >= 0";
    }
    if (why != NULL) {
        *why = bad;
    }
    return bad == NULL ? NHTRACK_OK : NHTRACK_ERR_INVALID_PARAMS;
}

nhtrack_status nhtrack_init(nhtrack_state *state, const nhtrack_params *params)
{
    nhtrack_status st;
    if (state == NULL) {
        return NHTRACK_ERR_NULL_POINTER;
    }
    st = nhtrack_validate(params, NULL);
    if (st != NHTRACK_OK) {
        return st;
    }
    state->bhat = params->b0;
    state->chat = params->c0;
    return NHTRACK_OK;
}

/* The common body of step and evaluate. `enforce_estimates`: check margins 5-8. */
static nhtrack_status run_law(const nhtrack_state *est, const nhtrack_params *prm,
                              const nhtrack_measurement *meas, const nhtrack_reference *ref,
                              const nhtrack_path_sample *path, nhtrack_real Ts,
                              int enforce_estimates, nhtrack_output *out)
{
    nhtrack_real q[NHTRACK_SIZE_Q], v[NHTRACK_SIZE_V], e[NHTRACK_SIZE_EST];
    nhtrack_real r[NHTRACK_SIZE_REF], c[NHTRACK_SIZE_PATH], p[NHTRACK_SIZE_P];
    nhtrack_real tau[NHTRACK_SIZE_TAU], est_dot[NHTRACK_SIZE_EST_DOT];
    nhtrack_real est_next[NHTRACK_SIZE_EST_NEXT], diag[NHTRACK_SIZE_DIAG];
    const generated_real *arg[LAW_SZ_ARG > DOM_SZ_ARG ? LAW_SZ_ARG : DOM_SZ_ARG];
    generated_real *res[LAW_SZ_RES > DOM_SZ_RES ? LAW_SZ_RES : DOM_SZ_RES];
    /* CasADi work vectors, sized by the generated constants (+1: no zero-length arrays). */
    casadi_int iw[(LAW_SZ_IW > DOM_SZ_IW ? LAW_SZ_IW : DOM_SZ_IW) + 1];
    generated_real w[(LAW_SZ_W > DOM_SZ_W ? LAW_SZ_W : DOM_SZ_W) + 1];
    nhtrack_status st;
    int i;

    if (out == NULL) {
        return NHTRACK_ERR_NULL_POINTER;
    }
    if (est == NULL || prm == NULL || meas == NULL || ref == NULL || path == NULL) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_NULL_POINTER;
    }
    st = nhtrack_validate(prm, NULL);
    if (st != NHTRACK_OK) {
        safe_output(out, est, 0);
        return st;
    }
    if (!(isfinite(Ts) && Ts >= 0)) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_INVALID_SAMPLE_TIME;
    }
    q[NHTRACK_Q_S] = meas->s;
    q[NHTRACK_Q_D] = meas->d;
    q[NHTRACK_Q_THETA] = meas->theta;
    q[NHTRACK_Q_BETA] = meas->beta;
    v[NHTRACK_V_V1] = meas->v1;
    v[NHTRACK_V_V2] = meas->v2;
    e[NHTRACK_EST_BHAT] = est->bhat;
    e[NHTRACK_EST_CHAT] = est->chat;
    r[NHTRACK_REF_V1_REF] = ref->v1;
    r[NHTRACK_REF_V1_REF_DOT] = ref->v1_dot;
    c[NHTRACK_PATH_CURV0] = path->curv;
    c[NHTRACK_PATH_CURV1] = path->curv_1;
    c[NHTRACK_PATH_CURV2] = path->curv_2;
    c[NHTRACK_PATH_CURV3] = path->curv_3;
    pack_params(prm, p);
    if (!(all_finite(q, NHTRACK_SIZE_Q) && all_finite(v, NHTRACK_SIZE_V)
          && all_finite(e, NHTRACK_SIZE_EST) && all_finite(r, NHTRACK_SIZE_REF)
          && all_finite(c, NHTRACK_SIZE_PATH))) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_NONFINITE_INPUT;
    }

    /* Domain margins from the generated domain function. */
    arg[NHTRACK_DOMAIN_IN_Q] = q;
    arg[NHTRACK_DOMAIN_IN_EST] = e;
    arg[NHTRACK_DOMAIN_IN_REF] = r;
    arg[NHTRACK_DOMAIN_IN_PATH] = c;
    arg[NHTRACK_DOMAIN_IN_P] = p;
    res[0] = out->margin;
    if (DOM(arg, res, iw, w, 0) != 0) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_NONFINITE_OUTPUT;
    }
    for (i = 0; i < NHTRACK_N_MARGINS; ++i) {
        const nhtrack_real m = out->margin[i];
        const int ok = nhtrack_margin_is_strict(i) ? m > 0 : m >= 0;
        if (!ok && (enforce_estimates || !is_estimate_margin(i))) {
            safe_output(out, est, 1);
            return (nhtrack_status)(NHTRACK_ERR_D_WITHIN_R + i);
        }
    }

    /* The control law. */
    arg[NHTRACK_IN_Q] = q;
    arg[NHTRACK_IN_V] = v;
    arg[NHTRACK_IN_EST] = e;
    arg[NHTRACK_IN_REF] = r;
    arg[NHTRACK_IN_PATH] = c;
    arg[NHTRACK_IN_P] = p;
    arg[NHTRACK_IN_TS] = &Ts;
    res[NHTRACK_OUT_TAU] = tau;
    res[NHTRACK_OUT_EST_DOT] = est_dot;
    res[NHTRACK_OUT_EST_NEXT] = est_next;
    res[NHTRACK_OUT_DIAG] = diag;
    if (LAW(arg, res, iw, w, 0) != 0
        || !(all_finite(tau, NHTRACK_SIZE_TAU) && all_finite(est_dot, NHTRACK_SIZE_EST_DOT)
             && all_finite(est_next, NHTRACK_SIZE_EST_NEXT)
             && all_finite(diag, NHTRACK_SIZE_DIAG))) {
        safe_output(out, est, 1);
        return NHTRACK_ERR_NONFINITE_OUTPUT;
    }
    out->tau1 = tau[NHTRACK_TAU_TAU1];
    out->tau2 = tau[NHTRACK_TAU_TAU2];
    out->bhat_dot = est_dot[NHTRACK_EST_DOT_BHAT_DOT];
    out->chat_dot = est_dot[NHTRACK_EST_DOT_CHAT_DOT];
    out->bhat_next = est_next[NHTRACK_EST_NEXT_BHAT_NEXT];
    out->chat_next = est_next[NHTRACK_EST_NEXT_CHAT_NEXT];
    unpack_diag(diag, &out->diag);
    return NHTRACK_OK;
}

nhtrack_status nhtrack_step(nhtrack_state *state, const nhtrack_params *params,
                            const nhtrack_measurement *meas, const nhtrack_reference *ref,
                            const nhtrack_path_sample *path, nhtrack_real Ts,
                            nhtrack_output *out)
{
    const nhtrack_status st = run_law(state, params, meas, ref, path, Ts, 1, out);
    if (st == NHTRACK_OK) {
        state->bhat = out->bhat_next;
        state->chat = out->chat_next;
    }
    return st;
}

nhtrack_status nhtrack_evaluate(const nhtrack_state *est, const nhtrack_params *params,
                                const nhtrack_measurement *meas,
                                const nhtrack_reference *ref,
                                const nhtrack_path_sample *path, nhtrack_output *out)
{
    return run_law(est, params, meas, ref, path, NHTRACK_R(0.0), 0, out);
}

int nhtrack_margin_is_strict(int i)
{
    static const signed char strict[NHTRACK_N_MARGINS] = NHTRACK_MARGIN_STRICT_INIT;
    return i >= 0 && i < NHTRACK_N_MARGINS ? (int)strict[i] : -1;
}

const char *nhtrack_status_string(nhtrack_status status)
{
    static const char *const violated[NHTRACK_N_MARGINS] = NHTRACK_MARGIN_VIOLATED_INIT;
    const int i = (int)status - (int)NHTRACK_ERR_D_WITHIN_R;
    if (status == NHTRACK_OK) {
        return "ok";
    }
    if (i >= 0 && i < NHTRACK_N_MARGINS) {
        return violated[i];
    }
    switch (status) {
    case NHTRACK_ERR_NONFINITE_INPUT:
        return "non-finite input or state";
    case NHTRACK_ERR_INVALID_PARAMS:
        return "invalid parameters (see nhtrack_validate)";
    case NHTRACK_ERR_INVALID_SAMPLE_TIME:
        return "sample time Ts must be finite and >= 0";
    case NHTRACK_ERR_NONFINITE_OUTPUT:
        return "the control law produced a non-finite value";
    case NHTRACK_ERR_NULL_POINTER:
        return "NULL pointer argument";
    default:
        return "unknown status";
    }
}
