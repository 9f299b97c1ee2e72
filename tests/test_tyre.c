/*
 * test_tyre.c — tm_mf_lateral (vehicle/tyre_mf.c) and the .tir reader (vehicle/tir.c).
 *
 * Checks:
 *  - zero slip: Fy0(alpha = -SHy) = SVy; with PHY* = 0, Fy0(0) = SVy at zero camber, and
 *    Fy0(0) = 0 when the PVY* and PHY* coefficients are 0;
 *  - the slope dFy0/dalpha at alpha = -SHy equals Ky (central difference, rel 1e-6) for
 *    several loads and cambers;
 *  - peak: with SVy = SHy = 0, max |Fy0| over a fine slip sweep equals Dy (rel 1e-6);
 *  - signs (ISO W-axis, TNO files): alpha > 0 gives Fy0 < 0 and Mz0 > 0 at small slip, the
 *    torque that turns the wheel towards its velocity (reduces alpha); trail t > 0;
 *  - load dependence: dfz with LFZO, muy linear in dfz, Ky peaking at PKY2 Fz0 LFZO, Dt;
 *  - Mz0 = -t Fy0 + Mzr term by term against an independent evaluation;
 *  - the example examples/tyres/agri_front.tir reads and gives its documented Ky;
 *  - the reader: comments, quotes, case, defaults; every malformed input rejected with
 *    TM_EFORMAT and the line number (missing essential keys, bad numbers, garbage, unknown
 *    sections, duplicates, non-SI units, hexadecimal numbers, ...) with control bytes quoted
 *    as \\xNN; a BOM skipped; 200 000 keys read fast; non-regular and over-size files refused;
 *    a mutation fuzz never crashes.
 */
#include "testutil.h"

#include "terramc/core.h"
#include "terramc/tyre.h"

#include <time.h>

static const char *EXAMPLE = "examples/tyres/agri_front.tir";

/* A complete minimal file; line numbers are referred to by the tests below. */
static const char *MINI =
    "[MODEL]\n"                      /* 1 */
    "FITTYP = 6\n"                   /* 2 */
    "[DIMENSION]\n"                  /* 3 */
    "UNLOADED_RADIUS = 0.3\n"        /* 4 */
    "[VERTICAL]\n"                   /* 5 */
    "FNOMIN = 3000\n"                /* 6 */
    "[LATERAL_COEFFICIENTS]\n"       /* 7 */
    "PCY1 = 1.3\n"                   /* 8 */
    "PDY1 = 1.0\n"                   /* 9 */
    "PKY1 = -15\n"                   /* 10 */
    "PKY2 = 1.7\n"                   /* 11 */
    "[ALIGNING_COEFFICIENTS]\n"      /* 12 */
    "QBZ1 = 10\n"                    /* 13 */
    "QCZ1 = 1.1\n"                   /* 14 */
    "QDZ1 = 0.1\n";                  /* 15 */

static tm_tir *read_example(void)
{
    tm_tir *t = NULL;
    tm_error err;
    tm_status st = tm_tir_read(EXAMPLE, &t, &err);
    if (st != TM_OK)
        fail_msg("%s: %s", EXAMPLE, err.message);
    return t;
}

static tm_mf_params example_params(void)
{
    tm_tir *t = read_example();
    tm_mf_params p = *tm_tir_params(t);
    tm_tir_free(t);
    return p;
}

static tm_mf_out mf(const tm_mf_params *p, double Fz, double a, double g)
{
    tm_mf_out o;
    tm_status st = tm_mf_lateral(p, Fz, a, g, &o);
    if (st != TM_OK)
        fail_msg("tm_mf_lateral: %s", tm_strerror(st));
    return o;
}

static double rel(double a, double b) { return fabs(a - b) / fmax(fabs(b), 1e-300); }

/* ------------------------------------------------------------------ model */

