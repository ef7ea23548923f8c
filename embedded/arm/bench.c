/*
 * Instructions per call on the emulated Cortex-M (`make bench`).
 *
 * Run under QEMU with `-icount shift=7`: the virtual clock then advances by a
 * fixed amount per executed instruction, and SysTick (on the processor clock)
 * counts that clock, so a SysTick delta is an instruction count times a constant.
 * The constant is calibrated here against a loop of known length. QEMU is NOT
 * cycle-accurate: these are executed instructions, not cycles (no pipeline,
 * no wait states, a vdiv counts as one instruction).
 *
 * Measured, each over the same inputs:
 *   - the paper trajectory: every state of the host's 20 s zoh run (the compiled-in
 *     table NHTRACK_REPLAY_TABLE, as the replay check), with its estimates;
 *   - random states inside the domain (fixed LCG seed): d, theta, beta, v,
 *     v1*, the path and the estimates drawn over the domain of the paper's
 *     parameters, the kind of state a firmware can meet after a disturbance.
 * Calls: nhtrack_step (the checked call, which validates the parameters),
 * nhtrack_step_validated (with a validated-parameters handle), nhtrack_validate,
 * and the generated law and domain functions on their own. Every figure includes
 * the call itself (argument set-up, bl, return), measured against an empty
 * interval.
 *
 * Output, one line per measurement: "bench NAME n min mean max" (instructions).
 */
#include "nhtrack.h"

#include <stdint.h>
#include <stdio.h>

#ifdef NHTRACK_SINGLE_PRECISION
#include "nhtrack_controller_f32.h"
#define LAW nhtrack_controller_f32
#define DOM nhtrack_controller_domain_f32
#define LAW_SZ_IW nhtrack_controller_f32_SZ_IW
#define LAW_SZ_W nhtrack_controller_f32_SZ_W
typedef casadi_real_f32 gen_real;
#else
#include "nhtrack_controller.h"
#define LAW nhtrack_controller
#define DOM nhtrack_controller_domain
#define LAW_SZ_IW nhtrack_controller_SZ_IW
#define LAW_SZ_W nhtrack_controller_SZ_W
typedef casadi_real gen_real;
#endif

/* static const double replay_table[][9] = {{k, bhat, chat, s, d, theta, beta, v1, v2}, ...}; */
#include NHTRACK_REPLAY_TABLE
#define N_PAPER ((long)(sizeof replay_table / sizeof replay_table[0]))

/* 1: the trace build (one call between two markers, no measurement). */
#ifndef NHTRACK_BENCH_TRACE
#define NHTRACK_BENCH_TRACE 0
#endif
#ifndef NHTRACK_BENCH_RANDOM
#define NHTRACK_BENCH_RANDOM 4000
#endif

#define SYST_CSR (*(volatile uint32_t *)0xE000E010u)
#define SYST_RVR (*(volatile uint32_t *)0xE000E014u)
#define SYST_CVR (*(volatile uint32_t *)0xE000E018u)
#define BARRIER() __asm__ volatile("" ::: "memory")

static void systick_start(void)
{
    SYST_RVR = 0x00FFFFFFu;
    SYST_CVR = 0u;
    SYST_CSR = 5u; /* enable, processor clock, no interrupt */
}

/* SysTick counts down; a measured interval is far shorter than one wrap. */
static uint32_t elapsed(uint32_t t0, uint32_t t1)
{
    return (t0 - t1) & 0x00FFFFFFu;
}

/* 2 n + 1 instructions: mov, then n times (subs, bne). */
static uint32_t loop_ticks(uint32_t n)
{
    uint32_t t0, t1;
    BARRIER();
    t0 = SYST_CVR;
    __asm__ volatile("mov r0, %0\n"
                     "1: subs r0, r0, #1\n"
                     "bne 1b\n" ::"r"(n) : "r0", "cc");
    t1 = SYST_CVR;
    BARRIER();
    return elapsed(t0, t1);
}

static uint32_t empty_ticks(void)
{
    uint32_t t0, t1;
    BARRIER();
    t0 = SYST_CVR;
    BARRIER();
    t1 = SYST_CVR;
    BARRIER();
    return elapsed(t0, t1);
}

typedef struct stats {
    const char *name;
    double min, max, sum;
    long n;
} stats;

static double ticks_per_insn;
static double empty;

static void add(stats *s, uint32_t ticks)
{
    const double x = ((double)ticks - empty) / ticks_per_insn;
    if (s->n == 0 || x < s->min) s->min = x;
    if (s->n == 0 || x > s->max) s->max = x;
    s->sum += x;
    ++s->n;
}

static void report(const stats *s)
{
    printf("bench %s %ld %.0f %.1f %.0f\n", s->name, s->n, s->min,
           s->n > 0 ? s->sum / (double)s->n : 0.0, s->max);
}

/* Measure one expression: t0, the call, t1. */
#define MEASURE(st, call)                                                                  \
    do {                                                                                   \
        uint32_t t0_, t1_;                                                                 \
        BARRIER();                                                                         \
        t0_ = SYST_CVR;                                                                    \
        BARRIER();                                                                         \
        call;                                                                              \
        BARRIER();                                                                         \
        t1_ = SYST_CVR;                                                                    \
        BARRIER();                                                                         \
        add((st), elapsed(t0_, t1_));                                                      \
    } while (0)

