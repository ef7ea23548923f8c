/*
 * Example closed loop: the controller of nhtrack.h on the robot of the paper's
 * Section V (m = 1, I = 1, I_s = 0.05, l = 1.3, r = 0.4, flat ground), following a
 * circle of radius 5 m at v1* = 3 m/s from q(0) = (0, 1, -0.7328, -0.041), v(0) = 0.
 * The plant is the generated path-frame model plant_path (nhtrack_plant.c), in
 * double precision in every build: it stands for the real robot.
 *
 * usage: example [steps [every [zoh|rk4|replay|replay-zoh [dt]]]]   (ARM builds: the defaults)
 *
 * Both closed loops are the path-frame schemes of the Python simulation
 * (runtime.simulate, frame = path), operation for operation, so that the double
 * build reproduces it to rounding (tests/test_embedded.py):
 *
 * zoh (default), the sampled-data scheme (runtime.simulate mode = sampled, Ts = dt):
 *   at t_k, nhtrack_step(Ts = dt) gives tau_k from (q_k, v_k, est_k) and the next
 *   estimates est_{k+1} = clamp(est_k + dt est_dot_k); tau_k is
 *   held over [t_k, t_k + dt] while one RK4 step integrates the plant alone. This
 *   is the firmware use: one nhtrack_step per control period.
 * rk4, the continuous-time scheme (mode = continuous): state x = (s, d, theta,
 *   beta, v1, v2, bhat, chat, what1, what2); one RK4 step of length dt per k, with
 *   the law evaluated by nhtrack_evaluate() (Ts = 0) at every stage on the stage's
 *   estimates clamped to their box (ControllerParams.estimate_box; the RK4 state
 *   itself is not clamped within the step); the estimates are integrated with
 *   est_dot and clamped after each step. The robust term is stiff: this scheme
 *   needs dt < ~41 us on the paper's scenario (RK4's 2.785 over the boundary-layer
 *   rate ~6.9e4 1/s; e.g. 2e-5, as Scenario.paper()); at 1 ms it limit-cycles.
 * Both RK4 steps are written as in runtime.simulate: stage points x + (dt/2) k1,
 *   x + (dt/2) k2, x + dt k3, then x + (dt/6) ((k1 + 2 (k2 + k3)) + k4).
 * replay, the open-loop check: the law at the states of a trajectory printed by this
 *   program (replay: the continuous law, nhtrack_evaluate, for rk4 trajectories;
 *   replay-zoh: the sampled-data law of nhtrack_step at Ts = dt, on a copy of the
 *   estimates, for zoh trajectories), read from stdin, or from the table
 *   NHTRACK_REPLAY_TABLE compiled in (ARM); prints k tau1 tau2 bhat_dot chat_dot
 *   s d theta beta v1 v2. Unlike the closed loop, it does not amplify rounding.
 * Printed every `every` steps and at the last, with %.17g:
 *   k tau1 tau2 bhat chat s d theta beta v1 v2
 * where everything is at t_k = k dt (tau_k from the state printed on that line). The
 * preset has no offset compensation (w_max = 0): what1 = what2 = 0 throughout.
 * A status other than NHTRACK_OK ends the run with "# stopped at step k: ..." and
 * exit code 3.
 */
#include "nhtrack.h"
#include "nhtrack_plant.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef NHTRACK_EXAMPLE_STEPS
#define NHTRACK_EXAMPLE_STEPS 20000
#endif
#ifndef NHTRACK_EXAMPLE_EVERY
#define NHTRACK_EXAMPLE_EVERY 100
#endif
#ifndef NHTRACK_EXAMPLE_DT
#define NHTRACK_EXAMPLE_DT 1e-3
#endif
#ifndef NHTRACK_EXAMPLE_MODE
#define NHTRACK_EXAMPLE_MODE "zoh"
#endif

#define NX 10 /* s d theta beta v1 v2 bhat chat what1 what2 */

typedef struct scenario {
    nhtrack_params prm;
    nhtrack_reference ref;
    nhtrack_path_sample path;
    double theta_plant[6]; /* m, I, I_s, l, r, slope */
    double curv;
    double b_l, b_u, c_l, c_u; /* estimate intervals, 1.0 / l_max etc. in double */
    double w_max1, w_max2;     /* boxes of the offset estimates */
} scenario;

