/*
 * test_road.c — the ISO 8608 road generator: classes, validation, accuracy of the
 * synthesised spectrum (issue #2 acceptance), FFT = direct sum, reproducibility, tracks,
 * 2-D fields, Welch scaling; issue #16: the FFT size search, huge sizes refused at once,
 * constant and straight profiles named as such.
 */
#include "testutil.h"

#include <time.h>

#include "terramc/terrain.h"
#include "../terrain/fftw_util.h" /* tm__fft_size: internal, linked from libterramc.a */

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static tm_road_plan *make_plan(const tm_road_spec *s, size_t n, double dx)
{
    tm_road_plan *p = NULL;
    tm_error e;
    tm_status st = tm_road_plan_create(s, n, dx, &p, &e);
    if (st != TM_OK)
        fail_msg("plan: %s", e.message);
    return p;
}

static void spec_class(tm_road_spec *s, char cls)
{
    tm_road_spec_init(s);
    assert_int_equal(tm_iso8608_class(cls, &s->gd0, NULL, NULL), TM_OK);
}

/* ------------------------------------------------------------------ classes */

static void test_class_table(void **state)
{
    (void)state;
    const double mean[8] = {16e-6, 64e-6, 256e-6, 1024e-6, 4096e-6, 16384e-6, 65536e-6, 262144e-6};
    for (int k = 0; k < 8; k++) {
        double m, lo, hi;
        assert_int_equal(tm_iso8608_class((char)('A' + k), &m, &lo, &hi), TM_OK);
        assert_double_equal(m, mean[k], 1e-12);
        assert_double_equal(lo, k == 0 ? 0.0 : mean[k] / 2.0, 1e-12);
        if (k < 7)
            assert_double_equal(hi, mean[k] * 2.0, 1e-12);
        else
            assert_true(isinf(hi));
        assert_int_equal(tm_iso8608_classify(m), 'A' + k);
        if (k > 0) {
            /* bounds: the lower bound belongs to the class, just below it to the one before */
            assert_int_equal(tm_iso8608_classify(lo), 'A' + k);
            assert_int_equal(tm_iso8608_classify(lo * (1 - 1e-9)), 'A' + k - 1);
        }
    }
    assert_int_equal(tm_iso8608_class('b', NULL, NULL, NULL), TM_OK);
    assert_int_equal(tm_iso8608_class('I', NULL, NULL, NULL), TM_EINVAL);
    assert_int_equal(tm_iso8608_classify(0.0), '?');
    assert_int_equal(tm_iso8608_classify(NAN), '?');
    assert_int_equal(tm_iso8608_classify(1.0), 'H');
}

static void test_band_rms_targets(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'B');
    assert_double_equal(sqrt(tm_road_band_variance(&s)) * 1e3, 7.61, 0.005);
    spec_class(&s, 'E');
    assert_double_equal(sqrt(tm_road_band_variance(&s)) * 1e3, 60.9, 0.05);
    /* time domain, [T] eq. 18 */
    assert_double_equal(tm_road_time_psd(&s, 1.5, 0.15), tm_road_psd_target(&s, 0.1) / 1.5, 1e-15);
    s.waviness = 1.0; /* the w = 1 closed form is a logarithm */
    assert_double_equal(tm_road_band_variance(&s), s.gd0 * 0.1 * log(2.83 / 0.011), 1e-15);
}

/* ------------------------------------------------------------------ validation */

static void expect_bad(const tm_road_spec *s, size_t n, double dx, const char *needle)
{
    tm_error e;
    tm_road_plan *p = (tm_road_plan *)1;
    tm_status st = tm_road_plan_create(s, n, dx, &p, &e);
    assert_int_not_equal(st, TM_OK);
    assert_null(p);
    if (!strstr(e.message, needle))
        fail_msg("message '%s' lacks '%s'", e.message, needle);
}

