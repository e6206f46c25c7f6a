/*
 * amfc_loop.c -- the plain-C reference loop for issue 15 ("Lanes").
 *
 * The paper's fig4a closed loop (Yun & Cho 1988): electrohydraulic velocity servo (eqns 1-3, 45),
 * second-order reference model, AMFC min-max controller; classical RK4, dt = 50e-6 s, 4000 steps
 * (0.2 s); the controller is evaluated once per step from the state at the step's start and held
 * over the four RK4 stages.  State x = [v, P_l, x_m1, x_m2].
 *
 * Two forms of the same arithmetic:
 *   run_scalar   one run at a time, written like the Rust engine (sgn with sgn(0) = 0, branches);
 *   run_batch_L  L runs side by side, structure of arrays, one loop over the lanes per step whose
 *                body is branch-free (selects, fabs, copysign), so gcc vectorises it
 *                (given -fno-math-errno -fno-trapping-math, which change no value; README.md).
 * Every operation is the same IEEE operation in the same order in both forms, so with
 * -ffp-contract=off (no fused multiply-add) each lane reproduces its scalar run bit for bit; the
 * program checks this before it times anything.
 *
 * C11, libm only.  Build and run with run.sh next to this file; see README.md.
 *   usage: amfc_loop [repeats [target_seconds]]     (defaults 5 and 0.3)
 *   prints the checks, then one line per variant: runs per measurement, repeats, and the median,
 *   min and max of ns per run-step = wall time / (runs x 4000 steps).
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef BUILD_LABEL
#define BUILD_LABEL "unlabelled"
#endif

#define STEPS 4000
#define DT 50e-6
#define LMAX 16
#define V_EXPECTED 0.014564872744 /* the Rust engine's and an independent C implementation's */

/* ---------------------------------------------------------------------------------------------
 * Parameters.  Raw, as printed in the paper, then the derived coefficients the loop uses.
 * ------------------------------------------------------------------------------------------- */
typedef struct {
    double A, B, Ct, Ki, imax, M, Ps, Vt, beta, Cload; /* plant (eqns 1-3, 45) */
    double wm, zm, r;                                  /* reference model and step */
    double q11, q22, xi_b, theta, umax;                /* AMFC design */
} Raw;

static Raw raw_fig4a(void) {
    Raw p = {
        .A = 1.52e-3, .B = 88.2, .Ct = 2.24e-13, .Ki = 1.62e-9, .imax = 15.0, .M = 53.4,
        .Ps = 6.86e6, .Vt = 1.79e-3, .beta = 3.43e8, .Cload = 4.9e6,
        .wm = 165.44, .zm = 0.72, .r = 0.015,
        .q11 = 274.0, .q22 = 0.00142439585654, .xi_b = 1946.1, .theta = 100.0, .umax = 15.0,
    };
    return p;
}

/* Derived coefficients of one run (the same grouping as the Rust engine's). */
typedef struct {
    double A, B, C, invM, Ps, Ct, imax, stiff, gk; /* stiff = 4 beta / V_t, gk = stiff K_i */
    double ka, kb, r;                              /* K_a = w_m^2, K_b = 2 z_m w_m */
    double p12, p22, margin, theta, umax;          /* margin = w_m^2 - xi_b */
} Coef;

static Coef derive(const Raw *p) {
    Coef c;
    c.A = p->A;
    c.B = p->B;
    c.C = p->Cload;
    c.invM = 1.0 / p->M;
    c.Ps = p->Ps;
    c.Ct = p->Ct;
    c.imax = p->imax;
    c.stiff = 4.0 * p->beta / p->Vt;
    c.gk = c.stiff * p->Ki;
    c.ka = p->wm * p->wm;
    c.kb = 2.0 * p->zm * p->wm;
    c.r = p->r;
    /* P from A_m^T P + P A_m = -Q, Q = diag(q11, q22), A_m = [[0, 1], [-K_a, -K_b]] */
    c.p12 = p->q11 / (2.0 * c.ka);
    c.p22 = (p->q11 / c.ka + p->q22) / (2.0 * c.kb);
    c.margin = c.ka - p->xi_b;
    c.theta = p->theta;
    c.umax = p->umax;
    return c;
}

