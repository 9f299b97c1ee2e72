/*
 * raster.c — the C side of the raster layer (terramc/output.h): the series palette, text
 * with a small markup over the Hershey fonts, and atomic PNG writes.
 *
 * Markup: "^{...}" superscript and "_{...}" subscript (0.7 of the size, raised 0.55 / lowered
 * 0.28 of the capital height, nesting allowed), and the symbols \sigma \pm \times \deg \mu,
 * which the ASCII-only Hershey fonts lack: they are drawn as anti-aliased strokes in the
 * glyph box of the text. An unknown "\name" is drawn as written. The text is split into runs
 * (plain ASCII or one symbol) laid out along the baseline; rotated text maps the run
 * positions (u along the baseline, v up) to the image by (x - v, y - u).
 */
#include "terramc/output.h"

#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

tm_rgb tm_palette(size_t i)
{
    static const tm_rgb okabe_ito[8] = {
        {0, 114, 178},   /* blue */
        {213, 94, 0},    /* vermillion */
        {0, 158, 115},   /* bluish green */
        {230, 159, 0},   /* orange */
        {204, 121, 167}, /* reddish purple */
        {86, 180, 233},  /* sky blue */
        {240, 228, 66},  /* yellow */
        {0, 0, 0}        /* black */
    };
    return okabe_ito[i % 8];
}

tm_status tm_write_bytes(FILE *fp, const unsigned char *buf, size_t len, const char *what,
                         tm_error *err)
{
    errno = 0;
    if (fwrite(buf, 1, len, fp) != len || fflush(fp) != 0)
        return tm_error_set(err, TM_EIO, "cannot write %s: %s", what,
                            errno ? strerror(errno) : "write error");
    return TM_OK;
}

tm_status tm_image_write_png(const tm_image *img, const char *path, tm_error *err)
{
    unsigned char *png = NULL;
    size_t len = 0;
    tm_status st = tm_image_encode_png(img, &png, &len, err);
    if (st != TM_OK)
        return st;
    tm_atomic_file f;
    st = tm_atomic_open(&f, path, err);
    if (st == TM_OK) {
        st = tm_write_bytes(f.fp, png, len, path, err);
        if (st == TM_OK)
            st = tm_atomic_commit(&f, err);
        else
            tm_atomic_abort(&f);
    }
    free(png);
    return st;
}

/* ---------------------------------------------------------------- markup text */

enum { SYM_NONE = 0, SYM_SIGMA, SYM_PM, SYM_TIMES, SYM_DEG, SYM_MU };

static const struct {
    const char *name;
    int sym;
    double width; /* advance in capital heights */
} symbols[] = {
    {"sigma", SYM_SIGMA, 0.80}, {"pm", SYM_PM, 0.86}, {"times", SYM_TIMES, 0.78},
    {"deg", SYM_DEG, 0.46},     {"mu", SYM_MU, 0.80},
};

/* One run of text: plain characters [s, s+len) or one symbol, at size cap, raised by rise. */
typedef struct run {
    const char *s;
    size_t len;
    int sym;
    double cap, rise;
} run;

enum { MAX_RUNS = 128, MAX_DEPTH = 8 };

/* Split markup into runs; returns the count. */
static size_t parse_runs(const char *m, double cap, run *runs)
{
    size_t n = 0;
    double caps[MAX_DEPTH], rises[MAX_DEPTH];
    int depth = 0;
    caps[0] = cap;
    rises[0] = 0.0;
    const char *p = m;
    while (*p && n < MAX_RUNS) {
        if ((p[0] == '^' || p[0] == '_') && p[1] == '{' && depth + 1 < MAX_DEPTH) {
            double c = caps[depth];
            rises[depth + 1] = rises[depth] + (p[0] == '^' ? 0.55 * c : -0.28 * c);
            caps[depth + 1] = 0.7 * c;
            depth++;
            p += 2;
            continue;
        }
        if (p[0] == '}' && depth > 0) {
            depth--;
            p++;
            continue;
        }
        if (p[0] == '\\') {
            size_t k;
            for (k = 0; k < sizeof symbols / sizeof *symbols; k++) {
                size_t l = strlen(symbols[k].name);
                if (!strncmp(p + 1, symbols[k].name, l)) {
                    runs[n++] = (run){p, 0, symbols[k].sym, caps[depth], rises[depth]};
                    p += 1 + l;
                    break;
                }
            }
            if (k < sizeof symbols / sizeof *symbols)
                continue;
        }
        /* plain characters up to the next markup character */
        const char *q = p + 1;
        while (*q && *q != '\\' && !((*q == '^' || *q == '_') && q[1] == '{') && !(*q == '}' && depth > 0))
            q++;
        runs[n++] = (run){p, (size_t)(q - p), SYM_NONE, caps[depth], rises[depth]};
        p = q;
    }
    return n;
}

static double sym_width(int sym)
{
    for (size_t k = 0; k < sizeof symbols / sizeof *symbols; k++)
        if (symbols[k].sym == sym)
            return symbols[k].width;
    return 0.0;
}

