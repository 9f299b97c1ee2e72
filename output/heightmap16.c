/*
 * heightmap16.c — a 2-D road as a 16-bit grayscale PNG plus a JSON sidecar, and its reader
 * (terramc/output.h).
 *
 * Quantisation: z = z_offset_m + z_scale_m * p, p in 0..65535, with z_offset_m = min z and
 * z_scale_m = (max z - min z) / 65535; p = round((z - z_offset_m) / z_scale_m), so a value
 * read back is within z_scale_m / 2 of the original (for a class E field of +-0.2 m that is
 * 3 micrometres). Layout: column ix = x index, row 0 = the left edge (largest v), as the
 * road is seen from above travelling to the right; the same orientation as the heightmap
 * figure. The sidecar (cJSON, numbers printed so that they read back exactly) carries
 * everything needed to rebuild the grid: format, z_offset_m, z_scale_m, dx_m, dy_m, nx, ny,
 * x0_m, v0_m and a line describing the layout.
 */
#include "terramc/output.h"

#include <cjson/cJSON.h>

#include <errno.h>
#include <stdint.h>
#include <stdio.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define FORMAT_NAME "terramc heightmap16 v1"

struct tm_heightmap16 {
    tm_grid grid;
    double *z;
    double scale;
};

tm_status tm_heightmap16_sidecar_path(const char *png_path, char *buf, size_t len,
                                      tm_error *err)
{
    const char *slash = strrchr(png_path, '/');
    const char *base = slash ? slash + 1 : png_path;
    const char *dot = strrchr(base, '.');
    size_t stem = dot && dot != base ? (size_t)(dot - png_path) : strlen(png_path);
    if (dot && !strcmp(dot, ".json"))
        return tm_error_set(err, TM_EINVAL, "heightmap path '%s' ends in .json, the sidecar's own "
                                            "extension: give a .png path", png_path);
    if (stem + 6 > len)
        return tm_error_set(err, TM_EINVAL, "heightmap path '%s' is too long (at most %zu characters)",
                            png_path, len > 6 ? len - 6 : 0);
    memcpy(buf, png_path, stem);
    memcpy(buf + stem, ".json", 6);
    return TM_OK;
}

/* Quantise the grid: pixels (malloc'ed) and the sidecar text (cJSON_free). */
static tm_status encode(const tm_grid *g, unsigned char **png, size_t *png_len, char **json,
                        tm_error *err)
{
    *png = NULL;
    *json = NULL;
    if (!g || !g->z || g->nx < 1 || g->ny < 1)
        return tm_error_set(err, TM_EINVAL, "a 16-bit heightmap needs a grid of at least 1 x 1 samples");
    if (g->nx > TM_IMAGE_MAX_SIDE || g->ny > TM_IMAGE_MAX_SIDE)
        return tm_error_set(err, TM_EINVAL, "a %zu x %zu grid is too large for a 16-bit heightmap PNG: "
                                            "at most %d samples each way", g->nx, g->ny, TM_IMAGE_MAX_SIDE);
    if (!(g->dx > 0.0) || !(g->dy > 0.0) || !isfinite(g->dx) || !isfinite(g->dy) ||
        !isfinite(g->x0) || !isfinite(g->v0))
        return tm_error_set(err, TM_EINVAL, "16-bit heightmap: spacings dx = %g, dy = %g must be finite "
                                            "and > 0 m, and x0, v0 finite", g->dx, g->dy);
    size_t nx = g->nx, ny = g->ny, n = nx * ny;
    double lo = INFINITY, hi = -INFINITY;
    for (size_t i = 0; i < n; i++) {
        if (!isfinite(g->z[i]))
            return tm_error_set(err, TM_EINVAL, "16-bit heightmap: height %zu (ix %zu, iy %zu) is %g; "
                                                "every height must be finite", i, i / ny, i % ny, g->z[i]);
        lo = fmin(lo, g->z[i]);
        hi = fmax(hi, g->z[i]);
    }
    double scale = hi > lo ? (hi - lo) / 65535.0 : 1e-9;
    uint16_t *pix = malloc(n * sizeof *pix);
    if (!pix)
        return tm_error_set(err, TM_ENOMEM, "out of memory for %zu x %zu pixels", nx, ny);
    for (size_t row = 0; row < ny; row++)
        for (size_t col = 0; col < nx; col++) {
            double q = round((g->z[col * ny + (ny - 1 - row)] - lo) / scale);
            pix[row * nx + col] = (uint16_t)(q < 0.0 ? 0.0 : q > 65535.0 ? 65535.0 : q);
        }
    tm_status st = tm_png16_encode(pix, (int)nx, (int)ny, png, png_len, err);
    free(pix);
    if (st != TM_OK)
        return st;
    cJSON *o = cJSON_CreateObject();
    if (o) {
        cJSON_AddStringToObject(o, "format", FORMAT_NAME);
        cJSON_AddStringToObject(o, "layout", "z = z_offset_m + z_scale_m * pixel; column ix: x = x0_m + ix*dx_m; "
                                             "row r: v = v0_m + (ny-1-r)*dy_m (row 0 = left edge)");
        cJSON_AddNumberToObject(o, "z_offset_m", lo);
        cJSON_AddNumberToObject(o, "z_scale_m", scale);
        cJSON_AddNumberToObject(o, "dx_m", g->dx);
        cJSON_AddNumberToObject(o, "dy_m", g->dy);
        cJSON_AddNumberToObject(o, "nx", (double)nx);
        cJSON_AddNumberToObject(o, "ny", (double)ny);
        cJSON_AddNumberToObject(o, "x0_m", g->x0);
        cJSON_AddNumberToObject(o, "v0_m", g->v0);
        *json = cJSON_Print(o);
        cJSON_Delete(o);
    }
    if (!*json) {
        free(*png);
        *png = NULL;
        return tm_error_set(err, TM_ENOMEM, "out of memory for the heightmap sidecar");
    }
    return TM_OK;
}

