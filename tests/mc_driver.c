/*
 * mc_driver.c — test driver for the Monte Carlo engine: a synthetic trial and a small command
 * line around tm_study_run(), so the tests can kill a running study with SIGKILL, resume it,
 * and run it under mpirun. test_montecarlo.c includes this file (with MC_DRIVER_NO_MAIN) to
 * run the very same trial in-process.
 *
 * The synthetic trial: parameters a ~ normal(1, 0.2), b ~ uniform(0, 2),
 * c ~ truncnormal(0.5, 0.3, 0, 1), d ~ lognormal(0, 0.25); a noise term from the trial's own
 * stream TM_STREAM_TRIAL_FREE; metrics
 *   m1 = a + 0.1 noise,   m2 = a b + (a cheap deterministic loop over the worker's buffer),
 *   m3 = c d;
 * the trial fails (TM_ESOLVER, a message with a comma and quotes) when b > fail_above, and
 * sleeps sleep_us microseconds when asked (to make a study slow enough to kill) or spins
 * through `work` square roots (CPU load for scaling measurements).
 *
 *   mc_driver --out DIR [--trials N] [--threads T] [--seed S] [--resume] [--force] [--target-ci R]
 *             [--batch B] [--sleep-us U] [--work N] [--fail-above X] [--fingerprint TEXT] [--quiet]
 *             [--progress] [--fail-worker]
 * Exit status: 0 all trials ok, 3 some failed, 2 bad input or refused resume, 1 other errors.
 */
#include "terramc/montecarlo.h"

#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct mc_synth_opts {
    const char *out;
    int64_t trials;
    int threads;
    uint64_t seed;
    int resume;
    double target_ci;
    int64_t batch;
    long sleep_us;
    long work;
    double fail_above;
    const char *fingerprint;
    int quiet;
    FILE *progress;
    int fail_worker;
    int force;
    const char *const *extra_files;
} mc_synth_opts;

static void mc_synth_defaults(mc_synth_opts *o)
{
    memset(o, 0, sizeof *o);
    o->out = "mc-test";
    o->trials = 200;
    o->threads = 1;
    o->seed = 7;
    o->fail_above = INFINITY;
    o->fingerprint = "[study]\nsynthetic = 1\n";
    o->quiet = 1;
}

#define MC_SYNTH_BUF 256

typedef struct {
    const mc_synth_opts *o;
} mc_synth_user;

static tm_status synth_worker_create(void *user, void **worker, tm_error *err)
{
    const mc_synth_user *u = user;
    if (u->o->fail_worker)
        return tm_error_set(err, TM_ELIMIT, "synthetic worker refused to start");
    double *buf = malloc(MC_SYNTH_BUF * sizeof *buf);
    if (!buf)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    *worker = buf;
    return TM_OK;
}

static void synth_worker_free(void *user, void *worker)
{
    (void)user;
    free(worker);
}

static tm_status synth_trial(void *user, void *worker, uint64_t seed, uint64_t trial,
                             const double *p, double *m, char *msg, size_t msglen)
{
    const mc_synth_user *u = user;
    double *buf = worker;
    if (!buf)
        return TM_EINTERNAL;
    if (u->o->work > 0) { /* CPU load for scaling measurements; does not touch the metrics */
        volatile double sink = 0;
        for (long i = 0; i < u->o->work; i++)
            sink += sqrt((double)i + p[0]);
        (void)sink;
    }
    if (u->o->sleep_us > 0) {
        struct timespec ts = {u->o->sleep_us / 1000000, (u->o->sleep_us % 1000000) * 1000};
        nanosleep(&ts, NULL);
    }
    tm_rng rng;
    tm_rng_init(&rng, seed, trial, TM_STREAM_TRIAL_FREE);
    double noise = tm_rng_uniform(&rng) - 0.5;
    for (int i = 0; i < MC_SYNTH_BUF; i++)
        buf[i] = sin(p[0] * i + p[1]);
    double acc = 0;
    for (int i = 0; i < MC_SYNTH_BUF; i++)
        acc += buf[i] * buf[MC_SYNTH_BUF - 1 - i];
    if (p[1] > u->o->fail_above) {
        snprintf(msg, msglen, "b = %.3f > %g, \"injected\" failure", p[1], u->o->fail_above);
        return TM_ESOLVER;
    }
    m[0] = p[0] + 0.1 * noise;
    m[1] = p[0] * p[1] + 1e-3 * acc;
    m[2] = p[2] * p[3];
    return TM_OK;
}

static const char *const mc_synth_pnames[] = {"a", "b", "c", "d"};
static const char *const mc_synth_mnames[] = {"m1", "m2", "m3"};
static const char *const mc_synth_criteria[] = {"m1 <= 1.2", "m3>0.2"};

