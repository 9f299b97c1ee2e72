/*
 * bench_python.c — the C side of bench/bench_python.py (issue #14): the tractor's straight
 * trial called from C the two ways the Python package calls it, through the same shared
 * library (the Makefile links this program with libterramc.so), so that the script can
 * report the package's overhead per call against the same work from C in the same run:
 *   call: what terramc.trial(ini) does — load the INI, build the set-up and a workspace,
 *         run with the trajectory recorded, free everything;
 *   run:  what TrialSetup.run() does on a re-used set-up and workspace — run with the
 *         trajectory recorded, free the record.
 * N calls of each (alternating, seeds 1..N); prints the smallest and the median thread CPU
 * time and wall time of one call, one "key value" per line:
 *     c_call_cpu_min_s, c_call_cpu_median_s, c_call_wall_min_s, ..., c_run_wall_median_s
 * (the smallest is what a call costs undisturbed by the other jobs of a shared machine).
 * Usage: bench_python [FILE.ini [N]] (defaults: examples/tractor_straight_B.ini, 20).
 * Never fails on time.
 */
#include "terramc/vehicle.h"

#include <stdio.h>
#include <stdlib.h>
#include <time.h>

static double clock_s(clockid_t id)
{
    struct timespec ts;
    clock_gettime(id, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static void die(const char *what, const tm_error *e)
{
    fprintf(stderr, "bench_python: %s: %s\n", what, e->message);
    exit(1);
}

static void one_call(const char *ini, uint64_t seed)
{
    tm_error e;
    tm_config *cfg;
    tm_trial_setup *s;
    tm_trial_work *w;
    if (tm_config_load(ini, &cfg, &e) != TM_OK)
        die(ini, &e);
    if (tm_trial_setup_create(cfg, &s, &e) != TM_OK)
        die(ini, &e);
    tm_config_free(cfg);
    if (tm_trial_work_create(s, &w, &e) != TM_OK)
        die(ini, &e);
    tm_trial_result r;
    double *rec = NULL;
    size_t nrec = 0;
    tm_trial_run(s, w, seed, 0, &r, &rec, &nrec);
    if (r.status != TM_OK)
        fprintf(stderr, "bench_python: trial failed: %s\n", r.message);
    free(rec);
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

/* Print "<key>_min_s" and "<key>_median_s" of t[0..n-1] (sorted in place). */
static void report(const char *key, double *t, int n)
{
    qsort(t, (size_t)n, sizeof *t, cmp_double);
    printf("%s_min_s %.9f\n%s_median_s %.9f\n", key, t[0], key, n % 2 ? t[n / 2] : 0.5 * (t[n / 2 - 1] + t[n / 2]));
}

int main(int argc, char **argv)
{
    const char *ini = argc > 1 ? argv[1] : "examples/tractor_straight_B.ini";
    int n = argc > 2 ? atoi(argv[2]) : 20;
    if (n < 1)
        n = 1;
    one_call(ini, 1); /* warm-up: page in code and data */
    tm_error e;
    tm_config *cfg;
    tm_trial_setup *s;
    tm_trial_work *w;
    if (tm_config_load(ini, &cfg, &e) != TM_OK || tm_trial_setup_create(cfg, &s, &e) != TM_OK)
        die(ini, &e);
    tm_config_free(cfg);
    if (tm_trial_work_create(s, &w, &e) != TM_OK)
        die(ini, &e);
    double *cc = malloc((size_t)n * sizeof *cc), *cw = malloc((size_t)n * sizeof *cw);
    double *rc = malloc((size_t)n * sizeof *rc), *rw = malloc((size_t)n * sizeof *rw);
    if (!cc || !cw || !rc || !rw)
        return 1;
    for (int i = 0; i < n; i++) {
        double c0 = clock_s(CLOCK_THREAD_CPUTIME_ID), w0 = clock_s(CLOCK_MONOTONIC);
        one_call(ini, (uint64_t)i + 1);
        cc[i] = clock_s(CLOCK_THREAD_CPUTIME_ID) - c0;
        cw[i] = clock_s(CLOCK_MONOTONIC) - w0;
        tm_trial_result r;
        double *rec = NULL;
        size_t nrec = 0;
        c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
        w0 = clock_s(CLOCK_MONOTONIC);
        tm_trial_run(s, w, (uint64_t)i + 1, 0, &r, &rec, &nrec);
        free(rec);
        rc[i] = clock_s(CLOCK_THREAD_CPUTIME_ID) - c0;
        rw[i] = clock_s(CLOCK_MONOTONIC) - w0;
    }
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
    report("c_call_cpu", cc, n);
    report("c_call_wall", cw, n);
    report("c_run_cpu", rc, n);
    report("c_run_wall", rw, n);
    free(cc);
    free(cw);
    free(rc);
    free(rw);
    return 0;
}
