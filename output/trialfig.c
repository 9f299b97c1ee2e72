/*
 * trialfig.c — figures of a trial or study directory (declared in include/terramc/output.h).
 *
 * Trial (metrics.json + trajectory.csv):
 *   trajectories.png       top view [m], equal scales (lateral stretched by a noted nice
 *                          factor when the path is long and narrow); straight: reference point
 *                          and front axle centre, the reference line y = line; start (circle)
 *                          and end (square) markers.
 *   relative_position.png  turning tests: x - x0 and y - y0 of the reference point against t,
 *                          the peaks and troughs of x - x0 (the extrema rule of tm_turn_radii,
 *                          with its min_sep from the trial's radius and speed) and each
 *                          half-turn radius (peak - trough) / 2 written beside its half turn.
 * Study (summary.json + trials.csv):
 *   trajectories.png       straight: every saved trajectory_<i>.csv resampled on a common x,
 *                          thin translucent lines, bold mean, +-2 sigma band (tm_fig_trials);
 *                          turning: the saved paths (and their mean, resampled on a common
 *                          time) as lines.
 *   <metric>_hist.png      histograms of the key metric columns of trials.csv (ok rows).
 */

#include "terramc/output.h"
#include "terramc/vehicle.h"

#include <cjson/cJSON.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

#define TRY(x)                 \
    do {                       \
        st = (x);              \
        if (st != TM_OK)       \
            goto out;          \
    } while (0)

static int file_exists(const char *dir, const char *name)
{
    char p[4096];
    struct stat s;
    snprintf(p, sizeof p, "%s/%s", dir, name);
    return stat(p, &s) == 0 && S_ISREG(s.st_mode);
}

tm_figures_kind tm_figures_detect(const char *dir)
{
    if (file_exists(dir, "summary.json") && file_exists(dir, "trials.csv"))
        return TM_FIGURES_STUDY;
    if (file_exists(dir, "metrics.json") && file_exists(dir, "trajectory.csv"))
        return TM_FIGURES_TRIAL;
    return TM_FIGURES_NONE;
}

/* ---------------------------------------------------------------- CSV */

/* A CSV table of numbers (non-numeric cells are NAN) with its header. */
typedef struct table {
    size_t ncol, nrow;
    char **name;   /* ncol */
    double *v;     /* nrow * ncol */
    char **status; /* per row: the "status" cell (NULL when the table has none) */
} table;

static void table_free(table *t)
{
    for (size_t c = 0; c < t->ncol; c++)
        free(t->name[c]);
    free(t->name);
    if (t->status)
        for (size_t r = 0; r < t->nrow; r++)
            free(t->status[r]);
    free(t->status);
    free(t->v);
    memset(t, 0, sizeof *t);
}

static char *dupn(const char *s, size_t n)
{
    char *d = malloc(n + 1);
    if (d) {
        memcpy(d, s, n);
        d[n] = '\0';
    }
    return d;
}

static tm_status table_read(const char *path, table *t, tm_error *err)
{
    memset(t, 0, sizeof *t);
    FILE *f = fopen(path, "r");
    if (!f)
        return tm_error_set(err, TM_EIO, "cannot read '%s'", path);
    char *line = NULL;
    size_t cap = 0, rcap = 0;
    ssize_t len;
    tm_status st = TM_OK;
    int status_col = -1;
    if ((len = getline(&line, &cap, f)) <= 0) {
        st = tm_error_set(err, TM_EFORMAT, "'%s' is empty (no CSV header)", path);
        goto out;
    }
    for (char *p = line;;) {
        size_t n = strcspn(p, ",\r\n");
        char **nn = realloc(t->name, (t->ncol + 1) * sizeof *nn);
        if (!nn || !(nn[t->ncol] = dupn(p, n))) {
            if (nn)
                t->name = nn;
            st = tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
            goto out;
        }
        t->name = nn;
        if (!strcmp(nn[t->ncol], "status"))
            status_col = (int)t->ncol;
        t->ncol++;
        if (p[n] != ',')
            break;
        p += n + 1;
    }
    while ((len = getline(&line, &cap, f)) > 0) {
        if (line[0] == '\n' || line[0] == '\r')
            continue;
        if (t->nrow == rcap) {
            rcap = rcap ? 2 * rcap : 256;
            double *nv = realloc(t->v, rcap * t->ncol * sizeof *nv);
            char **ns = status_col >= 0 ? realloc(t->status, rcap * sizeof *ns) : NULL;
            if (nv)
                t->v = nv;
            if (ns)
                t->status = ns;
            if (!nv || (status_col >= 0 && !ns)) {
                st = tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
                goto out;
            }
        }
        double *row = t->v + t->nrow * t->ncol;
        if (t->status)
            t->status[t->nrow] = NULL;
        char *p = line;
        for (size_t c = 0; c < t->ncol; c++) {
            size_t n = strcspn(p, ",\r\n");
            char *end;
            row[c] = n ? strtod(p, &end) : NAN;
            if (n && end != p + n)
                row[c] = NAN;
            if ((int)c == status_col)
                t->status[t->nrow] = dupn(p, n);
            p += n;
            if (*p == ',')
                p++;
        }
        t->nrow++;
    }
out:
    free(line);
    fclose(f);
    if (st != TM_OK)
        table_free(t);
    return st;
}

static int table_col(const table *t, const char *name)
{
    for (size_t c = 0; c < t->ncol; c++)
        if (!strcmp(t->name[c], name))
            return (int)c;
    return -1;
}

static double cell(const table *t, size_t r, int c)
{
    return c < 0 ? NAN : t->v[r * t->ncol + (size_t)c];
}

/* Column c of a table as a new array. */
static double *column(const table *t, int c)
{
    double *a = malloc((t->nrow ? t->nrow : 1) * sizeof *a);
    if (a)
        for (size_t r = 0; r < t->nrow; r++)
            a[r] = cell(t, r, c);
    return a;
}

