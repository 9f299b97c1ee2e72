/*
 * test_crg.c — OpenCRG text export/import (terrain/crg.c, docs/road.md §6) and bilinear grid
 * sampling (terrain/grid.c).
 *
 * Checks: tm_grid_sample is exact at nodes, exact for bilinear functions, clamps to the
 * edges, handles nx == 1 / ny == 1; tm_crg_write produces the docs/road.md §6 layout line by line
 * (blocks, keys, #:LRFI, channel names and order, $$$$, 10-character fields, at most 8 per
 * 80-character record as the ASAM OpenCRG format requires), the documented number format
 * and its precision (|error| <= 5e-8 m for |z| < 10 m); a write that fails leaves no file
 * and never touches an existing one; tm_crg_read reads the files back and rejects malformed
 * ones with TM_EFORMAT naming the line.
 */
#include "testutil.h"

#include "terramc/terrain.h"

#include <dirent.h>

#define QUANT 5e-8   /* documented rounding bound of "%.7f" */

/* |a - b| <= tol, printing both values on failure (cmocka 1.1 has no double assert). */
#define assert_near(a, b, tol) near_((a), (b), (tol), #a, __FILE__, __LINE__)
static void near_(double a, double b, double tol, const char *what, const char *file, int line)
{
    if (!(fabs(a - b) <= tol))
        fail_msg("%s:%d: %s = %.17g, expected %.17g within %g", file, line, what, a, b, tol);
}

/* ------------------------------------------------------------------ helpers */

static void write_text(const char *path, const char *text)
{
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(fwrite(text, 1, strlen(text), f), strlen(text));
    assert_int_equal(fclose(f), 0);
}

/* Number of directory entries other than "." and "..". */
static int dir_entries(const char *dir)
{
    DIR *d = opendir(dir);
    assert_non_null(d);
    int n = 0;
    struct dirent *e;
    while ((e = readdir(d)) != NULL)
        if (strcmp(e->d_name, ".") != 0 && strcmp(e->d_name, "..") != 0)
            n++;
    closedir(d);
    return n;
}

static void rm_dir(const char *dir)
{
    assert_int_equal(tu_system("rm -rf '%s'", dir), 0);
}

/* Split text into lines (in place); returns the count. Lines end with '\n'. */
static size_t split_lines(char *text, char **lines, size_t max)
{
    size_t n = 0;
    char *p = text;
    while (*p && n < max) {
        char *nl = strchr(p, '\n');
        assert_non_null(nl); /* every line, the last too, ends with '\n' */
        *nl = '\0';
        lines[n++] = p;
        p = nl + 1;
    }
    return n;
}

/* Fill a grid with random heights of a few mm plus chosen edge cases. */
static void fill_random(double *z, size_t n, uint64_t seed)
{
    tm_rng rng;
    tm_rng_init(&rng, seed, 0, TM_STREAM_USER);
    for (size_t i = 0; i < n; i++)
        z[i] = 0.1 * (tm_rng_uniform(&rng) - 0.5);
}

/* ------------------------------------------------------------------ tm_grid_sample */

static double bilin(double x, double v)
{
    return 0.25 - 0.5 * x + 0.75 * v + 0.125 * x * v;
}

static void test_grid_sample_nodes_and_bilinear(void **state)
{
    (void)state;
    enum { NX = 5, NY = 4 };
    double z[NX * NY];
    tm_grid g = {NX, NY, 0.5, 0.25, 1.0, -0.375, z};
    for (size_t ix = 0; ix < NX; ix++)
        for (size_t iy = 0; iy < NY; iy++)
            z[ix * NY + iy] = (double)(ix * 10 + iy) + 0.125;
    /* Exact (bit for bit) at every node. */
    for (size_t ix = 0; ix < NX; ix++)
        for (size_t iy = 0; iy < NY; iy++)
            assert_true(tm_grid_sample(&g, g.x0 + (double)ix * g.dx, g.v0 + (double)iy * g.dy) ==
                        z[ix * NY + iy]);
    /* Midpoints: mean of the two or four neighbours. */
    assert_near(tm_grid_sample(&g, 1.25, -0.375), 0.5 * (z[0] + z[NY]), 1e-12);
    assert_near(tm_grid_sample(&g, 1.0, -0.25), 0.5 * (z[0] + z[1]), 1e-12);
    assert_near(tm_grid_sample(&g, 1.25, -0.25),
                        0.25 * (z[0] + z[1] + z[NY] + z[NY + 1]), 1e-12);
    /* A bilinear function is reproduced exactly everywhere inside. */
    for (size_t ix = 0; ix < NX; ix++)
        for (size_t iy = 0; iy < NY; iy++)
            z[ix * NY + iy] = bilin(g.x0 + (double)ix * g.dx, g.v0 + (double)iy * g.dy);
    tm_rng rng;
    tm_rng_init(&rng, 7, 0, TM_STREAM_USER);
    for (int k = 0; k < 1000; k++) {
        double x = g.x0 + tm_rng_uniform(&rng) * (NX - 1) * g.dx;
        double v = g.v0 + tm_rng_uniform(&rng) * (NY - 1) * g.dy;
        assert_near(tm_grid_sample(&g, x, v), bilin(x, v), 1e-12);
    }
}