static void test_zero_slip(void **state)
{
    (void)state;
    tm_mf_params p = example_params();
    const double loads[] = {1500.0, 4000.0, 7000.0};
    const double cambers[] = {0.0, 0.05, -0.08};
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            tm_mf_out o = mf(&p, loads[i], 0.0, cambers[j]);
            tm_mf_out z = mf(&p, loads[i], -o.SHy, cambers[j]);
            assert_double_equal(z.Fy0, o.SVy, 1e-9 * loads[i]);
        }
    /* no horizontal shift: Fy0(0) = SVy at zero camber, and SVy = Fz (PVY1 + PVY2 dfz) LVY LMUY */
    p.phy1 = p.phy2 = p.phy3 = 0.0;
    tm_mf_out o = mf(&p, 5000.0, 0.0, 0.0);
    assert_double_equal(o.SHy, 0.0, 0.0);
    assert_double_equal(o.Fy0, o.SVy, 1e-9);
    assert_double_equal(o.SVy, 5000.0 * (p.pvy1 + p.pvy2 * 0.25), 1e-9);
    /* no shifts at all: exactly zero force, torque = residual torque Dr */
    p.pvy1 = p.pvy2 = p.pvy3 = p.pvy4 = 0.0;
    for (int i = 0; i < 3; i++) {
        o = mf(&p, loads[i], 0.0, 0.0);
        assert_double_equal(o.Fy0, 0.0, 0.0);
        assert_double_equal(o.SVy, 0.0, 0.0);
        assert_double_equal(o.Mz0, o.Dr, 1e-12);
    }
}

static void test_slope_is_Ky(void **state)
{
    (void)state;
    tm_mf_params p = example_params();
    const double loads[] = {800.0, 4000.0, 9000.0};
    const double cambers[] = {0.0, 0.06, -0.04};
    const double h = 1e-6;
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            tm_mf_out o = mf(&p, loads[i], 0.0, cambers[j]);
            const double a0 = -o.SHy;
            const double fp = mf(&p, loads[i], a0 + h, cambers[j]).Fy0;
            const double fm = mf(&p, loads[i], a0 - h, cambers[j]).Fy0;
            const double slope = (fp - fm) / (2.0 * h);
            if (rel(slope, o.Ky) > 1e-6)
                fail_msg("Fz %g gamma %g: slope %.10g vs Ky %.10g", loads[i], cambers[j], slope,
                         o.Ky);
            /* Ky = By Cy Dy by construction */
            assert_true(rel(o.By * o.Cy * o.Dy, o.Ky) < 1e-12);
        }
    /* the analytic Ky at zero camber */
    tm_mf_out o = mf(&p, 4000.0, 0.0, 0.0);
    assert_true(rel(o.Ky, p.pky1 * 4000.0 * sin(2.0 * atan(1.0 / p.pky2))) < 1e-12);
    /* camber reduces |Ky| by (1 - PKY3 |gamma|) */
    tm_mf_out c = mf(&p, 4000.0, 0.0, -0.1);
    assert_true(rel(c.Ky, o.Ky * (1.0 - p.pky3 * 0.1)) < 1e-12);
}

static void test_peak_is_Dy(void **state)
{
    (void)state;
    tm_mf_params p = example_params();
    p.phy1 = p.phy2 = p.phy3 = 0.0;
    p.pvy1 = p.pvy2 = p.pvy3 = p.pvy4 = 0.0;
    const double loads[] = {2000.0, 4000.0, 8000.0};
    for (int i = 0; i < 3; i++) {
        double maxpos = 0.0, maxneg = 0.0, Dy = 0.0;
        for (long k = -150000; k <= 150000; k++) {
            const double a = 1e-5 * (double)k;
            tm_mf_out o = mf(&p, loads[i], a, 0.0);
            Dy = o.Dy;
            if (o.Fy0 > maxpos)
                maxpos = o.Fy0;
            if (-o.Fy0 > maxneg)
                maxneg = -o.Fy0;
        }
        if (rel(maxpos, Dy) > 1e-6 || rel(maxneg, Dy) > 1e-6)
            fail_msg("Fz %g: peaks %.10g / %.10g vs Dy %.10g", loads[i], maxpos, maxneg, Dy);
        assert_true(rel(Dy, loads[i] * (p.pdy1 + p.pdy2 * (loads[i] / p.fnomin - 1.0))) < 1e-12);
    }
}

static void test_signs(void **state)
{
    (void)state;
    tm_mf_params p = example_params();
    assert_true(p.pky1 < 0.0); /* ISO file */
    for (double a = 0.01; a <= 0.05; a += 0.01) {
        tm_mf_out pos = mf(&p, 4000.0, a, 0.0), neg = mf(&p, 4000.0, -a, 0.0);
        assert_true(pos.Fy0 < 0.0);  /* slides left (alpha > 0): pushed right */
        assert_true(neg.Fy0 > 0.0);
        assert_true(pos.Mz0 > 0.0);  /* yaws left, towards the velocity: alpha decreases */
        assert_true(neg.Mz0 < 0.0);
        assert_true(pos.t > 0.0 && neg.t > 0.0);
        assert_true(pos.Mz0 * pos.Fy0 < 0.0);
    }
    /* an SAE-style set (PKY1 > 0) mirrors the force and the torque */
    tm_mf_params q = p;
    q.pky1 = -p.pky1;
    q.phy1 = q.phy2 = q.phy3 = q.pvy1 = q.pvy2 = q.pvy3 = q.pvy4 = 0.0;
    q.qdz6 = q.qdz7 = q.qdz8 = q.qdz9 = q.qhz1 = q.qhz2 = q.qhz3 = q.qhz4 = 0.0;
    tm_mf_out s = mf(&q, 4000.0, 0.03, 0.0);
    assert_true(s.Fy0 > 0.0 && s.Mz0 < 0.0);
}

