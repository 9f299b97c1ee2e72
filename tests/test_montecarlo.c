/*
 * test_montecarlo.c — the Monte Carlo engine (issue #4): distributions (parsing, bad input,
 * moments of 10 000 draws), statistics (normal and Student t quantiles against values computed
 * with mpmath at 40 digits, type-7 percentiles against numpy, Wilson intervals against
 * Newcombe 1998 Table I), criteria, configuration errors, byte-identical summaries for 1, 2
 * and 4 threads, failure isolation, resume after a simulated crash (torn last line) and after
 * a real SIGKILL of tests/mc_driver, refused resumes, --target-ci determinism, progress output,
 * and the MPI runs (mpirun -np 1 and -np 2) against the threaded ones.
 */
#include "testutil.h"

#include <pthread.h>
#include <signal.h>
#include <sys/resource.h>
#include <sys/types.h>

#include "terramc/montecarlo.h"

#define MC_DRIVER_NO_MAIN
#include "mc_driver.c"

static char root[256];

static int setup(void **state)
{
    (void)state;
    tu_tmpdir(root, sizeof root);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    tu_system("rm -rf '%s'", root);
    return 0;
}

/* ------------------------------------------------------------------ helpers */

/* Defaults with trials, threads and the failure threshold (INFINITY: no failures), output in
 * root/sub (the path written into dir). */
static void opts(mc_synth_opts *o, char *dir, size_t len, const char *sub, int64_t trials,
                 int threads, double fail_above)
{
    mc_synth_defaults(o);
    snprintf(dir, len, "%s/%s", root, sub);
    o->out = dir;
    o->trials = trials;
    o->threads = threads;
    o->fail_above = fail_above;
}

static void run_ok(const mc_synth_opts *o, tm_study_result *res)
{
    tm_error e;
    tm_status s = mc_synth_run(o, res, &e);
    if (s != TM_OK)
        fail_msg("study in %s: %s", o->out, e.message);
}

static char *file_in(const char *dir, const char *name)
{
    char p[1100];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    return tu_slurp(p);
}

static void assert_same_summary(const char *a, const char *b)
{
    char *x = tu_summary_core("%s", a), *y = tu_summary_core("%s", b);
    if (strcmp(x, y) != 0)
        fail_msg("summary.json differs between %s and %s:\n%s\n----\n%s", a, b, x, y);
    free(x);
    free(y);
}

static void assert_same_file(const char *a, const char *b, const char *name)
{
    char *x = file_in(a, name), *y = file_in(b, name);
    assert_non_null(x);
    assert_non_null(y);
    if (strcmp(x, y) != 0)
        fail_msg("%s differs between %s and %s", name, a, b);
    free(x);
    free(y);
}

static int cmp_str(const void *a, const void *b)
{
    return strcmp(*(char *const *)a, *(char *const *)b);
}

/* The lines of a file, sorted, joined: equal for two journals holding the same rows. */
static char *sorted_lines(const char *dir, const char *name, size_t *count)
{
    char *s = file_in(dir, name);
    assert_non_null(s);
    size_t n = 0, cap = 1024;
    char **v = malloc(cap * sizeof *v);
    for (char *tok = strtok(s, "\n"); tok; tok = strtok(NULL, "\n")) {
        if (n == cap)
            v = realloc(v, (cap *= 2) * sizeof *v);
        v[n++] = tok;
    }
    qsort(v, n, sizeof *v, cmp_str);
    size_t len = 0;
    for (size_t i = 0; i < n; i++)
        len += strlen(v[i]) + 1;
    char *out = malloc(len + 1), *w = out;
    for (size_t i = 0; i < n; i++) {
        size_t l = strlen(v[i]);
        memcpy(w, v[i], l);
        w[l] = '\n';
        w += l + 1;
    }
    *w = '\0';
    free(v);
    free(s);
    if (count)
        *count = n;
    return out;
}

static size_t count_lines(const char *path)
{
    FILE *f = fopen(path, "r");
    if (!f)
        return 0;
    size_t n = 0;
    int c;
    while ((c = fgetc(f)) != EOF)
        n += c == '\n';
    fclose(f);
    return n;
}

/* Every line of trials.csv complete, 10 fields, trial indices 0..n-1 each exactly once. */
static void assert_clean_journal(const char *dir, size_t n)
{
    char *s = file_in(dir, "trials.csv");
    assert_non_null(s);
    size_t len = strlen(s);
    assert_true(len > 0 && s[len - 1] == '\n');
    unsigned char *seen = calloc(n, 1);
    size_t rows = 0;
    char *save = NULL;
    int first = 1;
    for (char *line = strtok_r(s, "\n", &save); line; line = strtok_r(NULL, "\n", &save)) {
        if (first) {
            assert_string_equal(line, "trial,seed,status,a,b,c,d,m1,m2,m3");
            first = 0;
            continue;
        }
        size_t commas = 0;
        for (char *c = line; *c; c++)
            commas += *c == ',';
        if (commas != 9)
            fail_msg("torn or malformed row in %s/trials.csv: '%s'", dir, line);
        unsigned long t = strtoul(line, NULL, 10);
        assert_true(t < n);
        if (seen[t])
            fail_msg("trial %lu appears twice in %s/trials.csv", t, dir);
        seen[t] = 1;
        rows++;
    }
    assert_int_equal(rows, n);
    free(seen);
    free(s);
}

static const char *driver(void)
{
    static char p[512];
    snprintf(p, sizeof p, "%s/tests/mc_driver", tu_build());
    if (!tu_exists(p))
        fail_msg("%s not built", p);
    return p;
}

/* ------------------------------------------------------------------ distributions */

static tm_dist parse_ok(const char *text)
{
    tm_dist d;
    tm_error e;
    if (tm_dist_parse(text, &d, &e) != TM_OK)
        fail_msg("'%s' rejected: %s", text, e.message);
    return d;
}

static void parse_bad(const char *text, const char *needle1, const char *needle2)
{
    tm_dist d;
    tm_error e;
    tm_error_clear(&e);
    assert_int_equal(tm_dist_parse(text, &d, &e), TM_EINVAL);
    if (needle1 && !strstr(e.message, needle1))
        fail_msg("message for '%s' lacks '%s': %s", text, needle1, e.message);
    if (needle2 && !strstr(e.message, needle2))
        fail_msg("message for '%s' lacks '%s': %s", text, needle2, e.message);
}