static cJSON *json_read(const char *path, tm_error *err)
{
    FILE *f = fopen(path, "rb");
    if (!f) {
        tm_error_set(err, TM_EIO, "cannot read '%s'", path);
        return NULL;
    }
    fseek(f, 0, SEEK_END);
    long n = ftell(f);
    fseek(f, 0, SEEK_SET);
    char *s = n >= 0 ? malloc((size_t)n + 1) : NULL;
    if (!s || fread(s, 1, (size_t)n, f) != (size_t)n) {
        free(s);
        fclose(f);
        tm_error_set(err, TM_EIO, "cannot read '%s'", path);
        return NULL;
    }
    fclose(f);
    s[n] = '\0';
    cJSON *j = cJSON_Parse(s);
    free(s);
    if (!j)
        tm_error_set(err, TM_EFORMAT, "'%s' is not valid JSON", path);
    return j;
}

static double json_num(const cJSON *o, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(o, key);
    return cJSON_IsNumber(v) ? v->valuedouble : NAN;
}

/* ---------------------------------------------------------------- helpers */

static tm_status save(tm_fig *fig, const char *dir, const char *name, int *written, tm_error *err)
{
    char p[4096];
    snprintf(p, sizeof p, "%s/%s", dir, name);
    tm_status st = tm_fig_write_png(fig, p, err);
    if (st == TM_OK && written)
        (*written)++;
    return st;
}

static void minmax(const double *a, size_t n, double *lo, double *hi)
{
    for (size_t i = 0; i < n; i++)
        if (isfinite(a[i])) {
            *lo = fmin(*lo, a[i]);
            *hi = fmax(*hi, a[i]);
        }
}

/* Linear interpolation of y(x) at xq over increasing x[0..n-1] (NAN outside). */
static double interp(const double *x, const double *y, size_t n, double xq)
{
    if (n == 0 || !(xq >= x[0]) || !(xq <= x[n - 1]))
        return NAN;
    size_t lo = 0, hi = n - 1;
    while (hi - lo > 1) {
        size_t mid = (lo + hi) / 2;
        if (x[mid] <= xq)
            lo = mid;
        else
            hi = mid;
    }
    double d = x[hi] - x[lo];
    return d > 0 ? y[lo] + (y[hi] - y[lo]) * (xq - x[lo]) / d : y[lo];
}

/* Equal-scale top view: x and y ranges padded so that the whole path shows. */
static tm_status top_axes(tm_fig *fig, double xlo, double xhi, double ylo, double yhi,
                          const char *ytitle, tm_error *err)
{
    tm_status st;
    double px = 0.03 * (xhi - xlo), py = fmax(0.08 * (yhi - ylo), 0.005);
    if (!(px > 0))
        px = 0.5;
    if ((st = tm_fig_axis(fig, TM_AXIS_X, TM_SCALE_LINEAR, xlo - px, xhi + px, "x [m]", 1.0, err)) != TM_OK)
        return st;
    if ((st = tm_fig_axis(fig, TM_AXIS_Y, TM_SCALE_LINEAR, ylo - py, yhi + py, ytitle ? ytitle : "y [m]", 1.0, err)) != TM_OK)
        return st;
    return tm_fig_aspect(fig, 1.0, 1000.0, "lateral scale stretched \\times%g", err);
}

/* Extrema of q as tm_turn_radii finds them (alternating peaks/troughs at least min_sep
 * samples apart); indices into idx, types (+1 peak, -1 trough) into type. */
static size_t extrema(const double *q, size_t n, size_t min_sep, size_t *idx, int *type, size_t cap)
{
    size_t ne = 0;
    for (size_t i = 1; i + 1 < n && ne < cap; i++) {
        int ty = 0;
        if (q[i] > q[i - 1] && q[i] >= q[i + 1])
            ty = 1;
        else if (q[i] < q[i - 1] && q[i] <= q[i + 1])
            ty = -1;
        if (!ty)
            continue;
        if (ne > 0 && type[ne - 1] == ty) {
            if ((ty == 1 && q[i] > q[idx[ne - 1]]) || (ty == -1 && q[i] < q[idx[ne - 1]]))
                idx[ne - 1] = i;
            continue;
        }
        if (ne > 0 && i - idx[ne - 1] < min_sep) {
            ne--;
            continue;
        }
        idx[ne] = i;
        type[ne] = ty;
        ne++;
    }
    return ne;
}

/* The study columns drawn as histograms when present (a missing column is skipped). */
static const char *const HIST_COLS[] = {
    "deviation_front_pct", "offset_front_m", "radius_mean_m", "slip_outer", "torque_outer_Nm",
    "pressure_outer_Pa", "steering_moment_Nm", "pivot_time_360_s", "lat_acc_max_mps2",
    "rack_force_max_N", "sw_torque_max_Nm"};

static const char *maneuver_title(const char *m)
{
    if (!strcmp(m, "straight"))
        return "straight-line test";
    if (!strcmp(m, "turn_front"))
        return "turning test, front-wheel steering";
    if (!strcmp(m, "turn_articulated"))
        return "turning test, articulated steering";
    if (!strcmp(m, "unilateral"))
        return "unilateral steering (inner side braked)";
    if (!strcmp(m, "pivot"))
        return "pivot steering (sides counter-rotating)";
    if (!strcmp(m, "differential"))
        return "differential steering";
    if (!strcmp(m, "ramp_steer"))
        return "ramp steer";
    return m;
}

/* ---------------------------------------------------------------- trial */

typedef struct traj {
    size_t n;
    double *t, *x, *y, *fx, *fy;
    double *h; /* heading_rad, NULL when the file has none */
} traj;

