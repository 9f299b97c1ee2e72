/*
 * config.c — INI configurations read with inih: ordered entries that remember their file
 * and line, [vehicle] file includes, --set overrides and a canonical text (the study
 * fingerprint).
 *
 * inih (libinih) parses; line numbers come from counting the lines our reader callback
 * hands to ini_parse_stream (inih calls the handler for a line right after reading it).
 */
#include "terramc/core.h"

#include <ini.h>

#include <errno.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef struct entry {
    char *section, *key, *value, *where;
} entry;

struct tm_config {
    entry *e;
    size_t n, cap;
};

static char *dupstr(const char *s)
{
    size_t n = strlen(s) + 1;
    char *d = malloc(n);
    if (d)
        memcpy(d, s, n);
    return d;
}

tm_status tm_config_create(tm_config **cfg)
{
    *cfg = calloc(1, sizeof **cfg);
    return *cfg ? TM_OK : TM_ENOMEM;
}

void tm_config_free(tm_config *c)
{
    if (!c)
        return;
    for (size_t i = 0; i < c->n; i++) {
        free(c->e[i].section);
        free(c->e[i].key);
        free(c->e[i].value);
        free(c->e[i].where);
    }
    free(c->e);
    free(c);
}

/* Insert at position pos (append when pos == n). */
static int add_entry(tm_config *c, size_t pos, const char *sec, const char *key, const char *val,
                     const char *where)
{
    if (c->n == c->cap) {
        size_t nc = c->cap ? 2 * c->cap : 32;
        entry *ne = realloc(c->e, nc * sizeof *ne);
        if (!ne)
            return -1;
        c->e = ne;
        c->cap = nc;
    }
    memmove(c->e + pos + 1, c->e + pos, (c->n - pos) * sizeof *c->e);
    entry *e = &c->e[pos];
    e->section = dupstr(sec);
    e->key = dupstr(key);
    e->value = dupstr(val);
    e->where = dupstr(where);
    c->n++;
    return (e->section && e->key && e->value && e->where) ? 0 : -1;
}

typedef struct reader {
    FILE *fp;
    const char *path;
    int line;
    tm_config *cfg;
    size_t insert_at;   /* entries of an included file go here */
    int failed;
} reader;

static char *read_line(char *buf, int size, void *stream)
{
    reader *r = stream;
    char *s = fgets(buf, size, r->fp);
    if (s)
        r->line++;
    return s;
}

static int on_entry(void *user, const char *section, const char *name, const char *value)
{
    reader *r = user;
    char where[4200];
    snprintf(where, sizeof where, "%s:%d", r->path, r->line);
    if (add_entry(r->cfg, r->insert_at, section, name, value, where) != 0) {
        r->failed = 1;
        return 0;
    }
    r->insert_at++;
    return 1;
}

static tm_status load_into(tm_config *c, const char *path, size_t insert_at, size_t *added,
                           tm_error *err)
{
    FILE *fp = fopen(path, "r");
    if (!fp)
        return tm_error_set(err, TM_EIO, "cannot read '%s': %s", path, strerror(errno));
    reader r = {fp, path, 0, c, insert_at, 0};
    size_t before = c->n;
    int rc = ini_parse_stream(read_line, &r, on_entry, &r);
    fclose(fp);
    if (r.failed)
        return tm_error_set(err, TM_ENOMEM, "out of memory reading '%s'", path);
    if (rc > 0)
        return tm_error_set(err, TM_EFORMAT, "%s:%d: not an INI line (expected [section] or key = value)",
                            path, rc);
    if (rc < 0)
        return tm_error_set(err, TM_EIO, "cannot read '%s'", path);
    if (added)
        *added = c->n - before;
    return TM_OK;
}

tm_status tm_config_load(const char *path, tm_config **out, tm_error *err)
{
    *out = NULL;
    tm_config *c;
    if (tm_config_create(&c) != TM_OK)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    tm_status st = load_into(c, path, 0, NULL, err);
    if (st == TM_OK) {
        const char *where = NULL;
        const char *vf = tm_config_get(c, "vehicle", "file", &where);
        if (vf) {
            /* resolve relative to the including file's directory */
            char full[4096];
            const char *slash = strrchr(path, '/');
            if (vf[0] != '/' && slash)
                snprintf(full, sizeof full, "%.*s/%s", (int)(slash - path), path, vf);
            else
                snprintf(full, sizeof full, "%s", vf);
            tm_config *inc;
            if (tm_config_create(&inc) != TM_OK) {
                st = tm_error_set(err, TM_ENOMEM, "out of memory");
            } else {
                tm_error e2;
                st = load_into(inc, full, 0, NULL, &e2);
                if (st != TM_OK) {
                    tm_error_set(err, st, "%s: [vehicle] file: %s", where, e2.message);
                } else {
                    /* the vehicle file's entries first, so the main file overrides them */
                    size_t pos = 0;
                    for (size_t i = 0; i < inc->n && st == TM_OK; i++) {
                        if (strcmp(inc->e[i].section, "vehicle") != 0) {
                            st = tm_error_set(err, TM_EFORMAT,
                                              "%s: a vehicle file holds only a [vehicle] section (found [%s])",
                                              inc->e[i].where, inc->e[i].section);
                            break;
                        }
                        if (add_entry(c, pos++, "vehicle", inc->e[i].key, inc->e[i].value, inc->e[i].where) != 0)
                            st = tm_error_set(err, TM_ENOMEM, "out of memory");
                    }
                }
                tm_config_free(inc);
            }
        }
    }
    if (st != TM_OK) {
        tm_config_free(c);
        return st;
    }
    *out = c;
    return TM_OK;
}