static void test_dist_parse(void **state)
{
    (void)state;
    char buf[128];
    tm_dist d = parse_ok("  2.5 ");
    assert_int_equal(d.kind, TM_DIST_FIXED);
    assert_double_equal(d.p[0], 2.5, 0);
    assert_false(tm_dist_is_random(&d));
    d = parse_ok("normal(1,0.2)");
    assert_int_equal(d.kind, TM_DIST_NORMAL);
    assert_true(tm_dist_is_random(&d));
    d = parse_ok(" Normal ( 1 , 0.2 ) ");
    assert_int_equal(d.kind, TM_DIST_NORMAL);
    assert_double_equal(d.p[1], 0.2, 0);
    tm_dist_format(&d, buf, sizeof buf);
    assert_string_equal(buf, "normal(1, 0.2)");
    d = parse_ok("uniform(-1e-3, 3)");
    assert_int_equal(d.kind, TM_DIST_UNIFORM);
    tm_dist_format(&d, buf, sizeof buf);
    assert_string_equal(buf, "uniform(-0.001, 3)");
    d = parse_ok("truncnormal(0.5, 0.3, 0, 1)");
    assert_int_equal(d.kind, TM_DIST_TRUNCNORMAL);
    d = parse_ok("truncnormal(0, 1, 3, inf)");
    assert_true(d.mirror);
    d = parse_ok("lognormal(0,0.25)");
    assert_int_equal(d.kind, TM_DIST_LOGNORMAL);
    /* degenerate forms are valid but not random */
    d = parse_ok("normal(3, 0)");
    assert_false(tm_dist_is_random(&d));
    d = parse_ok("uniform(2, 2)");
    assert_false(tm_dist_is_random(&d));
    /* the canonical text parses back to the same distribution */
    d = parse_ok("truncnormal(0.1, 0.30000000000000004, -1, 2)");
    tm_dist_format(&d, buf, sizeof buf);
    tm_dist d2 = parse_ok(buf);
    assert_memory_equal(d.p, d2.p, sizeof d.p);

    parse_bad("gauss(1, 2)", "unknown distribution 'gauss'", "normal(mean, sd)");
    parse_bad("normal(1, -2)", "sd = -2", ">= 0");
    parse_bad("lognormal(0, -0.1)", "sigma = -0.1", ">= 0");
    parse_bad("uniform(2, 1)", "lo = 2 > hi = 1", "lo <= hi");
    parse_bad("truncnormal(0, 1, 1, -1)", "lo = 1 > hi = -1", NULL);
    parse_bad("truncnormal(0, 1, 10, 11)", "[10, 11]", "at least 1e-09");
    parse_bad("truncnormal(0, 1, 2, 2)", "[2, 2]", NULL);
    parse_bad("truncnormal(5, 0, 0, 1)", "mean = 5", NULL);
    parse_bad("normal(nan, 1)", "mean = 'nan'", "decimal");
    parse_bad("nan", "'nan'", NULL);
    parse_bad("inf", "'inf'", NULL);
    parse_bad("normal(1)", "takes 2 arguments", "got 1");
    parse_bad("normal(1, 2, 3)", "got 3", NULL);
    parse_bad("normal()", "got 0", NULL);
    parse_bad("normal(1, x)", "sd = 'x'", NULL);
    parse_bad("normal(1, 2) extra", "not a number or a distribution", NULL);
    parse_bad("", "not a number", NULL);
    parse_bad("1.5.2", "'1.5.2'", NULL);
    parse_bad(NULL, "missing", NULL);
    /* decimal finite numbers only (issue #16 case 11): no hexadecimal, inf, nan or overflow;
     * only truncnormal's bounds may be +-inf (one-sided truncation) */
    parse_bad("0x10", "'0x10'", NULL);
    parse_bad("normal(0x10, 1)", "mean = '0x10'", "decimal");
    parse_bad("uniform(0, 1e999)", "hi = '1e999'", NULL);
    parse_bad("normal(1, inf)", "sd = 'inf'", NULL);
    parse_bad("truncnormal(0, 1, nan, 1)", "lo = 'nan'", NULL);
    parse_bad("truncnormal(0, 1, -infinity, 1)", "lo = '-infinity'", NULL);
    d = parse_ok("truncnormal(10, 2, -INF, 6)");
    assert_true(isinf(d.p[2]) && d.p[2] < 0);
    d = parse_ok("truncnormal(0, 1, -1, +inf)");
    assert_true(isinf(d.p[3]) && d.p[3] > 0);
    d = parse_ok(" 1.5E+2 ");
    assert_double_equal(d.p[0], 150.0, 0);
    d = parse_ok("normal(-.5, 5.)");
    assert_double_equal(d.p[0], -0.5, 0);
    assert_double_equal(d.p[1], 5.0, 0);
    /* the whole text is quoted, control bytes escaped (issue #16 case 17) */
    parse_bad("normal(1, \x1b[31m)", "sd = '\\x1b[31m'", "'normal(1, \\x1b[31m)'");
    double bad[2] = {0, -1};
    assert_int_equal(tm_dist_make(TM_DIST_NORMAL, bad, &d, NULL), TM_EINVAL);
    assert_int_equal(tm_dist_make((tm_dist_kind)9, bad, &d, NULL), TM_EINVAL);
}

typedef struct {
    double mean, sd, min, max;
} moments;

static moments draw_moments(const tm_dist *d, size_t n, uint64_t stream)
{
    tm_rng rng;
    tm_rng_init(&rng, 12345, 0, stream);
    tm_welford w;
    tm_welford_init(&w);
    moments m = {0, 0, INFINITY, -INFINITY};
    for (size_t i = 0; i < n; i++) {
        double x = tm_dist_draw(d, &rng);
        tm_welford_add(&w, x);
        if (x < m.min)
            m.min = x;
        if (x > m.max)
            m.max = x;
    }
    m.mean = w.mean;
    m.sd = tm_welford_std(&w);
    return m;
}

/* Sample mean and sd of n draws within 4 standard errors of the exact values (the standard
 * error of the sd uses the kurtosis excess k: var(s) ~ sd^2 (2 + k) / (4 n)). */
static void check_moments(const char *text, double mean, double sd, double kurt_excess)
{
    const size_t n = 10000;
    tm_dist d = parse_ok(text);
    moments m = draw_moments(&d, n, 77);
    double se_mean = sd / sqrt((double)n);
    double se_sd = sd * sqrt((2.0 + kurt_excess) / (4.0 * (double)n));
    if (fabs(m.mean - mean) > 4 * se_mean)
        fail_msg("%s: sample mean %.6g, expected %.6g (se %.3g)", text, m.mean, mean, se_mean);
    if (fabs(m.sd - sd) > 4 * se_sd)
        fail_msg("%s: sample sd %.6g, expected %.6g (se %.3g)", text, m.sd, sd, se_sd);
    assert_double_equal(tm_dist_mean(&d), mean, 1e-12 * (1 + fabs(mean)));
}

static double npdf(double x)
{
    return isinf(x) ? 0.0 : exp(-0.5 * x * x) / sqrt(2 * M_PI);
}

/* Mean and sd of normal(mu, s) truncated to [lo, hi] (Johnson, Kotz & Balakrishnan, vol. 1,
 * §10.1), with the normal CDF from erfc. */
static void trunc_moments(double mu, double s, double lo, double hi, double *mean, double *sd)
{
    double a = (lo - mu) / s, b = (hi - mu) / s;
    double z = 0.5 * erfc(-b / M_SQRT2) - 0.5 * erfc(-a / M_SQRT2);
    if (a > 0)
        z = 0.5 * erfc(a / M_SQRT2) - 0.5 * erfc(b / M_SQRT2);
    double ta = isinf(a) ? 0 : a * npdf(a), tb = isinf(b) ? 0 : b * npdf(b);
    double r = (npdf(a) - npdf(b)) / z;
    *mean = mu + s * r;
    *sd = s * sqrt(1 + (ta - tb) / z - r * r);
}