static void traj_free(traj *tr)
{
    free(tr->t);
    free(tr->x);
    free(tr->y);
    free(tr->fx);
    free(tr->fy);
    free(tr->h);
    memset(tr, 0, sizeof *tr);
}

static tm_status traj_read(const char *path, traj *tr, tm_error *err)
{
    memset(tr, 0, sizeof *tr);
    table t;
    tm_status st = table_read(path, &t, err);
    if (st != TM_OK)
        return st;
    int ct = table_col(&t, "t_s"), cx = table_col(&t, "x_m"), cy = table_col(&t, "y_m");
    int cfx = table_col(&t, "front_x_m"), cfy = table_col(&t, "front_y_m");
    if (ct < 0 || cx < 0 || cy < 0 || t.nrow < 2) {
        table_free(&t);
        return tm_error_set(err, TM_EFORMAT, "'%s' is not a trajectory: it needs columns t_s, x_m, y_m "
                                             "and at least 2 rows", path);
    }
    tr->n = t.nrow;
    tr->t = column(&t, ct);
    tr->x = column(&t, cx);
    tr->y = column(&t, cy);
    tr->fx = column(&t, cfx);
    tr->fy = column(&t, cfy);
    int ch = table_col(&t, "heading_rad");
    tr->h = ch >= 0 ? column(&t, ch) : NULL;
    table_free(&t);
    if (!tr->t || !tr->x || !tr->y || !tr->fx || !tr->fy) {
        traj_free(tr);
        return tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
    }
    return TM_OK;
}

static tm_status trial_top_view(const char *dir, const traj *tr, int straight, double line,
                                const char *subtitle, int w, int h, int *written, tm_fig **keep,
                                tm_error *err)
{
    tm_fig *fig = NULL;
    tm_status st;
    TRY(tm_fig_create(w, h, &fig, err));
    TRY(tm_fig_title(fig, "Trajectory (top view)", subtitle, err));
    double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
    minmax(tr->x, tr->n, &xlo, &xhi);
    minmax(tr->y, tr->n, &ylo, &yhi);
    if (straight) {
        minmax(tr->fx, tr->n, &xlo, &xhi);
        minmax(tr->fy, tr->n, &ylo, &yhi);
        if (isfinite(line)) {
            ylo = fmin(ylo, line);
            yhi = fmax(yhi, line);
        }
    }
    if (!straight) { /* room for the legend right of the circles */
        xhi += 0.6 * (xhi - xlo);
        tm_fig_legend(fig, TM_LEGEND_UPPER_RIGHT);
    }
    TRY(top_axes(fig, xlo, xhi, ylo, yhi, NULL, err));
    if (straight && isfinite(line)) {
        tm_style rs = tm_style_line((tm_rgb){90, 90, 90}, 1.5);
        rs.dash = TM_DASH_DASHED;
        char lab[96];
        snprintf(lab, sizeof lab, "marked line y = %.3g m", fabs(line) < 1e-9 ? 0.0 : line);
        TRY(tm_fig_refline(fig, TM_AXIS_Y, line, &rs, lab, 1, err));
    }
    tm_style s = tm_style_line(tm_palette(0), 2.5);
    TRY(tm_fig_line(fig, tr->x, tr->y, tr->n, &s, "reference point A", err));
    if (straight && isfinite(tr->fx[0])) {
        tm_style fs = tm_style_line(tm_palette(1), 2.5);
        TRY(tm_fig_line(fig, tr->fx, tr->fy, tr->n, &fs, "front axle centre", err));
    }
    tm_style m = tm_style_line((tm_rgb){0, 0, 0}, 0.0);
    m.marker = TM_MARKER_CIRCLE;
    m.marker_size = 14;
    TRY(tm_fig_markers(fig, tr->x, tr->y, 1, &m, "start", err));
    m.marker = TM_MARKER_SQUARE;
    TRY(tm_fig_markers(fig, tr->x + tr->n - 1, tr->y + tr->n - 1, 1, &m, "end", err));
    if (straight && isfinite(tr->fx[0])) {
        m.marker = TM_MARKER_CIRCLE;
        TRY(tm_fig_markers(fig, tr->fx, tr->fy, 1, &m, NULL, err));
        m.marker = TM_MARKER_SQUARE;
        TRY(tm_fig_markers(fig, tr->fx + tr->n - 1, tr->fy + tr->n - 1, 1, &m, NULL, err));
    }
    TRY(save(fig, dir, "trajectories.png", written, err));
    if (keep) {
        *keep = fig;
        fig = NULL;
    }
out:
    tm_fig_free(fig);
    return st;
}