tm_status tm_heightmap16_write_fp(const tm_grid *grid, FILE *png, FILE *json, tm_error *err)
{
    unsigned char *buf;
    size_t len;
    char *text;
    tm_status st = encode(grid, &buf, &len, &text, err);
    if (st != TM_OK)
        return st;
    st = tm_write_bytes(png, buf, len, "the 16-bit heightmap PNG", err);
    if (st == TM_OK) {
        st = tm_write_bytes(json, (const unsigned char *)text, strlen(text), "the heightmap sidecar", err);
        if (st == TM_OK) /* cJSON_Print leaves no final newline */
            st = tm_write_bytes(json, (const unsigned char *)"\n", 1, "the heightmap sidecar", err);
    }
    free(buf);
    cJSON_free(text);
    return st;
}

tm_status tm_heightmap16_write(const tm_grid *grid, const char *png_path, tm_error *err)
{
    char side[4096];
    tm_status st = tm_heightmap16_sidecar_path(png_path, side, sizeof side, err);
    if (st != TM_OK)
        return st;
    tm_atomic_file fp, fj;
    if ((st = tm_atomic_open(&fp, png_path, err)) != TM_OK)
        return st;
    if ((st = tm_atomic_open(&fj, side, err)) != TM_OK) {
        tm_atomic_abort(&fp);
        return st;
    }
    st = tm_heightmap16_write_fp(grid, fp.fp, fj.fp, err);
    if (st != TM_OK) {
        tm_atomic_abort(&fp);
        tm_atomic_abort(&fj);
        return st;
    }
    if ((st = tm_atomic_commit(&fj, err)) != TM_OK) {
        tm_atomic_abort(&fp);
        return st;
    }
    if ((st = tm_atomic_commit(&fp, err)) != TM_OK)
        remove(side); /* no sidecar without its image */
    return st;
}

/* ---------------------------------------------------------------- reading */

static tm_status slurp(const char *path, char **out, tm_error *err)
{
    *out = NULL;
    FILE *f = fopen(path, "rb");
    if (!f)
        return tm_error_set(err, TM_EIO, "cannot read '%s': %s", path, strerror(errno));
    char *s = NULL;
    size_t len = 0, cap = 0;
    for (;;) {
        if (len + 4096 + 1 > cap) {
            size_t nc = cap ? 2 * cap : 8192;
            char *t = realloc(s, nc);
            if (!t) {
                free(s);
                fclose(f);
                return tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
            }
            s = t;
            cap = nc;
        }
        size_t r = fread(s + len, 1, 4096, f);
        len += r;
        if (r < 4096)
            break;
    }
    int bad = ferror(f);
    fclose(f);
    if (bad) {
        free(s);
        return tm_error_set(err, TM_EIO, "cannot read '%s'", path);
    }
    s[len] = '\0';
    *out = s;
    return TM_OK;
}

static tm_status get_num(const cJSON *o, const char *key, const char *path, double *v, tm_error *err)
{
    const cJSON *it = cJSON_GetObjectItemCaseSensitive(o, key);
    if (!cJSON_IsNumber(it) || !isfinite(it->valuedouble))
        return tm_error_set(err, TM_EFORMAT, "'%s': key \"%s\" is missing or not a finite number", path, key);
    *v = it->valuedouble;
    return TM_OK;
}

/* The width and height a PNG declares, read from its IHDR chunk (PNG, ISO/IEC 15948 §5.2 and
 * §11.2.2: the 8-byte signature, then the IHDR chunk's length 13, "IHDR", width and height as
 * 4-byte big-endian numbers). Read before decoding, so that a header declaring 32767 x 32767
 * pixels is refused against the sidecar without the decoder allocating for it. */
