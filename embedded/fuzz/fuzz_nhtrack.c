/*
 * Coverage-guided fuzz target of the nhtrack C API: nhtrack_validate, nhtrack_init,
 * nhtrack_step and nhtrack_evaluate, with the contract of nhtrack.h checked as an
 * oracle on every call (abort() on a violation, so libFuzzer reports it); every call
 * is repeated through the validated handle (nhtrack_configure + the _validated
 * calls: byte-identical results) and nhtrack_retune is checked on each case:
 *
 *   - the status is the one nhtrack.h documents for the input, computed here
 *     independently: pointers, parameter rules, Ts, finiteness, the first failing
 *     margin of the generated domain function (the four estimate margins only
 *     for step), then the law's own outputs (finite: OK, else NONFINITE_OUTPUT);
 *   - NHTRACK_OK: every output field finite (torques, rates, next estimates,
 *     diagnostics, margins), equal to the generated law's outputs, and the next
 *     estimates inside [1/l_max, 1/l_min] x [1/r_max, 1/r_min]; step stores them;
 *   - any other status: the state unchanged (bitwise: a NaN state stays that NaN)
 *     and the safe output: all fields 0, next estimates = the state, margins as
 *     evaluated for domain errors and NONFINITE_OUTPUT, 0 otherwise.
 * AddressSanitizer and UBSan (-fno-sanitize-recover=all) turn memory errors and
 * undefined behaviour into findings as well.
 *
 * Input format. Random doubles almost never pass validation, so the input is
 * mostly a list of edits of a valid baseline case:
 *   byte 0     bits 0-1: baseline (0: the paper's Section V initial state;
 *              1: a mid-domain state on a path of varying curvature; 2: a straight
 *              path near the edges of the domain; 3: raw: every field read from
 *              the next N_FIELDS * sizeof(nhtrack_real) bytes, missing ones from 0);
 *              bits 2-4: steps - 1 (1..8 calls of nhtrack_step, state fed forward);
 *              bits 5-7 == 7: the next byte picks a pointer argument to pass NULL.
 *   then edits, each [field byte][op byte][payload]: field = byte % N_FIELDS (the
 *   38 reals of measurement, reference, path sample, params, state, Ts); op & 7:
 *     0 raw value (sizeof(nhtrack_real) bytes)   1 special value (NaN, inf, max, ...)
 *     2 a domain or validation boundary of that field (|d| = R, theta = pi/2,
 *       curv = 1/d, v1* = eps_v, bhat = 1/l_max, l_min = l_max, kp12^2 = kp11 kp22,
 *       ...), then moved by a signed byte of ulps
 *     3 move by a signed byte of ulps            4 scale by 2^(signed byte)
 *     5 relative change by int16 * 2^-(15 + op >> 3)   6 negate   7 copy a field.
 *
 * Build: see the bundle Makefile (`make fuzz`, `make sanitize`); C99, double or
 * float (-DNHTRACK_SINGLE_PRECISION), h = tan or identity (-DNHTRACK_H_IDENTITY),
 * like nhtrack.c.
 */
#include "fuzz_nhtrack.h"

#include "nhtrack.h"

#include <float.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

/* The generated functions behind the API: the oracle calls them directly. */
#ifdef NHTRACK_SINGLE_PRECISION
#include "nhtrack_controller_f32.h"
typedef casadi_real_f32 gen_real;
#ifdef NHTRACK_H_IDENTITY
#define LAW nhtrack_controller_lin_f32
#else
#define LAW nhtrack_controller_f32
#endif
#define DOM nhtrack_controller_domain_f32
#define R_(x) x##f
#define REAL_MAX FLT_MAX
#define REAL_MIN FLT_MIN
#define REAL_EPS FLT_EPSILON
#define r_nextafter nextafterf
#define r_ldexp ldexpf
#define r_sqrt sqrtf
#define r_fabs fabsf
#else
#include "nhtrack_controller.h"
typedef casadi_real gen_real;
#ifdef NHTRACK_H_IDENTITY
#define LAW nhtrack_controller_lin
#else
#define LAW nhtrack_controller
#endif
#define DOM nhtrack_controller_domain
#define R_(x) x
#define REAL_MAX DBL_MAX
#define REAL_MIN DBL_MIN
#define REAL_EPS DBL_EPSILON
#define r_nextafter nextafter
#define r_ldexp ldexp
#define r_sqrt sqrt
#define r_fabs fabs
#endif

/* Work sizes of a generated function: SZ(LAW, SZ_W) -> nhtrack_controller_SZ_W. */
#define SZ_(fn, what) fn##_##what
#define SZ(fn, what) SZ_(fn, what)
#define MAX2(a, b) ((a) > (b) ? (a) : (b))

/* ------------------------------------------------------------------ the case */

typedef struct fuzz_case {
    nhtrack_measurement meas;
    nhtrack_reference ref;
    nhtrack_path_sample path;
    nhtrack_params prm;
    nhtrack_state state;
    nhtrack_real Ts;
} fuzz_case;

/* The reals of a case; the parameters are every field of nhtrack_params.h. */
#define FIELDS_IN(X)                                                                       \
    X(meas.s) X(meas.d) X(meas.theta) X(meas.beta) X(meas.v1) X(meas.v2)                   \
    X(ref.v1) X(ref.v1_dot)                                                                \
    X(path.curv) X(path.curv_1) X(path.curv_2) X(path.curv_3)
#define FIELDS_STATE(X) X(state.bhat) X(state.chat) X(state.what1) X(state.what2) X(Ts)

#define FIELD_OFFSET(m) offsetof(fuzz_case, m),
#define FIELD_NAME(m) #m,
#define PRM_OFFSET(field, index, rule) offsetof(fuzz_case, prm.field),
#define PRM_NAME(field, index, rule) "prm." #field,
static const size_t field_offset[] = {FIELDS_IN(FIELD_OFFSET) NHTRACK_PARAM_LIST(PRM_OFFSET)
                                      FIELDS_STATE(FIELD_OFFSET)};