static void test_dist_draws(void **state)
{
    (void)state;
    check_moments("normal(2, 0.5)", 2.0, 0.5, 0.0);
    check_moments("uniform(-1, 3)", 1.0, 4.0 / sqrt(12.0), -1.2);
    double s2 = 0.3 * 0.3, mu = 0.1;
    check_moments("lognormal(0.1, 0.3)", exp(mu + s2 / 2), sqrt((exp(s2) - 1) * exp(2 * mu + s2)),
                  exp(4 * s2) + 2 * exp(3 * s2) + 3 * exp(2 * s2) - 6);
    double m, sd;
    trunc_moments(0.5, 0.3, 0, 1, &m, &sd);
    check_moments("truncnormal(0.5, 0.3, 0, 1)", m, sd, 0.0);
    trunc_moments(0, 1, 3, INFINITY, &m, &sd);
    check_moments("truncnormal(0, 1, 3, inf)", m, sd, 3.0);
    trunc_moments(10, 2, -INFINITY, 6, &m, &sd);
    check_moments("truncnormal(10, 2, -inf, 6)", m, sd, 3.0);

    /* bounds respected */
    tm_dist d = parse_ok("truncnormal(0.5, 0.3, 0, 1)");
    moments mm = draw_moments(&d, 10000, 5);
    assert_true(mm.min >= 0 && mm.max <= 1);
    d = parse_ok("truncnormal(0, 1, 3, 3.5)");
    mm = draw_moments(&d, 10000, 6);
    assert_true(mm.min >= 3 && mm.max <= 3.5);
    d = parse_ok("uniform(-1, 3)");
    mm = draw_moments(&d, 10000, 7);
    assert_true(mm.min >= -1 && mm.max <= 3);
    d = parse_ok("lognormal(0, 1)");
    mm = draw_moments(&d, 10000, 8);
    assert_true(mm.min > 0);

    /* one uniform per draw, by inversion: reproducible from the stream alone */
    d = parse_ok("normal(2, 0.5)");
    tm_rng r1, r2;
    tm_rng_init(&r1, 9, 4, TM_STREAM_PARAM(3));
    tm_rng_init(&r2, 9, 4, TM_STREAM_PARAM(3));
    for (int i = 0; i < 10; i++) {
        double x = tm_dist_draw(&d, &r1);
        double y = 2 + 0.5 * tm_normal_quantile(tm_rng_uniform_open(&r2));
        assert_true(x == y);
    }
    d = parse_ok("3.25");
    assert_true(tm_dist_draw(&d, &r1) == 3.25);
    assert_int_equal(TM_STREAM_PARAM(0), 1000);
    assert_int_equal(TM_STREAM_TRIAL_FREE, 2000);
}

/* ------------------------------------------------------------------ statistics */

static void test_quantiles(void **state)
{
    (void)state;
    /* normal quantiles at the doubles nearest 0.975, 0.3, 1e-10 (mpmath, 40 digits) */
    assert_double_equal(tm_normal_quantile(0.975), 1.9599639845400538556, 4.5e-16);
    assert_double_equal(tm_normal_quantile(0.3), -0.52440051270804081597, 2e-16);
    assert_double_equal(tm_normal_quantile(1e-10), -6.3613409024040562047, 4e-15);
    assert_double_equal(tm_normal_quantile(0.5), 0.0, 0);
    assert_true(isinf(tm_normal_quantile(0)) && tm_normal_quantile(0) < 0);
    assert_true(isnan(tm_normal_quantile(1.5)));
    for (double p = 0.001; p < 1; p += 0.0371)
        assert_double_equal(tm_normal_cdf(tm_normal_quantile(p)), p, 1e-15);

    /* Student t_{0.975, df}: mpmath findroot on 1 - I_{df/(df+t^2)}(df/2, 1/2)/2 */
    static const struct {
        double df, t;
    } t975[] = {{1, 12.706204736174704646},   {2, 4.3026527297494638523},
                {3, 3.1824463052837095927},   {4, 2.7764451051977943578},
                {5, 2.5705818356363155147},   {10, 2.2281388519862747484},
                {30, 2.04227245630123831},    {100, 1.9839715185235522866},
                {999, 1.9623414611334499787}, {1000, 1.962339080826408485},
                {10000, 1.9602012398906262578}, {1e6, 1.9599663568141070353}};
    for (size_t i = 0; i < sizeof t975 / sizeof *t975; i++) {
        double t = tm_student_t_quantile(0.975, t975[i].df);
        if (fabs(t - t975[i].t) > 1e-12 * t975[i].t)
            fail_msg("t_{0.975,%g} = %.17g, expected %.17g", t975[i].df, t, t975[i].t);
        assert_double_equal(tm_student_t_quantile(0.025, t975[i].df), -t975[i].t,
                            1e-12 * t975[i].t);
    }
    /* the textbook table values */
    assert_double_equal(tm_student_t_quantile(0.975, 1), 12.706, 5e-4);
    assert_double_equal(tm_student_t_quantile(0.975, 10), 2.228, 5e-4);
    assert_double_equal(tm_student_t_quantile(0.995, 3), 5.8409093097333572607, 1e-12);
    assert_double_equal(tm_student_t_quantile(0.9, 7), 1.4149239276505084776, 1e-12);
    /* closed forms: df = 2, t = (2p - 1) sqrt(2 / (4 p (1 - p))) */
    for (double p = 0.01; p < 1; p += 0.049) {
        double exact = (2 * p - 1) * sqrt(2.0 / (4 * p * (1 - p)));
        assert_double_equal(tm_student_t_quantile(p, 2), exact, 1e-12 * (1 + fabs(exact)));
        assert_double_equal(tm_student_t_cdf(tm_student_t_quantile(p, 7.5), 7.5), p, 1e-13);
    }
    assert_double_equal(tm_student_t_quantile(0.5, 4), 0.0, 0);
    assert_true(isnan(tm_student_t_quantile(0.975, 0)));
    assert_true(isnan(tm_student_t_quantile(1.0, 3)));
}

static void test_sample_stats(void **state)
{
    (void)state;
    /* numpy.percentile (linear = type 7) of [1, 2, 3, 4]: 1.15, 2.5, 3.85 */
    const double a[] = {1, 2, 3, 4};
    assert_double_equal(tm_quantile_sorted(a, 4, 0.05), 1.15, 1e-15);
    assert_double_equal(tm_quantile_sorted(a, 4, 0.50), 2.5, 0);
    assert_double_equal(tm_quantile_sorted(a, 4, 0.95), 3.85, 1e-15);
    assert_double_equal(tm_quantile_sorted(a, 4, 0.0), 1, 0);
    assert_double_equal(tm_quantile_sorted(a, 4, 1.0), 4, 0);
    assert_double_equal(tm_quantile_sorted(a, 1, 0.3), 1, 0);
    assert_true(isnan(tm_quantile_sorted(a, 0, 0.5)));

    /* unsorted input: 1..10 shuffled, numpy: p05 1.45, p50 5.5, p95 9.55 */
    const double b[] = {7, 3, 10, 1, 5, 9, 2, 8, 4, 6};
    tm_sample_stats s;
    assert_int_equal(tm_sample_stats_compute(b, 10, &s, NULL), TM_OK);
    assert_double_equal(s.p05, 1.45, 1e-14);
    assert_double_equal(s.p50, 5.5, 1e-14);
    assert_double_equal(s.p95, 9.55, 1e-14);
    assert_double_equal(s.min, 1, 0);
    assert_double_equal(s.max, 10, 0);
    assert_double_equal(s.mean, 5.5, 1e-15);
    assert_double_equal(s.std, sqrt(55.0 / 6.0), 1e-14);

    /* {2,4,4,4,5,5,7,9}: mean 5, s = sqrt(32/7); CI = 5 -+ t_{0.975,7} s / sqrt 8 */
    const double c[] = {2, 4, 4, 4, 5, 5, 7, 9};
    assert_int_equal(tm_sample_stats_compute(c, 8, &s, NULL), TM_OK);
    double half = 2.3646242515927849 * sqrt(32.0 / 7.0) / sqrt(8.0);
    assert_double_equal(s.mean, 5, 0);
    assert_double_equal(s.std, sqrt(32.0 / 7.0), 1e-15);
    assert_double_equal(s.ci95_lo, 5 - half, 1e-13);
    assert_double_equal(s.ci95_hi, 5 + half, 1e-13);

    /* n = 1: std and CI undefined; n = 0: everything undefined */
    assert_int_equal(tm_sample_stats_compute(c, 1, &s, NULL), TM_OK);
    assert_double_equal(s.mean, 2, 0);
    assert_true(isnan(s.std) && isnan(s.ci95_lo));
    assert_int_equal(tm_sample_stats_compute(c, 0, &s, NULL), TM_OK);
    assert_true(isnan(s.mean));

    /* Welford keeps its accuracy on a large offset (the naive sum of squares does not) */
    tm_welford w;
    tm_welford_init(&w);
    for (int i = 0; i < 1000; i++)
        tm_welford_add(&w, 1e9 + (i % 2 ? 1.0 : -1.0));
    assert_double_equal(tm_welford_std(&w), sqrt(1000.0 / 999.0), 1e-9);
}