static void test_grid_sample_clamp(void **state)
{
    (void)state;
    double z[6] = {1, 2, 3, 4, 5, 6}; /* nx 2, ny 3 */
    tm_grid g = {2, 3, 1.0, 0.5, 0.0, 0.0, z};
    assert_near(tm_grid_sample(&g, -5.0, -5.0), 1.0, 0.0);
    assert_near(tm_grid_sample(&g, -5.0, 5.0), 3.0, 0.0);
    assert_near(tm_grid_sample(&g, 5.0, -5.0), 4.0, 0.0);
    assert_near(tm_grid_sample(&g, 5.0, 5.0), 6.0, 0.0);
    assert_near(tm_grid_sample(&g, 0.5, -1.0), 2.5, 1e-15);  /* along the right edge */
    assert_near(tm_grid_sample(&g, 7.0, 0.25), 4.5, 1e-15);  /* beyond the end */
    assert_near(tm_grid_sample(&g, -INFINITY, INFINITY), 3.0, 0.0);
    assert_true(isnan(tm_grid_sample(&g, NAN, 0.0)));
    assert_true(isnan(tm_grid_sample(NULL, 0.0, 0.0)));
    tm_grid bad = g;
    bad.dx = 0.0;
    assert_true(isnan(tm_grid_sample(&bad, 0.0, 0.0)));
}

static void test_grid_sample_degenerate(void **state)
{
    (void)state;
    double row[3] = {1.0, 3.0, 7.0};
    tm_grid g1 = {1, 3, 0.0, 1.0, 0.0, 0.0, row};  /* nx == 1: dx unused */
    assert_near(tm_grid_sample(&g1, 123.0, 0.5), 2.0, 1e-15);
    assert_near(tm_grid_sample(&g1, -4.0, 1.5), 5.0, 1e-15);
    assert_near(tm_grid_sample(&g1, 0.0, 9.0), 7.0, 0.0);
    tm_grid g2 = {3, 1, 1.0, 0.0, 0.0, 0.0, row};  /* ny == 1: dy unused */
    assert_near(tm_grid_sample(&g2, 1.25, 99.0), 4.0, 1e-15);
    double one = 4.5;
    tm_grid g3 = {1, 1, 0.0, 0.0, 0.0, 0.0, &one};
    assert_near(tm_grid_sample(&g3, -1.0, 1.0), 4.5, 0.0);
    /* A missing neighbour with weight zero does not spoil a node or an edge hit. */
    double zn[4] = {1.0, NAN, 2.0, NAN};  /* nx 2, ny 2: the left column is missing */
    tm_grid g4 = {2, 2, 1.0, 1.0, 0.0, 0.0, zn};
    assert_near(tm_grid_sample(&g4, 0.0, 0.0), 1.0, 0.0);
    assert_near(tm_grid_sample(&g4, 0.5, -3.0), 1.5, 1e-15);
    assert_true(isnan(tm_grid_sample(&g4, 0.5, 0.5)));
}

/* ------------------------------------------------------------------ write / read back */

enum { RNX = 37, RNY = 5 };

static void make_test_grid(double *z, tm_grid *g)
{
    fill_random(z, RNX * RNY, 42);
    z[3] = -0.0111111111;
    z[4] = -0.0000000251;
    z[7] = 1.4999999;
    z[8] = -1.5;
    z[9] = 1.5123456789;
    z[10] = -1.4987654321;
    z[12] = NAN;
    z[13] = 9.87654321;
    z[14] = -9.87654321;
    z[15] = 0.0;
    z[16] = -0.0;
    tm_grid t = {RNX, RNY, 0.05, 0.25, 2.5, -0.5, z};
    *g = t;
}

static void test_crg_roundtrip(void **state)
{
    (void)state;
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/road.crg", dir);
    double z[RNX * RNY];
    tm_grid g;
    make_test_grid(z, &g);
    tm_error err;
    assert_int_equal(tm_crg_write(path, &g, "class C\nseed 42", &err), TM_OK);
    assert_int_equal(dir_entries(dir), 1);

    tm_crg *crg = NULL;
    tm_status st = tm_crg_read(path, &crg, &err);
    if (st != TM_OK)
        fail_msg("%s", err.message);
    const tm_grid *r = tm_crg_grid(crg);
    assert_non_null(r);
    assert_int_equal(r->nx, RNX);
    assert_int_equal(r->ny, RNY);
    assert_true(r->dx == g.dx);
    assert_true(r->dy == g.dy);
    assert_true(r->x0 == g.x0);
    assert_true(r->v0 == g.v0);
    for (size_t i = 0; i < RNX * RNY; i++) {
        if (isnan(z[i])) {
            assert_true(isnan(r->z[i]));
            continue;
        }
        if (fabs(r->z[i] - z[i]) > QUANT * (1 + 1e-9))
            fail_msg("z[%zu] = %.12g read back as %.12g", i, z[i], r->z[i]);
    }
    /* Sampling the read grid at a node gives the stored value. */
    assert_near(tm_grid_sample(r, 2.5 + 0.05, -0.5 + 0.25), r->z[RNY + 1], 0.0);
    tm_crg_free(crg);
    tm_crg_free(NULL);
    assert_null(tm_crg_grid(NULL));
    rm_dir(dir);
}