/* ---------------------------------------------------------------------------------------------
 * Scalar form: one run, written like the Rust engine (plant.rs, control/amfc.rs, rk4.rs).
 * ------------------------------------------------------------------------------------------- */
static inline double sgn(double x) { return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0); }
static inline double ssqrt(double x) { return x >= 0.0 ? sqrt(x) : -sqrt(-x); }
static inline double clampd(double x, double lo, double hi) { return x < lo ? lo : (x > hi ? hi : x); }

/* F_l = C sgn(v) v^2 (n = 2) */
static inline double load_force(const Coef *c, double v) {
    if (v == 0.0) return 0.0;
    return c->C * sgn(v) * (v * v);
}

/* dv/dt (eqn 3) */
static inline double accel(const Coef *c, double v, double P) {
    return (c->A * P - c->B * v - load_force(c, v)) * c->invM;
}

typedef struct { double v, P, m1, m2; } St;

/* Right-hand side with the valve terms held: sgn(i) = sgi, (4 beta / V_t) K_i i = gain. */
static inline St rhs(const Coef *c, St x, double sgi, double gain) {
    St d;
    d.v = accel(c, x.v, x.P);
    double root = ssqrt(c->Ps - sgi * x.P);
    double losses = c->A * x.v + c->Ct * x.P;
    d.P = gain * root - c->stiff * losses;
    d.m1 = x.m2;
    d.m2 = -c->ka * x.m1 - c->kb * x.m2 + c->ka * c->r;
    return d;
}

static inline St axpy(St x, St k, double h) {
    St y = {x.v + k.v * h, x.P + k.P * h, x.m1 + k.m1 * h, x.m2 + k.m2 * h};
    return y;
}

__attribute__((noinline)) double run_scalar(const Coef *c) {
    const double h = DT, half = 0.5 * h, sixth = h / 6.0;
    St x = {0.0, 0.0, 0.0, 0.0};
    for (int n = 0; n < STEPS; n++) {
        /* AMFC law from the state at the step's start */
        double a = accel(c, x.v, x.P);
        double e1 = x.m1 - x.v, e2 = x.m2 - a;
        double fe = c->p12 * e1 + c->p22 * e2;
        double mag = fabs(fe) * c->margin;
        double s = sgn(fe) * (mag > 0.0 ? mag : 0.0);
        double u = clampd(c->theta * s, -c->umax, c->umax);
        double i = clampd(u, -c->imax, c->imax);
        double sgi = sgn(i), gain = c->gk * i;
        /* classical RK4 */
        St k1 = rhs(c, x, sgi, gain);
        St k2 = rhs(c, axpy(x, k1, half), sgi, gain);
        St k3 = rhs(c, axpy(x, k2, half), sgi, gain);
        St k4 = rhs(c, axpy(x, k3, h), sgi, gain);
        x.v = x.v + (k1.v + (k2.v + k3.v) * 2.0 + k4.v) * sixth;
        x.P = x.P + (k1.P + (k2.P + k3.P) * 2.0 + k4.P) * sixth;
        x.m1 = x.m1 + (k1.m1 + (k2.m1 + k3.m1) * 2.0 + k4.m1) * sixth;
        x.m2 = x.m2 + (k1.m2 + (k2.m2 + k3.m2) * 2.0 + k4.m2) * sixth;
    }
    return x.v;
}

/* ---------------------------------------------------------------------------------------------
 * Batched form: L runs side by side, structure of arrays (one array of lanes per coefficient and
 * per state).  The lane loop's body has no branches: sgn via comparisons and selects, the
 * signed root via fabs/copysign, clamps and max via ternaries (compare + blend / minpd / maxpd).
 * ------------------------------------------------------------------------------------------- */
