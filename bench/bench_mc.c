/*
 * bench_mc.c — Monte Carlo scaling with the tractor (issue #4): 1000 straight-line trials on
 * class B with 1 and 2 threads and with 2 MPI ranks (mpirun, this build's terramc), the
 * parallel efficiency T1 / (p Tp), and the CPU time a trial spends outside the ODE
 * integration (road generation, initial equilibrium, metrics, engine). Prints numbers only.
 *
 *     build/bench/bench_mc [trials] [path/to/terramc]
 */
#include "terramc/montecarlo.h"
#include "terramc/vehicle.h"

#include <stdatomic.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

typedef struct ctx {
    const tm_trial_setup *setup;
    _Atomic long long ode_ns, total_ns; /* summed over trials */
} ctx;

static long long thread_ns(void)
{
    struct timespec t;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return (long long)t.tv_sec * 1000000000LL + t.tv_nsec;
}

static tm_status wcreate(void *u, void **w, tm_error *e)
{
    return tm_trial_work_create(((ctx *)u)->setup, (tm_trial_work **)w, e);
}

static void wfree(void *u, void *w)
{
    (void)u;
    tm_trial_work_free(w);
}

static tm_status trial(void *u, void *w, uint64_t seed, uint64_t i, const double *p, double *m,
                       char *msg, size_t len)
{
    ctx *c = u;
    long long t0 = thread_ns();
    tm_trial_work_reset(w);
    tm_error e;
    if (tm_trial_work_set(w, "maneuver", "initial_heading_deg", p[0], &e) != TM_OK) {
        snprintf(msg, len, "%s", e.message);
        return e.status;
    }
    tm_trial_result r;
    tm_trial_run(c->setup, w, seed, i, &r, NULL, NULL);
    m[0] = tm_trial_result_get(&r, "deviation_front_pct");
    m[1] = tm_trial_result_get(&r, "offset_rear_m");
    long long t1 = thread_ns();
    atomic_fetch_add(&c->ode_ns, (long long)(r.cpu_s * 1e9));
    atomic_fetch_add(&c->total_ns, t1 - t0);
    if (r.status != TM_OK)
        snprintf(msg, len, "%s", r.message);
    return r.status;
}

static double run(ctx *c, int threads, int trials, const char *dir, double *outside)
{
    tm_study_config sc;
    tm_study_config_init(&sc);
    const char *pn[] = {"maneuver.initial_heading_deg"};
    tm_dist d;
    tm_error e;
    tm_dist_parse("truncnormal(0, 0.5, -2, 2)", &d, &e);
    const char *mn[] = {"deviation_front_pct", "offset_rear_m"};
    sc.seed = 2026;
    sc.trials = trials;
    sc.threads = threads;
    sc.n_params = 1;
    sc.param_names = pn;
    sc.param_dists = &d;
    sc.n_metrics = 2;
    sc.metric_names = mn;
    sc.out_dir = dir;
    sc.quiet = 1;
    sc.trial = trial;
    sc.worker_create = wcreate;
    sc.worker_free = wfree;
    sc.user = c;
    atomic_store(&c->ode_ns, 0);
    atomic_store(&c->total_ns, 0);
    tm_study *s;
    tm_study_result r;
    if (tm_study_create(&sc, &s, &e) != TM_OK || tm_study_run(s, &r, &e) != TM_OK) {
        fprintf(stderr, "bench_mc: %s\n", e.message);
        exit(1);
    }
    tm_study_free(s);
    double tot = (double)atomic_load(&c->total_ns), ode = (double)atomic_load(&c->ode_ns);
    *outside = tot > 0 ? (tot - ode) / tot : 0.0;
    return r.wall_s;
}

/* wall_s from a summary.json written by terramc run */
static double summary_wall(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return -1.0;
    char line[512];
    double w = -1.0;
    while (fgets(line, sizeof line, f))
        if (strstr(line, "\"wall_s\""))
            w = atof(strchr(line, ':') + 1);
    fclose(f);
    return w;
}

int main(int argc, char **argv)
{
    int trials = argc > 1 ? atoi(argv[1]) : 1000;
    const char *tm = argc > 2 ? argv[2] : "build/terramc";
    tm_config *cfg;
    tm_error e;
    if (tm_config_load("examples/tractor_straight_B.ini", &cfg, &e) != TM_OK) {
        fprintf(stderr, "bench_mc: %s\n", e.message);
        return 1;
    }
    ctx c;
    memset(&c, 0, sizeof c);
    tm_trial_setup *setup;
    if (tm_trial_setup_create(cfg, &setup, &e) != TM_OK) {
        fprintf(stderr, "bench_mc: %s\n", e.message);
        return 1;
    }
    tm_config_free(cfg);
    c.setup = setup;
    char d1[] = "/tmp/terramc-bench-XXXXXX";
    if (!mkdtemp(d1))
        return 1;
    char dir[512];
    double out1, out2;
    snprintf(dir, sizeof dir, "%s/t1", d1);
    double t1 = run(&c, 1, trials, dir, &out1);
    snprintf(dir, sizeof dir, "%s/t2", d1);
    double t2 = run(&c, 2, trials, dir, &out2);
    char cmd[2048];
    snprintf(cmd, sizeof cmd,
             "ASAN_OPTIONS=detect_leaks=0 mpirun %s --oversubscribe --bind-to none -np 2 %s run "
             "examples/study_straight_B.ini --trials %d --threads 1 --quiet --out %s/m2 >/dev/null 2>&1",
             getuid() == 0 ? "--allow-run-as-root" : "", tm, trials, d1);
    int rc = system(cmd);
    snprintf(dir, sizeof dir, "%s/m2/summary.json", d1);
    double tm2 = rc == 0 ? summary_wall(dir) : -1.0;
    /* the same study on one rank for the MPI baseline (the CLI path, with its draws) */
    snprintf(cmd, sizeof cmd, "%s run examples/study_straight_B.ini --trials %d --threads 1 --quiet --out %s/m1 >/dev/null 2>&1",
             tm, trials, d1);
    rc = system(cmd);
    snprintf(dir, sizeof dir, "%s/m1/summary.json", d1);
    double tm1 = rc == 0 ? summary_wall(dir) : -1.0;
    printf("Monte Carlo, %d tractor trials (20 m straight, class B), this machine's cores shared\n", trials);
    printf("  threads 1: %7.2f s  (%.1f ms/trial)\n", t1, t1 / trials * 1e3);
    printf("  threads 2: %7.2f s  efficiency T1/(2 T2) = %.1f %%   (target >= 95 %%)\n", t2, 100.0 * t1 / (2.0 * t2));
    if (tm1 > 0 && tm2 > 0)
        printf("  MPI 2 ranks x 1 thread: %7.2f s vs 1 rank %7.2f s: efficiency %.1f %%   (target >= 90 %%)\n",
               tm2, tm1, 100.0 * tm1 / (2.0 * tm2));
    else
        printf("  MPI 2 ranks: mpirun failed (rc %d)\n", rc);
    printf("  CPU outside the ODE per trial: %.2f %% (1 thread), %.2f %% (2 threads)   (target < 1 %%)\n",
           100.0 * out1, 100.0 * out2);
    snprintf(cmd, sizeof cmd, "rm -rf %s", d1);
    if (system(cmd) != 0)
        return 1;
    tm_trial_setup_free(setup);
    return 0;
}
