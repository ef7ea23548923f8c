/*
 * nhtrack: robust adaptive tracking controller of a car-like robot (C API).
 *
 * Hand-written wrapper around the CasADi-generated controller C
 * (nhtrack_controller.c, or nhtrack_controller_f32.c in single precision).
 * C99, no dynamic memory, no mutable globals, reentrant: every call works only on
 * the structs it is given and on a bounded stack frame.
 *
 * Build options (define them the same way for every file of the bundle):
 *   NHTRACK_SINGLE_PRECISION  nhtrack_real is float and the float controller
 *                             (nhtrack_controller_f32.c, sinf/cosf/... only) is used;
 *                             default: double with nhtrack_controller.c.
 *   NHTRACK_H_IDENTITY        use the variant with h(d) = d (straight paths, curv = 0)
 *                             instead of h(d) = (2R/pi) tan(pi d / (2R)).
 * Do not compile with -ffast-math: the status checks rely on isfinite() and on
 * IEEE comparisons with NaN.
 */
#ifndef NHTRACK_H
#define NHTRACK_H

#include "nhtrack_layout.h"

#ifdef __cplusplus
extern "C" {
#endif

#ifdef NHTRACK_SINGLE_PRECISION
typedef float nhtrack_real;
#else
typedef double nhtrack_real;
#endif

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

/** Gains and known bounds (paper, Sections III-V). Check with nhtrack_validate(). */
typedef struct nhtrack_params {
    nhtrack_real k2, k3, k4;         /**< backstepping gains, > 0 */
    nhtrack_real kp11, kp12, kp22;   /**< Kp = [[kp11, kp12], [kp12, kp22]], positive definite */
    nhtrack_real gamma1, gamma2;     /**< adaptation gains of bhat (10) and chat (14), > 0 */
    nhtrack_real delta1, delta2;     /**< leakage of (10), (14) and robust-term width, > 0 */
    nhtrack_real b0, c0;             /**< leakage centres, b0 in [b_l, b_u], c0 in [c_l, c_u] */
    nhtrack_real l_min, l_max;       /**< wheelbase bounds, 0 < l_min <= l_max, 1/l_min finite [m] */
    nhtrack_real r_min, r_max;       /**< wheel radius bounds, 0 < r_min <= r_max, 1/r_min finite [m] */
    nhtrack_real R;                  /**< |d| < R is required, R > 0 [m] */
    nhtrack_real eps_v;              /**< v1* >= eps_v > 0 is required [m/s] */
    nhtrack_real lambda_paper;       /**< in [0, 1]: 1 = printed Lambda_1, 0 = derived one */
    nhtrack_real m_max, I_max, Is_max; /**< bounds of mass and inertias, >= 0 */
    nhtrack_real g_slope_max;        /**< bound of g sin(slope), >= 0 [m/s^2] */
} nhtrack_params;

/** Controller state: the estimates bhat of b = 1/l and chat of c = 1/r. */
typedef struct nhtrack_state {
    nhtrack_real bhat; /**< in [b_l, b_u] = [1/l_max, 1/l_min] */
    nhtrack_real chat; /**< in [c_l, c_u] = [1/r_max, 1/r_min] */
} nhtrack_state;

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
} nhtrack_diagnostics;

/** Result of nhtrack_step() / nhtrack_evaluate(). */
typedef struct nhtrack_output {
    nhtrack_real tau1, tau2;            /**< torques (13) [N m] */
    nhtrack_real bhat_dot, chat_dot;    /**< update laws (10), (14) with projection */
    nhtrack_real bhat_next, chat_next;  /**< estimates after the sample period */
    nhtrack_diagnostics diag;
    /** Domain margins, indexed by NHTRACK_MARGIN_*: the condition holds when the
     *  margin is > 0 (strict conditions) or >= 0 (see nhtrack_margin_is_strict). */
    nhtrack_real margin[NHTRACK_N_MARGINS];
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
    NHTRACK_ERR_NONFINITE_INPUT = 10,        /**< NaN or Inf in an input or the state */
    NHTRACK_ERR_INVALID_PARAMS = 11,         /**< nhtrack_validate() failed */
    NHTRACK_ERR_INVALID_SAMPLE_TIME = 12,    /**< Ts < 0 or not finite */
    NHTRACK_ERR_NONFINITE_OUTPUT = 13,       /**< the law overflowed (e.g. theta -> pi/2) */
    NHTRACK_ERR_NULL_POINTER = 14            /**< a required pointer was NULL */
} nhtrack_status;

/**
 * Check the parameters. Returns NHTRACK_OK or NHTRACK_ERR_INVALID_PARAMS; when
 * `why` is not NULL it receives a static string naming the violated rule
 * (NULL when valid).
 */
nhtrack_status nhtrack_validate(const nhtrack_params *params, const char **why);

/** Validate the parameters and set the state to (b0, c0). State untouched on error. */
nhtrack_status nhtrack_init(nhtrack_state *state, const nhtrack_params *params);

/**
 * One sample period of the sampled-data controller.
 *
 * Computes the torques at the measurement and advances the estimates by the
 * projection of (10), (14) over Ts:
 *   (bhat, chat) <- clamp((bhat, chat) + Ts * (bhat_dot, chat_dot))
 * into [1/l_max, 1/l_min] x [1/r_max, 1/r_min].
 * Checks, in this order: pointers, parameters, Ts, finiteness of every input and
 * of the state, the domain margins (generated domain function, all nine), and the
 * finiteness of every output.
 * On any error the state is unchanged and the output is the safe value: every
 * field 0 except bhat_next/chat_next = the unchanged state and, for domain errors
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
 * For callers that integrate bhat_dot, chat_dot themselves (e.g. inside an RK4
 * step, then clamp). Same checks and safe output as nhtrack_step() except that
 * the four estimate-interval margins are reported but not enforced: an integrator
 * stage may lie outside the intervals by one step before the clamp.
 */
nhtrack_status nhtrack_evaluate(const nhtrack_state *est, const nhtrack_params *params,
                                const nhtrack_measurement *meas,
                                const nhtrack_reference *ref,
                                const nhtrack_path_sample *path, nhtrack_output *out);

/** 1 if margin i is strict (> 0 required), 0 if >= 0 suffices, -1 if i is out of range. */
int nhtrack_margin_is_strict(int i);

/** Short English description of a status ("ok", "|d| < R violated", ...). */
const char *nhtrack_status_string(nhtrack_status status);

#ifdef __cplusplus
} /* extern "C" */
#endif

#endif /* NHTRACK_H */