static void test_spec_validation(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'B');
    s.gd0 = 0.0;
    expect_bad(&s, 100, 0.05, "gd0 = 0");
    s.gd0 = NAN;
    expect_bad(&s, 100, 0.05, "gd0 = nan");
    spec_class(&s, 'B');
    s.waviness = 0.0;
    expect_bad(&s, 100, 0.05, "(0, 10]");
    spec_class(&s, 'B');
    s.n1 = 0.0;
    expect_bad(&s, 100, 0.05, "n1 = 0");
    spec_class(&s, 'B');
    s.n1 = 3.0;
    expect_bad(&s, 100, 0.05, "> n1 = 3");
    spec_class(&s, 'B');
    expect_bad(&s, 100, 0.0, "dx = 0");
    expect_bad(&s, 100, 0.2, "largest valid dx");
    expect_bad(&s, 100, 0.2, "0.176678");
    s.method = TM_METHOD_FFT;
    s.jitter = 1;
    expect_bad(&s, 100, 0.05, "jitter");
    spec_class(&s, 'B');
    s.mem_limit = 1 << 20;
    expect_bad(&s, 1000000, 0.05, "memory limit");
    spec_class(&s, 'B');
    s.method = TM_METHOD_FFT;
    s.cells = 1000; /* dn = 0.002819: not on any FFT grid of dx = 0.05 */
    expect_bad(&s, 8001, 0.05, "FFT grid");
}

/* ------------------------------------------------------------------ accuracy */

/* Issue #2 acceptance: 32 seeds, 400 m at dx 0.05 m. */
static void accuracy_for_class(char cls)
{
    tm_road_spec s;
    spec_class(&s, cls);
    size_t n = 8001;
    double dx = 0.05;
    tm_road_plan *p = make_plan(&s, n, dx);
    double *z = malloc(n * sizeof *z);
    double sum_err = 0.0, max_err = 0.0, sum_rms = 0.0;
    for (uint64_t seed = 1; seed <= 32; seed++) {
        tm_error e;
        assert_int_equal(tm_road_generate(p, NULL, seed, 0, z, &e), TM_OK);
        tm_road_report r;
        assert_int_equal(tm_road_analyse(z, n, dx, &s, 1, 0, &r, NULL, NULL, &e), TM_OK);
        assert_int_equal(r.fit.cls, cls);
        sum_err += r.error_pct;
        if (r.error_pct > max_err)
            max_err = r.error_pct;
        sum_rms += r.rms;
    }
    double mean_err = sum_err / 32.0, mean_rms = sum_rms / 32.0;
    double rms_t = sqrt(tm_road_band_variance(&s));
    print_message("class %c: mean |error| %.2f %%, max %.2f %%, mean RMS %.4f mm (target %.4f mm)\n",
                  cls, mean_err, max_err, mean_rms * 1e3, rms_t * 1e3);
    assert_true(mean_err < 2.0);
    assert_true(max_err < 10.0);
    assert_true(fabs(mean_rms - rms_t) / rms_t < 0.02);
    free(z);
    tm_road_plan_free(p);
}

static void test_accuracy_class_B(void **state) { (void)state; accuracy_for_class('B'); }
static void test_accuracy_class_E(void **state) { (void)state; accuracy_for_class('E'); }

static void test_every_class_round_trips(void **state)
{
    (void)state;
    size_t n = 8001;
    double dx = 0.05;
    double *z = malloc(n * sizeof *z);
    for (char cls = 'A'; cls <= 'H'; cls++) {
        tm_road_spec s;
        spec_class(&s, cls);
        tm_road_plan *p = make_plan(&s, n, dx);
        tm_error e;
        assert_int_equal(tm_road_generate(p, NULL, 100 + (uint64_t)cls, 0, z, &e), TM_OK);
        tm_road_report r;
        assert_int_equal(tm_road_analyse(z, n, dx, &s, 1, 0, &r, NULL, NULL, &e), TM_OK);
        if (r.fit.cls != cls)
            fail_msg("class %c generated, %c fitted (gd0 %g)", cls, r.fit.cls, r.fit.gd0);
        tm_road_plan_free(p);
    }
    free(z);
}

