/*
 * tir.c — reader of .tir tyre property files (the TNO / MSC ADAMS text format) for the
 * Magic Formula 5.2 pure lateral slip model of tyre_mf.c.
 *
 * Format (the subset docs/tyre.md describes):
 *   - `$` and `!` start a comment anywhere outside a quoted string;
 *   - `[SECTION]` opens a section; names are case-insensitive and must be one of the
 *     standard TNO sections (tir_sections below), anything else is an error;
 *   - `KEY = value`: KEY an identifier (case-insensitive), value a number (strtod, whole
 *     token, finite) or a string in '...' or "..."; a trailing comment may follow;
 *   - a key twice in one section is an error, found in O(log n) per key with POSIX tsearch
 *     (glibc: a red-black tree) over "KEY.SECTION"; keys this model does not use are ignored.
 *     (Not hsearch_r: glibc's hash of a string depends on its first 8 characters only, so
 *     keys with a common prefix collide and the table turns quadratic: 200 000 such keys
 *     took 6 min 53 s, worse than the old linear scan);
 *   - [SHAPE] holds a table without `=` and is skipped; [UNITS] must name SI units.
 * Every coefficient of pure lateral force and aligning torque has an entry in tir_keys;
 * missing ones take the MF 5.2 default (scaling 1, others 0), except the essential keys,
 * whose absence is an error naming the file, the section's line and what is expected.
 * Numbers are decimal (tm_parse_number: no hexadecimal, inf or nan). A UTF-8 byte-order
 * mark at the start is skipped. Messages quote input with control bytes escaped (\xNN).
 * Assumptions: the whole file fits in memory: a regular file of at most TIR_MAX_BYTES
 * (2 MiB, some 50 times a full MF 6.x property file); lines of any length.
 */
#include "terramc/tyre.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <search.h>
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

#define TIR_MAX_BYTES (2u << 20)

/* ---------------------------------------------------------------- tables */

static const char *const tir_sections[] = {
    "MDI_HEADER", "UNITS", "MODEL", "DIMENSION", "OPERATING_CONDITIONS", "INERTIA",
    "VERTICAL", "STRUCTURAL", "TYRE_CONDITIONS", "CONTACT_PATCH", "CONTACT",
    "INFLATION_PRESSURE_RANGE", "VERTICAL_FORCE_RANGE", "LONG_SLIP_RANGE",
    "SLIP_ANGLE_RANGE", "INCLINATION_ANGLE_RANGE", "SCALING_COEFFICIENTS",
    "LONGITUDINAL_COEFFICIENTS", "OVERTURNING_COEFFICIENTS", "LATERAL_COEFFICIENTS",
    "ROLLING_COEFFICIENTS", "ALIGNING_COEFFICIENTS", "TURNSLIP_COEFFICIENTS", "SHAPE",
    NULL};

enum { K_NUM, K_INT, K_STR };

typedef struct tir_key {
    const char *section;
    const char *key;
    int kind;
    size_t off;
    int essential;
    const char *expect; /* what the value means, for messages */
} tir_key;

#define NUM(sec, k, f, e, x) {sec, k, K_NUM, offsetof(tm_mf_params, f), e, x}
#define SC(k, f) NUM("SCALING_COEFFICIENTS", k, f, 0, "scale factor [-], default 1")
#define LAT(k, f, e, x) NUM("LATERAL_COEFFICIENTS", k, f, e, x)
#define ALN(k, f, e, x) NUM("ALIGNING_COEFFICIENTS", k, f, e, x)