static void test_wilson(void **state)
{
    (void)state;
    /* Newcombe (1998), Table I, method 3 (Wilson score, no continuity correction) */
    static const struct {
        uint64_t k, n;
        double lo, hi;
    } v[] = {{81, 263, 0.2553, 0.3662}, {15, 148, 0.0624, 0.1605}, {0, 20, 0.0, 0.1611},
             {1, 29, 0.0061, 0.1718}};
    for (size_t i = 0; i < sizeof v / sizeof *v; i++) {
        double lo, hi;
        tm_wilson_interval(v[i].k, v[i].n, 0.95, &lo, &hi);
        assert_double_equal(lo, v[i].lo, 5e-5);
        assert_double_equal(hi, v[i].hi, 5e-5);
    }
    double lo, hi;
    tm_wilson_interval(10, 10, 0.95, &lo, &hi);
    assert_double_equal(hi, 1.0, 1e-15);
    assert_double_equal(lo, 10.0 / (10 + 1.959963984540054 * 1.959963984540054), 1e-12);
    tm_wilson_interval(0, 0, 0.95, &lo, &hi);
    assert_true(isnan(lo) && isnan(hi));
}

static void test_criteria(void **state)
{
    (void)state;
    const char *names[] = {"deviation_front_pct", "m2"};
    tm_criterion c;
    tm_error e;
    assert_int_equal(tm_criterion_parse("deviation_front_pct <= 6", names, 2, &c, &e), TM_OK);
    assert_string_equal(c.text, "deviation_front_pct <= 6");
    assert_int_equal(c.metric, 0);
    assert_true(tm_criterion_eval(&c, 6.0));
    assert_false(tm_criterion_eval(&c, 6.0000001));
    assert_int_equal(tm_criterion_parse("  m2>-1.5 ", names, 2, &c, &e), TM_OK);
    assert_string_equal(c.text, "m2 > -1.5");
    assert_int_equal(c.metric, 1);
    assert_true(tm_criterion_eval(&c, -1.4));
    assert_false(tm_criterion_eval(&c, -1.5));
    assert_int_equal(tm_criterion_parse("m2 < 2e3", names, 2, &c, &e), TM_OK);
    assert_true(tm_criterion_eval(&c, 1999) && !tm_criterion_eval(&c, 2000));
    assert_int_equal(tm_criterion_parse("m2>=0", names, 2, &c, &e), TM_OK);
    assert_true(tm_criterion_eval(&c, 0));
    assert_int_equal(tm_criterion_parse("m2 == 3", names, 2, &c, &e), TM_OK);
    assert_true(tm_criterion_eval(&c, 3) && !tm_criterion_eval(&c, 3.5));

    static const struct {
        const char *text, *needle;
    } bad[] = {{"m2 = 3", "op one of"},        {"m2 =< 3", "op one of"},
               {"m2 <= abc", "'abc'"},          {"m2 <= nan", "finite"},
               {"<= 3", "op one of"},           {"zz <= 1", "unknown metric 'zz'"},
               {"m2 <=", "not a finite"},       {"m2 3", "op one of"},
               {"m2 <= 3 4", "'3 4'"},
               /* decimal thresholds only (issue #16 case 11) */
               {"m2 <= 0x6", "'0x6' is not a finite number"},
               {"m2 <= inf", "'inf'"},          {"m2 > 1e999", "'1e999'"}};
    for (size_t i = 0; i < sizeof bad / sizeof *bad; i++) {
        tm_error_clear(&e);
        assert_int_equal(tm_criterion_parse(bad[i].text, names, 2, &c, &e), TM_EINVAL);
        if (!strstr(e.message, bad[i].needle))
            fail_msg("criterion '%s': message lacks '%s': %s", bad[i].text, bad[i].needle,
                     e.message);
    }
    assert_int_equal(tm_criterion_parse("zz <= 1", names, 2, &c, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "deviation_front_pct, m2"));
}

/* ------------------------------------------------------------------ configuration */

static tm_status dummy_trial(void *u, void *w, uint64_t s, uint64_t t, const double *p,
                             double *m, char *msg, size_t len)
{
    (void)u, (void)w, (void)s, (void)t, (void)p, (void)msg, (void)len;
    m[0] = 1;
    return TM_OK;
}

static void config_bad(const tm_study_config *cfg, const char *needle)
{
    tm_study *st = (tm_study *)0x1;
    tm_error e;
    tm_error_clear(&e);
    assert_int_equal(tm_study_create(cfg, &st, &e), TM_EINVAL);
    assert_null(st);
    if (!strstr(e.message, needle))
        fail_msg("message lacks '%s': %s", needle, e.message);
}

static void test_config_errors(void **state)
{
    (void)state;
    char dir[512];
    snprintf(dir, sizeof dir, "%s/never", root);
    const char *mn[] = {"m"}, *pn[] = {"x"}, *dup[] = {"x"}, *seedname[] = {"seed"},
               *comma[] = {"a,b"}, *crit[] = {"m <= 1"}, *badcrit[] = {"q <= 1"};
    tm_dist dd = parse_ok("normal(0, 1)");
    tm_study_config base;
    tm_study_config_init(&base);
    base.n_metrics = 1;
    base.metric_names = mn;
    base.n_params = 1;
    base.param_names = pn;
    base.param_dists = &dd;
    base.out_dir = dir;
    base.trial = dummy_trial;
    base.n_criteria = 1;
    base.criteria = crit;

#define BAD(assignments, needle)                                                         \
    do {                                                                                  \
        tm_study_config c = base;                                                         \
        assignments;                                                                      \
        config_bad(&c, needle);                                                           \
    } while (0)
    tm_dist neg = dd;
    neg.p[1] = -2;
    BAD(c.trials = 0, "trials = 0 is out of range (valid: 1 .. 1000000000)");
    BAD(c.trials = -5, "trials = -5");
    BAD(c.trials = (int64_t)TM_MC_MAX_TRIALS + 1, "trials = 1000000001 is out of range");
    BAD(c.threads = -1, "threads = -1");
    BAD(c.param_dists = &neg, "sd = -2");
    BAD(c.metric_names = dup, "'x' is used twice");
    BAD(c.metric_names = seedname, "reserved");
    BAD(c.param_names = comma, "holds ','");
    BAD(c.criteria = badcrit, "unknown metric 'q'");
    BAD(c.primary = "zz", "primary metric 'zz'");
    BAD(c.target_ci = -0.1, "target_ci = -0.1");
    BAD(c.target_ci = NAN, "target_ci");
    BAD(c.batch = -3, "batch = -3");
    BAD(c.out_dir = "", "empty output directory");
    BAD(c.trial = NULL, "no trial function");
    BAD(c.n_metrics = 0, "at least one metric");
    BAD(c.n_params = TM_MC_MAX_PARAMS + 1, "at most 1000");
#undef BAD
    assert_false(tu_exists(dir)); /* nothing written */

    /* an unwritable directory (below a regular file, so it fails even as root) */
    char file[512], sub[600];
    snprintf(file, sizeof file, "%s/plainfile", root);
    FILE *f = fopen(file, "w");
    fputs("x\n", f);
    fclose(f);
    snprintf(sub, sizeof sub, "%s/out", file);
    tm_study_config c = base;
    c.out_dir = sub;
    tm_study *st = NULL;
    tm_error e;
    assert_int_equal(tm_study_create(&c, &st, &e), TM_OK);
    tm_study_result res;
    /* a path that cannot be used is bad input (TM_EIO is for a failing machine) */
    assert_int_equal(tm_study_run(st, &res, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, sub));
    assert_int_equal(tm_study_run(st, &res, &e), TM_EINVAL); /* a study runs once */
    tm_study_free(st);
    assert_false(tu_exists(sub));

    /* worker_create failing aborts the study with its message */
    mc_synth_opts o;
    char d2[512];
    opts(&o, d2, sizeof d2, "wfail", 200, 3, INFINITY);
    o.fail_worker = 1;
    assert_int_equal(mc_synth_run(&o, &res, &e), TM_ELIMIT);
    assert_non_null(strstr(e.message, "synthetic worker refused to start"));
    assert_false(tu_exists(d2)); /* no output */
}