static void test_crg_text_layout(void **state)
{
    (void)state;
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/road.crg", dir);
    double z[RNX * RNY];
    tm_grid g;
    make_test_grid(z, &g);
    assert_int_equal(tm_crg_write(path, &g, "class C road\nseed 42\n", NULL), TM_OK);
    char *text = tu_slurp(path);
    assert_non_null(text);
    char *lines[256] = {NULL};
    size_t n = split_lines(text, lines, 256);
    assert_true(n > 20);
    size_t i = 0;

    /* $CT: the comment lines, then the terramc line, then "$". */
    assert_string_equal(lines[i++], "$CT");
    assert_string_equal(lines[i++], "class C road");
    assert_string_equal(lines[i++], "seed 42");
    assert_non_null(strstr(lines[i++], "written by terramc"));
    assert_string_equal(lines[i++], "$");

    /* $ROAD_CRG: six KEY = value lines with exact values. */
    assert_string_equal(lines[i++], "$ROAD_CRG");
    static const char *keys[6] = {
        "REFERENCE_LINE_START_U", "REFERENCE_LINE_END_U", "REFERENCE_LINE_INCREMENT",
        "LONG_SECTION_V_RIGHT", "LONG_SECTION_V_LEFT", "LONG_SECTION_V_INCREMENT"};
    double want[6] = {2.5, 2.5 + 36 * 0.05, 0.05, -0.5, -0.5 + 4 * 0.25, 0.25};
    for (int k = 0; k < 6; k++) {
        char prefix[64];
        snprintf(prefix, sizeof prefix, "%s = ", keys[k]);
        assert_memory_equal(lines[i], prefix, strlen(prefix));
        char *end;
        double v = strtod(lines[i] + strlen(prefix), &end);
        assert_true(*end == '\0');
        assert_true(v == want[k]);
        i++;
    }
    assert_string_equal(lines[i++], "$");

    /* $KD_Definition: #:LRFI, channels 1..N from v_right to v_left. */
    assert_string_equal(lines[i++], "$KD_Definition");
    assert_string_equal(lines[i++], "#:LRFI");
    for (int k = 1; k <= RNY; k++) {
        char want_ch[64];
        snprintf(want_ch, sizeof want_ch, "D:long section %d,m", k);
        assert_string_equal(lines[i++], want_ch);
    }
    assert_string_equal(lines[i++], "$");
    assert_string_equal(lines[i++], "$$$$");

    /* Header records stay within OpenCRG's 72 characters. */
    for (size_t k = 0; k < i; k++)
        assert_true(strlen(lines[k]) <= 72);

    /* Data: one row per u step, N fields of exactly 10 characters. */
    assert_int_equal(n - i, RNX);
    for (size_t ix = 0; ix < RNX; ix++) {
        const char *row = lines[i + ix];
        assert_int_equal(strlen(row), RNY * 10);
        for (size_t iy = 0; iy < RNY; iy++) {
            char field[11];
            memcpy(field, row + iy * 10, 10);
            field[10] = '\0';
            double zi = z[ix * RNY + iy];
            if (isnan(zi)) {
                assert_string_equal(field, " *missing*");
                continue;
            }
            char *end;
            double v = strtod(field, &end);
            assert_true(*end == '\0');
            assert_true(fabs(v - zi) <= QUANT * (1 + 1e-9));
            assert_true(field[0] == ' ' || field[0] == '-');
        }
    }
    /* The values docs/road.md §6 shows: "0.0000000-0.0111111" style, 7 decimals. */
    assert_memory_equal(lines[i] + 30, "-0.0111111", 10);
    assert_memory_equal(lines[i + 1] + 30, "-1.5000000", 10);
    assert_memory_equal(lines[i + 2] + 30, " 9.8765432", 10);
    assert_memory_equal(lines[i + 3] + 0, " 0.0000000", 10);
    free(text);
    rm_dir(dir);
}