static void test_load_dependence(void **state)
{
    (void)state;
    tm_mf_params p = example_params();
    tm_mf_out o = mf(&p, 6000.0, 0.0, 0.0);
    assert_double_equal(o.dfz, 0.5, 1e-15);
    assert_true(rel(o.muy, p.pdy1 + 0.5 * p.pdy2) < 1e-12);
    /* Dt = Fz (QDZ1 + QDZ2 dfz) R0/Fz0' */
    assert_true(rel(o.Dt, 6000.0 * (p.qdz1 + 0.5 * p.qdz2) * p.unloaded_radius / p.fnomin) <
                1e-12);
    /* LFZO scales the nominal load seen by dfz */
    tm_mf_params s = p;
    s.lfzo = 1.5;
    o = mf(&s, 6000.0, 0.0, 0.0);
    assert_double_equal(o.dfz, 0.0, 1e-15);
    assert_true(rel(o.muy, p.pdy1) < 1e-12);
    /* Ky peaks at Fz = PKY2 Fz0 LFZO with the value PKY1 Fz0 LFZO */
    const double fpk = p.pky2 * p.fnomin * s.lfzo;
    o = mf(&s, fpk, 0.0, 0.0);
    assert_true(rel(o.Ky, p.pky1 * p.fnomin * s.lfzo) < 1e-12);
    assert_true(fabs(mf(&s, 0.9 * fpk, 0.0, 0.0).Ky) < fabs(o.Ky));
    assert_true(fabs(mf(&s, 1.1 * fpk, 0.0, 0.0).Ky) < fabs(o.Ky));
    /* |Ky| and Dy grow with load, muy falls (PDY2 < 0) */
    double prevK = 0.0, prevD = 0.0, prevmu = 1e9;
    for (double Fz = 500.0; Fz <= 8000.0; Fz += 500.0) {
        tm_mf_out q = mf(&p, Fz, 0.0, 0.0);
        assert_true(fabs(q.Ky) > prevK && q.Dy > prevD && q.muy < prevmu);
        prevK = fabs(q.Ky);
        prevD = q.Dy;
        prevmu = q.muy;
    }
    /* off the ground */
    o = mf(&p, 0.0, 0.1, 0.0);
    assert_double_equal(o.Fy0, 0.0, 0.0);
    assert_double_equal(o.Mz0, 0.0, 0.0);
    o = mf(&p, -10.0, 0.1, 0.0);
    assert_double_equal(o.Fy0, 0.0, 0.0);
}

/* Independent evaluation of the aligning torque, written out again from [P] §4.3.2. */
static void test_aligning_terms(void **state)
{
    (void)state;
    tm_mf_params p = example_params();
    p.qdz10 = 0.05;
    p.qdz11 = -0.02;
    p.qbz6 = 0.3;
    const double Fz = 5200.0, a = 0.07, g = 0.04;
    tm_mf_out o = mf(&p, Fz, a, g);
    const double dfz = (Fz - p.fnomin) / p.fnomin;
    const double SHt = p.qhz1 + p.qhz2 * dfz + (p.qhz3 + p.qhz4 * dfz) * g;
    const double at = a + SHt;
    const double Bt = (p.qbz1 + p.qbz2 * dfz + p.qbz3 * dfz * dfz) *
                      (1 + p.qbz4 * g + p.qbz5 * fabs(g) + p.qbz6 * g * g);
    const double Ct = p.qcz1;
    const double Dt = Fz * (p.qdz1 + p.qdz2 * dfz) * (1 + p.qdz3 * g + p.qdz4 * g * g) *
                      p.unloaded_radius / p.fnomin;
    double Et = (p.qez1 + p.qez2 * dfz + p.qez3 * dfz * dfz) *
                (1 + (p.qez4 + p.qez5 * g) * (2 / 3.14159265358979323846) * atan(Bt * Ct * at));
    if (Et > 1)
        Et = 1;
    const double t = Dt * cos(Ct * atan(Bt * at - Et * (Bt * at - atan(Bt * at)))) * cos(a);
    const double SHf = o.SHy + o.SVy / o.Ky;
    const double Br = p.qbz9 + p.qbz10 * o.By * o.Cy;
    const double Dr = Fz * p.unloaded_radius *
                      ((p.qdz6 + p.qdz7 * dfz) + (p.qdz8 + p.qdz9 * dfz) * g +
                       (p.qdz10 + p.qdz11 * dfz) * g * fabs(g));
    const double Mzr = Dr * cos(atan(Br * (a + SHf))) * cos(a);
    assert_true(rel(o.t, t) < 1e-12);
    assert_true(rel(o.Mzr, Mzr) < 1e-9);
    assert_true(rel(o.Mz0, -t * o.Fy0 + Mzr) < 1e-9);
    /* trail peak: t(alpha_t = 0) = Dt cos(alpha) */
    tm_mf_out z = mf(&p, Fz, -o.SHt, g);
    assert_true(rel(z.t, z.Dt * cos(-o.SHt)) < 1e-12);
}

