/*
 * profile_io.c — reading a uniformly sampled road profile from a CSV file.
 *
 * Format (RFC 4180 style, without quoting of numbers): line 1 is a header of column names
 * separated by commas; names are trimmed of blanks and of one pair of surrounding double
 * quotes; a UTF-8 byte-order mark before it is skipped. Every further line is a data row
 * with exactly as many comma-separated cells as the header has names. Lines may end in LF
 * or CRLF; empty lines are allowed only at the end of the file. Size limits: the file must
 * be a regular file (a FIFO, a device such as /dev/zero or a directory is refused unread) of
 * at most TM_PROFILE_CSV_MAX_BYTES (1 GiB), counted while reading as well, and hold at most
 * TM_PROFILE_CSV_MAX_ROWS (16 777 216) data rows; the arrays then need at most 256 MiB.
 *
 * Column choice (tm_profile_read_csv in terramc/terrain.h): the x column is xcol, or the
 * first column; it is not read when dx > 0 is given and xcol is NULL. The z column is zcol,
 * or else the first column that is not the x column (with the defaults: the second column;
 * with dx > 0 and no x column: the first). Only the chosen cells are converted: each must be
 * one finite number that strtod consumes completely (blanks around it allowed); the other
 * cells are only counted, so a file may carry text columns beside the profile.
 *
 * Spacing: x must increase strictly, and every step x[i] - x[i-1] must equal the reference
 * step within 1e-6 relative: the given dx when dx > 0 (then x only checks the file), else
 * the mean step (x[n-1] - x[0]) / (n-1), which becomes the spacing. A spacing error names
 * the row whose step deviates most; every failure names the file, the line, the column and
 * the expected value or range.
 *
 * References: RFC 4180 (CSV); The Unicode Standard, U+FEFF BYTE ORDER MARK (EF BB BF in
 * UTF-8).
 */
#include "terramc/terrain.h"
#include "input_util.h"

#include <errno.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/types.h>

#define CSV_SPACING_TOL 1e-6   /* relative tolerance of a step against the reference */

/* Strip blanks (space, tab) from both ends of [*s, *s + *n). */
static void trim(const char **s, size_t *n)
{
    while (*n > 0 && (**s == ' ' || **s == '\t')) {
        (*s)++;
        (*n)--;
    }
    while (*n > 0 && ((*s)[*n - 1] == ' ' || (*s)[*n - 1] == '\t'))
        (*n)--;
}

/* Parsed header: names[i] points into buf. */
typedef struct csv_header {
    char *buf;
    char **names;
    size_t count;
} csv_header;

static void header_free(csv_header *h)
{
    free(h->buf);
    free(h->names);
    h->buf = NULL;
    h->names = NULL;
    h->count = 0;
}

static tm_status header_parse(csv_header *h, const char *line, size_t len, const char *path,
                              tm_error *err)
{
    size_t cells = 1;
    for (size_t i = 0; i < len; i++)
        if (line[i] == ',')
            cells++;
    h->buf = malloc(len + 1);
    h->names = malloc(cells * sizeof *h->names);
    if (!h->buf || !h->names) {
        header_free(h);
        return tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
    }
    char *out = h->buf;
    const char *p = line;
    const char *end = line + len;
    for (size_t c = 0; c < cells; c++) {
        const char *comma = memchr(p, ',', (size_t)(end - p));
        const char *stop = comma ? comma : end;
        const char *s = p;
        size_t n = (size_t)(stop - p);
        trim(&s, &n);
        if (n >= 2 && s[0] == '"' && s[n - 1] == '"') {
            s++;
            n -= 2;
            trim(&s, &n);
        }
        memcpy(out, s, n);
        out[n] = '\0';
        h->names[c] = out;
        out += n + 1;
        p = comma ? comma + 1 : end;
    }
    h->count = cells;
    return TM_OK;
}