static void test_crg_wraps_wide_rows(void **state)
{
    (void)state;
    enum { NX = 3, NY = 17 };
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/wide.crg", dir);
    double z[NX * NY];
    fill_random(z, NX * NY, 3);
    tm_grid g = {NX, NY, 0.1, 0.2, 0.0, -1.6, z};
    assert_int_equal(tm_crg_write(path, &g, NULL, NULL), TM_OK);
    char *text = tu_slurp(path);
    assert_non_null(text);
    char *lines[128] = {NULL};
    size_t n = split_lines(text, lines, 128);
    size_t i = 0;
    while (i < n && strcmp(lines[i], "$$$$") != 0)
        i++;
    assert_true(i < n);
    i++;
    /* 17 values: records of 8 + 8 + 1 fields (80, 80, 10 characters) per u step. */
    assert_int_equal(n - i, NX * 3);
    for (size_t ix = 0; ix < NX; ix++) {
        assert_int_equal(strlen(lines[i + 3 * ix]), 80);
        assert_int_equal(strlen(lines[i + 3 * ix + 1]), 80);
        assert_int_equal(strlen(lines[i + 3 * ix + 2]), 10);
    }
    free(text);
    tm_crg *crg;
    tm_error err;
    if (tm_crg_read(path, &crg, &err) != TM_OK)
        fail_msg("%s", err.message);
    const tm_grid *r = tm_crg_grid(crg);
    assert_int_equal(r->nx, NX);
    assert_int_equal(r->ny, NY);
    for (size_t k = 0; k < NX * NY; k++)
        assert_true(fabs(r->z[k] - z[k]) <= QUANT * (1 + 1e-9));
    tm_crg_free(crg);
    rm_dir(dir);
}

static void test_crg_number_format(void **state)
{
    (void)state;
    /* Each value with the field it must give and the rounding bound of that field. */
    static const struct {
        double z;
        const char *field;
        double bound;
    } cases[] = {
        {0.0, " 0.0000000", 5e-8},
        {-0.0111111, "-0.0111111", 5e-8},
        {0.123456789, " 0.1234568", 5e-8},
        {1.5, " 1.5000000", 5e-8},
        {-1.5, "-1.5000000", 5e-8},
        {-9.99999994, "-9.9999999", 5e-8},
        {-9.99999996, "-10.000000", 5e-7},
        {12.5, "12.5000000", 5e-8},
        {-12.5, "-12.500000", 5e-7},
        {-12345.678, "-12345.678", 5e-4},
        {9999999999.0, "9999999999", 0.5},
        {1.0e12, "1.0000e+12", 5e7},
        {-3.0e15, "-3.000e+15", 5e11},
    };
    enum { NC = sizeof cases / sizeof cases[0] };
    double z[2 * NC];
    for (size_t k = 0; k < NC; k++) {
        z[k] = cases[k].z;
        z[NC + k] = NAN;
    }
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/f.crg", dir);
    /* nx 2, ny NC: row 0 holds the cases, row 1 is all missing. */
    tm_grid g = {2, NC, 1.0, 0.5, 0.0, 0.0, z};
    tm_error err;
    assert_int_equal(tm_crg_write(path, &g, NULL, &err), TM_OK);
    char *text = tu_slurp(path);
    assert_non_null(text);
    const char *data = strstr(text, "$$$$\n");
    assert_non_null(data);
    data += 5;
    const char *p = data;
    for (size_t k = 0; k < NC; k++) {
        if (k > 0 && k % 8 == 0)
            p++; /* '\n' between the records of one row */
        if (memcmp(p, cases[k].field, 10) != 0)
            fail_msg("%.12g written as '%.10s', expected '%s'", cases[k].z, p, cases[k].field);
        p += 10;
    }
    free(text);
    tm_crg *crg;
    assert_int_equal(tm_crg_read(path, &crg, &err), TM_OK);
    const tm_grid *r = tm_crg_grid(crg);
    for (size_t k = 0; k < NC; k++) {
        assert_true(fabs(r->z[k] - cases[k].z) <= cases[k].bound * (1 + 1e-9));
        assert_true(isnan(r->z[NC + k]));
    }
    tm_crg_free(crg);
    rm_dir(dir);
}

static void test_crg_comment_lines(void **state)
{
    (void)state;
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/c.crg", dir);
    double z[4] = {0.0, 0.001, 0.002, 0.003};
    tm_grid g = {2, 2, 1.0, 1.0, 0.0, -0.5, z};
    char comment[512];
    char longline[201];
    memset(longline, 'a', 200);
    longline[200] = '\0';
    for (int k = 9; k < 200; k += 10)
        longline[k] = ' ';
    snprintf(comment, sizeof comment, "first\r\nsecond\r$ROAD_CRG\n\n$\n%s\n%s", longline,
             "x_\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9"
             "\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9"
             "\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9"
             "\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9\xc3\xa9");
    tm_error err;
    assert_int_equal(tm_crg_write(path, &g, comment, &err), TM_OK);
    char *text = tu_slurp(path);
    assert_non_null(text);
    char *lines[64] = {NULL};
    size_t n = split_lines(text, lines, 64);
    assert_true(n > 6);
    assert_string_equal(lines[0], "$CT");
    assert_string_equal(lines[1], "first");
    assert_string_equal(lines[2], "second");
    assert_string_equal(lines[3], " $ROAD_CRG"); /* would close $CT: indented */
    assert_string_equal(lines[4], "");
    assert_string_equal(lines[5], " $");
    size_t i = 6;
    size_t total = 0;
    while (i < n && strstr(lines[i], "written by terramc") == NULL) {
        assert_true(strlen(lines[i]) <= 72);
        /* No UTF-8 sequence is cut: a line never starts with a continuation byte. */
        assert_true(((unsigned char)lines[i][0] & 0xC0) != 0x80);
        total += strlen(lines[i]);
        i++;
    }
    assert_true(i < n);
    assert_true(total >= 200 - 20 + 2 + 80); /* the long lines survive, blanks at breaks dropped */
    free(text);
    tm_crg *crg;
    if (tm_crg_read(path, &crg, &err) != TM_OK)
        fail_msg("%s", err.message);
    assert_int_equal(tm_crg_grid(crg)->nx, 2);
    tm_crg_free(crg);
    rm_dir(dir);
}

