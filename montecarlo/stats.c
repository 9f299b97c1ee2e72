/*
 * stats.c — sample statistics of a Monte Carlo study and pass-rate criteria.
 *
 *  - Normal quantile: Wichura, "Algorithm AS 241: the percentage points of the normal
 *    distribution", Applied Statistics 37 (1988) 477-484 (PPND16, relative error ~1e-16).
 *    Normal CDF: 0.5 erfc(-x/sqrt 2) (C99 libm).
 *  - Student t CDF: P(|T| > t) = I_x(df/2, 1/2), x = df/(df + t^2) (Abramowitz & Stegun
 *    26.7.1 / 26.5.27), with the regularised incomplete beta I_x(a, b) evaluated by its
 *    continued fraction with the modified Lentz method (Press, Teukolsky, Vetterling, Flannery,
 *    Numerical Recipes 3rd ed. §6.4 and §5.2; Lentz, Applied Optics 15, 1976).
 *  - Student t quantile: safeguarded Newton iteration on that CDF (bracketing bisection fall-
 *    back); for df >= 1000 and tail probabilities >= 1e-6 the Cornish-Fisher expansion of
 *    A&S 26.7.5 to the 1/df^4 term (truncation error < 1e-14 there), and for every p when
 *    df >= 1e5 (where lgamma differences lose digits); df = 1 in closed form.
 *  - Welford's running mean and variance (Welford, Technometrics 4, 1962; Knuth, TAOCP vol. 2
 *    §4.2.2), accumulated in trial order.
 *  - Percentiles: linear interpolation between order statistics, type 7 of Hyndman & Fan,
 *    "Sample quantiles in statistical packages", The American Statistician 50 (1996) 361-365
 *    (the default of R and numpy).
 *  - Wilson, "Probable inference, the law of succession, and statistical inference", JASA 22
 *    (1927) 209-212; values checked against Newcombe, Statistics in Medicine 17 (1998) 857-872.
 * lgamma_r (POSIX/glibc, reentrant) rather than lgamma, which writes the global signgam.
 */
#include "mc_internal.h"

#include <ctype.h>
#include <float.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

/* ------------------------------------------------------------------ normal */

double tm_normal_cdf(double x)
{
    return 0.5 * erfc(-x / M_SQRT2);
}

static double poly8(const double *c, double r)
{
    double acc = c[7];
    for (int i = 6; i >= 0; i--)
        acc = acc * r + c[i];
    return acc;
}

double tm_normal_quantile(double p)
{
    static const double a[8] = {
        3.3871328727963666080e0, 1.3314166789178437745e+2, 1.9715909503065514427e+3,
        1.3731693765509461125e+4, 4.5921953931549871457e+4, 6.7265770927008700853e+4,
        3.3430575583588128105e+4, 2.5090809287301226727e+3};
    static const double b[8] = {
        1.0, 4.2313330701600911252e+1, 6.8718700749205790830e+2, 5.3941960214247511077e+3,
        2.1213794301586595867e+4, 3.9307895800092710610e+4, 2.8729085735721942674e+4,
        5.2264952788528545610e+3};
    static const double c[8] = {
        1.42343711074968357734e0, 4.63033784615654529590e0, 5.76949722146069140550e0,
        3.64784832476320460504e0, 1.27045825245236838258e0, 2.41780725177450611770e-1,
        2.27238449892691845833e-2, 7.74545014278341407640e-4};
    static const double d[8] = {
        1.0, 2.05319162663775882187e0, 1.67638483018380384940e0, 6.89767334985100004550e-1,
        1.48103976427480074590e-1, 1.51986665636164571966e-2, 5.47593808499534494600e-4,
        1.05075007164441684324e-9};
    static const double e[8] = {
        6.65790464350110377720e0, 5.46378491116411436990e0, 1.78482653991729133580e0,
        2.96560571828504891230e-1, 2.65321895265761230930e-2, 1.24266094738807843860e-3,
        2.71155556874348757815e-5, 2.01033439929228813265e-7};
    static const double f[8] = {
        1.0, 5.99832206555887937690e-1, 1.36929880922735805310e-1, 1.48753612908506148525e-2,
        7.86869131145613259100e-4, 1.84631831751005468180e-5, 1.42151175831644588870e-7,
        2.04426310338993978564e-15};
    if (isnan(p) || p < 0 || p > 1)
        return NAN;
    if (p == 0)
        return -INFINITY;
    if (p == 1)
        return INFINITY;
    double q = p - 0.5;
    if (fabs(q) <= 0.425) {
        double r = 0.180625 - q * q;
        return q * poly8(a, r) / poly8(b, r);
    }
    double r = q < 0 ? p : 1.0 - p;
    r = sqrt(-log(r));
    double v;
    if (r <= 5.0) {
        r -= 1.6;
        v = poly8(c, r) / poly8(d, r);
    } else {
        r -= 5.0;
        v = poly8(e, r) / poly8(f, r);
    }
    return q < 0 ? -v : v;
}

