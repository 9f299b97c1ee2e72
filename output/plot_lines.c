/*
 * plot_lines.c — line plots of the figure layer (plot.c): lines, markers, bands, polygons
 * and reference lines (adding and drawing), clipped in C before they reach the raster
 * (Liang-Barsky for segments, Sutherland-Hodgman for polygons), dashed in pixel space.
 */
#include "plot_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

static tm_status add_xy(tm_fig *f, el_kind kind, const double *x, const double *y,
                        const double *y2, size_t n, size_t nmin, const tm_style *style,
                        const char *label, const char *what, tm_error *err)
{
    if (!x || !y || n < nmin)
        return tm_error_set(err, TM_EINVAL, "%s needs at least %zu points (got %zu%s)", what, nmin, n,
                            (!x || !y) ? ", NULL array" : "");
    element *e;
    tm_status st = pl_add_el(f, kind, style, label, &e, err);
    if (st != TM_OK)
        return st;
    e->n = n;
    e->x = pl_dup_arr(x, n);
    e->y = pl_dup_arr(y, n);
    e->y2 = y2 ? pl_dup_arr(y2, n) : NULL;
    if (!e->x || !e->y || (y2 && !e->y2))
        return pl_drop_last(f, err);
    return TM_OK;
}

tm_status tm_fig_line(tm_fig *f, const double *x, const double *y, size_t n,
                      const tm_style *style, const char *label, tm_error *err)
{
    return add_xy(f, EL_LINE, x, y, NULL, n, 1, style, label, "a line", err);
}

tm_status tm_fig_markers(tm_fig *f, const double *x, const double *y, size_t n,
                         const tm_style *style, const char *label, tm_error *err)
{
    tm_status st = add_xy(f, EL_MARKERS, x, y, NULL, n, 1, style, label, "markers", err);
    if (st == TM_OK && style->marker == TM_MARKER_NONE)
        f->el[f->nel - 1].style.marker = TM_MARKER_CIRCLE;
    return st;
}

tm_status tm_fig_band(tm_fig *f, const double *x, const double *ylo, const double *yhi,
                      size_t n, const tm_style *style, const char *label, tm_error *err)
{
    if (!yhi)
        return tm_error_set(err, TM_EINVAL, "a band needs its upper curve (yhi is NULL)");
    return add_xy(f, EL_BAND, x, ylo, yhi, n, 2, style, label, "a band", err);
}

tm_status tm_fig_polygon(tm_fig *f, const double *x, const double *y, size_t n,
                         const tm_style *style, const char *label, tm_error *err)
{
    return add_xy(f, EL_POLYGON, x, y, NULL, n, 3, style, label, "a polygon", err);
}

tm_status tm_fig_refline(tm_fig *f, tm_axis axis, double value, const tm_style *style,
                         const char *label, int legend, tm_error *err)
{
    if (!isfinite(value))
        return tm_error_set(err, TM_EINVAL, "reference line value %g is not finite", value);
    if (axis != TM_AXIS_X && axis != TM_AXIS_Y)
        return tm_error_set(err, TM_EINVAL, "axis %d is not valid: use TM_AXIS_X or TM_AXIS_Y", (int)axis);
    element *e;
    tm_status st = pl_add_el(f, EL_REFLINE, style, label, &e, err);
    if (st != TM_OK)
        return st;
    e->axis = axis;
    e->value = value;
    e->in_legend = label && legend;
    return TM_OK;
}

int pl_pts_push(pts *p, double x, double y)
{
    if (p->n == p->cap) {
        size_t nc = p->cap ? 2 * p->cap : 64;
        double *nx = realloc(p->x, nc * sizeof *nx);
        if (!nx)
            return -1;
        p->x = nx;
        double *ny = realloc(p->y, nc * sizeof *ny);
        if (!ny)
            return -1;
        p->y = ny;
        p->cap = nc;
    }
    p->x[p->n] = x;
    p->y[p->n] = y;
    p->n++;
    return 0;
}

void pl_pts_free(pts *p)
{
    free(p->x);
    free(p->y);
    p->x = p->y = NULL;
    p->n = p->cap = 0;
}

