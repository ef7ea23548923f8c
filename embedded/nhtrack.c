/*
 * nhtrack C API: checks around the CasADi-generated controller. See nhtrack.h.
 *
 * The domain conditions are not re-implemented here: the generated domain
 * function computes the margins, and nhtrack_layout.h (written by
 * `python -m runtime.export` from generated/manifest.json) gives their order and
 * strictness, and nhtrack_params.h (written from the manifest and params.def)
 * gives the parameter fields in the generated order with their per-field rules.
 * Only the finiteness checks and the rules between parameters are hand-written.
 */
#include "nhtrack.h"

#include <math.h>
#include <stddef.h>

/* GCC and clang define __FINITE_MATH_ONLY__ as 0 by default, 1 under the flags. */
#if defined(__FAST_MATH__) || (defined(__FINITE_MATH_ONLY__) && __FINITE_MATH_ONLY__)
#error "nhtrack.c must not be compiled with -ffast-math or -ffinite-math-only: its status checks need isfinite() and IEEE comparisons with NaN (a NaN input would return NHTRACK_OK)"
#endif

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
/* nhtrack_params is the generated p vector field by field (nhtrack_params.h). */
#define NHTRACK_COUNT_FIELD(field, index, rule) +1
NHTRACK_STATIC_ASSERT((0 NHTRACK_PARAM_LIST(NHTRACK_COUNT_FIELD)) == NHTRACK_SIZE_P,
                      params_list_complete);
NHTRACK_STATIC_ASSERT(sizeof(nhtrack_params) == NHTRACK_SIZE_P * sizeof(nhtrack_real),
                      params_struct_complete);
/* The hand-written diagnostics struct names every generated entry exactly once. */
NHTRACK_STATIC_ASSERT(NHTRACK_SIZE_DIAG == 29, diagnostics_struct_complete);
NHTRACK_STATIC_ASSERT(sizeof(nhtrack_diagnostics) == NHTRACK_SIZE_DIAG * sizeof(nhtrack_real),
                      diagnostics_struct_size);
NHTRACK_STATIC_ASSERT(NHTRACK_N_MARGINS == 11, one_status_per_margin);
NHTRACK_STATIC_ASSERT(NHTRACK_SIZE_EST == 4, state_struct_complete);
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
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_WHAT1_WITHIN_W_MAX1 == 1 + NHTRACK_MARGIN_WHAT1_WITHIN_W_MAX1,
                      st9);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_WHAT2_WITHIN_W_MAX2 == 1 + NHTRACK_MARGIN_WHAT2_WITHIN_W_MAX2,
                      st10);
NHTRACK_STATIC_ASSERT(NHTRACK_ERR_NONFINITE_INPUT == 1 + NHTRACK_N_MARGINS, st11);

/* Is margin i one of the estimate-interval conditions (state, not measurement)? */
static int is_estimate_margin(int i)
{
    return i == NHTRACK_MARGIN_BHAT_ABOVE_B_L || i == NHTRACK_MARGIN_BHAT_BELOW_B_U
        || i == NHTRACK_MARGIN_CHAT_ABOVE_C_L || i == NHTRACK_MARGIN_CHAT_BELOW_C_U
        || i == NHTRACK_MARGIN_WHAT1_WITHIN_W_MAX1 || i == NHTRACK_MARGIN_WHAT2_WITHIN_W_MAX2;
}

/* 1 if every x[i] is finite: x * 0 is +-0 for a finite x and NaN for inf or NaN, so
 * the sum is 0 exactly when all are finite (two FPU operations per entry, no branch). */
static int all_finite(const nhtrack_real *x, int n)
{
    nhtrack_real z = 0;
    int i;
    for (i = 0; i < n; ++i) {
        z += x[i] * 0;
    }
    return z == 0;
}

static void pack_params(const nhtrack_params *prm, nhtrack_real p[NHTRACK_SIZE_P])
{
#define NHTRACK_PACK(field, index, rule) p[NHTRACK_P_##index] = prm->field;
    NHTRACK_PARAM_LIST(NHTRACK_PACK)
#undef NHTRACK_PACK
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
    d->tau_raw1 = g[NHTRACK_DIAG_TAU_RAW1];
    d->tau_raw2 = g[NHTRACK_DIAG_TAU_RAW2];
    d->limited1 = g[NHTRACK_DIAG_LIMITED1];
    d->limited2 = g[NHTRACK_DIAG_LIMITED2];
    d->implausible = g[NHTRACK_DIAG_IMPLAUSIBLE];
    d->delta2_eff1 = g[NHTRACK_DIAG_DELTA2_EFF1];
    d->delta2_eff2 = g[NHTRACK_DIAG_DELTA2_EFF2];
    d->damping_b = g[NHTRACK_DIAG_DAMPING_B];
    d->what_cut1 = g[NHTRACK_DIAG_WHAT_CUT1];
    d->what_cut2 = g[NHTRACK_DIAG_WHAT_CUT2];
}

