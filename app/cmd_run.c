/*
 * cmd_run.c — `terramc run FILE.ini`: a Monte Carlo study of seeded trials.
 *
 * The INI is a trial file (docs/vehicles.md) plus a [study] section; any numeric value of
 * [vehicle], [maneuver] (initial_heading_deg, lateral_offset, speed), [ground] or [road] gd0
 * may be a distribution — normal(mean, sd), uniform(lo, hi), truncnormal(mean, sd, lo, hi),
 * lognormal(mu, sigma). The set-up is validated with each distribution's mean; every trial
 * then draws its values from Philox keyed by (seed, trial, stream) and applies them to its
 * worker (tm_trial_work_set). The engine (montecarlo/) schedules the trials over threads and
 * MPI ranks and writes trials.csv, failures.csv and summary.json; afterwards rank 0 re-runs
 * the first `trajectories` trials with their draws to write trajectory_<trial>.csv.
 */
#include "cli.h"

#include "terramc/output.h"

#include "terramc/montecarlo.h"
#include "terramc/vehicle.h"

#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>

const char *const cli_help_run =
    "usage: terramc run FILE.ini [--trials N] [--threads T] [--seed S] [--set section.key=value]...\n"
    "                   [--out DIR] [--resume] [--target-ci REL] [--quiet] [--no-figures]\n"
    "                   [--fig-size WxH]\n"
    "\n"
    "Run a Monte Carlo study of seeded trials (docs/montecarlo.md). Under `mpirun -np K` the\n"
    "trials are spread over K ranks; results do not depend on threads or ranks.\n"
    "\n"
    "  FILE.ini        a trial file plus [study]: trials, threads, seed, criterion (repeatable,\n"
    "                  e.g. criterion = deviation_front_pct <= 6), primary, target_ci,\n"
    "                  trajectories (how many first trials keep their trajectory, default 3),\n"
    "                  maneuvers (e.g. turn_front, turn_articulated: each trial runs both;\n"
    "                  metrics are then named turn_front.radius_mean_m, ...)\n"
    "                  Numeric values may be normal(m, sd), uniform(lo, hi),\n"
    "                  truncnormal(m, sd, lo, hi) or lognormal(mu, sigma).\n"
    "  --trials N      number of trials (with --target-ci: the limit)\n"
    "  --threads T     worker threads per rank (0 = every core; default)\n"
    "  --seed S        study seed\n"
    "  --set S.K=V     override one INI value (repeatable)\n"
    "  --out DIR       output directory (default study-out)\n"
    "  --resume        finish an interrupted study in DIR (same INI and seed)\n"
    "  --target-ci REL add trials until the relative 95 % CI half-width of the primary\n"
    "                  metric is below REL\n"
    "  --quiet         no progress on stderr\n"
    "  --no-figures    do not draw DIR/trajectories.png, DIR/<metric>_hist.png and trial 0's\n"
    "                  road (DIR/heightmap.png, DIR/psd.png)\n"
    "  --fig-size WxH  figure size in pixels (default 1600x1000)\n"
    "\n"
    "Writes DIR/trials.csv, DIR/failures.csv, DIR/summary.json, then the figures\n"
    "(docs/figures.md; redraw them with `terramc plot DIR`). Exit status: 0 all trials ok,\n"
    "3 some failed, 2 bad input (nothing written), 1 other failure (also: a figure could\n"
    "not be written; the numeric results are kept).\n";

enum { OPT_TRIALS = 256, OPT_THREADS, OPT_SEED, OPT_SET, OPT_OUT, OPT_RESUME, OPT_TARGET,
       OPT_QUIET, OPT_HELP, OPT_NOFIG, OPT_FIGSIZE };

static const struct option run_options[] = {
    {"trials", required_argument, NULL, OPT_TRIALS},
    {"threads", required_argument, NULL, OPT_THREADS},
    {"seed", required_argument, NULL, OPT_SEED},
    {"set", required_argument, NULL, OPT_SET},
    {"out", required_argument, NULL, OPT_OUT},
    {"resume", no_argument, NULL, OPT_RESUME},
    {"target-ci", required_argument, NULL, OPT_TARGET},
    {"quiet", no_argument, NULL, OPT_QUIET},
    {"help", no_argument, NULL, OPT_HELP},
    {"no-figures", no_argument, NULL, OPT_NOFIG},
    {"fig-size", required_argument, NULL, OPT_FIGSIZE},
    {NULL, 0, NULL, 0}
};