/* ------------------------------------------------------------------ failed writes */

static void test_crg_unwritable_path(void **state)
{
    (void)state;
    double z[4] = {0};
    tm_grid g = {2, 2, 1.0, 1.0, 0.0, 0.0, z};
    tm_error err;
    assert_int_equal(tm_crg_write("/nonexistent/dir/x.crg", &g, NULL, &err), TM_EIO);
    assert_int_equal(err.status, TM_EIO);
    assert_non_null(strstr(err.message, "/nonexistent/dir/x.crg"));
    assert_false(tu_exists("/nonexistent/dir/x.crg"));
}

static void test_crg_failed_write_keeps_old_file(void **state)
{
    (void)state;
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/road.crg", dir);
    double z[RNX * RNY];
    tm_grid g;
    make_test_grid(z, &g);
    tm_error err;
    assert_int_equal(tm_crg_write(path, &g, "old", &err), TM_OK);
    char *before = tu_slurp(path);
    assert_non_null(before);

    /* Refused before anything is opened. */
    assert_int_equal(tm_crg_write(path, NULL, "new", &err), TM_EINVAL);
    tm_grid bad = g;
    bad.z = NULL;
    assert_int_equal(tm_crg_write(path, &bad, "new", &err), TM_EINVAL);
    bad = g;
    bad.nx = 1;
    assert_int_equal(tm_crg_write(path, &bad, "new", &err), TM_EINVAL);
    bad = g;
    bad.ny = 1;
    assert_int_equal(tm_crg_write(path, &bad, "new", &err), TM_EINVAL);
    bad = g;
    bad.dx = 0.0;
    assert_int_equal(tm_crg_write(path, &bad, "new", &err), TM_EINVAL);
    bad = g;
    bad.dy = NAN;
    assert_int_equal(tm_crg_write(path, &bad, "new", &err), TM_EINVAL);
    bad = g;
    bad.x0 = INFINITY;
    assert_int_equal(tm_crg_write(path, &bad, "new", &err), TM_EINVAL);
    assert_int_equal(tm_crg_write("", &g, "new", &err), TM_EINVAL);

    /* Fails half way (an infinite height in the last row): the temporary is removed. */
    double z2[RNX * RNY];
    memcpy(z2, z, sizeof z2);
    z2[RNX * RNY - 2] = -INFINITY;
    bad = g;
    bad.z = z2;
    assert_int_equal(tm_crg_write(path, &bad, "new", &err), TM_EINVAL);
    assert_non_null(strstr(err.message, "infinite"));

    char *after = tu_slurp(path);
    assert_non_null(after);
    assert_string_equal(before, after);
    assert_int_equal(dir_entries(dir), 1); /* no temporary left behind */
    free(before);
    free(after);
    rm_dir(dir);
}

/* ------------------------------------------------------------------ malformed files */

/* A valid file, one line per entry (line k+1 of the file is base[k]). */
static const char *const base[] = {
    "$CT",                                   /* 1 */
    "hand-written test file",                /* 2 */
    "$",                                     /* 3 */
    "$ROAD_CRG",                             /* 4 */
    "REFERENCE_LINE_START_U = 0",            /* 5 */
    "REFERENCE_LINE_END_U = 0.3",            /* 6 */
    "REFERENCE_LINE_INCREMENT = 0.1",        /* 7 */
    "LONG_SECTION_V_RIGHT = -0.25",          /* 8 */
    "LONG_SECTION_V_LEFT = 0.25",            /* 9 */
    "LONG_SECTION_V_INCREMENT = 0.25",       /* 10 */
    "$",                                     /* 11 */
    "$KD_Definition",                        /* 12 */
    "#:LRFI",                                /* 13 */
    "D:long section 1,m",                    /* 14 */
    "D:long section 2,m",                    /* 15 */
    "D:long section 3,m",                    /* 16 */
    "$",                                     /* 17 */
    "$$$$",                                  /* 18 */
    " 0.0000000 0.0100000-0.0111111",        /* 19 */
    " 0.0200000 *missing* 0.0300000",        /* 20 */
    "-1.5000000 1.5000000 0.0000000",        /* 21 */
    " 0.0400000 0.0500000 0.0600000",        /* 22 */
};
enum { NBASE = sizeof base / sizeof base[0] };

