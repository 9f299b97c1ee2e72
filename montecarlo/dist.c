/*
 * dist.c — parameter distributions of a Monte Carlo study: fixed, normal, uniform, truncated
 * normal and lognormal; parsing of their text form, validation, draws by inversion.
 *
 * Every random draw consumes exactly one uniform u of the caller's Philox stream (core.h), so
 * the value of parameter j in trial i is a pure function of (seed, i, TM_STREAM_PARAM(j)).
 *   normal:      mean + sd * Phi^-1(u),              u in (0, 1)
 *   lognormal:   exp(mu + sigma * Phi^-1(u))
 *   uniform:     lo + (hi - lo) * u,                 u in [0, 1)
 *   truncnormal: mean + sd * Phi^-1(Phi(a) + u (Phi(b) - Phi(a))),  a, b the standardised
 *                bounds; when a >= 0 the draw is made on the mirrored interval [-b, -a] and
 *                negated, so that Phi of both bounds are small numbers held to full relative
 *                precision (inversion method: Devroye, Non-Uniform Random Variate Generation,
 *                1986, §II.2; truncated normal by inversion: Robert, Statistics and Computing
 *                5, 1995, §1).
 * Phi^-1 is Wichura's AS 241 (stats.c), Phi is erfc from libm.
 */
#include "mc_internal.h"

#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <strings.h>

/** Smallest probability a truncation interval must hold. */
#define MC_TRUNC_MIN_MASS 1e-9

int mc_fmt_double(char *buf, size_t len, double x)
{
    int n = 0;
    for (int prec = 15; prec <= 17; prec++) {
        n = snprintf(buf, len, "%.*g", prec, x);
        if (!isfinite(x) || strtod(buf, NULL) == x)
            break;
    }
    return n;
}

static const char *kind_name(tm_dist_kind k)
{
    switch (k) {
    case TM_DIST_FIXED: return "fixed";
    case TM_DIST_NORMAL: return "normal";
    case TM_DIST_UNIFORM: return "uniform";
    case TM_DIST_TRUNCNORMAL: return "truncnormal";
    case TM_DIST_LOGNORMAL: return "lognormal";
    }
    return "?";
}

static int kind_arity(tm_dist_kind k)
{
    switch (k) {
    case TM_DIST_FIXED: return 1;
    case TM_DIST_TRUNCNORMAL: return 4;
    case TM_DIST_NORMAL:
    case TM_DIST_UNIFORM:
    case TM_DIST_LOGNORMAL: return 2;
    }
    return 0;
}

static const char *const arg_names[5][4] = {
    {"value"}, {"mean", "sd"}, {"lo", "hi"}, {"mean", "sd", "lo", "hi"}, {"mu", "sigma"}};

static const char *const valid_forms =
    "a decimal number, normal(mean, sd), uniform(lo, hi), truncnormal(mean, sd, lo, hi) or "
    "lognormal(mu, sigma)";

tm_status tm_dist_make(tm_dist_kind kind, const double *p, tm_dist *dist, tm_error *err)
{
    if ((unsigned)kind > (unsigned)TM_DIST_LOGNORMAL || !p || !dist)
        return tm_error_set(err, TM_EINVAL, "unknown distribution kind %d (valid: 0..4)",
                            (int)kind);
    tm_dist d;
    memset(&d, 0, sizeof d);
    d.kind = kind;
    int n = kind_arity(kind);
    for (int i = 0; i < n; i++) {
        d.p[i] = p[i];
        int bound = kind == TM_DIST_TRUNCNORMAL && i >= 2;
        if (isnan(p[i]) || (!bound && isinf(p[i])))
            return tm_error_set(err, TM_EINVAL, "%s: %s = %g is not a finite number",
                                kind_name(kind), arg_names[kind][i], p[i]);
    }
    switch (kind) {
    case TM_DIST_FIXED:
        break;
    case TM_DIST_NORMAL:
    case TM_DIST_LOGNORMAL:
        if (p[1] < 0)
            return tm_error_set(err, TM_EINVAL, "%s: %s = %g is negative (valid: %s >= 0)",
                                kind_name(kind), arg_names[kind][1], p[1], arg_names[kind][1]);
        if (kind == TM_DIST_LOGNORMAL && !isfinite(exp(p[0] + 8.3 * p[1])))
            return tm_error_set(err, TM_EINVAL,
                                "lognormal: mu = %g, sigma = %g overflow a double (valid: "
                                "mu + 8.3 sigma < 709)", p[0], p[1]);
        break;
    case TM_DIST_UNIFORM:
        if (p[0] > p[1])
            return tm_error_set(err, TM_EINVAL, "uniform: lo = %g > hi = %g (valid: lo <= hi)",
                                p[0], p[1]);
        if (!isfinite(p[1] - p[0]))
            return tm_error_set(err, TM_EINVAL, "uniform: hi - lo = %g - %g overflows", p[1],
                                p[0]);
        break;
    case TM_DIST_TRUNCNORMAL: {
        double mean = p[0], sd = p[1], lo = p[2], hi = p[3];
        if (sd < 0)
            return tm_error_set(err, TM_EINVAL, "truncnormal: sd = %g is negative (valid: sd >= 0)",
                                sd);
        if (lo > hi)
            return tm_error_set(err, TM_EINVAL,
                                "truncnormal: lo = %g > hi = %g (valid: lo <= hi)", lo, hi);
        if (sd == 0) {
            if (mean < lo || mean > hi)
                return tm_error_set(err, TM_EINVAL,
                                    "truncnormal: sd = 0 and mean = %g lies outside [%g, %g] "
                                    "(valid: lo <= mean <= hi)", mean, lo, hi);
            break;
        }
        double a = (lo - mean) / sd, b = (hi - mean) / sd;
        d.mirror = a >= 0;
        if (d.mirror) {
            double t = a;
            a = -b;
            b = -t;
        }
        d.cdf_lo = tm_normal_cdf(a);
        d.cdf_hi = tm_normal_cdf(b);
        double mass = d.cdf_hi - d.cdf_lo;
        if (!(mass >= MC_TRUNC_MIN_MASS))
            return tm_error_set(err, TM_EINVAL,
                                "truncnormal: [lo, hi] = [%g, %g] holds %.3g of the "
                                "probability of normal(%g, %g) (valid: an interval holding at "
                                "least %g)", lo, hi, mass, mean, sd, MC_TRUNC_MIN_MASS);
        break;
    }
    }
    *dist = d;
    return TM_OK;
}

