/*
 * cmd_plot.c — `terramc plot DIR`: (re)draw the figures of a trial or study directory
 * (output/trialfig.c, studyfig.c, figdir.c; docs/figures.md).
 */
#include "cli.h"

#include "terramc/output.h"

#include <getopt.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

const char *const cli_help_plot =
    "usage: terramc plot DIR [--fig-size WxH] [--quiet]\n"
    "\n"
    "(Re)draw the figures of a trial directory (metrics.json + trajectory.csv, from\n"
    "`terramc trial`) or a study directory (summary.json + trials.csv, from `terramc run`)\n"
    "into DIR (docs/figures.md):\n"
    "  trajectories.png        top view of the trajectory / the saved trajectories of a study\n"
    "                          (mean and +-2 sigma band for straight studies)\n"
    "  relative_position.png   turning trials: x - x0, y - y0 against t, half-turn radii\n"
    "  <metric>_hist.png       studies: histograms of deviation_front_pct (with the +-6 %\n"
    "                          limits), offset_front_m, radius_mean_m\n"
    "\n"
    "  --fig-size WxH  figure size in pixels (default 1600x1000; at least 320x240)\n"
    "  --quiet         no summary on stderr\n"
    "\n"
    "Exit status: 0 ok, 1 a figure could not be drawn or written, 2 bad input (DIR holds no\n"
    "results; nothing written).\n";

int cli_fig_size(const char *cmd, const char *s, int *w, int *h)
{
    char *end;
    long a = strtol(s, &end, 10), b;
    if (end == s || (*end != 'x' && *end != 'X'))
        goto bad;
    const char *q = end + 1;
    b = strtol(q, &end, 10);
    if (end == q || *end)
        goto bad;
    tm_error e;
    if (a > 100000 || b > 100000 || tm_fig_check_size((int)a, (int)b, &e) != TM_OK) {
        cli_error(cmd, "--fig-size %s is not valid: give WxH with %d <= W <= %d and %d <= H <= %d",
                  s, TM_FIG_MIN_WIDTH, TM_IMAGE_MAX_SIDE, TM_FIG_MIN_HEIGHT, TM_IMAGE_MAX_SIDE);
        return -1;
    }
    *w = (int)a;
    *h = (int)b;
    return 0;
bad:
    cli_error(cmd, "--fig-size %s is not valid: give WxH in pixels, e.g. 1600x1000", s);
    return -1;
}

enum { OPT_FIGSIZE = 256, OPT_QUIET, OPT_HELP };

static const struct option plot_options[] = {
    {"fig-size", required_argument, NULL, OPT_FIGSIZE},
    {"quiet", no_argument, NULL, OPT_QUIET},
    {"help", no_argument, NULL, OPT_HELP},
    {NULL, 0, NULL, 0}
};

int cmd_plot(int argc, char **argv)
{
    static const char *CMD = "plot";
    int w = TM_FIG_WIDTH, h = TM_FIG_HEIGHT, quiet = 0;
    opterr = 0;
    optind = 1;
    int c;
    while ((c = getopt_long(argc, argv, ":", plot_options, NULL)) != -1) {
        switch (c) {
        case OPT_FIGSIZE:
            if (cli_fig_size(CMD, optarg, &w, &h))
                return TM_EXIT_USAGE;
            break;
        case OPT_QUIET:
            quiet = 1;
            break;
        case OPT_HELP:
            fputs(cli_help_plot, stdout);
            return TM_EXIT_OK;
        default:
            return cli_unknown_option(CMD, argv[optind - 1]);
        }
    }
    if (optind + 1 != argc) {
        cli_error(CMD, "give exactly one result directory; see 'terramc help plot'");
        return TM_EXIT_USAGE;
    }
    const char *dir = argv[optind];
    tm_error err;
    if (tm_figures_detect(dir) == TM_FIGURES_NONE) {
        tm_figures_dir(dir, w, h, NULL, &err);
        cli_error(CMD, "%s", err.message);
        return TM_EXIT_USAGE;
    }
    int written = 0;
    if (tm_figures_dir(dir, w, h, &written, &err) != TM_OK) {
        cli_error(CMD, "figure: %s", err.message);
        return TM_EXIT_FAIL;
    }
    if (!quiet)
        fprintf(stderr, "terramc plot: wrote %d figure(s) into %s\n", written, dir);
    return TM_EXIT_OK;
}
