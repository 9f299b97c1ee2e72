/*
 * crg.c — OpenCRG text export and import of a heightfield (docs/road.md §6).
 *
 * What is written (tm_crg_write), line by line:
 *
 *     $CT                               the comment lines, then "written by terramc ..."
 *     ...
 *     $
 *     $ROAD_CRG
 *     REFERENCE_LINE_START_U = x0                   u along the road [m]
 *     REFERENCE_LINE_END_U = x0 + (nx-1) dx
 *     REFERENCE_LINE_INCREMENT = dx
 *     LONG_SECTION_V_RIGHT = v0                     v lateral, positive to the left [m]
 *     LONG_SECTION_V_LEFT = v0 + (ny-1) dy
 *     LONG_SECTION_V_INCREMENT = dy
 *     $
 *     $KD_Definition
 *     #:LRFI                            long records, real (single precision), formatted
 *     D:long section 1,m                ... one per lateral column, v_right first
 *     D:long section N,m
 *     $
 *     $$$$
 *     one data row per u step: N fields of exactly 10 characters, no separator
 *
 * Header values are printed with the fewest digits (15..17) that read back to the same
 * double, so the reference line survives a round trip exactly.
 *
 * Rules of the real format followed here (ASAM OpenCRG 1.2 specification, "OpenCRG data
 * files" and "Road data"; ASAM OpenCRG C API, c-api/baselib/src/crgLoader.c):
 *  - header records hold at most 72 characters: longer comment lines are wrapped, and a
 *    comment line that starts with '$' gets a leading blank (the C API ends any header
 *    block at a line whose first character is '$');
 *  - a block ends with a line "$"; "$$$$" after the $KD_Definition block's "$" ends the
 *    header (the C API only recognises "$$$$" outside a block);
 *  - a data record holds at most 80 characters, i.e. 8 real numbers of 10 characters.
 *    A row with more than 8 long sections is wrapped: ceil(N/8) lines per u step, 8 fields
 *    on each but the last, and every row starts on a new line. (The C API's reader for
 *    "#:LRFI" takes ceil(10 N / 80) lines per record, so an unwrapped row of more than
 *    8 fields would be read as two rows.)
 *  - a missing value is a 10-character placeholder starting with '*': " *missing*";
 *  - OpenCRG needs at least two long sections (the C API refuses fewer), and terramc also
 *    requires two cross sections, so both nx and ny must be >= 2.
 *
 * Number format and precision: each height is printed with "%.7f" and right-aligned in its
 * 10-character field (" 0.0123457", "-0.0111111", " 1.5000000", "-9.9999999"); this fits
 * every |z| < 9.99999995 m, i.e. every realistic road height, with an absolute rounding
 * error <= 5e-8 m (half a unit in the 7th decimal). Larger magnitudes drop decimals until
 * the value fits ("-12.500000": error <= 5e-7 m, ...; up to 9999999999 with no decimals);
 * beyond that an exponent form is used ("1.0000e+10"). The error bound is always half a
 * unit in the last printed digit. A NaN is written as " *missing*"; infinities are refused.
 * (The OpenCRG C API stores "#:LRFI" data as float, adding a relative error of up to
 * 6e-8 on its side.)
 *
 * tm_crg_read is a strict parser of exactly this subset: the three blocks ($CT optional) in
 * any order, each at most once; in $ROAD_CRG the six keys above, each exactly once, and
 * nothing else; in $KD_Definition "#:LRFI" and the channels "D:long section k,m" numbered
 * 1, 2, ...; blank lines, '*' comment lines and '!' inline comments in the header as the
 * format allows; then exactly (END-START)/INCREMENT + 1 rows laid out as above (trailing
 * empty lines allowed). Any deviation is TM_EFORMAT with the file, the line and what was
 * expected.
 */
#include "terramc/terrain.h"
#include "input_util.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>
#include <sys/types.h>

#define CRG_FIELD 10        /* characters per value ("real" numbers, #:LRFI) */
#define CRG_PER_LINE 8      /* values per data record of at most 80 characters */
#define CRG_HEADER_MAX 72   /* characters per header record */
#define CRG_DECIMALS 7      /* decimals of a height when it fits (|z| < 9.99999995 m) */