static const char *CMD = "run";

/* Under MPI every rank reaches the same error: only rank 0 says it. */
#define cli_error(...) do { if (tm_mpi_rank() == 0) cli_error(__VA_ARGS__); } while (0)

/* Metrics reported per manoeuvre (a study's metric must be defined for every trial). */
#define MAX_MANEUVERS 4

typedef struct run_ctx {
    const tm_trial_setup *setups[MAX_MANEUVERS]; /* one per manoeuvre of the study */
    size_t n_setups;
    size_t n_metrics_each[MAX_MANEUVERS];
    size_t n_params;
    char psec[TM_MC_MAX_PARAMS][32];
    char pkey[TM_MC_MAX_PARAMS][64];
    uint64_t trajectories;  /* trials < this keep their trajectory */
    const char *out;
    int figures, fig_w, fig_h; /* draw trial 0's road (heightmap.png, psd.png) */
} run_ctx;

/* A worker: one trial workspace per manoeuvre. */
typedef struct run_worker {
    tm_trial_work *w[MAX_MANEUVERS];
} run_worker;

static void worker_free(void *user, void *worker)
{
    (void)user;
    run_worker *rw = worker;
    if (!rw)
        return;
    for (size_t i = 0; i < MAX_MANEUVERS; i++)
        tm_trial_work_free(rw->w[i]);
    free(rw);
}

static tm_status worker_create(void *user, void **worker, tm_error *err)
{
    run_ctx *c = user;
    run_worker *rw = calloc(1, sizeof *rw);
    if (!rw)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    for (size_t i = 0; i < c->n_setups; i++) {
        tm_status st = tm_trial_work_create(c->setups[i], &rw->w[i], err);
        if (st != TM_OK) {
            worker_free(user, rw);
            return st;
        }
    }
    *worker = rw;
    return TM_OK;
}

/* Run trial `trial` of every manoeuvre with the drawn params; with rec != NULL also write
 * its trajectories (rank 0, after the study). */
static tm_status run_one(run_ctx *c, run_worker *rw, uint64_t seed, uint64_t trial,
                         const double *params, double *metrics, char *msg, size_t msg_len,
                         int record)
{
    size_t off = 0;
    for (size_t m = 0; m < c->n_setups; m++) {
        tm_trial_work *w = rw->w[m];
        tm_error e;
        tm_trial_work_reset(w);
        for (size_t i = 0; i < c->n_params; i++)
            if (tm_trial_work_set(w, c->psec[i], c->pkey[i], params[i], &e) != TM_OK) {
                snprintf(msg, msg_len, "%s", e.message);
                return e.status;
            }
        tm_trial_result r;
        double *rec = NULL;
        size_t nrec = 0;
        tm_trial_run(c->setups[m], w, seed, trial, &r, record ? &rec : NULL, record ? &nrec : NULL);
        if (record && r.status == TM_OK) {
            char path[4096];
            if (c->n_setups > 1)
                snprintf(path, sizeof path, "%s/trajectory_%s_%llu.csv", c->out,
                         tm_trial_setup_maneuver(c->setups[m])->name, (unsigned long long)trial);
            else
                snprintf(path, sizeof path, "%s/trajectory_%llu.csv", c->out, (unsigned long long)trial);
            if (tm_trial_write_trajectory(c->setups[m], path, rec, nrec, &e) != TM_OK) {
                snprintf(r.message, sizeof r.message, "%.500s", e.message);
                r.status = TM_EIO;
            }
        }
        free(rec);
        if (r.status != TM_OK) {
            snprintf(msg, msg_len, "%s%s%s", c->n_setups > 1 ? tm_trial_setup_maneuver(c->setups[m])->name : "",
                     c->n_setups > 1 ? ": " : "", r.message);
            return r.status;
        }
        if (metrics)
            for (size_t j = 0; j < c->n_metrics_each[m]; j++)
                metrics[off + j] = tm_trial_metric_value(c->setups[m], &r, j);
        off += c->n_metrics_each[m];
    }
    return TM_OK;
}

static tm_status run_trial(void *user, void *worker, uint64_t seed, uint64_t trial,
                           const double *params, double *metrics, char *msg, size_t msg_len)
{
    return run_one(user, worker, seed, trial, params, metrics, msg, msg_len, 0);
}