typedef struct {
    double A[LMAX], B[LMAX], C[LMAX], invM[LMAX], Ps[LMAX], Ct[LMAX], imax[LMAX], stiff[LMAX],
        gk[LMAX];
    double ka[LMAX], kb[LMAX], r[LMAX];
    double p12[LMAX], p22[LMAX], margin[LMAX], theta[LMAX], umax[LMAX];
} Lanes;

static void lanes_set(Lanes *l, int j, const Coef *c) {
    l->A[j] = c->A; l->B[j] = c->B; l->C[j] = c->C; l->invM[j] = c->invM; l->Ps[j] = c->Ps;
    l->Ct[j] = c->Ct; l->imax[j] = c->imax; l->stiff[j] = c->stiff; l->gk[j] = c->gk;
    l->ka[j] = c->ka; l->kb[j] = c->kb; l->r[j] = c->r;
    l->p12[j] = c->p12; l->p22[j] = c->p22; l->margin[j] = c->margin; l->theta[j] = c->theta;
    l->umax[j] = c->umax;
}

/* Branch-free building blocks (selects that gcc turns into compare + blend / and-or, min/max).
 *   sel_sgn(x)      sgn(x) with sgn(0) = 0 (and sgn(NaN) = 0), as in the Rust engine
 *   sel_clamp(x,m)  clamp(x, -m, m), the same as Rust's f64::clamp for m > 0 (NaN passes through)
 *   sel_force(c,v)  F_l = C sgn(v) v^2 = (C sgn(v)) (v v), the Rust engine's expression; at v = 0
 *                   it gives (C 0) 0 = +0, the Rust's early return 0.0.
 * gcc if-converts these only with -fno-trapping-math (see README.md): under its default
 * -ftrapping-math it moves a multiply or comparison into one arm of a select and then refuses to
 * execute it unconditionally, and the lane loop stays scalar. */
static inline __attribute__((always_inline)) double sel_sgn(double x) {
    return x > 0.0 ? 1.0 : (x < 0.0 ? -1.0 : 0.0);
}
static inline __attribute__((always_inline)) double sel_clamp(double x, double m) {
    return x < -m ? -m : (x > m ? m : x);
}
static inline __attribute__((always_inline)) double sel_force(double c, double v) {
    return c * sel_sgn(v) * (v * v);
}
/* One lane's dv/dt and right-hand side (the lane's coefficients are the locals Aj, Bj, ... of
 * batch_kernel; sgi and gain are the held valve terms). */
#define LANE_ACCEL(vv, PP) ((Aj * (PP) - Bj * (vv) - sel_force(cj, vv)) * invMj)
#define LANE_RHS(vv, PP, M1, M2, dv, dP, dm1, dm2)                                         \
    do {                                                                                      \
        const double v_ = (vv), P_ = (PP), m1_ = (M1), m2_ = (M2);                            \
        double d_ = Psj - sgi * P_;                                                           \
        double root_ = copysign(sqrt(fabs(d_)), d_); /* ssqrt(Ps - sgn(i) P_l) */             \
        double losses_ = Aj * v_ + Ctj * P_;                                                  \
        dv = LANE_ACCEL(v_, P_);                                                              \
        dP = gain * root_ - stiffj * losses_;                                                 \
        dm1 = m2_;                                                                            \
        dm2 = -kaj * m1_ - kbj * m2_ + kaj * rj;                                              \
    } while (0)