/* ------------------------------------------------------------------ reproducibility */

static void test_threads_identical(void **state)
{
    (void)state;
    char d1[512], d2[512], d4[512], d0[512];
    mc_synth_opts o;
    tm_study_result r1, r2, r4, r0;
    opts(&o, d1, sizeof d1, "t1", 400, 1, 1.8);
    run_ok(&o, &r1);
    opts(&o, d2, sizeof d2, "t2", 400, 2, 1.8);
    run_ok(&o, &r2);
    opts(&o, d4, sizeof d4, "t4", 400, 4, 1.8);
    run_ok(&o, &r4);
    opts(&o, d0, sizeof d0, "t0", 400, 0, 1.8); /* threads 0: every core */
    run_ok(&o, &r0);
    assert_int_equal(r1.threads, 1);
    assert_int_equal(r4.threads, 4);
    assert_true(r0.threads >= 1);
    assert_int_equal(r1.ranks, 1);
    assert_same_summary(d1, d2);
    assert_same_summary(d1, d4);
    assert_same_summary(d1, d0);
    assert_same_file(d1, d4, "failures.csv");
    size_t n1, n4;
    char *a = sorted_lines(d1, "trials.csv", &n1), *b = sorted_lines(d4, "trials.csv", &n4);
    assert_int_equal(n1, 401);
    assert_string_equal(a, b); /* the same rows, in whatever order they finished */
    free(a);
    free(b);
    assert_clean_journal(d2, 400);
    /* the counts and the summary agree */
    assert_int_equal(r1.trials, 400);
    assert_int_equal(r1.ok + r1.failed, 400);
    assert_true(r1.failed > 0 && r1.ok > 300);
    assert_int_equal(r1.exit_code, 3);
    char *s = file_in(d1, "summary.json");
    char want[64];
    snprintf(want, sizeof want, "\"failed\":\t%llu,", (unsigned long long)r1.failed);
    assert_non_null(strstr(s, want));
    assert_non_null(strstr(s, "\"m1 <= 1.2\""));
    assert_non_null(strstr(s, "\"wilson95\""));
    free(s);
    /* another seed gives another summary */
    char d9[512];
    opts(&o, d9, sizeof d9, "t9", 400, 1, 1.8);
    o.seed = 8;
    run_ok(&o, &r1);
    char *x = tu_summary_core("%s", d1), *y = tu_summary_core("%s", d9);
    assert_true(strcmp(x, y) != 0);
    free(x);
    free(y);
}

/* Failed trials are recorded and the study goes on; statistics use the successful ones. */
static void test_failure_isolation(void **state)
{
    (void)state;
    char d[512];
    mc_synth_opts o;
    tm_study_result r;
    opts(&o, d, sizeof d, "fail", 300, 2, 1.0); /* about half the trials fail */
    run_ok(&o, &r);
    assert_int_equal(r.trials, 300);
    assert_true(r.failed > 100 && r.failed < 200);
    assert_int_equal(r.exit_code, 3);
    size_t nf = 0;
    char *f = sorted_lines(d, "failures.csv", &nf);
    assert_int_equal(nf, r.failed + 1);
    assert_non_null(strstr(f, "\"b = "));
    assert_non_null(strstr(f, ", \"\"injected\"\" failure\"")); /* RFC 4180 quoting */
    free(f);
    /* failures.csv is sorted by trial */
    char *raw = file_in(d, "failures.csv");
    long prev = -1;
    for (char *line = strchr(raw, '\n') + 1; *line; line = strchr(line, '\n') + 1) {
        long t = strtol(line, NULL, 10);
        assert_true(t > prev);
        prev = t;
    }
    free(raw);
    const tm_sample_stats *unused = tm_study_metric_stats(NULL, 0);
    assert_null(unused);
    /* the summary's n of the criteria counts the successful trials only */
    char *s = file_in(d, "summary.json");
    char want[64];
    snprintf(want, sizeof want, "\"n\":\t%llu,", (unsigned long long)r.ok);
    assert_non_null(strstr(s, want));
    free(s);
    /* all trials ok: exit code 0 */
    opts(&o, d, sizeof d, "nofail", 50, 1, INFINITY);
    run_ok(&o, &r);
    assert_int_equal(r.failed, 0);
    assert_int_equal(r.exit_code, 0);
}

/* Write a crashed study directory: study.json, the header and the first `keep` rows of a
 * complete run's trials.csv, then a torn row; failures.csv with the messages of those rows
 * (or none when drop_messages) and a torn line. */
static void make_crashed(const char *full, const char *dir, size_t keep, int drop_messages)
{
    tu_system("mkdir -p '%s' && cp '%s/study.json' '%s/'", dir, full, dir);
    char *t = file_in(full, "trials.csv");
    char p[1100];
    snprintf(p, sizeof p, "%s/trials.csv", dir);
    FILE *f = fopen(p, "w");
    char *line = t;
    for (size_t i = 0; i <= keep; i++) {
        char *nl = strchr(line, '\n');
        fwrite(line, 1, (size_t)(nl - line + 1), f);
        line = nl + 1;
    }
    /* half of the next row, no newline: the torn tail of a kill */
    char *nl = strchr(line, '\n');
    fwrite(line, 1, (size_t)(nl - line) / 2, f);
    fclose(f);
    free(t);
    char *fl = file_in(full, "failures.csv");
    snprintf(p, sizeof p, "%s/failures.csv", dir);
    f = fopen(p, "w");
    nl = strchr(fl, '\n');
    fwrite(fl, 1, (size_t)(nl - fl + 1), f); /* header */
    if (!drop_messages)
        fputs(nl + 1, f); /* every message (extra ones for trials not kept do no harm) */
    fputs("12,7,\"torn mess", f);
    fclose(f);
    free(fl);
}