static void paper_params(nhtrack_params *p)
{
    static const nhtrack_params paper = NHTRACK_PARAMS_PAPER;
    *p = paper;
}

static uint32_t lcg = 12345u;
static double uniform(double lo, double hi)
{
    lcg = lcg * 1664525u + 1013904223u;
    return lo + (hi - lo) * (double)(lcg >> 8) / 16777216.0;
}

/* One input point: measurement, estimates, reference, path. */
typedef struct point {
    nhtrack_measurement m;
    nhtrack_state st;
    nhtrack_reference r;
    nhtrack_path_sample c;
} point;

static void paper_point(long i, point *pt)
{
    const double *y = replay_table[i];
    pt->st.bhat = (nhtrack_real)y[1];
    pt->st.chat = (nhtrack_real)y[2];
    pt->st.what1 = pt->st.what2 = 0; /* the paper's preset: no offset compensation */
    pt->m.s = (nhtrack_real)y[3];
    pt->m.d = (nhtrack_real)y[4];
    pt->m.theta = (nhtrack_real)y[5];
    pt->m.beta = (nhtrack_real)y[6];
    pt->m.v1 = (nhtrack_real)y[7];
    pt->m.v2 = (nhtrack_real)y[8];
    pt->r.v1 = 3;
    pt->r.v1_dot = 0;
    pt->c.curv = (nhtrack_real)0.2;
    pt->c.curv_1 = pt->c.curv_2 = pt->c.curv_3 = 0;
}

/* Inside the domain of the paper's parameters (R = 5, |curv| <= 0.19). */
static void random_point(point *pt)
{
    pt->m.s = (nhtrack_real)uniform(-100, 100);
    pt->m.d = (nhtrack_real)uniform(-4.9, 4.9);
    pt->m.theta = (nhtrack_real)uniform(-1.5, 1.5);
    pt->m.beta = (nhtrack_real)uniform(-1.5, 1.5);
    pt->m.v1 = (nhtrack_real)uniform(-10, 10);
    pt->m.v2 = (nhtrack_real)uniform(-10, 10);
    pt->r.v1 = (nhtrack_real)uniform(0.1, 10);
    pt->r.v1_dot = (nhtrack_real)uniform(-10, 10);
    pt->c.curv = (nhtrack_real)uniform(-0.19, 0.19);
    pt->c.curv_1 = (nhtrack_real)uniform(-1, 1);
    pt->c.curv_2 = (nhtrack_real)uniform(-1, 1);
    pt->c.curv_3 = (nhtrack_real)uniform(-1, 1);
    pt->st.bhat = (nhtrack_real)uniform(1 / 1.4, 1 / 0.8);
    pt->st.chat = (nhtrack_real)uniform(1 / 0.6, 1 / 0.2);
    pt->st.what1 = pt->st.what2 = 0; /* inside the preset's box w_max = 0 */
}

static const nhtrack_params *bench_prm;
static const nhtrack_real bench_ts = (nhtrack_real)1e-3;
static volatile nhtrack_real sink;

/* The generated law and domain functions alone, at a point. */
static void law_args(const point *pt, nhtrack_real q[4], nhtrack_real v[2], nhtrack_real e[4],
                     nhtrack_real r[2], nhtrack_real c[4])
{
    q[0] = pt->m.s; q[1] = pt->m.d; q[2] = pt->m.theta; q[3] = pt->m.beta;
    v[0] = pt->m.v1; v[1] = pt->m.v2;
    e[0] = pt->st.bhat; e[1] = pt->st.chat; e[2] = pt->st.what1; e[3] = pt->st.what2;
    r[0] = pt->r.v1; r[1] = pt->r.v1_dot;
    c[0] = pt->c.curv; c[1] = pt->c.curv_1; c[2] = pt->c.curv_2; c[3] = pt->c.curv_3;
}


#define N_STATS 5
static int status_counts[32];
static long huge_torques;
#define HUGE_TAU ((nhtrack_real)1e10)

