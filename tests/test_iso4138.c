/*
 * test_iso4138.c — the ISO 4138 constant steering-wheel angle manoeuvre (iso4138_sw) of the
 * Ackermann vehicle (docs/vehicles.md §14):
 *  - the understeer gradient against the linear bicycle model, K = m_f / C_f - m_r / C_r
 *    (Gillespie eq. 6-15), with m_f = m b / L, m_r = m a / L from the vehicle's CG and
 *    C_f, C_r the axles' cornering stiffnesses dFy/dalpha at alpha = 0 of the same .tir
 *    (tm_mf_lateral) at the trial's own wheel loads;
 *  - the metrics, the added trajectory columns and the figures through the CLI;
 *  - left / right mirror symmetry; bad keys refused.
 */
#include "testutil.h"

#include "terramc/tyre.h"
#include "terramc/vehicle.h"

#define INI "examples/ackermann_iso4138.ini"

/* The bicycle-model tyre: aligning torque and force offsets off (LTR, LRES, LHY, LVY = 0), so
 * that the axles carry only the cornering forces the linear model knows. */
static void write_plain_tir(const char *dir, char *path, size_t len)
{
    snprintf(path, len, "%s/plain.tir", dir);
    assert_int_equal(tu_system("sed -e 's/^LTR .*/LTR = 0.0/' -e 's/^LRES .*/LRES = 0.0/' -e 's/^LHY .*/LHY = 0.0/' "
                               "-e 's/^LVY .*/LVY = 0.0/' examples/tyres/agri_front.tir > '%s'", path),
                     0);
}

typedef struct run_out {
    tm_trial_result r;
    double a_cg, wheelbase, mass;   /* the vehicle's [m], [m], [kg] */
    double fz[4];                   /* wheel loads at the first point of the speed ramp [N] */
} run_out;

/* One trial of the example on a flat road with extra settings; the wheel loads come from the
 * recorded trajectory at the first quasi-steady point (a_y about 0.15 m/s^2). */
static run_out run(const char *const *sets)
{
    tm_config *cfg = NULL;
    tm_error e;
    if (tm_config_load(INI, &cfg, &e) != TM_OK)
        fail_msg("%s", e.message);
    for (size_t i = 0; sets && sets[i]; i++)
        if (tm_config_set(cfg, sets[i], &e) != TM_OK)
            fail_msg("%s", e.message);
    tm_trial_setup *s = NULL;
    if (tm_trial_setup_create(cfg, &s, &e) != TM_OK)
        fail_msg("%s", e.message);
    tm_config_free(cfg);
    tm_trial_work *w = NULL;
    assert_int_equal(tm_trial_work_create(s, &w, &e), TM_OK);
    /* a flat road (the field scaled down to Gd(n0) = 1e-12 m^3): the linear range is a few
     * per cent of curvature, the class A roughness would blur it */
    assert_int_equal(tm_trial_work_set(w, "road", "gd0", 1e-12, &e), TM_OK);
    run_out o;
    memset(&o, 0, sizeof o);
    double *rec = NULL;
    size_t nrec = 0;
    tm_trial_run(s, w, 1, 0, &o.r, &rec, &nrec);
    if (o.r.status != TM_OK)
        fail_msg("trial failed: %s", o.r.message);
    o.a_cg = tm_trial_setup_value(s, "vehicle", "a_cg");
    o.wheelbase = tm_trial_setup_value(s, "vehicle", "wheelbase");
    o.mass = tm_trial_setup_value(s, "vehicle", "m_sprung") + 4.0 * tm_trial_setup_value(s, "vehicle", "m_unsprung");
    long cay = tm_trial_setup_column_index(s, "lat_acc_mps2");
    const char *fzn[4] = {"fz_fl_N", "fz_fr_N", "fz_rl_N", "fz_rr_N"};
    assert_true(cay >= 0);
    size_t nc = tm_trial_setup_ncolumns(s);
    for (size_t i = 0; i < nrec; i++)
        if (!isnan(rec[i * nc + (size_t)cay])) {
            for (int k = 0; k < 4; k++)
                o.fz[k] = rec[i * nc + (size_t)tm_trial_setup_column_index(s, fzn[k])];
            break;
        }
    assert_true(o.fz[0] > 1000.0);
    free(rec);
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
    return o;
}