/* ------------------------------------------------------------------ FFT = direct */

static void compare_methods(tm_road_spec s, size_t n, double dx, int tracks)
{
    s.method = TM_METHOD_DIRECT;
    tm_road_plan *pd = make_plan(&s, n, dx);
    s.method = TM_METHOD_FFT;
    tm_road_plan *pf = make_plan(&s, n, dx);
    assert_int_equal(tm_road_plan_method(pd), TM_METHOD_DIRECT);
    assert_int_equal(tm_road_plan_method(pf), TM_METHOD_FFT);
    assert_int_equal(tm_road_plan_cells(pd), tm_road_plan_cells(pf));
    double *a = malloc(n * sizeof *a), *b = malloc(n * sizeof *b);
    double *a2 = malloc(n * sizeof *a2), *b2 = malloc(n * sizeof *b2);
    tm_error e;
    if (tracks) {
        assert_int_equal(tm_road_generate_tracks(pd, NULL, 5, 0, a, a2, &e), TM_OK);
        assert_int_equal(tm_road_generate_tracks(pf, NULL, 5, 0, b, b2, &e), TM_OK);
    } else {
        assert_int_equal(tm_road_generate(pd, NULL, 5, 0, a, &e), TM_OK);
        assert_int_equal(tm_road_generate(pf, NULL, 5, 0, b, &e), TM_OK);
    }
    double rms = tm_rms(a, n), md = 0.0;
    for (size_t i = 0; i < n; i++) {
        md = fmax(md, fabs(a[i] - b[i]));
        if (tracks)
            md = fmax(md, fabs(a2[i] - b2[i]));
    }
    print_message("FFT vs direct (%zu samples, %zu cells, M = %zu%s): max |diff| = %.3g RMS\n", n,
                  tm_road_plan_cells(pf), tm_road_plan_fft_length(pf), tracks ? ", tracks" : "", md / rms);
    assert_true(md <= 1e-9 * rms);
    free(a);
    free(b);
    free(a2);
    free(b2);
    tm_road_plan_free(pd);
    tm_road_plan_free(pf);
}

static void test_fft_equals_direct(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'B');
    compare_methods(s, 8001, 0.05, 0); /* automatic cells: the FFT grid of the length */
    /* user cells that lie on a grid: dn = 0.0025, centres 0.01125 + k dn -> M = 16000 */
    s.n1 = 0.01;
    s.n2 = 2.81;
    s.cells = 1120;
    compare_methods(s, 20000, 0.05, 0); /* longer than M: the profile repeats */
    spec_class(&s, 'E');
    s.gauge = 1.14;
    compare_methods(s, 4001, 0.05, 1);
    /* automatic method picks the FFT on a grid */
    s.method = TM_METHOD_AUTO;
    tm_road_plan *p = make_plan(&s, 4001, 0.05);
    assert_int_equal(tm_road_plan_method(p), TM_METHOD_FFT);
    tm_road_plan_free(p);
}

/* ------------------------------------------------------------------ reproducibility */

static void test_same_seed_same_bytes(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'C');
    size_t n = 4001;
    for (int variant = 0; variant < 3; variant++) {
        if (variant == 1)
            s.jitter = 1;
        if (variant == 2)
            s.spacing = TM_SPACING_LOG;
        tm_road_plan *p = make_plan(&s, n, 0.05);
        double *a = malloc(n * 8), *b = malloc(n * 8), *c = malloc(n * 8), *d = malloc(n * 8);
        tm_error e;
        assert_int_equal(tm_road_generate(p, NULL, 42, 0, a, &e), TM_OK);
        assert_int_equal(tm_road_generate(p, NULL, 42, 0, b, &e), TM_OK);
        assert_int_equal(tm_road_generate(p, NULL, 43, 0, c, &e), TM_OK);
        assert_int_equal(tm_road_generate(p, NULL, 42, 1, d, &e), TM_OK);
        assert_memory_equal(a, b, n * 8);
        assert_true(memcmp(a, c, n * 8) != 0);
        assert_true(memcmp(a, d, n * 8) != 0);
        /* a second plan from the same spec gives the same bytes */
        tm_road_plan *q = make_plan(&s, n, 0.05);
        assert_int_equal(tm_road_generate(q, NULL, 42, 0, b, &e), TM_OK);
        assert_memory_equal(a, b, n * 8);
        tm_road_plan_free(q);
        free(a);
        free(b);
        free(c);
        free(d);
        tm_road_plan_free(p);
    }
}