static tm_status trial_relative(const char *dir, const traj *tr, double radius, double speed,
                                const char *subtitle, int w, int h, int *written, tm_error *err)
{
    tm_fig *fig = NULL;
    tm_status st;
    size_t n = tr->n;
    double *qx = malloc(n * sizeof *qx), *qy = malloc(n * sizeof *qy);
    if (!qx || !qy) {
        free(qx);
        free(qy);
        return tm_error_set(err, TM_ENOMEM, "out of memory for %zu samples", n);
    }
    for (size_t i = 0; i < n; i++) {
        qx[i] = tr->x[i] - tr->x[0];
        qy[i] = tr->y[i] - tr->y[0];
    }
    /* min_sep as vehicle/trial.c: half a quarter turn */
    double dt = (tr->t[n - 1] - tr->t[0]) / (double)(n - 1);
    size_t min_sep = n / 20;
    if (radius > 0 && speed > 0 && dt > 0)
        min_sep = (size_t)(0.5 * (0.5 * M_PI * radius / speed) / dt);
    enum { CAP = 4 * TM_MAX_HALF_TURNS + 4 };
    size_t idx[CAP];
    int type[CAP];
    /* as vehicle/trial.c: extrema from the first eighth of a turn on (a vehicle starting at
     * rest creeps before its drive input, which is no half-turn extremum) */
    size_t i0 = 0;
    while (tr->h && i0 + 2 < n && fabs(tr->h[i0] - tr->h[0]) < 0.25 * M_PI)
        i0++;
    size_t ne = extrema(qx + i0, n - i0, min_sep, idx, type, CAP);
    for (size_t k = 0; k < ne; k++)
        idx[k] += i0;
    TRY(tm_fig_create(w, h, &fig, err));
    TRY(tm_fig_title(fig, "Relative position of the reference point", subtitle, err));
    double ylo = INFINITY, yhi = -INFINITY;
    minmax(qx, n, &ylo, &yhi);
    minmax(qy, n, &ylo, &yhi);
    double span = yhi - ylo > 0 ? yhi - ylo : 1.0;
    /* room below for the radius labels, above for the legend */
    TRY(tm_fig_axis(fig, TM_AXIS_X, TM_SCALE_LINEAR, tr->t[0], tr->t[n - 1], "t [s]", 1.0, err));
    TRY(tm_fig_axis(fig, TM_AXIS_Y, TM_SCALE_LINEAR, ylo - 0.22 * span, yhi + 0.45 * span,
                    "relative position [m]", 1.0, err));
    tm_fig_legend(fig, TM_LEGEND_UPPER_RIGHT);
    tm_style sx = tm_style_line(tm_palette(0), 2.5);
    TRY(tm_fig_line(fig, tr->t, qx, n, &sx, "x - x_{0} (along the initial heading)", err));
    tm_style sy = tm_style_line(tm_palette(2), 2.0);
    sy.dash = TM_DASH_DASHED;
    TRY(tm_fig_line(fig, tr->t, qy, n, &sy, "y - y_{0}", err));
    double px[CAP], py[CAP], tx[CAP], ty[CAP];
    size_t np = 0, nt = 0;
    for (size_t k = 0; k < ne; k++) {
        if (type[k] > 0) {
            px[np] = tr->t[idx[k]];
            py[np++] = qx[idx[k]];
        } else {
            tx[nt] = tr->t[idx[k]];
            ty[nt++] = qx[idx[k]];
        }
    }
    tm_style mk = tm_style_line(tm_palette(1), 0.0);
    mk.marker = TM_MARKER_TRIANGLE;
    mk.marker_size = 16;
    if (np)
        TRY(tm_fig_markers(fig, px, py, np, &mk, "peaks", err));
    mk.marker = TM_MARKER_DIAMOND;
    mk.color = tm_palette(4);
    if (nt)
        TRY(tm_fig_markers(fig, tx, ty, nt, &mk, "troughs", err));
    /* each half turn: a dimension line from its peak to its trough level at the middle of
     * the half turn, and (peak - trough) / 2 written under the curves */
    for (size_t k = 0; k + 1 < ne && k < TM_MAX_HALF_TURNS; k++) {
        double a = qx[idx[k]], b = qx[idx[k + 1]];
        double r = fabs(a - b) / 2.0;
        double tm = 0.5 * (tr->t[idx[k]] + tr->t[idx[k + 1]]);
        double lx[2] = {tm, tm}, ly[2] = {a, b};
        tm_style ds = tm_style_line((tm_rgb){110, 110, 110}, 1.5);
        ds.dash = TM_DASH_DOTTED;
        TRY(tm_fig_line(fig, lx, ly, 2, &ds, k == 0 ? "peak to trough" : NULL, err));
        char lab[64];
        snprintf(lab, sizeof lab, "R_{%zu} = %.3f m", k + 1, r);
        /* staggered in two rows so that neighbouring labels of short half turns do not overlap */
        TRY(tm_fig_text(fig, tm, ylo - (k % 2 ? 0.12 : 0.04) * span, lab, TM_ANCHOR_N, (tm_rgb){0, 0, 0}, 1.0, 0, err));
    }
    TRY(save(fig, dir, "relative_position.png", written, err));
out:
    tm_fig_free(fig);
    free(qx);
    free(qy);
    return st;
}

/* Time-series figures of the vehicle-specific trajectory columns: a figure is drawn when
 * its columns are all in trajectory.csv (the Ackermann vehicle's per-wheel tyre and
 * steering quantities, the skid-steer vehicles' drive torques, slips and pressures). */
typedef struct series_fig {
    const char *file, *title, *ylabel;
    double scale;               /* value shown = column * scale */
    const char *cols[4], *labels[4];
} series_fig;

static const series_fig SERIES[] = {
    {"sw_torque.png", "Steering-wheel torque", "M_{sw} [N m]", 1.0,
     {"sw_torque_Nm"}, {"steering-wheel torque"}},
    {"rack_force.png", "Steering rack force", "F_{rack} [kN]", 1e-3,
     {"rack_force_N"}, {"rack force"}},
    {"slip_angles.png", "Tyre slip angles", "slip angle [deg]", 180.0 / M_PI,
     {"alpha_fl_rad", "alpha_fr_rad", "alpha_rl_rad", "alpha_rr_rad"},
     {"front left", "front right", "rear left", "rear right"}},
    {"tyre_fy.png", "Tyre lateral forces (Magic Formula 5.2)", "F_{y} [kN]", 1e-3,
     {"fy_fl_N", "fy_fr_N", "fy_rl_N", "fy_rr_N"},
     {"front left", "front right", "rear left", "rear right"}},
    {"tyre_mz.png", "Tyre aligning torques (Magic Formula 5.2)", "M_{z} [N m]", 1.0,
     {"mz_fl_Nm", "mz_fr_Nm", "mz_rl_Nm", "mz_rr_Nm"},
     {"front left", "front right", "rear left", "rear right"}},
    {"drive_torque.png", "Drive torque per side", "torque [kN m]", 1e-3,
     {"torque_left_Nm", "torque_right_Nm", "omega_left_radps"}, {"left", "right", NULL}},
    {"side_slip.png", "Slip per side, 1 - u / (r omega)", "slip [-]", 1.0,
     {"slip_left", "slip_right", "omega_left_radps"}, {"left", "right", NULL}},
    {"pressure.png", "Hydrostatic side pressures", "dp [MPa]", 1e-6,
     {"pressure_left_Pa", "pressure_right_Pa"}, {"left", "right"}},
};

