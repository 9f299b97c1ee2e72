/*
 * test_profile_io.c — reading road profiles from CSV (terrain/profile_io.c).
 *
 * Checks: default and named columns, a single column with dx given, a UTF-8 BOM, CRLF and
 * trailing empty lines, quoted header names, a long file (array growth); and that every
 * bad input is refused with the right status and a message naming the file, the line and
 * the column: irregular spacing, non-increasing x, non-numeric and non-finite cells, wrong
 * column counts, empty lines inside the data, too few rows, unknown or ambiguous column
 * names, a missing file.
 */
#include "testutil.h"

#include "terramc/terrain.h"

#define assert_near(a, b, tol) near_((a), (b), (tol), #a, __FILE__, __LINE__)
static void near_(double a, double b, double tol, const char *what, const char *file, int line)
{
    if (!(fabs(a - b) <= tol))
        fail_msg("%s:%d: %s = %.17g, expected %.17g within %g", file, line, what, a, b, tol);
}

typedef struct fixture {
    char dir[64];
    char path[128];
} fixture;

static int setup(void **state)
{
    fixture *f = calloc(1, sizeof *f);
    if (!f)
        return -1;
    snprintf(f->dir, sizeof f->dir, "/tmp/terramc-test-XXXXXX");
    if (!mkdtemp(f->dir))
        return -1;
    snprintf(f->path, sizeof f->path, "%s/p.csv", f->dir);
    *state = f;
    return 0;
}

static int teardown(void **state)
{
    fixture *f = *state;
    char cmd[160];
    snprintf(cmd, sizeof cmd, "rm -rf '%s'", f->dir);
    int rc = system(cmd);
    free(f);
    return rc == 0 ? 0 : -1;
}

static const char *put(void **state, const char *text)
{
    fixture *f = *state;
    FILE *fp = fopen(f->path, "wb");
    assert_non_null(fp);
    assert_int_equal(fwrite(text, 1, strlen(text), fp), strlen(text));
    assert_int_equal(fclose(fp), 0);
    return f->path;
}

/* Read and expect success. */
static double *read_ok(const char *path, const char *xcol, const char *zcol, double dx,
                       size_t *n, double *dx_out)
{
    double *z = NULL;
    tm_error err;
    tm_status st = tm_profile_read_csv(path, xcol, zcol, dx, &z, n, dx_out, &err);
    if (st != TM_OK)
        fail_msg("unexpected failure: %s", err.message);
    assert_non_null(z);
    return z;
}

/* Read and expect status st with every needle in the message. */
static void read_bad(const char *path, const char *xcol, const char *zcol, double dx,
                     tm_status st, const char *n1, const char *n2)
{
    double *z = (double *)&z;
    size_t n = 99;
    tm_error err;
    tm_error_clear(&err);
    tm_status got = tm_profile_read_csv(path, xcol, zcol, dx, &z, &n, NULL, &err);
    if (got != st || (n1 && !strstr(err.message, n1)) || (n2 && !strstr(err.message, n2)))
        fail_msg("status %d, message '%s'; expected status %d naming '%s' and '%s'", (int)got,
                 err.message, (int)st, n1 ? n1 : "", n2 ? n2 : "");
    assert_null(z);
    assert_int_equal(n, 0);
    if (st != TM_EINVAL || strstr(err.message, "line"))
        assert_non_null(strstr(err.message, path));
}

/* ------------------------------------------------------------------ good files */

static void test_default_columns(void **state)
{
    const char *p = put(state, "x,z\n0,0.1\n0.5,0.2\n1.0,-0.3\n1.5,4e-3\n");
    size_t n;
    double dx;
    double *z = read_ok(p, NULL, NULL, 0.0, &n, &dx);
    assert_int_equal(n, 4);
    assert_near(dx, 0.5, 1e-15);
    assert_true(z[0] == 0.1 && z[1] == 0.2 && z[2] == -0.3 && z[3] == 4e-3);
    free(z);
}

static void test_named_columns(void **state)
{
    const char *p = put(state, "label, right , dist,left\n"
                               "a,1.0,10.0,-1\n"
                               "b,2.0,10.25,-2\n"
                               "c,3.0,10.5,-3\n");
    size_t n;
    double dx;
    double *z = read_ok(p, "dist", "left", 0.0, &n, &dx);
    assert_int_equal(n, 3);
    assert_near(dx, 0.25, 1e-15);
    assert_true(z[0] == -1 && z[1] == -2 && z[2] == -3);
    free(z);
    /* x named, z by default: the first column that is not x ("label" is text: refused). */
    read_bad(p, "dist", NULL, 0.0, TM_EFORMAT, "line 2", "'label'");
    z = read_ok(p, "dist", "right", 0.0, &n, NULL);
    assert_true(z[2] == 3.0);
    free(z);
}