/* Jittered and logarithmic cells: the mean square over seeds matches the expected
 * variance (for jitter: the band integral of Gd, in expectation). */
static void test_jitter_and_log_variance(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'D');
    size_t n = 4001;
    double *z = malloc(n * sizeof *z);
    for (int variant = 0; variant < 2; variant++) {
        if (variant == 0)
            s.jitter = 1;
        else {
            s.jitter = 0;
            s.spacing = TM_SPACING_LOG;
            s.cells = 256;
        }
        tm_road_plan *p = make_plan(&s, n, 0.05);
        assert_int_equal(tm_road_plan_method(p), TM_METHOD_DIRECT);
        double ms = 0.0;
        for (uint64_t seed = 1; seed <= 64; seed++) {
            tm_error e;
            assert_int_equal(tm_road_generate(p, NULL, seed, 0, z, &e), TM_OK);
            double r = tm_rms(z, n);
            ms += r * r / 64.0;
        }
        double target = variant == 0 ? tm_road_band_variance(&s) : tm_road_plan_variance(p);
        print_message("%s: mean square %.4g, expected %.4g\n", variant ? "log cells" : "jitter", ms, target);
        assert_true(fabs(ms - target) / target < 0.06);
        tm_road_plan_free(p);
    }
    free(z);
}

/* ------------------------------------------------------------------ tracks */

static void test_isotropic_coherence(void **state)
{
    (void)state;
    /* w = 2: gamma = beta K1(beta); K1(1) = 0.6019072302, K1(2) = 0.1398658818,
     * K1(0.1) = 9.853844780 (Abramowitz & Stegun Table 9.8) */
    double g = 1.0 / (2.0 * M_PI);
    assert_double_equal(tm_isotropic_coherence(2.0, g, 1.0), 0.6019072302, 1e-8);
    assert_double_equal(tm_isotropic_coherence(2.0, g, 2.0), 2.0 * 0.1398658818, 1e-8);
    assert_double_equal(tm_isotropic_coherence(2.0, g, 0.1), 0.1 * 9.853844780, 1e-8);
    /* w = 1: K_1/2 closed form gives gamma = exp(-beta) */
    for (double b = 0.01; b < 30.0; b *= 1.7)
        assert_double_equal(tm_isotropic_coherence(1.0, g, b), exp(-b), 1e-10 + 1e-8 * exp(-b));
    assert_double_equal(tm_isotropic_coherence(2.0, 1.14, 0.0), 1.0, 0.0);
    /* decreasing in beta */
    double prev = 1.0;
    for (double n = 0.01; n < 3.0; n *= 1.3) {
        double c = tm_isotropic_coherence(2.5, 1.14, n);
        assert_true(c <= prev && c >= 0.0);
        prev = c;
    }
}