static void section_v(scenario *sc)
{
    /* k2 = k3 = k4 = 1, Kp = I, gamma1 = gamma2 = 1, delta1 = delta2 = 0.1,
     * b0 = 0.91, c0 = 2, l in [0.8, 1.4], r in [0.2, 0.6], R = 5, eps_v = 0.1, ...:
     * runtime ControllerParams.paper(), every field (params.def). */
    static const nhtrack_params paper = NHTRACK_PARAMS_PAPER;
    const nhtrack_params *p = &sc->prm;
    sc->prm = paper;
    sc->ref.v1 = 3; sc->ref.v1_dot = 0;
    sc->curv = 0.2;
    sc->path.curv = (nhtrack_real)sc->curv;
    sc->path.curv_1 = 0; sc->path.curv_2 = 0; sc->path.curv_3 = 0;
    sc->theta_plant[0] = 1.0;  /* m */
    sc->theta_plant[1] = 1.0;  /* I */
    sc->theta_plant[2] = 0.05; /* I_s */
    sc->theta_plant[3] = 1.3;  /* l */
    sc->theta_plant[4] = 0.4;  /* r */
    sc->theta_plant[5] = 0.0;  /* slope */
    sc->b_l = 1.0 / (double)p->l_max;
    sc->b_u = 1.0 / (double)p->l_min;
    sc->c_l = 1.0 / (double)p->r_max;
    sc->c_u = 1.0 / (double)p->r_min;
    sc->w_max1 = (double)p->w_max1;
    sc->w_max2 = (double)p->w_max2;
}

static double clamp(double x, double lo, double hi)
{
    return x < lo ? lo : (x > hi ? hi : x);
}

/* qdot, vdot of the plant at (q, v) = x[0..5] under the torques tau. */
static void plant(const scenario *sc, const double *x, const double tau[2], double *xdot)
{
    static const double no_disturbance[2] = {0.0, 0.0};
    const double *arg[plant_path_SZ_ARG];
    double *res[plant_path_SZ_RES];
    casadi_int iw[plant_path_SZ_IW + 1];
    double w[plant_path_SZ_W + 1];
    arg[0] = x;
    arg[1] = x + 4;
    arg[2] = tau;
    arg[3] = no_disturbance;
    arg[4] = &sc->curv;
    arg[5] = sc->theta_plant;
    res[0] = xdot;
    res[1] = xdot + 4;
    plant_path(arg, res, iw, w, 0);
}

static void to_measurement(const double *x, nhtrack_measurement *m)
{
    m->s = (nhtrack_real)x[0];
    m->d = (nhtrack_real)x[1];
    m->theta = (nhtrack_real)x[2];
    m->beta = (nhtrack_real)x[3];
    m->v1 = (nhtrack_real)x[4];
    m->v2 = (nhtrack_real)x[5];
}

/* Closed-loop right-hand side of the rk4 scheme at a stage x; tau receives the
 * torques. The law sees the stage's estimates clamped onto their intervals. */
static nhtrack_status closed_loop(const scenario *sc, const double x[NX], double xdot[NX],
                                  double tau[2])
{
    nhtrack_measurement m;
    nhtrack_state est;
    nhtrack_output out;
    nhtrack_status st;
    to_measurement(x, &m);
    est.bhat = (nhtrack_real)clamp(x[6], sc->b_l, sc->b_u);
    est.chat = (nhtrack_real)clamp(x[7], sc->c_l, sc->c_u);
    est.what1 = (nhtrack_real)clamp(x[8], -sc->w_max1, sc->w_max1);
    est.what2 = (nhtrack_real)clamp(x[9], -sc->w_max2, sc->w_max2);
    st = nhtrack_evaluate(&est, &sc->prm, &m, &sc->ref, &sc->path, &out);
    tau[0] = (double)out.tau1;
    tau[1] = (double)out.tau2;
    plant(sc, x, tau, xdot);
    xdot[6] = (double)out.bhat_dot;
    xdot[7] = (double)out.chat_dot;
    xdot[8] = (double)out.what1_dot;
    xdot[9] = (double)out.what2_dot;
    return st;
}

static void print_line(long k, const double tau[2], double bhat, double chat, const double *x)
{
    printf("%ld %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g %.17g\n", k, tau[0],
           tau[1], bhat, chat, x[0], x[1], x[2], x[3], x[4], x[5]);
}