static void test_single_column_with_dx(void **state)
{
    const char *p = put(state, "height\n0.001\n-0.002\n0.003\n");
    size_t n;
    double dx = -1.0;
    double *z = read_ok(p, NULL, NULL, 0.05, &n, &dx);
    assert_int_equal(n, 3);
    assert_true(dx == 0.05);
    assert_true(z[1] == -0.002);
    free(z);
    z = read_ok(p, NULL, "height", 0.05, &n, NULL);
    assert_int_equal(n, 3);
    free(z);
    /* Without dx the single column cannot supply x and z. */
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 1", "1 column");
}

static void test_dx_with_x_column(void **state)
{
    /* With dx given, z defaults to the first column and x (when named) is checked. */
    const char *p = put(state, "z,x\n1,0\n2,0.1\n3,0.2\n");
    size_t n;
    double dx;
    double *z = read_ok(p, NULL, NULL, 0.1, &n, &dx);
    assert_true(z[0] == 1 && z[2] == 3);
    free(z);
    z = read_ok(p, "x", NULL, 0.1, &n, &dx);
    assert_true(dx == 0.1 && z[0] == 1);
    free(z);
    read_bad(p, "x", NULL, 0.2, TM_EFORMAT, "line 3", "given step");
}

static void test_bom_crlf_quotes(void **state)
{
    const char *p = put(state, "\xEF\xBB\xBF\"x\" , \"z\"\r\n0 , 1\r\n 2,2 \r\n4,3\r\n\r\n\r\n");
    size_t n;
    double dx;
    double *z = read_ok(p, "x", "z", 0.0, &n, &dx);
    assert_int_equal(n, 3);
    assert_near(dx, 2.0, 0.0);
    assert_true(z[0] == 1 && z[1] == 2 && z[2] == 3);
    free(z);
}

static void test_long_file(void **state)
{
    fixture *f = *state;
    FILE *fp = fopen(f->path, "wb");
    assert_non_null(fp);
    fputs("s,z\n", fp);
    enum { N = 100003 };
    for (size_t i = 0; i < N; i++)
        fprintf(fp, "%.17g,%.17g\n", (double)i * 0.01, sin((double)i));
    fclose(fp);
    size_t n;
    double dx;
    double *z = read_ok(f->path, NULL, NULL, 0.0, &n, &dx);
    assert_int_equal(n, N);
    assert_near(dx, 0.01, 1e-15);
    assert_true(z[N - 1] == sin((double)(N - 1)));
    free(z);
}

/* ------------------------------------------------------------------ bad files */