static tm_status trial_series(const char *dir, const char *subtitle, int w, int h, int *written,
                              tm_error *err)
{
    char p[4096];
    snprintf(p, sizeof p, "%s/trajectory.csv", dir);
    table t;
    tm_status st = table_read(p, &t, err);
    if (st != TM_OK)
        return st;
    int ct = table_col(&t, "t_s");
    double *tv = ct >= 0 ? column(&t, ct) : NULL;
    for (size_t f = 0; tv && st == TM_OK && f < sizeof SERIES / sizeof SERIES[0]; f++) {
        const series_fig *sf = &SERIES[f];
        int have = 1;
        for (size_t k = 0; k < 4 && sf->cols[k]; k++)
            have &= table_col(&t, sf->cols[k]) >= 0;
        if (!have || t.nrow < 2)
            continue;
        double lo = INFINITY, hi = -INFINITY;
        double *v[4] = {NULL, NULL, NULL, NULL};
        size_t nl = 0;
        for (size_t k = 0; k < 4 && sf->cols[k] && sf->labels[k]; k++) {
            v[k] = column(&t, table_col(&t, sf->cols[k]));
            if (!v[k])
                break;
            for (size_t i = 0; i < t.nrow; i++) {
                v[k][i] *= sf->scale;
                if (isfinite(v[k][i])) {
                    lo = fmin(lo, v[k][i]);
                    hi = fmax(hi, v[k][i]);
                }
            }
            nl = k + 1;
        }
        tm_fig *fig = NULL;
        if (nl > 0 && isfinite(lo)) {
            double span = hi - lo > 0 ? hi - lo : fmax(fabs(hi), 1.0);
            st = tm_fig_create(w, h, &fig, err);
            if (st == TM_OK)
                st = tm_fig_title(fig, sf->title, subtitle, err);
            if (st == TM_OK)
                st = tm_fig_axis(fig, TM_AXIS_X, TM_SCALE_LINEAR, tv[0], tv[t.nrow - 1], "t [s]", 1.0, err);
            if (st == TM_OK)
                st = tm_fig_axis(fig, TM_AXIS_Y, TM_SCALE_LINEAR, lo - 0.08 * span, hi + 0.30 * span,
                                 sf->ylabel, 1.0, err);
            if (st == TM_OK)
                tm_fig_legend(fig, TM_LEGEND_UPPER_RIGHT);
            for (size_t k = 0; k < nl && st == TM_OK; k++) {
                tm_style ls = tm_style_line(tm_palette((int)k), k ? 2.0 : 2.5);
                ls.dash = k % 2 ? TM_DASH_DASHED : TM_DASH_SOLID;
                st = tm_fig_line(fig, tv, v[k], t.nrow, &ls, nl > 1 ? sf->labels[k] : NULL, err);
            }
            if (st == TM_OK)
                st = save(fig, dir, sf->file, written, err);
        }
        tm_fig_free(fig);
        for (size_t k = 0; k < 4; k++)
            free(v[k]);
    }
    free(tv);
    table_free(&t);
    return st;
}

static tm_status trial_impl(const char *dir, int width, int height, int *written, tm_fig **keep,
                            tm_error *err)
{
    char p[4096];
    snprintf(p, sizeof p, "%s/metrics.json", dir);
    cJSON *j = json_read(p, err);
    if (!j)
        return err->status;
    traj tr;
    snprintf(p, sizeof p, "%s/trajectory.csv", dir);
    tm_status st = traj_read(p, &tr, err);
    if (st != TM_OK) {
        cJSON_Delete(j);
        return st;
    }
    const cJSON *jm = cJSON_GetObjectItemCaseSensitive(j, "maneuver");
    const cJSON *jv = cJSON_GetObjectItemCaseSensitive(j, "vehicle");
    const cJSON *met = cJSON_GetObjectItemCaseSensitive(j, "metrics");
    const char *man = cJSON_IsString(jm) ? jm->valuestring : "straight";
    int straight = !strcmp(man, "straight");
    int turning = !straight && strcmp(man, "ramp_steer") != 0;
    char sub[256];
    snprintf(sub, sizeof sub, "%s, %s, seed %.0f", cJSON_IsString(jv) ? jv->valuestring : "vehicle",
             maneuver_title(man), json_num(j, "seed"));
    /* the reference line through the start: front_y(end) - offset_front_m */
    double line = straight ? tr.fy[tr.n - 1] - json_num(met, "offset_front_m") : NAN;
    if (straight && !isfinite(line))
        line = tr.y[0];
    TRY(trial_top_view(dir, &tr, straight, line, sub, width, height, written, keep, err));
    if (turning)
        TRY(trial_relative(dir, &tr, json_num(met, "radius_mean_m"), json_num(met, "speed_mean_mps"),
                           sub, width, height, written, err));
    if (!keep)
        TRY(trial_series(dir, sub, width, height, written, err));
out:
    traj_free(&tr);
    cJSON_Delete(j);
    return st;
}

tm_status tm_figures_trial(const char *dir, int width, int height, int *written, tm_error *err)
{
    return trial_impl(dir, width, height, written, NULL, err);
}

tm_status tm_figures_trial_top(const char *dir, int width, int height, tm_fig **fig, tm_error *err)
{
    *fig = NULL;
    return trial_impl(dir, width, height, NULL, fig, err);
}

/* ---------------------------------------------------------------- study */

