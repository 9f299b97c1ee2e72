/*
 * test_cli.c — the terramc command line: help and version, JSON output, the classify round
 * trip, OpenCRG export. The bad-input cases of issue #2 (one message naming the value, exit
 * status 2, no output file created or truncated) live in the catalogue:
 * tests/badinput/road.cases and classify.cases (tests/test_badinput.c).
 */
#include "testutil.h"

#include <cjson/cJSON.h>

#include "terramc/terrain.h"

static char dir[256];
static char bin[512];

static int setup(void **state)
{
    (void)state;
    tu_cli_open(dir, sizeof dir, bin, sizeof bin);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    tu_cli_close(dir);
    return 0;
}

/* Run terramc with args; stdout and stderr go to files in dir. Returns the exit status. */
static int run(const char *args)
{
    return tu_cli_run(bin, dir, args);
}

static char *read_in_dir(const char *name)
{
    return tu_slurp_in(dir, name);
}

static cJSON *stdout_json(void)
{
    char *s = read_in_dir("out.txt");
    assert_non_null(s);
    cJSON *j = cJSON_Parse(s);
    if (!j)
        fail_msg("stdout is not JSON: %s", s);
    free(s);
    return j;
}

static double jnum(const cJSON *j, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(j, key);
    if (!cJSON_IsNumber(v))
        fail_msg("JSON key %s missing or not a number", key);
    return v->valuedouble;
}

static void test_help_and_version(void **state)
{
    (void)state;
    assert_int_equal(run("--help"), 0);
    char *s = read_in_dir("out.txt");
    assert_non_null(strstr(s, "road"));
    free(s);
    assert_int_equal(run("help road"), 0);
    s = read_in_dir("out.txt");
    assert_non_null(strstr(s, "--band"));
    assert_non_null(strstr(s, "--gauge"));
    free(s);
    assert_int_equal(run("road --help"), 0);
    assert_int_equal(run("help classify"), 0);
    assert_int_equal(run("--version"), 0);
    s = read_in_dir("out.txt");
    assert_non_null(strstr(s, TM_VERSION_STRING));
    free(s);
    assert_int_equal(run("frobnicate"), 2);
}

static void test_road_json_keys(void **state)
{
    (void)state;
    assert_int_equal(run("road --class B --length 400 --dx 0.05 --seed 3 --json"), 0);
    cJSON *j = stdout_json();
    const char *keys[] = {"gd0_target", "gd0_fit", "waviness_fit", "error_pct", "rms_m",
                          "rms_target_m", "iri_m_per_km", "samples", "seed"};
    for (size_t i = 0; i < sizeof keys / sizeof *keys; i++)
        (void)jnum(j, keys[i]);
    const cJSON *cls = cJSON_GetObjectItemCaseSensitive(j, "class_fit");
    assert_true(cJSON_IsString(cls));
    assert_string_equal(cls->valuestring, "B");
    assert_double_equal(jnum(j, "gd0_target"), 64e-6, 1e-15);
    assert_double_equal(jnum(j, "seed"), 3, 0);
    assert_double_equal(jnum(j, "samples"), 8001, 0);
    assert_true(jnum(j, "iri_m_per_km") > 0.0);
    cJSON_Delete(j);
}

/* A profile written and read back through classify gives the same fit. */
static void test_classify_round_trip(void **state)
{
    (void)state;
    char cmd[1024];
    snprintf(cmd, sizeof cmd, "road --class E --length 400 --seed 11 -o '%s/p.csv' --psd '%s/psd.csv' --json", dir, dir);
    assert_int_equal(run(cmd), 0);
    cJSON *a = stdout_json();
    snprintf(cmd, sizeof cmd, "classify '%s/p.csv' --json", dir);
    assert_int_equal(run(cmd), 0);
    cJSON *b = stdout_json();
    double g1 = jnum(a, "gd0_fit"), g2 = jnum(b, "gd0_fit");
    assert_double_equal(g2, g1, 1e-9 * g1);
    assert_double_equal(jnum(b, "waviness_fit"), jnum(a, "waviness_fit"), 1e-9);
    assert_double_equal(jnum(b, "rms_m"), jnum(a, "rms_m"), 1e-12);
    assert_double_equal(jnum(b, "iri_m_per_km"), jnum(a, "iri_m_per_km"), 1e-9);
    assert_string_equal(cJSON_GetObjectItem(b, "class_fit")->valuestring, "E");
    /* and with an explicit spacing and column */
    snprintf(cmd, sizeof cmd, "classify '%s/p.csv' --column z_m --x-column x_m --json", dir);
    assert_int_equal(run(cmd), 0);
    cJSON *c = stdout_json();
    assert_double_equal(jnum(c, "gd0_fit"), g1, 1e-9 * g1);
    cJSON_Delete(a);
    cJSON_Delete(b);
    cJSON_Delete(c);
    /* the PSD file: header and the target inside the band */
    char *psd = read_in_dir("psd.csv");
    assert_non_null(psd);
    assert_true(strncmp(psd, "n_cycles_per_m,gd_estimated_m3,gd_target_m3\n", 44) == 0);
    free(psd);
    char *csv = read_in_dir("p.csv");
    assert_true(strncmp(csv, "x_m,z_m\n", 8) == 0);
    free(csv);
}

static void test_tracks_time_and_field(void **state)
{
    (void)state;
    char cmd[1024];
    snprintf(cmd, sizeof cmd, "road --class C --length 50 --gauge 1.14 -o '%s/t.csv'", dir);
    assert_int_equal(run(cmd), 0);
    char *s = read_in_dir("t.csv");
    assert_true(strncmp(s, "x_m,z_left_m,z_right_m\n", 23) == 0);
    free(s);
    snprintf(cmd, sizeof cmd, "road --class C --length 50 --speed 1.5 -o '%s/time.csv' --psd '%s/tpsd.csv'", dir, dir);
    assert_int_equal(run(cmd), 0);
    s = read_in_dir("time.csv");
    assert_true(strncmp(s, "t_s,z_m\n", 8) == 0);
    free(s);
    s = read_in_dir("tpsd.csv");
    assert_true(strncmp(s, "f_hz,", 5) == 0);
    free(s);
    snprintf(cmd, sizeof cmd, "road --class D --length 20 --width 4 --dx 0.1 -o '%s/f.crg' --json", dir);
    assert_int_equal(run(cmd), 0);
    snprintf(cmd, sizeof cmd, "%s/f.crg", dir);
    tm_crg *crg = NULL;
    tm_error e;
    assert_int_equal(tm_crg_read(cmd, &crg, &e), TM_OK);
    const tm_grid *g = tm_crg_grid(crg);
    assert_int_equal(g->nx, 201);
    assert_int_equal(g->ny, 41);
    tm_crg_free(crg);
    /* tracks cut from a field */
    snprintf(cmd, sizeof cmd, "road --class D --length 20 --width 4 --dx 0.1 --gauge 1.14 -o '%s/ft.csv'", dir);
    assert_int_equal(run(cmd), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_help_and_version),
        cmocka_unit_test(test_road_json_keys),
        cmocka_unit_test(test_classify_round_trip),
        cmocka_unit_test(test_tracks_time_and_field),
    };
    return cmocka_run_group_tests_name("command line", tests, setup, teardown);
}