static inline __attribute__((always_inline)) void batch_kernel(const Lanes *restrict p,
                                                               double *restrict v_out,
                                                               const int L) {
    const double h = DT, half = 0.5 * h, sixth = h / 6.0;
    double v[LMAX], P[LMAX], m1[LMAX], m2[LMAX];
    for (int j = 0; j < L; j++) v[j] = P[j] = m1[j] = m2[j] = 0.0;
    for (int n = 0; n < STEPS; n++) {
        for (int j = 0; j < L; j++) { /* the lane loop: vectorised */
            double xv = v[j], xP = P[j], xm1 = m1[j], xm2 = m2[j];
            /* this lane's coefficients, all loaded unconditionally */
            const double Aj = p->A[j], Bj = p->B[j], cj = p->C[j], invMj = p->invM[j];
            const double Psj = p->Ps[j], Ctj = p->Ct[j], stiffj = p->stiff[j];
            const double kaj = p->ka[j], kbj = p->kb[j], rj = p->r[j];
            const double umaxj = p->umax[j], imaxj = p->imax[j];
            /* AMFC law, held over the step */
            double a = LANE_ACCEL(xv, xP);
            double e1 = xm1 - xv, e2 = xm2 - a;
            double fe = p->p12[j] * e1 + p->p22[j] * e2;
            double mag = fabs(fe) * p->margin[j];
            mag = mag > 0.0 ? mag : 0.0;
            double s = sel_sgn(fe) * mag;
            double u = sel_clamp(p->theta[j] * s, umaxj);
            double i = sel_clamp(u, imaxj);
            double sgi = sel_sgn(i), gain = p->gk[j] * i;
            /* RK4 */
            double k1v, k1P, k1a, k1b, k2v, k2P, k2a, k2b, k3v, k3P, k3a, k3b, k4v, k4P, k4a, k4b;
            LANE_RHS(xv, xP, xm1, xm2, k1v, k1P, k1a, k1b);
            LANE_RHS(xv + k1v * half, xP + k1P * half, xm1 + k1a * half, xm2 + k1b * half,
                     k2v, k2P, k2a, k2b);
            LANE_RHS(xv + k2v * half, xP + k2P * half, xm1 + k2a * half, xm2 + k2b * half,
                     k3v, k3P, k3a, k3b);
            LANE_RHS(xv + k3v * h, xP + k3P * h, xm1 + k3a * h, xm2 + k3b * h,
                     k4v, k4P, k4a, k4b);
            v[j] = xv + (k1v + (k2v + k3v) * 2.0 + k4v) * sixth;
            P[j] = xP + (k1P + (k2P + k3P) * 2.0 + k4P) * sixth;
            m1[j] = xm1 + (k1a + (k2a + k3a) * 2.0 + k4a) * sixth;
            m2[j] = xm2 + (k1b + (k2b + k3b) * 2.0 + k4b) * sixth;
        }
    }
    for (int j = 0; j < L; j++) v_out[j] = v[j];
}

__attribute__((noinline)) void run_batch_4(const Lanes *restrict p, double *restrict v_out) {
    batch_kernel(p, v_out, 4);
}
__attribute__((noinline)) void run_batch_8(const Lanes *restrict p, double *restrict v_out) {
    batch_kernel(p, v_out, 8);
}
__attribute__((noinline)) void run_batch_16(const Lanes *restrict p, double *restrict v_out) {
    batch_kernel(p, v_out, 16);
}

typedef void (*BatchFn)(const Lanes *restrict, double *restrict);
static BatchFn batch_fn(int L) { return L == 4 ? run_batch_4 : L == 8 ? run_batch_8 : run_batch_16; }

/* ---------------------------------------------------------------------------------------------
 * Checks
 * ------------------------------------------------------------------------------------------- */
static uint64_t bits(double x) { uint64_t b; memcpy(&b, &x, sizeof b); return b; }

/* The workload's run k: fig4a with load C spread over 0.8 .. 1.2 x 4.9e6 (64 values). */
static Coef run_coef(int k) {
    Raw r = raw_fig4a();
    r.Cload = 4.9e6 * (0.8 + 0.4 * (double)(k % 64) / 63.0);
    return derive(&r);
}

