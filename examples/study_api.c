/*
 * study_api.c — a Monte Carlo study through the library (include/terramc/study.h): load a
 * study INI, run 200 trials on every core, print the mean and 95 % CI of one metric. Ctrl-C
 * cancels cleanly (the directory can be resumed). Built by `make` as build/examples/study_api.
 *
 *     build/examples/study_api [FILE.ini [METRIC [DIR]]]
 *     (defaults: examples/study_straight_B.ini, deviation_front_pct, a new /tmp directory)
 */
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <unistd.h>

#include "terramc/study.h"

static tm_vstudy *running; /* for the signal handler: tm_vstudy_cancel is async-signal-safe */

static void on_sigint(int sig)
{
    (void)sig;
    tm_vstudy_cancel(running);
}

static void on_progress(void *user, const tm_study_progress *p)
{
    (void)user;
    if (isatty(2)) /* progress on a terminal only */
        fprintf(stderr, "\r%llu/%llu trials, %llu failed, %.1f s", (unsigned long long)p->done,
            (unsigned long long)p->total, (unsigned long long)p->failed, p->elapsed_s);
}

int main(int argc, char **argv)
{
    const char *ini = argc > 1 ? argv[1] : "examples/study_straight_B.ini";
    const char *metric = argc > 2 ? argv[2] : "deviation_front_pct";
    char tmp[] = "/tmp/study_api-XXXXXX";
    const char *dir = argc > 3 ? argv[3] : mkdtemp(tmp);
    tm_error err;
    tm_config *cfg = NULL;
    tm_vstudy *vs = NULL;
    if (!dir || tm_mpi_init(&argc, &argv, &err) != TM_OK || tm_config_load(ini, &cfg, &err) != TM_OK) {
        fprintf(stderr, "study_api: %s\n", dir ? err.message : "cannot create a directory in /tmp");
        return 2;
    }
    tm_vstudy_options opts;
    tm_vstudy_options_init(&opts);
    opts.trials = 200;
    opts.threads = 0; /* every core */
    opts.out_dir = dir;
    tm_status st = tm_vstudy_create(cfg, &opts, &vs, &err);
    tm_config_free(cfg);
    if (st != TM_OK || tm_vstudy_metric_index(vs, metric) == SIZE_MAX) {
        fprintf(stderr, "study_api: %s\n", st != TM_OK ? err.message : "no such metric in this study");
        tm_vstudy_free(vs);
        return 2;
    }
    running = vs;
    signal(SIGINT, on_sigint);
    tm_study_result res;
    st = tm_vstudy_run(vs, on_progress, NULL, &res, &err);
    if (isatty(2))
        fputc('\n', stderr);
    const tm_sample_stats *s = tm_vstudy_metric_stats_by_name(vs, metric);
    if (st == TM_OK && s) {
        const tm_metric_def *def = tm_vstudy_metric_def(vs, tm_vstudy_metric_index(vs, metric));
        printf("%s: mean %.6g %s, 95 %% CI [%.6g, %.6g] over %llu of %llu trials (%s)\n", metric,
               s->mean, def->unit, s->ci95_lo, s->ci95_hi, (unsigned long long)s->n,
               (unsigned long long)res.trials, dir);
    } else if (st != TM_OK) {
        fprintf(stderr, "study_api: %s\n", err.message);
    }
    tm_vstudy_free(vs);
    tm_mpi_finalize();
    return st == TM_OK ? res.exit_code : 1;
}