/* Cornering stiffness dFy/dalpha at alpha = 0 [N/rad] of the .tir at load Fz (central
 * difference of tm_mf_lateral). */
static double cornering_stiffness(const tm_mf_params *p, double fz)
{
    tm_mf_out a, b;
    double h = 1e-5;
    assert_int_equal(tm_mf_lateral(p, fz, h, 0.0, &a), TM_OK);
    assert_int_equal(tm_mf_lateral(p, fz, -h, 0.0, &b), TM_OK);
    return fabs(a.Fy0 - b.Fy0) / (2.0 * h);
}

/* Bicycle-model understeer gradient [deg/g] of a run. */
static double bicycle(const run_out *o, const tm_mf_params *tp)
{
    double L = o->wheelbase, g = 9.81;
    double mf = o->mass * (L - o->a_cg) / L, mr = o->mass * o->a_cg / L;
    double Cf = cornering_stiffness(tp, o->fz[0]) + cornering_stiffness(tp, o->fz[1]);
    double Cr = cornering_stiffness(tp, o->fz[2]) + cornering_stiffness(tp, o->fz[3]);
    return (mf / Cf - mr / Cr) * 180.0 / M_PI * g;
}

static void test_understeer_gradient_against_the_bicycle_model(void **state)
{
    (void)state;
    char dir[256], tir[512], set_tir[600];
    tu_tmpdir(dir, sizeof dir);
    write_plain_tir(dir, tir, sizeof tir);
    snprintf(set_tir, sizeof set_tir, "vehicle.tyre_file=%s", tir);
    tm_tir *t = NULL;
    tm_error e;
    assert_int_equal(tm_tir_read(tir, &t, &e), TM_OK);
    tm_mf_params tp;
    assert_int_equal(tm_tir_get_params(t, &tp), TM_OK);
    tm_tir_free(t);
    /* slow speed ramp, linear range a_y <= 1.5 m/s^2 */
    const char *base[] = {set_tir, "maneuver.speed=2", "maneuver.accel=0.05", "maneuver.ay_fit_max=1.5", NULL, NULL};
    run_out nominal = run(base);
    base[4] = "vehicle.a_cg=1.1"; /* CG 0.2 m forward: more load on the front axle */
    run_out forward = run(base);
    double ks1 = tm_trial_result_get(&nominal.r, "understeer_gradient_degpg");
    double ks2 = tm_trial_result_get(&forward.r, "understeer_gradient_degpg");
    double kb1 = bicycle(&nominal, &tp), kb2 = bicycle(&forward, &tp);
    double term = (nominal.mass * (nominal.wheelbase - nominal.a_cg) / nominal.wheelbase) /
                  (cornering_stiffness(&tp, nominal.fz[0]) + cornering_stiffness(&tp, nominal.fz[1])) * 180.0 / M_PI * 9.81;
    print_message("a_cg %.2f m: K simulated %.3f deg/g, bicycle %.3f deg/g (front term %.2f deg/g), fit R^2 %.5f\n",
                  nominal.a_cg, ks1, kb1, term, tm_trial_result_get(&nominal.r, "understeer_fit_r2"));
    print_message("a_cg %.2f m: K simulated %.3f deg/g, bicycle %.3f deg/g\n", forward.a_cg, ks2, kb2);
    print_message("change of K with the CG: simulated %.3f, bicycle %.3f deg/g\n", ks2 - ks1, kb2 - kb1);
    /* the linear range is linear */
    assert_true(tm_trial_result_get(&nominal.r, "understeer_fit_r2") > 0.999);
    /* the bicycle model's sensitivity to the weight distribution is reproduced within 5 % */
    assert_double_equal(ks2 - ks1, kb2 - kb1, 0.05 * fabs(kb2 - kb1));
    /* and the gradient itself within 4 % of one axle's compliance term: K is the small
     * difference of two terms of about 7 deg/g; the model carries what the linear model
     * leaves out (load transfer, the steering geometry's toe, drag and rolling resistance,
     * quasi-steady lag), measured at +0.2 deg/g (docs/vehicles.md §14) */
    assert_true(fabs(ks1 - kb1) < 0.04 * term);
    assert_true(fabs(ks2 - kb2) < 0.04 * term);
    tu_system("rm -rf '%s'", dir);
}