static void test_resume_simulated(void **state)
{
    (void)state;
    char full[512], crash[512], crash2[512];
    mc_synth_opts o;
    tm_study_result r, rr;
    opts(&o, full, sizeof full, "full", 300, 3, 1.8);
    run_ok(&o, &r);

    opts(&o, crash, sizeof crash, "crash", 300, 2, 1.8);
    make_crashed(full, crash, 120, 0);
    o.resume = 1;
    run_ok(&o, &rr);
    assert_int_equal(rr.resumed, 120);
    assert_int_equal(rr.trials, 300);
    assert_same_summary(full, crash);
    assert_same_file(full, crash, "failures.csv");
    assert_clean_journal(crash, 300);

    /* failure messages lost: the failed rows are run again; the summary is the same */
    opts(&o, crash2, sizeof crash2, "crash2", 300, 1, 1.8);
    make_crashed(full, crash2, 200, 1);
    o.resume = 1;
    run_ok(&o, &rr);
    assert_true(rr.resumed < 200);
    assert_same_summary(full, crash2);
    assert_same_file(full, crash2, "failures.csv");

    /* resuming a finished study changes nothing */
    opts(&o, full, sizeof full, "full", 300, 1, 1.8);
    o.resume = 1;
    char *before = tu_summary_core("%s", full);
    run_ok(&o, &rr);
    assert_int_equal(rr.resumed, 300);
    char *after = tu_summary_core("%s", full);
    assert_string_equal(before, after);
    free(before);
    free(after);

    /* --resume in an empty directory simply starts */
    char fresh[512];
    opts(&o, fresh, sizeof fresh, "fresh", 300, 1, 1.8);
    o.resume = 1;
    run_ok(&o, &rr);
    assert_int_equal(rr.resumed, 0);
    assert_same_summary(full, fresh);

    /* more trials on resume: the same as one longer study */
    char longer[512], grown[512];
    opts(&o, longer, sizeof longer, "longer", 450, 1, 1.8);
    run_ok(&o, &rr);
    opts(&o, grown, sizeof grown, "grown", 150, 1, 1.8);
    run_ok(&o, &rr);
    o.trials = 450;
    o.resume = 1;
    run_ok(&o, &rr);
    assert_int_equal(rr.resumed, 150);
    assert_same_summary(longer, grown);
}

static void test_resume_refused(void **state)
{
    (void)state;
    char d[512];
    mc_synth_opts o;
    tm_study_result r;
    tm_error e;
    opts(&o, d, sizeof d, "refuse", 60, 1, INFINITY);
    run_ok(&o, &r);
    char p[1100];
    snprintf(p, sizeof p, "%s/trials.csv", d);
    size_t lines = count_lines(p);
    char *sum = file_in(d, "summary.json");

    o.resume = 1;
    o.fingerprint = "[study]\nsynthetic = 2\n";
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "different configuration"));
    assert_non_null(strstr(e.message, d));

    opts(&o, d, sizeof d, "refuse", 60, 1, INFINITY);
    o.resume = 1;
    o.seed = 99;
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "seed 7"));
    assert_non_null(strstr(e.message, "seed 99"));
    /* nothing was touched */
    assert_int_equal(count_lines(p), lines);
    char *sum2 = file_in(d, "summary.json");
    assert_non_null(sum2);
    assert_string_equal(sum, sum2);
    free(sum);
    free(sum2);

    /* trials.csv without study.json: the configuration cannot be checked */
    snprintf(p, sizeof p, "%s/study.json", d);
    unlink(p);
    opts(&o, d, sizeof d, "refuse", 60, 1, INFINITY);
    o.resume = 1;
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "study.json' is missing"));

    /* the same via the driver: exit status 2 and one message */
    opts(&o, d, sizeof d, "refuse2", 20, 1, INFINITY);
    run_ok(&o, &r);
    int rc = tu_system("'%s' --out '%s' --trials 20 --resume --fingerprint other 2>'%s/err.txt'",
                       driver(), d, root);
    assert_int_equal(rc, 2);
    snprintf(p, sizeof p, "%s/err.txt", root);
    char *err = tu_slurp(p);
    assert_non_null(strstr(err, "different configuration"));
    free(err);
    rc = tu_system("'%s' --out '%s' --trials 0 2>/dev/null", driver(), d);
    assert_int_equal(rc, 2);
    rc = tu_system("'%s' --out '%s' --threads -2 2>/dev/null", driver(), d);
    assert_int_equal(rc, 2);
}

/* A real kill -9 of the driver in the middle of a study, then --resume. */
static void test_resume_after_kill(void **state)
{
    (void)state;
    char full[512], killed[512];
    mc_synth_opts o;
    tm_study_result r;
    opts(&o, full, sizeof full, "kfull", 600, 1, 1.8);
    run_ok(&o, &r);

    snprintf(killed, sizeof killed, "%s/killed", root);
    const char *drv = driver();
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        execl(drv, drv, "--out", killed, "--trials", "600", "--threads", "2", "--sleep-us",
              "4000", "--fail-above", "1.8", "--quiet", (char *)NULL);
        _exit(127);
    }
    char p[1100];
    snprintf(p, sizeof p, "%s/trials.csv", killed);
    double waited = 0;
    while (count_lines(p) < 80 && waited < 30) {
        usleep(2000);
        waited += 0.002;
    }
    kill(pid, SIGKILL);
    int status = 0;
    waitpid(pid, &status, 0);
    assert_true(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL);
    size_t rows = count_lines(p);
    if (rows < 80 || rows >= 601)
        fail_msg("killed the driver with %zu lines in trials.csv (wanted a partial study)", rows);
    snprintf(p, sizeof p, "%s/summary.json", killed);
    assert_false(tu_exists(p));

    int rc = tu_system("'%s' --out '%s' --trials 600 --threads 3 --fail-above 1.8 --resume "
                       ">'%s/resume.txt' 2>&1", drv, killed, root);
    assert_int_equal(rc, 3); /* some trials fail by design */
    assert_same_summary(full, killed);
    assert_same_file(full, killed, "failures.csv");
    assert_clean_journal(killed, 600);
    snprintf(p, sizeof p, "%s/resume.txt", root);
    char *out = tu_slurp(p);
    assert_non_null(strstr(out, "resumed "));
    assert_null(strstr(out, "resumed 0 "));
    free(out);
}

/* ------------------------------------------------------------------ the output directory */

typedef struct {
    mc_synth_opts o;
    tm_status s;
    tm_error e;
} bg_study;

static void *bg_run(void *arg)
{
    bg_study *b = arg;
    tm_study_result r;
    b->s = mc_synth_run(&b->o, &r, &b->e);
    return NULL;
}

/* Another study's directory is refused unless resume or force; force removes the study's
 * files (its own and the extra patterns) and nothing else; a journal that is a link is never
 * written through; a running study holds the directory's lock. */