/* The six $ROAD_CRG keys, in the order they are written. */
enum { K_START_U, K_END_U, K_INC_U, K_V_RIGHT, K_V_LEFT, K_INC_V, K_COUNT };
static const char *const crg_keys[K_COUNT] = {
    "REFERENCE_LINE_START_U", "REFERENCE_LINE_END_U", "REFERENCE_LINE_INCREMENT",
    "LONG_SECTION_V_RIGHT",   "LONG_SECTION_V_LEFT",  "LONG_SECTION_V_INCREMENT",
};

struct tm_crg {
    tm_grid grid;   /* view handed out by tm_crg_grid; grid.z == z */
    double *z;      /* nx*ny heights [m], owned */
};

/* ================================================================== writing */

/* text (n <= CRG_FIELD characters) right-aligned into out[0..CRG_FIELD]. */
static void crg_right_align(char *out, const char *text, int n)
{
    memset(out, ' ', CRG_FIELD);
    memcpy(out + CRG_FIELD - n, text, (size_t)n);
    out[CRG_FIELD] = '\0';
}

/* One height into a 10-character field (out holds 11 bytes). */
static void crg_format_value(double z, char *out)
{
    char buf[64];
    if (isnan(z)) {
        memcpy(out, " *missing*", CRG_FIELD + 1);
        return;
    }
    if (fabs(z) < 1e10) {
        for (int d = CRG_DECIMALS; d >= 0; d--) {
            int n = snprintf(buf, sizeof buf, "%.*f", d, z);
            if (n > 0 && n <= CRG_FIELD) {
                crg_right_align(out, buf, n);
                return;
            }
        }
    }
    for (int d = 6; d >= 0; d--) {
        int n = snprintf(buf, sizeof buf, "%.*e", d, z);
        if (n > 0 && n <= CRG_FIELD) {
            crg_right_align(out, buf, n);
            return;
        }
    }
    /* Not reached for a finite double: "-1e+308" has 7 characters. */
    memcpy(out, " *missing*", CRG_FIELD + 1);
}

/* Shortest "%.{15,16,17}g" text that reads back to v. */
static void crg_format_exact(char *buf, size_t len, double v)
{
    for (int p = 15; p <= 17; p++) {
        snprintf(buf, len, "%.*g", p, v);
        if (strtod(buf, NULL) == v)
            return;
    }
}

/* One comment line of len bytes, wrapped at CRG_HEADER_MAX bytes. */
static void crg_write_comment_line(FILE *fp, const char *s, size_t len)
{
    if (len == 0) {
        fputc('\n', fp);
        return;
    }
    while (len > 0) {
        /* A leading '$' would close the $CT block in OpenCRG readers: indent it. */
        int indent = (s[0] == '$');
        size_t room = CRG_HEADER_MAX - (size_t)indent;
        size_t take = len;
        size_t skip = 0;
        if (len > room) {
            size_t brk = room;
            while (brk > room / 2 && s[brk] != ' ')
                brk--;
            if (s[brk] == ' ' && brk > room / 2) {
                take = brk;   /* break at a blank, which is dropped */
                skip = 1;
            } else {
                take = room;  /* hard break, not inside a UTF-8 sequence */
                while (take > 1 && ((unsigned char)s[take] & 0xC0) == 0x80)
                    take--;
            }
        }
        if (indent)
            fputc(' ', fp);
        fwrite(s, 1, take, fp);
        fputc('\n', fp);
        s += take + skip;
        len -= take + skip;
    }
}

/* The comment: lines separated by "\n", "\r\n" or "\r"; a final separator adds no line. */
static void crg_write_comment(FILE *fp, const char *comment)
{
    const char *p = comment;
    while (*p) {
        size_t len = strcspn(p, "\r\n");
        crg_write_comment_line(fp, p, len);
        p += len;
        if (*p == '\r') {
            p++;
            if (*p == '\n')
                p++;
        } else if (*p == '\n') {
            p++;
        }
    }
}

/* Check grid for an OpenCRG export to name (a path, for messages); val receives the six
 * $ROAD_CRG values. */