/* The limit and plausibility flags of the generated law as NHTRACK_FLAG_* bits: the
 * limits themselves and the held update laws are the generated law's (one definition,
 * shared with the Python runtime). */
static unsigned law_flags(const nhtrack_real g[NHTRACK_SIZE_DIAG])
{
    return (g[NHTRACK_DIAG_LIMITED1] != 0 ? NHTRACK_FLAG_TAU1_LIMITED : 0u)
         | (g[NHTRACK_DIAG_LIMITED2] != 0 ? NHTRACK_FLAG_TAU2_LIMITED : 0u)
         | (g[NHTRACK_DIAG_IMPLAUSIBLE] != 0 ? NHTRACK_FLAG_IMPLAUSIBLE : 0u);
}

/* Safe output: zero torques and rates, estimates held, diagnostics zero, no flags. */
static void safe_output(nhtrack_output *out, const nhtrack_state *state, int keep_margins)
{
    static const nhtrack_diagnostics d0; /* every field +0 */
    const nhtrack_real zero = NHTRACK_R(0.0);
    int i;
    out->tau1 = out->tau2 = zero;
    out->bhat_dot = out->chat_dot = out->what1_dot = out->what2_dot = zero;
    out->bhat_next = state != NULL ? state->bhat : zero;
    out->chat_next = state != NULL ? state->chat : zero;
    out->what1_next = state != NULL ? state->what1 : zero;
    out->what2_next = state != NULL ? state->what2 : zero;
    out->diag = d0;
    out->flags = 0u;
    if (!keep_margins) {
        for (i = 0; i < NHTRACK_N_MARGINS; ++i) {
            out->margin[i] = zero;
        }
    }
}

#ifdef NHTRACK_NO_STATUS_STRINGS
#define TEXT(s) ""
#else
#define TEXT(s) s
#endif

/* Per-field rules of params.def (the RULE column of NHTRACK_PARAM_LIST): the
 * condition (false for NaN) and its text. */
#define RULE_OK_POSITIVE(x) ((x) > 0 && isfinite(x))
#define RULE_OK_NONNEGATIVE(x) ((x) >= 0 && isfinite(x))
#define RULE_OK_REAL(x) isfinite(x)
#define RULE_OK_UNIT(x) ((x) >= 0 && (x) <= 1)
#define RULE_OK_POSITIVE_OR_INF(x) ((x) > 0)
#define RULE_TEXT_POSITIVE "finite and > 0"
#define RULE_TEXT_NONNEGATIVE "finite and >= 0"
#define RULE_TEXT_REAL "finite"
#define RULE_TEXT_UNIT "in [0, 1]"
#define RULE_TEXT_POSITIVE_OR_INF "> 0 or +inf"