static void test_tracks(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'C');
    s.gauge = 1.14;
    size_t n = 8001;
    double dx = 0.05;
    tm_road_plan *p = make_plan(&s, n, dx);
    double *l = malloc(n * 8), *r = malloc(n * 8), *z = malloc(n * 8);
    /* expected zero-lag correlation: sum sigma_k^2 gamma_k / sum sigma_k^2 */
    double num = 0.0, den = 0.0;
    for (size_t k = 0; k < tm_road_plan_cells(p); k++) {
        double sg;
        tm_road_plan_cell(p, k, NULL, NULL, &sg);
        num += sg * sg * tm_road_plan_coherence(p, k);
        den += sg * sg;
    }
    double rho_expected = num / den, slr = 0.0, sll = 0.0, srr = 0.0, err_l = 0.0, err_r = 0.0;
    for (uint64_t seed = 1; seed <= 16; seed++) {
        tm_error e;
        assert_int_equal(tm_road_generate_tracks(p, NULL, seed, 0, l, r, &e), TM_OK);
        assert_int_equal(tm_road_generate(p, NULL, seed, 0, z, &e), TM_OK);
        assert_memory_equal(l, z, n * 8); /* left track = the single profile */
        for (size_t i = 0; i < n; i++) {
            slr += l[i] * r[i];
            sll += l[i] * l[i];
            srr += r[i] * r[i];
        }
        tm_road_report rl, rr;
        assert_int_equal(tm_road_analyse(l, n, dx, &s, 1, 0, &rl, NULL, NULL, &e), TM_OK);
        assert_int_equal(tm_road_analyse(r, n, dx, &s, 1, 0, &rr, NULL, NULL, &e), TM_OK);
        err_l += rl.error_pct / 16.0;
        err_r += rr.error_pct / 16.0;
    }
    double rho = slr / sqrt(sll * srr);
    print_message("tracks: correlation %.3f (expected %.3f); fit error left %.2f %%, right %.2f %%\n",
                  rho, rho_expected, err_l, err_r);
    assert_true(rho_expected > 0.3 && rho_expected < 0.99);
    assert_true(fabs(rho - rho_expected) < 0.05);
    assert_true(err_l < 5.0 && err_r < 5.0);
    free(l);
    free(r);
    free(z);
    tm_road_plan_free(p);
}

/* ------------------------------------------------------------------ 2-D field */

static void test_field_sections(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'C');
    size_t nx = 2048, ny = 2048;
    double dx = 0.1, dy = 0.1;
    tm_field_plan *p = NULL;
    tm_error e;
    assert_int_equal(tm_field_plan_create(&s, nx, ny, dx, dy, &p, &e), TM_OK);
    double *z = malloc(nx * ny * 8), *sec = malloc((nx > ny ? nx : ny) * 8);
    double err_lon = 0.0, err_lat = 0.0, w_lon = 0.0, w_lat = 0.0;
    int count = 0;
    for (uint64_t seed = 1; seed <= 3; seed++) {
        assert_int_equal(tm_field_generate(p, NULL, seed, 0, z, &e), TM_OK);
        for (size_t k = 0; k < 4; k++) {
            size_t iy = k * ny / 4, ix = k * nx / 4;
            for (size_t i = 0; i < nx; i++)
                sec[i] = z[i * ny + iy];
            tm_road_report r;
            assert_int_equal(tm_road_analyse(sec, nx, dx, &s, 1, 0, &r, NULL, NULL, &e), TM_OK);
            err_lon += (r.fit.gd0 - s.gd0) / s.gd0 * 100.0;
            w_lon += r.fit.waviness;
            for (size_t j = 0; j < ny; j++)
                sec[j] = z[ix * ny + j];
            assert_int_equal(tm_road_analyse(sec, ny, dy, &s, 1, 0, &r, NULL, NULL, &e), TM_OK);
            err_lat += (r.fit.gd0 - s.gd0) / s.gd0 * 100.0;
            w_lat += r.fit.waviness;
            count++;
        }
    }
    err_lon /= count;
    err_lat /= count;
    print_message("2-D field: mean Gd(n0) error longitudinal %+.2f %% (w %.3f), lateral %+.2f %% (w %.3f)\n",
                  err_lon, w_lon / count, err_lat, w_lat / count);
    assert_true(fabs(err_lon) < 5.0);
    assert_true(fabs(err_lat) < 5.0);
    /* reproducible */
    double *z2 = malloc(nx * ny * 8);
    assert_int_equal(tm_field_generate(p, NULL, 3, 0, z2, &e), TM_OK);
    assert_memory_equal(z, z2, nx * ny * 8);
    free(z2);
    free(z);
    free(sec);
    tm_field_plan_free(p);
}

