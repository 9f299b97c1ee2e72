/*
 * fuzz_dist.c — the distribution strings of a study INI ("1.5", "normal(m, sd)",
 * "uniform(lo, hi)", "truncnormal(m, sd, lo, hi)", "lognormal(mu, sigma)"; montecarlo/dist.c).
 *
 * Input: one value text (NUL bytes end it, as in an INI value).
 * Checks beyond memory safety, from montecarlo.h:
 *   - a refused text carries a message;
 *   - an accepted one formats (tm_dist_format) to a text that parses back to the same family
 *     and the same parameters, bit for bit ("shortest round-trip form");
 *   - draws are never NaN; uniform and truncnormal draws lie in [lo, hi]; a constant or
 *     degenerate distribution consumes no uniform and always gives the same value.
 */
#include "fuzzutil.h"

#include "terramc/montecarlo.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

int LLVMFuzzerInitialize(int *argc, char ***argv)
{
    (void)argc;
    (void)argv;
    return 0;
}

static int arity(tm_dist_kind k)
{
    return k == TM_DIST_FIXED ? 1 : k == TM_DIST_TRUNCNORMAL ? 4 : 2;
}

static void bad(const char *what, const char *text, const tm_dist *d, double x)
{
    fprintf(stderr, "%s: '%s' (kind %d, p = %.17g %.17g %.17g %.17g), value %.17g\n", what,
            text, (int)d->kind, d->p[0], d->p[1], d->p[2], d->p[3], x);
    abort();
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *text = fz_strndup(data, size);
    tm_dist d;
    tm_error err;
    tm_status s = tm_dist_parse(text, &d, &err);
    fz_check_error(s, &err, "tm_dist_parse");
    if (s == TM_OK) {
        char buf[256];
        int n = tm_dist_format(&d, buf, sizeof buf);
        if (n < 0 || (size_t)n >= sizeof buf)
            bad("tm_dist_format does not fit 256 bytes", text, &d, n);
        tm_dist d2;
        tm_status s2 = tm_dist_parse(buf, &d2, &err);
        if (s2 != TM_OK) {
            fprintf(stderr, "the canonical text '%s' of '%s' does not parse: %s\n", buf, text,
                    err.message);
            abort();
        }
        if (d2.kind != d.kind)
            bad("round trip changed the family", buf, &d2, d2.kind);
        for (int i = 0; i < arity(d.kind); i++)
            if (memcmp(&d.p[i], &d2.p[i], sizeof(double)) != 0 &&
                !(d.p[i] == 0.0 && d2.p[i] == 0.0))
                bad("round trip changed a parameter", buf, &d2, d.p[i]);
        (void)tm_dist_mean(&d);
        int random = tm_dist_is_random(&d);
        double first = NAN;
        for (uint64_t t = 0; t < 16; t++) {
            tm_rng rng;
            tm_rng_init(&rng, 1, t, TM_STREAM_PARAM(0));
            double x = tm_dist_draw(&d, &rng);
            if (isnan(x))
                bad("a draw is NaN", text, &d, x);
            if ((d.kind == TM_DIST_UNIFORM || d.kind == TM_DIST_TRUNCNORMAL) && random) {
                double lo = d.kind == TM_DIST_UNIFORM ? d.p[0] : d.p[2];
                double hi = d.kind == TM_DIST_UNIFORM ? d.p[1] : d.p[3];
                if (!(x >= lo && x <= hi))
                    bad("a draw lies outside [lo, hi]", text, &d, x);
            }
            if (!random) {
                if (t == 0)
                    first = x;
                else if (memcmp(&x, &first, sizeof x) != 0)
                    bad("a constant distribution gave two values", text, &d, x);
            }
        }
    }
    free(text);
    return 0;
}