/* Skip blanks. */
static const char *skip_ws(const char *s)
{
    while (*s && isspace((unsigned char)*s))
        s++;
    return s;
}

/* A number (tm_parse_number) from s up to (not including) end, surrounding blanks allowed. */
static int parse_number(const char *s, const char *end, double *v)
{
    while (s < end && isspace((unsigned char)*s))
        s++;
    while (end > s && isspace((unsigned char)end[-1]))
        end--;
    if (s == end || end - s > 63)
        return 0;
    char buf[64];
    memcpy(buf, s, (size_t)(end - s));
    buf[end - s] = '\0';
    return tm_parse_number(buf, v) == TM_OK; /* decimal and finite: no hex, inf or nan */
}

/* A truncation bound: a number, or inf / +inf / -inf (case-insensitive) for none. */
static int parse_bound(const char *s, const char *end, double *v)
{
    if (parse_number(s, end, v))
        return 1;
    while (s < end && isspace((unsigned char)*s))
        s++;
    while (end > s && isspace((unsigned char)end[-1]))
        end--;
    int neg = s < end && *s == '-';
    if (s < end && (*s == '-' || *s == '+'))
        s++;
    if (end - s != 3 || strncasecmp(s, "inf", 3) != 0)
        return 0;
    *v = neg ? -INFINITY : INFINITY;
    return 1;
}

tm_status tm_dist_parse(const char *text, tm_dist *dist, tm_error *err)
{
    if (!text)
        return tm_error_set(err, TM_EINVAL, "missing distribution (valid: %s)", valid_forms);
    char q[201]; /* the text as quoted in messages: at most 200 bytes, control bytes escaped */
    tm_text_escape(text, q, sizeof q);
    const char *s = skip_ws(text);
    const char *end = s + strlen(s);
    while (end > s && isspace((unsigned char)end[-1]))
        end--;
    double v[4];
    tm_dist_kind kind;
    int nargs = 0;
    if (parse_number(s, end, &v[0])) {
        kind = TM_DIST_FIXED;
        nargs = 1;
    } else {
        const char *name = s;
        while (s < end && (isalnum((unsigned char)*s) || *s == '_'))
            s++;
        size_t nlen = (size_t)(s - name);
        const char *open = skip_ws(s);
        if (nlen == 0 || open >= end || *open != '(' || end[-1] != ')')
            return tm_error_set(err, TM_EINVAL, "'%s' is not a number or a distribution "
                                "(valid: %s)", q, valid_forms);
        static const tm_dist_kind kinds[] = {TM_DIST_NORMAL, TM_DIST_UNIFORM,
                                             TM_DIST_TRUNCNORMAL, TM_DIST_LOGNORMAL};
        int found = -1;
        for (int k = 0; k < 4; k++)
            if (strlen(kind_name(kinds[k])) == nlen &&
                strncasecmp(kind_name(kinds[k]), name, nlen) == 0)
                found = k;
        if (found < 0)
            return tm_error_set(err, TM_EINVAL, "unknown distribution '%.*s' in '%s' "
                                "(valid: %s)", (int)(nlen > 64 ? 64 : nlen), name, q,
                                valid_forms);
        kind = kinds[found];
        int want = kind_arity(kind);
        const char *a = open + 1, *close = end - 1;
        /* count the comma-separated arguments first, for a precise message */
        int count = 1;
        for (const char *c = a; c < close; c++)
            count += *c == ',';
        if (skip_ws(a) == close)
            count = 0;
        if (count != want)
            return tm_error_set(err, TM_EINVAL, "'%s': %s takes %d arguments (%s%s%s%s%s%s%s), "
                                "got %d", q, kind_name(kind), want, arg_names[kind][0],
                                want > 1 ? ", " : "", want > 1 ? arg_names[kind][1] : "",
                                want > 2 ? ", " : "", want > 2 ? arg_names[kind][2] : "",
                                want > 3 ? ", " : "", want > 3 ? arg_names[kind][3] : "",
                                count);
        for (int i = 0; i < want; i++) {
            const char *c = a;
            while (c < close && *c != ',')
                c++;
            int bound = kind == TM_DIST_TRUNCNORMAL && i >= 2;
            if (!(bound ? parse_bound(a, c, &v[i]) : parse_number(a, c, &v[i]))) {
                const char *b = skip_ws(a), *e = c;
                while (e > b && isspace((unsigned char)e[-1]))
                    e--;
                char arg[65], qa[260];
                size_t al = (size_t)(e - b > 64 ? 64 : e - b);
                memcpy(arg, b, al);
                arg[al] = '\0';
                return tm_error_set(err, TM_EINVAL, "'%s': %s = '%s' is not a decimal number",
                                    q, arg_names[kind][i], tm_text_escape(arg, qa, sizeof qa));
            }
            a = c + 1;
        }
        nargs = want;
    }
    (void)nargs;
    tm_error e;
    tm_status st = tm_dist_make(kind, v, dist, &e);
    if (st != TM_OK)
        return tm_error_set(err, st, "'%s': %s", q, e.message);
    return TM_OK;
}