/* ------------------------------------------------------------------ Student t */

/* One modified-Lentz step with partial numerator aa: updates c, d, returns the factor c d. */
static double lentz_step(double aa, double *c, double *d)
{
    const double tiny = 1e-300;
    *d = 1.0 + aa * *d;
    if (fabs(*d) < tiny)
        *d = tiny;
    *c = 1.0 + aa / *c;
    if (fabs(*c) < tiny)
        *c = tiny;
    *d = 1.0 / *d;
    return *d * *c;
}

/* Continued fraction of the incomplete beta (NR 3rd ed. eq. 6.4.5, modified Lentz). */
static double betacf(double a, double b, double x)
{
    const double tiny = 1e-300, eps = 1e-16;
    double qab = a + b, qap = a + 1.0, qam = a - 1.0;
    double c = 1.0, d = 1.0 - qab * x / qap;
    if (fabs(d) < tiny)
        d = tiny;
    d = 1.0 / d;
    double h = d;
    for (int m = 1; m <= 100000; m++) {
        int m2 = 2 * m;
        h *= lentz_step(m * (b - m) * x / ((qam + m2) * (a + m2)), &c, &d);
        double del = lentz_step(-(a + m) * (qab + m) * x / ((a + m2) * (qap + m2)), &c, &d);
        h *= del;
        if (fabs(del - 1.0) < eps)
            break;
    }
    return h;
}

static double lgam(double x)
{
    int sign;
    return lgamma_r(x, &sign);
}

/* I_x(a, b) given x and y = 1 - x (passed separately to keep its precision). */
static double ibeta(double a, double b, double x, double y)
{
    if (x <= 0)
        return 0.0;
    if (y <= 0)
        return 1.0;
    double lbt = lgam(a + b) - lgam(a) - lgam(b) + a * log(x) + b * log(y);
    double bt = exp(lbt);
    if (x < (a + 1.0) / (a + b + 2.0))
        return bt * betacf(a, b, x) / a;
    return 1.0 - bt * betacf(b, a, y) / b;
}

/* Two-sided tail P(|T| > t) for t >= 0. */
static double t_tail2(double t, double df)
{
    double t2 = t * t;
    return ibeta(0.5 * df, 0.5, df / (df + t2), t2 / (df + t2));
}

double tm_student_t_cdf(double t, double df)
{
    if (isnan(t) || !(df > 0))
        return NAN;
    if (isinf(t))
        return t > 0 ? 1.0 : 0.0;
    double half = 0.5 * t_tail2(fabs(t), df);
    return t > 0 ? 1.0 - half : half;
}

static double t_pdf(double t, double df)
{
    return exp(lgam(0.5 * (df + 1)) - lgam(0.5 * df) - 0.5 * log(df * M_PI) -
               0.5 * (df + 1) * log1p(t * t / df));
}

/* Cornish-Fisher expansion of the t quantile (A&S 26.7.5), z the normal quantile. */
static double t_cornish_fisher(double z, double df)
{
    double z2 = z * z, z3 = z2 * z, z5 = z3 * z2, z7 = z5 * z2, z9 = z7 * z2;
    double g1 = (z3 + z) / 4.0;
    double g2 = (5 * z5 + 16 * z3 + 3 * z) / 96.0;
    double g3 = (3 * z7 + 19 * z5 + 17 * z3 - 15 * z) / 384.0;
    double g4 = (79 * z9 + 776 * z7 + 1482 * z5 - 1920 * z3 - 945 * z) / 92160.0;
    return z + g1 / df + g2 / (df * df) + g3 / (df * df * df) + g4 / (df * df * df * df);
}