/* Width, ascent and descent of one run. */
static void run_size(const run *r, int bold, double *w, double *asc, double *desc)
{
    if (r->sym) {
        *w = sym_width(r->sym) * r->cap;
        *asc = r->cap * (r->sym == SYM_PM ? 0.9 : r->sym == SYM_DEG ? 1.0 : 0.7);
        *desc = r->sym == SYM_MU ? 0.32 * r->cap : 0.0;
        return;
    }
    char buf[512];
    size_t l = r->len < sizeof buf - 1 ? r->len : sizeof buf - 1;
    memcpy(buf, r->s, l);
    buf[l] = '\0';
    tm_image_text_plain_size(buf, r->cap, bold, w, asc, desc);
    /* OpenCV reports the font's full descent; text without descending glyphs has none */
    if (!strpbrk(buf, "gjpqy,;()[]{}_|$@Q"))
        *desc = fmin(*desc, 0.1 * r->cap);
}

void tm_text_measure(const char *markup, double cap_px, int bold, tm_text_metrics *m)
{
    run runs[MAX_RUNS];
    size_t n = parse_runs(markup ? markup : "", cap_px, runs);
    m->width = 0.0;
    m->ascent = 0.0;
    m->descent = 0.0;
    for (size_t i = 0; i < n; i++) {
        double w, a, d;
        run_size(&runs[i], bold, &w, &a, &d);
        m->width += w;
        m->ascent = fmax(m->ascent, a + runs[i].rise);
        m->descent = fmax(m->descent, d - runs[i].rise);
    }
}

/* Stroke a symbol's polyline given in capital-height units relative to (u0, rise). */
typedef struct pen {
    tm_image *img;
    double x, y;  /* text origin in the image */
    int rot;      /* rotate90 */
    double u0, v0, cap, width;
    tm_rgb color;
} pen;

static void stroke(const pen *p, const double (*pts)[2], size_t n)
{
    double x[32], y[32];
    for (size_t i = 0; i < n && i < 32; i++) {
        double u = p->u0 + pts[i][0] * p->cap, v = p->v0 + pts[i][1] * p->cap;
        x[i] = p->rot ? p->x - v : p->x + u;
        y[i] = p->rot ? p->y - u : p->y - v;
    }
    tm_image_polyline(p->img, x, y, n < 32 ? n : 32, p->width, p->color, 1.0);
}

static void ellipse(const pen *p, double cu, double cv, double ru, double rv)
{
    double pts[25][2];
    for (int i = 0; i <= 24; i++) {
        double a = 2.0 * M_PI * i / 24.0;
        pts[i][0] = cu + ru * cos(a);
        pts[i][1] = cv + rv * sin(a);
    }
    stroke(p, (const double (*)[2])pts, 25);
}

static void draw_symbol(const pen *p, int sym)
{
    switch (sym) {
    case SYM_SIGMA: {
        ellipse(p, 0.34, 0.29, 0.25, 0.29);
        static const double bar[2][2] = {{0.34, 0.58}, {0.76, 0.58}};
        stroke(p, bar, 2);
        break;
    }
    case SYM_PM: {
        static const double h[2][2] = {{0.10, 0.52}, {0.76, 0.52}};
        static const double v[2][2] = {{0.43, 0.19}, {0.43, 0.85}};
        static const double b[2][2] = {{0.10, 0.02}, {0.76, 0.02}};
        stroke(p, h, 2);
        stroke(p, v, 2);
        stroke(p, b, 2);
        break;
    }
    case SYM_TIMES: {
        static const double a[2][2] = {{0.14, 0.12}, {0.62, 0.60}};
        static const double b[2][2] = {{0.14, 0.60}, {0.62, 0.12}};
        stroke(p, a, 2);
        stroke(p, b, 2);
        break;
    }
    case SYM_DEG:
        ellipse(p, 0.22, 0.82, 0.14, 0.14);
        break;
    case SYM_MU: {
        static const double s[2][2] = {{0.12, -0.32}, {0.12, 0.64}};
        static const double bowl[8][2] = {{0.12, 0.22}, {0.17, 0.06}, {0.28, 0.0}, {0.40, 0.0},
                                          {0.52, 0.06}, {0.60, 0.18}, {0.60, 0.64}, {0.60, 0.64}};
        static const double r[3][2] = {{0.60, 0.64}, {0.60, 0.06}, {0.70, 0.0}};
        stroke(p, s, 2);
        stroke(p, bowl, 7);
        stroke(p, r, 3);
        break;
    }
    default:
        break;
    }
}

void tm_image_text(tm_image *img, const char *markup, double x, double y, double cap_px,
                   int bold, int rotate90, tm_rgb color)
{
    run runs[MAX_RUNS];
    size_t n = parse_runs(markup ? markup : "", cap_px, runs);
    double u = 0.0;
    for (size_t i = 0; i < n; i++) {
        const run *r = &runs[i];
        double w, a, d;
        run_size(r, bold, &w, &a, &d);
        if (r->sym) {
            pen p = {img, x, y, rotate90, u, r->rise, r->cap,
                     (r->cap < 26.0 ? 1.3 : 2.3) + (bold ? 0.6 : 0.0), color};
            draw_symbol(&p, r->sym);
        } else {
            char buf[512];
            size_t l = r->len < sizeof buf - 1 ? r->len : sizeof buf - 1;
            memcpy(buf, r->s, l);
            buf[l] = '\0';
            double px = rotate90 ? x - r->rise : x + u, py = rotate90 ? y - u : y - r->rise;
            tm_image_text_plain(img, buf, px, py, r->cap, bold, rotate90, color);
        }
        u += w;
    }
}
