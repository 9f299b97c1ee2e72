/*
 * plot_colormap.c — colour maps of the figure layer (plot.c): the image layer (a grid of
 * heights on a colormap, box-prefiltered where a pixel spans several samples, sampled
 * bilinearly, with optional relief shading) and its colour bar.
 */
#include "plot_internal.h"

#include <math.h>
#include <stdlib.h>
#include <string.h>

tm_status tm_fig_image(tm_fig *f, const tm_grid *g, tm_colormap map, double vmin, double vmax,
                       int hillshade, tm_error *err)
{
    if (!g || !g->z || g->nx < 2 || g->ny < 2 || !(g->dx > 0.0) || !(g->dy > 0.0) ||
        !isfinite(g->x0) || !isfinite(g->v0))
        return tm_error_set(err, TM_EINVAL, "an image layer needs a grid of at least 2 x 2 samples "
                                            "with spacings > 0 (got %zu x %zu, dx = %g, dy = %g)",
                            g ? g->nx : 0, g ? g->ny : 0, g ? g->dx : 0.0, g ? g->dy : 0.0);
    if (map != TM_COLORMAP_VIRIDIS && map != TM_COLORMAP_TURBO)
        return tm_error_set(err, TM_EINVAL, "colormap %d is not valid: use TM_COLORMAP_VIRIDIS (0) "
                                            "or TM_COLORMAP_TURBO (1)", (int)map);
    if ((!isnan(vmin) && !isfinite(vmin)) || (!isnan(vmax) && !isfinite(vmax)) ||
        (!isnan(vmin) && !isnan(vmax) && !(vmin < vmax)))
        return tm_error_set(err, TM_EINVAL, "colour range [%g, %g] is not valid: give finite "
                                            "vmin < vmax (NAN: the data's range)", vmin, vmax);
    if (g->nx > SIZE_MAX / sizeof(float) / g->ny)
        return tm_error_set(err, TM_ELIMIT, "image layer of %zu x %zu samples is too large", g->nx, g->ny);
    size_t n = g->nx * g->ny;
    double lo = INFINITY, hi = -INFINITY;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(g->z[i]))
            return tm_error_set(err, TM_EINVAL, "image layer: height %zu (ix %zu, iy %zu) is %g, not "
                                                "finite", i, i / g->ny, i % g->ny, g->z[i]);
        lo = fmin(lo, g->z[i]);
        hi = fmax(hi, g->z[i]);
    }
    element *e;
    tm_status st = pl_add_el(f, EL_IMAGE, NULL, NULL, &e, err);
    if (st != TM_OK)
        return st;
    e->z = malloc(n * sizeof *e->z);
    if (!e->z)
        return pl_drop_last(f, err);
    for (size_t i = 0; i < n; i++)
        e->z[i] = (float)g->z[i];
    e->nx = g->nx;
    e->ny = g->ny;
    e->dx = g->dx;
    e->dy = g->dy;
    e->x0 = g->x0;
    e->v0 = g->v0;
    if (isnan(vmin))
        vmin = isnan(vmax) ? lo : fmin(lo, vmax - fabs(vmax) * 1e-9 - 1e-300);
    if (isnan(vmax))
        vmax = hi;
    if (!(vmax > vmin)) {
        double d = fabs(vmin) > 0.0 ? fabs(vmin) * 1e-3 : 1e-6;
        vmin -= d;
        vmax += d;
    }
    e->vmin = vmin;
    e->vmax = vmax;
    e->map = map;
    e->shade = hillshade;
    return TM_OK;
}

static element *last_image(const tm_fig *f)
{
    for (size_t i = f->nel; i-- > 0;)
        if (f->el[i].kind == EL_IMAGE)
            return &f->el[i];
    return NULL;
}

tm_status tm_fig_colorbar(tm_fig *f, const char *title, double factor, tm_error *err)
{
    if (!last_image(f))
        return tm_error_set(err, TM_EINVAL, "a colour bar needs an image layer (tm_fig_image) first");
    if (!(factor > 0.0) || !isfinite(factor))
        return tm_error_set(err, TM_EINVAL, "colour bar factor %g is not valid: it must be finite and > 0", factor);
    if (pl_set_str(&f->cbar_title, title))
        return pl_nomem(err);
    f->has_cbar = 1;
    f->cbar_factor = factor;
    f->rendered = 0;
    return TM_OK;
}

double pl_colorbar_width(tm_fig *f, double len, const sizes *z)
{
    if (!f->has_cbar)
        return 0.0;
    element *im = last_image(f);
    axis_cfg *c = &f->cbar_ax;
    c->scale = TM_SCALE_LINEAR;
    c->factor = f->cbar_factor;
    c->rlo = im->vmin;
    c->rhi = im->vmax;
    pl_make_ticks(c, 0, len, z);
    double w = 2.0 * z->gap + 24.0 * z->s + z->ticklen + 0.5 * z->gap + pl_max_label_width(c, z);
    if (f->cbar_title)
        w += z->gap + pl_label_height(z) * z->axis / z->tick;
    return w;
}

