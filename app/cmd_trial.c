/*
 * cmd_trial.c — `terramc trial FILE.ini`: one seeded trial of a vehicle manoeuvre.
 *
 * Writes DIR/trajectory.csv (50 Hz samples, columns of tm_trial_setup_column) and DIR/metrics.json
 * = {"maneuver", "vehicle", "status": "ok"|"failed", "message", "seed", "metrics": {...},
 *    "radius_m": [...], "lateral_drift_m": [...], "solver": {...}}.
 * Bad input (unknown section or key, out-of-range values, a road too short): one message
 * naming file, line, key and valid range; exit 2; nothing written.
 */
#include "cli.h"

#include "terramc/output.h"

#include "terramc/vehicle.h"

#include <cjson/cJSON.h>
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

static void add_num(cJSON *o, const char *k, double v)
{
    if (isfinite(v))
        cJSON_AddNumberToObject(o, k, v);
    else
        cJSON_AddNullToObject(o, k);
}

cJSON *trial_metrics_json(const tm_trial_setup *setup, uint64_t seed, const tm_trial_result *r)
{
    const tm_maneuver *m = tm_trial_setup_maneuver(setup);
    cJSON *j = cJSON_CreateObject();
    cJSON_AddStringToObject(j, "maneuver", tm_maneuver_name(m->type));
    cJSON_AddStringToObject(j, "vehicle", tm_trial_setup_vehicle_name(setup));
    cJSON_AddStringToObject(j, "status", r->status == TM_OK ? "ok" : "failed");
    cJSON_AddStringToObject(j, "message", r->message);
    cJSON_AddNumberToObject(j, "seed", (double)seed);
    cJSON *mo = cJSON_AddObjectToObject(j, "metrics");
    for (int i = 0; i < TM_M_COUNT; i++)
        if (isfinite(r->metric[i]))
            cJSON_AddNumberToObject(mo, tm_metric_name(i), r->metric[i]);
    if (tm_maneuver_is_turn(m->type)) {
        cJSON *ra = cJSON_AddArrayToObject(mo, "radius_m");
        for (size_t i = 0; i < r->n_radius; i++)
            cJSON_AddItemToArray(ra, cJSON_CreateNumber(r->radius[i]));
        cJSON *da = cJSON_AddArrayToObject(mo, "lateral_drift_m");
        for (size_t i = 0; i < r->n_drift; i++)
            cJSON_AddItemToArray(da, cJSON_CreateNumber(r->drift[i]));
    }
    cJSON *so = cJSON_AddObjectToObject(j, "solver");
    cJSON_AddNumberToObject(so, "steps", (double)r->steps);
    cJSON_AddNumberToObject(so, "rhs_evals", (double)r->rhs_evals);
    cJSON_AddNumberToObject(so, "failures", (double)r->failures);
    add_num(so, "cpu_s", r->cpu_s);
    return j;
}

int trial_write_trajectory(const tm_trial_setup *setup, const char *path, const double *rec,
                           size_t nrec, tm_error *err)
{
    tm_atomic_file f;
    if (tm_atomic_open(&f, path, err) != TM_OK)
        return -1;
    size_t nc = tm_trial_setup_ncolumns(setup);
    for (size_t c = 0; c < nc; c++)
        fprintf(f.fp, "%s%s", c ? "," : "", tm_trial_setup_column(setup, c));
    fputc('\n', f.fp);
    for (size_t i = 0; i < nrec; i++) {
        for (size_t c = 0; c < nc; c++)
            fprintf(f.fp, "%s%.10g", c ? "," : "", rec[i * nc + c]);
        fputc('\n', f.fp);
    }
    return tm_atomic_commit(&f, err) == TM_OK ? 0 : -1;
}

int write_json_file(const char *path, cJSON *j, tm_error *err)
{
    char *s = cJSON_Print(j);
    if (!s) {
        tm_error_set(err, TM_ENOMEM, "out of memory");
        return -1;
    }
    tm_atomic_file f;
    if (tm_atomic_open(&f, path, err) != TM_OK) {
        cJSON_free(s);
        return -1;
    }
    fputs(s, f.fp);
    fputc('\n', f.fp);
    cJSON_free(s);
    return tm_atomic_commit(&f, err) == TM_OK ? 0 : -1;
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
    cJSON *j = NULL;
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
    if (trial_write_trajectory(setup, path, rec, nrec, &err) != 0) {
        cli_error(CMD, "%s", err.message);
        goto done;
    }
    j = trial_metrics_json(setup, seed, &res);
    snprintf(path, sizeof path, "%s/metrics.json", out);
    if (write_json_file(path, j, &err) != 0) {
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
                    tm_maneuver_name(tm_trial_setup_maneuver(setup)->type), res.n_samples, res.steps,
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
    cJSON_Delete(j);
    free(rec);
    tm_trial_work_free(work);
    tm_trial_setup_free(setup);
    return rc;
}