static tm_status png_declared_size(const char *path, double *w, double *h, tm_error *err)
{
    static const unsigned char sig[8] = {0x89, 'P', 'N', 'G', 0x0d, 0x0a, 0x1a, 0x0a};
    unsigned char b[24];
    FILE *f = fopen(path, "rb");
    if (!f)
        return tm_error_set(err, TM_EIO, "cannot read '%s': %s", path, strerror(errno));
    size_t got = fread(b, 1, sizeof b, f);
    fclose(f);
    if (got != sizeof b || memcmp(b, sig, sizeof sig) || memcmp(b + 12, "IHDR", 4))
        return tm_error_set(err, TM_EFORMAT, "'%s' is not a PNG file (no PNG signature and IHDR header)",
                            path);
    *w = (double)(((uint32_t)b[16] << 24) | ((uint32_t)b[17] << 16) | ((uint32_t)b[18] << 8) | b[19]);
    *h = (double)(((uint32_t)b[20] << 24) | ((uint32_t)b[21] << 16) | ((uint32_t)b[22] << 8) | b[23]);
    return TM_OK;
}

tm_status tm_heightmap16_read(const char *png_path, tm_heightmap16 **out, tm_error *err)
{
    *out = NULL;
    char side[4096];
    tm_status st = tm_heightmap16_sidecar_path(png_path, side, sizeof side, err);
    if (st != TM_OK)
        return st;
    char *text;
    if ((st = slurp(side, &text, err)) != TM_OK)
        return st;
    cJSON *o = cJSON_Parse(text);
    free(text);
    if (!cJSON_IsObject(o)) {
        cJSON_Delete(o);
        return tm_error_set(err, TM_EFORMAT, "'%s' is not a JSON object", side);
    }
    double off = 0, scale = 0, dx = 0, dy = 0, nx = 0, ny = 0, x0 = 0, v0 = 0;
    const cJSON *fmt = cJSON_GetObjectItemCaseSensitive(o, "format");
    if (!cJSON_IsString(fmt) || strcmp(fmt->valuestring, FORMAT_NAME))
        st = tm_error_set(err, TM_EFORMAT, "'%s': key \"format\" must be \"%s\"", side, FORMAT_NAME);
    if (st == TM_OK) st = get_num(o, "z_offset_m", side, &off, err);
    if (st == TM_OK) st = get_num(o, "z_scale_m", side, &scale, err);
    if (st == TM_OK) st = get_num(o, "dx_m", side, &dx, err);
    if (st == TM_OK) st = get_num(o, "dy_m", side, &dy, err);
    if (st == TM_OK) st = get_num(o, "nx", side, &nx, err);
    if (st == TM_OK) st = get_num(o, "ny", side, &ny, err);
    if (st == TM_OK) st = get_num(o, "x0_m", side, &x0, err);
    if (st == TM_OK) st = get_num(o, "v0_m", side, &v0, err);
    cJSON_Delete(o);
    if (st != TM_OK)
        return st;
    if (!(scale > 0.0) || !(dx > 0.0) || !(dy > 0.0))
        return tm_error_set(err, TM_EFORMAT, "'%s': z_scale_m = %g, dx_m = %g, dy_m = %g must be > 0",
                            side, scale, dx, dy);
    if (!(nx >= 1 && nx <= TM_IMAGE_MAX_SIDE && nx == floor(nx)) ||
        !(ny >= 1 && ny <= TM_IMAGE_MAX_SIDE && ny == floor(ny)))
        return tm_error_set(err, TM_EFORMAT, "'%s': nx = %g, ny = %g must be whole numbers in [1, %d]",
                            side, nx, ny, TM_IMAGE_MAX_SIDE);
    double dw = 0, dh = 0;
    if ((st = png_declared_size(png_path, &dw, &dh, err)) != TM_OK)
        return st;
    if (dw != nx || dh != ny)
        return tm_error_set(err, TM_EFORMAT, "'%s' is %.0fx%.0f pixels but its sidecar '%s' says nx = %g, ny = %g",
                            png_path, dw, dh, side, nx, ny);
    uint16_t *pix;
    int w, h;
    st = tm_png16_read(png_path, &pix, &w, &h, err);
    if (st != TM_OK)
        return st;
    if (w != (int)nx || h != (int)ny) {
        free(pix);
        return tm_error_set(err, TM_EFORMAT, "'%s' is %dx%d pixels but its sidecar '%s' says nx = %g, ny = %g",
                            png_path, w, h, side, nx, ny);
    }
    tm_heightmap16 *hm = calloc(1, sizeof *hm);
    size_t cols = (size_t)w, rows = (size_t)h;
    double *z = hm ? malloc(cols * rows * sizeof *z) : NULL;
    if (!z) {
        free(hm);
        free(pix);
        return tm_error_set(err, TM_ENOMEM, "out of memory for %zu x %zu heights", cols, rows);
    }
    for (size_t row = 0; row < rows; row++)
        for (size_t col = 0; col < cols; col++)
            z[col * rows + (rows - 1 - row)] = off + scale * (double)pix[row * cols + col];
    free(pix);
    hm->z = z;
    hm->scale = scale;
    hm->grid = (tm_grid){cols, rows, dx, dy, x0, v0, z};
    *out = hm;
    return TM_OK;
}

void tm_heightmap16_free(tm_heightmap16 *hm)
{
    if (!hm)
        return;
    free(hm->z);
    free(hm);
}

const tm_grid *tm_heightmap16_grid(const tm_heightmap16 *hm)
{
    return &hm->grid;
}

double tm_heightmap16_scale(const tm_heightmap16 *hm)
{
    return hm->scale;
}
