/*
 * The timing driver of `eombench evaluate`: the generated functions of one robot, in C, per state.
 *
 *   timing STATES_FILE BUDGET_S
 *
 * STATES_FILE: int64 S, int64 n, then q, qd, qdd (S*n doubles each, row-major).  Built with the
 * generated file (a separate translation unit, no link-time optimization) and with noop.c (the
 * empty call that measures this loop itself), all with the same compiler flags; compiled with
 * -DEOM_PREFIX=<prefix>, and -DEOM_BASE_REGRESSOR where the file has <prefix>_base_regressor (its base
 * parameters' Y_b, n x <prefix>_base_parameters()).  For each function (the same scheme as the Pinocchio program,
 * pinocchio_timing.cpp):
 *   - a warm-up pass over the S states;
 *   - batch: passes over the S states until BUDGET_S is spent (at least 3, at most 1000); per state
 *     = elapsed / S; the minimum and the median over the passes;
 *   - single: state 0 over and over, in chunks of K calls (a chunk ~ BUDGET_S / 10) until BUDGET_S is
 *     spent (at least 5 chunks); the minimum over chunks of elapsed / K;
 *   - one output entry of every call is added to a sink that is printed, so no call is dead.
 * The loop with the empty call is timed the same way and reported apart, never subtracted.
 * Prints one JSON object on stdout.
 */
#define _POSIX_C_SOURCE 199309L
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define CAT_(a, b) a##_##b
#define CAT(a, b) CAT_(a, b)
#define GEN(name) CAT(EOM_PREFIX, name)

void GEN(inverse_dynamics)(const double *q, const double *qd, const double *qdd, double *tau);
void GEN(mass_matrix)(const double *q, double *M);
void GEN(coriolis)(const double *q, const double *qd, double *C);
void GEN(gravity)(const double *q, double *g);
int GEN(dof)(void);
#ifdef EOM_BASE_REGRESSOR
void GEN(base_regressor)(const double *q, const double *qd, const double *qdd, double *Yb);
int GEN(base_parameters)(void);
#define BASE_COLUMNS (GEN(base_parameters)())
#else
#define BASE_COLUMNS 0
#endif
void eombench_noop(const double *q, const double *qd, const double *qdd, double *out);

enum { ID, MASS, CORIOLIS, GRAVITY, BASE, NOOP, COUNT };
static const char *NAMES[COUNT] = {"inverse_dynamics", "mass_matrix", "coriolis", "gravity", "base_regressor",
                                   "loop_overhead"};

static double now(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static double sink = 0.0;

/* count calls, the k-th on state k * stride (stride 0: one state over and over); seconds per call.
 * The switch is outside the loops. */
static double pass(int which, long count, long stride, const double *q, const double *qd, const double *qdd,
                   double *out) {
    double start = now();
    long k, at;
    switch (which) {
    case ID: for (k = at = 0; k < count; ++k, at += stride) { GEN(inverse_dynamics)(q + at, qd + at, qdd + at, out); sink += out[0]; } break;
    case MASS: for (k = at = 0; k < count; ++k, at += stride) { GEN(mass_matrix)(q + at, out); sink += out[0]; } break;
    case CORIOLIS: for (k = at = 0; k < count; ++k, at += stride) { GEN(coriolis)(q + at, qd + at, out); sink += out[0]; } break;
    case GRAVITY: for (k = at = 0; k < count; ++k, at += stride) { GEN(gravity)(q + at, out); sink += out[0]; } break;
#ifdef EOM_BASE_REGRESSOR
    case BASE: for (k = at = 0; k < count; ++k, at += stride) { GEN(base_regressor)(q + at, qd + at, qdd + at, out); sink += out[0]; } break;
#endif
    default: for (k = at = 0; k < count; ++k, at += stride) { eombench_noop(q + at, qd + at, qdd + at, out); sink += out[0]; } break;
    }
    return (now() - start) / (double)count;
}

static int compare(const void *a, const void *b) {
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

int main(int argc, char **argv) {
    if (argc != 3) { fprintf(stderr, "usage: %s STATES_FILE BUDGET_S\n", argv[0]); return 2; }
    FILE *file = fopen(argv[1], "rb");
    if (!file) { fprintf(stderr, "cannot open %s\n", argv[1]); return 2; }
    int64_t header[2];
    if (fread(header, sizeof header, 1, file) != 1) { fprintf(stderr, "%s: no header\n", argv[1]); return 2; }
    long S = (long)header[0], n = (long)header[1];
    if (n != GEN(dof)() || S < 1) { fprintf(stderr, "%s: %ld states of %ld coordinates; the code has %d\n", argv[1], S, n, GEN(dof)()); return 2; }
    double *data = malloc(sizeof(double) * (size_t)(3 * S * n));
    double *out = malloc(sizeof(double) * (size_t)(n * n + n * BASE_COLUMNS + 1));
    if (!data || !out || fread(data, sizeof(double), (size_t)(3 * S * n), file) != (size_t)(3 * S * n)) {
        fprintf(stderr, "%s: short file\n", argv[1]); return 2;
    }
    fclose(file);
    const double *q = data, *qd = data + S * n, *qdd = data + 2 * S * n;
    double budget = atof(argv[2]);
    enum { MAX_PASSES = 1000 };
    static double times[MAX_PASSES];
    printf("{\"batch_states\": %ld", S);
    for (int which = 0; which < COUNT; ++which) {
        if (which == BASE && BASE_COLUMNS == 0) continue;                      /* no base regressor in the file */
        pass(which, S, n, q, qd, qdd, out);                                   /* warm-up */
        int passes = 0;
        double spent = 0.0;
        while (passes < MAX_PASSES && (passes < 3 || spent < budget)) {
            times[passes] = pass(which, S, n, q, qd, qdd, out);
            spent += times[passes] * (double)S;
            ++passes;
        }
        qsort(times, (size_t)passes, sizeof(double), compare);
        double median = passes % 2 ? times[passes / 2] : 0.5 * (times[passes / 2 - 1] + times[passes / 2]);
        long K = (long)(budget / 10.0 / (times[0] > 1e-9 ? times[0] : 1e-9));
        if (K < 1) K = 1;
        double single = 1e300;
        spent = 0.0;
        for (int chunk = 0; chunk < 5 || spent < budget; ++chunk) {
            double t = pass(which, K, 0, q, qd, qdd, out);
            if (t < single) single = t;
            spent += t * (double)K;
        }
        printf(", \"%s\": {\"batch_us\": %.6g, \"batch_median_us\": %.6g, \"single_us\": %.6g, \"repeats\": %d}",
               NAMES[which], 1e6 * times[0], 1e6 * median, 1e6 * single, passes);
    }
    printf(", \"sink\": %.17g}\n", sink);
    free(data);
    free(out);
    return 0;
}