/* NULL if the parameters are valid, else the violated rule. */
static const char *violated_rule(const nhtrack_params *prm)
{
    const nhtrack_real one = NHTRACK_R(1.0);
    /* One test per field, unrolled (no table walk: this runs in every nhtrack_step). */
#define NHTRACK_CHECK_FIELD(field, index, rule)                                             \
    if (!RULE_OK_##rule(prm->field)) {                                                      \
        return TEXT(#field " must be " RULE_TEXT_##rule);                                   \
    }
    NHTRACK_PARAM_LIST(NHTRACK_CHECK_FIELD)
#undef NHTRACK_CHECK_FIELD
    /* Rules between fields; the negated comparisons also reject NaN. */
    if (!(prm->kp11 * prm->kp22 - prm->kp12 * prm->kp12 > 0)) {
        return TEXT("Kp must be positive definite: kp11 > 0 and kp11*kp22 - kp12^2 > 0");
    }
    if (!(prm->l_min <= prm->l_max)) {
        return TEXT("wheelbase bounds must satisfy 0 < l_min <= l_max");
    }
    if (!isfinite(one / prm->l_min)) {
        /* A subnormal l_min passes > 0, but b_u = 1/l_min would be inf. */
        return TEXT("l_min too small: 1/l_min (the bound b_u of bhat) must be finite");
    }
    if (!(prm->r_min <= prm->r_max)) {
        return TEXT("wheel radius bounds must satisfy 0 < r_min <= r_max");
    }
    if (!isfinite(one / prm->r_min)) {
        return TEXT("r_min too small: 1/r_min (the bound c_u of chat) must be finite");
    }
    if (!(prm->b0 >= one / prm->l_max && prm->b0 <= one / prm->l_min)) {
        return TEXT("b0 must lie in [1/l_max, 1/l_min]");
    }
    if (!(prm->c0 >= one / prm->r_max && prm->c0 <= one / prm->r_min)) {
        return TEXT("c0 must lie in [1/r_max, 1/r_min]");
    }
    if (!(prm->m_min <= prm->m_max)) {
        return TEXT("mass bounds must satisfy m_min <= m_max");
    }
    if (prm->Is_max > 0 && !(prm->Is_min <= prm->Is_max)) {
        return TEXT("steering inertia bounds must satisfy Is_min <= Is_max (when Is_max > 0)");
    }
    return NULL;
}

/* Validate into a handle: cfg is written only when the parameters are valid. */
static nhtrack_status configure(nhtrack_config *cfg, const nhtrack_params *prm,
                                const char **why)
{
    const char *bad;
    if (prm == NULL) {
        if (why != NULL) {
            *why = TEXT("params is NULL");
        }
        return NHTRACK_ERR_NULL_POINTER;
    }
    bad = violated_rule(prm);
    if (why != NULL) {
        *why = bad;
    }
    if (bad != NULL) {
        return NHTRACK_ERR_INVALID_PARAMS;
    }
    if (cfg != NULL) {
        pack_params(prm, cfg->p);
        cfg->b_l = NHTRACK_R(1.0) / prm->l_max;
        cfg->b_u = NHTRACK_R(1.0) / prm->l_min;
        cfg->c_l = NHTRACK_R(1.0) / prm->r_max;
        cfg->c_u = NHTRACK_R(1.0) / prm->r_min;
        cfg->valid = NHTRACK_CONFIG_VALID;
    }
    return NHTRACK_OK;
}

nhtrack_status nhtrack_validate(const nhtrack_params *prm, const char **why)
{
    return configure(NULL, prm, why);
}

nhtrack_status nhtrack_configure(nhtrack_config *cfg, const nhtrack_params *params,
                                 const char **why)
{
    if (cfg == NULL) {
        if (why != NULL) {
            *why = TEXT("cfg is NULL");
        }
        return NHTRACK_ERR_NULL_POINTER;
    }
    return configure(cfg, params, why);
}

static int configured(const nhtrack_config *cfg)
{
    return cfg->valid == NHTRACK_CONFIG_VALID;
}

nhtrack_status nhtrack_reset(nhtrack_state *state, const nhtrack_config *cfg)
{
    if (state == NULL || cfg == NULL) {
        return NHTRACK_ERR_NULL_POINTER;
    }
    if (!configured(cfg)) {
        return NHTRACK_ERR_INVALID_PARAMS;
    }
    state->bhat = cfg->p[NHTRACK_P_B0];
    state->chat = cfg->p[NHTRACK_P_C0];
    state->what1 = state->what2 = NHTRACK_R(0.0);
    return NHTRACK_OK;
}

static nhtrack_real clamp(nhtrack_real x, nhtrack_real lo, nhtrack_real hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

nhtrack_status nhtrack_retune(nhtrack_config *cfg, nhtrack_state *state,
                              const nhtrack_params *params, const char **why)
{
    nhtrack_config c;
    nhtrack_status st;
    if (cfg == NULL || state == NULL) {
        if (why != NULL) {
            *why = cfg == NULL ? TEXT("cfg is NULL") : TEXT("state is NULL");
        }
        return NHTRACK_ERR_NULL_POINTER;
    }
    st = configure(&c, params, why);
    if (st != NHTRACK_OK) {
        return st;
    }
    if (!(isfinite(state->bhat) && isfinite(state->chat) && isfinite(state->what1)
          && isfinite(state->what2))) {
        return NHTRACK_ERR_NONFINITE_INPUT;
    }
    /* The bounds are the divisions the generated domain function makes, so a
     * projected estimate has margin exactly 0 (valid: the conditions are >= 0). */
    state->bhat = clamp(state->bhat, c.b_l, c.b_u);
    state->chat = clamp(state->chat, c.c_l, c.c_u);
    state->what1 = clamp(state->what1, -c.p[NHTRACK_P_W_MAX1], c.p[NHTRACK_P_W_MAX1]);
    state->what2 = clamp(state->what2, -c.p[NHTRACK_P_W_MAX2], c.p[NHTRACK_P_W_MAX2]);
    *cfg = c;
    return NHTRACK_OK;
}

nhtrack_status nhtrack_init(nhtrack_state *state, const nhtrack_params *params)
{
    nhtrack_status st;
    if (state == NULL) {
        return NHTRACK_ERR_NULL_POINTER;
    }
    st = configure(NULL, params, NULL);
    if (st != NHTRACK_OK) {
        return st;
    }
    state->bhat = params->b0;
    state->chat = params->c0;
    state->what1 = state->what2 = NHTRACK_R(0.0);
    return NHTRACK_OK;
}

/* The common body of step and evaluate. `enforce_estimates`: check margins 5-10. */
static nhtrack_status run_law(const nhtrack_state *est, const nhtrack_config *cfg,
                              const nhtrack_measurement *meas, const nhtrack_reference *ref,
                              const nhtrack_path_sample *path, nhtrack_real Ts,
                              int enforce_estimates, nhtrack_output *out)
{
    nhtrack_real q[NHTRACK_SIZE_Q], v[NHTRACK_SIZE_V], e[NHTRACK_SIZE_EST];
    nhtrack_real r[NHTRACK_SIZE_REF], c[NHTRACK_SIZE_PATH];
    nhtrack_real tau[NHTRACK_SIZE_TAU], est_dot[NHTRACK_SIZE_EST_DOT];
    nhtrack_real est_next[NHTRACK_SIZE_EST_NEXT], diag[NHTRACK_SIZE_DIAG];
    const generated_real *arg[LAW_SZ_ARG > DOM_SZ_ARG ? LAW_SZ_ARG : DOM_SZ_ARG];
    generated_real *res[LAW_SZ_RES > DOM_SZ_RES ? LAW_SZ_RES : DOM_SZ_RES];
    /* CasADi work vectors, sized by the generated constants (+1: no zero-length arrays). */
    casadi_int iw[(LAW_SZ_IW > DOM_SZ_IW ? LAW_SZ_IW : DOM_SZ_IW) + 1];
    generated_real w[(LAW_SZ_W > DOM_SZ_W ? LAW_SZ_W : DOM_SZ_W) + 1];
    int i;

    if (out == NULL) {
        return NHTRACK_ERR_NULL_POINTER;
    }
    if (est == NULL || cfg == NULL || meas == NULL || ref == NULL || path == NULL) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_NULL_POINTER;
    }
    if (!configured(cfg)) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_INVALID_PARAMS;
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
    e[NHTRACK_EST_WHAT1] = est->what1;
    e[NHTRACK_EST_WHAT2] = est->what2;
    r[NHTRACK_REF_V1_REF] = ref->v1;
    r[NHTRACK_REF_V1_REF_DOT] = ref->v1_dot;
    c[NHTRACK_PATH_CURV0] = path->curv;
    c[NHTRACK_PATH_CURV1] = path->curv_1;
    c[NHTRACK_PATH_CURV2] = path->curv_2;
    c[NHTRACK_PATH_CURV3] = path->curv_3;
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
    arg[NHTRACK_DOMAIN_IN_P] = cfg->p;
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
    arg[NHTRACK_IN_P] = cfg->p;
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
    out->what1_dot = est_dot[NHTRACK_EST_DOT_WHAT1_DOT];
    out->what2_dot = est_dot[NHTRACK_EST_DOT_WHAT2_DOT];
    out->bhat_next = est_next[NHTRACK_EST_NEXT_BHAT_NEXT];
    out->chat_next = est_next[NHTRACK_EST_NEXT_CHAT_NEXT];
    out->what1_next = est_next[NHTRACK_EST_NEXT_WHAT1_NEXT];
    out->what2_next = est_next[NHTRACK_EST_NEXT_WHAT2_NEXT];
    unpack_diag(diag, &out->diag);
    out->flags = law_flags(diag);
    return NHTRACK_OK;
}

nhtrack_status nhtrack_step_validated(nhtrack_state *state, const nhtrack_config *cfg,
                                      const nhtrack_measurement *meas,
                                      const nhtrack_reference *ref,
                                      const nhtrack_path_sample *path, nhtrack_real Ts,
                                      nhtrack_output *out)
{
    const nhtrack_status st = run_law(state, cfg, meas, ref, path, Ts, 1, out);
    if (st == NHTRACK_OK) {
        state->bhat = out->bhat_next;
        state->chat = out->chat_next;
        state->what1 = out->what1_next;
        state->what2 = out->what2_next;
    }
    return st;
}

nhtrack_status nhtrack_evaluate_validated(const nhtrack_state *est, const nhtrack_config *cfg,
                                          const nhtrack_measurement *meas,
                                          const nhtrack_reference *ref,
                                          const nhtrack_path_sample *path,
                                          nhtrack_output *out)
{
    return run_law(est, cfg, meas, ref, path, NHTRACK_R(0.0), 0, out);
}

/* The checked calls: validate into a handle on the stack, then the same body.
 * Pointers are checked first, as documented, then the parameters. */
static nhtrack_status configure_for_call(nhtrack_config *cfg, const nhtrack_state *est,
                                         const nhtrack_params *params,
                                         const nhtrack_measurement *meas,
                                         const nhtrack_reference *ref,
                                         const nhtrack_path_sample *path, nhtrack_output *out)
{
    nhtrack_status st;
    if (out == NULL) {
        return NHTRACK_ERR_NULL_POINTER;
    }
    if (est == NULL || params == NULL || meas == NULL || ref == NULL || path == NULL) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_NULL_POINTER;
    }
    st = configure(cfg, params, NULL);
    if (st != NHTRACK_OK) {
        safe_output(out, est, 0);
    }
    return st;
}