static int run_rk4(const scenario *sc, long steps, long every, double h)
{
    const double h2 = h / 2.0, h6 = h / 6.0;
    double x[NX] = {0.0, 1.0, -0.7328, -0.041, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0};
    double k1[NX], k2[NX], k3[NX], k4[NX], xs[NX], tau[2], tau_s[2];
    nhtrack_state st0;
    nhtrack_status st;
    long k;
    int i;
    if (nhtrack_init(&st0, &sc->prm) != NHTRACK_OK) {
        printf("# invalid parameters\n");
        return 2;
    }
    x[6] = (double)st0.bhat;
    x[7] = (double)st0.chat;
    x[8] = (double)st0.what1;
    x[9] = (double)st0.what2;
    for (k = 0;; ++k) {
        st = closed_loop(sc, x, k1, tau);
        if (st == NHTRACK_OK && (k % every == 0 || k == steps)) {
            print_line(k, tau, x[6], x[7], x);
        }
        if (st == NHTRACK_OK && k < steps) {
            for (i = 0; i < NX; ++i) xs[i] = x[i] + h2 * k1[i];
            st = closed_loop(sc, xs, k2, tau_s);
        }
        if (st == NHTRACK_OK && k < steps) {
            for (i = 0; i < NX; ++i) xs[i] = x[i] + h2 * k2[i];
            st = closed_loop(sc, xs, k3, tau_s);
        }
        if (st == NHTRACK_OK && k < steps) {
            for (i = 0; i < NX; ++i) xs[i] = x[i] + h * k3[i];
            st = closed_loop(sc, xs, k4, tau_s);
        }
        if (st != NHTRACK_OK) {
            printf("# stopped at step %ld: %s\n", k, nhtrack_status_string(st));
            return 3;
        }
        if (k == steps) {
            return 0;
        }
        for (i = 0; i < NX; ++i) {
            x[i] = x[i] + h6 * ((k1[i] + 2.0 * (k2[i] + k3[i])) + k4[i]);
        }
        x[6] = clamp(x[6], sc->b_l, sc->b_u);
        x[7] = clamp(x[7], sc->c_l, sc->c_u);
        x[8] = clamp(x[8], -sc->w_max1, sc->w_max1);
        x[9] = clamp(x[9], -sc->w_max2, sc->w_max2);
    }
}

static int run_zoh(const scenario *sc, long steps, long every, double h)
{
    const double h2 = h / 2.0, h6 = h / 6.0;
    double x[6] = {0.0, 1.0, -0.7328, -0.041, 0.0, 0.0};
    double k1[6], k2[6], k3[6], k4[6], xs[6], tau[2];
    nhtrack_state state;
    nhtrack_measurement m;
    nhtrack_output out;
    nhtrack_status st;
    double bhat, chat;
    long k;
    int i;
    if (nhtrack_init(&state, &sc->prm) != NHTRACK_OK) {
        printf("# invalid parameters\n");
        return 2;
    }
    for (k = 0;; ++k) {
        bhat = (double)state.bhat;
        chat = (double)state.chat;
        to_measurement(x, &m);
        st = nhtrack_step(&state, &sc->prm, &m, &sc->ref, &sc->path, (nhtrack_real)h, &out);
        if (st != NHTRACK_OK) {
            printf("# stopped at step %ld: %s\n", k, nhtrack_status_string(st));
            return 3;
        }
        tau[0] = (double)out.tau1;
        tau[1] = (double)out.tau2;
        if (k % every == 0 || k == steps) {
            print_line(k, tau, bhat, chat, x);
        }
        if (k == steps) {
            return 0;
        }
        plant(sc, x, tau, k1);
        for (i = 0; i < 6; ++i) xs[i] = x[i] + h2 * k1[i];
        plant(sc, xs, tau, k2);
        for (i = 0; i < 6; ++i) xs[i] = x[i] + h2 * k2[i];
        plant(sc, xs, tau, k3);
        for (i = 0; i < 6; ++i) xs[i] = x[i] + h * k3[i];
        plant(sc, xs, tau, k4);
        for (i = 0; i < 6; ++i) {
            x[i] = x[i] + h6 * ((k1[i] + 2.0 * (k2[i] + k3[i])) + k4[i]);
        }
    }
}

/* The law at one trajectory state y = (bhat, chat, s, d, theta, beta, v1, v2): the
 * sampled-data law of nhtrack_step at Ts > 0 (on a copy of the estimates; the
 * robust term's boundary layer depends on Ts), the continuous one at Ts = 0. */
static int replay_one(const scenario *sc, long k, const double y[8], double Ts)
{
    nhtrack_measurement m;
    nhtrack_state est;
    nhtrack_output out;
    nhtrack_status st;
    double rates[2], tau[2];
    to_measurement(y + 2, &m);
    est.bhat = (nhtrack_real)y[0];
    est.chat = (nhtrack_real)y[1];
    est.what1 = est.what2 = (nhtrack_real)0; /* the preset: no offset compensation */
    st = Ts > 0 ? nhtrack_step(&est, &sc->prm, &m, &sc->ref, &sc->path, (nhtrack_real)Ts, &out)
                : nhtrack_evaluate(&est, &sc->prm, &m, &sc->ref, &sc->path, &out);
    if (st != NHTRACK_OK) {
        printf("# replay step %ld: %s\n", k, nhtrack_status_string(st));
        return 1;
    }
    tau[0] = (double)out.tau1;
    tau[1] = (double)out.tau2;
    rates[0] = (double)out.bhat_dot;
    rates[1] = (double)out.chat_dot;
    print_line(k, tau, rates[0], rates[1], y + 2);
    return 0;
}