static void test_directory_rules(void **state)
{
    (void)state;
    char d[512], p[1100];
    mc_synth_opts o;
    tm_study_result r;
    tm_error e;
    opts(&o, d, sizeof d, "dir", 40, 2, INFINITY);
    run_ok(&o, &r);
    char *before = file_in(d, "summary.json");
    snprintf(p, sizeof p, "%s/.terramc.lock", d);
    assert_false(tu_exists(p)); /* released (and removed) by tm_study_free */
    /* the same directory again, without resume: refused, nothing touched */
    o.seed = 8;
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "already holds the files of a study (study.json, trials.csv, failures.csv, ...)"));
    char *after = file_in(d, "summary.json");
    assert_string_equal(before, after);
    free(after);
    assert_false(tu_exists(p));
    /* force: the study's files go, others stay; the extra patterns count as the study's */
    tu_system("echo mine > '%s/notes.txt' && echo old > '%s/x_hist.png' && echo old > '%s/.summary.json.AbC123'", d, d, d);
    static const char *const extra[] = {"*_hist.png", NULL};
    o.extra_files = extra;
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL); /* x_hist.png alone would do */
    o.force = 1;
    run_ok(&o, &r);
    after = file_in(d, "summary.json");
    assert_string_not_equal(before, after); /* seed 8 */
    free(after);
    free(before);
    char *notes = file_in(d, "notes.txt");
    assert_string_equal(notes, "mine\n");
    free(notes);
    snprintf(p, sizeof p, "%s/x_hist.png", d);
    assert_false(tu_exists(p));
    snprintf(p, sizeof p, "%s/.summary.json.AbC123", d);
    assert_false(tu_exists(p)); /* an interrupted atomic write's temporary */
    o.force = 0;
    o.extra_files = NULL;

    /* a link in place of a journal: refused; force removes the link, not its target */
    char l[512];
    opts(&o, l, sizeof l, "link", 20, 1, INFINITY);
    tu_system("mkdir '%s' && echo victim > '%s/victim.txt' && ln -s ../victim.txt '%s/trials.csv'", l, root, l);
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL);
    o.resume = 1;
    tu_system("cp '%s/study.json' '%s/'", d, l);
    o.seed = 8;
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "is a symbolic link"));
    o.resume = 0;
    o.force = 1;
    run_ok(&o, &r);
    char *v = file_in(root, "victim.txt");
    assert_string_equal(v, "victim\n");
    free(v);
    struct stat sb;
    snprintf(p, sizeof p, "%s/trials.csv", l);
    assert_int_equal(lstat(p, &sb), 0);
    assert_true(S_ISREG(sb.st_mode));
    assert_clean_journal(l, 20);

    /* the lock: a second study on a running study's directory is refused, naming the pid */
    char k[512];
    bg_study b;
    opts(&b.o, k, sizeof k, "locked", 400, 1, INFINITY);
    b.o.sleep_us = 5000;
    pthread_t t;
    assert_int_equal(pthread_create(&t, NULL, bg_run, &b), 0);
    snprintf(p, sizeof p, "%s/trials.csv", k);
    for (int i = 0; i < 2000 && count_lines(p) < 2; i++)
        usleep(5000);
    opts(&o, k, sizeof k, "locked", 400, 2, INFINITY);
    o.resume = 1;
    assert_int_equal(mc_synth_run(&o, &r, &e), TM_EINVAL);
    char want[128];
    snprintf(want, sizeof want, "is in use by another study (pid %ld holds", (long)getpid());
    if (!strstr(e.message, want))
        fail_msg("'%s' lacks '%s'", e.message, want);
    assert_int_equal(pthread_join(t, NULL), 0);
    assert_int_equal(b.s, TM_OK);
    assert_clean_journal(k, 400); /* no row of the refused study */
    run_ok(&o, &r);               /* released: the resume finds a complete study */
    assert_int_equal(r.resumed, 400);
}

/* Results that cannot fit in the memory the process may use: TM_ENOMEM before anything is
 * written; with target_ci at the checkpoint that cannot fit (the journals stay resumable). In a
 * child with RLIMIT_AS = 1 GiB (not under ASan, whose shadow memory needs the address space). */
static void test_memory_refused(void **state)
{
    (void)state;
#if defined(__SANITIZE_ADDRESS__)
    skip();
#else
    char d1[512], d2[512];
    mc_synth_opts o1, o2;
    opts(&o1, d1, sizeof d1, "mem1", 100000000, 1, INFINITY); /* 57 bytes x 1e8 > 1 GiB */
    opts(&o2, d2, sizeof d2, "mem2", 1000000000, 1, INFINITY);
    o2.target_ci = 1e-9;
    o2.batch = 50000000; /* the first checkpoint: 2.9 GB */
    pid_t pid = fork();
    assert_true(pid >= 0);
    if (pid == 0) {
        struct rlimit rl = {1UL << 30, 1UL << 30};
        if (setrlimit(RLIMIT_AS, &rl) != 0)
            _exit(10);
        tm_study_result r;
        tm_error e;
        if (mc_synth_run(&o1, &r, &e) != TM_ENOMEM || !strstr(e.message, "out of memory: the results of 100000000 trials"))
            _exit(11);
        if (mc_synth_run(&o2, &r, &e) != TM_ENOMEM || !strstr(e.message, "checkpoint at 50000000 trials"))
            _exit(12);
        _exit(0);
    }
    int status = 0;
    waitpid(pid, &status, 0);
    assert_true(WIFEXITED(status));
    assert_int_equal(WEXITSTATUS(status), 0);
    assert_false(tu_exists(d1)); /* refused before anything was written */
    char p[1100];
    snprintf(p, sizeof p, "%s/study.json", d2);
    assert_true(tu_exists(p)); /* a target-ci study that started: resumable */
    snprintf(p, sizeof p, "%s/summary.json", d2);
    assert_false(tu_exists(p));
#endif
}

/* A disk that fills while the journals grow (tests/enospc_shim.so under the driver, three
 * threads): exit 1, "No space left on device", the journals end at a complete row, and the
 * resume gives the summary of an uninterrupted study. */
static void test_disk_full_journal(void **state)
{
    (void)state;
    char full[512], d[512], shim[512];
    mc_synth_opts o;
    tm_study_result r;
    opts(&o, full, sizeof full, "dfull", 600, 1, 1.8);
    run_ok(&o, &r);
    snprintf(d, sizeof d, "%s/diskfull", root);
    snprintf(shim, sizeof shim, "%s/tests/enospc_shim.so", tu_build());
    if (!tu_exists(shim))
        fail_msg("%s not built", shim);
    int rc = tu_system("ASAN_OPTIONS=verify_asan_link_order=0:$ASAN_OPTIONS LD_PRELOAD='%s' TM_ENOSPC_AFTER=20000 "
                       "'%s' --out '%s' --trials 600 --threads 3 --fail-above 1.8 --quiet 2>'%s/df.txt'",
                       shim, driver(), d, root);
    assert_int_equal(rc, 1);
    char *msg = file_in(root, "df.txt");
    assert_non_null(strstr(msg, "No space left on device"));
    free(msg);
    char p[1100];
    snprintf(p, sizeof p, "%s/trials.csv", d);
    size_t rows = count_lines(p);
    print_message("the disk filled after %zu rows\n", rows ? rows - 1 : 0);
    assert_true(rows > 10 && rows < 601);
    char *t = file_in(d, "trials.csv");
    assert_true(t[strlen(t) - 1] == '\n'); /* no torn row */
    free(t);
    rc = tu_system("'%s' --out '%s' --trials 600 --threads 2 --fail-above 1.8 --resume --quiet", driver(), d);
    assert_int_equal(rc, 3);
    assert_same_summary(full, d);
    assert_same_file(full, d, "failures.csv");
    assert_clean_journal(d, 600);
}

static void test_target_ci(void **state)
{
    (void)state;
    char d1[512], d3[512], dr[512];
    mc_synth_opts o;
    tm_study_result r1, r3, rr;
    opts(&o, d1, sizeof d1, "ci1", 100000, 1, 1.9);
    o.target_ci = 0.04;
    o.batch = 50;
    run_ok(&o, &r1);
    opts(&o, d3, sizeof d3, "ci3", 100000, 3, 1.9);
    o.target_ci = 0.04;
    o.batch = 50;
    run_ok(&o, &r3);
    assert_true(r1.target_reached);
    assert_true(r1.trials < 100000 && r1.trials >= 50);
    assert_true(r1.trials % 50 == 0 || r1.trials > 500);
    assert_true(r1.ci_rel < 0.04);
    assert_int_equal(r1.trials, r3.trials);
    assert_same_summary(d1, d3);
    char *s = file_in(d1, "summary.json");
    assert_non_null(strstr(s, "\"target_ci\""));
    assert_non_null(strstr(s, "\"reached\":\ttrue"));
    free(s);
    size_t rows;
    free(sorted_lines(d1, "trials.csv", &rows));
    assert_int_equal(rows, r1.trials + 1);

    /* the limit wins when the target cannot be reached */
    char dl[512];
    opts(&o, dl, sizeof dl, "cilimit", 120, 1, INFINITY);
    o.target_ci = 1e-6;
    o.batch = 50;
    run_ok(&o, &rr);
    assert_int_equal(rr.trials, 120);
    assert_false(rr.target_reached);

    /* resume of a target-ci study cut short: the same stopping point and summary */
    opts(&o, dr, sizeof dr, "cires", 100000, 2, 1.9);
    make_crashed(d1, dr, r1.trials / 3, 0);
    o.target_ci = 0.04;
    o.batch = 50;
    o.resume = 1;
    run_ok(&o, &rr);
    assert_int_equal(rr.trials, r1.trials);
    assert_same_summary(d1, dr);
}