static const tir_key tir_keys[] = {
    {"MODEL", "FITTYP", K_INT, offsetof(tm_mf_params, fittyp), 0, "an integer model id"},
    {"MODEL", "TYRESIDE", K_STR, offsetof(tm_mf_params, tyreside), 0, "'LEFT' or 'RIGHT'"},
    NUM("DIMENSION", "UNLOADED_RADIUS", unloaded_radius, 1, "free tyre radius R0 > 0 [m]"),
    NUM("DIMENSION", "WIDTH", width, 0, "section width >= 0 [m]"),
    NUM("VERTICAL", "FNOMIN", fnomin, 1, "nominal wheel load Fz0 > 0 [N]"),
    NUM("VERTICAL", "VERTICAL_STIFFNESS", vertical_stiffness, 0, "stiffness >= 0 [N/m]"),
    NUM("VERTICAL", "VERTICAL_DAMPING", vertical_damping, 0, "damping >= 0 [N s/m]"),
    SC("LFZO", lfzo), SC("LCY", lcy), SC("LMUY", lmuy), SC("LEY", ley), SC("LKY", lky),
    SC("LHY", lhy), SC("LVY", lvy), SC("LGAY", lgay), SC("LTR", ltr), SC("LRES", lres),
    SC("LGAZ", lgaz),
    LAT("PCY1", pcy1, 1, "shape factor Cy > 0 [-], typically 1.2-1.6"),
    LAT("PDY1", pdy1, 1, "lateral friction muy at FNOMIN, non-zero [-], typically 0.7-1.2"),
    LAT("PDY2", pdy2, 0, "[-]"), LAT("PDY3", pdy3, 0, "[1/rad^2]"),
    LAT("PEY1", pey1, 0, "[-]"), LAT("PEY2", pey2, 0, "[-]"), LAT("PEY3", pey3, 0, "[-]"),
    LAT("PEY4", pey4, 0, "[1/rad]"),
    LAT("PKY1", pky1, 1, "max cornering stiffness / FNOMIN [1/rad], non-zero, < 0 in ISO files"),
    LAT("PKY2", pky2, 1, "load of max cornering stiffness / FNOMIN, non-zero [-]"),
    LAT("PKY3", pky3, 0, "[1/rad]"),
    LAT("PHY1", phy1, 0, "[rad]"), LAT("PHY2", phy2, 0, "[rad]"), LAT("PHY3", phy3, 0, "[-]"),
    LAT("PVY1", pvy1, 0, "[-]"), LAT("PVY2", pvy2, 0, "[-]"), LAT("PVY3", pvy3, 0, "[1/rad]"),
    LAT("PVY4", pvy4, 0, "[1/rad]"),
    ALN("QBZ1", qbz1, 1, "trail slope factor Bt at FNOMIN [-], typically 5-12"),
    ALN("QBZ2", qbz2, 0, "[-]"), ALN("QBZ3", qbz3, 0, "[-]"), ALN("QBZ4", qbz4, 0, "[1/rad]"),
    ALN("QBZ5", qbz5, 0, "[1/rad]"), ALN("QBZ6", qbz6, 0, "[1/rad^2]"),
    ALN("QBZ9", qbz9, 0, "[-]"), ALN("QBZ10", qbz10, 0, "[-]"),
    ALN("QCZ1", qcz1, 1, "trail shape factor Ct [-], typically 1.1-1.5"),
    ALN("QDZ1", qdz1, 1, "peak trail / UNLOADED_RADIUS [-], typically 0.05-0.15"),
    ALN("QDZ2", qdz2, 0, "[-]"), ALN("QDZ3", qdz3, 0, "[1/rad]"),
    ALN("QDZ4", qdz4, 0, "[1/rad^2]"), ALN("QDZ6", qdz6, 0, "[-]"), ALN("QDZ7", qdz7, 0, "[-]"),
    ALN("QDZ8", qdz8, 0, "[1/rad]"), ALN("QDZ9", qdz9, 0, "[1/rad]"),
    ALN("QDZ10", qdz10, 0, "[1/rad^2]"), ALN("QDZ11", qdz11, 0, "[1/rad^2]"),
    ALN("QEZ1", qez1, 0, "[-]"), ALN("QEZ2", qez2, 0, "[-]"), ALN("QEZ3", qez3, 0, "[-]"),
    ALN("QEZ4", qez4, 0, "[-]"), ALN("QEZ5", qez5, 0, "[1/rad]"),
    ALN("QHZ1", qhz1, 0, "[rad]"), ALN("QHZ2", qhz2, 0, "[rad]"), ALN("QHZ3", qhz3, 0, "[-]"),
    ALN("QHZ4", qhz4, 0, "[-]"),
};
#define N_KEYS (sizeof tir_keys / sizeof tir_keys[0])

