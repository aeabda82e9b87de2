/* example.c: the NMPC step closed around the robot's own model (NMPC_PLANT_SUBSTEPS RK4 steps per
 * interval) from the state given on the command line (default: rest at zero) to the generated setpoint.
 * Prints one line per step with `-v`, then the final state and the per-step time of nmpc_solve.
 * usage: ./example [-v] [steps] [x_1 ... x_nx]  (steps: 1 to MAX_STEPS; the start: all nx values or none) */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#include "example_target.h"
#include "nmpc.h"
#include "nmpc_solver.h"

#define MAX_STEPS 100000

static double elapsed[MAX_STEPS];

static int by_value(const void *a, const void *b) {
    double d = *(const double *)a - *(const double *)b;
    return (d > 0) - (d < 0);
}

/* 1 if all of s is a number (strtod leaves nothing over), stored in *value. */
static int number(const char *s, double *value) {
    char *end;
    *value = strtod(s, &end);
    return end != s && *end == '\0';
}

int main(int argc, char **argv) {
    int verbose = argc > 1 && strcmp(argv[1], "-v") == 0;
    double given = 100, x[NMPC_NX] = {0}, u[NMPC_NU], x_ref[(NMPC_N + 1) * NMPC_NX], u_ref[(NMPC_N + 1) * NMPC_NU];
    int states = argc - 2 - verbose;
    if (argc > 1 + verbose && (!number(argv[1 + verbose], &given) || !(given >= 1 && given <= MAX_STEPS) ||
                               given != (int)given)) {
        fprintf(stderr, "steps: a whole number from 1 to %d, got %s\n", MAX_STEPS, argv[1 + verbose]);
        return 2;
    }
    if (states > 0 && states != NMPC_NX) {
        fprintf(stderr, "the start needs all %d state values, got %d\nusage: %s [-v] [steps] [x_1 ... x_%d]\n",
                NMPC_NX, states, argv[0], NMPC_NX);
        return 2;
    }
    for (int i = 0; i < states; ++i)
        if (!number(argv[2 + verbose + i], &x[i]) || !isfinite(x[i])) {
            fprintf(stderr, "x_%d: not a finite number: %s\n", i + 1, argv[2 + verbose + i]);
            return 2;
        }
    int steps = (int)given;
    for (int k = 0; k <= NMPC_N; ++k) {
        memcpy(x_ref + k * NMPC_NX, nmpc_setpoint, sizeof(double) * NMPC_NX);
        memcpy(u_ref + k * NMPC_NU, nmpc_setpoint_control, sizeof(double) * NMPC_NU);
    }
    nmpc_init();
    nmpc_set_reference(x_ref, u_ref);
    const casadi_real *arg[NMPC_PLANT_SZ_ARG] = {x, u};
    double next[NMPC_NX];
    casadi_real *res[NMPC_PLANT_SZ_RES] = {next};
    static casadi_int iw[NMPC_PLANT_SZ_IW + 1];
    static casadi_real work[NMPC_PLANT_SZ_W + 1];
    int failures = 0;
    for (int k = 0; k < steps; ++k) {
        struct timespec t0, t1;
        nmpc_set_state(x);
        clock_gettime(CLOCK_MONOTONIC, &t0);
        int status = nmpc_solve();
        clock_gettime(CLOCK_MONOTONIC, &t1);
        elapsed[k] = (t1.tv_sec - t0.tv_sec) + 1e-9 * (t1.tv_nsec - t0.tv_nsec);
        if (status != NMPC_OK) { ++failures; memcpy(u, nmpc_setpoint_control, sizeof u); }
        else nmpc_get_control(u);
        if (verbose) {
            printf("t %.3f status %d u", k * NMPC_DT, status);
            for (int i = 0; i < NMPC_NU; ++i) printf(" %.6f", u[i]);
            printf(" x");
            for (int i = 0; i < NMPC_NX; ++i) printf(" %.6f", x[i]);
            printf("\n");
        }
        if (NMPC_PLANT(arg, res, iw, work, 0)) { fprintf(stderr, "plant evaluation failed\n"); return 1; }
        memcpy(x, next, sizeof x);
    }
    printf("final state");
    for (int i = 0; i < NMPC_NX; ++i) printf(" %.6f", x[i]);
    qsort(elapsed, steps, sizeof elapsed[0], by_value);
    printf("\nsteps %d failures %d solve time median %.4f ms max %.4f ms\n", steps, failures,
           1e3 * elapsed[steps / 2], 1e3 * elapsed[steps - 1]);
    return failures ? 1 : 0;
}
