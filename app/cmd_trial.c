/*
 * cmd_trial.c — `terramc trial FILE.ini`: one seeded trial of a vehicle manoeuvre.
 *
 * Writes DIR/trajectory.csv (50 Hz samples, columns of tm_trial_setup_channel) and DIR/metrics.json
 * = {"maneuver", "vehicle", "status": "ok"|"failed", "message", "seed", "metrics": {...},
 *    "radius_m": [...], "lateral_drift_m": [...], "solver": {...}}.
 * Bad input (unknown section or key, out-of-range values, a road too short): one message
 * naming file, line, key and valid range; exit 2; nothing written.
 */
#include "cli.h"

#include "terramc/output.h"

#include "terramc/vehicle.h"

#include <errno.h>
#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

const char *const cli_help_trial =
    "usage: terramc trial FILE.ini [--seed N] [--set section.key=value]... [--out DIR] [--quiet]\n"
    "                    [--no-figures] [--fig-size WxH]\n"
    "\n"
    "Run one seeded trial of a vehicle manoeuvre over a graded road (docs/vehicles.md).\n"
    "\n"
    "  FILE.ini        [road] [ground] [vehicle] [maneuver] [solver] sections\n"
    "                  (examples/tractor_straight_B.ini, crawler_pivot.ini,\n"
    "                  loader_unilateral.ini, ackermann_ramp_steer.ini, ...)\n"
    "  --seed N        road seed (default: [road] seed, else 1)\n"
    "  --set S.K=V     override one INI value (repeatable), e.g. --set maneuver.speed=1.0\n"
    "  --out DIR       output directory (default: trial-out); created if missing\n"
    "  --quiet         no progress on stderr\n"
    "  --no-figures    do not draw the figures (trajectories.png, relative_position.png,\n"
    "                  the model's time series)\n"
    "  --fig-size WxH  figure size in pixels (default 1600x1000)\n"
    "\n"
    "Writes DIR/trajectory.csv and DIR/metrics.json, then the figures (docs/figures.md;\n"
    "redraw them with `terramc plot DIR`). Exit status: 0 ok, 1 the trial failed\n"
    "(metrics.json says why) or a figure could not be written (the numbers are kept),\n"
    "2 bad input (nothing written).\n";

enum { OPT_SEED = 256, OPT_SET, OPT_OUT, OPT_QUIET, OPT_HELP, OPT_NOFIG, OPT_FIGSIZE };

static const struct option trial_options[] = {
    {"seed", required_argument, NULL, OPT_SEED},
    {"set", required_argument, NULL, OPT_SET},
    {"out", required_argument, NULL, OPT_OUT},
    {"quiet", no_argument, NULL, OPT_QUIET},
    {"help", no_argument, NULL, OPT_HELP},
    {"no-figures", no_argument, NULL, OPT_NOFIG},
    {"fig-size", required_argument, NULL, OPT_FIGSIZE},
    {NULL, 0, NULL, 0}
};

static const char *CMD = "trial";

/* Create dir (one level) if missing; -1 with a message when impossible. */
static int ensure_dir(const char *dir)
{
    struct stat st;
    if (stat(dir, &st) == 0)
        return S_ISDIR(st.st_mode) ? 0 : (cli_error(CMD, "--out '%s' exists and is not a directory", dir), -1);
    if (mkdir(dir, 0777) != 0) {
        cli_error(CMD, "cannot create output directory '%s': %s", dir, strerror(errno));
        return -1;
    }
    return 0;
}

int cmd_trial(int argc, char **argv)
{
    const char *out = "trial-out";
    uint64_t seed = 0;
    int have_seed = 0, quiet = 0, figures = 1, fig_w = TM_FIG_WIDTH, fig_h = TM_FIG_HEIGHT;
    const char *sets[256];
    size_t nsets = 0;
    opterr = 0;
    optind = 1;
    int c;
    while ((c = getopt_long(argc, argv, ":", trial_options, NULL)) != -1) {
        switch (c) {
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
            fputs(cli_help_trial, stdout);
            return TM_EXIT_OK;
        default:
            return cli_unknown_option(CMD, argv[optind - 1]);
        }
    }
    if (optind + 1 != argc) {
        cli_error(CMD, "give exactly one INI file; see 'terramc help trial'");
        return TM_EXIT_USAGE;
    }
    tm_error err;
    tm_config *cfg = cli_load_config(CMD, argv[optind], sets, nsets);
    if (!cfg)
        return TM_EXIT_USAGE;
    tm_trial_setup *setup = NULL;
    if (tm_trial_setup_create(cfg, &setup, &err) != TM_OK) {
        cli_error(CMD, "%s", err.message);
        tm_config_free(cfg);
        return err.status == TM_ENOMEM ? TM_EXIT_FAIL : TM_EXIT_USAGE;
    }
    tm_config_free(cfg);
    if (!have_seed)
        seed = tm_trial_setup_seed(setup);
    int rc = TM_EXIT_FAIL;
    tm_trial_work *work = NULL;
    double *rec = NULL;
    size_t nrec = 0;
    if (ensure_dir(out) != 0) {
        rc = TM_EXIT_USAGE;
        goto done;
    }
    if (tm_trial_work_create(setup, &work, &err) != TM_OK) {
        cli_error(CMD, "%s", err.message);
        goto done;
    }
    if (!quiet && isatty(2))
        fprintf(stderr, "terramc trial: running seed %llu ...\r", (unsigned long long)seed);
    tm_trial_result res;
    tm_trial_run(setup, work, seed, 0, &res, &rec, &nrec);
    char path[4096];
    snprintf(path, sizeof path, "%s/trajectory.csv", out);
    if (tm_trial_write_trajectory(setup, path, rec, nrec, &err) != TM_OK) {
        cli_error(CMD, "%s", err.message);
        goto done;
    }
    snprintf(path, sizeof path, "%s/metrics.json", out);
    if (tm_trial_write_metrics(setup, seed, &res, path, &err) != TM_OK) {
        cli_error(CMD, "%s", err.message);
        goto done;
    }
    if (res.status != TM_OK) {
        cli_error(CMD, "trial failed: %s", res.message);
        rc = TM_EXIT_FAIL;
    } else {
        rc = TM_EXIT_OK;
        if (!quiet)
            fprintf(stderr, "terramc trial: %s: %zu samples, %ld steps, %.1f ms CPU; wrote %s/metrics.json and %s/trajectory.csv\n",
                    tm_trial_setup_maneuver(setup)->name, res.n_samples, res.steps,
                    res.cpu_s * 1e3, out, out);
    }
    /* figures last: a figure failure keeps the numbers written above */
    if (figures) {
        int nfig = 0;
        if (tm_figures_road(out, tm_trial_work_road(work), tm_trial_setup_road(setup), fig_w, fig_h, &nfig, &err) != TM_OK ||
            tm_figures_trial(out, fig_w, fig_h, &nfig, &err) != TM_OK) {
            cli_error(CMD, "figure: %s (the numeric results are written)", err.message);
            rc = TM_EXIT_FAIL;
        } else if (!quiet && res.status == TM_OK) {
            fprintf(stderr, "terramc trial: wrote %d figure(s) into %s\n", nfig, out);
        }
    }
done:
    free(rec);
    tm_trial_work_free(work);
    tm_trial_setup_free(setup);
    return rc;
}