/* All measurements at one point, into s[0..N_STATS-1]. */
static void measure_point(const point *pt, stats *s, const nhtrack_config *cfg)
{
    const nhtrack_real *p = cfg->p;
    nhtrack_state st = pt->st;
    nhtrack_output out;
    nhtrack_status status = NHTRACK_OK;
    nhtrack_real q[4], v[2], e[4], r[2], c[4], margin[NHTRACK_N_MARGINS];
    nhtrack_real tau[2], est_dot[NHTRACK_SIZE_EST_DOT], est_next[NHTRACK_SIZE_EST_NEXT], diag[NHTRACK_SIZE_DIAG];
    const gen_real *arg[8];
    gen_real *res[4];
    /* The work vectors CasADi's calling convention asks for (the law's is the larger). */
    casadi_int iw[LAW_SZ_IW + 1];
    gen_real w[LAW_SZ_W + 1];
    int ret = 0;

    MEASURE(&s[0], status = nhtrack_step(&st, bench_prm, &pt->m, &pt->r, &pt->c, bench_ts, &out));
    status_counts[(int)status & 31]++;
    if (status == NHTRACK_OK && (out.tau1 > HUGE_TAU || out.tau1 < -HUGE_TAU
                                 || out.tau2 > HUGE_TAU || out.tau2 < -HUGE_TAU)) {
        ++huge_torques;
    }
    sink = out.tau1;
    st = pt->st;
    MEASURE(&s[4], status = nhtrack_step_validated(&st, cfg, &pt->m, &pt->r, &pt->c, bench_ts,
                                                   &out));
    sink = out.tau2;
    MEASURE(&s[1], status = nhtrack_validate(bench_prm, NULL));
    law_args(pt, q, v, e, r, c);
    arg[0] = q; arg[1] = e; arg[2] = r; arg[3] = c; arg[4] = p;
    res[0] = margin;
    MEASURE(&s[2], ret = DOM(arg, res, iw, w, 0));
    arg[0] = q; arg[1] = v; arg[2] = e; arg[3] = r; arg[4] = c; arg[5] = p; arg[6] = &bench_ts;
    res[0] = tau; res[1] = est_dot; res[2] = est_next; res[3] = diag;
    MEASURE(&s[3], ret = LAW(arg, res, iw, w, 0));
    sink = tau[0] + (nhtrack_real)ret + (nhtrack_real)status;
}


/* Trace build: one nhtrack_step_validated (the firmware call) between two marker
 * calls, at the state of the paper trajectory at t = 10 s (QEMU -singlestep -d exec;
 * tools/trace_mix.awk). */
void nhtrack_bench_mark(int k);
__attribute__((noinline)) void nhtrack_bench_mark(int k)
{
    sink = (nhtrack_real)k;
}

static int trace_one(void)
{
    nhtrack_params prm;
    nhtrack_config cfg;
    nhtrack_output out;
    point pt;
    nhtrack_status st;
    paper_params(&prm);
    if (nhtrack_configure(&cfg, &prm, NULL) != NHTRACK_OK) {
        printf("# invalid parameters\n");
        return 1;
    }
    paper_point(N_PAPER / 2, &pt);
    nhtrack_bench_mark(1);
    st = nhtrack_step_validated(&pt.st, &cfg, &pt.m, &pt.r, &pt.c, bench_ts, &out);
    nhtrack_bench_mark(2);
    printf("# traced one nhtrack_step_validated: status %d\n", (int)st);
    return 0;
}
int main(void)
{
    static const char *const names[2][N_STATS] = {
        {"step_paper", "validate_paper", "domain_paper", "law_paper", "step_validated_paper"},
        {"step_random", "validate_random", "domain_random", "law_random",
         "step_validated_random"}};
    stats s[2][N_STATS];
    nhtrack_params prm;
    nhtrack_config cfg;
    point pt;
    uint32_t t_small, t_big;
    long i;
    int g, k;

    if (NHTRACK_BENCH_TRACE) {
        return trace_one();
    }
    systick_start();
    /* Calibration: the difference of two loop lengths cancels the reads. */
    t_small = loop_ticks(1000u);
    t_big = loop_ticks(11000u);
    ticks_per_insn = (double)(t_big - t_small) / 20000.0;
    empty = (double)empty_ticks();
    printf("# calibration: loop of 20000 instructions = %lu ticks (%.4f per instruction); "
           "empty interval %.0f ticks\n", (unsigned long)(t_big - t_small), ticks_per_insn,
           empty);
    printf("# check: loop of 2001 instructions measures %.1f\n",
           ((double)loop_ticks(1000u) - empty) / ticks_per_insn);

    paper_params(&prm);
    if (nhtrack_configure(&cfg, &prm, NULL) != NHTRACK_OK) {
        printf("# invalid parameters\n");
        return 1;
    }
    bench_prm = &prm;
    for (g = 0; g < 2; ++g) {
        for (k = 0; k < N_STATS; ++k) {
            s[g][k].name = names[g][k];
            s[g][k].n = 0;
            s[g][k].min = s[g][k].max = s[g][k].sum = 0;
        }
    }
    for (i = 0; i < N_PAPER; ++i) {
        paper_point(i, &pt);
        measure_point(&pt, s[0], &cfg);
    }
    printf("# paper statuses:");
    for (k = 0; k < 32; ++k) {
        if (status_counts[k]) printf(" %d:%d", k, status_counts[k]);
        status_counts[k] = 0;
    }
    printf("\n");
    huge_torques = 0;
    for (i = 0; i < NHTRACK_BENCH_RANDOM; ++i) {
        random_point(&pt);
        measure_point(&pt, s[1], &cfg);
    }
    printf("# random statuses:");
    for (k = 0; k < 32; ++k) {
        if (status_counts[k]) printf(" %d:%d", k, status_counts[k]);
    }
    printf("\n# random huge: %ld (NHTRACK_OK with |tau| > 1e10)\n", huge_torques);
    for (g = 0; g < 2; ++g) {
        for (k = 0; k < N_STATS; ++k) {
            report(&s[g][k]);
        }
    }
    return 0;
}