/* Regression: with dx != dy the ky Nyquist bin at kx = 0 lies exactly on k = K, where
 * rounding let it into the spectrum and the Hermitian fill wrote past the array (seen under
 * ASan with the trial grids 0.1 x 0.17 m). */
static void test_field_anisotropic_grid(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'B');
    size_t nx = 261, ny = 30;
    tm_field_plan *p = NULL;
    tm_error e;
    assert_int_equal(tm_field_plan_create(&s, nx, ny, 0.1, 0.17, &p, &e), TM_OK);
    double *z = malloc(nx * ny * sizeof *z);
    for (uint64_t seed = 1; seed <= 4; seed++) {
        assert_int_equal(tm_field_generate(p, NULL, seed, 0, z, &e), TM_OK);
        for (size_t i = 0; i < nx * ny; i++)
            assert_true(isfinite(z[i]));
    }
    free(z);
    tm_field_plan_free(p);
}

static void test_field_validation(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'C');
    tm_field_plan *p = NULL;
    tm_error e;
    assert_int_equal(tm_field_plan_create(&s, 100000, 100000, 0.05, 0.05, &p, &e), TM_ELIMIT);
    assert_non_null(strstr(e.message, "MiB"));
    /* the library names no command-line option (trial and run have no --max-memory); the
     * message ends so that a command can append how to raise the limit */
    assert_null(strstr(e.message, "--max-memory"));
    assert_non_null(strstr(e.message, "raise the memory limit"));
    assert_int_equal(tm_field_plan_create(&s, 100, 100, 0.05, 0.3, &p, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "largest valid dy"));
    assert_null(p);
}

/* ------------------------------------------------------------------ sizes (issue #16) */

static double seconds_now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

static int smooth7(size_t m)
{
    if (m == 0)
        return 0;
    static const size_t f[4] = {2, 3, 5, 7};
    for (int k = 0; k < 4; k++)
        while (m % f[k] == 0)
            m /= f[k];
    return m == 1;
}

/* The smallest 2^a 3^b 5^c 7^d >= n, against a linear search up to 30000, and for huge n a
 * 7-smooth result >= n found at once (the linear search took 66 s for n = 2e13). */
static void test_fft_size(void **state)
{
    (void)state;
    size_t expect = 30000; /* 2^4 3 5^4 */
    assert_true(smooth7(expect));
    for (size_t n = 30000; n-- > 0;) {
        if (smooth7(n))
            expect = n;
        if (n == 0)
            expect = 1;
        size_t got = tm__fft_size(n);
        if (got != expect)
            fail_msg("tm__fft_size(%zu) = %zu, expected %zu", n, got, expect);
    }
    const size_t big[] = {(size_t)2e13 + 1, (size_t)2e16 + 1, ((size_t)1 << 62) + 1,
                          ((size_t)1 << 63) + 1};
    double t0 = seconds_now();
    for (size_t k = 0; k < sizeof big / sizeof *big; k++) {
        size_t m = tm__fft_size(big[k]);
        assert_true(m >= big[k]);
        assert_true(smooth7(m));
    }
    assert_true(seconds_now() - t0 < 0.5);
    /* no 7-smooth number >= SIZE_MAX - 1 fits in a size_t */
    assert_int_equal(tm__fft_size(SIZE_MAX), 0);
}

/* Sizes far beyond the memory limit are refused before any FFT size or allocation. */
static void test_huge_sizes_refused_at_once(void **state)
{
    (void)state;
    tm_road_spec s;
    spec_class(&s, 'C');
    tm_road_plan *p = NULL;
    tm_field_plan *f = NULL;
    tm_error e;
    double t0 = seconds_now();
    assert_int_equal(tm_road_plan_create(&s, (size_t)2e13 + 1, 0.05, &p, &e), TM_ELIMIT);
    assert_non_null(strstr(e.message, "20000000000001 samples"));
    assert_non_null(strstr(e.message, "memory limit of 2048 MiB"));
    assert_null(strstr(e.message, "--max-memory"));
    assert_int_equal(tm_road_plan_create(&s, SIZE_MAX / 2, 0.05, &p, &e), TM_ELIMIT);
    assert_int_equal(tm_field_plan_create(&s, (size_t)1 << 40, (size_t)1 << 40, 0.05, 0.05, &f, &e),
                     TM_ELIMIT);
    assert_null(strstr(e.message, "--max-memory"));
    assert_true(seconds_now() - t0 < 0.5);
    assert_null(p);
    assert_null(f);
}

