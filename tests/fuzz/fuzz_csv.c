/*
 * fuzz_csv.c — the CSV profile reader as `terramc classify FILE.csv` uses it
 * (app/cmd_classify.c): tm_profile_read_csv with the height column "z_m", then with the
 * default columns, and the analysis classify runs on what was read (tm_road_analyse over the
 * default band cut at the profile's Nyquist frequency). Also the `--dx 0.05` form (heights
 * only, the spacing given).
 *
 * Input: the CSV file's bytes, written as profile.csv in the harness's directory.
 * Checks beyond memory safety: a successful read gives n >= 1 heights and a finite spacing
 * > 0; a failure carries a message.
 */
#include "fuzzutil.h"

#include "terramc/terrain.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>

/* Longest profile analysed (the analysis is O(n log n); the reader is what is fuzzed). */
#define ANALYSE_MAX 65536

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    return 0;
}

static void check_read(tm_status s, const tm_error *err, const double *z, size_t n, double dx)
{
    fz_check_error(s, err, "tm_profile_read_csv");
    if (s != TM_OK)
        return;
    if (!z || n < 1 || !isfinite(dx) || !(dx > 0.0)) {
        fprintf(stderr, "tm_profile_read_csv: TM_OK with z %p, n = %zu, dx = %g\n",
                (const void *)z, n, dx);
        abort();
    }
}

/* classify's analysis of a profile that was read. */
static void analyse(const double *z, size_t n, double dx)
{
    if (n > ANALYSE_MAX)
        return;
    tm_road_spec band;
    tm_road_spec_init(&band);
    if (band.n2 > 0.5 / dx)
        band.n2 = 0.5 / dx;
    if (!(band.n2 > band.n1))
        return; /* classify refuses this before analysing */
    tm_road_report rep;
    tm_error err;
    tm_status s = tm_road_analyse(z, n, dx, &band, 0, 0, &rep, NULL, NULL, &err);
    fz_check_error(s, &err, "tm_road_analyse");
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char path[4096];
    fz_write("profile.csv", data, size, path, sizeof path);
    double *z = NULL, dx = 0.0;
    size_t n = 0;
    tm_error err;
    /* classify: the column z_m when the file has one, else the default columns */
    tm_status s = tm_profile_read_csv(path, NULL, "z_m", 0.0, &z, &n, &dx, &err);
    fz_check_error(s, &err, "tm_profile_read_csv (z_m)");
    if (s != TM_OK) {
        z = NULL;
        s = tm_profile_read_csv(path, NULL, NULL, 0.0, &z, &n, &dx, &err);
    }
    check_read(s, &err, z, n, dx);
    if (s == TM_OK)
        analyse(z, n, dx);
    free(z);
    /* classify --dx 0.05: the heights of the first column, the spacing given */
    z = NULL;
    s = tm_profile_read_csv(path, NULL, NULL, 0.05, &z, &n, &dx, &err);
    check_read(s, &err, z, n, dx);
    if (s == TM_OK && dx != 0.05) {
        fprintf(stderr, "tm_profile_read_csv with dx 0.05 reports dx = %.17g\n", dx);
        abort();
    }
    free(z);
    fz_remove("profile.csv");
    return 0;
}