/* [UNITS] entries that must be SI (any of the spellings listed). */
static const struct {
    const char *key;
    const char *ok[4];
} tir_units[] = {
    {"LENGTH", {"METER", "METRE", "M", NULL}},
    {"FORCE", {"NEWTON", "N", NULL, NULL}},
    {"ANGLE", {"RADIAN", "RADIANS", "RAD", NULL}},
    {"MASS", {"KG", "KILOGRAM", NULL, NULL}},
    {"TIME", {"SECOND", "SEC", "S", NULL}},
};

struct tm_tir {
    tm_mf_params p;
    char *name;
    int line[N_KEYS]; /* line of each tir_keys entry, 0 = default */
};

/* ---------------------------------------------------------------- object */

static char *dup_str(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

static tm_tir *tir_new(const char *name)
{
    tm_tir *t = calloc(1, sizeof *t);
    if (!t)
        return NULL;
    t->name = dup_str(name ? name : "");
    if (!t->name) {
        free(t);
        return NULL;
    }
    tm_mf_params_default(&t->p);
    return t;
}

tm_status tm_tir_create(tm_tir **tir)
{
    if (!tir)
        return TM_EINVAL;
    *tir = tir_new("");
    return *tir ? TM_OK : TM_ENOMEM;
}

void tm_tir_free(tm_tir *tir)
{
    if (!tir)
        return;
    free(tir->name);
    free(tir);
}

const tm_mf_params *tm_tir_params(const tm_tir *tir) { return tir ? &tir->p : NULL; }

tm_status tm_tir_get_params(const tm_tir *tir, tm_mf_params *p)
{
    if (!tir || !p)
        return TM_EINVAL;
    *p = tir->p;
    return TM_OK;
}

tm_status tm_tir_set_params(tm_tir *tir, const tm_mf_params *p)
{
    if (!tir || !p)
        return TM_EINVAL;
    tir->p = *p;
    tir->p.tyreside[sizeof tir->p.tyreside - 1] = '\0';
    return TM_OK;
}

const char *tm_tir_name(const tm_tir *tir) { return tir ? tir->name : ""; }

int tm_tir_line_of(const tm_tir *tir, const char *key)
{
    if (!tir || !key)
        return 0;
    for (size_t i = 0; i < N_KEYS; i++)
        if (strcasecmp(tir_keys[i].key, key) == 0)
            return tir->line[i];
    return 0;
}

/* ---------------------------------------------------------------- parser */

typedef struct parser {
    const char *name;   /* escaped, for messages */
    tm_tir *t;
    tm_error *err;
    char section[40];   /* current section, upper case ("" before the first) */
    int section_line[sizeof tir_sections / sizeof tir_sections[0]];
    void *seen;         /* tsearch tree of seen_key, by name */
    struct seen_key **keys; /* every node's item, to free after the tree */
    size_t n_keys, cap_keys;
} parser;

/* A key given in the file: "KEY.SECTION" and its first line. */
typedef struct seen_key {
    int line;
    char name[];
} seen_key;

static int cmp_seen(const void *a, const void *b)
{
    return strcmp(((const seen_key *)a)->name, ((const seen_key *)b)->name);
}

static void upcase(char *s)
{
    for (; *s; s++)
        *s = (char)toupper((unsigned char)*s);
}

static char *trim(char *s)
{
    while (*s == ' ' || *s == '\t' || *s == '\r' || *s == '\f' || *s == '\v')
        s++;
    size_t n = strlen(s);
    while (n > 0 && (s[n - 1] == ' ' || s[n - 1] == '\t' || s[n - 1] == '\r' ||
                     s[n - 1] == '\f' || s[n - 1] == '\v'))
        s[--n] = '\0';
    return s;
}

/* Cut the comment ($ or ! outside quotes). Returns 0, or -1 for an unterminated quote. */
static int strip_comment(char *s)
{
    char q = 0;
    for (; *s; s++) {
        if (q) {
            if (*s == q)
                q = 0;
        } else if (*s == '\'' || *s == '"') {
            q = *s;
        } else if (*s == '$' || *s == '!') {
            *s = '\0';
            return 0;
        }
    }
    return q ? -1 : 0;
}

static int section_index(const char *name)
{
    for (int i = 0; tir_sections[i]; i++)
        if (strcmp(tir_sections[i], name) == 0)
            return i;
    return -1;
}

static tm_status perr(parser *ps, int line, const char *fmt, const char *a, const char *b)
{
    char msg[400], qa[200], qb[200];
    snprintf(msg, sizeof msg, fmt, tm_text_escape(a ? a : "", qa, sizeof qa),
             tm_text_escape(b ? b : "", qb, sizeof qb));
    return tm_error_set(ps->err, TM_EFORMAT, "%s:%d: %s", ps->name, line, msg);
}

static tm_status do_units(parser *ps, int line, const char *key, const char *val)
{
    for (size_t i = 0; i < sizeof tir_units / sizeof tir_units[0]; i++) {
        if (strcmp(tir_units[i].key, key) != 0)
            continue;
        char v[64];
        snprintf(v, sizeof v, "%s", val);
        upcase(v);
        for (int j = 0; j < 4 && tir_units[i].ok[j]; j++)
            if (strcmp(v, tir_units[i].ok[j]) == 0)
                return TM_OK;
        char q[200];
        return tm_error_set(ps->err, TM_EFORMAT,
                            "%s:%d: [UNITS] %s = '%s' is not supported: terramc reads SI "
                            "files only (expected '%s')",
                            ps->name, line, key, tm_text_escape(val, q, sizeof q), tir_units[i].ok[0]);
    }
    return TM_OK;
}

static tm_status do_line(parser *ps, char *raw, int line)
{
    if (strip_comment(raw) != 0)
        return perr(ps, line, "unterminated quoted string%s%s", NULL, NULL);
    char *s = trim(raw);
    if (!*s)
        return TM_OK;

    if (*s == '[') {
        char *close = strchr(s, ']');
        if (!close || *trim(close + 1) != '\0')
            return perr(ps, line, "malformed section header '%s' (expected [NAME])%s", s, NULL);
        *close = '\0';
        char *name = trim(s + 1);
        if (!*name || strlen(name) >= sizeof ps->section)
            return perr(ps, line, "malformed section header '[%s]'%s", name, NULL);
        upcase(name);
        int idx = section_index(name);
        if (idx < 0)
            return perr(ps, line,
                        "unknown section [%s] (expected a standard .tir section such as "
                        "[DIMENSION], [VERTICAL], [LATERAL_COEFFICIENTS]%s)",
                        name, ", [ALIGNING_COEFFICIENTS]");
        if (ps->section_line[idx] != 0)
            return perr(ps, line, "section [%s] appears twice%s", name, NULL);
        ps->section_line[idx] = line;
        strcpy(ps->section, name);
        return TM_OK;
    }

    if (strcmp(ps->section, "SHAPE") == 0)
        return TM_OK; /* table rows such as "{radial width}" and "1.0 0.0" */

    char *eq = strchr(s, '=');
    if (!eq)
        return perr(ps, line, "expected 'KEY = value' or '[SECTION]', found '%s'%s", s, NULL);
    *eq = '\0';
    char *key = trim(s), *val = trim(eq + 1);
    if (!*key)
        return perr(ps, line, "missing key before '='%s%s", NULL, NULL);
    if (!(isalpha((unsigned char)key[0]) || key[0] == '_') || strlen(key) >= 64)
        return perr(ps, line, "malformed key '%s' (expected a name of letters, digits, _)%s",
                    key, NULL);
    for (const char *c = key; *c; c++)
        if (!(isalnum((unsigned char)*c) || *c == '_'))
            return perr(ps, line, "malformed key '%s' (expected a name of letters, digits, _)%s",
                        key, NULL);
    upcase(key);
    if (!ps->section[0])
        return perr(ps, line, "key %s before the first [SECTION]%s", key, NULL);
    if (!*val)
        return perr(ps, line, "key %s has no value (expected a number or a quoted string)%s",
                    key, NULL);

    /* value: quoted string or a single bare token */
    int quoted = 0;
    if (*val == '\'' || *val == '"') {
        char q = *val;
        char *end = strchr(val + 1, q);
        if (!end || *trim(end + 1) != '\0')
            return perr(ps, line, "value of %s: text after the quoted string '%s'", key, val);
        *end = '\0';
        val++;
        quoted = 1;
    } else {
        for (const char *c = val; *c; c++)
            if (*c == ' ' || *c == '\t')
                return perr(ps, line, "value of %s: '%s' is not one number or quoted string",
                            key, val);
    }

    /* duplicates */
    size_t ls = strlen(ps->section), lk = strlen(key);
    if (ps->n_keys == ps->cap_keys) {
        size_t cap = ps->cap_keys ? 2 * ps->cap_keys : 64;
        seen_key **nk = realloc(ps->keys, cap * sizeof *nk);
        if (!nk)
            return tm_error_set(ps->err, TM_ENOMEM, "%s: out of memory", ps->name);
        ps->keys = nk;
        ps->cap_keys = cap;
    }
    seen_key *sk = malloc(sizeof *sk + lk + ls + 2);
    if (!sk)
        return tm_error_set(ps->err, TM_ENOMEM, "%s: out of memory", ps->name);
    sk->line = line;
    memcpy(sk->name, key, lk);
    sk->name[lk] = '.';
    memcpy(sk->name + lk + 1, ps->section, ls + 1);
    seen_key **node = tsearch(sk, &ps->seen, cmp_seen);
    if (!node) {
        free(sk);
        return tm_error_set(ps->err, TM_ENOMEM, "%s: out of memory", ps->name);
    }
    if (*node != sk) {
        free(sk);
        char first[32];
        snprintf(first, sizeof first, "%d", (*node)->line);
        return perr(ps, line, "duplicate key %s (first given on line %s)", key, first);
    }
    ps->keys[ps->n_keys++] = sk;

    if (strcmp(ps->section, "UNITS") == 0)
        return do_units(ps, line, key, val);

    for (size_t i = 0; i < N_KEYS; i++) {
        const tir_key *k = &tir_keys[i];
        if (strcmp(k->key, key) != 0 || strcmp(k->section, ps->section) != 0)
            continue;
        char *base = (char *)&ps->t->p;
        if (k->kind == K_STR) {
            char v[16];
            if (strlen(val) >= sizeof v)
                return perr(ps, line, "value of %s too long (expected %s)", key, k->expect);
            snprintf(v, sizeof v, "%s", val);
            upcase(v);
            if (strcmp(key, "TYRESIDE") == 0 && strcmp(v, "LEFT") != 0 &&
                strcmp(v, "RIGHT") != 0 && strcmp(v, "SYMMETRIC") != 0)
                return perr(ps, line, "TYRESIDE = '%s' (expected %s)", val, k->expect);
            memcpy(base + k->off, v, sizeof v);
        } else {
            if (quoted)
                return perr(ps, line, "value of %s is a string, expected a number: %s", key,
                            k->expect);
            double d = 0.0;
            if (tm_parse_number(val, &d) != TM_OK)
                return perr(ps, line, "bad number '%s' for %s (expected a finite decimal number)",
                            val, key);
            if (k->kind == K_INT) {
                if (d != floor(d) || fabs(d) > 1e9)
                    return perr(ps, line, "value of %s is '%s', expected an integer", key, val);
                *(int *)(void *)(base + k->off) = (int)d;
            } else {
                *(double *)(void *)(base + k->off) = d;
            }
        }
        ps->t->line[i] = line;
        return TM_OK;
    }
    return TM_OK; /* a key this model does not use: number or word, both accepted */
}

/* Essential keys present, and the values the formula needs in range. */
static tm_status check_complete(parser *ps, int last_line)
{
    for (size_t i = 0; i < N_KEYS; i++) {
        const tir_key *k = &tir_keys[i];
        if (!k->essential || ps->t->line[i] != 0)
            continue;
        int sec = section_index(k->section);
        int at = ps->section_line[sec];
        if (at)
            return tm_error_set(ps->err, TM_EFORMAT,
                                "%s:%d: section [%s] lacks the required key %s (%s); MF 5.2 "
                                "has no default for it",
                                ps->name, at, k->section, k->key, k->expect);
        return tm_error_set(ps->err, TM_EFORMAT,
                            "%s:%d: no [%s] section, so the required key %s (%s) is missing",
                            ps->name, last_line, k->section, k->key, k->expect);
    }
    const tm_mf_params *p = &ps->t->p;
    struct {
        const char *key;
        int bad;
        const char *expect;
    } checks[] = {
        {"FNOMIN", !(p->fnomin > 0.0), "> 0 N"},
        {"UNLOADED_RADIUS", !(p->unloaded_radius > 0.0), "> 0 m"},
        {"WIDTH", p->width < 0.0, ">= 0 m"},
        {"VERTICAL_STIFFNESS", p->vertical_stiffness < 0.0, ">= 0 N/m"},
        {"VERTICAL_DAMPING", p->vertical_damping < 0.0, ">= 0 N s/m"},
        {"LFZO", !(p->lfzo > 0.0), "> 0"},
        {"LMUY", !(p->lmuy > 0.0), "> 0"},
        {"PCY1", !(p->pcy1 > 0.0), "> 0"},
        {"PDY1", p->pdy1 == 0.0, "non-zero"},
        {"PKY1", p->pky1 == 0.0, "non-zero"},
        {"PKY2", p->pky2 == 0.0, "non-zero"},
    };
    for (size_t i = 0; i < sizeof checks / sizeof checks[0]; i++) {
        if (!checks[i].bad)
            continue;
        int line = tm_tir_line_of(ps->t, checks[i].key);
        return tm_error_set(ps->err, TM_EFORMAT, "%s:%d: %s must be %s", ps->name,
                            line ? line : last_line, checks[i].key, checks[i].expect);
    }
    return TM_OK;
}

tm_status tm_tir_parse_string(const char *text, const char *name, tm_tir **tir,
                              tm_error *err)
{
    tm_error_clear(err);
    if (tir)
        *tir = NULL;
    if (!text || !tir)
        return tm_error_set(err, TM_EINVAL, "tm_tir_parse_string: NULL argument");
    if (!strncmp(text, "\xEF\xBB\xBF", 3))
        text += 3; /* a UTF-8 byte-order mark */
    char qname[600];
    tm_text_escape(name ? name : "<string>", qname, sizeof qname);
    parser ps;
    memset(&ps, 0, sizeof ps);
    ps.name = qname;
    ps.err = err;
    ps.t = tir_new(name ? name : "<string>");
    char *buf = dup_str(text);
    if (!ps.t || !buf) {
        tm_tir_free(ps.t);
        free(buf);
        return tm_error_set(err, TM_ENOMEM, "%s: out of memory", qname);
    }
    tm_status st = TM_OK;
    int line = 0;
    char *s = buf;
    while (st == TM_OK && *s) {
        char *nl = strchr(s, '\n');
        if (nl)
            *nl = '\0';
        line++;
        st = do_line(&ps, s, line);
        s = nl ? nl + 1 : s + strlen(s);
    }
    if (st == TM_OK)
        st = check_complete(&ps, line > 0 ? line : 1);
    free(buf);
    for (size_t i = 0; i < ps.n_keys; i++) {
        tdelete(ps.keys[i], &ps.seen, cmp_seen);
        free(ps.keys[i]);
    }
    free(ps.keys);
    if (st != TM_OK) {
        tm_tir_free(ps.t);
        return st;
    }
    *tir = ps.t;
    return TM_OK;
}

tm_status tm_tir_read(const char *path, tm_tir **tir, tm_error *err)
{
    tm_error_clear(err);
    if (tir)
        *tir = NULL;
    if (!path || !tir)
        return tm_error_set(err, TM_EINVAL, "tm_tir_read: NULL argument");
    char *buf = NULL;
    size_t n = 0;
    tm_status st = tm_read_input_file(path, "a .tir tyre file", TIR_MAX_BYTES, &buf, &n, err);
    if (st != TM_OK)
        return st;
    if (memchr(buf, '\0', n)) {
        size_t at = (size_t)((char *)memchr(buf, '\0', n) - buf);
        int line = 1;
        for (size_t i = 0; i < at; i++)
            line += buf[i] == '\n';
        free(buf);
        char q[600];
        return tm_error_set(err, TM_EFORMAT, "%s:%d: NUL byte: not a text file",
                            tm_text_escape(path, q, sizeof q), line);
    }
    st = tm_tir_parse_string(buf, path, tir, err);
    free(buf);
    return st;
}