static const char *const field_name[] = {FIELDS_IN(FIELD_NAME) NHTRACK_PARAM_LIST(PRM_NAME)
                                         FIELDS_STATE(FIELD_NAME)};
#define N_FIELDS ((int)(sizeof field_offset / sizeof field_offset[0]))

static nhtrack_real *field(fuzz_case *c, int f)
{
    return (nhtrack_real *)(void *)((char *)c + field_offset[f]);
}

static nhtrack_real field_value(const fuzz_case *c, int f)
{
    return *(const nhtrack_real *)(const void *)((const char *)c + field_offset[f]);
}

/* nhtrack_params field -> generated parameter index (as nhtrack.c packs them). */
static void pack_params(const nhtrack_params *prm, nhtrack_real p[NHTRACK_SIZE_P])
{
#define PACK(field, index, rule) p[NHTRACK_P_##index] = prm->field;
    NHTRACK_PARAM_LIST(PACK)
#undef PACK
}

/* Index of a field by its member name (for the boundary edits and the seeds). */
static int field_index(const char *name)
{
    int f;
    for (f = 0; f < N_FIELDS; ++f) {
        if (strcmp(field_name[f], name) == 0) {
            return f;
        }
    }
    abort(); /* a typo in this file */
}

static void paper_params(nhtrack_params *p)
{
    static const nhtrack_params paper = NHTRACK_PARAMS_PAPER;
    *p = paper;
}

static void baseline(fuzz_case *c, int which)
{
    memset(c, 0, sizeof *c);
    paper_params(&c->prm);
    switch (which) {
    case 0: /* Section V: q(0) on the circle of radius 5 m, v1* = 3 m/s, (b0, c0). */
        c->meas.d = 1; c->meas.theta = R_(-0.7328); c->meas.beta = R_(-0.041);
        c->ref.v1 = 3;
        c->path.curv = R_(0.2);
        c->state.bhat = R_(0.91); c->state.chat = 2;
        c->Ts = R_(1e-3);
        break;
    case 1: /* inside the domain, every input non-zero, the printed Lambda. */
        c->meas.s = R_(12.5); c->meas.d = R_(-0.8); c->meas.theta = R_(0.4);
        c->meas.beta = R_(-0.3); c->meas.v1 = R_(2.5); c->meas.v2 = R_(0.7);
        c->ref.v1 = R_(1.5); c->ref.v1_dot = R_(-0.4);
        c->path.curv = R_(0.05); c->path.curv_1 = R_(0.01);
        c->path.curv_2 = R_(-0.002); c->path.curv_3 = R_(0.0005);
        c->prm.kp12 = R_(0.3); c->prm.lambda_paper = 1; c->prm.g_slope_max = R_(0.5);
        c->state.bhat = R_(1.1); c->state.chat = R_(3.5);
        c->Ts = R_(5e-3);
        break;
    default: /* straight path, near |d| = R, |theta|, |beta| = pi/2, v1* = eps_v,
              * bhat = 1/l_max and chat = 1/r_min exactly, Ts = 0. */
        c->meas.s = 3; c->meas.d = R_(4.9); c->meas.theta = R_(1.5);
        c->meas.beta = R_(-1.5); c->meas.v1 = R_(0.1); c->meas.v2 = -2;
        c->ref.v1 = c->prm.eps_v;
        c->state.bhat = R_(1.0) / c->prm.l_max; c->state.chat = R_(1.0) / c->prm.r_min;
        break;
    }
}

/* ------------------------------------------------------------------ decoding */

typedef struct reader {
    const uint8_t *p;
    size_t n;
} reader;

static int take(reader *r, void *dst, size_t k)
{
    if (r->n < k) {
        return 0;
    }
    memcpy(dst, r->p, k);
    r->p += k;
    r->n -= k;
    return 1;
}

static int take_byte(reader *r, int dflt)
{
    uint8_t b;
    return take(r, &b, 1) ? (int)b : dflt;
}

static int take_int8(reader *r)
{
    return take_byte(r, 128) - 128;
}

static nhtrack_real special_value(int k)
{
    static const int n = 24;
    switch (k % n) {
    case 0: return (nhtrack_real)NAN;
    case 1: return -(nhtrack_real)NAN;
    case 2: return (nhtrack_real)INFINITY;
    case 3: return -(nhtrack_real)INFINITY;
    case 4: return R_(0.0);
    case 5: return -R_(0.0);
    case 6: return R_(1.0);
    case 7: return -R_(1.0);
    case 8: return REAL_MAX;
    case 9: return -REAL_MAX;
    case 10: return REAL_MIN;
    case 11: return -REAL_MIN;
    case 12: return r_nextafter(R_(0.0), R_(1.0)); /* smallest subnormal */
    case 13: return -r_nextafter(R_(0.0), R_(1.0));
    case 14: return REAL_EPS;
    case 15: return R_(1e30);
    case 16: return -R_(1e30);
    case 17: return R_(1e-30);
    case 18: return R_(1.5707963267948966);
    case 19: return -R_(1.5707963267948966);
    case 20: return R_(1e10);
    case 21: return -R_(1e10);
    case 22: return R_(0.5);
    default: return 2;
    }
}