enum { OP_NONE, OP_REPLACE, OP_DELETE, OP_INSERT };

typedef struct mutation {
    int op;
    int line;           /* 1-based line of base */
    const char *text;   /* replacement or inserted line */
    const char *needle; /* expected in the message */
} mutation;

static char *build(const mutation *m, const char *eol)
{
    size_t cap = 4096;
    char *s = malloc(cap);
    assert_non_null(s);
    s[0] = '\0';
    for (int k = 1; k <= NBASE; k++) {
        const char *line = base[k - 1];
        if (m && m->line == k) {
            if (m->op == OP_DELETE)
                continue;
            if (m->op == OP_INSERT) {
                strcat(s, m->text);
                strcat(s, eol);
            }
            if (m->op == OP_REPLACE)
                line = m->text;
        }
        strcat(s, line);
        strcat(s, eol);
        assert_true(strlen(s) < cap - 200);
    }
    return s;
}

static void test_crg_read_valid_variants(void **state)
{
    (void)state;
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/in.crg", dir);
    tm_error err;
    tm_crg *crg;

    /* The base file, LF and CRLF. */
    static const char *const eols[2] = {"\n", "\r\n"};
    for (int e = 0; e < 2; e++) {
        char *text = build(NULL, eols[e]);
        write_text(path, text);
        free(text);
        if (tm_crg_read(path, &crg, &err) != TM_OK)
            fail_msg("%s", err.message);
        const tm_grid *g = tm_crg_grid(crg);
        assert_int_equal(g->nx, 4);  /* 0.3 / 0.1 = 2.9999999999999996 -> 3 steps */
        assert_int_equal(g->ny, 3);
        assert_true(g->x0 == 0.0 && g->v0 == -0.25 && g->dx == 0.1 && g->dy == 0.25);
        assert_near(g->z[2], -0.0111111, 0.0);
        assert_true(isnan(g->z[4]));
        assert_near(g->z[6], -1.5, 0.0);
        assert_near(g->z[11], 0.06, 0.0);
        tm_crg_free(crg);
    }

    /* Comments the format allows, keys in lower case, trailing empty lines. */
    const char *text =
        "* a comment line before the blocks\n"
        "$ROAD_CRG                 ! road parameters\n"
        "reference_line_start_u = 1.0   ! start\n"
        "REFERENCE_LINE_END_U     = 1.5\n"
        "* comment inside a block\n"
        "\n"
        "REFERENCE_LINE_INCREMENT = 0.5\n"
        "LONG_SECTION_V_RIGHT     = -1\n"
        "LONG_SECTION_V_LEFT      = 1\n"
        "LONG_SECTION_V_INCREMENT = 2\n"
        "$!******10********20\n"
        "$KD_DEFINITION\n"
        "#:LRFI                    ! formatted reals\n"
        "D:long section 1,m        ! right\n"
        "D:long section 2,m\n"
        "$\n"
        "$$$$   ! data follows\n"
        "      0.51   -0.5e-1\n"
        "        1.     -2.25\n"
        "\n"
        "   \n";
    write_text(path, text);
    if (tm_crg_read(path, &crg, &err) != TM_OK)
        fail_msg("%s", err.message);
    const tm_grid *g = tm_crg_grid(crg);
    assert_int_equal(g->nx, 2);
    assert_int_equal(g->ny, 2);
    assert_true(g->x0 == 1.0 && g->v0 == -1.0 && g->dx == 0.5 && g->dy == 2.0);
    assert_true(g->z[0] == 0.51 && g->z[1] == -0.05 && g->z[2] == 1.0 && g->z[3] == -2.25);
    tm_crg_free(crg);
    rm_dir(dir);
}

