/*
 * fuzz_ini.c — the INI configuration reader with --set overrides and the vehicle set-up built
 * from it: what `terramc trial FILE.ini --set S.K=V ...` does before it integrates anything
 * (tm_config_load, tm_config_set, tm_trial_setup_create), plus, when the file has a [study]
 * section, what `terramc run` does before it runs (tm_vstudy_create, which must write
 * nothing) and the study fingerprint (tm_config_canonical).
 *
 * Input (text):
 *     the trial INI
 *     --file            optional: the rest, up to "--set", is written as extra.ini beside
 *     ...               the INI (reach it with [vehicle] file = extra.ini, or tyre_file =
 *     --set             ../extra.ini from a vehicle file); optional: each following line is
 *     road.length=30    one --set assignment (at most 256, as the CLI)
 * The INI is written as trial.ini in a directory that also holds copies of examples/vehicles/
 * and examples/tyres/, so `file = vehicles/tractor.ini` and the Ackermann vehicle's
 * `tyre_file = ../tyres/agri_front.tir` resolve as they do in examples/.
 */
#include "fuzzutil.h"

#include "terramc/study.h"
#include "terramc/vehicle.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define MAX_SETS 256 /* app/cmd_trial.c: at most 256 --set options */

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    fz_copy_dir("examples/vehicles", ".ini", "vehicles");
    fz_copy_dir("examples/tyres", ".tir", "tyres");
    return 0;
}

/* The assignments of the --set part: one per line, the CLI's limit. */
static size_t split_sets(char *text, char **sets)
{
    size_t n = 0;
    for (char *line = text; *line && n < MAX_SETS;) {
        char *nl = strchr(line, '\n');
        if (nl)
            *nl = '\0';
        size_t l = strlen(line);
        if (l > 0 && line[l - 1] == '\r')
            line[l - 1] = '\0';
        sets[n++] = line;
        if (!nl)
            break;
        line = nl + 1;
    }
    return n;
}

static void study(const tm_config *cfg)
{
    int has_study = 0;
    for (size_t i = 0; i < tm_config_count(cfg) && !has_study; i++) {
        const char *sec, *key, *val, *where;
        tm_config_entry(cfg, i, &sec, &key, &val, &where);
        has_study = strcmp(sec, "study") == 0;
    }
    if (!has_study)
        return;
    char out[4096];
    fz_path("study-out", out, sizeof out);
    tm_vstudy_options o;
    tm_vstudy_options_init(&o);
    o.out_dir = out;
    o.quiet = 1;
    o.threads = 1;
    tm_vstudy *vs = NULL;
    tm_error err;
    tm_status s = tm_vstudy_create(cfg, &o, &vs, &err);
    fz_check_error(s, &err, "tm_vstudy_create");
    struct stat sb;
    if (stat(out, &sb) == 0) {
        fprintf(stderr, "tm_vstudy_create wrote '%s' (documented: nothing is written)\n", out);
        abort();
    }
    if (s == TM_OK) {
        for (size_t j = 0; j < tm_vstudy_param_count(vs); j++) {
            char buf[256];
            tm_dist_format(tm_vstudy_param_dist(vs, j), buf, sizeof buf);
            (void)tm_vstudy_param_name(vs, j);
        }
        for (size_t j = 0; j < tm_vstudy_metric_count(vs); j++)
            (void)tm_vstudy_metric_name(vs, j);
    }
    tm_vstudy_free(vs);
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t after_set, after_file;
    size_t set_at = fz_split(data, size, "--set", &after_set);
    size_t file_at = fz_split(data, set_at, "--file", &after_file);
    char ini[4096];
    fz_write("trial.ini", data, file_at, ini, sizeof ini);
    if (file_at < set_at)
        fz_write("extra.ini", data + after_file, set_at - after_file, NULL, 0);
    char *settext = fz_strndup(data + after_set, size - after_set);
    char *sets[MAX_SETS];
    size_t nsets = set_at < size ? split_sets(settext, sets) : 0;

    tm_config *cfg = NULL;
    tm_error err;
    tm_status s = tm_config_load(ini, &cfg, &err);
    fz_check_error(s, &err, "tm_config_load");
    if (s == TM_OK && !cfg)
        fz_die("tm_config_load returned TM_OK without a configuration");
    for (size_t i = 0; s == TM_OK && i < nsets; i++) {
        s = tm_config_set(cfg, sets[i], &err);
        fz_check_error(s, &err, "tm_config_set");
    }
    if (s == TM_OK) {
        /* every entry is found again by its section and key */
        for (size_t i = 0; i < tm_config_count(cfg); i++) {
            const char *sec, *key, *val, *where;
            tm_config_entry(cfg, i, &sec, &key, &val, &where);
            if (!sec || !key || !val || !tm_config_get(cfg, sec, key, NULL)) {
                fprintf(stderr, "entry %zu [%s] %s is not found by tm_config_get\n", i,
                        sec ? sec : "(null)", key ? key : "(null)");
                abort();
            }
        }
        free(tm_config_canonical(cfg));
        tm_trial_setup *setup = NULL;
        tm_status ss = tm_trial_setup_create(cfg, &setup, &err);
        fz_check_error(ss, &err, "tm_trial_setup_create");
        if (ss == TM_OK) {
            (void)tm_trial_setup_seed(setup);
            (void)tm_trial_setup_maneuver(setup);
            (void)tm_trial_setup_vehicle_name(setup);
        }
        tm_trial_setup_free(setup);
        study(cfg);
    }
    tm_config_free(cfg);
    free(settext);
    fz_remove("trial.ini");
    fz_remove("extra.ini");
    fz_remove("study-out");
    return 0;
}