/* The trajectories of the first trials, re-run on rank 0 after the study with the same draws
 * (Philox keyed by (seed, trial, TM_STREAM_PARAM(j)), as the engine draws them), so which
 * files exist does not depend on threads, ranks or scheduling. */
static void write_trajectories(run_ctx *c, uint64_t seed, uint64_t ntrials, const tm_dist *dists)
{
    if (tm_mpi_rank() != 0 || c->trajectories == 0)
        return;
    run_worker *rw = NULL;
    tm_error e;
    if (worker_create(c, (void **)&rw, &e) != TM_OK)
        return;
    for (uint64_t i = 0; i < c->trajectories && i < ntrials; i++) {
        double p[TM_MC_MAX_PARAMS];
        for (size_t j = 0; j < c->n_params; j++) {
            tm_rng rng;
            tm_rng_init(&rng, seed, i, TM_STREAM_PARAM(j));
            p[j] = tm_dist_draw(&dists[j], &rng);
        }
        char msg[512];
        tm_status st = run_one(c, rw, seed, i, p, NULL, msg, sizeof msg, 1); /* a failed trial has no trajectory */
        if (i == 0 && st == TM_OK && c->figures) {
            int n = 0;
            if (tm_figures_road(c->out, tm_trial_work_road(rw->w[0]), tm_trial_setup_road(c->setups[0]),
                              c->fig_w, c->fig_h, &n, &e) != TM_OK)
                cli_error(CMD, "figure: %s (the numeric results are written)", e.message);
        }
    }
    worker_free(c, rw);
}

/* A number of [study]: 0 when absent, 1 when valid (in *out), -1 after printing why not.
 * whole: integers only; open: (lo, hi) instead of [lo, hi]. */
static int study_num(const tm_config *cfg, const char *key, int whole, double lo, double hi,
                     int open, const char *range, double *out)
{
    const char *where = NULL;
    const char *sv = tm_config_get(cfg, "study", key, &where);
    if (!sv)
        return 0;
    char *end;
    double v = strtod(sv, &end);
    int ok = !*end && (open ? (v > lo && v < hi) : (v >= lo && v <= hi)) && (!whole || v == floor(v));
    if (!ok) {
        cli_error(CMD, "%s: [study] %s = '%s' is not valid: %s", where, key, sv, range);
        return -1;
    }
    *out = v;
    return 1;
}