/* Liang-Barsky: clip segment (x0,y0)-(x1,y1) to r; 0 when it misses. */
int pl_clip_segment(tm_rect r, double *x0, double *y0, double *x1, double *y1)
{
    double dx = *x1 - *x0, dy = *y1 - *y0, t0 = 0.0, t1 = 1.0;
    double p[4] = {-dx, dx, -dy, dy};
    double q[4] = {*x0 - r.x, r.x + r.w - *x0, *y0 - r.y, r.y + r.h - *y0};
    for (int i = 0; i < 4; i++) {
        if (p[i] == 0.0) {
            if (q[i] < 0.0)
                return 0;
        } else {
            double t = q[i] / p[i];
            if (p[i] < 0.0) {
                if (t > t1)
                    return 0;
                if (t > t0)
                    t0 = t;
            } else {
                if (t < t0)
                    return 0;
                if (t < t1)
                    t1 = t;
            }
        }
    }
    double ax = *x0 + t0 * dx, ay = *y0 + t0 * dy, bx = *x0 + t1 * dx, by = *y0 + t1 * dy;
    *x0 = ax;
    *y0 = ay;
    *x1 = bx;
    *y1 = by;
    return 1;
}

/* Sutherland-Hodgman: clip polygon p to rectangle r into out. */
static int clip_polygon(const pts *p, tm_rect r, pts *out)
{
    pts a = {0}, b = {0};
    for (size_t i = 0; i < p->n; i++)
        if (pl_pts_push(&a, p->x[i], p->y[i]))
            goto oom;
    for (int edge = 0; edge < 4; edge++) {
        b.n = 0;
        for (size_t i = 0; i < a.n; i++) {
            double px = a.x[i], py = a.y[i];
            double qx = a.x[(i + 1) % a.n], qy = a.y[(i + 1) % a.n];
            double dp, dq; /* signed distance inside */
            switch (edge) {
            case 0: dp = px - r.x; dq = qx - r.x; break;
            case 1: dp = r.x + r.w - px; dq = r.x + r.w - qx; break;
            case 2: dp = py - r.y; dq = qy - r.y; break;
            default: dp = r.y + r.h - py; dq = r.y + r.h - qy; break;
            }
            if (dp >= 0.0 && pl_pts_push(&b, px, py))
                goto oom;
            if ((dp >= 0.0) != (dq >= 0.0)) {
                double t = dp / (dp - dq);
                if (pl_pts_push(&b, px + t * (qx - px), py + t * (qy - py)))
                    goto oom;
            }
        }
        pts tmp = a;
        a = b;
        b = tmp;
    }
    pl_pts_free(&b);
    *out = a;
    return 0;
oom:
    pl_pts_free(&a);
    pl_pts_free(&b);
    return -1;
}

/* Draw a pixel-space polyline with the style's dash pattern. */
void pl_dashed_polyline(tm_image *img, const double *x, const double *y, size_t n,
                        double lw, tm_dash dash, tm_rgb c, double alpha, const sizes *z)
{
    if (dash == TM_DASH_SOLID || n < 2) {
        tm_image_polyline(img, x, y, n, lw, c, alpha);
        return;
    }
    double on = dash == TM_DASH_DASHED ? 4.0 * lw + 6.0 * z->s : fmax(1.0, 0.6 * lw);
    double off = dash == TM_DASH_DASHED ? 2.5 * lw + 4.0 * z->s : 1.5 * lw + 3.0 * z->s;
    double seg_x[2], seg_y[2];
    int drawing = 1;     /* in a dash (else in a gap) */
    double remain = on;  /* length left of the current dash or gap */
    for (size_t i = 1; i < n; i++) {
        double x0 = x[i - 1], y0 = y[i - 1], dx = x[i] - x0, dy = y[i] - y0;
        double len = hypot(dx, dy), s = 0.0;
        while (s < len) {
            double e = fmin(len, s + remain);
            if (drawing) {
                seg_x[0] = x0 + dx * s / len;
                seg_y[0] = y0 + dy * s / len;
                seg_x[1] = x0 + dx * e / len;
                seg_y[1] = y0 + dy * e / len;
                tm_image_polyline(img, seg_x, seg_y, 2, lw, c, alpha);
            }
            remain -= e - s;
            s = e;
            if (remain <= 1e-6) {
                drawing = !drawing;
                remain = drawing ? on : off;
            }
        }
    }
}