static tm_status crg_check_grid(const char *name, const tm_grid *grid, double val[K_COUNT],
                                tm_error *err)
{
    if (!grid)
        return tm_error_set(err, TM_EINVAL, "cannot write OpenCRG file: grid is NULL");
    if (!name || !*name)
        return tm_error_set(err, TM_EINVAL, "cannot write OpenCRG file: empty path");
    const char *path = name;
    if (!grid->z)
        return tm_error_set(err, TM_EINVAL, "cannot write '%s': grid heights z are NULL", path);
    if (grid->nx < 2 || grid->ny < 2)
        return tm_error_set(err, TM_EINVAL,
                            "cannot write '%s': grid is %zu x %zu samples; OpenCRG needs at "
                            "least 2 cross sections (nx >= 2) and 2 long sections (ny >= 2)",
                            path, grid->nx, grid->ny);
    if (grid->nx > SIZE_MAX / grid->ny)
        return tm_error_set(err, TM_EINVAL, "cannot write '%s': grid of %zu x %zu samples "
                            "overflows", path, grid->nx, grid->ny);
    if (!(grid->dx > 0.0 && isfinite(grid->dx)))
        return tm_error_set(err, TM_EINVAL, "cannot write '%s': dx = %g, must be finite and "
                            "> 0", path, grid->dx);
    if (!(grid->dy > 0.0 && isfinite(grid->dy)))
        return tm_error_set(err, TM_EINVAL, "cannot write '%s': dy = %g, must be finite and "
                            "> 0", path, grid->dy);
    val[K_START_U] = grid->x0;
    val[K_END_U] = grid->x0 + (double)(grid->nx - 1) * grid->dx;
    val[K_INC_U] = grid->dx;
    val[K_V_RIGHT] = grid->v0;
    val[K_V_LEFT] = grid->v0 + (double)(grid->ny - 1) * grid->dy;
    val[K_INC_V] = grid->dy;
    for (int k = 0; k < K_COUNT; k++)
        if (!isfinite(val[k]))
            return tm_error_set(err, TM_EINVAL, "cannot write '%s': %s = %g is not finite "
                                "(check x0, v0 and the grid extent)", path, crg_keys[k], val[k]);
    size_t n = grid->nx * grid->ny;
    for (size_t k = 0; k < n; k++)
        if (isinf(grid->z[k]))
            return tm_error_set(err, TM_EINVAL,
                                "cannot write '%s': z[%zu] (ix %zu, iy %zu) is infinite; "
                                "OpenCRG holds finite heights or *missing* (NaN)",
                                path, k, k / grid->ny, k % grid->ny);
    return TM_OK;
}

/* The file's text, to fp (checked grid). */
static void crg_emit(FILE *fp, const tm_grid *grid, const char *comment, const double val[K_COUNT])
{
    fputs("$CT\n", fp);
    if (comment)
        crg_write_comment(fp, comment);
    fputs("written by terramc " TM_VERSION_STRING " (OpenCRG text; heights [m], 7 decimals)\n", fp);
    fputs("$\n$ROAD_CRG\n", fp);
    for (int k = 0; k < K_COUNT; k++) {
        char num[40];
        crg_format_exact(num, sizeof num, val[k]);
        fprintf(fp, "%s = %s\n", crg_keys[k], num);
    }
    fputs("$\n$KD_Definition\n#:LRFI\n", fp);
    for (size_t iy = 0; iy < grid->ny; iy++)
        fprintf(fp, "D:long section %zu,m\n", iy + 1);
    fputs("$\n$$$$\n", fp);

    char line[CRG_PER_LINE * CRG_FIELD + 2];
    for (size_t ix = 0; ix < grid->nx; ix++) {
        const double *row = grid->z + ix * grid->ny;
        size_t used = 0;
        for (size_t iy = 0; iy < grid->ny; iy++) {
            crg_format_value(row[iy], line + used);
            used += CRG_FIELD;
            if (used == CRG_PER_LINE * CRG_FIELD || iy + 1 == grid->ny) {
                line[used] = '\n';
                fwrite(line, 1, used + 1, fp);
                used = 0;
            }
        }
    }
}

tm_status tm_crg_write(const char *path, const tm_grid *grid, const char *comment,
                       tm_error *err)
{
    double val[K_COUNT];
    tm_status st = crg_check_grid(path, grid, val, err);
    if (st != TM_OK)
        return st;
    tm_atomic_file f;
    st = tm_atomic_open(&f, path, err);
    if (st != TM_OK)
        return st;
    crg_emit(f.fp, grid, comment, val);
    return tm_atomic_commit(&f, err);
}

tm_status tm_crg_write_fp(FILE *fp, const char *name, const tm_grid *grid, const char *comment,
                          tm_error *err)
{
    if (!fp)
        return tm_error_set(err, TM_EINVAL, "cannot write OpenCRG file: no stream given (NULL)");
    double val[K_COUNT];
    tm_status st = crg_check_grid(name, grid, val, err);
    if (st != TM_OK)
        return st;
    errno = 0;
    crg_emit(fp, grid, comment, val);
    if (ferror(fp))
        return tm_error_set(err, TM_EIO, "cannot write '%s': %s", name,
                            strerror(errno ? errno : EIO));
    return TM_OK;
}