#ifdef NHTRACK_REPLAY_TABLE
/* static const double replay_table[][9] = {{k, bhat, chat, s, d, theta, beta, v1, v2}, ...}; */
#include NHTRACK_REPLAY_TABLE
static int run_replay(const scenario *sc, double Ts)
{
    size_t i;
    int bad = 0;
    for (i = 0; i < sizeof replay_table / sizeof replay_table[0]; ++i) {
        bad |= replay_one(sc, (long)replay_table[i][0], replay_table[i] + 1, Ts);
    }
    return bad ? 3 : 0;
}
#else
static int run_replay(const scenario *sc, double Ts)
{
    char line[1024];
    int bad = 0;
    while (fgets(line, sizeof line, stdin) != NULL) {
        long k;
        double tau[2], y[8];
        if (line[0] == '#') {
            continue;
        }
        if (sscanf(line, "%ld %lf %lf %lf %lf %lf %lf %lf %lf %lf %lf", &k, &tau[0], &tau[1],
                   &y[0], &y[1], &y[2], &y[3], &y[4], &y[5], &y[6], &y[7]) == 11) {
            bad |= replay_one(sc, k, y, Ts);
        }
    }
    return bad ? 3 : 0;
}
#endif

#if defined(__arm__)
/* Measured stack of nhtrack_step: paint below the stack pointer, call, find the
 * deepest overwritten word. Complements the static figure of `make figures`. */
#include <stdint.h>
#define PAINT_BYTES 16384u
#define PAINT_SKIP 256u /* the painter's own frame lies here */
#define PAINT_WORD 0xA5A5A5A5u

static uintptr_t stack_pointer(void)
{
    uintptr_t sp;
    __asm__ volatile("mov %0, sp" : "=r"(sp));
    return sp;
}

static void paint(uintptr_t top)
{
    volatile uint32_t *p = (volatile uint32_t *)(top - PAINT_BYTES);
    while ((uintptr_t)p < top - PAINT_SKIP) {
        *p++ = PAINT_WORD;
    }
}

static unsigned long painted_depth(uintptr_t top)
{
    volatile const uint32_t *p = (volatile const uint32_t *)(top - PAINT_BYTES);
    while ((uintptr_t)p < top - PAINT_SKIP && *p == PAINT_WORD) {
        ++p;
    }
    return (unsigned long)(top - (uintptr_t)p);
}

static void measure_stack(const scenario *sc)
{
    const double x[6] = {0.0, 1.0, -0.7328, -0.041, 0.0, 0.0};
    nhtrack_state state;
    nhtrack_measurement m;
    nhtrack_output out;
    nhtrack_status st;
    uintptr_t top;
    unsigned long depth;
    (void)nhtrack_init(&state, &sc->prm);
    to_measurement(x, &m);
    top = stack_pointer();
    paint(top);
    st = nhtrack_step(&state, &sc->prm, &m, &sc->ref, &sc->path, (nhtrack_real)1e-3, &out);
    depth = painted_depth(top);
    printf("# stack_measured_bytes %lu (nhtrack_step from main, status %d)\n", depth, (int)st);
}
#endif

int main(int argc, char **argv)
{
    scenario sc;
    long steps = NHTRACK_EXAMPLE_STEPS, every = NHTRACK_EXAMPLE_EVERY;
    const char *mode = NHTRACK_EXAMPLE_MODE;
    double dt = NHTRACK_EXAMPLE_DT;
    section_v(&sc);
    if (argc > 1) steps = strtol(argv[1], NULL, 10);
    if (argc > 2) every = strtol(argv[2], NULL, 10);
    if (argc > 3) mode = argv[3];
    if (argc > 4) dt = strtod(argv[4], NULL);
    if (steps < 0 || every < 1 || !(dt > 0)
        || (strcmp(mode, "rk4") != 0 && strcmp(mode, "zoh") != 0
            && strcmp(mode, "replay") != 0 && strcmp(mode, "replay-zoh") != 0)) {
        printf("usage: example [steps >= 0 [every >= 1 [zoh|rk4|replay|replay-zoh [dt > 0]]]]\n");
        return 2;
    }
#if defined(__arm__)
    measure_stack(&sc);
#endif
    printf("# nhtrack example: scheme %s, dt %.17g, steps %ld, real %s\n", mode, dt, steps,
           sizeof(nhtrack_real) == sizeof(float) ? "float" : "double");
    if (strncmp(mode, "replay", 6) == 0) {
        printf("# k tau1 tau2 bhat_dot chat_dot s d theta beta v1 v2\n");
        return run_replay(&sc, strcmp(mode, "replay-zoh") == 0 ? dt : 0.0);
    }
    printf("# k tau1 tau2 bhat chat s d theta beta v1 v2\n");
    return strcmp(mode, "rk4") == 0 ? run_rk4(&sc, steps, every, dt)
                                    : run_zoh(&sc, steps, every, dt);
}