/* Moving average of window k (odd) along one index of a strided float array. */
static void box_filter(float *a, size_t count, size_t stride, size_t lines, size_t lstride,
                       size_t k, double *tmp)
{
    if (k < 3)
        return;
    size_t h = k / 2;
    for (size_t l = 0; l < lines; l++) {
        float *p = a + l * lstride;
        double acc = 0.0;
        tmp[0] = 0.0;
        for (size_t i = 0; i < count; i++) {
            acc += p[i * stride];
            tmp[i + 1] = acc;
        }
        for (size_t i = 0; i < count; i++) {
            size_t lo = i >= h ? i - h : 0, hi = i + h + 1 < count ? i + h + 1 : count;
            p[i * stride] = (float)((tmp[hi] - tmp[lo]) / (double)(hi - lo));
        }
    }
}

/* Bilinear value of a float grid at fractional indices (clamped). */
static double bilinear(const float *z, size_t nx, size_t ny, double fi, double fj)
{
    fi = clampd(fi, 0.0, (double)(nx - 1));
    fj = clampd(fj, 0.0, (double)(ny - 1));
    size_t i = (size_t)fi, j = (size_t)fj;
    if (i >= nx - 1)
        i = nx - 2;
    if (j >= ny - 1)
        j = ny - 2;
    double u = fi - (double)i, v = fj - (double)j;
    return (1 - u) * (1 - v) * z[i * ny + j] + u * (1 - v) * z[(i + 1) * ny + j] +
           (1 - u) * v * z[i * ny + j + 1] + u * v * z[(i + 1) * ny + j + 1];
}

int pl_draw_image(tm_fig *f, const element *e)
{
    size_t nx = e->nx, ny = e->ny, n = nx * ny;
    tm_rgb lut[256];
    if (tm_colormap_lut(e->map, lut, NULL) != TM_OK)
        return -1;
    /* pixel extent of the grid */
    double pxa = px_of(f, e->x0), pxb = px_of(f, e->x0 + (double)(nx - 1) * e->dx);
    double pya = py_of(f, e->v0 + (double)(ny - 1) * e->dy), pyb = py_of(f, e->v0);
    if (!isfinite(pxa) || !isfinite(pxb) || !isfinite(pya) || !isfinite(pyb))
        return 0;
    int c0 = (int)ceil(fmax(fmin(pxa, pxb), f->plot.x) - 0.5), c1 = (int)floor(fmin(fmax(pxa, pxb), f->plot.x + f->plot.w) + 0.5);
    int r0 = (int)ceil(fmax(fmin(pya, pyb), f->plot.y) - 0.5), r1 = (int)floor(fmin(fmax(pya, pyb), f->plot.y + f->plot.h) + 0.5);
    c0 = c0 < (int)f->plot.x ? (int)f->plot.x : c0;
    r0 = r0 < (int)f->plot.y ? (int)f->plot.y : r0;
    c1 = c1 > (int)(f->plot.x + f->plot.w) ? (int)(f->plot.x + f->plot.w) : c1;
    r1 = r1 > (int)(f->plot.y + f->plot.h) ? (int)(f->plot.y + f->plot.h) : r1;
    if (c1 < c0 || r1 < r0)
        return 0;
    int w = c1 - c0 + 1, h = r1 - r0 + 1;
    float *zf = malloc(n * sizeof *zf);
    float *sh = e->shade ? malloc(n * sizeof *sh) : NULL;
    double *tmp = malloc(((nx > ny ? nx : ny) + 1) * sizeof *tmp);
    unsigned char *rgb = malloc((size_t)w * (size_t)h * 3);
    int rc = -1;
    if (!zf || (e->shade && !sh) || !tmp || !rgb)
        goto done;
    memcpy(zf, e->z, n * sizeof *zf);
    /* box prefilter where one pixel spans several samples */
    double spx = fabs(pxb - pxa) / (double)(nx - 1), spy = fabs(pyb - pya) / (double)(ny - 1);
    size_t kx = spx < 1.0 / 1.5 ? ((size_t)lround(1.0 / spx) | 1) : 1;
    size_t ky = spy < 1.0 / 1.5 ? ((size_t)lround(1.0 / spy) | 1) : 1;
    box_filter(zf, nx, ny, ny, 1, kx, tmp);
    box_filter(zf, ny, 1, nx, ny, ky, tmp);
    if (sh) {
        /* directional slope towards the lower right (light from the upper left: -x, +v) */
        double ss = 0.0;
        for (size_t i = 0; i < nx; i++)
            for (size_t j = 0; j < ny; j++) {
                size_t ia = i ? i - 1 : i, ib = i + 1 < nx ? i + 1 : i;
                size_t ja = j ? j - 1 : j, jb = j + 1 < ny ? j + 1 : j;
                double gx = (zf[ib * ny + j] - zf[ia * ny + j]) / ((double)(ib - ia) * e->dx);
                double gv = (zf[i * ny + jb] - zf[i * ny + ja]) / ((double)(jb - ja) * e->dy);
                double s = (gx - gv) / M_SQRT2;
                sh[i * ny + j] = (float)s;
                ss += s * s;
            }
        double norm = 3.0 * sqrt(ss / (double)n);
        for (size_t i = 0; i < n; i++)
            sh[i] = norm > 0.0 ? (float)clampd(sh[i] / norm, -1.0, 1.0) : 0.0f;
    }
    double span = e->vmax - e->vmin;
    for (int r = 0; r < h; r++) {
        double v = y_of(f, (double)(r0 + r));
        double fj = (v - e->v0) / e->dy;
        for (int c = 0; c < w; c++) {
            double x = x_of(f, (double)(c0 + c));
            double fi = (x - e->x0) / e->dx;
            double val = bilinear(zf, nx, ny, fi, fj);
            long idx = lround(clampd((val - e->vmin) / span, 0.0, 1.0) * 255.0);
            tm_rgb col = lut[idx];
            if (sh) {
                double k = 1.0 + 0.4 * bilinear(sh, nx, ny, fi, fj);
                col.r = (unsigned char)lround(clampd(col.r * k, 0, 255));
                col.g = (unsigned char)lround(clampd(col.g * k, 0, 255));
                col.b = (unsigned char)lround(clampd(col.b * k, 0, 255));
            }
            unsigned char *p = rgb + ((size_t)r * (size_t)w + (size_t)c) * 3;
            p[0] = col.r;
            p[1] = col.g;
            p[2] = col.b;
        }
    }
    tm_image_put_rgb(f->img, c0, r0, w, h, rgb);
    rc = 0;
done:
    free(zf);
    free(sh);
    free(tmp);
    free(rgb);
    return rc;
}