/* Build the synthetic study of o and run it. */
static tm_status mc_synth_run(const mc_synth_opts *o, tm_study_result *res, tm_error *err)
{
    static const char *const texts[] = {"normal(1, 0.2)", "uniform(0, 2)",
                                        "truncnormal(0.5, 0.3, 0, 1)", "lognormal(0, 0.25)"};
    tm_dist d[4];
    for (int j = 0; j < 4; j++) {
        tm_status s = tm_dist_parse(texts[j], &d[j], err);
        if (s != TM_OK)
            return s;
    }
    mc_synth_user u = {o};
    tm_study_config cfg;
    tm_study_config_init(&cfg);
    cfg.seed = o->seed;
    cfg.trials = o->trials;
    cfg.threads = o->threads;
    cfg.n_params = 4;
    cfg.param_names = mc_synth_pnames;
    cfg.param_dists = d;
    cfg.n_metrics = 3;
    cfg.metric_names = mc_synth_mnames;
    cfg.primary = "m2";
    cfg.n_criteria = 2;
    cfg.criteria = mc_synth_criteria;
    cfg.out_dir = o->out;
    cfg.resume = o->resume;
    cfg.force = o->force;
    cfg.extra_files = o->extra_files;
    cfg.target_ci = o->target_ci;
    cfg.batch = o->batch;
    cfg.quiet = o->quiet;
    cfg.progress = o->progress;
    cfg.fingerprint = o->fingerprint;
    cfg.trial = synth_trial;
    cfg.worker_create = synth_worker_create;
    cfg.worker_free = synth_worker_free;
    cfg.user = &u;
    tm_study *st = NULL;
    tm_status s = tm_study_create(&cfg, &st, err);
    if (s != TM_OK)
        return s;
    s = tm_study_run(st, res, err);
    tm_study_free(st);
    return s;
}

#ifndef MC_DRIVER_NO_MAIN
static int usage(const char *bad)
{
    fprintf(stderr, "mc_driver: bad argument '%s'\n", bad ? bad : "");
    return 2;
}

int main(int argc, char **argv)
{
    tm_error err;
    if (tm_mpi_init(&argc, &argv, &err) != TM_OK) {
        fprintf(stderr, "mc_driver: %s\n", err.message);
        return 2;
    }
    mc_synth_opts o;
    mc_synth_defaults(&o);
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        int takes = 1;
        if (!strcmp(a, "--out") && v)
            o.out = v;
        else if (!strcmp(a, "--trials") && v)
            o.trials = strtoll(v, NULL, 10);
        else if (!strcmp(a, "--threads") && v)
            o.threads = atoi(v);
        else if (!strcmp(a, "--seed") && v)
            o.seed = strtoull(v, NULL, 10);
        else if (!strcmp(a, "--target-ci") && v)
            o.target_ci = strtod(v, NULL);
        else if (!strcmp(a, "--batch") && v)
            o.batch = strtoll(v, NULL, 10);
        else if (!strcmp(a, "--sleep-us") && v)
            o.sleep_us = strtol(v, NULL, 10);
        else if (!strcmp(a, "--work") && v)
            o.work = strtol(v, NULL, 10);
        else if (!strcmp(a, "--fail-above") && v)
            o.fail_above = strtod(v, NULL);
        else if (!strcmp(a, "--fingerprint") && v)
            o.fingerprint = v;
        else {
            takes = 0;
            if (!strcmp(a, "--resume"))
                o.resume = 1;
            else if (!strcmp(a, "--force"))
                o.force = 1;
            else if (!strcmp(a, "--quiet"))
                o.quiet = 1;
            else if (!strcmp(a, "--progress")) {
                o.quiet = 0;
                o.progress = stderr;
            } else if (!strcmp(a, "--fail-worker"))
                o.fail_worker = 1;
            else {
                tm_mpi_finalize();
                return usage(a);
            }
        }
        i += takes;
    }
    tm_study_result res;
    tm_status s = mc_synth_run(&o, &res, &err);
    int rank = tm_mpi_rank();
    tm_mpi_finalize();
    if (s != TM_OK) {
        if (rank == 0)
            fprintf(stderr, "mc_driver: %s\n", err.message);
        return s == TM_EINVAL || s == TM_EFORMAT ? 2 : 1;
    }
    if (rank == 0)
        printf("trials %llu ok %llu failed %llu resumed %llu ranks %d threads %d\n",
               (unsigned long long)res.trials, (unsigned long long)res.ok,
               (unsigned long long)res.failed, (unsigned long long)res.resumed, res.ranks,
               res.threads);
    return res.exit_code;
}
#endif
