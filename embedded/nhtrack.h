/*
 * nhtrack: robust adaptive tracking controller of a car-like robot (C API).
 *
 * Hand-written wrapper around the CasADi-generated controller C
 * (nhtrack_controller.c, or nhtrack_controller_f32.c in single precision).
 * C99, no dynamic memory, no mutable globals, reentrant: every call works only on
 * the structs it is given and on a bounded stack frame.
 *
 * Build options (define them the same way for every file that includes this header):
 *   NHTRACK_SINGLE_PRECISION  nhtrack_real is float and the float controller
 *                             (nhtrack_controller_f32.c, sinf/cosf/... only) is used;
 *                             default: double with nhtrack_controller.c.
 *                             Every public function has a precision-specific symbol
 *                             (nhtrack_step_f32 / nhtrack_step_f64; the macros below
 *                             map the plain names), so an application compiled for one
 *                             precision and linked with nhtrack.c of the other fails to
 *                             link instead of passing float* as double*.
 * Options of nhtrack.c only (they do not change this interface):
 *   NHTRACK_H_IDENTITY        use the variant with h(d) = d (straight paths, curv = 0)
 *                             instead of h(d) = (2R/pi) tan(pi d / (2R)).
 *   NHTRACK_NO_STATUS_STRINGS nhtrack_status_string() and the `why` of
 *                             nhtrack_validate() return "" (saves the flash of the texts).
 * nhtrack.c refuses to compile under -ffast-math or -ffinite-math-only (#error): the
 * status checks rely on isfinite() and on IEEE comparisons with NaN.
 * nhtrack_build_config() reports the version and the options a library was built with.
 */
#ifndef NHTRACK_H
#define NHTRACK_H

#include "nhtrack_layout.h"

