/*
 * cmd_classify.c — `terramc classify FILE.csv`: the ISO 8608 grade of a measured profile.
 *
 * Reads a uniformly sampled profile (irregular spacing is an error that names the row;
 * resample it first), then reports the Welch/Whittle fit of Gd(n0) and w over the band,
 * the class, the RMS and the IRI, as text or one JSON object.
 */
#include "cli.h"
#include "report.h"

#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *const cli_help_classify =
    "usage: terramc classify FILE.csv [--dx D] [--column NAME] [--x-column NAME]\n"
    "                        [--band N1:N2] [--json]\n"
    "\n"
    "Fit Gd(n) = Gd(n0) (n/n0)^-w to a measured, uniformly sampled profile and report\n"
    "Gd(n0), w, the ISO 8608 class, the RMS and the IRI.\n"
    "\n"
    "  FILE.csv         header line, then numeric rows (e.g. x_m,z_m as `terramc road` writes);\n"
    "                   a regular file of at most 1 GiB and 16777216 data rows\n"
    "  --column NAME    height column (default: z_m if present, else the second column)\n"
    "  --x-column NAME  abscissa column in m (default: the first column)\n"
    "  --dx D           sample spacing in m; then no abscissa column is used\n"
    "  --band N1:N2     fitting band in cycles/m (default 0.011:2.83, cut at the\n"
    "                   profile's resolution)\n"
    "  --json           one JSON object on stdout: gd0_fit, waviness_fit, class_fit, rms_m,\n"
    "                   iri_m_per_km, samples, dx_m, ...\n";

enum { OPT_DX = 256, OPT_COLUMN, OPT_XCOLUMN, OPT_BAND, OPT_JSON, OPT_HELP };

static const struct option classify_options[] = {
    {"dx", required_argument, NULL, OPT_DX},
    {"column", required_argument, NULL, OPT_COLUMN},
    {"x-column", required_argument, NULL, OPT_XCOLUMN},
    {"band", required_argument, NULL, OPT_BAND},
    {"json", no_argument, NULL, OPT_JSON},
    {"help", no_argument, NULL, OPT_HELP},
    {NULL, 0, NULL, 0}
};

static const char *CMD = "classify";

int cmd_classify(int argc, char **argv)
{
    double dx = 0.0;
    const char *zcol = NULL, *xcol = NULL, *path = NULL;
    int json = 0;
    tm_road_spec band;
    tm_road_spec_init(&band);
    opterr = 0;
    optind = 1;
    int c;
    while ((c = getopt_long(argc, argv, ":", classify_options, NULL)) != -1) {
        switch (c) {
        case OPT_DX:
            if (cli_double(CMD, "--dx", optarg, &dx))
                return TM_EXIT_USAGE;
            if (!(dx > 0.0)) {
                cli_error(CMD, "--dx %s is not valid: the spacing must be > 0 m", optarg);
                return TM_EXIT_USAGE;
            }
            break;
        case OPT_COLUMN:
            zcol = optarg;
            break;
        case OPT_XCOLUMN:
            xcol = optarg;
            break;
        case OPT_BAND:
            if (cli_range(CMD, "--band", optarg, &band.n1, &band.n2))
                return TM_EXIT_USAGE;
            if (!(band.n1 > 0.0) || !(band.n2 > band.n1)) {
                cli_error(CMD, "--band %s is not valid: need 0 < N1 < N2 (cycles/m)", optarg);
                return TM_EXIT_USAGE;
            }
            break;
        case OPT_JSON:
            json = 1;
            break;
        case OPT_HELP:
            fputs(cli_help_classify, stdout);
            return TM_EXIT_OK;
        default:
            return cli_unknown_option(CMD, argv[optind - 1]);
        }
    }
    if (optind + 1 != argc) {
        cli_error(CMD, optind >= argc ? "no profile file given; see 'terramc help classify'"
                                      : "give exactly one profile file; see 'terramc help classify'");
        return TM_EXIT_USAGE;
    }
    path = argv[optind];
    if (dx > 0.0 && xcol) {
        cli_error(CMD, "give --dx or --x-column, not both");
        return TM_EXIT_USAGE;
    }

    double *z = NULL, dxo = 0.0;
    size_t n = 0;
    tm_error err;
    /* default height column: z_m when the file has one */
    tm_status st = tm_profile_read_csv(path, xcol, zcol ? zcol : "z_m", dx, &z, &n, &dxo, &err);
    /* no z_m column (a TM_EINVAL on line 1): the default column. Other failures do not
     * depend on the column choice, or name the z_m column the user meant. */
    if (st == TM_EINVAL && !zcol)
        st = tm_profile_read_csv(path, xcol, NULL, dx, &z, &n, &dxo, &err);
    if (st != TM_OK)
        return report_lib_error(CMD, st, &err, NULL);
    /* the fit cannot go above the profile's Nyquist frequency */
    if (band.n2 > 0.5 / dxo)
        band.n2 = 0.5 / dxo;
    if (!(band.n2 > band.n1)) {
        cli_error(CMD, "spacing %g m resolves frequencies up to %g cycles/m, below the band's "
                       "lower edge %g cycles/m", dxo, 0.5 / dxo, band.n1);
        free(z);
        return TM_EXIT_USAGE;
    }
    tm_road_report rep;
    st = tm_road_analyse(z, n, dxo, &band, 0, 0, &rep, NULL, NULL, &err);
    if (st != TM_OK) {
        cli_error(CMD, "%s: %s", path, err.message);
        free(z);
        return report_exit(st);
    }
    if (json) {
        cJSON *o = cJSON_CreateObject();
        cJSON_AddStringToObject(o, "file", path);
        report_to_json(o, &rep, 1);
        cJSON_AddNumberToObject(o, "dx_m", dxo);
        cJSON_AddNumberToObject(o, "length_m", (double)(n - 1) * dxo);
        report_print_json(o);
        cJSON_Delete(o);
    } else {
        printf("profile         %s: %zu samples at dx = %g m (%g m)\n", path, n, dxo, (double)(n - 1) * dxo);
        report_print_text(&rep, 1, NULL);
    }
    free(z);
    return TM_EXIT_OK;
}