static void test_bad_arguments(void **state)
{
    (void)state;
    tm_mf_params p = example_params();
    tm_mf_out o;
    assert_int_equal(tm_mf_lateral(NULL, 1000, 0, 0, &o), TM_EINVAL);
    assert_int_equal(tm_mf_lateral(&p, 1000, 0, 0, NULL), TM_EINVAL);
    assert_int_equal(tm_mf_lateral(&p, NAN, 0, 0, &o), TM_EINVAL);
    assert_int_equal(tm_mf_lateral(&p, 1000, INFINITY, 0, &o), TM_EINVAL);
    assert_int_equal(tm_mf_lateral(&p, 1000, 0, NAN, &o), TM_EINVAL);
    tm_mf_params d;
    tm_mf_params_default(&d); /* FNOMIN = 0 */
    assert_int_equal(tm_mf_lateral(&d, 1000, 0, 0, &o), TM_EINVAL);
    assert_double_equal(d.lmuy, 1.0, 0.0);
    assert_double_equal(d.pdy2, 0.0, 0.0);
}

/* ------------------------------------------------------------------ reader */

static void test_example_reads(void **state)
{
    (void)state;
    tm_tir *t = read_example();
    const tm_mf_params *p = tm_tir_params(t);
    assert_string_equal(tm_tir_name(t), EXAMPLE);
    assert_double_equal(p->fnomin, 4000.0, 0.0);
    assert_double_equal(p->unloaded_radius, 0.390, 0.0);
    assert_double_equal(p->width, 0.205, 0.0);
    assert_double_equal(p->vertical_stiffness, 250000.0, 0.0);
    assert_int_equal(p->fittyp, 6);
    assert_string_equal(p->tyreside, "LEFT");
    assert_double_equal(p->pcy1, 1.35, 0.0);
    assert_double_equal(p->qdz1, 0.09, 0.0);
    assert_true(tm_tir_line_of(t, "fnomin") > 0);
    assert_int_equal(tm_tir_line_of(t, "QDZ10"), 0); /* defaulted */
    assert_int_equal(tm_tir_line_of(t, "NO_SUCH_KEY"), 0);
    /* documented in the file: Ky(Fz0) = -35.2 kN/rad, peak trail 35 mm */
    tm_mf_out o = mf(p, 4000.0, 0.0, 0.0);
    assert_double_equal(o.Ky, -35200.0, 1e-6);
    assert_double_equal(o.Dt, 0.0351, 1e-12);
    tm_tir_free(t);
}

