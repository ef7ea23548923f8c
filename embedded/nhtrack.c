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

/* The API structs are the generated blocks entry for entry, so the generated
 * functions read the caller's structs and write into *out in place (no copies,
 * which were a fifth of a validated step on the MCU). Each struct is a run of
 * nhtrack_real without padding; a derivation that reorders, renames or adds an
 * entry fails here, at compile time, instead of mixing entries up. */
#define NHTRACK_AT(type, field, index) \
    (offsetof(type, field) == (size_t)(index) * sizeof(nhtrack_real))
#define NHTRACK_SIZED(type, n) (sizeof(type) == (size_t)(n) * sizeof(nhtrack_real))
NHTRACK_STATIC_ASSERT(NHTRACK_SIZED(nhtrack_measurement, NHTRACK_SIZE_Q + NHTRACK_SIZE_V)
                      && NHTRACK_AT(nhtrack_measurement, s, NHTRACK_Q_S)
                      && NHTRACK_AT(nhtrack_measurement, d, NHTRACK_Q_D)
                      && NHTRACK_AT(nhtrack_measurement, theta, NHTRACK_Q_THETA)
                      && NHTRACK_AT(nhtrack_measurement, beta, NHTRACK_Q_BETA)
                      && NHTRACK_AT(nhtrack_measurement, v1, NHTRACK_SIZE_Q + NHTRACK_V_V1)
                      && NHTRACK_AT(nhtrack_measurement, v2, NHTRACK_SIZE_Q + NHTRACK_V_V2),
                      measurement_is_q_then_v);
NHTRACK_STATIC_ASSERT(NHTRACK_SIZED(nhtrack_state, NHTRACK_SIZE_EST)
                      && NHTRACK_AT(nhtrack_state, bhat, NHTRACK_EST_BHAT)
                      && NHTRACK_AT(nhtrack_state, chat, NHTRACK_EST_CHAT)
                      && NHTRACK_AT(nhtrack_state, what1, NHTRACK_EST_WHAT1)
                      && NHTRACK_AT(nhtrack_state, what2, NHTRACK_EST_WHAT2), state_is_est);
NHTRACK_STATIC_ASSERT(NHTRACK_SIZED(nhtrack_reference, NHTRACK_SIZE_REF)
                      && NHTRACK_AT(nhtrack_reference, v1, NHTRACK_REF_V1_REF)
                      && NHTRACK_AT(nhtrack_reference, v1_dot, NHTRACK_REF_V1_REF_DOT),
                      reference_is_ref);
NHTRACK_STATIC_ASSERT(NHTRACK_SIZED(nhtrack_path_sample, NHTRACK_SIZE_PATH)
                      && NHTRACK_AT(nhtrack_path_sample, curv, NHTRACK_PATH_CURV0)
                      && NHTRACK_AT(nhtrack_path_sample, curv_1, NHTRACK_PATH_CURV1)
                      && NHTRACK_AT(nhtrack_path_sample, curv_2, NHTRACK_PATH_CURV2)
                      && NHTRACK_AT(nhtrack_path_sample, curv_3, NHTRACK_PATH_CURV3),
                      path_sample_is_path);
#define NHTRACK_DIAG_AT(field, INDEX) &&NHTRACK_AT(nhtrack_diagnostics, field, NHTRACK_DIAG_##INDEX)
NHTRACK_STATIC_ASSERT(1 NHTRACK_DIAG_LIST(NHTRACK_DIAG_AT), diagnostics_are_diag);
/* tau, est_dot, est_next and diag: one run of reals at the start of nhtrack_output. */
#define NHTRACK_N_LAW_OUT (NHTRACK_SIZE_TAU + NHTRACK_SIZE_EST_DOT + NHTRACK_SIZE_EST_NEXT \
                           + NHTRACK_SIZE_DIAG)