/* The header's names as "a, b, c" (shortened to fit buf). */
static const char *header_list(const csv_header *h, char *buf, size_t len)
{
    size_t used = 0;
    buf[0] = '\0';
    for (size_t i = 0; i < h->count && used + 1 < len; i++) {
        int n = snprintf(buf + used, len - used, "%s'%s'", i ? ", " : "", h->names[i]);
        if (n < 0 || (size_t)n >= len - used) {
            if (len > 4)
                memcpy(buf + len - 4, "...", 4);
            break;
        }
        used += (size_t)n;
    }
    return buf;
}

/* Index of the column named name; TM_EINVAL when absent or ambiguous. */
static tm_status header_find(const csv_header *h, const char *name, const char *what,
                             size_t *index, const char *path, tm_error *err)
{
    size_t found = SIZE_MAX;
    for (size_t i = 0; i < h->count; i++) {
        if (strcmp(h->names[i], name) == 0) {
            if (found != SIZE_MAX)
                return tm_error_set(err, TM_EINVAL, "'%s' line 1: the %s column name '%s' "
                                    "is ambiguous (columns %zu and %zu); expected a unique name",
                                    path, what, name, found + 1, i + 1);
            found = i;
        }
    }
    if (found == SIZE_MAX) {
        char list[256];
        return tm_error_set(err, TM_EINVAL, "'%s' line 1: no column named '%s' for %s; "
                            "expected one of %s", path, name, what,
                            header_list(h, list, sizeof list));
    }
    *index = found;
    return TM_OK;
}

/* Cells xi and zi of a data line (either may be SIZE_MAX = not wanted); returns the number
 * of cells on the line. */
static size_t row_cells(const char *line, size_t len, size_t xi, size_t zi,
                        const char **xs, size_t *xn, const char **zs, size_t *zn)
{
    size_t c = 0;
    const char *p = line;
    const char *end = line + len;
    for (;;) {
        const char *comma = memchr(p, ',', (size_t)(end - p));
        const char *stop = comma ? comma : end;
        if (c == xi) {
            *xs = p;
            *xn = (size_t)(stop - p);
        }
        if (c == zi) {
            *zs = p;
            *zn = (size_t)(stop - p);
        }
        c++;
        if (!comma)
            return c;
        p = comma + 1;
    }
}

/* One finite number filling the trimmed cell completely. */
static int parse_cell(const char *s, size_t n, double *out, char *shown, size_t shown_len)
{
    trim(&s, &n);
    size_t k = n < shown_len - 1 ? n : shown_len - 1;
    memcpy(shown, s, k);
    shown[k] = '\0';
    if (n == 0 || n > 512)
        return 0;
    char tok[513];
    memcpy(tok, s, n);
    tok[n] = '\0';
    char *end;
    errno = 0;
    double v = strtod(tok, &end);
    if (end != tok + n || !isfinite(v))
        return 0;
    *out = v;
    return 1;
}

/* Append (x, z) to the growing arrays. */
static int push(double **x, double **z, size_t *cap, size_t n, double xv, double zv, int want_x)
{
    if (n == *cap) {
        size_t nc = *cap ? *cap * 2 : 1024;
        if (nc < *cap || nc > SIZE_MAX / sizeof(double))
            return 0;
        double *nz = realloc(*z, nc * sizeof *nz);
        if (!nz)
            return 0;
        *z = nz;
        if (want_x) {
            double *nx = realloc(*x, nc * sizeof *nx);
            if (!nx)
                return 0;
            *x = nx;
        }
        *cap = nc;
    }
    (*z)[n] = zv;
    if (want_x)
        (*x)[n] = xv;
    return 1;
}