/* Mirror symmetry: a right-hand circle gives the same metrics. */
static void test_mirror(void **state)
{
    (void)state;
    const char *l[] = {"maneuver.ay_fit_max=2", "maneuver.speed_end=12", NULL};
    const char *r[] = {"maneuver.ay_fit_max=2", "maneuver.speed_end=12", "maneuver.direction=right", NULL};
    run_out a = run(l), b = run(r);
    const char *names[] = {"understeer_gradient_degpg", "lat_acc_max_mps2", "radius_initial_m", "speed_max_mps"};
    for (size_t i = 0; i < 4; i++) {
        double x = tm_trial_result_get(&a.r, names[i]), y = tm_trial_result_get(&b.r, names[i]);
        print_message("  %-28s left %.6g right %.6g\n", names[i], x, y);
        assert_true(isfinite(x));
        assert_double_equal(x, y, 1e-3 * fabs(x) + 1e-9);
    }
}

/* The CLI: metrics.json names the manoeuvre's metrics, trajectory.csv has its columns, the
 * two figures are drawn; bad keys exit 2. */
static void test_cli(void **state)
{
    (void)state;
    char dir[256], bin[512], args[2048];
    tu_cli_open(dir, sizeof dir, bin, sizeof bin);
    snprintf(args, sizeof args, "trial %s --out '%s/t' --quiet --set maneuver.speed_end=10", INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 0);
    char *js = tu_slurp_in(dir, "t/metrics.json");
    assert_non_null(js);
    assert_non_null(strstr(js, "\"maneuver\":\t\"iso4138_sw\""));
    assert_non_null(strstr(js, "\"understeer_gradient_degpg\""));
    assert_non_null(strstr(js, "\"lat_acc_max_mps2\""));
    free(js);
    char *csv = tu_slurp_in(dir, "t/trajectory.csv");
    assert_non_null(csv);
    assert_non_null(strstr(csv, "lat_acc_mps2,path_radius_m,curvature_ratio,sw_angle_equiv_deg"));
    free(csv);
    char p[1024];
    snprintf(p, sizeof p, "%s/t/iso4138_sw_angle.png", dir);
    assert_true(tu_exists(p));
    snprintf(p, sizeof p, "%s/t/iso4138_radius.png", dir);
    assert_true(tu_exists(p));
    static const char *const bad[][2] = {
        {"maneuver.speed_end=2", "speed_end"},
        {"maneuver.accel=0", "accel"},
        {"maneuver.ay_fit_max=0", "ay_fit_max"},
        {"maneuver.radius_ratio_max=0.5", "radius_ratio_max"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        snprintf(args, sizeof args, "trial %s --out '%s/bad%zu' --quiet --set %s", INI, dir, i, bad[i][0]);
        int rc = tu_cli_run(bin, dir, args);
        char *err = tu_slurp_in(dir, "err.txt");
        if (rc != 2 || !err || !strstr(err, bad[i][1]))
            fail_msg("--set %s: exit %d, '%s' (expected exit 2 naming %s)", bad[i][0], rc, err ? err : "", bad[i][1]);
        free(err);
        snprintf(p, sizeof p, "%s/bad%zu", dir, i);
        assert_false(tu_exists(p));
    }
    /* a vehicle without a steering wheel cannot do it */
    snprintf(args, sizeof args, "trial examples/tractor_straight_B.ini --out '%s/tr' --quiet --set maneuver.type=iso4138_sw", dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    char *err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    assert_non_null(strstr(err, "iso4138_sw is not a manoeuvre of the tractor"));
    free(err);
    tu_cli_close(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_understeer_gradient_against_the_bicycle_model),
        cmocka_unit_test(test_mirror),
        cmocka_unit_test(test_cli),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