#ifdef __cplusplus
extern "C" {
#endif

/* Version of this API (semantic versioning: a major change breaks callers). */
#define NHTRACK_VERSION_MAJOR 0
#define NHTRACK_VERSION_MINOR 2
#define NHTRACK_VERSION_PATCH 0
#define NHTRACK_VERSION \
    (NHTRACK_VERSION_MAJOR * 10000L + NHTRACK_VERSION_MINOR * 100L + NHTRACK_VERSION_PATCH)

#ifdef NHTRACK_SINGLE_PRECISION
typedef float nhtrack_real;
#define NHTRACK_API_NAME(name) name##_f32
#else
typedef double nhtrack_real;
#define NHTRACK_API_NAME(name) name##_f64
#endif

/* Application code writes the plain names; the linker sees the precision's. */
#define nhtrack_validate NHTRACK_API_NAME(nhtrack_validate)
#define nhtrack_init NHTRACK_API_NAME(nhtrack_init)
#define nhtrack_step NHTRACK_API_NAME(nhtrack_step)
#define nhtrack_evaluate NHTRACK_API_NAME(nhtrack_evaluate)
#define nhtrack_configure NHTRACK_API_NAME(nhtrack_configure)
#define nhtrack_reset NHTRACK_API_NAME(nhtrack_reset)
#define nhtrack_retune NHTRACK_API_NAME(nhtrack_retune)
#define nhtrack_step_validated NHTRACK_API_NAME(nhtrack_step_validated)
#define nhtrack_evaluate_validated NHTRACK_API_NAME(nhtrack_evaluate_validated)
#define nhtrack_margin_is_strict NHTRACK_API_NAME(nhtrack_margin_is_strict)
#define nhtrack_status_string NHTRACK_API_NAME(nhtrack_status_string)
#define nhtrack_version NHTRACK_API_NAME(nhtrack_version)
#define nhtrack_build_config NHTRACK_API_NAME(nhtrack_build_config)

/* nhtrack_params (written from generated/manifest.json by the export). */
#include "nhtrack_params.h"

/** Measured configuration q and velocities v of the robot, in path coordinates. */
typedef struct nhtrack_measurement {
    nhtrack_real s;     /**< q1: arc length of the closest path point [m] */
    nhtrack_real d;     /**< q2: signed distance of P from the path, left positive [m] */
    nhtrack_real theta; /**< q3: heading relative to the path tangent [rad] */
    nhtrack_real beta;  /**< q4: steering angle [rad] */
    nhtrack_real v1;    /**< forward speed of P [m/s] */
    nhtrack_real v2;    /**< steering rate [rad/s] */
} nhtrack_measurement;

/** Desired forward speed v1* and its time derivative. */
typedef struct nhtrack_reference {
    nhtrack_real v1;     /**< v1* [m/s], must be >= eps_v */
    nhtrack_real v1_dot; /**< d(v1*)/dt [m/s^2] */
} nhtrack_reference;

/** Path curvature and its first three derivatives in s, evaluated at s. */
typedef struct nhtrack_path_sample {
    nhtrack_real curv;   /**< curv(s) [1/m] */
    nhtrack_real curv_1; /**< d curv / ds [1/m^2] */
    nhtrack_real curv_2; /**< d^2 curv / ds^2 [1/m^3] */
    nhtrack_real curv_3; /**< d^3 curv / ds^3 [1/m^4] */
} nhtrack_path_sample;

/**
 * Controller state: the estimates bhat of b = 1/l, chat of c = 1/r and what1, what2 of
 * the constant part of the unknown dynamics per velocity channel (the offset-free
 * law; 0 and unchanged unless gamma_w, w_max are set).
 */
typedef struct nhtrack_state {
    nhtrack_real bhat;  /**< in [b_l, b_u] = [1/l_max, 1/l_min] */
    nhtrack_real chat;  /**< in [c_l, c_u] = [1/r_max, 1/r_min] */
    nhtrack_real what1; /**< in [-w_max1, w_max1] (drive channel, u-coordinates) [N] */
    nhtrack_real what2; /**< in [-w_max2, w_max2] (steering channel) [N m] */
} nhtrack_state;

/**
 * Parameters validated once (nhtrack_configure, nhtrack_retune): the handle the
 * per-step calls nhtrack_step_validated / nhtrack_evaluate_validated take, so a step
 * does not re-validate. Caller-allocated; treat the fields as private (a handle
 * that nhtrack_configure did not fill, e.g. zeroed memory, is rejected with
 * NHTRACK_ERR_INVALID_PARAMS).
 */
typedef struct nhtrack_config {
    nhtrack_real p[NHTRACK_SIZE_P];  /**< the parameters in the generated p order */
    nhtrack_real b_l, b_u, c_l, c_u; /**< estimate intervals [1/l_max, 1/l_min], [1/r_max, 1/r_min] */
    unsigned long valid;             /**< NHTRACK_CONFIG_VALID once configured */
} nhtrack_config;

#define NHTRACK_CONFIG_VALID 0x6E687472UL /* "nhtr" */

/** Intermediate quantities of the control law (paper notation). */
typedef struct nhtrack_diagnostics {
    nhtrack_real z2, z3, z4;         /**< backstepping errors */
    nhtrack_real alpha5;             /**< stabilizing function of Step 3 */
    nhtrack_real u1;                 /**< ds/dt */
    nhtrack_real u_tilde1, u_tilde2; /**< u1 - v1*, v2 - alpha5 */
    nhtrack_real chi;                /**< bound of the unknown dynamics */
    nhtrack_real V_known;            /**< (z2^2 + z3^2 + z4^2) / 2 */
    nhtrack_real Pi;                 /**< Pi of Step 3 */
    nhtrack_real zeta2;              /**< tuning function driving bhat */
    nhtrack_real Lambda1, Lambda2;   /**< cross-term cancellation of the torque law */
    nhtrack_real Delta1, Delta2;     /**< robust term */
    nhtrack_real eta_dot_bound;      /**< bound of |d eta / dt| over b in [b_l, b_u] */
    nhtrack_real psi_dot_bound;      /**< bound of |d Psi11 / dt| over b in [b_l, b_u] */
    nhtrack_real bhat_cut, chat_cut; /**< 1 when the projection switched the drive off */
    nhtrack_real tau_raw1, tau_raw2; /**< torques (13) demanded before the limits [N m] */
    nhtrack_real limited1, limited2; /**< 1 when |tau_raw_i| > tau_max_i (tau_i = +-tau_max_i) */
    nhtrack_real implausible;        /**< 1 when a |tau_raw_i| > tau_plausible */
    nhtrack_real delta2_eff1, delta2_eff2; /**< robust-term widths per channel (kappa_ts) */
    nhtrack_real damping_b;          /**< the k_b damping term of the drive channel */
    nhtrack_real what_cut1, what_cut2; /**< 1 when the projection holds what_i on its bound */
} nhtrack_diagnostics;

/* Bits of nhtrack_output.flags (NHTRACK_OK only; 0 on any error). */
#define NHTRACK_FLAG_TAU1_LIMITED 1u  /**< tau1 was limited to +-tau_max1 */
#define NHTRACK_FLAG_TAU2_LIMITED 2u  /**< tau2 was limited to +-tau_max2 */
#define NHTRACK_FLAG_IMPLAUSIBLE 4u   /**< the law demanded |tau_i| > tau_plausible */

/** Result of nhtrack_step() / nhtrack_evaluate(). */
typedef struct nhtrack_output {
    nhtrack_real tau1, tau2;            /**< torques (13) [N m] */
    nhtrack_real bhat_dot, chat_dot;    /**< update laws (10), (14) with projection */
    nhtrack_real what1_dot, what2_dot;  /**< update laws of the offset estimates */
    nhtrack_real bhat_next, chat_next;  /**< estimates after the sample period */
    nhtrack_real what1_next, what2_next; /**< offset estimates after the sample period */
    nhtrack_diagnostics diag;
    /** Domain margins, indexed by NHTRACK_MARGIN_*: the condition holds when the
     *  margin is > 0 (strict conditions) or >= 0 (see nhtrack_margin_is_strict). */
    nhtrack_real margin[NHTRACK_N_MARGINS];
    /** NHTRACK_FLAG_* bits: a torque was limited (while one is, the update laws are
     *  held: bhat_dot = chat_dot = 0, the estimates stay), or the demanded torque was
     *  beyond tau_plausible. The status stays NHTRACK_OK: the torques are valid. */
    unsigned flags;
} nhtrack_output;

/** Status of every call. Domain codes are 1 + the NHTRACK_MARGIN_* index. */
typedef enum nhtrack_status {
    NHTRACK_OK = 0,
    NHTRACK_ERR_D_WITHIN_R = 1,              /**< |d| >= R */
    NHTRACK_ERR_THETA_WITHIN_HALF_PI = 2,    /**< |theta| >= pi/2 */
    NHTRACK_ERR_BETA_WITHIN_HALF_PI = 3,     /**< |beta| >= pi/2 */
    NHTRACK_ERR_ONE_MINUS_CURV_D_POSITIVE = 4, /**< 1 - curv d <= 0 */
    NHTRACK_ERR_V1_REF_AT_LEAST_EPS_V = 5,   /**< v1* < eps_v */
    NHTRACK_ERR_BHAT_ABOVE_B_L = 6,          /**< state: bhat < 1/l_max */
    NHTRACK_ERR_BHAT_BELOW_B_U = 7,          /**< state: bhat > 1/l_min */
    NHTRACK_ERR_CHAT_ABOVE_C_L = 8,          /**< state: chat < 1/r_max */
    NHTRACK_ERR_CHAT_BELOW_C_U = 9,          /**< state: chat > 1/r_min */
    NHTRACK_ERR_WHAT1_WITHIN_W_MAX1 = 10,    /**< state: |what1| > w_max1 */
    NHTRACK_ERR_WHAT2_WITHIN_W_MAX2 = 11,    /**< state: |what2| > w_max2 */
    NHTRACK_ERR_NONFINITE_INPUT = 12,        /**< NaN or Inf in an input or the state */
    NHTRACK_ERR_INVALID_PARAMS = 13,         /**< nhtrack_validate() failed */
    NHTRACK_ERR_INVALID_SAMPLE_TIME = 14,    /**< Ts < 0 or not finite */
    NHTRACK_ERR_NONFINITE_OUTPUT = 15,       /**< the law overflowed (e.g. theta -> pi/2) */
    NHTRACK_ERR_NULL_POINTER = 16            /**< a required pointer was NULL */
} nhtrack_status;

/**
 * Check the parameters. Returns NHTRACK_OK or NHTRACK_ERR_INVALID_PARAMS; when
 * `why` is not NULL it receives a static string naming the violated rule
 * (NULL when valid; "" under NHTRACK_NO_STATUS_STRINGS).
 */
nhtrack_status nhtrack_validate(const nhtrack_params *params, const char **why);

/** Validate the parameters and set the state to (b0, c0, 0, 0). State untouched on error. */
nhtrack_status nhtrack_init(nhtrack_state *state, const nhtrack_params *params);

/**
 * One sample period of the sampled-data controller.
 *
 * Validates the parameters on every call; see nhtrack_step_validated() for the
 * call that takes a handle validated once.
 * Computes the torques at the measurement and advances the estimates by the
 * projection of (10), (14) and of the offset estimates over Ts:
 *   (bhat, chat, what1, what2) <- clamp(state + Ts * (bhat_dot, chat_dot, what1_dot, what2_dot))
 * into [1/l_max, 1/l_min] x [1/r_max, 1/r_min] x [-w_max1, w_max1] x [-w_max2, w_max2].
 * Checks, in this order: pointers, parameters, Ts, finiteness of every input and
 * of the state, the domain margins (generated domain function, all eleven), and the
 * finiteness of every output.
 * On any error the state is unchanged and the output is the safe value: every
 * field 0 except the *_next fields = the unchanged state and, for domain errors
 * and NHTRACK_ERR_NONFINITE_OUTPUT, margin[] as evaluated. Apply zero torque.
 * Never returns a non-finite output together with NHTRACK_OK.
 */
nhtrack_status nhtrack_step(nhtrack_state *state, const nhtrack_params *params,
                            const nhtrack_measurement *meas, const nhtrack_reference *ref,
                            const nhtrack_path_sample *path, nhtrack_real Ts,
                            nhtrack_output *out);

/**
 * The continuous-time law at given estimates (Ts = 0); nothing is advanced.
 *
 * For callers that integrate the estimates' rates themselves (e.g. inside an RK4
 * step, then clamp). Same checks and safe output as nhtrack_step() except that
 * the six estimate-interval margins are reported but not enforced: an integrator
 * stage may lie outside the intervals by one step before the clamp.
 */
nhtrack_status nhtrack_evaluate(const nhtrack_state *est, const nhtrack_params *params,
                                const nhtrack_measurement *meas,
                                const nhtrack_reference *ref,
                                const nhtrack_path_sample *path, nhtrack_output *out);

/**
 * Validate `params` once and store them in the handle `cfg` (see nhtrack_config).
 * Same rules and `why` as nhtrack_validate(); on error `cfg` is left unchanged (a
 * handle that was valid stays valid with its old parameters).
 */
nhtrack_status nhtrack_configure(nhtrack_config *cfg, const nhtrack_params *params,
                                 const char **why);

/** state = (b0, c0, 0, 0) of a configured handle. State untouched on error. */
nhtrack_status nhtrack_reset(nhtrack_state *state, const nhtrack_config *cfg);

/**
 * Run-time re-tuning: validate `params` once, store them in `cfg`, and project the
 * current estimates into the new intervals:
 *   bhat <- min(max(bhat, 1/l_max), 1/l_min), chat <- min(max(chat, 1/r_max), 1/r_min),
 *   what_i <- min(max(what_i, -w_max_i), w_max_i)
 * (the projections of the update laws; an estimate already inside is unchanged), so that
 * new bounds which exclude the current estimate do not latch the controller into a
 * domain error. All or nothing: on an error (invalid parameters, NULL, a
 * non-finite estimate) neither `cfg` nor `state` changes.
 */
nhtrack_status nhtrack_retune(nhtrack_config *cfg, nhtrack_state *state,
                              const nhtrack_params *params, const char **why);

/**
 * nhtrack_step() with parameters validated by nhtrack_configure() / nhtrack_retune():
 * the same checks (except the parameter rules, replaced by a check that `cfg` is a
 * configured handle), outputs and safe value.
 */
nhtrack_status nhtrack_step_validated(nhtrack_state *state, const nhtrack_config *cfg,
                                      const nhtrack_measurement *meas,
                                      const nhtrack_reference *ref,
                                      const nhtrack_path_sample *path, nhtrack_real Ts,
                                      nhtrack_output *out);

/** nhtrack_evaluate() with a configured handle (see nhtrack_step_validated()). */
nhtrack_status nhtrack_evaluate_validated(const nhtrack_state *est, const nhtrack_config *cfg,
                                          const nhtrack_measurement *meas,
                                          const nhtrack_reference *ref,
                                          const nhtrack_path_sample *path,
                                          nhtrack_output *out);

/** 1 if margin i is strict (> 0 required), 0 if >= 0 suffices, -1 if i is out of range. */
int nhtrack_margin_is_strict(int i);

/** Short English description of a status ("ok", "|d| < R violated", ...); "" when
 *  nhtrack.c was built with NHTRACK_NO_STATUS_STRINGS. */
const char *nhtrack_status_string(nhtrack_status status);

/** NHTRACK_VERSION of the library (compare with the header's to catch a stale build). */
long nhtrack_version(void);

/**
 * The version and build configuration of the library, e.g.
 * "nhtrack 0.2.0 real=double h=tan status-strings=on derive=8ca4e789c1277dd4 casadi=3.8.2".
 */
const char *nhtrack_build_config(void);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* NHTRACK_H */