/* Saved trajectories of one manoeuvre: prefix "trajectory_" or "trajectory_turn_front_". */
static tm_status study_trajectories(const char *dir, const char *prefix, traj *trs, size_t *ids,
                                    size_t cap, size_t *ntr, tm_error *err)
{
    *ntr = 0;
    for (size_t i = 0; i < 1000 && *ntr < cap; i++) {
        char name[256], p[4096];
        snprintf(name, sizeof name, "%s%zu.csv", prefix, i);
        if (!file_exists(dir, name))
            continue;
        snprintf(p, sizeof p, "%s/%s", dir, name);
        tm_status st = traj_read(p, &trs[*ntr], err);
        if (st != TM_OK)
            return st;
        ids[*ntr] = i;
        (*ntr)++;
    }
    return TM_OK;
}

static tm_status study_top_view(const char *dir, traj *trs, size_t ntr, int straight, double line,
                                const char *name, const char *subtitle, int w, int h, int *written,
                                tm_error *err)
{
    enum { NP = 400 };
    tm_fig *fig = NULL;
    tm_status st = TM_OK;
    double *gx = malloc(NP * sizeof *gx), *gy = malloc(ntr * NP * sizeof *gy);
    double *gx2 = malloc(ntr * NP * sizeof *gx2);
    if (!gx || !gy || !gx2) {
        st = tm_error_set(err, TM_ENOMEM, "out of memory for %zu trajectories", ntr);
        goto out;
    }
    TRY(tm_fig_create(w, h, &fig, err));
    char title[128];
    snprintf(title, sizeof title, "Trajectories of %zu trials (top view)", ntr);
    TRY(tm_fig_title(fig, title, subtitle, err));
    double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
    for (size_t k = 0; k < ntr; k++) {
        minmax(trs[k].x, trs[k].n, &xlo, &xhi);
        minmax(trs[k].y, trs[k].n, &ylo, &yhi);
    }
    if (straight) {
        /* a common x over the part every trial covers; y(x) interpolated (x increases) */
        double a = -INFINITY, b = INFINITY;
        for (size_t k = 0; k < ntr; k++) {
            a = fmax(a, trs[k].x[0]);
            b = fmin(b, trs[k].x[trs[k].n - 1]);
        }
        if (!(b > a)) {
            st = tm_error_set(err, TM_EFORMAT, "the saved trajectories in '%s' share no x range", dir);
            goto out;
        }
        for (size_t i = 0; i < NP; i++)
            gx[i] = a + (b - a) * (double)i / (NP - 1);
        for (size_t k = 0; k < ntr; k++)
            for (size_t i = 0; i < NP; i++)
                gy[k * NP + i] = interp(trs[k].x, trs[k].y, trs[k].n, gx[i]);
        /* the band of +-2 sigma may reach beyond the lines */
        for (size_t i = 0; i < NP && ntr > 1; i++) {
            double m = 0, s2 = 0;
            for (size_t k = 0; k < ntr; k++)
                m += gy[k * NP + i];
            m /= (double)ntr;
            for (size_t k = 0; k < ntr; k++)
                s2 += (gy[k * NP + i] - m) * (gy[k * NP + i] - m);
            double sd = sqrt(s2 / (double)(ntr - 1));
            ylo = fmin(ylo, m - 2 * sd);
            yhi = fmax(yhi, m + 2 * sd);
        }
        if (isfinite(line)) {
            ylo = fmin(ylo, line);
            yhi = fmax(yhi, line);
        }
        TRY(top_axes(fig, xlo, xhi, ylo, yhi, "y from the marked line [m]", err));
        char lab[96];
        snprintf(lab, sizeof lab, "marked line (through each start)");
        tm_trials_fig d = {0};
        d.x = gx;
        d.y = gy;
        d.n = NP;
        d.trials = ntr;
        d.sigmas = 2.0;
        d.reference = line;
        d.reference_label = isfinite(line) ? lab : NULL;
        d.end_markers = 1;
        TRY(tm_fig_trials(fig, &d, err));
    } else {
        /* turning: each saved path, and the mean path over a common time */
        xhi += 0.6 * (xhi - xlo); /* room for the legend right of the circles */
        tm_fig_legend(fig, TM_LEGEND_UPPER_RIGHT);
        TRY(top_axes(fig, xlo, xhi, ylo, yhi, NULL, err));
        double t1 = INFINITY;
        for (size_t k = 0; k < ntr; k++)
            t1 = fmin(t1, trs[k].t[trs[k].n - 1]);
        double t0 = trs[0].t[0];
        for (size_t i = 0; i < NP; i++)
            gx[i] = t0 + (t1 - t0) * (double)i / (NP - 1);
        double alpha = fmax(0.6 / sqrt((double)ntr), 0.15);
        for (size_t k = 0; k < ntr; k++) {
            tm_style s = tm_style_line(tm_palette(0), 1.0);
            s.alpha = alpha;
            char lab[64];
            snprintf(lab, sizeof lab, "trials (%zu)", ntr);
            TRY(tm_fig_line(fig, trs[k].x, trs[k].y, trs[k].n, &s, k == 0 ? lab : NULL, err));
            for (size_t i = 0; i < NP; i++) {
                gy[k * NP + i] = interp(trs[k].t, trs[k].x, trs[k].n, gx[i]);
                gx2[k * NP + i] = interp(trs[k].t, trs[k].y, trs[k].n, gx[i]);
            }
        }
        double mx[NP], my[NP];
        for (size_t i = 0; i < NP; i++) {
            mx[i] = my[i] = 0;
            for (size_t k = 0; k < ntr; k++) {
                mx[i] += gy[k * NP + i] / (double)ntr;
                my[i] += gx2[k * NP + i] / (double)ntr;
            }
        }
        tm_style ms = tm_style_line(tm_palette(0), 3.0);
        TRY(tm_fig_line(fig, mx, my, NP, &ms, "mean path (common time)", err));
        tm_style m = tm_style_line((tm_rgb){0, 0, 0}, 0.0);
        m.marker = TM_MARKER_CIRCLE;
        m.marker_size = 14;
        TRY(tm_fig_markers(fig, trs[0].x, trs[0].y, 1, &m, "start", err));
    }
    TRY(save(fig, dir, name, written, err));
out:
    tm_fig_free(fig);
    free(gx);
    free(gy);
    free(gx2);
    return st;
}