static void test_crg_read_malformed(void **state)
{
    (void)state;
    static const mutation cases[] = {
        /* data rows */
        {OP_DELETE, 22, NULL, "line 21"},                                  /* truncated */
        {OP_REPLACE, 22, " 0.0400000 0.0500000", "line 22"},               /* short row */
        {OP_REPLACE, 20, " 0.020000 *missing* 0.0300000", "line 20"},      /* 9-char field */
        {OP_REPLACE, 20, " 0.0200000 *missing* 0.0300000 ", "line 20"},    /* trailing blank */
        {OP_REPLACE, 21, "-1.5000000 1.50x0000 0.0000000", "line 21"},     /* bad number */
        {OP_REPLACE, 21, "-1.5000000       inf 0.0000000", "line 21"},     /* not finite */
        {OP_REPLACE, 21, "-1.5000000 1.5 00000 0.0000000", "line 21"},     /* inner blank */
        {OP_REPLACE, 21, "-1.5000000           0.0000000", "line 21"},     /* empty field */
        {OP_REPLACE, 21, "-1.5000000\t1.5000000 0.0000000", "line 21"},    /* tab */
        {OP_REPLACE, 21, "-1.5000000 **unused** 0.0000000", "line 21"},    /* other placeholder */
        {OP_INSERT, 21, "", "line 21"},                                    /* empty line inside */
        {OP_INSERT, 22, " 0.0400000 0.0500000 0.0600000", "line 23"},      /* one row too many */
        /* header end */
        {OP_DELETE, 18, NULL, "line 18"},                                  /* no $$$$ */
        {OP_REPLACE, 18, "$$$$x", "line 18"},
        {OP_DELETE, 17, NULL, "line 17"},                                  /* $KD not closed */
        /* $CT */
        {OP_DELETE, 3, NULL, "line 3"},                                    /* $CT not closed */
        /* $ROAD_CRG */
        {OP_DELETE, 7, NULL, "REFERENCE_LINE_INCREMENT"},                  /* missing key */
        {OP_REPLACE, 7, "REFERENCE_LINE_START_X = 0", "line 7"},           /* unknown key */
        {OP_REPLACE, 7, "REFERENCE_LINE_START_U = 0", "line 7"},           /* duplicate */
        {OP_REPLACE, 7, "REFERENCE_LINE_INCREMENT 0.1", "line 7"},         /* no '=' */
        {OP_REPLACE, 7, "REFERENCE_LINE_INCREMENT = 0.1x", "line 7"},      /* bad number */
        {OP_REPLACE, 7, "REFERENCE_LINE_INCREMENT = 0", "line 7"},         /* not > 0 */
        {OP_REPLACE, 7, "REFERENCE_LINE_INCREMENT = -0.1", "line 7"},
        {OP_REPLACE, 6, "REFERENCE_LINE_END_U = 0.35", "line 6"},          /* not whole */
        {OP_REPLACE, 6, "REFERENCE_LINE_END_U = -0.3", "line 6"},
        {OP_REPLACE, 9, "LONG_SECTION_V_LEFT = 0.5", "line 9"},            /* 4 != 3 channels */
        {OP_DELETE, 11, NULL, "line 11"},                                  /* $ROAD_CRG open */
        {OP_REPLACE, 4, "$ROAD_CRG_OPTS", "line 4"},                       /* other block */
        /* $KD_Definition */
        {OP_REPLACE, 13, "#:LRFD", "line 13"},                             /* other format */
        {OP_DELETE, 13, NULL, "#:LRFI"},                                   /* no format */
        {OP_REPLACE, 15, "D:long section 3,m", "line 15"},                 /* numbering */
        {OP_REPLACE, 15, "D:long section 2, m", "line 15"},                /* unit */
        {OP_REPLACE, 15, "D:reference line phi,rad", "line 15"},           /* other channel */
        {OP_INSERT, 14, "U:reference line u,m", "line 14"},
        {OP_DELETE, 16, NULL, "line 9"},                                   /* 3 sections, 2 ch */
        {OP_INSERT, 12, "$KD_Definition", "line 13"},                      /* unclosed, twice */
        {OP_REPLACE, 12, "  $KD_Definition", "line 12"},                   /* not column 1 */
        {OP_REPLACE, 2, "$", "line 3"},                                    /* stray "$" */
        {OP_INSERT, 4, "$CT", "line 4"},                                   /* block twice */
    };
    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/bad.crg", dir);
    for (size_t k = 0; k < sizeof cases / sizeof cases[0]; k++) {
        char *text = build(&cases[k], "\n");
        write_text(path, text);
        free(text);
        tm_crg *crg = (tm_crg *)&crg; /* must be reset to NULL */
        tm_error err;
        tm_error_clear(&err);
        tm_status st = tm_crg_read(path, &crg, &err);
        if (st != TM_EFORMAT || !strstr(err.message, cases[k].needle))
            fail_msg("case %zu (line %d): status %d, message '%s', expected TM_EFORMAT "
                     "naming '%s'", k, cases[k].line, (int)st, err.message, cases[k].needle);
        assert_null(crg);
        assert_non_null(strstr(err.message, path));
    }

    /* Empty file, a NUL byte, a missing file. */
    tm_crg *crg;
    tm_error err;
    write_text(path, "");
    assert_int_equal(tm_crg_read(path, &crg, &err), TM_EFORMAT);
    FILE *f = fopen(path, "wb");
    assert_non_null(f);
    fwrite("$CT\n\0\n$\n", 1, 8, f);
    fclose(f);
    assert_int_equal(tm_crg_read(path, &crg, &err), TM_EFORMAT);
    assert_non_null(strstr(err.message, "line 2"));
    /* sparse file over TM_CRG_MAX_BYTES: refused by its size, unread */
    f = fopen(path, "wb");
    assert_non_null(f);
    assert_int_equal(ftruncate(fileno(f), (off_t)TM_CRG_MAX_BYTES + 1), 0);
    fclose(f);
    assert_int_equal(tm_crg_read(path, &crg, &err), TM_ELIMIT);
    assert_non_null(strstr(err.message, "1 GiB"));
    /* a path that cannot be read, or is not a regular file, is bad input: TM_EINVAL, at once */
    snprintf(path, sizeof path, "%s/missing.crg", dir);
    assert_int_equal(tm_crg_read(path, &crg, &err), TM_EINVAL);
    assert_non_null(strstr(err.message, "missing.crg"));
    assert_int_equal(tm_crg_read(dir, &crg, &err), TM_EINVAL);
    assert_non_null(strstr(err.message, "a directory"));
    assert_int_equal(tm_crg_read("/dev/zero", &crg, &err), TM_EINVAL);
    assert_non_null(strstr(err.message, "character device"));
    snprintf(path, sizeof path, "%s/fifo.crg", dir);
    assert_int_equal(mkfifo(path, 0600), 0);
    assert_int_equal(tm_crg_read(path, &crg, &err), TM_EINVAL);
    assert_non_null(strstr(err.message, "a FIFO"));
    unlink(path);
    assert_int_equal(tm_crg_read(path, NULL, &err), TM_EINVAL);
    rm_dir(dir);
}