double tm_student_t_quantile(double p, double df)
{
    if (isnan(p) || !(p > 0 && p < 1) || !(df > 0))
        return NAN;
    if (p == 0.5)
        return 0.0;
    double pl = p < 0.5 ? p : 1.0 - p; /* lower tail probability, < 0.5 */
    double z = -tm_normal_quantile(pl); /* > 0 */
    double t;
    if ((df >= 1000 && pl >= 1e-6) || df >= 1e5) {
        t = t_cornish_fisher(z, df);
    } else if (df == 1) {
        t = 1.0 / tan(M_PI * pl); /* Cauchy: tan(pi (p - 1/2)), without the cancellation */
    } else {
        /* Solve t_tail2(t) = 2 pl for t > 0; t_tail2 decreases from 1 to 0. */
        double target = 2.0 * pl;
        double lo = 0.0, hi = t_cornish_fisher(z, df);
        if (!(hi > 0) || !isfinite(hi))
            hi = z > 1 ? z : 1.0;
        while (t_tail2(hi, df) > target && hi < 1e300)
            hi *= 2.0;
        t = hi;
        for (int it = 0; it < 200; it++) {
            double g = t_tail2(t, df) - target;
            if (g > 0)
                lo = t;
            else
                hi = t;
            double step = g / (2.0 * t_pdf(t, df)); /* g' = -2 pdf */
            double next = t + step;
            if (!(next > lo && next < hi))
                next = 0.5 * (lo + hi);
            if (fabs(next - t) <= 1e-15 * fabs(next) || hi - lo <= 1e-15 * hi) {
                t = next;
                break;
            }
            t = next;
        }
    }
    return p < 0.5 ? -t : t;
}

/* ------------------------------------------------------------------ Welford */

void tm_welford_init(tm_welford *w)
{
    w->n = 0;
    w->mean = 0.0;
    w->m2 = 0.0;
}

void tm_welford_add(tm_welford *w, double x)
{
    w->n++;
    double delta = x - w->mean;
    w->mean += delta / (double)w->n;
    w->m2 += delta * (x - w->mean);
}

double tm_welford_std(const tm_welford *w)
{
    return w->n < 2 ? NAN : sqrt(w->m2 / (double)(w->n - 1));
}

double tm_welford_ci95_half(const tm_welford *w)
{
    if (w->n < 2)
        return NAN;
    return tm_student_t_quantile(0.975, (double)(w->n - 1)) * tm_welford_std(w) /
           sqrt((double)w->n);
}

/* ------------------------------------------------------------------ percentiles */

double tm_quantile_sorted(const double *x, size_t n, double p)
{
    if (n == 0 || isnan(p))
        return NAN;
    if (p <= 0)
        return x[0];
    if (p >= 1)
        return x[n - 1];
    double h = (double)(n - 1) * p;
    size_t lo = (size_t)floor(h);
    if (lo + 1 >= n)
        return x[n - 1];
    double frac = h - (double)lo;
    return x[lo] + frac * (x[lo + 1] - x[lo]);
}

/* Total order on doubles: -0 before +0, so the sort does not depend on the input order. */
static int cmp_double(const void *pa, const void *pb)
{
    double a = *(const double *)pa, b = *(const double *)pb;
    if (a < b)
        return -1;
    if (a > b)
        return 1;
    return (int)(signbit(b) != 0) - (int)(signbit(a) != 0);
}

tm_status tm_sample_stats_compute(const double *x, size_t n, tm_sample_stats *s, tm_error *err)
{
    s->n = n;
    s->mean = s->std = s->min = s->max = s->p05 = s->p50 = s->p95 = NAN;
    s->ci95_lo = s->ci95_hi = NAN;
    if (n == 0)
        return TM_OK;
    double *sorted = malloc(n * sizeof *sorted);
    if (!sorted)
        return tm_error_set(err, TM_ENOMEM, "statistics of %zu values: out of memory", n);
    tm_welford w;
    tm_welford_init(&w);
    for (size_t i = 0; i < n; i++) {
        tm_welford_add(&w, x[i]);
        sorted[i] = x[i];
    }
    qsort(sorted, n, sizeof *sorted, cmp_double);
    s->mean = w.mean;
    s->std = tm_welford_std(&w);
    s->min = sorted[0];
    s->max = sorted[n - 1];
    s->p05 = tm_quantile_sorted(sorted, n, 0.05);
    s->p50 = tm_quantile_sorted(sorted, n, 0.50);
    s->p95 = tm_quantile_sorted(sorted, n, 0.95);
    double half = tm_welford_ci95_half(&w);
    s->ci95_lo = w.mean - half;
    s->ci95_hi = w.mean + half;
    free(sorted);
    return TM_OK;
}