/* Histogram of column `col` of trials.csv (ok rows). Skipped (TM_OK) with < 2 values. */
static tm_status study_hist(const char *dir, const table *t, const char *col, const char *subtitle,
                            int w, int h, int *written, tm_error *err)
{
    int c = table_col(t, col);
    if (c < 0)
        return TM_OK;
    double *v = malloc((t->nrow ? t->nrow : 1) * sizeof *v);
    if (!v)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    size_t n = 0;
    for (size_t r = 0; r < t->nrow; r++) {
        double x = cell(t, r, c);
        if (isfinite(x) && (!t->status || (t->status[r] && !strcmp(t->status[r], "ok"))))
            v[n++] = x;
    }
    tm_fig *fig = NULL;
    tm_status st = TM_OK;
    if (n < 2)
        goto out;
    const char *base = strrchr(col, '.') ? strrchr(col, '.') + 1 : col;
    int dev = !strcmp(base, "deviation_front_pct") || !strcmp(base, "deviation_rear_pct");
    int off = !strncmp(base, "offset_", 7);
    tm_hist_fig d = {0};
    d.values = v;
    d.n = n;
    char xt[160], title[200];
    if (dev) {
        snprintf(xt, sizeof xt, "%s: deviation [%%]", col);
        d.unit = "%";
        d.limit = 6.0;
        d.limit_label = "\\pm limit (GB/T 15370.4)";
    } else if (off) {
        snprintf(xt, sizeof xt, "%s: lateral offset at the end [mm]", col);
        d.factor = 1000.0;
        d.unit = "mm";
    } else {
        snprintf(xt, sizeof xt, "%s: mean half-turn radius [m]", col);
        d.unit = "m";
    }
    d.x_title = xt;
    snprintf(title, sizeof title, "Distribution of %s over %zu trials", col, n);
    d.title = title;
    d.subtitle = subtitle;
    TRY(tm_fig_create(w, h, &fig, err));
    TRY(tm_fig_histogram(fig, &d, err));
    if (dev) {
        tm_style ls = tm_style_line((tm_rgb){200, 30, 30}, 2.5); /* as tm_fig_histogram's limit */
        ls.dash = TM_DASH_DOTTED;
        TRY(tm_fig_refline(fig, TM_AXIS_X, -6.0, &ls, NULL, 1, err));
        double lo = -6.0, hi = 6.0;
        minmax(v, n, &lo, &hi);
        double pad = 0.06 * (hi - lo);
        TRY(tm_fig_axis(fig, TM_AXIS_X, TM_SCALE_LINEAR, lo - pad, hi + pad, xt, 1.0, err));
    }
    char name[256];
    snprintf(name, sizeof name, "%s_hist.png", col);
    TRY(save(fig, dir, name, written, err));
out:
    tm_fig_free(fig);
    free(v);
    return st;
}

/* Each trial of a straight study has its own marked line through its start (y = the start y
 * with its lateral offset): y_line = front y at the end - offset_front_m of its row in
 * trials.csv (the start y of A when the row is missing). Shift y, front y to that line. */
static void to_marked_line(const table *t, const char *offcol, traj *trs, const size_t *ids, size_t ntr)
{
    int ct = table_col(t, "trial"), co = table_col(t, offcol);
    for (size_t k = 0; k < ntr; k++) {
        traj *tr = &trs[k];
        double line = NAN;
        for (size_t r = 0; r < t->nrow; r++)
            if (cell(t, r, ct) == (double)ids[k])
                line = tr->fy[tr->n - 1] - cell(t, r, co);
        if (!isfinite(line))
            line = tr->y[0];
        for (size_t i = 0; i < tr->n; i++) {
            tr->y[i] -= line;
            tr->fy[i] -= line;
        }
    }
}