tm_status tm_profile_read_csv(const char *path, const char *xcol, const char *zcol,
                              double dx, double **z, size_t *n, double *dx_out,
                              tm_error *err)
{
    if (!z || !n)
        return tm_error_set(err, TM_EINVAL, "tm_profile_read_csv: z and n must not be NULL");
    *z = NULL;
    *n = 0;
    if (!path || !*path)
        return tm_error_set(err, TM_EINVAL, "cannot read profile: empty path");
    if (isnan(dx) || isinf(dx))
        return tm_error_set(err, TM_EINVAL, "cannot read '%s': dx = %g; expected a finite "
                            "spacing > 0 [m], or <= 0 to take it from the x column", path, dx);

    FILE *fp = NULL;
    tm_status ost = tm__open_input(path, "a profile CSV file", TM_PROFILE_CSV_MAX_BYTES, &fp, err);
    if (ost != TM_OK)
        return ost;

    tm_status st = TM_OK;
    char *line = NULL;
    size_t cap = 0;
    size_t lineno = 0;
    csv_header h = {NULL, NULL, 0};
    double *xs = NULL, *zs = NULL;
    size_t rows = 0, rows_cap = 0;
    size_t empty_line = 0;     /* first empty line seen after the header (0 = none) */
    int want_x = (dx <= 0.0) || xcol != NULL;
    size_t xi = SIZE_MAX, zi = SIZE_MAX;
    char shown[48];
    long long bytes = 0;       /* read so far, against TM_PROFILE_CSV_MAX_BYTES */

    for (;;) {
        errno = 0;
        ssize_t got = getline(&line, &cap, fp);
        if (got < 0) {
            if (errno == ENOMEM) {
                st = tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
                goto done;
            }
            if (ferror(fp)) {
                st = tm_error_set(err, TM_EIO, "cannot read '%s' after line %zu: %s", path,
                                  lineno, errno ? strerror(errno) : "read error");
                goto done;
            }
            break;
        }
        lineno++;
        size_t len = (size_t)got;
        bytes += (long long)got;
        if (bytes > TM_PROFILE_CSV_MAX_BYTES) {
            st = tm__input_too_large(path, "a profile CSV file", TM_PROFILE_CSV_MAX_BYTES, err);
            goto done;
        }
        if (memchr(line, '\0', len)) {
            st = tm_error_set(err, TM_EFORMAT, "'%s' line %zu: contains a NUL byte; expected "
                              "text", path, lineno);
            goto done;
        }
        if (len > 0 && line[len - 1] == '\n')
            line[--len] = '\0';
        if (len > 0 && line[len - 1] == '\r')
            line[--len] = '\0';
        const char *text = line;
        if (lineno == 1 && len >= 3 && memcmp(text, "\xEF\xBB\xBF", 3) == 0) {
            text += 3;
            len -= 3;
        }
        const char *t = text;
        size_t tn = len;
        trim(&t, &tn);

        if (lineno == 1) {
            if (tn == 0) {
                st = tm_error_set(err, TM_EFORMAT, "'%s' line 1: empty; expected a header of "
                                  "column names separated by commas", path);
                goto done;
            }
            st = header_parse(&h, text, len, path, err);
            if (st != TM_OK)
                goto done;
            if (want_x) {
                if (xcol)
                    st = header_find(&h, xcol, "x", &xi, path, err);
                else
                    xi = 0;
                if (st != TM_OK)
                    goto done;
            }
            if (zcol) {
                st = header_find(&h, zcol, "z", &zi, path, err);
                if (st != TM_OK)
                    goto done;
                if (zi == xi) {
                    st = tm_error_set(err, TM_EINVAL, "'%s' line 1: column '%s' is chosen "
                                      "for both x and z; expected two different columns",
                                      path, zcol);
                    goto done;
                }
            } else {
                zi = (xi == 0) ? 1 : 0;
                if (zi >= h.count) {
                    st = tm_error_set(err, TM_EFORMAT, "'%s' line 1: the header has %zu "
                                      "column(s); expected an x column and a z column (or "
                                      "give dx > 0 to read z alone)", path, h.count);
                    goto done;
                }
            }
            continue;
        }

        if (tn == 0) {
            if (!empty_line)
                empty_line = lineno;
            continue;
        }
        if (empty_line) {
            st = tm_error_set(err, TM_EFORMAT, "'%s' line %zu: empty, but data follows at line "
                              "%zu; expected empty lines only at the end of the file", path,
                              empty_line, lineno);
            goto done;
        }
        const char *xsn = NULL, *zsn = NULL;
        size_t xl = 0, zl = 0;
        size_t cells = row_cells(text, len, xi, zi, &xsn, &xl, &zsn, &zl);
        if (cells != h.count) {
            st = tm_error_set(err, TM_EFORMAT, "'%s' line %zu: %zu column(s), but the header "
                              "(line 1) has %zu; expected one value per header column", path,
                              lineno, cells, h.count);
            goto done;
        }
        double xv = 0.0, zv = 0.0;
        if (want_x && !parse_cell(xsn, xl, &xv, shown, sizeof shown)) {
            st = tm_error_set(err, TM_EFORMAT, "'%s' line %zu, column %zu ('%s'): '%s' is not "
                              "a number; expected a finite decimal number", path, lineno,
                              xi + 1, h.names[xi], shown);
            goto done;
        }
        if (!parse_cell(zsn, zl, &zv, shown, sizeof shown)) {
            st = tm_error_set(err, TM_EFORMAT, "'%s' line %zu, column %zu ('%s'): '%s' is not "
                              "a number; expected a finite decimal number", path, lineno,
                              zi + 1, h.names[zi], shown);
            goto done;
        }
        if (want_x && rows > 0 && !(xv > xs[rows - 1])) {
            st = tm_error_set(err, TM_EFORMAT, "'%s' line %zu, column %zu ('%s'): x = %.17g is "
                              "not greater than x = %.17g on line %zu; expected strictly "
                              "increasing x", path, lineno, xi + 1, h.names[xi], xv,
                              xs[rows - 1], lineno - 1);
            goto done;
        }
        if (rows == TM_PROFILE_CSV_MAX_ROWS) {
            st = tm_error_set(err, TM_ELIMIT, "'%s' line %zu: more than %zu data rows, the "
                              "limit for a profile CSV file", path, lineno,
                              (size_t)TM_PROFILE_CSV_MAX_ROWS);
            goto done;
        }
        if (!push(&xs, &zs, &rows_cap, rows, xv, zv, want_x)) {
            st = tm_error_set(err, TM_ENOMEM, "out of memory reading '%s' (%zu rows)", path,
                              rows);
            goto done;
        }
        rows++;
    }

    if (lineno == 0) {
        st = tm_error_set(err, TM_EFORMAT, "'%s' is empty; expected a header line and at "
                          "least 2 data rows", path);
        goto done;
    }
    if (rows < 2) {
        st = tm_error_set(err, TM_EFORMAT, "'%s': %zu data row(s) after the header; expected "
                          "at least 2", path, rows);
        goto done;
    }

    double step = dx;
    if (want_x) {
        /* Rows sit on consecutive lines from line 2, so row i is line i + 2. */
        double mean = (xs[rows - 1] - xs[0]) / (double)(rows - 1);
        double ref = dx > 0.0 ? dx : mean;
        /* Report the step that deviates most: with a mean reference one bad step makes
         * every other step deviate a little too. */
        size_t worst = 0;
        double worst_rel = 0.0;
        for (size_t i = 1; i < rows; i++) {
            double rel = fabs((xs[i] - xs[i - 1]) - ref) / ref;
            if (rel > worst_rel) {
                worst_rel = rel;
                worst = i;
            }
        }
        if (worst_rel > CSV_SPACING_TOL) {
            size_t i = worst;
            st = tm_error_set(err, TM_EFORMAT, "'%s' line %zu, column %zu ('%s'): step x = "
                              "%.17g - %.17g = %.9g differs from the %s step %.9g by %.3g "
                              "relative; expected uniform spacing within %g%s", path, i + 2,
                              xi + 1, h.names[xi], xs[i], xs[i - 1], xs[i] - xs[i - 1],
                              dx > 0.0 ? "given" : "mean", ref, worst_rel, CSV_SPACING_TOL,
                              dx > 0.0 ? "" : " (or give dx > 0 and no x column)");
            goto done;
        }
        if (!(dx > 0.0))
            step = mean;
    }

    *z = zs;
    *n = rows;
    zs = NULL;
    if (dx_out)
        *dx_out = step;

done:
    free(line);
    fclose(fp);
    header_free(&h);
    free(xs);
    free(zs);
    return st;
}
