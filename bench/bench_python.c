/*
 * bench_python.c — the C side of bench/bench_python.py (issue #14): the tractor's straight
 * trial called from C the two ways the Python package calls it, so that the script can
 * report the package's overhead per call against the same work from C in the same run:
 *   call: what terramc.trial(ini) does — load the INI, build the set-up and a workspace,
 *         run with the trajectory recorded, free everything;
 *   run:  what TrialSetup.run() does on a re-used set-up and workspace — run with the
 *         trajectory recorded, free the record.
 * Prints, per call, the best (over 3 rounds) mean thread CPU time and wall time of N calls:
 *     c_call_cpu_s <s>  c_call_wall_s <s>  c_run_cpu_s <s>  c_run_wall_s <s>
 * one "key value" per line. Usage: bench_python [FILE.ini [N]] (defaults:
 * examples/tractor_straight_B.ini, 20). Never fails on time.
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

int main(int argc, char **argv)
{
    const char *ini = argc > 1 ? argv[1] : "examples/tractor_straight_B.ini";
    int n = argc > 2 ? atoi(argv[2]) : 20;
    if (n < 1)
        n = 1;
    one_call(ini, 1); /* warm-up: page in code and data */
    double best_cc = 1e30, best_cw = 1e30, best_rc = 1e30, best_rw = 1e30;
    tm_error e;
    tm_config *cfg;
    tm_trial_setup *s;
    tm_trial_work *w;
    if (tm_config_load(ini, &cfg, &e) != TM_OK || tm_trial_setup_create(cfg, &s, &e) != TM_OK)
        die(ini, &e);
    tm_config_free(cfg);
    if (tm_trial_work_create(s, &w, &e) != TM_OK)
        die(ini, &e);
    for (int round = 0; round < 3; round++) {
        double c0 = clock_s(CLOCK_THREAD_CPUTIME_ID), w0 = clock_s(CLOCK_MONOTONIC);
        for (int i = 0; i < n; i++)
            one_call(ini, (uint64_t)i + 1);
        double cc = (clock_s(CLOCK_THREAD_CPUTIME_ID) - c0) / n, cw = (clock_s(CLOCK_MONOTONIC) - w0) / n;
        c0 = clock_s(CLOCK_THREAD_CPUTIME_ID);
        w0 = clock_s(CLOCK_MONOTONIC);
        for (int i = 0; i < n; i++) {
            tm_trial_result r;
            double *rec = NULL;
            size_t nrec = 0;
            tm_trial_run(s, w, (uint64_t)i + 1, 0, &r, &rec, &nrec);
            free(rec);
        }
        double rc = (clock_s(CLOCK_THREAD_CPUTIME_ID) - c0) / n, rw = (clock_s(CLOCK_MONOTONIC) - w0) / n;
        if (cc < best_cc) best_cc = cc;
        if (cw < best_cw) best_cw = cw;
        if (rc < best_rc) best_rc = rc;
        if (rw < best_rw) best_rw = rw;
    }
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
    printf("c_call_cpu_s %.9f\nc_call_wall_s %.9f\nc_run_cpu_s %.9f\nc_run_wall_s %.9f\n", best_cc,
           best_cw, best_rc, best_rw);
    return 0;
}
