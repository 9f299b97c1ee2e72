/*
 * fuzz_journal.c — the resume journals of a study directory (montecarlo/checkpoint.c):
 * trials.csv ("trial,seed,status,<params>,<metrics>" rows) and failures.csv
 * ("trial,seed,\"message\"" lines), as `terramc run --resume` reads them.
 *
 * Input: the trials.csv text; optionally a line "--failures" and the failures.csv text
 * (without it the directory has no failures.csv).
 *
 * Two routes, both on a real study (2 parameters, 2 metrics, 8 trials, seed 7, one worker
 * thread, a trial function that fails trial 3 and trial 7):
 *   1. The public one: a directory holding the study.json of that study (written once, by a
 *      complete run, at start-up) and the input's journals is resumed with tm_study_run
 *      (resume = 1). It must finish or refuse with a message; when it finishes, ok + failed
 *      is the trial count and no more trials were resumed than there are.
 *   2. The row parsers themselves, mc_parse_row and mc_parse_failure, on every line of the
 *      input. They are internal (declared in montecarlo/mc_internal.h, not in an installed
 *      header), so this harness includes that header; it passes them the tm_study that
 *      tm_study_create built (the public handle is the internal struct). Route 1 reaches them
 *      only up to the first refused line, route 2 on every line.
 *
 * The seed corpus was made from the journals of the start-up run: run any build of this
 * harness with TM_FUZZ_JOURNAL_SEEDS=DIR and it writes DIR/complete (trials.csv,
 * "--failures", failures.csv of the complete run) before it starts.
 */
#include "fuzzutil.h"

#include "mc_internal.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define TRIALS 8
#define SEED 7

static const char *const pnames[] = {"road.gd0", "maneuver.speed"};
static const char *const mnames[] = {"deviation_pct", "time_s"};
static const char *const criteria[] = {"deviation_pct <= 0.5"};

static tm_status trial_fn(void *user, void *worker, uint64_t seed, uint64_t trial,
                          const double *params, double *metrics, char *message,
                          size_t message_len)
{
    (void)user;
    (void)worker;
    (void)seed;
    if (trial % 4 == 3) {
        snprintf(message, message_len, "trial %llu: the \"solver\" gave up, at t = 1.5 s",
                 (unsigned long long)trial);
        return TM_ESOLVER;
    }
    metrics[0] = params[0] * 1e3 + params[1];
    metrics[1] = 0.25 * (double)trial + params[1];
    return TM_OK;
}

static tm_dist dists[2];

static tm_study *make_study(const char *dir, int resume)
{
    tm_study_config c;
    tm_study_config_init(&c);
    c.seed = SEED;
    c.trials = TRIALS;
    c.threads = 1;
    c.n_params = 2;
    c.param_names = pnames;
    c.param_dists = dists;
    c.n_metrics = 2;
    c.metric_names = mnames;
    c.n_criteria = 1;
    c.criteria = criteria;
    c.out_dir = dir;
    c.resume = resume;
    c.quiet = 1;
    c.fingerprint = "[road]\nclass = B\n";
    c.trial = trial_fn;
    tm_study *st = NULL;
    tm_error err;
    if (tm_study_create(&c, &st, &err) != TM_OK)
        fz_die("tm_study_create: %s", err.message);
    return st;
}

static char *g_study_json;
static size_t g_study_len;

static char *slurp(const char *path, size_t *len)
{
    FILE *f = fopen(path, "rb");
    if (!f)
        fz_die("cannot read '%s'", path);
    size_t cap = 1 << 16;
    char *b = malloc(cap);
    if (!b)
        fz_die("out of memory");
    *len = fread(b, 1, cap - 1, f);
    b[*len] = '\0';
    fclose(f);
    return b;
}

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    double p0[2] = {2.56e-4, 1.28e-4}, p1[2] = {1.0, 2.0};
    tm_error err;
    if (tm_dist_make(TM_DIST_NORMAL, p0, &dists[0], &err) != TM_OK ||
        tm_dist_make(TM_DIST_UNIFORM, p1, &dists[1], &err) != TM_OK)
        fz_die("tm_dist_make: %s", err.message);
    char dir[4096], path[4200];
    fz_path("template", dir, sizeof dir);
    tm_study *st = make_study(dir, 0);
    tm_study_result res;
    if (tm_study_run(st, &res, &err) != TM_OK || res.ok != TRIALS - 2 || res.failed != 2)
        fz_die("the template study did not run as planned: %s", err.message);
    tm_study_free(st);
    snprintf(path, sizeof path, "%s/study.json", dir);
    g_study_json = slurp(path, &g_study_len);
    const char *seeds = getenv("TM_FUZZ_JOURNAL_SEEDS");
    if (seeds && *seeds) {
        size_t lt, lf;
        snprintf(path, sizeof path, "%s/trials.csv", dir);
        char *t = slurp(path, &lt);
        snprintf(path, sizeof path, "%s/failures.csv", dir);
        char *f = slurp(path, &lf);
        snprintf(path, sizeof path, "%s/complete", seeds);
        FILE *o = fopen(path, "wb");
        if (!o || fwrite(t, 1, lt, o) != lt || fputs("--failures\n", o) < 0 ||
            fwrite(f, 1, lf, o) != lf || fclose(o) != 0)
            fz_die("cannot write '%s'", path);
        free(t);
        free(f);
    }
    fz_remove("template");
    return 0;
}

/* Route 2: every line of text through the row (or failure-line) parser. */
static void parse_lines(const tm_study *st, const uint8_t *data, size_t len, int failures)
{
    double metrics[2];
    char msg[MC_MSG_LEN];
    for (size_t i = 0; i < len;) {
        const uint8_t *nl = memchr(data + i, '\n', len - i);
        size_t end = nl ? (size_t)(nl - data) + 1 : len;
        /* a private copy of exactly the line, so that a read past it is caught */
        char *line = malloc(end - i ? end - i : 1);
        if (!line)
            fz_die("out of memory");
        memcpy(line, data + i, end - i);
        uint64_t trial;
        int ok;
        if (failures) {
            if (mc_parse_failure(st, line, end - i, &trial, msg) == TM_OK &&
                !memchr(msg, '\0', sizeof msg))
                fz_die("mc_parse_failure: message not NUL-terminated");
        } else {
            (void)mc_parse_row(st, line, end - i, &trial, &ok, metrics);
        }
        free(line);
        i = end;
    }
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    size_t after;
    size_t cut = fz_split(data, size, "--failures", &after);
    char dir[4096];
    fz_path("run", dir, sizeof dir);
    fz_write("run/study.json", g_study_json, g_study_len, NULL, 0);
    fz_write("run/trials.csv", data, cut, NULL, 0);
    if (cut < size)
        fz_write("run/failures.csv", data + after, size - after, NULL, 0);

    tm_study *st = make_study(dir, 1);
    parse_lines(st, data, cut, 0);
    if (cut < size)
        parse_lines(st, data + after, size - after, 1);
    tm_study_result res;
    memset(&res, 0, sizeof res);
    tm_error err;
    tm_status s = tm_study_run(st, &res, &err);
    fz_check_error(s, &err, "tm_study_run (resume)");
    if (s == TM_OK && (res.trials != TRIALS || res.ok + res.failed != res.trials ||
                       res.resumed > res.trials)) {
        fprintf(stderr, "resumed study: trials %llu, ok %llu, failed %llu, resumed %llu\n",
                (unsigned long long)res.trials, (unsigned long long)res.ok,
                (unsigned long long)res.failed, (unsigned long long)res.resumed);
        abort();
    }
    tm_study_free(st);
    fz_remove("run");
    return 0;
}