/* Map data points to pixels and draw them as a clipped, dashed polyline. */
int pl_draw_data_line(tm_fig *f, const double *x, const double *y, size_t n,
                      const tm_style *st, const sizes *z)
{
    double lw = line_width(z, st->width);
    tm_rect r = grow(f->plot, lw + 4.0);
    pts run = {0};
    int have_prev = 0;
    double px = 0, py = 0;
    for (size_t i = 0; i <= n; i++) {
        int ok = i < n;
        double qx = 0, qy = 0;
        if (ok) {
            qx = px_of(f, x[i]);
            qy = py_of(f, y[i]);
            ok = isfinite(qx) && isfinite(qy);
        }
        int keep = 0; /* the run goes on through point i */
        if (ok && have_prev) {
            double ax = px, ay = py, bx = qx, by = qy;
            if (pl_clip_segment(r, &ax, &ay, &bx, &by)) {
                if (run.n == 0 && pl_pts_push(&run, ax, ay))
                    goto oom;
                if (pl_pts_push(&run, bx, by))
                    goto oom;
                keep = bx == qx && by == qy; /* else it left the box */
            }
        }
        if (!keep && run.n) {
            pl_dashed_polyline(f->img, run.x, run.y, run.n, lw, st->dash, st->color, st->alpha, z);
            run.n = 0;
        }
        have_prev = ok;
        px = qx;
        py = qy;
    }
    pl_pts_free(&run);
    return 0;
oom:
    pl_pts_free(&run);
    return -1;
}

void pl_draw_marker(tm_image *img, tm_marker mk, double cx, double cy, double d, tm_rgb c,
                    double alpha, const sizes *z)
{
    double r = d / 2.0, x[24], y[24];
    size_t n = 0;
    switch (mk) {
    case TM_MARKER_CIRCLE:
        for (n = 0; n < 20; n++) {
            x[n] = cx + r * cos(2 * M_PI * (double)n / 20.0);
            y[n] = cy + r * sin(2 * M_PI * (double)n / 20.0);
        }
        break;
    case TM_MARKER_SQUARE: {
        double q = r * 0.88;
        double sx[4] = {-q, q, q, -q}, sy[4] = {-q, -q, q, q};
        for (n = 0; n < 4; n++) {
            x[n] = cx + sx[n];
            y[n] = cy + sy[n];
        }
        break;
    }
    case TM_MARKER_TRIANGLE:
        for (n = 0; n < 3; n++) {
            double a = -M_PI / 2.0 + 2.0 * M_PI * (double)n / 3.0;
            x[n] = cx + r * 1.1 * cos(a);
            y[n] = cy + r * 1.1 * sin(a) + r * 0.15;
        }
        break;
    case TM_MARKER_DIAMOND: {
        double sx[4] = {0, r, 0, -r}, sy[4] = {-r * 1.1, 0, r * 1.1, 0};
        for (n = 0; n < 4; n++) {
            x[n] = cx + sx[n];
            y[n] = cy + sy[n];
        }
        break;
    }
    case TM_MARKER_CROSS: {
        double lw = fmax(1.0, 0.22 * d);
        double ax[2] = {cx - r, cx + r}, ay[2] = {cy - r, cy + r}, by[2] = {cy + r, cy - r};
        tm_image_polyline(img, ax, ay, 2, lw, c, alpha);
        tm_image_polyline(img, ax, by, 2, lw, c, alpha);
        return;
    }
    default:
        return;
    }
    tm_image_polygon(img, x, y, n, c, alpha);
    x[n] = x[0];
    y[n] = y[0];
    tm_image_polyline(img, x, y, n + 1, fmax(1.0, 1.2 * z->s), mix(c, BLACK, 0.45), alpha);
}

void pl_draw_markers(tm_fig *f, const element *e, const sizes *z)
{
    double d = e->style.marker_size * z->s;
    tm_rect r = grow(f->plot, d);
    for (size_t i = 0; i < e->n; i++) {
        double px = px_of(f, e->x[i]), py = py_of(f, e->y[i]);
        if (isfinite(px) && isfinite(py) && px >= r.x && px <= r.x + r.w && py >= r.y && py <= r.y + r.h)
            pl_draw_marker(f->img, e->style.marker, px, py, d, e->style.color, e->style.alpha, z);
    }
}