/* ================================================================== reading */

typedef struct crg_reader {
    FILE *fp;
    const char *path;
    char *line;        /* current line, without its "\n" or "\r\n" */
    size_t cap;
    size_t len;
    size_t lineno;     /* 1-based number of the current line */
    tm_error *err;
    long long bytes;   /* read so far, against TM_CRG_MAX_BYTES */
} crg_reader;

/* Next line: 1, 0 at the end of the file, -1 on an error (recorded). */
static int crg_next_line(crg_reader *r, tm_status *st)
{
    errno = 0;
    ssize_t n = getline(&r->line, &r->cap, r->fp);
    if (n < 0) {
        if (errno == ENOMEM) {
            *st = tm_error_set(r->err, TM_ENOMEM, "out of memory reading '%s'", r->path);
            return -1;
        }
        if (ferror(r->fp)) {
            *st = tm_error_set(r->err, TM_EIO, "cannot read '%s' after line %zu: %s", r->path,
                               r->lineno, errno ? strerror(errno) : "read error");
            return -1;
        }
        return 0;
    }
    r->lineno++;
    r->len = (size_t)n;
    r->bytes += (long long)n;
    if (r->bytes > TM_CRG_MAX_BYTES) {
        *st = tm__input_too_large(r->path, "an OpenCRG file", TM_CRG_MAX_BYTES, r->err);
        return -1;
    }
    if (memchr(r->line, '\0', r->len)) {
        *st = tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: contains a NUL byte; expected "
                           "text", r->path, r->lineno);
        return -1;
    }
    if (r->len > 0 && r->line[r->len - 1] == '\n')
        r->line[--r->len] = '\0';
    if (r->len > 0 && r->line[r->len - 1] == '\r')
        r->line[--r->len] = '\0';
    return 1;
}

static const char *skip_blanks(const char *s)
{
    while (*s == ' ' || *s == '\t')
        s++;
    return s;
}

/* Nothing left but blanks and perhaps an inline comment ("! ..."). */
static int rest_is_empty(const char *s)
{
    s = skip_blanks(s);
    return *s == '\0' || *s == '!';
}

/* Blank line or comment line ('*' or '!' as the first non-blank character). */
static int is_comment(const char *s)
{
    s = skip_blanks(s);
    return *s == '\0' || *s == '*' || *s == '!';
}

/* Length of the keyword (letters, digits, underscores) at s. */
static size_t keyword_len(const char *s)
{
    size_t n = 0;
    while ((s[n] >= 'A' && s[n] <= 'Z') || (s[n] >= 'a' && s[n] <= 'z') ||
           (s[n] >= '0' && s[n] <= '9') || s[n] == '_')
        n++;
    return n;
}

static int keyword_is(const char *s, size_t n, const char *kw)
{
    return strlen(kw) == n && strncasecmp(s, kw, n) == 0;
}

/* A block terminator: '$' in column 1, then nothing but an optional inline comment. */
static int is_block_end(const char *s)
{
    return s[0] == '$' && s[1] != '$' && keyword_len(s + 1) == 0 && rest_is_empty(s + 1);
}

/* Short excerpt of a line for messages. */
static const char *excerpt(const char *s, char *buf, size_t len)
{
    snprintf(buf, len, "%s", s);
    if (strlen(s) >= len && len > 4)
        memcpy(buf + len - 4, "...", 4);
    return buf;
}

/* Number token: optional blanks, a strtod number that uses the whole token, blanks, and
 * then only an inline comment. */
static int parse_header_number(const char *s, double *out)
{
    s = skip_blanks(s);
    size_t n = strcspn(s, " \t!");
    if (n == 0 || n >= 64 || strspn(s, "0123456789+-.eE") < n)
        return 0;
    char tok[64];
    memcpy(tok, s, n);
    tok[n] = '\0';
    char *end;
    errno = 0;
    double v = strtod(tok, &end);
    if (end != tok + n || !isfinite(v) || !rest_is_empty(s + n))
        return 0;
    *out = v;
    return 1;
}