static void test_parse_minimal(void **state)
{
    (void)state;
    tm_tir *t = NULL;
    tm_error err;
    assert_int_equal(tm_tir_parse_string(MINI, "mini.tir", &t, &err), TM_OK);
    const tm_mf_params *p = tm_tir_params(t);
    assert_double_equal(p->fnomin, 3000.0, 0.0);
    assert_double_equal(p->pky1, -15.0, 0.0);
    /* defaults: scaling 1, others 0 */
    assert_double_equal(p->lfzo, 1.0, 0.0);
    assert_double_equal(p->lres, 1.0, 0.0);
    assert_double_equal(p->lgaz, 1.0, 0.0);
    assert_double_equal(p->pey1, 0.0, 0.0);
    assert_double_equal(p->qbz9, 0.0, 0.0);
    assert_int_equal(tm_tir_line_of(t, "PKY2"), 11);
    tm_mf_params c;
    assert_int_equal(tm_tir_get_params(t, &c), TM_OK);
    c.lmuy = 0.5;
    assert_int_equal(tm_tir_set_params(t, &c), TM_OK);
    assert_double_equal(tm_tir_params(t)->lmuy, 0.5, 0.0);
    tm_tir_free(t);

    /* comments, quotes, case, CRLF, blank lines, unknown keys and sections' tables */
    const char *txt =
        "$ header comment\r\n"
        "! another comment\n"
        "[mdi_header]\n"
        "FILE_TYPE = 'tir'   $ quoted, with a comment\n"
        "file_format = \"ASCII\"\n"
        "[Dimension]\n"
        "unloaded_radius=0.35!no spaces\n"
        "  Rim_Radius = 0.2   \n"
        "\n"
        "[VERTICAL]\n"
        "Fnomin = 4.5e3\n"
        "[SHAPE]\n"
        "{radial width}\n"
        " 1.0    0.0\n"
        "[LATERAL_COEFFICIENTS]\n"
        "pcy1 = +1.3\n"
        "PDY1 = 1\n"
        "PKY1 = -20\n"
        "PKY2 = 2\n"
        "PZZ9 = 3.0\n"
        "[ALIGNING_COEFFICIENTS]\n"
        "QBZ1 = 9\n"
        "QCZ1 = 1.2\n"
        "QDZ1 = .08\n"
        "[units]\n"
        "length = 'Meter'\n";
    assert_int_equal(tm_tir_parse_string(txt, NULL, &t, &err), TM_OK);
    assert_double_equal(tm_tir_params(t)->unloaded_radius, 0.35, 0.0);
    assert_double_equal(tm_tir_params(t)->fnomin, 4500.0, 0.0);
    assert_double_equal(tm_tir_params(t)->qdz1, 0.08, 0.0);
    assert_string_equal(tm_tir_name(t), "<string>");
    tm_tir_free(t);

    assert_int_equal(tm_tir_create(&t), TM_OK);
    assert_double_equal(tm_tir_params(t)->lky, 1.0, 0.0);
    assert_string_equal(tm_tir_name(t), "");
    tm_tir_free(t);
    tm_tir_free(NULL);
}

/* Replace line n (1-based) of MINI with repl (NULL: delete it); parse; expect TM_EFORMAT
 * and a message containing every needle. */
static void expect_bad(const char *text, const char *n1, const char *n2, const char *n3)
{
    tm_tir *t = (tm_tir *)0x1;
    tm_error err;
    tm_status st = tm_tir_parse_string(text, "bad.tir", &t, &err);
    if (st != TM_EFORMAT)
        fail_msg("expected TM_EFORMAT, got %s for:\n%s", tm_strerror(st), text);
    assert_null(t);
    assert_int_equal(err.status, TM_EFORMAT);
    const char *need[] = {n1, n2, n3};
    for (int i = 0; i < 3; i++)
        if (need[i] && !strstr(err.message, need[i]))
            fail_msg("message '%s' lacks '%s'", err.message, need[i]);
}

static char *mini_edit(int n, const char *repl)
{
    char *out = malloc(strlen(MINI) + (repl ? strlen(repl) : 0) + 8);
    assert_non_null(out);
    out[0] = '\0';
    const char *s = MINI;
    for (int line = 1; *s; line++) {
        const char *nl = strchr(s, '\n');
        size_t len = nl ? (size_t)(nl - s) + 1 : strlen(s);
        if (line == n) {
            if (repl) {
                strcat(out, repl);
                strcat(out, "\n");
            }
        } else {
            strncat(out, s, len);
        }
        s += len;
    }
    return out;
}

static void test_missing_essential(void **state)
{
    (void)state;
    static const struct {
        int line;
        const char *key, *where;
    } ess[] = {
        {4, "UNLOADED_RADIUS", "bad.tir:3:"}, {6, "FNOMIN", "bad.tir:5:"},
        {8, "PCY1", "bad.tir:7:"},            {9, "PDY1", "bad.tir:7:"},
        {10, "PKY1", "bad.tir:7:"},           {11, "PKY2", "bad.tir:7:"},
        {13, "QBZ1", "bad.tir:12:"},          {14, "QCZ1", "bad.tir:12:"},
        {15, "QDZ1", "bad.tir:12:"},
    };
    for (size_t i = 0; i < sizeof ess / sizeof ess[0]; i++) {
        char *txt = mini_edit(ess[i].line, NULL);
        expect_bad(txt, ess[i].key, ess[i].where, "required");
        free(txt);
    }
    /* a whole section missing: named, at the last line */
    char *txt = mini_edit(5, "$ no vertical");
    char *t2 = strstr(txt, "FNOMIN");
    memcpy(t2, "$NOMIN", 6);
    expect_bad(txt, "[VERTICAL]", "FNOMIN", "bad.tir:15:");
    free(txt);
}