tm_status tm_config_set(tm_config *c, const char *a, tm_error *err)
{
    const char *dot = strchr(a, '.'), *eq = strchr(a, '=');
    if (!dot || !eq || dot > eq || dot == a || eq == dot + 1)
        return tm_error_set(err, TM_EINVAL, "--set '%s' is not of the form section.key=value", a);
    char sec[256], key[256];
    size_t ls = (size_t)(dot - a), lk = (size_t)(eq - dot - 1);
    if (ls >= sizeof sec || lk >= sizeof key)
        return tm_error_set(err, TM_EINVAL, "--set '%s': section or key too long", a);
    memcpy(sec, a, ls);
    sec[ls] = '\0';
    memcpy(key, dot + 1, lk);
    key[lk] = '\0';
    /* trim blanks */
    const char *v = eq + 1;
    while (*v == ' ' || *v == '\t')
        v++;
    if (add_entry(c, c->n, sec, key, v, "--set") != 0)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    return TM_OK;
}

tm_status tm_config_set_value(tm_config *c, const char *section, const char *key, const char *value,
                              const char *where)
{
    return add_entry(c, c->n, section, key, value, where ? where : "(set)") == 0 ? TM_OK : TM_ENOMEM;
}

const char *tm_config_get(const tm_config *c, const char *section, const char *key, const char **where)
{
    for (size_t i = c->n; i-- > 0;)
        if (!strcmp(c->e[i].section, section) && !strcmp(c->e[i].key, key)) {
            if (where)
                *where = c->e[i].where;
            return c->e[i].value;
        }
    return NULL;
}

size_t tm_config_count(const tm_config *c) { return c->n; }

void tm_config_entry(const tm_config *c, size_t i, const char **section, const char **key,
                     const char **value, const char **where)
{
    if (section) *section = c->e[i].section;
    if (key) *key = c->e[i].key;
    if (value) *value = c->e[i].value;
    if (where) *where = c->e[i].where;
}

static int cmp_idx(const void *a, const void *b, void *ctx);

char *tm_config_canonical(const tm_config *c)
{
    /* the effective value of every (section, key), sorted by section then key */
    size_t *idx = malloc((c->n + 1) * sizeof *idx), m = 0;
    if (!idx)
        return NULL;
    for (size_t i = 0; i < c->n; i++) {
        int last = 1;
        for (size_t j = i + 1; j < c->n; j++)
            if (!strcmp(c->e[i].section, c->e[j].section) && !strcmp(c->e[i].key, c->e[j].key)) {
                last = 0;
                break;
            }
        if (last)
            idx[m++] = i;
    }
    /* insertion sort (configurations are small) */
    for (size_t i = 1; i < m; i++)
        for (size_t j = i; j > 0 && cmp_idx(&idx[j - 1], &idx[j], (void *)c) > 0; j--) {
            size_t t = idx[j];
            idx[j] = idx[j - 1];
            idx[j - 1] = t;
        }
    size_t len = 1;
    for (size_t i = 0; i < m; i++) {
        entry *e = &c->e[idx[i]];
        len += strlen(e->section) + strlen(e->key) + strlen(e->value) + 8;
    }
    char *out = malloc(len), *p = out;
    if (!out) {
        free(idx);
        return NULL;
    }
    const char *cur = NULL;
    for (size_t i = 0; i < m; i++) {
        entry *e = &c->e[idx[i]];
        if (!cur || strcmp(cur, e->section)) {
            p += sprintf(p, "[%s]\n", e->section);
            cur = e->section;
        }
        p += sprintf(p, "%s = %s\n", e->key, e->value);
    }
    *p = '\0';
    free(idx);
    return out;
}

static int cmp_idx(const void *a, const void *b, void *ctx)
{
    const tm_config *c = ctx;
    const entry *x = &c->e[*(const size_t *)a], *y = &c->e[*(const size_t *)b];
    int r = strcmp(x->section, y->section);
    return r ? r : strcmp(x->key, y->key);
}