int cmd_run(int argc, char **argv)
{
    tm_study_config sc;
    tm_study_config_init(&sc);
    const char *out = "study-out";
    const char *sets[256];
    size_t nsets = 0;
    int have_trials = 0, have_threads = 0, have_seed = 0, have_target = 0, resume = 0, quiet = 0;
    int figures = 1, fig_w = TM_FIG_WIDTH, fig_h = TM_FIG_HEIGHT;
    size_t trials = 0, threads = 0;
    uint64_t seed = 0;
    double target = 0.0;
    opterr = 0;
    optind = 1;
    int c;
    while ((c = getopt_long(argc, argv, ":", run_options, NULL)) != -1) {
        switch (c) {
        case OPT_TRIALS:
            if (cli_size(CMD, "--trials", optarg, &trials))
                return TM_EXIT_USAGE;
            if (trials < 1) {
                cli_error(CMD, "--trials %s is not valid: give at least 1 trial", optarg);
                return TM_EXIT_USAGE;
            }
            have_trials = 1;
            break;
        case OPT_THREADS:
            if (optarg[0] == '-') {
                cli_error(CMD, "--threads %s is not valid: give 0 (every core) or more", optarg);
                return TM_EXIT_USAGE;
            }
            if (cli_size(CMD, "--threads", optarg, &threads))
                return TM_EXIT_USAGE;
            if (threads > 4096) {
                cli_error(CMD, "--threads %s is not valid: at most 4096", optarg);
                return TM_EXIT_USAGE;
            }
            have_threads = 1;
            break;
        case OPT_SEED:
            if (cli_u64(CMD, "--seed", optarg, &seed))
                return TM_EXIT_USAGE;
            have_seed = 1;
            break;
        case OPT_SET:
            if (nsets == sizeof sets / sizeof *sets) {
                cli_error(CMD, "too many --set options (at most %zu)", sizeof sets / sizeof *sets);
                return TM_EXIT_USAGE;
            }
            sets[nsets++] = optarg;
            break;
        case OPT_OUT:
            out = optarg;
            break;
        case OPT_RESUME:
            resume = 1;
            break;
        case OPT_TARGET:
            if (cli_double(CMD, "--target-ci", optarg, &target))
                return TM_EXIT_USAGE;
            if (!(target > 0.0) || target >= 1.0) {
                cli_error(CMD, "--target-ci %s is not valid: give a relative half-width in (0, 1), e.g. 0.05", optarg);
                return TM_EXIT_USAGE;
            }
            have_target = 1;
            break;
        case OPT_QUIET:
            quiet = 1;
            break;
        case OPT_NOFIG:
            figures = 0;
            break;
        case OPT_FIGSIZE:
            if (cli_fig_size(CMD, optarg, &fig_w, &fig_h))
                return TM_EXIT_USAGE;
            break;
        case OPT_HELP:
            fputs(cli_help_run, stdout);
            return TM_EXIT_OK;
        default:
            return cli_unknown_option(CMD, argv[optind - 1]);
        }
    }
    if (optind + 1 != argc) {
        cli_error(CMD, "give exactly one INI file; see 'terramc help run'");
        return TM_EXIT_USAGE;
    }
    tm_error err;
    tm_config *cfg = cli_load_config(CMD, argv[optind], sets, nsets);
    if (!cfg)
        return TM_EXIT_USAGE;
    int rc = TM_EXIT_USAGE;
    tm_trial_setup *setup = NULL;
    tm_study *study = NULL;
    char *canon = NULL;
    const char **crit = NULL;
    char (*pnames)[100] = NULL;
    const char **pname_ptr = NULL;
    tm_dist *dists = NULL;
    run_ctx ctx;
    memset(&ctx, 0, sizeof ctx);
    canon = tm_config_canonical(cfg); /* the fingerprint: the INI with its overrides */

    /* [study] */
    double v;
    const char *where;
    ctx.trajectories = 3;
    int r;
    if (!have_trials) {
        if ((r = study_num(cfg, "trials", 1, 1, 1e9, 0, "give a whole number in [1, 1e9]", &v)) < 0)
            goto done;
        if (r) {
            trials = (size_t)v;
            have_trials = 1;
        }
    }
    if (!have_threads) {
        if ((r = study_num(cfg, "threads", 1, 0, 4096, 0, "give 0 (every core) .. 4096", &v)) < 0)
            goto done;
        if (r)
            threads = (size_t)v;
    }
    if (!have_seed) {
        if ((r = study_num(cfg, "seed", 1, 0, 9007199254740992.0, 0, "give a whole number >= 0", &v)) < 0)
            goto done;
        if (r) {
            seed = (uint64_t)v;
            have_seed = 1;
        }
    }
    if (!have_target) {
        if ((r = study_num(cfg, "target_ci", 0, 0, 1, 1, "give a relative half-width in (0, 1)", &v)) < 0)
            goto done;
        if (r)
            target = v;
    }
    if ((r = study_num(cfg, "trajectories", 1, 0, 1000, 0, "give 0 .. 1000", &v)) < 0)
        goto done;
    if (r)
        ctx.trajectories = (uint64_t)v;
    const char *primary = tm_config_get(cfg, "study", "primary", NULL);
    size_t ncrit = 0, n = tm_config_count(cfg);
    crit = calloc(n + 1, sizeof *crit);
    pnames = calloc(TM_MC_MAX_PARAMS, sizeof *pnames);
    pname_ptr = calloc(TM_MC_MAX_PARAMS, sizeof *pname_ptr);
    dists = calloc(TM_MC_MAX_PARAMS, sizeof *dists);
    if (!crit || !pnames || !pname_ptr || !dists) {
        cli_error(CMD, "out of memory");
        rc = TM_EXIT_FAIL;
        goto done;
    }
    for (size_t i = 0; i < n; i++) {
        const char *sec, *key, *val, *wh;
        tm_config_entry(cfg, i, &sec, &key, &val, &wh);
        if (strcmp(sec, "study") != 0)
            continue;
        if (!strcmp(key, "criterion"))
            crit[ncrit++] = val;
        else if (strcmp(key, "trials") && strcmp(key, "threads") && strcmp(key, "seed") &&
                 strcmp(key, "target_ci") && strcmp(key, "trajectories") && strcmp(key, "primary") &&
                 strcmp(key, "maneuvers")) {
            cli_error(CMD, "%s: unknown key '%s' in [study]: known keys are trials, threads, seed, "
                           "criterion, primary, target_ci, trajectories, maneuvers", wh, key);
            goto done;
        }
    }

    /* distributions: record them and validate the set-up with their means */
    size_t entries = tm_config_count(cfg);
    for (size_t i = 0; i < entries; i++) {
        const char *sec, *key, *val, *wh;
        tm_config_entry(cfg, i, &sec, &key, &val, &wh);
        if (!strcmp(sec, "study") || !strchr(val, '('))
            continue;
        /* only the effective (last) entry of a key counts */
        const char *eff = tm_config_get(cfg, sec, key, NULL);
        if (eff != val)
            continue;
        tm_dist d;
        tm_error de;
        if (tm_dist_parse(val, &d, &de) != TM_OK) {
            cli_error(CMD, "%s: [%s] %s = '%s': %s", wh, sec, key, val, de.message);
            goto done;
        }
        if (!tm_dist_is_random(&d))
            continue;
        if (ctx.n_params == TM_MC_MAX_PARAMS) {
            cli_error(CMD, "%s: too many random values (at most %d)", wh, TM_MC_MAX_PARAMS);
            goto done;
        }
        size_t k = ctx.n_params++;
        snprintf(ctx.psec[k], sizeof ctx.psec[k], "%s", sec);
        snprintf(ctx.pkey[k], sizeof ctx.pkey[k], "%s", key);
        snprintf(pnames[k], sizeof pnames[k], "%s.%s", sec, key);
        pname_ptr[k] = pnames[k];
        dists[k] = d;
        char mean[64], whb[4200];
        snprintf(mean, sizeof mean, "%.17g", tm_dist_mean(&d));
        snprintf(whb, sizeof whb, "%s", wh);
        if (tm_config_set_value(cfg, sec, key, mean, whb) != TM_OK) {
            cli_error(CMD, "out of memory");
            rc = TM_EXIT_FAIL;
            goto done;
        }
    }
    /* [study] maneuvers = a, b: every trial runs each manoeuvre on the same road seed */
    const char *mlist = tm_config_get(cfg, "study", "maneuvers", &where);
    char mbuf[256];
    const char *mnamesv[MAX_MANEUVERS];
    size_t nman = 0;
    if (mlist) {
        snprintf(mbuf, sizeof mbuf, "%s", mlist);
        for (char *tok = strtok(mbuf, ", "); tok; tok = strtok(NULL, ", ")) {
            int known = tm_maneuver_find(tok) != NULL;
            if (nman == MAX_MANEUVERS || !known) {
                char list[256] = "";
                for (size_t t = 0; tm_maneuver_at(t); t++)
                    snprintf(list + strlen(list), sizeof list - strlen(list), "%s%s", t ? ", " : "",
                             tm_maneuver_at(t)->name);
                cli_error(CMD, "%s: [study] maneuvers = '%s' is not valid: list up to %d of %s (those the vehicle model does)",
                          where, mlist, MAX_MANEUVERS, list);
                goto done;
            }
            mnamesv[nman++] = tok;
        }
    }
    if (nman == 0) {
        if (tm_trial_setup_create(cfg, &setup, &err) != TM_OK) {
            cli_error(CMD, "%s", err.message);
            rc = err.status == TM_ENOMEM ? TM_EXIT_FAIL : TM_EXIT_USAGE;
            goto done;
        }
        ctx.setups[ctx.n_setups++] = setup;
    } else {
        for (size_t i = 0; i < nman; i++) {
            if (tm_config_set_value(cfg, "maneuver", "type", mnamesv[i], where) != TM_OK) {
                cli_error(CMD, "out of memory");
                rc = TM_EXIT_FAIL;
                goto done;
            }
            tm_trial_setup *si = NULL;
            if (tm_trial_setup_create(cfg, &si, &err) != TM_OK) {
                cli_error(CMD, "%s (manoeuvre %s)", err.message, mnamesv[i]);
                rc = err.status == TM_ENOMEM ? TM_EXIT_FAIL : TM_EXIT_USAGE;
                goto done;
            }
            ctx.setups[ctx.n_setups++] = si;
        }
        setup = (tm_trial_setup *)ctx.setups[0];
    }
    /* each random key must be one a trial can vary */
    for (size_t m = 0; m < ctx.n_setups; m++) {
        tm_trial_work *probe = NULL;
        if (ctx.n_params && tm_trial_work_create(ctx.setups[m], &probe, &err) != TM_OK) {
            cli_error(CMD, "%s", err.message);
            rc = TM_EXIT_FAIL;
            goto done;
        }
        for (size_t k = 0; k < ctx.n_params; k++)
            if (tm_trial_work_set(probe, ctx.psec[k], ctx.pkey[k], tm_dist_mean(&dists[k]), &err) != TM_OK) {
                const char *wh = NULL;
                tm_config_get(cfg, ctx.psec[k], ctx.pkey[k], &wh);
                cli_error(CMD, "%s: %s", wh ? wh : "", err.message);
                tm_trial_work_free(probe);
                goto done;
            }
        tm_trial_work_free(probe);
    }
    const char *mnames[MAX_MANEUVERS * TM_METRIC_MAX];
    char mstore[MAX_MANEUVERS * TM_METRIC_MAX][80];
    size_t nmet = 0;
    for (size_t m = 0; m < ctx.n_setups; m++) {
        const tm_maneuver_ops *man = tm_trial_setup_maneuver(ctx.setups[m]);
        size_t nids = tm_trial_setup_metric_count(ctx.setups[m]);
        while (ctx.n_metrics_each[m] < nids) {
            const char *base = tm_trial_setup_metric(ctx.setups[m], ctx.n_metrics_each[m])->name;
            if (ctx.n_setups > 1)
                snprintf(mstore[nmet], sizeof mstore[nmet], "%s.%s", man->name, base);
            else
                snprintf(mstore[nmet], sizeof mstore[nmet], "%s", base);
            mnames[nmet] = mstore[nmet];
            nmet++;
            ctx.n_metrics_each[m]++;
        }
    }
    ctx.out = out;

    sc.seed = have_seed ? seed : tm_trial_setup_seed(setup);
    sc.trials = have_trials ? (int64_t)trials : 1000;
    sc.threads = (int)threads;
    sc.n_params = ctx.n_params;
    sc.param_names = pname_ptr;
    sc.param_dists = dists;
    sc.n_metrics = nmet;
    sc.metric_names = mnames;
    sc.primary = primary;
    sc.n_criteria = ncrit;
    sc.criteria = crit;
    sc.out_dir = out;
    sc.resume = resume;
    sc.target_ci = target;
    sc.quiet = quiet;
    sc.progress = quiet ? NULL : stderr;
    sc.fingerprint = canon;
    sc.trial = run_trial;
    sc.worker_create = worker_create;
    sc.worker_free = worker_free;
    sc.user = &ctx;
    if (tm_study_create(&sc, &study, &err) != TM_OK) {
        cli_error(CMD, "%s", err.message);
        goto done;
    }
    tm_study_result res;
    tm_status st = tm_study_run(study, &res, &err);
    if (st != TM_OK) {
        cli_error(CMD, "%s", err.message);
        rc = (st == TM_EINVAL || st == TM_EIO) ? TM_EXIT_USAGE : TM_EXIT_FAIL;
        goto done;
    }
    if (!quiet && tm_mpi_rank() == 0)
        fprintf(stderr, "terramc run: %llu trials (%llu ok, %llu failed) in %.1f s on %d thread(s) x %d rank(s); wrote %s/summary.json\n",
                (unsigned long long)res.trials, (unsigned long long)res.ok, (unsigned long long)res.failed,
                res.wall_s, res.threads, res.ranks, out);
    ctx.figures = figures;
    ctx.fig_w = fig_w;
    ctx.fig_h = fig_h;
    write_trajectories(&ctx, sc.seed, res.trials, dists);
    rc = res.exit_code;
    /* figures last (rank 0): a figure failure keeps the numeric results */
    if (figures && tm_mpi_rank() == 0) {
        int nfig = 0;
        if (tm_figures_study(out, fig_w, fig_h, &nfig, &err) != TM_OK) {
            cli_error(CMD, "figure: %s (the numeric results are written)", err.message);
            if (rc == TM_EXIT_OK)
                rc = TM_EXIT_FAIL;
        } else if (!quiet) {
            fprintf(stderr, "terramc run: wrote %d figure(s) into %s\n", nfig, out);
        }
    }
done:
    tm_study_free(study);
    if (ctx.n_setups == 0)
        tm_trial_setup_free(setup);
    for (size_t m = 0; m < ctx.n_setups; m++)
        tm_trial_setup_free((tm_trial_setup *)ctx.setups[m]);
    tm_config_free(cfg);
    free(canon);
    free(crit);
    free(pnames);
    free(pname_ptr);
    free(dists);
    return rc;
}