/* Lane j of the "mixed" check: several parameters differ per lane at once. */
static Coef mixed_coef(int j) {
    Raw r = raw_fig4a();
    r.Cload = 4.9e6 * (0.25 + 0.25 * j);
    r.theta = 100.0 * (1.0 + 0.1 * (j % 5));
    r.Ps = 6.86e6 * (1.0 - 0.03 * (j % 3));
    r.xi_b = j % 4 == 3 ? 3.0e4 : 1946.1 + 1000.0 * (j % 4); /* 3e4 > w_m^2: dead zone, u = 0 */
    r.M = 53.4 * (1.0 + 0.05 * (j % 7));
    return derive(&r);
}

static int check_lanes(int L, const char *what, Coef (*coef_of)(int)) {
    Lanes l;
    double out[LMAX];
    int bad = 0;
    memset(&l, 0, sizeof l);
    for (int j = 0; j < L; j++) {
        Coef c = coef_of(j);
        lanes_set(&l, j, &c);
    }
    batch_fn(L)(&l, out);
    for (int j = 0; j < L; j++) {
        Coef c = coef_of(j);
        double s = run_scalar(&c);
        if (bits(s) != bits(out[j])) {
            bad++;
            printf("  MISMATCH L=%d lane %d: batch %.17g scalar %.17g\n", L, j, out[j], s);
        }
    }
    printf("check  batch L=%-2d %-38s %s (%d lanes)\n", L, what,
           bad ? "FAIL" : "bit-identical to scalar: PASS", L);
    return bad;
}

static Coef fig4a_coef(int j) { (void)j; Raw r = raw_fig4a(); return derive(&r); }
static Coef spread_coef(int j) { return run_coef(j * 9 + 1); }

/* ---------------------------------------------------------------------------------------------
 * Timing
 * ------------------------------------------------------------------------------------------- */
