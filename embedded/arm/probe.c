/*
 * Footprint probe: the smallest firmware that uses the controller, to measure what
 * the library adds. Built twice: with NHTRACK_PROBE_EMPTY (startup and an empty
 * main only) and without; flash and RAM of the library are the difference. The
 * volatile inputs keep the compiler from evaluating the law at compile time.
 * Linked with --gc-sections and nosys.specs (no stdio), never run.
 */
#include "nhtrack.h"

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
    const nhtrack_real x = source;
    p.k2 = p.k3 = p.k4 = p.kp11 = p.kp22 = p.gamma1 = p.gamma2 = x;
    p.kp12 = p.lambda_paper = p.g_slope_max = 0;
    p.delta1 = p.delta2 = p.eps_v = p.Is_max = x / 10;
    p.l_min = p.l_max = p.r_min = p.r_max = p.b0 = p.c0 = x;
    p.R = p.m_max = p.I_max = 2 * x;
    m.s = m.d = m.theta = m.beta = m.v1 = m.v2 = x / 10;
    r.v1 = x;
    r.v1_dot = 0;
    c.curv = c.curv_1 = c.curv_2 = c.curv_3 = x / 10;
    if (nhtrack_init(&st, &p) == NHTRACK_OK
        && nhtrack_step(&st, &p, &m, &r, &c, x / 1000, &out) == NHTRACK_OK) {
        sink = out.tau1 + out.tau2;
    }
#else
    sink = source;
#endif
    return 0;
}