nhtrack_status nhtrack_step(nhtrack_state *state, const nhtrack_params *params,
                            const nhtrack_measurement *meas, const nhtrack_reference *ref,
                            const nhtrack_path_sample *path, nhtrack_real Ts,
                            nhtrack_output *out)
{
    nhtrack_config cfg;
    const nhtrack_status st = configure_for_call(&cfg, state, params, meas, ref, path, out);
    return st != NHTRACK_OK ? st : nhtrack_step_validated(state, &cfg, meas, ref, path, Ts, out);
}

nhtrack_status nhtrack_evaluate(const nhtrack_state *est, const nhtrack_params *params,
                                const nhtrack_measurement *meas,
                                const nhtrack_reference *ref,
                                const nhtrack_path_sample *path, nhtrack_output *out)
{
    nhtrack_config cfg;
    const nhtrack_status st = configure_for_call(&cfg, est, params, meas, ref, path, out);
    return st != NHTRACK_OK ? st : nhtrack_evaluate_validated(est, &cfg, meas, ref, path, out);
}

int nhtrack_margin_is_strict(int i)
{
    static const signed char strict[NHTRACK_N_MARGINS] = NHTRACK_MARGIN_STRICT_INIT;
    return i >= 0 && i < NHTRACK_N_MARGINS ? (int)strict[i] : -1;
}