static void test_irregular_spacing(void **state)
{
    /* The step into line 5 (x = 3.5) is 1.5 instead of about 1.1. */
    const char *p = put(state, "x,z\n0,0\n1,0\n2,0\n3.5,0\n4.5,0\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 5", "'x'");
    /* 1e-7 relative jitter is accepted, 1e-5 is not. */
    p = put(state, "x,z\n0,0\n1.0000001,1\n2,2\n");
    size_t n;
    double *z = read_ok(p, NULL, NULL, 0.0, &n, NULL);
    free(z);
    p = put(state, "x,z\n0,0\n1.00001,1\n2,2\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "1e-06");
}

static void test_non_increasing_x(void **state)
{
    const char *p = put(state, "x,z\n0,0\n1,0\n1,0\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 4", "increasing");
    p = put(state, "x,z\n0,0\n-1,0\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "increasing");
}

static void test_non_numeric(void **state)
{
    const char *p = put(state, "x,z\n0,0.1\n1,abc\n2,0.3\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "column 2 ('z')");
    p = put(state, "x,z\n0,0.1\n1,0.2x\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "'0.2x'");
    p = put(state, "x,z\n0,0.1\n1, \n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "column 2");
    p = put(state, "x,z\n0,0.1\n1,nan\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "finite");
    p = put(state, "x,z\n0,0.1\n1,1e999\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "column 2");
    p = put(state, "x,z\n0,0.1\n1 2,0.2\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "column 1 ('x')");
}

static void test_wrong_column_count(void **state)
{
    const char *p = put(state, "x,z\n0,0\n1,0,7\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "3 column");
    p = put(state, "x,z\n0,0\n1\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "1 column");
    p = put(state, "x,z\n0,0\n1,1,\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "has 2");
}

static void test_empty_line_inside(void **state)
{
    const char *p = put(state, "x,z\n0,0\n\n1,0\n2,0\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "line 4");
}

static void test_too_few_rows(void **state)
{
    const char *p = put(state, "x,z\n0,0\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "1 data row", "at least 2");
    p = put(state, "x,z\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "0 data row", "at least 2");
    p = put(state, "");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "empty", NULL);
    p = put(state, "\n0,1\n");
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 1", "header");
}

static void test_unknown_column(void **state)
{
    const char *p = put(state, "x,z\n0,0\n1,0\n");
    read_bad(p, "s", NULL, 0.0, TM_EINVAL, "'s'", "'x', 'z'");
    read_bad(p, NULL, "height", 0.0, TM_EINVAL, "'height'", "'x', 'z'");
    read_bad(p, "x", "x", 0.0, TM_EINVAL, "both", NULL);
    p = put(state, "x,z,z\n0,0,0\n1,0,0\n");
    read_bad(p, NULL, "z", 0.0, TM_EINVAL, "ambiguous", "columns 2 and 3");
}

static void test_bad_arguments(void **state)
{
    fixture *f = *state;
    char missing[200];
    snprintf(missing, sizeof missing, "%s/none.csv", f->dir);
    /* a path that cannot be read is bad input (TM_EINVAL), like anything that is not a
     * regular file: refused before a byte is read, so /dev/zero and a FIFO end at once */
    read_bad(missing, NULL, NULL, 0.0, TM_EINVAL, "none.csv", "No such file");
    read_bad(f->dir, NULL, NULL, 0.0, TM_EINVAL, "a directory", "regular file");
    read_bad("/dev/zero", NULL, NULL, 0.0, TM_EINVAL, "character device", "regular file");
    char fifo[220];
    snprintf(fifo, sizeof fifo, "%s/fifo.csv", f->dir);
    assert_int_equal(mkfifo(fifo, 0600), 0);
    read_bad(fifo, NULL, NULL, 0.0, TM_EINVAL, "a FIFO", NULL);
    /* a file over the size limit (sparse: no disk used) is refused without reading it */
    char big[220];
    snprintf(big, sizeof big, "%s/big.csv", f->dir);
    FILE *bf = fopen(big, "wb");
    assert_non_null(bf);
    assert_int_equal(ftruncate(fileno(bf), (off_t)TM_PROFILE_CSV_MAX_BYTES + 1), 0);
    fclose(bf);
    read_bad(big, NULL, NULL, 0.0, TM_ELIMIT, "1073741825 bytes", "1 GiB");
    const char *p = put(state, "x,z\n0,0\n1,0\n");
    read_bad(p, NULL, NULL, NAN, TM_EINVAL, "dx", NULL);
    read_bad(p, NULL, NULL, INFINITY, TM_EINVAL, "dx", NULL);
    size_t n;
    assert_int_equal(tm_profile_read_csv(p, NULL, NULL, 0.0, NULL, &n, NULL, NULL), TM_EINVAL);
    FILE *fp = fopen(p, "wb");
    assert_non_null(fp);
    fwrite("x,z\n0,0\n1,\0\n", 1, 12, fp);
    fclose(fp);
    read_bad(p, NULL, NULL, 0.0, TM_EFORMAT, "line 3", "NUL");
}

/* TM_PROFILE_CSV_MAX_ROWS rows are read; one more is refused naming the line. */
static void test_row_limit(void **state)
{
    fixture *f = *state;
    char p[220];
    snprintf(p, sizeof p, "%s/rows.csv", f->dir);
    FILE *fp = fopen(p, "wb");
    assert_non_null(fp);
    fputs("z\n", fp);
    for (size_t i = 0; i < TM_PROFILE_CSV_MAX_ROWS; i++)
        fputs(i % 2 ? "1\n" : "0\n", fp);
    assert_int_equal(fclose(fp), 0);
    double *z = NULL, dxo = 0.0;
    size_t n = 0;
    tm_error err;
    assert_int_equal(tm_profile_read_csv(p, NULL, NULL, 0.05, &z, &n, &dxo, &err), TM_OK);
    assert_int_equal(n, TM_PROFILE_CSV_MAX_ROWS);
    assert_double_equal(z[1], 1.0, 0.0);
    free(z);
    fp = fopen(p, "ab");
    fputs("0\n", fp);
    fclose(fp);
    read_bad(p, NULL, NULL, 0.05, TM_ELIMIT, "16777216 data rows", "line 16777218");
    unlink(p);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test_setup_teardown(test_default_columns, setup, teardown),
        cmocka_unit_test_setup_teardown(test_named_columns, setup, teardown),
        cmocka_unit_test_setup_teardown(test_single_column_with_dx, setup, teardown),
        cmocka_unit_test_setup_teardown(test_dx_with_x_column, setup, teardown),
        cmocka_unit_test_setup_teardown(test_bom_crlf_quotes, setup, teardown),
        cmocka_unit_test_setup_teardown(test_long_file, setup, teardown),
        cmocka_unit_test_setup_teardown(test_irregular_spacing, setup, teardown),
        cmocka_unit_test_setup_teardown(test_non_increasing_x, setup, teardown),
        cmocka_unit_test_setup_teardown(test_non_numeric, setup, teardown),
        cmocka_unit_test_setup_teardown(test_wrong_column_count, setup, teardown),
        cmocka_unit_test_setup_teardown(test_empty_line_inside, setup, teardown),
        cmocka_unit_test_setup_teardown(test_too_few_rows, setup, teardown),
        cmocka_unit_test_setup_teardown(test_unknown_column, setup, teardown),
        cmocka_unit_test_setup_teardown(test_bad_arguments, setup, teardown),
        cmocka_unit_test_setup_teardown(test_row_limit, setup, teardown),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