/* One 10-character data field: a number (leading/trailing blanks allowed) or *missing*. */
static int parse_field(const char *f, double *out)
{
    char tok[CRG_FIELD + 1];
    size_t a = 0, b = CRG_FIELD;
    while (a < b && f[a] == ' ')
        a++;
    while (b > a && f[b - 1] == ' ')
        b--;
    if (a == b)
        return 0;
    memcpy(tok, f + a, b - a);
    tok[b - a] = '\0';
    if (strcmp(tok, "*missing*") == 0) {
        *out = NAN;
        return 1;
    }
    if (strspn(tok, "0123456789+-.eE") != b - a)
        return 0;
    char *end;
    double v = strtod(tok, &end);
    if (end != tok + (b - a) || !isfinite(v))
        return 0;
    *out = v;
    return 1;
}

/* Header state collected while parsing. */
typedef struct crg_header {
    double val[K_COUNT];
    size_t key_line[K_COUNT];   /* 0 = not given */
    size_t ct_line, road_line, kd_line, end_line, format_line;
    size_t channels;
} crg_header;

enum { SEC_NONE, SEC_CT, SEC_ROAD, SEC_KD };

static tm_status crg_parse_road_line(crg_reader *r, crg_header *h)
{
    char ex[80];
    const char *s = skip_blanks(r->line);
    size_t kn = keyword_len(s);
    int key = -1;
    for (int k = 0; k < K_COUNT && kn > 0; k++)
        if (keyword_is(s, kn, crg_keys[k]))
            key = k;
    if (kn == 0 || *skip_blanks(s + kn) != '=')
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected 'KEY = value' in the "
                            "$ROAD_CRG block (opened at line %zu), found '%s'", r->path,
                            r->lineno, h->road_line, excerpt(r->line, ex, sizeof ex));
    if (key < 0)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: key '%.*s' is not one terramc "
                            "reads; the $ROAD_CRG block holds REFERENCE_LINE_START_U, "
                            "REFERENCE_LINE_END_U, REFERENCE_LINE_INCREMENT, LONG_SECTION_V_RIGHT, "
                            "LONG_SECTION_V_LEFT, LONG_SECTION_V_INCREMENT", r->path, r->lineno,
                            (int)(kn < 40 ? kn : 40), s);
    if (h->key_line[key])
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: %s given again (first at line "
                            "%zu); each key appears once", r->path, r->lineno, crg_keys[key],
                            h->key_line[key]);
    const char *v = skip_blanks(s + kn) + 1;
    if (!parse_header_number(v, &h->val[key]))
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: %s = '%s' is not a finite "
                            "number; expected e.g. '%s = 0.05'", r->path, r->lineno,
                            crg_keys[key], excerpt(skip_blanks(v), ex, 40), crg_keys[key]);
    h->key_line[key] = r->lineno;
    return TM_OK;
}

static tm_status crg_parse_kd_line(crg_reader *r, crg_header *h)
{
    char ex[80];
    const char *s = skip_blanks(r->line);
    if (s[0] == '#' && s[1] == ':') {
        if (h->format_line)
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: a second data format "
                                "line (the first is at line %zu)", r->path, r->lineno,
                                h->format_line);
        const char *f = s + 2;
        size_t n = strcspn(f, " \t!");
        if (!(n == 4 && strncmp(f, "LRFI", 4) == 0 && rest_is_empty(f + n)))
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: data format '%s' is not "
                                "supported; terramc reads '#:LRFI' (formatted real numbers, 10 "
                                "characters each)", r->path, r->lineno,
                                excerpt(s, ex, sizeof ex));
        h->format_line = r->lineno;
        return TM_OK;
    }
    if ((s[0] == 'D' || s[0] == 'd') && s[1] == ':') {
        const char *p = skip_blanks(s + 2);
        static const char ls[] = "long section";
        int ok = strncasecmp(p, ls, sizeof ls - 1) == 0;
        unsigned long long k = 0;
        if (ok) {
            p += sizeof ls - 1;
            ok = (*p == ' ' || *p == '\t');
            p = skip_blanks(p);
        }
        if (ok) {
            ok = (*p >= '0' && *p <= '9');
            while (ok && *p >= '0' && *p <= '9') {
                if (k > 1000000000ULL)
                    ok = 0;
                k = k * 10 + (unsigned long long)(*p++ - '0');
            }
        }
        if (ok) {
            p = skip_blanks(p);
            ok = (p[0] == ',' && p[1] == 'm' && rest_is_empty(p + 2));
        }
        if (!ok || k != (unsigned long long)h->channels + 1)
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected 'D:long section "
                                "%zu,m' (channels are numbered 1, 2, ... from v_right to "
                                "v_left), found '%s'", r->path, r->lineno, h->channels + 1,
                                excerpt(r->line, ex, sizeof ex));
        h->channels++;
        return TM_OK;
    }
    return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected '#:LRFI', 'D:long "
                        "section %zu,m' or '$' in the $KD_Definition block, found '%s'",
                        r->path, r->lineno, h->channels + 1, excerpt(r->line, ex, sizeof ex));
}