/* Outputs committed together (tm_atomic_commit_all, issue #16): when a rename fails (here the
 * third target became a directory after it was opened), the files renamed before it are put
 * back — the replaced one with its old contents, the new one removed — and no temporary is
 * left; when all succeed, all are there. tm_crg_write_fp writes the same bytes as
 * tm_crg_write; tm_atomic_check_path refuses unusable paths as bad input. */
static void test_atomic_commit_all(void **state)
{
    (void)state;
    char dir[64], a[128], b[128], c[128], one[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(a, sizeof a, "%s/a.crg", dir);
    snprintf(b, sizeof b, "%s/b.txt", dir);
    snprintf(c, sizeof c, "%s/c.txt", dir);
    snprintf(one, sizeof one, "%s/one.crg", dir);
    double z[RNX * RNY];
    tm_grid g;
    make_test_grid(z, &g);
    tm_error err;
    write_text(a, "old a\n");
    tm_atomic_file f[3];
    assert_int_equal(tm_atomic_open(&f[0], a, &err), TM_OK);
    assert_int_equal(tm_atomic_open(&f[1], b, &err), TM_OK);
    assert_int_equal(tm_atomic_open(&f[2], c, &err), TM_OK);
    assert_int_equal(tm_crg_write_fp(f[0].fp, a, &g, "together", &err), TM_OK);
    fputs("new b\n", f[1].fp);
    fputs("new c\n", f[2].fp);
    assert_int_equal(mkdir(c, 0700), 0);
    assert_int_equal(tm_atomic_commit_all(f, 3, &err), TM_EIO);
    assert_non_null(strstr(err.message, "c.txt"));
    char *back = tu_slurp(a);
    assert_string_equal(back, "old a\n");
    free(back);
    assert_false(tu_exists(b));
    assert_int_equal(dir_entries(dir), 2); /* a.crg and the directory c.txt: no temporaries */
    /* the path check says why before any work */
    assert_int_equal(tm_atomic_check_path(c, &err), TM_EINVAL);
    assert_non_null(strstr(err.message, "is a directory"));
    assert_int_equal(tm_atomic_check_path("/nonexistent/dir/x.crg", &err), TM_EINVAL);
    assert_int_equal(tm_atomic_check_path(a, &err), TM_OK);
    assert_int_equal(dir_entries(dir), 2);
    rmdir(c);
    /* all succeed: all there, the stream version byte for byte the file version */
    assert_int_equal(tm_atomic_open(&f[0], a, &err), TM_OK);
    assert_int_equal(tm_atomic_open(&f[1], b, &err), TM_OK);
    assert_int_equal(tm_crg_write_fp(f[0].fp, a, &g, "together", &err), TM_OK);
    fputs("new b\n", f[1].fp);
    assert_int_equal(tm_atomic_commit_all(f, 2, &err), TM_OK);
    assert_int_equal(tm_crg_write(one, &g, "together", &err), TM_OK);
    char *x = tu_slurp(a), *y = tu_slurp(one), *t = tu_slurp(b);
    assert_string_equal(x, y);
    assert_string_equal(t, "new b\n");
    free(x);
    free(y);
    free(t);
    assert_int_equal(dir_entries(dir), 3);
    rm_dir(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_grid_sample_nodes_and_bilinear),
        cmocka_unit_test(test_grid_sample_clamp),
        cmocka_unit_test(test_grid_sample_degenerate),
        cmocka_unit_test(test_crg_roundtrip),
        cmocka_unit_test(test_crg_text_layout),
        cmocka_unit_test(test_crg_wraps_wide_rows),
        cmocka_unit_test(test_crg_number_format),
        cmocka_unit_test(test_crg_comment_lines),
        cmocka_unit_test(test_crg_unwritable_path),
        cmocka_unit_test(test_crg_failed_write_keeps_old_file),
        cmocka_unit_test(test_crg_read_valid_variants),
        cmocka_unit_test(test_crg_read_malformed),
        cmocka_unit_test(test_atomic_commit_all),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