/* A constant profile is named constant, a straight ramp as having no power, not "too short". */
static void test_flat_profiles(void **state)
{
    (void)state;
    size_t n = 8001;
    double *z = malloc(n * sizeof *z);
    tm_road_spec band;
    tm_road_spec_init(&band);
    tm_road_report rep;
    tm_error e;
    for (size_t i = 0; i < n; i++)
        z[i] = 0.25;
    assert_int_equal(tm_road_analyse(z, n, 0.05, &band, 0, 0, &rep, NULL, NULL, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "constant"));
    assert_non_null(strstr(e.message, "zero variance"));
    for (size_t i = 0; i < n; i++)
        z[i] = 0.125 * (double)i; /* a slope of 2.5 exactly: every difference equal */
    assert_int_equal(tm_road_analyse(z, n, 0.05, &band, 0, 0, &rep, NULL, NULL, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "PSD is zero"));
    assert_null(strstr(e.message, "too short"));
    free(z);
}

/* ------------------------------------------------------------------ Welch */

static void test_welch_scaling(void **state)
{
    (void)state;
    /* a sine of amplitude a at a bin frequency: its power a^2/2 integrates back */
    size_t n = 16384, L = 1024;
    double dx = 0.05, a = 0.01, f0 = 37.0 / (L * dx);
    double *z = malloc(n * 8), freq[L / 2 + 1], psd[L / 2 + 1];
    for (size_t i = 0; i < n; i++)
        z[i] = a * sin(2 * M_PI * f0 * (double)i * dx + 0.3);
    for (int pw = 0; pw < 2; pw++) {
        size_t K;
        tm_error e;
        assert_int_equal(tm_psd_welch(z, n, dx, L, pw ? TM_WELCH_OVERLAP : 0.5, pw, freq, psd, &K, &e), TM_OK);
        double df = freq[1], total = 0.0;
        for (size_t k = 30; k < 45; k++)
            total += psd[k] * df;
        assert_double_equal(total, a * a / 2.0, a * a / 2.0 * 0.01);
        assert_int_equal(K, pw ? (n - 1 - L) / (L / 4) + 1 : (n - L) / (L / 2) + 1);
    }
    tm_error e;
    assert_int_equal(tm_psd_welch(z, n, dx, 4, 0.5, 0, freq, psd, NULL, &e), TM_EINVAL);
    assert_int_equal(tm_psd_welch(z, n, dx, L, 0.95, 0, freq, psd, NULL, &e), TM_EINVAL);
    free(z);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_class_table),
        cmocka_unit_test(test_band_rms_targets),
        cmocka_unit_test(test_spec_validation),
        cmocka_unit_test(test_accuracy_class_B),
        cmocka_unit_test(test_accuracy_class_E),
        cmocka_unit_test(test_every_class_round_trips),
        cmocka_unit_test(test_fft_equals_direct),
        cmocka_unit_test(test_same_seed_same_bytes),
        cmocka_unit_test(test_jitter_and_log_variance),
        cmocka_unit_test(test_isotropic_coherence),
        cmocka_unit_test(test_tracks),
        cmocka_unit_test(test_field_sections),
        cmocka_unit_test(test_field_anisotropic_grid),
        cmocka_unit_test(test_field_validation),
        cmocka_unit_test(test_welch_scaling),
        cmocka_unit_test(test_fft_size),
        cmocka_unit_test(test_huge_sizes_refused_at_once),
        cmocka_unit_test(test_flat_profiles),
    };
    return cmocka_run_group_tests_name("road generator", tests, NULL, NULL);
}