static const char *section_name(int sec)
{
    switch (sec) {
    case SEC_CT: return "$CT";
    case SEC_ROAD: return "$ROAD_CRG";
    case SEC_KD: return "$KD_Definition";
    }
    return "";
}

/* Parse up to and including "$$$$". */
static tm_status crg_parse_header(crg_reader *r, crg_header *h)
{
    char ex[80];
    tm_status st = TM_OK;
    int sec = SEC_NONE;
    size_t sec_line = 0;
    for (;;) {
        int got = crg_next_line(r, &st);
        if (got < 0)
            return st;
        if (got == 0) {
            if (sec != SEC_NONE)
                return tm_error_set(r->err, TM_EFORMAT, "'%s' ends at line %zu inside the %s "
                                    "block opened at line %zu; expected a line '$' to close "
                                    "it, then '$$$$'", r->path, r->lineno, section_name(sec),
                                    sec_line);
            return tm_error_set(r->err, TM_EFORMAT, "'%s' ends at line %zu without '$$$$'; "
                                "expected the header ($CT, $ROAD_CRG, $KD_Definition) to end "
                                "with a line '$$$$' before the data", r->path, r->lineno);
        }
        const char *s = r->line;
        if (sec == SEC_CT) {
            if (s[0] == '$') {
                if (!is_block_end(s))
                    return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected a line "
                                        "'$' to close the $CT block (opened at line %zu), "
                                        "found '%s'", r->path, r->lineno, sec_line,
                                        excerpt(s, ex, sizeof ex));
                sec = SEC_NONE;
            }
            continue;
        }
        if (sec != SEC_NONE) {
            if (s[0] == '$') {
                if (!is_block_end(s))
                    return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected a line "
                                        "'$' to close the %s block (opened at line %zu), "
                                        "found '%s'", r->path, r->lineno, section_name(sec),
                                        sec_line, excerpt(s, ex, sizeof ex));
                sec = SEC_NONE;
                continue;
            }
            if (is_comment(s))
                continue;
            st = (sec == SEC_ROAD) ? crg_parse_road_line(r, h) : crg_parse_kd_line(r, h);
            if (st != TM_OK)
                return st;
            continue;
        }
        /* Between blocks. */
        if (s[0] != '$') {
            if (is_comment(s))
                continue;
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected a block ($CT, "
                                "$ROAD_CRG, $KD_Definition) or '$$$$' in column 1, found '%s'",
                                r->path, r->lineno, excerpt(s, ex, sizeof ex));
        }
        if (s[1] == '$') {
            size_t n = strspn(s, "$");
            if (!rest_is_empty(s + n))
                return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected '$$$$' to end "
                                    "the header, found '%s'", r->path, r->lineno,
                                    excerpt(s, ex, sizeof ex));
            h->end_line = r->lineno;
            return TM_OK;
        }
        size_t kn = keyword_len(s + 1);
        int next = SEC_NONE;
        size_t *seen = NULL;
        if (keyword_is(s + 1, kn, "CT")) {
            next = SEC_CT;
            seen = &h->ct_line;
        } else if (keyword_is(s + 1, kn, "ROAD_CRG")) {
            next = SEC_ROAD;
            seen = &h->road_line;
        } else if (keyword_is(s + 1, kn, "KD_DEFINITION")) {
            next = SEC_KD;
            seen = &h->kd_line;
        }
        if (kn == 0 && rest_is_empty(s + 1))
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: '$' closes a block, but no "
                                "block is open; expected $CT, $ROAD_CRG, $KD_Definition or "
                                "'$$$$'", r->path, r->lineno);
        if (next == SEC_NONE || !rest_is_empty(s + 1 + kn))
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: block '%s' is not one "
                                "terramc reads; expected $CT, $ROAD_CRG, $KD_Definition or "
                                "'$$$$'", r->path, r->lineno, excerpt(s, ex, sizeof ex));
        if (*seen)
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: a second %s block (the "
                                "first opens at line %zu); each block appears once", r->path,
                                r->lineno, section_name(next), *seen);
        *seen = r->lineno;
        sec = next;
        sec_line = r->lineno;
    }
}