int tm_dist_is_random(const tm_dist *d)
{
    switch (d->kind) {
    case TM_DIST_FIXED: return 0;
    case TM_DIST_NORMAL:
    case TM_DIST_LOGNORMAL:
    case TM_DIST_TRUNCNORMAL: return d->p[1] > 0;
    case TM_DIST_UNIFORM: return d->p[1] > d->p[0];
    }
    return 0;
}

double tm_dist_draw(const tm_dist *d, tm_rng *rng)
{
    if (!tm_dist_is_random(d))
        return d->kind == TM_DIST_LOGNORMAL ? exp(d->p[0]) : d->p[0];
    switch (d->kind) {
    case TM_DIST_FIXED:
        return d->p[0];
    case TM_DIST_NORMAL:
        return d->p[0] + d->p[1] * tm_normal_quantile(tm_rng_uniform_open(rng));
    case TM_DIST_LOGNORMAL:
        return exp(d->p[0] + d->p[1] * tm_normal_quantile(tm_rng_uniform_open(rng)));
    case TM_DIST_UNIFORM: {
        double x = d->p[0] + (d->p[1] - d->p[0]) * tm_rng_uniform(rng);
        return x > d->p[1] ? d->p[1] : x;
    }
    case TM_DIST_TRUNCNORMAL: {
        double u = tm_rng_uniform_open(rng);
        double z = tm_normal_quantile(d->cdf_lo + u * (d->cdf_hi - d->cdf_lo));
        if (d->mirror)
            z = -z;
        double x = d->p[0] + d->p[1] * z;
        if (x < d->p[2])
            x = d->p[2];
        if (x > d->p[3])
            x = d->p[3];
        return x;
    }
    }
    return NAN;
}

/* Standard normal density. */
static double phi(double x)
{
    return isinf(x) ? 0.0 : exp(-0.5 * x * x) / sqrt(2.0 * M_PI);
}

double tm_dist_mean(const tm_dist *d)
{
    switch (d->kind) {
    case TM_DIST_FIXED:
    case TM_DIST_NORMAL: return d->p[0];
    case TM_DIST_UNIFORM: return 0.5 * (d->p[0] + d->p[1]);
    case TM_DIST_LOGNORMAL: return exp(d->p[0] + 0.5 * d->p[1] * d->p[1]);
    case TM_DIST_TRUNCNORMAL: {
        if (d->p[1] == 0)
            return d->p[0];
        double a = (d->p[2] - d->p[0]) / d->p[1], b = (d->p[3] - d->p[0]) / d->p[1];
        return d->p[0] + d->p[1] * (phi(a) - phi(b)) / (d->cdf_hi - d->cdf_lo);
    }
    }
    return NAN;
}

int tm_dist_format(const tm_dist *d, char *buf, size_t len)
{
    char v[4][32];
    int n = kind_arity(d->kind);
    for (int i = 0; i < n; i++)
        mc_fmt_double(v[i], sizeof v[i], d->p[i]);
    switch (n) {
    case 1: return snprintf(buf, len, "%s", v[0]);
    case 2: return snprintf(buf, len, "%s(%s, %s)", kind_name(d->kind), v[0], v[1]);
    default: return snprintf(buf, len, "%s(%s, %s, %s, %s)", kind_name(d->kind), v[0], v[1],
                             v[2], v[3]);
    }
}