static void test_progress(void **state)
{
    (void)state;
    char d[512];
    mc_synth_opts o;
    tm_study_result r;
    FILE *f = tmpfile();
    assert_non_null(f);
    opts(&o, d, sizeof d, "prog", 200, 1, 1.8);
    o.quiet = 0;
    o.progress = f;
    run_ok(&o, &r);
    rewind(f);
    char buf[4096] = "";
    size_t n = fread(buf, 1, sizeof buf - 1, f);
    buf[n] = '\0';
    fclose(f);
    assert_non_null(strstr(buf, "trials 200/200 (100%)"));
    assert_non_null(strstr(buf, "trials/s"));
    assert_non_null(strstr(buf, "failed"));
    assert_null(strchr(buf, '\r')); /* not a terminal: plain lines */
    assert_true(buf[n - 1] == '\n');

    f = tmpfile();
    opts(&o, d, sizeof d, "quiet", 50, 1, INFINITY);
    o.quiet = 1;
    o.progress = f;
    run_ok(&o, &r);
    assert_int_equal(ftell(f), 0);
    fclose(f);
}

/* ------------------------------------------------------------------ MPI */

static int have_mpirun(void)
{
    return tu_system("command -v mpirun >/dev/null 2>&1") == 0;
}

/* mpirun ... mc_driver ARGS, stdout/stderr into root/mpi.txt. */
static int mpirun(int np, const char *args)
{
    return tu_system("mpirun %s --oversubscribe --bind-to none -np %d '%s' %s >'%s/mpi.txt' "
                     "2>&1", getuid() == 0 ? "--allow-run-as-root" : "", np, driver(), args,
                     root);
}

/* mpirun, and its output in the failure message when the exit status is not `want`. */
static void mpirun_expect(int np, const char *args, int want)
{
    int rc = mpirun(np, args);
    if (rc != want) {
        char p[1100];
        snprintf(p, sizeof p, "%s/mpi.txt", root);
        char *out = tu_slurp(p);
        print_error("%s\n", out ? out : "");
        free(out);
        fail_msg("mpirun -np %d %s exited %d, expected %d", np, args, rc, want);
    }
}

static void test_mpi(void **state)
{
    (void)state;
    if (!tm_mpi_available()) {
        print_message("test_mpi skipped: the library was built with MPI=0\n");
        skip();
    }
    if (!have_mpirun()) {
        print_message("test_mpi skipped: mpirun is not installed\n");
        skip();
    }
    /* In an ASan build, LeakSanitizer reports OpenMPI's own allocations (made by MCA modules
     * that are unloaded at MPI_Finalize, so no suppression can name them): leak checking is
     * off for the mpirun runs only; the in-process studies above check the engine's leaks. */
    /* OpenMPI in a container without network: shared memory only, no CMA single copy (an
     * environment that already sets these wins) */
    setenv("OMPI_MCA_btl", "self,vader", 0);
    setenv("OMPI_MCA_btl_vader_single_copy_mechanism", "none", 0);
    const char *asan = getenv("ASAN_OPTIONS");
    char *saved = asan ? strdup(asan) : NULL;
    char opt[1024];
    snprintf(opt, sizeof opt, "%s%sdetect_leaks=0", asan ? asan : "", asan && *asan ? ":" : "");
    setenv("ASAN_OPTIONS", opt, 1);

    char ref[512], m1[512], m2[512], m2t[512], args[1024];
    mc_synth_opts o;
    tm_study_result r;
    opts(&o, ref, sizeof ref, "mref", 300, 2, 1.8);
    run_ok(&o, &r);

    snprintf(m1, sizeof m1, "%s/mpi1", root);
    snprintf(args, sizeof args, "--out '%s' --trials 300 --threads 1 --fail-above 1.8", m1);
    mpirun_expect(1, args, 3);
    assert_same_summary(ref, m1);
    assert_same_file(ref, m1, "failures.csv");

    snprintf(m2, sizeof m2, "%s/mpi2", root);
    snprintf(args, sizeof args, "--out '%s' --trials 300 --threads 1 --fail-above 1.8", m2);
    mpirun_expect(2, args, 3);
    assert_same_summary(ref, m2);
    assert_same_file(ref, m2, "failures.csv");
    assert_clean_journal(m2, 300);
    char *s = file_in(m2, "summary.json");
    assert_non_null(strstr(s, "\"ranks\":\t2,"));
    free(s);
    snprintf(args, sizeof args, "%s/mpi.txt", root);
    s = tu_slurp(args);
    assert_non_null(strstr(s, "ranks 2 threads 1"));
    free(s);

    /* two ranks of two threads, all trials ok: exit 0 */
    snprintf(m2t, sizeof m2t, "%s/mpi2t", root);
    snprintf(args, sizeof args, "--out '%s' --trials 300 --threads 2", m2t);
    mpirun_expect(2, args, 0);
    char reft[512];
    opts(&o, reft, sizeof reft, "mreft", 300, 1, INFINITY);
    run_ok(&o, &r);
    assert_same_summary(reft, m2t);

    /* target-ci over two ranks stops where one thread stops */
    char c1[512], c2[512];
    opts(&o, c1, sizeof c1, "mci1", 100000, 1, INFINITY);
    o.target_ci = 0.04;
    o.batch = 50;
    run_ok(&o, &r);
    snprintf(c2, sizeof c2, "%s/mci2", root);
    snprintf(args, sizeof args, "--out '%s' --trials 100000 --threads 2 --target-ci 0.04 "
             "--batch 50", c2);
    mpirun_expect(2, args, 0);
    assert_same_summary(c1, c2);

    /* resume under MPI after a simulated crash */
    char cr[512];
    snprintf(cr, sizeof cr, "%s/mcrash", root);
    make_crashed(ref, cr, 100, 0);
    snprintf(args, sizeof args, "--out '%s' --trials 300 --threads 1 --fail-above 1.8 --resume",
             cr);
    mpirun_expect(2, args, 3);
    assert_same_summary(ref, cr);
    assert_clean_journal(cr, 300);

    /* a refused resume under MPI: every rank agrees on exit status 2 */
    snprintf(args, sizeof args, "--out '%s' --trials 300 --resume --seed 5", cr);
    mpirun_expect(2, args, 2);
    if (saved)
        setenv("ASAN_OPTIONS", saved, 1);
    else
        unsetenv("ASAN_OPTIONS");
    free(saved);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_dist_parse),
        cmocka_unit_test(test_dist_draws),
        cmocka_unit_test(test_quantiles),
        cmocka_unit_test(test_sample_stats),
        cmocka_unit_test(test_wilson),
        cmocka_unit_test(test_criteria),
        cmocka_unit_test(test_config_errors),
        cmocka_unit_test(test_threads_identical),
        cmocka_unit_test(test_failure_isolation),
        cmocka_unit_test(test_resume_simulated),
        cmocka_unit_test(test_resume_refused),
        cmocka_unit_test(test_resume_after_kill),
        cmocka_unit_test(test_directory_rules),
        cmocka_unit_test(test_memory_refused),
        cmocka_unit_test(test_disk_full_journal),
        cmocka_unit_test(test_target_ci),
        cmocka_unit_test(test_progress),
        cmocka_unit_test(test_mpi),
    };
    return cmocka_run_group_tests_name("montecarlo", tests, setup, teardown);
}
