/*
 * Footprint probe: the smallest firmware that uses the whole API, to measure what
 * the library adds. Built twice: with NHTRACK_PROBE_EMPTY (startup and an empty
 * main only) and without; flash and RAM of the library are the difference. The
 * volatile inputs keep the compiler from evaluating the law at compile time.
 * Linked with --gc-sections and nosys.specs (no stdio), never run.
 */
#include "nhtrack.h"

#include <stddef.h>

/* Present in both builds, so the RAM difference is the library's alone. */
static volatile nhtrack_real sink;
static volatile nhtrack_real source = 1;

int main(void)
{
#ifndef NHTRACK_PROBE_EMPTY
    nhtrack_params p;
    nhtrack_state st;
    nhtrack_measurement m;
    nhtrack_reference r;
    nhtrack_path_sample c;
    nhtrack_output out;
    nhtrack_config cfg;
    const nhtrack_real x = source;
    /* Every field from the volatile source (no constant table in the figure). */
#define NHTRACK_PROBE_SET(field, index, rule) p.field = x;
    NHTRACK_PARAM_LIST(NHTRACK_PROBE_SET)
#undef NHTRACK_PROBE_SET
    p.kp12 = p.lambda_paper = p.g_slope_max = 0;
    p.delta1 = p.delta2 = p.eps_v = p.Is_max = x / 10;
    p.R = p.m_max = p.I_max = 2 * x;
    p.Is_min = x / 20;
    m.s = m.d = m.theta = m.beta = m.v1 = m.v2 = x / 10;
    r.v1 = x;
    r.v1_dot = 0;
    c.curv = c.curv_1 = c.curv_2 = c.curv_3 = x / 10;
    /* The whole API a firmware uses: the checked calls, the validated handle and
     * re-tuning (the handle's calls are what nhtrack_step runs too). */
    if (nhtrack_init(&st, &p) == NHTRACK_OK
        && nhtrack_step(&st, &p, &m, &r, &c, x / 1000, &out) == NHTRACK_OK) {
        sink = out.tau1 + out.tau2;
    }
    if (nhtrack_configure(&cfg, &p, NULL) == NHTRACK_OK && nhtrack_reset(&st, &cfg) == NHTRACK_OK
        && nhtrack_step_validated(&st, &cfg, &m, &r, &c, x / 1000, &out) == NHTRACK_OK) {
        sink = out.tau1 + out.tau2;
    }
    p.l_min = x / 2;
    if (nhtrack_retune(&cfg, &st, &p, NULL) == NHTRACK_OK) {
        sink = st.bhat;
    }
#else
    sink = source;
#endif
    return 0;
}