/* A boundary of field f given the rest of the case; `alt` picks sign/alternative. */
static nhtrack_real boundary_value(const fuzz_case *c, int f, int alt)
{
    const nhtrack_params *p = &c->prm;
    const nhtrack_real sign = (alt & 1) ? R_(-1.0) : R_(1.0);
    const int second = (alt >> 1) & 1;
    const char *name = field_name[f];
    if (strcmp(name, "meas.d") == 0) {
        return second && c->path.curv != 0 ? R_(1.0) / c->path.curv : sign * p->R;
    }
    if (strcmp(name, "meas.theta") == 0 || strcmp(name, "meas.beta") == 0) {
        return sign * R_(1.5707963267948966);
    }
    if (strcmp(name, "path.curv") == 0) {
        return c->meas.d != 0 ? R_(1.0) / c->meas.d : R_(0.0);
    }
    if (strcmp(name, "ref.v1") == 0) {
        return p->eps_v;
    }
    if (strcmp(name, "state.bhat") == 0 || strcmp(name, "prm.b0") == 0) {
        return R_(1.0) / (second ? p->l_min : p->l_max);
    }
    if (strcmp(name, "state.chat") == 0 || strcmp(name, "prm.c0") == 0) {
        return R_(1.0) / (second ? p->r_min : p->r_max);
    }
    if (strcmp(name, "state.what1") == 0) {
        return sign * p->w_max1; /* the offset box |what1| <= w_max1 */
    }
    if (strcmp(name, "state.what2") == 0) {
        return sign * p->w_max2;
    }
    if (strcmp(name, "prm.l_min") == 0) {
        return second ? R_(1.0) / p->b0 : p->l_max;
    }
    if (strcmp(name, "prm.l_max") == 0) {
        return second ? R_(1.0) / p->b0 : p->l_min;
    }
    if (strcmp(name, "prm.r_min") == 0) {
        return second ? R_(1.0) / p->c0 : p->r_max;
    }
    if (strcmp(name, "prm.r_max") == 0) {
        return second ? R_(1.0) / p->c0 : p->r_min;
    }
    if (strcmp(name, "prm.kp12") == 0) {
        return sign * r_sqrt(p->kp11 * p->kp22);
    }
    if (strcmp(name, "prm.kp22") == 0) {
        return p->kp11 != 0 ? p->kp12 * p->kp12 / p->kp11 : R_(0.0);
    }
    if (strcmp(name, "prm.lambda_paper") == 0) {
        return second ? R_(1.0) : R_(0.0);
    }
    if (strcmp(name, "prm.R") == 0) {
        return r_fabs(c->meas.d);
    }
    if (strcmp(name, "prm.eps_v") == 0) {
        return c->ref.v1;
    }
    return R_(0.0); /* gains, bounds >= 0, Ts, s, v, curvature derivatives */
}

static nhtrack_real move_ulps(nhtrack_real x, int k)
{
    const nhtrack_real to = k < 0 ? -(nhtrack_real)INFINITY : (nhtrack_real)INFINITY;
    for (; k != 0; k += k < 0 ? 1 : -1) {
        x = r_nextafter(x, to);
    }
    return x;
}

static void apply_edit(fuzz_case *c, reader *r)
{
    const int f = take_byte(r, 0) % N_FIELDS;
    const int op = take_byte(r, 0);
    nhtrack_real *x = field(c, f);
    nhtrack_real v;
    switch (op & 7) {
    case 0:
        if (take(r, &v, sizeof v)) {
            *x = v;
        }
        break;
    case 1:
        *x = special_value(op >> 3);
        break;
    case 2:
        *x = move_ulps(boundary_value(c, f, op >> 3), take_int8(r) / 8);
        break;
    case 3:
        *x = move_ulps(*x, take_int8(r));
        break;
    case 4:
        *x = r_ldexp(*x, take_int8(r));
        break;
    case 5: {
        const int hi = take_int8(r), lo = take_byte(r, 0);
        const nhtrack_real rel = r_ldexp((nhtrack_real)(hi * 256 + lo), -15 - (op >> 3));
        *x = *x + *x * rel;
        break;
    }
    case 6:
        *x = -*x;
        break;
    default:
        *x = *field(c, take_byte(r, 0) % N_FIELDS);
        break;
    }
}

/* ------------------------------------------------------------------ oracle */

static const fuzz_case *current; /* printed by fail(); the target is single-threaded */
static unsigned long status_count[NHTRACK_ERR_NULL_POINTER + 1];

const unsigned long *nhtrack_fuzz_status_counts(int *n)
{
    *n = (int)(sizeof status_count / sizeof status_count[0]);
    return status_count;
}

static void fail(const char *call, const char *what, int status)
{
    int f;
    fprintf(stderr, "nhtrack fuzz: contract violated by %s: %s (status %d: %s)\ncase:\n",
            call, what, status, nhtrack_status_string((nhtrack_status)status));
    if (current != NULL) {
        for (f = 0; f < N_FIELDS; ++f) {
            fprintf(stderr, "  %-17s = %.17g\n", field_name[f], (double)field_value(current, f));
        }
    }
    abort();
}