NHTRACK_STATIC_ASSERT(NHTRACK_AT(nhtrack_output, tau1, NHTRACK_TAU_TAU1)
                      && NHTRACK_AT(nhtrack_output, tau2, NHTRACK_TAU_TAU2)
                      && NHTRACK_AT(nhtrack_output, bhat_dot,
                                    NHTRACK_SIZE_TAU + NHTRACK_EST_DOT_BHAT_DOT)
                      && NHTRACK_AT(nhtrack_output, chat_dot,
                                    NHTRACK_SIZE_TAU + NHTRACK_EST_DOT_CHAT_DOT)
                      && NHTRACK_AT(nhtrack_output, what1_dot,
                                    NHTRACK_SIZE_TAU + NHTRACK_EST_DOT_WHAT1_DOT)
                      && NHTRACK_AT(nhtrack_output, what2_dot,
                                    NHTRACK_SIZE_TAU + NHTRACK_EST_DOT_WHAT2_DOT)
                      && NHTRACK_AT(nhtrack_output, bhat_next, NHTRACK_SIZE_TAU
                                    + NHTRACK_SIZE_EST_DOT + NHTRACK_EST_NEXT_BHAT_NEXT)
                      && NHTRACK_AT(nhtrack_output, chat_next, NHTRACK_SIZE_TAU
                                    + NHTRACK_SIZE_EST_DOT + NHTRACK_EST_NEXT_CHAT_NEXT)
                      && NHTRACK_AT(nhtrack_output, what1_next, NHTRACK_SIZE_TAU
                                    + NHTRACK_SIZE_EST_DOT + NHTRACK_EST_NEXT_WHAT1_NEXT)
                      && NHTRACK_AT(nhtrack_output, what2_next, NHTRACK_SIZE_TAU
                                    + NHTRACK_SIZE_EST_DOT + NHTRACK_EST_NEXT_WHAT2_NEXT)
                      && NHTRACK_AT(nhtrack_output, diag, NHTRACK_SIZE_TAU
                                    + NHTRACK_SIZE_EST_DOT + NHTRACK_SIZE_EST_NEXT)
                      && NHTRACK_AT(nhtrack_output, margin, NHTRACK_N_LAW_OUT),
                      output_is_the_law_outputs);

/* Is margin i one of the estimate-interval conditions (state, not measurement)? */
static int is_estimate_margin(int i)
{
    return i == NHTRACK_MARGIN_BHAT_ABOVE_B_L || i == NHTRACK_MARGIN_BHAT_BELOW_B_U
        || i == NHTRACK_MARGIN_CHAT_ABOVE_C_L || i == NHTRACK_MARGIN_CHAT_BELOW_C_U
        || i == NHTRACK_MARGIN_WHAT1_WITHIN_W_MAX1 || i == NHTRACK_MARGIN_WHAT2_WITHIN_W_MAX2;
}

/* The sum of x[0..n-1]: finite when every entry is (an inf or NaN entry makes it inf
 * or NaN); four partial sums, so the loop costs little beside the additions. */
static inline nhtrack_real sum_of(const nhtrack_real *x, int n)
{
    nhtrack_real s0 = 0, s1 = 0, s2 = 0, s3 = 0;
    int i;
    for (i = 0; i + 4 <= n; i += 4) {
        s0 += x[i];
        s1 += x[i + 1];
        s2 += x[i + 2];
        s3 += x[i + 3];
    }
    for (; i < n; ++i) {
        s0 += x[i];
    }
    return (s0 + s1) + (s2 + s3);
}

/* 1 if every x[i] is finite, entry by entry: x * 0 is +-0 for a finite x and NaN for
 * inf or NaN. Only where a sum_of() was not finite (an inf or NaN entry, or finite
 * entries whose sum overflowed). */
static int each_finite(const nhtrack_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(x[i] * 0 == 0)) {
            return 0;
        }
    }
    return 1;
}

/* x - x is 0 exactly for a finite x (-ffinite-math-only is refused above). */
#define NHTRACK_FINITE(x) ((x) - (x) == 0)

/* The first entry of a struct that is a run of nhtrack_real (asserted above). */
#define NHTRACK_REALS(p) ((const nhtrack_real *)(const void *)(p))

static void pack_params(const nhtrack_params *prm, nhtrack_real p[NHTRACK_SIZE_P])
{
#define NHTRACK_PACK(field, index, rule) p[NHTRACK_P_##index] = prm->field;
    NHTRACK_PARAM_LIST(NHTRACK_PACK)
#undef NHTRACK_PACK
}

/* The limit and plausibility flags of the generated law as NHTRACK_FLAG_* bits: the
 * limits themselves and the held update laws are the generated law's (one definition,
 * shared with the Python runtime). */