int pl_draw_colorbar(tm_fig *f, const sizes *z)
{
    f->cbar = (tm_rect){0, 0, 0, 0};
    if (!f->has_cbar)
        return 0;
    element *im = last_image(f);
    tm_rgb lut[256];
    if (tm_colormap_lut(im->map, lut, NULL) != TM_OK)
        return -1;
    axis_cfg *c = &f->cbar_ax;
    int cx = (int)lround(f->plot.x + f->plot.w + 2.0 * z->gap), cy = (int)f->plot.y;
    int cw = (int)lround(24.0 * z->s), ch = (int)f->plot.h + 1;
    unsigned char *rgb = malloc((size_t)cw * (size_t)ch * 3);
    if (!rgb)
        return -1;
    for (int r = 0; r < ch; r++) {
        long idx = lround((1.0 - (double)r / (double)(ch - 1)) * 255.0);
        for (int k = 0; k < cw; k++) {
            unsigned char *p = rgb + ((size_t)r * (size_t)cw + (size_t)k) * 3;
            p[0] = lut[idx].r;
            p[1] = lut[idx].g;
            p[2] = lut[idx].b;
        }
    }
    /* the frame first: its anti-aliased edge must not tint the end rows */
    stroke_rect(f->img, (tm_rect){cx - 1, cy - 1, cw + 1, ch + 1}, 1.0, BLACK);
    tm_image_put_rgb(f->img, cx, cy, cw, ch, rgb);
    free(rgb);
    f->cbar = (tm_rect){cx, cy, cw, ch};
    double lw = fmax(1.0, 1.2 * z->s), xr = 0.0;
    for (size_t k = 0; k < c->nt; k++) {
        double t = (c->tick[k] - im->vmin) / (im->vmax - im->vmin);
        double py = cy + (ch - 1) * (1.0 - t);
        double tx[2] = {cx + cw, cx + cw + z->ticklen}, ty[2] = {py, py};
        tm_image_polyline(f->img, tx, ty, 2, lw, BLACK, 1.0);
        tm_rect b = pl_draw_text(f, c->tlabel[k], cx + cw + z->ticklen + 0.5 * z->gap, py, z->tick, 0, 0,
                                 TM_ANCHOR_W, BLACK);
        xr = fmax(xr, b.x + b.w);
    }
    if (f->cbar_title) {
        if (xr == 0.0)
            xr = cx + cw + z->ticklen;
        pl_draw_text(f, f->cbar_title, xr + z->gap, cy + ch / 2.0, z->axis, 0, 1, TM_ANCHOR_W, BLACK);
    }
    return 0;
}
