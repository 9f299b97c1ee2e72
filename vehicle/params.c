/*
 * params.c — parameter tables (tm_param_def): the one place where a numeric INI value of a
 * vehicle model, a ground model or a manoeuvre is parsed and range-checked, at set-up and
 * for every Monte Carlo draw alike.
 */
#include "vehicle_internal.h"

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

const char *vi_range_text(const tm_param_def *d, char *buf, size_t len)
{
    snprintf(buf, len, "%s%g, %g]%s%s", (d->flags & TM_PARAM_LO_OPEN) ? "(" : "[", d->lo, d->hi,
             d->unit && *d->unit ? " " : "", d->unit ? d->unit : "");
    return buf;
}

tm_status tm_param_check(const tm_param_def *d, const char *section, double v, const char *where,
                         tm_error *err)
{
    const char *w = where ? where : "", *sep = where ? ": " : "";
    if (!isfinite(v))
        return tm_error_set(err, TM_EINVAL, "%s%s[%s] %s = %g is not a finite number", w, sep, section, d->key, v);
    if (((d->flags & TM_PARAM_LO_OPEN) ? !(v > d->lo) : v < d->lo) || v > d->hi) {
        char range[96];
        return tm_error_set(err, TM_EINVAL, "%s%s[%s] %s = %g %s is out of range: valid range %s", w, sep, section,
                            d->key, v, d->unit, vi_range_text(d, range, sizeof range));
    }
    return TM_OK;
}

/* The stored SI value of a given value, and back (the arithmetic of each conversion is part
 * of the results: degrees as v pi / 180, other scales as v * scale). */
static double to_si(const tm_param_def *d, double v)
{
    if (d->flags & TM_PARAM_DEG)
        return v * M_PI / 180.0;
    return d->scale != 0.0 ? v * d->scale : v;
}

static double from_si(const tm_param_def *d, double v)
{
    if (d->flags & TM_PARAM_DEG)
        return v * 180.0 / M_PI;
    return d->scale != 0.0 ? v / d->scale : v;
}

tm_status vi_number(const tm_config *cfg, const char *sec, const tm_param_def *d, int *given, double *out,
                    tm_error *err)
{
    const char *where = NULL;
    const char *v = tm_config_get(cfg, sec, d->key, &where);
    *given = v != NULL;
    if (!v)
        return TM_OK;
    double x;
    if (tm_parse_number(v, &x) != TM_OK) {
        char q[300], range[96];
        return tm_error_set(err, TM_EINVAL, "%s: [%s] %s = '%s' is not a decimal number (valid range %s)", where, sec,
                            d->key, vi_as_written(cfg, sec, d->key, q, sizeof q), vi_range_text(d, range, sizeof range));
    }
    *out = x;
    return TM_OK;
}

const char *vi_as_written(const tm_config *cfg, const char *sec, const char *key, char *buf, size_t len)
{
    const char *where = NULL;
    const char *v = tm_config_get(cfg, sec, key, &where);
    if (!v)
        return tm_text_escape("", buf, len);
    const char *shown = v;
    if (!strchr(v, '(') && where) {
        /* a study replaces a distribution by its mean, keeping the distribution's origin */
        for (size_t i = tm_config_count(cfg); i-- > 0;) {
            const char *s, *k, *val, *wh;
            tm_config_entry(cfg, i, &s, &k, &val, &wh);
            if (val == v || strcmp(s, sec) || strcmp(k, key))
                continue;
            if (!strcmp(wh, where) && strchr(val, '('))
                shown = val;
            break;
        }
    }
    return tm_text_escape(shown, buf, len);
}

tm_status vi_params_parse(const tm_config *cfg, const char *sec, const tm_param_def *defs, size_t n,
                          void *params, tm_error *err)
{
    for (size_t i = 0; i < n; i++) {
        const tm_param_def *d = &defs[i];
        double *field = (double *)((char *)params + d->offset);
        double x = from_si(d, *field); /* the default, in the key's unit */
        int given;
        tm_status st = vi_number(cfg, sec, d, &given, &x, err);
        if (st != TM_OK)
            return st;
        if (given) {
            const char *where = NULL;
            tm_config_get(cfg, sec, d->key, &where);
            st = tm_param_check(d, sec, x, where, err);
            if (st != TM_OK)
                return st;
        }
        if (given || d->scale != 0.0 || (d->flags & TM_PARAM_DEG))
            *field = to_si(d, x);
    }
    return TM_OK;
}

const tm_param_def *vi_params_find(const tm_param_def *defs, size_t n, const char *key)
{
    for (size_t i = 0; i < n; i++)
        if (!strcmp(defs[i].key, key))
            return &defs[i];
    return NULL;
}

tm_status vi_params_set(const tm_param_def *d, const char *sec, void *params, double v, tm_error *err)
{
    tm_status st = tm_param_check(d, sec, v, NULL, err);
    if (st == TM_OK)
        *(double *)((char *)params + d->offset) = to_si(d, v);
    return st;
}

double vi_params_get(const tm_param_def *d, const void *params)
{
    return from_si(d, *(const double *)((const char *)params + d->offset));
}