/* Count of samples between first and last at spacing inc (0 = not a whole number). */
static size_t crg_count(double first, double last, double inc)
{
    double q = (last - first) / inc;
    if (!(q >= 0.0) || q > 1e15)
        return 0;
    double k = nearbyint(q);
    if (fabs(q - k) > 1e-6 * (k > 1.0 ? k : 1.0))
        return 0;
    return (size_t)k + 1;
}

/* Check the header and derive the grid size. */
static tm_status crg_check_header(crg_reader *r, const crg_header *h, size_t *nx, size_t *ny)
{
    const char *p = r->path;
    if (!h->road_line)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: the header has no $ROAD_CRG "
                            "block; expected one before '$$$$'", p, h->end_line);
    if (!h->kd_line)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: the header has no "
                            "$KD_Definition block; expected one before '$$$$'", p, h->end_line);
    for (int k = 0; k < K_COUNT; k++)
        if (!h->key_line[k])
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: the $ROAD_CRG block "
                                "(opened at line %zu) lacks %s; expected all of "
                                "REFERENCE_LINE_START_U, _END_U, _INCREMENT and "
                                "LONG_SECTION_V_RIGHT, _LEFT, _INCREMENT", p, h->end_line,
                                h->road_line, crg_keys[k]);
    if (!h->format_line)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: the $KD_Definition block "
                            "(opened at line %zu) has no '#:LRFI' line", p, h->end_line,
                            h->kd_line);
    static const int incs[2] = {K_INC_U, K_INC_V};
    for (int i = 0; i < 2; i++) {
        int k = incs[i];
        if (!(h->val[k] > 0.0))
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: %s = %g; expected > 0",
                                p, h->key_line[k], crg_keys[k], h->val[k]);
    }
    *nx = crg_count(h->val[K_START_U], h->val[K_END_U], h->val[K_INC_U]);
    if (*nx == 0)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: REFERENCE_LINE_END_U = %.17g "
                            "is not REFERENCE_LINE_START_U = %.17g plus a whole number (0 to "
                            "1e15) of REFERENCE_LINE_INCREMENT = %.17g", p, h->key_line[K_END_U],
                            h->val[K_END_U], h->val[K_START_U], h->val[K_INC_U]);
    *ny = crg_count(h->val[K_V_RIGHT], h->val[K_V_LEFT], h->val[K_INC_V]);
    if (*ny == 0)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: LONG_SECTION_V_LEFT = %.17g "
                            "is not LONG_SECTION_V_RIGHT = %.17g plus a whole number (0 to 1e15) "
                            "of LONG_SECTION_V_INCREMENT = %.17g", p, h->key_line[K_V_LEFT],
                            h->val[K_V_LEFT], h->val[K_V_RIGHT], h->val[K_INC_V]);
    if (*ny != h->channels)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: LONG_SECTION_V_RIGHT..LEFT in "
                            "steps of LONG_SECTION_V_INCREMENT gives %zu long sections, but "
                            "the $KD_Definition block (line %zu) defines %zu channels; expected "
                            "equal counts", p, h->key_line[K_V_LEFT], *ny, h->kd_line,
                            h->channels);
    if (*nx < 2 || *ny < 2)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: the grid is %zu x %zu; "
                            "expected at least 2 cross sections and 2 long sections", p,
                            h->end_line, *nx, *ny);
    if (*nx > SIZE_MAX / sizeof(double) / *ny)
        return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: a grid of %zu x %zu samples "
                            "cannot be held in memory", p, h->end_line, *nx, *ny);
    return TM_OK;
}