static unsigned law_flags(const nhtrack_diagnostics *g)
{
    return (g->limited1 != 0 ? NHTRACK_FLAG_TAU1_LIMITED : 0u)
         | (g->limited2 != 0 ? NHTRACK_FLAG_TAU2_LIMITED : 0u)
         | (g->implausible != 0 ? NHTRACK_FLAG_IMPLAUSIBLE : 0u);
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

/* The common body of step and evaluate. `enforce_estimates`: check the estimate
 * margins too. Inlined into each caller with a constant `enforce_estimates`. */
static nhtrack_status run_law(const nhtrack_state *est, const nhtrack_config *cfg,
                              const nhtrack_measurement *meas, const nhtrack_reference *ref,
                              const nhtrack_path_sample *path, const nhtrack_real *Ts,
                              int enforce_estimates, nhtrack_output *out)
{
    const generated_real *arg[LAW_SZ_ARG > DOM_SZ_ARG ? LAW_SZ_ARG : DOM_SZ_ARG];
    generated_real *res[LAW_SZ_RES > DOM_SZ_RES ? LAW_SZ_RES : DOM_SZ_RES];
    /* CasADi work vectors, sized by the generated constants (+1: no zero-length arrays). */
    casadi_int iw[(LAW_SZ_IW > DOM_SZ_IW ? LAW_SZ_IW : DOM_SZ_IW) + 1];
    generated_real w[(LAW_SZ_W > DOM_SZ_W ? LAW_SZ_W : DOM_SZ_W) + 1];
    nhtrack_real sum;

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
    if (!(isfinite(*Ts) && *Ts >= 0)) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_INVALID_SAMPLE_TIME;
    }
    sum = sum_of(NHTRACK_REALS(meas), NHTRACK_SIZE_Q + NHTRACK_SIZE_V)
        + sum_of(NHTRACK_REALS(est), NHTRACK_SIZE_EST) + sum_of(NHTRACK_REALS(ref), NHTRACK_SIZE_REF)
        + sum_of(NHTRACK_REALS(path), NHTRACK_SIZE_PATH);
    if (!NHTRACK_FINITE(sum)
        && !(each_finite(NHTRACK_REALS(meas), NHTRACK_SIZE_Q + NHTRACK_SIZE_V)
             && each_finite(NHTRACK_REALS(est), NHTRACK_SIZE_EST)
             && each_finite(NHTRACK_REALS(ref), NHTRACK_SIZE_REF)
             && each_finite(NHTRACK_REALS(path), NHTRACK_SIZE_PATH))) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_NONFINITE_INPUT;
    }

    /* Domain margins from the generated domain function. */
    arg[NHTRACK_DOMAIN_IN_Q] = NHTRACK_REALS(meas);
    arg[NHTRACK_DOMAIN_IN_EST] = NHTRACK_REALS(est);
    arg[NHTRACK_DOMAIN_IN_REF] = NHTRACK_REALS(ref);
    arg[NHTRACK_DOMAIN_IN_PATH] = NHTRACK_REALS(path);
    arg[NHTRACK_DOMAIN_IN_P] = cfg->p;
    res[0] = out->margin;
    if (DOM(arg, res, iw, w, 0) != 0) {
        safe_output(out, est, 0);
        return NHTRACK_ERR_NONFINITE_OUTPUT;
    }
    /* The first violated margin, in order (unrolled; the strictness is a constant). */
#define NHTRACK_CHECK_MARGIN(INDEX, STRICT)                                               \
    if (!((STRICT) ? out->margin[NHTRACK_MARGIN_##INDEX] > 0                              \
                   : out->margin[NHTRACK_MARGIN_##INDEX] >= 0)                            \
        && (enforce_estimates || !is_estimate_margin(NHTRACK_MARGIN_##INDEX))) {          \
        safe_output(out, est, 1);                                                         \
        return (nhtrack_status)(NHTRACK_ERR_D_WITHIN_R + NHTRACK_MARGIN_##INDEX);         \
    }
    NHTRACK_MARGIN_LIST(NHTRACK_CHECK_MARGIN)
#undef NHTRACK_CHECK_MARGIN

    /* The control law, reading the caller's structs and writing into *out. */
    arg[NHTRACK_IN_Q] = NHTRACK_REALS(meas);
    arg[NHTRACK_IN_V] = NHTRACK_REALS(meas) + NHTRACK_SIZE_Q;
    arg[NHTRACK_IN_EST] = NHTRACK_REALS(est);
    arg[NHTRACK_IN_REF] = NHTRACK_REALS(ref);
    arg[NHTRACK_IN_PATH] = NHTRACK_REALS(path);
    arg[NHTRACK_IN_P] = cfg->p;
    arg[NHTRACK_IN_TS] = Ts;
    res[NHTRACK_OUT_TAU] = &out->tau1;
    res[NHTRACK_OUT_EST_DOT] = &out->bhat_dot;
    res[NHTRACK_OUT_EST_NEXT] = &out->bhat_next;
    res[NHTRACK_OUT_DIAG] = (nhtrack_real *)(void *)&out->diag;
    if (LAW(arg, res, iw, w, 0) != 0) {
        safe_output(out, est, 1);
        return NHTRACK_ERR_NONFINITE_OUTPUT;
    }
    sum = sum_of(&out->tau1, NHTRACK_N_LAW_OUT);
    if (!NHTRACK_FINITE(sum) && !each_finite(&out->tau1, NHTRACK_N_LAW_OUT)) {
        safe_output(out, est, 1);
        return NHTRACK_ERR_NONFINITE_OUTPUT;
    }
    out->flags = law_flags(&out->diag);
    return NHTRACK_OK;
}

nhtrack_status nhtrack_step_validated(nhtrack_state *state, const nhtrack_config *cfg,
                                      const nhtrack_measurement *meas,
                                      const nhtrack_reference *ref,
                                      const nhtrack_path_sample *path, nhtrack_real Ts,
                                      nhtrack_output *out)
{
    const nhtrack_status st = run_law(state, cfg, meas, ref, path, &Ts, 1, out);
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
    static const nhtrack_real zero = NHTRACK_R(0.0);
    return run_law(est, cfg, meas, ref, path, &zero, 0, out);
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