static void test_malformed(void **state)
{
    (void)state;
    static const struct {
        int line;
        const char *repl, *n1, *n2;
    } bad[] = {
        {8, "PCY1 = 1.3x", "bad.tir:8:", "bad number"},
        {8, "PCY1 = abc", "bad.tir:8:", "PCY1"},
        {8, "PCY1 = 1e999", "bad.tir:8:", "bad number"},
        {8, "PCY1 = nan", "bad.tir:8:", "bad number"},
        {8, "PCY1 = 1.3 2.0", "bad.tir:8:", "PCY1"},
        {8, "PCY1 = 'one'", "bad.tir:8:", "expected a number"},
        {8, "PCY1 =", "bad.tir:8:", "no value"},
        {8, "PCY1 = 'unterminated", "bad.tir:8:", "unterminated"},
        {8, "this is garbage", "bad.tir:8:", "KEY = value"},
        {8, "= 3", "bad.tir:8:", "missing key"},
        {8, "1PCY = 3", "bad.tir:8:", "malformed key"},
        {8, "PC-Y1 = 3", "bad.tir:8:", "malformed key"},
        {7, "[LATERAL_COEFFICIENTS", "bad.tir:7:", "section header"},
        {7, "[LATERAL_COEFFICIENTS] x", "bad.tir:7:", "section header"},
        {7, "[]", "bad.tir:7:", "section header"},
        {7, "[LATERAL_STUFF]", "bad.tir:7:", "unknown section [LATERAL_STUFF]"},
        {9, "PCY1 = 1.4", "bad.tir:9:", "duplicate key PCY1"},
        {9, "pcy1 = 1.4", "bad.tir:9:", "line 8"},
        {1, "FITTYP = 6", "bad.tir:1:", "before the first"},
        {2, "FITTYP = 6.5", "bad.tir:2:", "integer"},
        {2, "TYRESIDE = 'UP'", "bad.tir:2:", "TYRESIDE"},
        {2, "TYRESIDE = 'LEFT' 'RIGHT'", "bad.tir:2:", "TYRESIDE"},
        {6, "FNOMIN = -3000", "bad.tir:6:", "FNOMIN must be > 0"},
        {6, "FNOMIN = 0", "bad.tir:6:", "FNOMIN"},
        {4, "UNLOADED_RADIUS = 0", "bad.tir:4:", "UNLOADED_RADIUS must be"},
        {11, "PKY2 = 0", "bad.tir:11:", "PKY2 must be non-zero"},
        {8, "PCY1 = -1", "bad.tir:8:", "PCY1 must be > 0"},
        {5, "[DIMENSION]", "bad.tir:5:", "appears twice"},
        /* decimal numbers only (issue #16 case 11) */
        {8, "PCY1 = 0x1.4p0", "bad.tir:8:", "bad number '0x1.4p0' for PCY1"},
        {2, "FITTYP = 0x6", "bad.tir:2:", "bad number '0x6'"},
        {8, "PCY1 = -inf", "bad.tir:8:", "bad number"},
        {8, "PCY1 = 1e-400", "bad.tir:8:", "bad number"},
        /* input quoted with its control bytes escaped (issue #16 case 17) */
        {8, "PCY1 = 1.3\x1b[2J", "bad.tir:8:", "'1.3\\x1b[2J'"},
        {7, "[LATERAL\x07" "COEFFICIENTS]", "bad.tir:7:", "unknown section [LATERAL\\x07COEFFICIENTS]"},
        {8, "garbage\x01here", "bad.tir:8:", "found 'garbage\\x01here'"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        char *txt = mini_edit(bad[i].line, bad[i].repl);
        expect_bad(txt, bad[i].n1, bad[i].n2, NULL);
        free(txt);
    }
    /* units other than SI */
    size_t n = strlen(MINI) + 64;
    char *txt = malloc(n);
    snprintf(txt, n, "%s[UNITS]\nLENGTH = 'mm'\n", MINI);
    expect_bad(txt, "bad.tir:17:", "LENGTH", "SI");
    free(txt);
    /* a scaling factor that would divide by zero */
    txt = malloc(n);
    snprintf(txt, n, "%s[SCALING_COEFFICIENTS]\nLMUY = 0\n", MINI);
    expect_bad(txt, "bad.tir:17:", "LMUY", NULL);
    free(txt);
    /* an empty file lacks everything */
    expect_bad("", "UNLOADED_RADIUS", "bad.tir:1:", "[DIMENSION]");
}

/* A UTF-8 byte-order mark is skipped, as the INI and CSV readers do (issue #16 case 17). */
static void test_bom(void **state)
{
    (void)state;
    size_t n = strlen(MINI) + 4;
    char *txt = malloc(n);
    snprintf(txt, n, "\xEF\xBB\xBF%s", MINI);
    tm_tir *t = NULL;
    tm_error err;
    if (tm_tir_parse_string(txt, "bom.tir", &t, &err) != TM_OK)
        fail_msg("%s", err.message);
    assert_double_equal(tm_tir_params(t)->pcy1, 1.3, 0);
    assert_int_equal(tm_tir_line_of(t, "PCY1"), 8);
    tm_tir_free(t);
    /* only at the start */
    snprintf(txt, n, "%s", MINI);
    char *edited = mini_edit(9, "\xEF\xBB\xBFPDY1 = 1.0");
    expect_bad(edited, "bad.tir:9:", "malformed key", NULL);
    free(edited);
    free(txt);
}

/* Many keys: the duplicate check is O(log n) per key (issue #16 case 2: 200 000 keys took
 * 59 s), also when every key shares a long prefix (a weak string hash's worst case). */
static void test_many_keys(void **state)
{
    (void)state;
    const char *fmts[] = {"K%06d = 1\n", "A_VERY_LONG_COMMON_KEY_PREFIX_%06d = 1\n"};
    for (int f = 0; f < 2; f++) {
        const size_t n = 200000, cap = strlen(MINI) + n * 48 + 128;
        char *txt = malloc(cap), *p = txt;
        p += sprintf(p, "%s[TURNSLIP_COEFFICIENTS]\n", MINI);
        for (size_t i = 0; i < n; i++)
            p += sprintf(p, fmts[f], (int)i);
        tm_tir *t = NULL;
        tm_error err;
        struct timespec t0, t1;
        clock_gettime(CLOCK_MONOTONIC, &t0);
        tm_status st = tm_tir_parse_string(txt, "many.tir", &t, &err);
        clock_gettime(CLOCK_MONOTONIC, &t1);
        double s = (double)(t1.tv_sec - t0.tv_sec) + 1e-9 * (double)(t1.tv_nsec - t0.tv_nsec);
        print_message("%zu keys%s: %.3f s\n", n, f ? " with a 30-character common prefix" : "", s);
        if (st != TM_OK)
            fail_msg("%s", err.message);
        tm_tir_free(t);
        /* the same with a repeat at the end: named with its first line */
        p += sprintf(p, fmts[f], 5);
        expect_bad(txt, "bad.tir:200017:", "duplicate key", "first given on line 22");
        assert_true(s < 10.0); /* 59 s before; generous for ASan on a loaded machine */
        free(txt);
    }
}

static void test_read_errors(void **state)
{
    (void)state;
    tm_tir *t = NULL;
    tm_error err;
    assert_int_equal(tm_tir_read("/nonexistent/x.tir", &t, &err), TM_EINVAL);
    assert_null(t);
    assert_non_null(strstr(err.message, "/nonexistent/x.tir"));
    assert_int_equal(tm_tir_read(NULL, &t, &err), TM_EINVAL);
    assert_int_equal(tm_tir_parse_string(MINI, "x", NULL, &err), TM_EINVAL);

    char dir[64], path[128];
    tu_tmpdir(dir, sizeof dir);
    snprintf(path, sizeof path, "%s/bad.tir", dir);
    FILE *f = fopen(path, "w");
    assert_non_null(f);
    fputs(MINI, f);
    fputs("[ALIGNING_COEFFICIENTS]\nQBZ2 = oops\n", f);
    fclose(f);
    assert_int_equal(tm_tir_read(path, &t, &err), TM_EFORMAT);
    char want[160];
    snprintf(want, sizeof want, "%s:16:", path);
    /* line 16 is the second [ALIGNING_COEFFICIENTS]: reported as a repeated section */
    assert_non_null(strstr(err.message, want));
    f = fopen(path, "w");
    fputs(MINI, f);
    fputs("QBZ2 = oops\n", f);
    fclose(f);
    assert_int_equal(tm_tir_read(path, &t, &err), TM_EFORMAT);
    assert_non_null(strstr(err.message, want));
    assert_non_null(strstr(err.message, "oops"));
    f = fopen(path, "w");
    fwrite("[MODEL]\nFITTYP = 6\0\n", 1, 21, f);
    fclose(f);
    assert_int_equal(tm_tir_read(path, &t, &err), TM_EFORMAT);
    assert_non_null(strstr(err.message, "NUL"));
    remove(path);
    /* not a regular file: refused without reading (issue #16 case 3) */
    assert_int_equal(tm_tir_read("/dev/zero", &t, &err), TM_EINVAL);
    assert_null(t);
    assert_non_null(strstr(err.message, "'/dev/zero' is a character device, not a regular file"));
    assert_int_equal(tm_tir_read(dir, &t, &err), TM_EINVAL);
    assert_non_null(strstr(err.message, "is a directory"));
    /* the size limit, 2 MiB: at the limit read (comments), one byte more refused */
    const size_t lim = 2u << 20;
    char *big = malloc(lim);
    size_t m = strlen(MINI);
    memcpy(big, MINI, m);
    memset(big + m, '$', lim - m);
    big[lim - 1] = '\n';
    f = fopen(path, "wb");
    assert_int_equal(fwrite(big, 1, lim, f), lim);
    fclose(f);
    assert_int_equal(tm_tir_read(path, &t, &err), TM_OK);
    tm_tir_free(t);
    f = fopen(path, "ab");
    fputc('\n', f);
    fclose(f);
    assert_int_equal(tm_tir_read(path, &t, &err), TM_ELIMIT);
    assert_non_null(strstr(err.message, "the limit of 2 MiB (2097152 bytes) for a .tir tyre file"));
    free(big);
    remove(path);
    rmdir(dir);
}

/* Mutation fuzz of the example: any result is fine as long as it is TM_OK or TM_EFORMAT,
 * a failure leaves *tir NULL with a message, and nothing crashes (run under ASan). */
static void test_fuzz(void **state)
{
    (void)state;
    char *orig = tu_slurp(EXAMPLE);
    assert_non_null(orig);
    const size_t n = strlen(orig);
    char *buf = malloc(n + 1);
    tm_rng rng;
    tm_rng_init(&rng, 2026, 0, TM_STREAM_USER + 77);
    const char alphabet[] = "=[]$!'\"\n \t0123456789.eE-+xQPL_";
    int ok = 0;
    for (int it = 0; it < 3000; it++) {
        memcpy(buf, orig, n + 1);
        const int edits = 1 + (int)(tm_rng_u64(&rng) % 4);
        size_t len = n;
        for (int e = 0; e < edits; e++) {
            size_t pos = (size_t)(tm_rng_u64(&rng) % len);
            if (tm_rng_u64(&rng) % 5 == 0) { /* truncate */
                buf[pos] = '\0';
                len = pos > 0 ? pos : 1;
                if (pos == 0)
                    break;
            } else {
                buf[pos] = alphabet[tm_rng_u64(&rng) % (sizeof alphabet - 1)];
            }
        }
        tm_tir *t = NULL;
        tm_error err;
        tm_status st = tm_tir_parse_string(buf, "fuzz.tir", &t, &err);
        if (st == TM_OK) {
            ok++;
            assert_non_null(t);
            tm_mf_out o;
            (void)tm_mf_lateral(tm_tir_params(t), 4000.0, 0.05, 0.01, &o);
            tm_tir_free(t);
        } else {
            assert_int_equal(st, TM_EFORMAT);
            assert_null(t);
            assert_true(strncmp(err.message, "fuzz.tir:", 9) == 0);
        }
    }
    assert_true(ok > 0);
    free(buf);
    free(orig);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_zero_slip),        cmocka_unit_test(test_slope_is_Ky),
        cmocka_unit_test(test_peak_is_Dy),       cmocka_unit_test(test_signs),
        cmocka_unit_test(test_load_dependence),  cmocka_unit_test(test_aligning_terms),
        cmocka_unit_test(test_bad_arguments),    cmocka_unit_test(test_example_reads),
        cmocka_unit_test(test_parse_minimal),    cmocka_unit_test(test_missing_essential),
        cmocka_unit_test(test_malformed),        cmocka_unit_test(test_read_errors),
        cmocka_unit_test(test_bom),              cmocka_unit_test(test_many_keys),
        cmocka_unit_test(test_fuzz),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