/* Read the data rows into crg->z. */
static tm_status crg_read_data(crg_reader *r, size_t nx, size_t ny, double **out)
{
    char ex[96];
    tm_status st = TM_OK;
    size_t lines_per_row = (ny + CRG_PER_LINE - 1) / CRG_PER_LINE;
    size_t cap_rows = nx < 1024 ? nx : 1024;
    double *z = malloc(cap_rows * ny * sizeof *z);
    if (!z)
        return tm_error_set(r->err, TM_ENOMEM, "out of memory reading '%s'", r->path);

    for (size_t ix = 0; ix < nx; ix++) {
        if (ix == cap_rows) {
            size_t nc = cap_rows > nx / 2 ? nx : cap_rows * 2;
            double *nz = realloc(z, nc * ny * sizeof *z);
            if (!nz) {
                free(z);
                return tm_error_set(r->err, TM_ENOMEM, "out of memory reading '%s'", r->path);
            }
            z = nz;
            cap_rows = nc;
        }
        double *row = z + ix * ny;
        for (size_t k = 0; k < lines_per_row; k++) {
            int got = crg_next_line(r, &st);
            if (got < 0) {
                free(z);
                return st;
            }
            if (got == 0) {
                free(z);
                return tm_error_set(r->err, TM_EFORMAT, "'%s' ends at line %zu after %zu of "
                                    "the %zu rows (u steps) the header announces; expected "
                                    "%zu more line(s) of data", r->path, r->lineno, ix, nx,
                                    (nx - ix) * lines_per_row - k);
            }
            size_t first = k * CRG_PER_LINE;
            size_t cnt = ny - first < CRG_PER_LINE ? ny - first : CRG_PER_LINE;
            if (r->len != cnt * CRG_FIELD) {
                free(z);
                return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: expected %zu fields "
                                    "of %d characters (%zu characters: row %zu, long sections "
                                    "%zu..%zu), found %zu characters", r->path, r->lineno,
                                    cnt, CRG_FIELD, cnt * CRG_FIELD, ix + 1, first + 1,
                                    first + cnt, r->len);
            }
            for (size_t j = 0; j < cnt; j++) {
                const char *f = r->line + j * CRG_FIELD;
                if (!parse_field(f, &row[first + j])) {
                    char tok[CRG_FIELD + 1];
                    memcpy(tok, f, CRG_FIELD);
                    tok[CRG_FIELD] = '\0';
                    free(z);
                    return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu, characters "
                                        "%zu-%zu (long section %zu): '%s' is not a number or "
                                        "*missing*", r->path, r->lineno, j * CRG_FIELD + 1,
                                        (j + 1) * CRG_FIELD, first + j + 1,
                                        excerpt(tok, ex, sizeof ex));
                }
            }
        }
    }
    for (;;) {
        int got = crg_next_line(r, &st);
        if (got < 0) {
            free(z);
            return st;
        }
        if (got == 0)
            break;
        if (*skip_blanks(r->line) != '\0') {
            free(z);
            return tm_error_set(r->err, TM_EFORMAT, "'%s' line %zu: data continues after the "
                                "%zu rows the header announces (REFERENCE_LINE_START_U to "
                                "_END_U in steps of _INCREMENT); expected the end of the file",
                                r->path, r->lineno, nx);
        }
    }
    *out = z;
    return TM_OK;
}

tm_status tm_crg_read(const char *path, tm_crg **crg, tm_error *err)
{
    if (!crg)
        return tm_error_set(err, TM_EINVAL, "tm_crg_read: result pointer is NULL");
    *crg = NULL;
    if (!path || !*path)
        return tm_error_set(err, TM_EINVAL, "cannot read OpenCRG file: empty path");
    FILE *fp = NULL;
    tm_status ost = tm__open_input(path, "an OpenCRG file", TM_CRG_MAX_BYTES, &fp, err);
    if (ost != TM_OK)
        return ost;

    crg_reader r = {fp, path, NULL, 0, 0, 0, err, 0};
    crg_header h;
    memset(&h, 0, sizeof h);
    size_t nx = 0, ny = 0;
    double *z = NULL;
    tm_status st = crg_parse_header(&r, &h);
    if (st == TM_OK)
        st = crg_check_header(&r, &h, &nx, &ny);
    if (st == TM_OK)
        st = crg_read_data(&r, nx, ny, &z);
    free(r.line);
    fclose(fp);
    if (st != TM_OK)
        return st;

    tm_crg *c = malloc(sizeof *c);
    if (!c) {
        free(z);
        return tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
    }
    c->z = z;
    c->grid.nx = nx;
    c->grid.ny = ny;
    c->grid.dx = h.val[K_INC_U];
    c->grid.dy = h.val[K_INC_V];
    c->grid.x0 = h.val[K_START_U];
    c->grid.v0 = h.val[K_V_RIGHT];
    c->grid.z = z;
    *crg = c;
    return TM_OK;
}

void tm_crg_free(tm_crg *crg)
{
    if (crg) {
        free(crg->z);
        free(crg);
    }
}

const tm_grid *tm_crg_grid(const tm_crg *crg)
{
    return crg ? &crg->grid : NULL;
}
