/* Times a generated C module with the anchor's protocol
 * (../shared/reference/anchor/README.md, "Timing methodology"): a pool of
 * 256 states from the 64-bit LCG, call k uses entry k mod 256, every output
 * added to one accumulator, iterations calibrated to TARGET seconds per
 * repeat, 7 repeats, median ns per call. Compiled on its own and linked
 * against the module's object, so nothing is inlined into the loop:
 *
 *   gcc -O3 -march=native -c NAME.c
 *   gcc -O3 -march=native -DJG_HEADER='"NAME.h"' -D'JG(x)=NAME_##x' \
 *       -D'JG_CODE(x)=NAME_UPPER_##x' c-bench.c NAME.o -lm
 *
 * Prints one JSON object: control_ns, a6_bd_ns, step_ns (the independent
 * controller), each {median, ns[7], iters}, and the accumulator. */
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include JG_HEADER

#define N JG_CODE(N)
#define POOL 256

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static unsigned long long state = 0x9E3779B97F4A7C15ULL;
static double uniform(double lo, double hi)
{
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * ((double)(state >> 11) * (1.0 / 9007199254740992.0));
}

static int by_value(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double xs[POOL][5 * N], vs[POOL][N];
static JG(controller) ctrl;
static double acc;

/* One call of the function under test on pool entry s. */
static void call_control(int s)
{
    double u[N];
    int i;
    if (JG(control)(xs[s], vs[s], u) == JG_CODE(OK))
        for (i = 0; i < N; ++i) acc += u[i];
}

static void call_a6_bd(int s)
{
    double a6[N], bd[N * N];
    int i;
    if (JG(a6_bd)(xs[s], a6, bd) == JG_CODE(OK)) {
        for (i = 0; i < N; ++i) acc += a6[i];
        for (i = 0; i < N * N; ++i) acc += bd[i];
    }
}

static void call_step(int s)
{
    double u[N];
    int i;
    /* y: the pool's q (a small move around the pose), r: its p */
    if (JG(controller_step)(&ctrl, xs[s], xs[s] + 2 * N, u) == JG_CODE(OK))
        for (i = 0; i < N; ++i) acc += u[i];
}

static void time_it(const char *name, void (*f)(int), double target, int last)
{
    long iters = 1000, it;
    double ns[7], sorted[7];
    int r, cal;
    for (cal = 0; cal < 8; ++cal) {
        double t0 = now(), dt;
        for (it = 0; it < iters; ++it) f((int)(it & (POOL - 1)));
        dt = now() - t0;
        if (dt > 0.05) {
            iters = (long)((double)iters * target / dt) + 1;
            break;
        }
        iters *= 4;
    }
    for (r = 0; r < 7; ++r) {
        double t0 = now();
        for (it = 0; it < iters; ++it) f((int)(it & (POOL - 1)));
        ns[r] = (now() - t0) / (double)iters * 1e9;
        sorted[r] = ns[r];
    }
    qsort(sorted, 7, sizeof(double), by_value);
    printf("  \"%s\": {\"median\": %.3f, \"iters\": %ld, \"ns\": [", name, sorted[3], iters);
    for (r = 0; r < 7; ++r) printf("%s%.3f", r ? ", " : "", ns[r]);
    printf("]}%s\n", last ? "" : ",");
}

int main(int argc, char **argv)
{
    double target = argc > 1 ? atof(argv[1]) : 0.3;
    int s, i;
    for (s = 0; s < POOL; ++s) {
        for (i = 0; i < N; ++i) {
            xs[s][i] = uniform(-1.5, 1.5);
            xs[s][N + i] = uniform(-1, 1);
            xs[s][2 * N + i] = xs[s][i] + uniform(-0.01, 0.01);
            xs[s][3 * N + i] = uniform(-1, 1);
            xs[s][4 * N + i] = uniform(-10, 10);
            vs[s][i] = uniform(-5, 5);
        }
    }
    if (JG(controller_init)(&ctrl, JG_CODE(INDEPENDENT)) != JG_CODE(OK)) return 1;
    if (JG(controller_reset)(&ctrl, xs[0], xs[0]) != JG_CODE(OK)) return 1;
    printf("{\n");
    time_it("control_ns", call_control, target, 0);
    time_it("a6_bd_ns", call_a6_bd, target, 0);
    time_it("step_ns", call_step, target, 0);
    printf("  \"acc\": %.17g\n}\n", acc);
    return 0;
}