/* ------------------------------------------------------------------ Wilson */

void tm_wilson_interval(uint64_t k, uint64_t n, double conf, double *lo, double *hi)
{
    if (n == 0 || k > n || !(conf > 0 && conf < 1)) {
        *lo = *hi = NAN;
        return;
    }
    double z = tm_normal_quantile(0.5 * (1.0 + conf)), z2 = z * z;
    double nn = (double)n, kk = (double)k;
    double centre = (kk + 0.5 * z2) / (nn + z2);
    double half = z * sqrt(kk * (nn - kk) / nn + 0.25 * z2) / (nn + z2);
    *lo = centre - half < 0 ? 0.0 : centre - half;
    *hi = centre + half > 1 ? 1.0 : centre + half;
}

/* ------------------------------------------------------------------ criteria */

tm_status tm_criterion_parse(const char *text, const char *const *names, size_t nm,
                             tm_criterion *c, tm_error *err)
{
    static const char *const ops[] = {"<=", "<", ">=", ">", "=="};
    if (!text)
        return tm_error_set(err, TM_EINVAL, "missing criterion (valid: metric op value, "
                            "op one of <= < >= > ==)");
    const char *s = text;
    while (isspace((unsigned char)*s))
        s++;
    const char *op = s;
    while (*op && !strchr("<>=!", *op))
        op++;
    const char *name_end = op;
    while (name_end > s && isspace((unsigned char)name_end[-1]))
        name_end--;
    size_t nlen = (size_t)(name_end - s);
    int which = -1;
    size_t oplen = 0;
    for (int k = 0; k < 5 && *op; k++) {
        size_t l = strlen(ops[k]);
        if (strncmp(op, ops[k], l) == 0 && !(op[l] && strchr("<>=!", op[l]))) {
            which = k;
            oplen = l;
            break;
        }
    }
    if (which < 0 || nlen == 0)
        return tm_error_set(err, TM_EINVAL, "criterion '%.200s' is not 'metric op value' "
                            "(op one of <= < >= > ==), e.g. 'deviation_front_pct <= 6'", text);
    const char *v = op + oplen;
    while (isspace((unsigned char)*v))
        v++;
    const char *vend = v + strlen(v);
    while (vend > v && isspace((unsigned char)vend[-1]))
        vend--;
    char num[64];
    size_t vlen = (size_t)(vend - v);
    double value = NAN;
    int ok = 0;
    if (vlen > 0 && vlen < sizeof num) {
        memcpy(num, v, vlen);
        num[vlen] = '\0';
        ok = tm_parse_number(num, &value) == TM_OK; /* decimal, finite: no 0x6, inf, nan */
    }
    if (!ok)
        return tm_error_set(err, TM_EINVAL, "criterion '%.200s': the threshold '%.*s' is not "
                            "a finite number", text, (int)(vlen > 64 ? 64 : vlen), v);
    size_t metric = nm;
    for (size_t j = 0; j < nm; j++)
        if (strlen(names[j]) == nlen && strncmp(names[j], s, nlen) == 0)
            metric = j;
    if (metric == nm) {
        char list[256] = "";
        for (size_t j = 0; j < nm; j++) {
            size_t used = strlen(list);
            if (used + strlen(names[j]) + 4 >= sizeof list) {
                strcat(list, ", ...");
                break;
            }
            if (j)
                strcat(list, ", ");
            strcat(list, names[j]);
        }
        return tm_error_set(err, TM_EINVAL, "criterion '%.200s': unknown metric '%.*s' "
                            "(valid: %s)", text, (int)(nlen > 64 ? 64 : nlen), s, list);
    }
    if (nlen + vlen + 5 >= sizeof c->text)
        return tm_error_set(err, TM_EINVAL, "criterion '%.200s' is longer than %zu characters",
                            text, sizeof c->text - 1);
    c->metric = metric;
    c->op = (tm_cmp)which;
    c->value = value;
    snprintf(c->text, sizeof c->text, "%.*s %s %s", (int)nlen, s, ops[which], num);
    return TM_OK;
}

int tm_criterion_eval(const tm_criterion *c, double v)
{
    switch (c->op) {
    case TM_CMP_LE: return v <= c->value;
    case TM_CMP_LT: return v < c->value;
    case TM_CMP_GE: return v >= c->value;
    case TM_CMP_GT: return v > c->value;
    case TM_CMP_EQ: return v == c->value;
    }
    return 0;
}