int pl_fill_clipped(tm_fig *f, const pts *poly, tm_rgb c, double alpha)
{
    pts cl = {0};
    if (clip_polygon(poly, grow(f->plot, 3.0), &cl))
        return -1;
    tm_image_polygon(f->img, cl.x, cl.y, cl.n, c, alpha);
    pl_pts_free(&cl);
    return 0;
}

/* Fill (and outline) the band over the finite points i..j-1. */
static int band_run(tm_fig *f, const element *e, size_t i, size_t j, const sizes *z)
{
    pts p = {0};
    int rc = -1;
    for (size_t k = i; k < j; k++)
        if (pl_pts_push(&p, px_of(f, e->x[k]), py_of(f, e->y2[k])))
            goto done;
    for (size_t k = j; k-- > i;)
        if (pl_pts_push(&p, px_of(f, e->x[k]), py_of(f, e->y[k])))
            goto done;
    if (pl_fill_clipped(f, &p, e->style.color, e->style.alpha))
        goto done;
    if (e->style.width > 0.0) {
        tm_style s = e->style;
        s.alpha = fmin(1.0, e->style.alpha * 2.0 + 0.2);
        if (pl_draw_data_line(f, e->x + i, e->y + i, j - i, &s, z) ||
            pl_draw_data_line(f, e->x + i, e->y2 + i, j - i, &s, z))
            goto done;
    }
    rc = 0;
done:
    pl_pts_free(&p);
    return rc;
}

int pl_draw_band(tm_fig *f, const element *e, const sizes *z)
{
    size_t i = 0;
    while (i < e->n) {
        size_t j = i;
        while (j < e->n && isfinite(px_of(f, e->x[j])) && isfinite(py_of(f, e->y[j])) &&
               isfinite(py_of(f, e->y2[j])))
            j++;
        if (j - i >= 2 && band_run(f, e, i, j, z))
            return -1;
        i = j + 1;
    }
    return 0;
}

int pl_draw_polygon(tm_fig *f, const element *e, const sizes *z)
{
    pts p = {0};
    for (size_t k = 0; k < e->n; k++) {
        double px = px_of(f, e->x[k]), py = py_of(f, e->y[k]);
        if (isfinite(px) && isfinite(py) && pl_pts_push(&p, px, py)) {
            pl_pts_free(&p);
            return -1;
        }
    }
    int rc = p.n >= 3 ? pl_fill_clipped(f, &p, e->style.color, e->style.alpha) : 0;
    pl_pts_free(&p);
    if (rc == 0 && e->style.width > 0.0 && e->n >= 3) {
        double *x = malloc((e->n + 1) * sizeof *x), *y = malloc((e->n + 1) * sizeof *y);
        if (!x || !y) {
            free(x);
            free(y);
            return -1;
        }
        memcpy(x, e->x, e->n * sizeof *x);
        memcpy(y, e->y, e->n * sizeof *y);
        x[e->n] = e->x[0];
        y[e->n] = e->y[0];
        tm_style s = e->style;
        s.alpha = 1.0;
        rc = pl_draw_data_line(f, x, y, e->n + 1, &s, z);
        free(x);
        free(y);
    }
    return rc;
}

void pl_draw_refline(tm_fig *f, const element *e, const sizes *z)
{
    double x[2], y[2];
    if (e->axis == TM_AXIS_Y) {
        double py = py_of(f, e->value);
        if (!isfinite(py))
            return;
        x[0] = f->plot.x;
        x[1] = f->plot.x + f->plot.w;
        y[0] = y[1] = py;
    } else {
        double px = px_of(f, e->value);
        if (!isfinite(px))
            return;
        x[0] = x[1] = px;
        y[0] = f->plot.y;
        y[1] = f->plot.y + f->plot.h;
    }
    pl_dashed_polyline(f->img, x, y, 2, line_width(z, e->style.width), e->style.dash, e->style.color,
                       e->style.alpha, z);
}
