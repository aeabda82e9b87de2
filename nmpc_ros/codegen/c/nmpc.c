/* nmpc.c: the step around the generated solver (see nmpc.h). Static storage only. */
#include <math.h>
#include <string.h>

#include "nmpc.h"
#include "nmpc_solver.h"

static double p[NMPC_NP];                 /* x0 (nx), T, r_0..r_N (nx + nu each), weights */
static double w0[NMPC_NW], lam_x0[NMPC_NW], lam_g0[NMPC_NG];
static double w[NMPC_NW], lam_x[NMPC_NW], g[NMPC_NG], lam_g[NMPC_NG], f;
static int warm, status = NMPC_NOT_FINITE;
static double violation = INFINITY;

/* work arrays of the generated solver, sized by its own macros */
static const casadi_real *arg[NMPC_SOLVER_SZ_ARG];
static casadi_real *res[NMPC_SOLVER_SZ_RES];
static casadi_int iw[NMPC_SOLVER_SZ_IW];
static casadi_real work[NMPC_SOLVER_SZ_W];

#define R_AT(k) (p + NMPC_NX + 1 + (k) * (NMPC_NX + NMPC_NU))
#define WEIGHTS (p + NMPC_NX + 1 + (NMPC_N + 1) * (NMPC_NX + NMPC_NU))

void nmpc_init(void) {
    memset(p, 0, sizeof p);
    p[NMPC_NX] = NMPC_N * NMPC_DT;
    memcpy(WEIGHTS, nmpc_default_weights, sizeof(double) * NMPC_NWEIGHTS);
    nmpc_reset();
}

void nmpc_set_state(const double *x) { memcpy(p, x, sizeof(double) * NMPC_NX); }

void nmpc_set_reference(const double *x_ref, const double *u_ref) {
    for (int k = 0; k <= NMPC_N; ++k) {
        memcpy(R_AT(k), x_ref + k * NMPC_NX, sizeof(double) * NMPC_NX);
        memcpy(R_AT(k) + NMPC_NX, u_ref + k * NMPC_NU, sizeof(double) * NMPC_NU);
    }
}

void nmpc_set_weights(const double *weights) { memcpy(WEIGHTS, weights, sizeof(double) * NMPC_NWEIGHTS); }

void nmpc_reset(void) { warm = 0; }

static double clip(double v, double lo, double hi) { return v < lo ? lo : (v > hi ? hi : v); }

/* cold start: states on the line from x0 to x_ref[N], controls from u_ref[0] to u_ref[N], within bounds */
static void cold_guess(void) {
    for (int k = 0; k <= NMPC_N; ++k)
        for (int i = 0; i < NMPC_NX; ++i) {
            double a = p[i], b = R_AT(NMPC_N)[i];
            w0[nmpc_x_rows[k * NMPC_NX + i]] = (b - a) * nmpc_x_s[k] + a;
        }
    for (int k = 0; k < NMPC_N; ++k)
        for (int i = 0; i < NMPC_NU; ++i) {
            double a = R_AT(0)[NMPC_NX + i], b = R_AT(NMPC_N)[NMPC_NX + i];
            w0[nmpc_u_rows[k * NMPC_NU + i]] = (b - a) * nmpc_u_s[k] + a;
        }
    for (int j = 0; j < NMPC_NW; ++j) w0[j] = clip(w0[j], nmpc_lbw[j], nmpc_ubw[j]);
    memset(lam_x0, 0, sizeof lam_x0);
    memset(lam_g0, 0, sizeof lam_g0);
}

/* warm start: the previous primal and dual solution moved one interval earlier (last one repeated) */
static void shifted_guess(void) {
    for (int j = 0; j < NMPC_NW; ++j) { w0[j] = w[nmpc_shift_w[j]]; lam_x0[j] = lam_x[nmpc_shift_w[j]]; }
    for (int j = 0; j < NMPC_NG; ++j) lam_g0[j] = lam_g[nmpc_shift_g[j]];
}

int nmpc_solve_nlp(const double *p_, const double *w0_, const double *lam_x0_, const double *lam_g0_,
                   double *w_, double *f_, double *g_, double *lam_x_, double *lam_g_) {
    arg[0] = w0_; arg[1] = p_; arg[2] = nmpc_lbw; arg[3] = nmpc_ubw; arg[4] = nmpc_lbg; arg[5] = nmpc_ubg;
    arg[6] = lam_x0_; arg[7] = lam_g0_;
    res[0] = w_; res[1] = f_; res[2] = g_; res[3] = lam_x_; res[4] = lam_g_; res[5] = 0;
    int mem = NMPC_SOLVER_CHECKOUT();
    int flag = NMPC_SOLVER(arg, res, iw, work, mem);
    NMPC_SOLVER_RELEASE(mem);
    return flag;
}

int nmpc_solve(void) {
    if (warm) shifted_guess(); else cold_guess();
    int flag = nmpc_solve_nlp(p, w0, lam_x0, lam_g0, w, &f, g, lam_x, lam_g);
    int finite = isfinite(f);
    violation = 0.0;
    for (int j = 0; j < NMPC_NW; ++j) {
        finite = finite && isfinite(w[j]) && isfinite(lam_x[j]);
        violation = fmax(violation, fmax(nmpc_lbw[j] - w[j], w[j] - nmpc_ubw[j]));
    }
    for (int j = 0; j < NMPC_NG; ++j) {
        finite = finite && isfinite(g[j]) && isfinite(lam_g[j]);
        violation = fmax(violation, fmax(nmpc_lbg[j] - g[j], g[j] - nmpc_ubg[j]));
    }
    status = flag ? NMPC_SOLVER_ERROR : (finite ? NMPC_OK : NMPC_NOT_FINITE);
    warm = status == NMPC_OK;
    return status;
}

void nmpc_get_control(double *u) {
    for (int i = 0; i < NMPC_NU; ++i) u[i] = w[nmpc_u_rows[i]];
}

int nmpc_status(void) { return status; }
double nmpc_cost(void) { return f; }
double nmpc_violation(void) { return violation; }

void nmpc_get_prediction(double *x, double *u) {
    for (int j = 0; j < (NMPC_N + 1) * NMPC_NX; ++j) x[j] = w[nmpc_x_rows[j]];
    for (int j = 0; j < NMPC_N * NMPC_NU; ++j) u[j] = w[nmpc_u_rows[j]];
}

int nmpc_size(const char *what) {
    static const struct { const char *name; int value; } sizes[] = {
        {"nx", NMPC_NX}, {"nu", NMPC_NU}, {"N", NMPC_N}, {"nweights", NMPC_NWEIGHTS},
        {"nw", NMPC_NW}, {"ng", NMPC_NG}, {"np", NMPC_NP}};
    for (unsigned i = 0; i < sizeof sizes / sizeof sizes[0]; ++i)
        if (strcmp(what, sizes[i].name) == 0) return sizes[i].value;
    return -1;
}