tm_status tm_figures_study(const char *dir, int width, int height, int *written, tm_error *err)
{
    char p[4096];
    table t;
    snprintf(p, sizeof p, "%s/trials.csv", dir);
    tm_status st = table_read(p, &t, err);
    if (st != TM_OK)
        return st;
    snprintf(p, sizeof p, "%s/summary.json", dir);
    cJSON *sj = json_read(p, err);
    if (!sj) {
        table_free(&t);
        return err->status;
    }
    char sub[256];
    snprintf(sub, sizeof sub, "study seed %.0f, %.0f trials (%.0f ok)", json_num(sj, "seed"),
             json_num(sj, "trials"), json_num(sj, "ok"));
    enum { MAXTR = 1000 };
    traj *trs = calloc(MAXTR, sizeof *trs);
    size_t *ids = calloc(MAXTR, sizeof *ids);
    size_t ntr = 0;
    if (!trs || !ids) {
        st = tm_error_set(err, TM_ENOMEM, "out of memory");
        goto out;
    }
    int multi = 0;
    for (size_t m = 0; tm_maneuver_at(m); m++) {
        char col[96];
        snprintf(col, sizeof col, "%s.radius_mean_m", tm_maneuver_at(m)->name);
        if (table_col(&t, col) >= 0) {
            multi = 1;
            break;
        }
        snprintf(col, sizeof col, "%s.offset_front_m", tm_maneuver_at(m)->name);
        if (table_col(&t, col) >= 0) {
            multi = 1;
            break;
        }
    }
    if (!multi) {
        int straight = table_col(&t, "deviation_front_pct") >= 0;
        TRY(study_trajectories(dir, "trajectory_", trs, ids, MAXTR, &ntr, err));
        if (ntr > 0) {
            if (straight)
                to_marked_line(&t, "offset_front_m", trs, ids, ntr);
            TRY(study_top_view(dir, trs, ntr, straight, straight ? 0.0 : NAN, "trajectories.png", sub,
                               width, height, written, err));
        }
        for (size_t k = 0; k < sizeof HIST_COLS / sizeof HIST_COLS[0]; k++)
            TRY(study_hist(dir, &t, HIST_COLS[k], sub, width, height, written, err));
    } else {
        for (size_t m = 0; tm_maneuver_at(m); m++) {
            char prefix[64], name[96], col[96];
            for (size_t k = 0; k < ntr; k++)
                traj_free(&trs[k]);
            snprintf(prefix, sizeof prefix, "trajectory_%s_", tm_maneuver_at(m)->name);
            TRY(study_trajectories(dir, prefix, trs, ids, MAXTR, &ntr, err));
            if (m == 0)
                to_marked_line(&t, "straight.offset_front_m", trs, ids, ntr);
            if (ntr > 0) {
                int straight = m == 0;
                snprintf(name, sizeof name, "trajectories_%s.png", tm_maneuver_at(m)->name);
                char s2[320];
                snprintf(s2, sizeof s2, "%s; %s", maneuver_title(tm_maneuver_at(m)->name), sub);
                TRY(study_top_view(dir, trs, ntr, straight, straight ? 0.0 : NAN, name, s2,
                                   width, height, written, err));
            }
            for (size_t k = 0; k < sizeof HIST_COLS / sizeof HIST_COLS[0]; k++) {
                snprintf(col, sizeof col, "%s.%s", tm_maneuver_at(m)->name, HIST_COLS[k]);
                TRY(study_hist(dir, &t, col, sub, width, height, written, err));
            }
        }
    }
out:
    if (trs)
        for (size_t k = 0; k < MAXTR; k++)
            traj_free(&trs[k]);
    free(trs);
    free(ids);
    cJSON_Delete(sj);
    table_free(&t);
    return st;
}

tm_status tm_figures_dir(const char *dir, int width, int height, int *written, tm_error *err)
{
    switch (tm_figures_detect(dir)) {
    case TM_FIGURES_STUDY:
        return tm_figures_study(dir, width, height, written, err);
    case TM_FIGURES_TRIAL:
        return tm_figures_trial(dir, width, height, written, err);
    default:
        return tm_error_set(err, TM_EINVAL, "'%s' holds no results: a trial directory has metrics.json "
                                            "and trajectory.csv, a study directory summary.json and trials.csv", dir);
    }
}

/* ------------------------------------------------------------------ the trial's road */

tm_status tm_figures_road(const char *dir, const tm_grid *g, const tm_road_spec *target, int width,
                        int height, int *written, tm_error *err)
{
    char path[4096];
    tm_fig *fig = NULL;
    tm_status st = tm_fig_create(width, height, &fig, err);
    if (st != TM_OK)
        return st;
    char sub[256];
    snprintf(sub, sizeof sub, "the trial's road: %.1f m x %.1f m, dx = %g m, dy = %g m",
             (double)(g->nx - 1) * g->dx, (double)(g->ny - 1) * g->dy, g->dx, g->dy);
    tm_heightmap_fig hm = {"Road under the trial (ISO 8608)", sub, 1, 0.0, TM_COLORMAP_VIRIDIS};
    snprintf(path, sizeof path, "%s/heightmap.png", dir);
    st = tm_fig_road_heightmap(fig, g, &hm, err);
    if (st == TM_OK)
        st = tm_fig_write_png(fig, path, err);
    tm_fig_free(fig);
    if (st != TM_OK)
        return st;
    if (written)
        (*written)++;
    /* centre longitudinal section */
    double *sec = malloc(g->nx * sizeof *sec);
    if (!sec)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    for (size_t i = 0; i < g->nx; i++)
        sec[i] = g->z[i * g->ny + g->ny / 2];
    size_t seglen = tm_psd_default_segment(g->nx > 1 ? g->nx - 1 : g->nx);
    size_t nb = seglen / 2 + 1;
    double *freq = malloc(nb * sizeof *freq), *psd = malloc(nb * sizeof *psd);
    if (!freq || !psd) {
        free(sec);
        free(freq);
        free(psd);
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    }
    tm_road_report rep;
    tm_error aerr;
    int fit_ok = tm_road_analyse(sec, g->nx, g->dx, target, 1, seglen, &rep, freq, psd, &aerr) == TM_OK;
    if (!fit_ok) /* too short to fit: show the estimate and the target alone */
        st = tm_psd_welch(sec, g->nx, g->dx, seglen, TM_WELCH_OVERLAP, 1, freq, psd, &rep.segments, err);
    if (st == TM_OK) {
        snprintf(sub, sizeof sub, "centre line of the trial's road, %.1f m%s", (double)(g->nx - 1) * g->dx,
                 fit_ok ? "" : " (too short for a fit)");
        tm_spectrum_fig sp = {freq, psd, nb, rep.segments, target, fit_ok ? &rep.fit : NULL,
                              fit_ok ? rep.error_pct : NAN, NULL, sub};
        st = tm_fig_create(width, height, &fig, err);
        if (st == TM_OK) {
            snprintf(path, sizeof path, "%s/psd.png", dir);
            st = tm_fig_road_spectrum(fig, &sp, err);
            if (st == TM_OK)
                st = tm_fig_write_png(fig, path, err);
            tm_fig_free(fig);
            if (st == TM_OK && written)
                (*written)++;
        }
    }
    free(sec);
    free(freq);
    free(psd);
    return st;
}