#ifdef NHTRACK_NO_STATUS_STRINGS
const char *nhtrack_status_string(nhtrack_status status)
{
    (void)status;
    return "";
}
#else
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
#endif

long nhtrack_version(void)
{
    return NHTRACK_VERSION;
}

#define NHTRACK_STR_(x) #x
#define NHTRACK_STR(x) NHTRACK_STR_(x)
#ifdef NHTRACK_SINGLE_PRECISION
#define NHTRACK_CFG_REAL " real=float"
#else
#define NHTRACK_CFG_REAL " real=double"
#endif
#ifdef NHTRACK_H_IDENTITY
#define NHTRACK_CFG_H " h=identity"
#else
#define NHTRACK_CFG_H " h=tan"
#endif
#ifdef NHTRACK_NO_STATUS_STRINGS
#define NHTRACK_CFG_STRINGS " status-strings=off"
#else
#define NHTRACK_CFG_STRINGS " status-strings=on"
#endif

const char *nhtrack_build_config(void)
{
    return "nhtrack " NHTRACK_STR(NHTRACK_VERSION_MAJOR) "." NHTRACK_STR(NHTRACK_VERSION_MINOR)
           "." NHTRACK_STR(NHTRACK_VERSION_PATCH) NHTRACK_CFG_REAL NHTRACK_CFG_H
           NHTRACK_CFG_STRINGS " derive=" NHTRACK_DERIVE_SHA256 " casadi=" NHTRACK_CASADI_VERSION;
}