#define REQUIRE(call, cond, status)                                                        \
    do {                                                                                   \
        if (!(cond)) {                                                                     \
            fail(call, #cond, (int)(status));                                              \
        }                                                                                  \
    } while (0)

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

static int all_zero(const nhtrack_real *x, int n)
{
    int i;
    for (i = 0; i < n; ++i) {
        if (!(x[i] == 0)) {
            return 0;
        }
    }
    return 1;
}

/* The per-field rules of params.def (the RULE column of NHTRACK_PARAM_LIST). */
enum { FUZZ_RULE_POSITIVE, FUZZ_RULE_NONNEGATIVE, FUZZ_RULE_REAL, FUZZ_RULE_UNIT,
       FUZZ_RULE_POSITIVE_OR_INF };
static int rule_ok(int rule, nhtrack_real x)
{
    switch (rule) {
    case FUZZ_RULE_POSITIVE: return isfinite(x) && x > 0;
    case FUZZ_RULE_NONNEGATIVE: return isfinite(x) && x >= 0;
    case FUZZ_RULE_UNIT: return isfinite(x) && x >= 0 && x <= 1;
    case FUZZ_RULE_POSITIVE_OR_INF: return !isnan(x) && x > 0;
    default: return isfinite(x);
    }
}

/* The parameter rules as nhtrack.h and the bundle README state them. */
static int params_valid(const nhtrack_params *p)
{
#define RULE_OK(field, index, rule) && rule_ok(FUZZ_RULE_##rule, p->field)
    return 1 NHTRACK_PARAM_LIST(RULE_OK)
#undef RULE_OK
        && p->kp11 * p->kp22 - p->kp12 * p->kp12 > 0
        && p->l_min > 0 && p->l_min <= p->l_max && p->r_min > 0 && p->r_min <= p->r_max
        && isfinite(R_(1.0) / p->l_min) && isfinite(R_(1.0) / p->r_min)
        && p->b0 >= R_(1.0) / p->l_max && p->b0 <= R_(1.0) / p->l_min
        && p->c0 >= R_(1.0) / p->r_max && p->c0 <= R_(1.0) / p->r_min
        && p->m_min <= p->m_max && (!(p->Is_max > 0) || p->Is_min <= p->Is_max);
}

static int is_estimate_margin(int i)
{
    return i == NHTRACK_MARGIN_BHAT_ABOVE_B_L || i == NHTRACK_MARGIN_BHAT_BELOW_B_U
        || i == NHTRACK_MARGIN_CHAT_ABOVE_C_L || i == NHTRACK_MARGIN_CHAT_BELOW_C_U
        || i == NHTRACK_MARGIN_WHAT1_WITHIN_W_MAX1 || i == NHTRACK_MARGIN_WHAT2_WITHIN_W_MAX2;
}

/* What one call must return, from the generated functions called directly. */
typedef struct expected {
    nhtrack_status status;
    int have_margins; /* margins evaluated (domain errors, NONFINITE_OUTPUT, OK) */
    nhtrack_real margin[NHTRACK_N_MARGINS];
    nhtrack_real tau[NHTRACK_SIZE_TAU], est_dot[NHTRACK_SIZE_EST_DOT];
    nhtrack_real est_next[NHTRACK_SIZE_EST_NEXT], diag[NHTRACK_SIZE_DIAG];
} expected;

static void oracle(const fuzz_case *c, const nhtrack_state *est, nhtrack_real Ts, int enforce,
                   expected *e)
{
    const nhtrack_real q[NHTRACK_SIZE_Q] = {c->meas.s, c->meas.d, c->meas.theta, c->meas.beta};
    const nhtrack_real v[NHTRACK_SIZE_V] = {c->meas.v1, c->meas.v2};
    const nhtrack_real s[NHTRACK_SIZE_EST] = {est->bhat, est->chat, est->what1, est->what2};
    const nhtrack_real r[NHTRACK_SIZE_REF] = {c->ref.v1, c->ref.v1_dot};
    const nhtrack_real k[NHTRACK_SIZE_PATH] = {c->path.curv, c->path.curv_1, c->path.curv_2,
                                               c->path.curv_3};
    nhtrack_real p[NHTRACK_SIZE_P];
    const gen_real *arg[MAX2(SZ(LAW, SZ_ARG), SZ(DOM, SZ_ARG))];
    gen_real *res[MAX2(SZ(LAW, SZ_RES), SZ(DOM, SZ_RES))];
    casadi_int iw[MAX2(SZ(LAW, SZ_IW), SZ(DOM, SZ_IW)) + 1];
    gen_real w[MAX2(SZ(LAW, SZ_W), SZ(DOM, SZ_W)) + 1];
    int i;
    memset(e, 0, sizeof *e);
    pack_params(&c->prm, p);
    if (!params_valid(&c->prm)) {
        e->status = NHTRACK_ERR_INVALID_PARAMS;
        return;
    }
    if (!(isfinite(Ts) && Ts >= 0)) {
        e->status = NHTRACK_ERR_INVALID_SAMPLE_TIME;
        return;
    }
    if (!(all_finite(q, NHTRACK_SIZE_Q) && all_finite(v, NHTRACK_SIZE_V)
          && all_finite(s, NHTRACK_SIZE_EST) && all_finite(r, NHTRACK_SIZE_REF)
          && all_finite(k, NHTRACK_SIZE_PATH))) {
        e->status = NHTRACK_ERR_NONFINITE_INPUT;
        return;
    }
    arg[NHTRACK_DOMAIN_IN_Q] = q;
    arg[NHTRACK_DOMAIN_IN_EST] = s;
    arg[NHTRACK_DOMAIN_IN_REF] = r;
    arg[NHTRACK_DOMAIN_IN_PATH] = k;
    arg[NHTRACK_DOMAIN_IN_P] = p;
    res[0] = e->margin;
    DOM(arg, res, iw, w, 0);
    e->have_margins = 1;
    for (i = 0; i < NHTRACK_N_MARGINS; ++i) {
        const int holds = nhtrack_margin_is_strict(i) ? e->margin[i] > 0 : e->margin[i] >= 0;
        if (!holds && (enforce || !is_estimate_margin(i))) {
            e->status = (nhtrack_status)(NHTRACK_ERR_D_WITHIN_R + i);
            return;
        }
    }
    arg[NHTRACK_IN_Q] = q;
    arg[NHTRACK_IN_V] = v;
    arg[NHTRACK_IN_EST] = s;
    arg[NHTRACK_IN_REF] = r;
    arg[NHTRACK_IN_PATH] = k;
    arg[NHTRACK_IN_P] = p;
    arg[NHTRACK_IN_TS] = &Ts;
    res[NHTRACK_OUT_TAU] = e->tau;
    res[NHTRACK_OUT_EST_DOT] = e->est_dot;
    res[NHTRACK_OUT_EST_NEXT] = e->est_next;
    res[NHTRACK_OUT_DIAG] = e->diag;
    LAW(arg, res, iw, w, 0);
    e->status = all_finite(e->tau, NHTRACK_SIZE_TAU) && all_finite(e->est_dot, NHTRACK_SIZE_EST_DOT)
                        && all_finite(e->est_next, NHTRACK_SIZE_EST_NEXT)
                        && all_finite(e->diag, NHTRACK_SIZE_DIAG)
                    ? NHTRACK_OK
                    : NHTRACK_ERR_NONFINITE_OUTPUT;
}

static void diag_array(const nhtrack_diagnostics *d, nhtrack_real g[NHTRACK_SIZE_DIAG])
{
    g[NHTRACK_DIAG_Z2] = d->z2; g[NHTRACK_DIAG_Z3] = d->z3; g[NHTRACK_DIAG_Z4] = d->z4;
    g[NHTRACK_DIAG_ALPHA5] = d->alpha5; g[NHTRACK_DIAG_U1] = d->u1;
    g[NHTRACK_DIAG_U_TILDE1] = d->u_tilde1; g[NHTRACK_DIAG_U_TILDE2] = d->u_tilde2;
    g[NHTRACK_DIAG_CHI] = d->chi; g[NHTRACK_DIAG_V_KNOWN] = d->V_known;
    g[NHTRACK_DIAG_PI] = d->Pi; g[NHTRACK_DIAG_ZETA2] = d->zeta2;
    g[NHTRACK_DIAG_LAMBDA1] = d->Lambda1; g[NHTRACK_DIAG_LAMBDA2] = d->Lambda2;
    g[NHTRACK_DIAG_DELTA1] = d->Delta1; g[NHTRACK_DIAG_DELTA2] = d->Delta2;
    g[NHTRACK_DIAG_ETA_DOT_BOUND] = d->eta_dot_bound;
    g[NHTRACK_DIAG_PSI_DOT_BOUND] = d->psi_dot_bound;
    g[NHTRACK_DIAG_BHAT_CUT] = d->bhat_cut; g[NHTRACK_DIAG_CHAT_CUT] = d->chat_cut;
    g[NHTRACK_DIAG_TAU_RAW1] = d->tau_raw1; g[NHTRACK_DIAG_TAU_RAW2] = d->tau_raw2;
    g[NHTRACK_DIAG_LIMITED1] = d->limited1; g[NHTRACK_DIAG_LIMITED2] = d->limited2;
    g[NHTRACK_DIAG_IMPLAUSIBLE] = d->implausible;
    g[NHTRACK_DIAG_DELTA2_EFF1] = d->delta2_eff1; g[NHTRACK_DIAG_DELTA2_EFF2] = d->delta2_eff2;
    g[NHTRACK_DIAG_DAMPING_B] = d->damping_b;
    g[NHTRACK_DIAG_WHAT_CUT1] = d->what_cut1; g[NHTRACK_DIAG_WHAT_CUT2] = d->what_cut2;
}

#define SAME(a, b) (memcmp(&(a), &(b), sizeof(a)) == 0)

/* The output contract of one call that returned `st`, expected `e`; `state` is the
 * state (or estimates) before the call, NULL when the call got NULL for it. */
static void check_output(const char *call, nhtrack_status st, const expected *e,
                         const nhtrack_output *out, const nhtrack_state *state,
                         const nhtrack_params *prm)
{
    nhtrack_real g[NHTRACK_SIZE_DIAG];
    const char *text = nhtrack_status_string(st);
    REQUIRE(call, text != NULL && text[0] != '\0' && strcmp(text, "unknown status") != 0, st);
    diag_array(&out->diag, g);
    if (st == NHTRACK_OK) {
        const nhtrack_real b_l = R_(1.0) / prm->l_max, b_u = R_(1.0) / prm->l_min;
        const nhtrack_real c_l = R_(1.0) / prm->r_max, c_u = R_(1.0) / prm->r_min;
        REQUIRE(call, isfinite(out->tau1) && isfinite(out->tau2), st);
        REQUIRE(call, isfinite(out->bhat_dot) && isfinite(out->chat_dot), st);
        REQUIRE(call, isfinite(out->bhat_next) && isfinite(out->chat_next), st);
        REQUIRE(call, isfinite(out->what1_dot) && isfinite(out->what2_dot), st);
        REQUIRE(call, r_fabs(out->what1_next) <= prm->w_max1
                          && r_fabs(out->what2_next) <= prm->w_max2, st);
        REQUIRE(call, all_finite(g, NHTRACK_SIZE_DIAG), st);
        REQUIRE(call, all_finite(out->margin, NHTRACK_N_MARGINS), st);
        REQUIRE(call, b_l <= out->bhat_next && out->bhat_next <= b_u, st);
        REQUIRE(call, c_l <= out->chat_next && out->chat_next <= c_u, st);
        REQUIRE(call, SAME(out->tau1, e->tau[NHTRACK_TAU_TAU1])
                          && SAME(out->tau2, e->tau[NHTRACK_TAU_TAU2]), st);
        REQUIRE(call, SAME(out->bhat_dot, e->est_dot[NHTRACK_EST_DOT_BHAT_DOT])
                          && SAME(out->chat_dot, e->est_dot[NHTRACK_EST_DOT_CHAT_DOT]), st);
        REQUIRE(call, SAME(out->bhat_next, e->est_next[NHTRACK_EST_NEXT_BHAT_NEXT])
                          && SAME(out->chat_next, e->est_next[NHTRACK_EST_NEXT_CHAT_NEXT]), st);
        REQUIRE(call, SAME(out->what1_dot, e->est_dot[NHTRACK_EST_DOT_WHAT1_DOT])
                          && SAME(out->what2_dot, e->est_dot[NHTRACK_EST_DOT_WHAT2_DOT]), st);
        REQUIRE(call, SAME(out->what1_next, e->est_next[NHTRACK_EST_NEXT_WHAT1_NEXT])
                          && SAME(out->what2_next, e->est_next[NHTRACK_EST_NEXT_WHAT2_NEXT]), st);
        REQUIRE(call, memcmp(g, e->diag, sizeof g) == 0, st);
        REQUIRE(call, memcmp(out->margin, e->margin, sizeof e->margin) == 0, st);
        /* The flags are the generated law's limit and plausibility outputs; a limited
         * channel is at its limit, and while one is the update laws are held. */
        REQUIRE(call, ((out->flags & NHTRACK_FLAG_TAU1_LIMITED) != 0) == (e->diag[NHTRACK_DIAG_LIMITED1] != 0)
                          && ((out->flags & NHTRACK_FLAG_TAU2_LIMITED) != 0) == (e->diag[NHTRACK_DIAG_LIMITED2] != 0)
                          && ((out->flags & NHTRACK_FLAG_IMPLAUSIBLE) != 0) == (e->diag[NHTRACK_DIAG_IMPLAUSIBLE] != 0)
                          && (out->flags & ~7u) == 0, st);
        REQUIRE(call, r_fabs(out->tau1) <= prm->tau_max1 && r_fabs(out->tau2) <= prm->tau_max2, st);
        if (out->flags & NHTRACK_FLAG_TAU1_LIMITED) {
            REQUIRE(call, r_fabs(out->tau1) == prm->tau_max1, st);
        }
        if (out->flags & NHTRACK_FLAG_TAU2_LIMITED) {
            REQUIRE(call, r_fabs(out->tau2) == prm->tau_max2, st);
        }
        if (out->flags & (NHTRACK_FLAG_TAU1_LIMITED | NHTRACK_FLAG_TAU2_LIMITED)) {
            REQUIRE(call, out->bhat_dot == 0 && out->chat_dot == 0, st);
            REQUIRE(call, out->what1_dot == 0 && out->what2_dot == 0, st);
        }
        return;
    }
    REQUIRE(call, out->flags == 0u, st);
    REQUIRE(call, out->tau1 == 0 && out->tau2 == 0, st);
    REQUIRE(call, out->bhat_dot == 0 && out->chat_dot == 0, st);
    REQUIRE(call, out->what1_dot == 0 && out->what2_dot == 0, st);
    REQUIRE(call, all_zero(g, NHTRACK_SIZE_DIAG), st);
    if (state != NULL) {
        REQUIRE(call, SAME(out->bhat_next, state->bhat) && SAME(out->chat_next, state->chat), st);
        REQUIRE(call, SAME(out->what1_next, state->what1)
                          && SAME(out->what2_next, state->what2), st);
    } else {
        REQUIRE(call, out->bhat_next == 0 && out->chat_next == 0, st);
        REQUIRE(call, out->what1_next == 0 && out->what2_next == 0, st);
    }
    if (e->have_margins) {
        REQUIRE(call, memcmp(out->margin, e->margin, sizeof e->margin) == 0, st);
    } else {
        REQUIRE(call, all_zero(out->margin, NHTRACK_N_MARGINS), st);
    }
}

enum null_arg { NULL_NONE = -1, NULL_STATE, NULL_PARAMS, NULL_MEAS, NULL_REF, NULL_PATH,
                NULL_OUT, NULL_WHY, N_NULL_ARGS };

static void check_validate_and_init(fuzz_case *c, int null_arg)
{
    const nhtrack_params *p = null_arg == NULL_PARAMS ? NULL : &c->prm;
    const char *why = "unset";
    nhtrack_state s = c->state;
    nhtrack_status st = nhtrack_validate(p, null_arg == NULL_WHY ? NULL : &why);
    if (p == NULL) {
        REQUIRE("nhtrack_validate", st == NHTRACK_ERR_NULL_POINTER, st);
        REQUIRE("nhtrack_init", nhtrack_init(&s, NULL) == NHTRACK_ERR_NULL_POINTER, st);
        REQUIRE("nhtrack_init", SAME(s, c->state), st);
        return;
    }
    REQUIRE("nhtrack_validate", st == (params_valid(p) ? NHTRACK_OK : NHTRACK_ERR_INVALID_PARAMS),
            st);
    if (null_arg != NULL_WHY) {
        REQUIRE("nhtrack_validate", (st == NHTRACK_OK) == (why == NULL), st);
        REQUIRE("nhtrack_validate", why == NULL || why[0] != '\0', st);
    }
    REQUIRE("nhtrack_validate", nhtrack_validate(p, NULL) == st, st);
    REQUIRE("nhtrack_init", nhtrack_init(null_arg == NULL_STATE ? NULL : &s, p)
                                == (null_arg == NULL_STATE ? NHTRACK_ERR_NULL_POINTER : st),
            st);
    if (st == NHTRACK_OK && null_arg != NULL_STATE) {
        REQUIRE("nhtrack_init", SAME(s.bhat, p->b0) && SAME(s.chat, p->c0), st);
        REQUIRE("nhtrack_init", s.what1 == 0 && s.what2 == 0, st);
    } else {
        REQUIRE("nhtrack_init", SAME(s, c->state), st);
    }
}

/* The _validated call with a handle configured from the case's parameters: the same
 * status, output and state as the checked call, byte for byte (an invalid parameter
 * set leaves the handle unconfigured: NHTRACK_ERR_INVALID_PARAMS, as the checked call). */
static void check_validated(const fuzz_case *c, int step, const nhtrack_state *before,
                            nhtrack_status st_checked, const nhtrack_output *out_checked)
{
    const char *call = step ? "nhtrack_step_validated" : "nhtrack_evaluate_validated";
    nhtrack_config cfg;
    nhtrack_state s = *before;
    nhtrack_output out;
    nhtrack_status st;
    memset(&cfg, 0, sizeof cfg);
    (void)nhtrack_configure(&cfg, &c->prm, NULL);
    memset(&out, 0x5a, sizeof out);
    st = step ? nhtrack_step_validated(&s, &cfg, &c->meas, &c->ref, &c->path, c->Ts, &out)
              : nhtrack_evaluate_validated(&s, &cfg, &c->meas, &c->ref, &c->path, &out);
    REQUIRE(call, st == st_checked, st);
    REQUIRE(call, memcmp(&out, out_checked, sizeof out) == 0, st);
    REQUIRE(call, SAME(s, c->state), st);
}

/* nhtrack_retune from the paper's parameters to the case's: all or nothing, and a
 * success projects the state onto the new intervals. */
static void check_retune(const fuzz_case *c)
{
    static const nhtrack_params paper = NHTRACK_PARAMS_PAPER;
    nhtrack_config cfg, cfg0;
    nhtrack_state s = c->state;
    const char *why = NULL;
    const int valid = params_valid(&c->prm);
    const int finite = isfinite(s.bhat) && isfinite(s.chat) && isfinite(s.what1)
                       && isfinite(s.what2);
    nhtrack_status st;
    REQUIRE("nhtrack_configure", nhtrack_configure(&cfg, &paper, NULL) == NHTRACK_OK, 0);
    cfg0 = cfg;
    st = nhtrack_retune(&cfg, &s, &c->prm, &why);
    REQUIRE("nhtrack_retune", st == (!valid ? NHTRACK_ERR_INVALID_PARAMS
                                     : !finite ? NHTRACK_ERR_NONFINITE_INPUT : NHTRACK_OK), st);
    REQUIRE("nhtrack_retune", (why == NULL) == valid, st);
    if (st != NHTRACK_OK) {
        REQUIRE("nhtrack_retune", SAME(s, c->state) && memcmp(&cfg, &cfg0, sizeof cfg) == 0, st);
    } else {
        const nhtrack_real b_l = R_(1.0) / c->prm.l_max, b_u = R_(1.0) / c->prm.l_min;
        const nhtrack_real c_l = R_(1.0) / c->prm.r_max, c_u = R_(1.0) / c->prm.r_min;
        const nhtrack_real b = c->state.bhat, h = c->state.chat;
        const nhtrack_real b_want = b < b_l ? b_l : (b > b_u ? b_u : b);
        const nhtrack_real c_want = h < c_l ? c_l : (h > c_u ? c_u : h);
        const nhtrack_real w1 = c->state.what1, w2 = c->state.what2;
        const nhtrack_real m1 = c->prm.w_max1, m2 = c->prm.w_max2;
        const nhtrack_real w1_want = w1 < -m1 ? -m1 : (w1 > m1 ? m1 : w1);
        const nhtrack_real w2_want = w2 < -m2 ? -m2 : (w2 > m2 ? m2 : w2);
        REQUIRE("nhtrack_retune", SAME(s.bhat, b_want) && SAME(s.chat, c_want), st);
        REQUIRE("nhtrack_retune", SAME(s.what1, w1_want) && SAME(s.what2, w2_want), st);
    }
}

/* One nhtrack_step (step != 0) or nhtrack_evaluate call on the case, checked. */
static nhtrack_status check_call(fuzz_case *c, int step, int null_arg)
{
    const char *call = step ? "nhtrack_step" : "nhtrack_evaluate";
    const nhtrack_state before = c->state;
    nhtrack_state *state = null_arg == NULL_STATE ? NULL : &c->state;
    const nhtrack_params *prm = null_arg == NULL_PARAMS ? NULL : &c->prm;
    const nhtrack_measurement *meas = null_arg == NULL_MEAS ? NULL : &c->meas;
    const nhtrack_reference *ref = null_arg == NULL_REF ? NULL : &c->ref;
    const nhtrack_path_sample *path = null_arg == NULL_PATH ? NULL : &c->path;
    nhtrack_output out_buf, *out = null_arg == NULL_OUT ? NULL : &out_buf;
    expected e;
    nhtrack_status st;

    memset(&out_buf, 0x5a, sizeof out_buf); /* garbage: every field must be written */
    st = step ? nhtrack_step(state, prm, meas, ref, path, c->Ts, out)
              : nhtrack_evaluate(state, prm, meas, ref, path, out);
    if (null_arg != NULL_NONE && null_arg != NULL_WHY) {
        memset(&e, 0, sizeof e);
        e.status = NHTRACK_ERR_NULL_POINTER;
    } else {
        oracle(c, &before, step ? c->Ts : R_(0.0), step, &e);
    }
    if (st != e.status) {
        char what[96];
        sprintf(what, "status %d, expected %d (%s)", (int)st, (int)e.status,
                nhtrack_status_string(e.status));
        fail(call, what, (int)st);
    }
    ++status_count[st];
    if (st == NHTRACK_OK && step) {
        REQUIRE(call, SAME(c->state.bhat, out->bhat_next) && SAME(c->state.chat, out->chat_next),
                st);
        REQUIRE(call, SAME(c->state.what1, out->what1_next)
                          && SAME(c->state.what2, out->what2_next), st);
    } else {
        REQUIRE(call, SAME(c->state, before), st);
    }
    if (out != NULL) {
        check_output(call, st, &e, out, state != NULL ? &before : NULL, &c->prm);
    }
    if (null_arg == NULL_NONE || null_arg == NULL_WHY) {
        check_validated(c, step, &before, st, &out_buf);
    }
    return st;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    reader r;
    fuzz_case c;
    int header, steps, null_arg = NULL_NONE, k;

    r.p = data;
    r.n = size;
    header = take_byte(&r, 0);
    baseline(&c, header & 3);
    if ((header & 3) == 3) {
        for (k = 0; k < N_FIELDS; ++k) {
            nhtrack_real v = 0;
            (void)take(&r, &v, sizeof v);
            *field(&c, k) = v;
        }
    }
    steps = 1 + ((header >> 2) & 7);
    if ((header >> 5) == 7) {
        null_arg = take_byte(&r, 0) % N_NULL_ARGS;
    }
    while (r.n > 0) {
        apply_edit(&c, &r);
    }
    current = &c;

    check_validate_and_init(&c, null_arg);
    check_retune(&c);
    (void)check_call(&c, 0, null_arg);
    for (k = 0; k < steps; ++k) {
        if (check_call(&c, 1, null_arg) != NHTRACK_OK) {
            break;
        }
    }
    for (k = -2; k < NHTRACK_N_MARGINS + 2; ++k) {
        const int strict = nhtrack_margin_is_strict(k);
        REQUIRE("nhtrack_margin_is_strict",
                (k >= 0 && k < NHTRACK_N_MARGINS) ? (strict == 0 || strict == 1) : strict == -1,
                k);
    }
    current = NULL;
    return 0;
}

/* ------------------------------------------------------------------ seeds */

/* Seeds: a baseline with one edit each, chosen so that the seeds alone return every
 * status and sit on every boundary of the domain and of the parameter rules. */
typedef struct seed {
    int header;        /* byte 0 */
    const char *field; /* NULL: no edit */
    int op, arg, payload; /* op 1: special value `arg`; op 2: boundary `arg` moved by
                             `payload` ulps; op 7 (NULL-pointer seeds): payload = which */
} seed;

#define STEPS(n) (((n) - 1) << 2)
static const seed seeds[] = {
    {0 | STEPS(8), NULL, 0, 0, 0},          /* Section V, 8 steps */
    {1 | STEPS(4), NULL, 0, 0, 0},          /* mid-domain, 4 steps */
    {2, NULL, 0, 0, 0},                     /* near the edges, Ts = 0 */
    {3, NULL, 0, 0, 0},                     /* raw: the Section V case spelled out */
    {2, "meas.d", 2, 0, 0},                 /* d = R: margin 0, strict */
    {2, "meas.d", 2, 1, 1},                 /* d = -R + 1 ulp: just inside */
    {0, "meas.theta", 2, 1, 0},             /* theta = -pi/2 */
    {0, "meas.theta", 2, 0, -1},            /* theta = pi/2 - 1 ulp: tan ~ 1e16 */
    {1, "meas.beta", 2, 0, 0},              /* beta = pi/2 */
    {0, "path.curv", 2, 0, 0},              /* curv = 1/d: 1 - curv d = 0 */
    {0, "path.curv", 2, 0, -1},             /* 1 - curv d = 1 ulp */
    {1, "ref.v1", 2, 0, 0},                 /* v1* = eps_v: margin 0, non-strict */
    {1, "ref.v1", 2, 0, -1},                /* v1* = eps_v - 1 ulp */
    {0, "state.bhat", 2, 0, -1},            /* bhat = 1/l_max - 1 ulp */
    {0, "state.bhat", 2, 2, 1},             /* bhat = 1/l_min + 1 ulp */
    {0, "state.chat", 2, 0, -1},            /* chat = 1/r_max - 1 ulp */
    {0, "state.chat", 2, 2, 1},             /* chat = 1/r_min + 1 ulp */
    {1, "state.chat", 2, 2, 0},             /* chat = 1/r_min exactly */
    {0, "state.what1", 2, 0, 1},            /* what1 = 1 ulp above the box w_max1 = 0 */
    {0, "state.what2", 2, 1, -1},           /* what2 = 1 ulp below -w_max2 = -0 */
    {0, "state.bhat", 1, 0, 0},             /* NaN state */
    {0, "meas.v2", 1, 3, 0},                /* -inf measurement */
    {0, "prm.k2", 1, 2, 0},                 /* inf gain */
    {0, "prm.kp12", 2, 0, 0},               /* Kp singular */
    {0, "prm.l_max", 2, 0, 0},              /* l_min = l_max: valid */
    {0, "prm.l_min", 1, 12, 0},             /* l_min subnormal: 1/l_min = inf */
    {0, "prm.b0", 2, 2, 1},                 /* b0 = 1/l_min + 1 ulp */
    {0, "Ts", 1, 11, 0},                    /* Ts = -DBL_MIN */
    {1, "Ts", 1, 8, 0},                     /* Ts = DBL_MAX: the projection holds */
    {0, "prm.k2", 1, 15, 0},                /* k2 = 1e30: the law overflows */
    {0 | (7 << 5), "", 7, 0, NULL_MEAS},    /* NULL measurement */
    {0 | (7 << 5), "", 7, 0, NULL_OUT},     /* NULL output */
    {0 | (7 << 5), "", 7, 0, NULL_WHY},     /* validate without why */
};

size_t nhtrack_fuzz_seed(int k, uint8_t *buf, size_t cap)
{
    const size_t n_seeds = sizeof seeds / sizeof seeds[0];
    uint8_t tmp[4 + N_FIELDS * sizeof(nhtrack_real)];
    size_t n = 0;
    const seed *sd;
    fuzz_case c;
    int f;
    if (k < 0 || (size_t)k >= n_seeds) {
        return 0;
    }
    sd = &seeds[k];
    tmp[n++] = (uint8_t)sd->header;
    if ((sd->header & 3) == 3) {
        baseline(&c, 0);
        for (f = 0; f < N_FIELDS; ++f) {
            memcpy(tmp + n, field(&c, f), sizeof(nhtrack_real));
            n += sizeof(nhtrack_real);
        }
    }
    if (sd->op == 7) {
        tmp[n++] = (uint8_t)sd->payload;
    } else if (sd->field != NULL) {
        tmp[n++] = (uint8_t)field_index(sd->field);
        tmp[n++] = (uint8_t)(sd->op | (sd->arg << 3));
        if (sd->op == 2) {
            tmp[n++] = (uint8_t)(sd->payload * 8 + 128);
        }
    }
    if (n > cap) {
        return 0;
    }
    memcpy(buf, tmp, n);
    return n;
}