static double now(void) {
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static Coef *g_coef;          /* per-run coefficients of the workload */
static volatile double g_sum; /* keeps the results live */

/* Time `runs` runs with lane count L (0 = scalar), the lanes prepared in `lanes`; seconds. */
static double time_runs(int L, int runs, const Lanes *lanes) {
    double sum = 0.0;
    double t0 = now();
    if (L == 0) {
        for (int k = 0; k < runs; k++) {
            sum += run_scalar(&g_coef[k]);
            __asm__ volatile("" ::: "memory");
        }
    } else {
        BatchFn f = batch_fn(L);
        double out[LMAX];
        for (int b = 0; b < runs / L; b++) {
            f(&lanes[b], out);
            for (int j = 0; j < L; j++) sum += out[j];
            __asm__ volatile("" ::: "memory");
        }
    }
    double t = now() - t0;
    g_sum = sum;
    return t;
}

static Lanes *prepare_lanes(int L, int runs) {
    if (L == 0) return NULL;
    Lanes *l = calloc((size_t)(runs / L), sizeof(Lanes));
    if (!l) { perror("calloc"); exit(2); }
    for (int k = 0; k < runs; k++) lanes_set(&l[k / L], k % L, &g_coef[k]);
    return l;
}

static int cmpd(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    int repeats = argc > 1 ? atoi(argv[1]) : 5;
    double target = argc > 2 ? atof(argv[2]) : 0.3;
    if (repeats < 1 || repeats > 101 || !(target > 0.0)) {
        fprintf(stderr, "usage: %s [repeats (1..101)] [target_seconds]\n", argv[0]);
        return 2;
    }
    printf("build  %s\n", BUILD_LABEL);

    /* ---- correctness ---- */
    int bad = 0;
    Coef c0 = fig4a_coef(0);
    printf("check  p12 = %.12g  p22 = %.12g  (w_m^2 - xi_b) = %.12g\n", c0.p12, c0.p22, c0.margin);
    double v = run_scalar(&c0);
    double err = fabs(v - V_EXPECTED);
    printf("check  scalar fig4a v(0.2 s) = %.15f  (expected %.12f, |diff| = %.1e) %s\n", v,
           V_EXPECTED, err, err <= 1e-11 ? "PASS" : "FAIL");
    bad += err > 1e-11;
    int Ls[3] = {4, 8, 16};
    for (int q = 0; q < 3; q++) {
        bad += check_lanes(Ls[q], "identical lanes (fig4a)", fig4a_coef);
        bad += check_lanes(Ls[q], "load C varied per lane", spread_coef);
        bad += check_lanes(Ls[q], "C, theta, Ps, xi_b, M varied", mixed_coef);
    }
    if (bad) {
        printf("checks FAILED (%d); not timing\n", bad);
        return 1;
    }

    /* ---- timing ---- */
    /* The workload: runs k = 0, 1, ... of fig4a with the load C spread (run_coef); a batch of L
     * takes L consecutive runs.  Each variant's run count is calibrated so that one measurement
     * takes about `target` seconds; the repeats are interleaved (rep 1 of every variant, then
     * rep 2, ...) so that a change in the machine's load hits all variants alike. */
    enum { NV = 4, MAXRUNS = 1 << 17 };
    g_coef = malloc(sizeof(Coef) * (size_t)MAXRUNS);
    if (!g_coef) { perror("malloc"); return 2; }
    for (int k = 0; k < MAXRUNS; k++) g_coef[k] = run_coef(k);
    const char *names[NV] = {"scalar", "batch L=4", "batch L=8", "batch L=16"};
    int lanes_of[NV] = {0, 4, 8, 16}, runs_of[NV];
    Lanes *lanes_for[NV];
    double ns[NV][101];
    for (int q = 0; q < NV; q++) { /* calibrate (this also warms up) */
        int L = lanes_of[q], runs = 64;
        double t;
        for (;;) {
            Lanes *l = prepare_lanes(L, runs);
            t = time_runs(L, runs, l);
            free(l);
            if (t >= target / 4 || runs >= MAXRUNS) break;
            runs *= 2;
        }
        int want = ((int)(runs * (target / t)) / 64 + 1) * 64;
        runs_of[q] = want > MAXRUNS ? MAXRUNS : want;
        lanes_for[q] = prepare_lanes(L, runs_of[q]);
    }
    for (int rep = 0; rep < repeats; rep++)
        for (int q = 0; q < NV; q++)
            ns[q][rep] = time_runs(lanes_of[q], runs_of[q], lanes_for[q]) * 1e9 /
                         ((double)runs_of[q] * STEPS);
    printf("%-13s %-11s %6s %5s %10s %10s %9s %8s\n", "time", "variant", "runs", "reps",
           "median ns", "min ns", "max ns", "s/meas");
    for (int q = 0; q < NV; q++) {
        double *x = ns[q];
        qsort(x, (size_t)repeats, sizeof x[0], cmpd);
        double med = repeats % 2 ? x[repeats / 2] : 0.5 * (x[repeats / 2 - 1] + x[repeats / 2]);
        printf("%-13s %-11s %6d %5d %10.2f %10.2f %9.2f %8.3f\n", BUILD_LABEL, names[q],
               runs_of[q], repeats, med, x[0], x[repeats - 1],
               med * 1e-9 * runs_of[q] * STEPS);
        free(lanes_for[q]);
    }
    /* per-run identity on the timing workload itself (first 256 runs, every lane count) */
    int mism = 0;
    for (int q = 1; q < 4; q++) {
        int L = lanes_of[q];
        Lanes l;
        double out[LMAX];
        memset(&l, 0, sizeof l);
        for (int b = 0; b < 256 / L; b++) {
            for (int j = 0; j < L; j++) lanes_set(&l, j, &g_coef[b * L + j]);
            batch_fn(L)(&l, out);
            for (int j = 0; j < L; j++) mism += bits(out[j]) != bits(run_scalar(&g_coef[b * L + j]));
        }
    }
    printf("check  timing workload, first 256 runs, L = 4/8/16 vs scalar: %s\n",
           mism ? "FAIL" : "bit-identical: PASS");
    free(g_coef);
    return mism != 0;
}
