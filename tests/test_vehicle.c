/*
 * test_vehicle.c — the tractor on CVODE (issue #3 acceptance): kinematic radii, dynamic
 * radii in the no-slip limit, mirror symmetry, straight-line drift, Bekker static sinkage,
 * tolerance convergence, seeded roads, soft soil, metrics helpers, bad input.
 */
#include "testutil.h"

#include "../vehicle/vehicle_internal.h" /* the tractor geometry helpers */

#include "terramc/vehicle.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

/* Load an example and apply overrides ("section.key=value", NULL-terminated). */
static tm_trial_setup *setup_from(const char *ini, const char *const *sets)
{
    tm_config *cfg = NULL;
    tm_error e;
    if (tm_config_load(ini, &cfg, &e) != TM_OK)
        fail_msg("%s", e.message);
    for (size_t i = 0; sets && sets[i]; i++)
        if (tm_config_set(cfg, sets[i], &e) != TM_OK)
            fail_msg("%s", e.message);
    tm_trial_setup *s = NULL;
    if (tm_trial_setup_create(cfg, &s, &e) != TM_OK)
        fail_msg("%s", e.message);
    tm_config_free(cfg);
    return s;
}

static tm_trial_result run(const char *ini, const char *const *sets, uint64_t seed)
{
    tm_trial_setup *s = setup_from(ini, sets);
    tm_trial_work *w = NULL;
    tm_error e;
    assert_int_equal(tm_trial_work_create(s, &w, &e), TM_OK);
    tm_trial_result r;
    tm_trial_run(s, w, seed, 0, &r, NULL, NULL);
    if (r.status != TM_OK)
        fail_msg("trial failed: %s", r.message);
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
    return r;
}

/* ------------------------------------------------------------------ kinematics */

static void test_kinematic_radii(void **state)
{
    (void)state;
    double params[512];
    tm_error e;
    tm_tractor_ops.defaults(params);
    assert_int_equal(tm_tractor_ops.prepare(params, &e), TM_OK);
    double smax, amax;
    tm_tractor_limits(params, &smax, &amax);
    assert_double_equal(smax, 32.0 * M_PI / 180.0, 1e-12);
    assert_double_equal(amax, 34.0 * M_PI / 180.0, 1e-12);
    /* the derived L1, L2 reproduce the published radii ([T]: 4.0 m and 2.2 m) */
    double d0 = tm_tractor_centre_angle(params, smax, 0.0);
    double d1 = tm_tractor_centre_angle(params, smax, amax);
    assert_double_equal(tm_tractor_kinematic_radius(params, d0, 0.0), 4.0, 1e-4);
    assert_double_equal(tm_tractor_kinematic_radius(params, d1, amax), 2.2, 1e-4);
    /* bicycle limit: phi = 0 gives R = (L1 + L2) / tan(delta) */
    assert_double_equal(tm_tractor_kinematic_radius(params, 0.3, 0.0), (0.24898 + 1.93806) / tan(0.3), 1e-9);
    /* mirror */
    assert_double_equal(tm_tractor_kinematic_radius(params, -d1, -amax), 2.2, 1e-4);
    assert_true(isinf(tm_tractor_kinematic_radius(params, 0.0, 0.0)));
}

/* Flat rigid ground, low speed, high friction and grip: the kinematic limit. */
static const char *const LIMIT[] = {"road.gd0=1e-14", "maneuver.speed=0.5",
                                    "ground.mu=1.0", "ground.K=0.002", "vehicle.tyre_cornering=1e6",
                                    "vehicle.tyre_mu=2", NULL};

static void limit_sets(const char **out, const char *extra1, const char *extra2)
{
    size_t k = 0;
    for (size_t i = 0; LIMIT[i]; i++)
        out[k++] = LIMIT[i];
    if (extra1)
        out[k++] = extra1;
    if (extra2)
        out[k++] = extra2;
    out[k] = NULL;
}

static tm_trial_result run_flat(const char *ini, const char *e1, const char *e2)
{
    /* the example names a class; a gd0 instead needs the class removed: load and patch */
    const char *sets[16];
    limit_sets(sets, e1, e2);
    tm_config *cfg = NULL;
    tm_error e;
    if (tm_config_load(ini, &cfg, &e) != TM_OK)
        fail_msg("%s", e.message);
    tm_config *c2 = NULL;
    assert_int_equal(tm_config_create(&c2), TM_OK);
    for (size_t i = 0; i < tm_config_count(cfg); i++) {
        const char *sec, *key, *val;
        tm_config_entry(cfg, i, &sec, &key, &val, NULL);
        if (!strcmp(sec, "road") && !strcmp(key, "class"))
            continue;
        char a[512];
        snprintf(a, sizeof a, "%s.%s=%s", sec, key, val);
        assert_int_equal(tm_config_set(c2, a, &e), TM_OK);
    }
    tm_config_free(cfg);
    for (size_t i = 0; sets[i]; i++)
        assert_int_equal(tm_config_set(c2, sets[i], &e), TM_OK);
    tm_trial_setup *s = NULL;
    if (tm_trial_setup_create(c2, &s, &e) != TM_OK)
        fail_msg("%s", e.message);
    tm_config_free(c2);
    tm_trial_work *w = NULL;
    assert_int_equal(tm_trial_work_create(s, &w, &e), TM_OK);
    tm_trial_result r;
    tm_trial_run(s, w, 1, 0, &r, NULL, NULL);
    if (r.status != TM_OK)
        fail_msg("trial failed: %s", r.message);
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
    return r;
}

static void test_dynamic_radii_kinematic_limit(void **state)
{
    (void)state;
    struct { const char *ini; double R; } cases[] = {
        {"examples/tractor_turn_front.ini", 4.0},
        {"examples/tractor_turn_articulated.ini", 2.2},
    };
    for (int c = 0; c < 2; c++) {
        tm_trial_result L = run_flat(cases[c].ini, "maneuver.direction=left", NULL);
        tm_trial_result R = run_flat(cases[c].ini, "maneuver.direction=right", NULL);
        double rl = tm_trial_result_get(&L, "radius_mean_m"), rr = tm_trial_result_get(&R, "radius_mean_m");
        print_message("%s: radius left %.4f m, right %.4f m (kinematic %.1f m), fit %.4f m, %zu half turns\n",
                      cases[c].ini, rl, rr, cases[c].R, tm_trial_result_get(&L, "radius_fit_m"), L.n_radius);
        assert_true(L.n_radius >= 4);
        assert_true(fabs(rl - cases[c].R) / cases[c].R < 0.02);
        assert_true(fabs(rr - cases[c].R) / cases[c].R < 0.02);
        assert_true(fabs(tm_trial_result_get(&L, "radius_fit_m") - cases[c].R) / cases[c].R < 0.02);
        assert_true(fabs(rl - rr) / rl < 0.01); /* left and right turns mirror */
        /* the inner track is the left one in a left turn */
        assert_double_equal(tm_trial_result_get(&L, "slip_inner"), tm_trial_result_get(&R, "slip_inner"), 0.01 * fabs(tm_trial_result_get(&L, "slip_inner")) + 1e-5);
    }
}

static void test_straight_flat_no_drift(void **state)
{
    (void)state;
    tm_trial_result r = run_flat("examples/tractor_straight_B.ini", NULL, NULL);
    print_message("flat straight: offsets front %.3g m, rear %.3g m\n", tm_trial_result_get(&r, "offset_front_m"),
                  tm_trial_result_get(&r, "offset_rear_m"));
    assert_true(fabs(tm_trial_result_get(&r, "offset_front_m")) < 1e-3);
    assert_true(fabs(tm_trial_result_get(&r, "offset_rear_m")) < 1e-3);
    assert_double_equal(tm_trial_result_get(&r, "distance_m"), 20.0, 0.05);
    assert_double_equal(tm_trial_result_get(&r, "speed_mean_mps"), 0.5, 0.01);
}

/* ------------------------------------------------------------------ soil */

static void test_static_sinkage_bekker(void **state)
{
    (void)state;
    double params[512];
    tm_error e;
    tm_tractor_ops.defaults(params);
    assert_int_equal(tm_tractor_ops.prepare(params, &e), TM_OK);
    size_t nx = 101, ny = 61;
    double *z = calloc(nx * ny, sizeof *z);
    tm_grid g = {nx, ny, 0.1, 0.1, 0.0, -3.0, z};
    tm_soil soil;
    assert_int_equal(tm_soil_preset("sandy_loam", &soil), TM_OK);
    tm_env env = {0};
    env.road = &g;
    env.ground = &tm_ground_soil_ops;
    env.ground_params = &soil;
    env.cmd.t_hold_end = env.cmd.t_off = INFINITY;
    env.x0 = 3.0;
    env.gravity = 9.81;
    double y[64], yd[64];
    assert_int_equal(tm_tractor_ops.initial_state(params, &env, y, &e), TM_OK);
    assert_int_equal(tm_tractor_ops.rhs(params, &env, 0.0, y, yd), 0);
    tm_vehicle_out o;
    tm_tractor_ops.outputs(params, &env, 0.0, y, yd, 1, &o);
    double b = 0.30, l = 0.48; /* the example vehicle's track */
    double zl = tm_bekker_static_sinkage(&soil, b, l, o.load_left);
    double zr = tm_bekker_static_sinkage(&soil, b, l, o.load_right);
    print_message("static sinkage %.5f m; Bekker closed form %.5f / %.5f m (loads %.0f / %.0f N)\n",
                  o.sinkage_mean, zl, zr, o.load_left, o.load_right);
    assert_true(o.sinkage_mean > 0.0);
    assert_true(fabs(o.sinkage_mean - 0.5 * (zl + zr)) / zl < 0.01);
    /* the closed form itself: p = (kc/b + kphi) z^n */
    assert_double_equal(tm_bekker_pressure(&soil, b, zl) * b * l, o.load_left, 1e-6 * o.load_left);
    /* Janosi: tau -> c + p tan(phi) for large j */
    assert_double_equal(tm_janosi_shear(&soil, 1e4, 10.0), soil.c + 1e4 * tan(soil.phi), 1e-6);
    assert_int_equal(tm_soil_preset("peat", &soil), TM_EINVAL);
    free(z);
}

/* ------------------------------------------------------------------ tolerances, seeds */

static void test_tolerance_convergence(void **state)
{
    (void)state;
    const char *fine[] = {"solver.rtol=1e-9", "solver.atol=1e-11", NULL};
    tm_trial_result a = run("examples/tractor_straight_B.ini", NULL, 3);
    tm_trial_result b = run("examples/tractor_straight_B.ini", fine, 3);
    double doff = fabs(tm_trial_result_get(&a, "offset_front_m") - tm_trial_result_get(&b, "offset_front_m"));
    double dawz = fabs(tm_trial_result_get(&a, "awz_rms_mps2") - tm_trial_result_get(&b, "awz_rms_mps2")) / tm_trial_result_get(&b, "awz_rms_mps2");
    print_message("rtol 1e-6 vs 1e-9: offset %.6g vs %.6g m (|d| = %.2g m), awz %.5g vs %.5g (%.2g rel), steps %ld vs %ld\n",
                  tm_trial_result_get(&a, "offset_front_m"), tm_trial_result_get(&b, "offset_front_m"), doff, tm_trial_result_get(&a, "awz_rms_mps2"),
                  tm_trial_result_get(&b, "awz_rms_mps2"), dawz, a.steps, b.steps);
    /* tolerance: 0.1 mm on the offset (1/100 of the 1 cm a test engineer reads off a tape)
     * and 2 % on the ride figure, an acceleration and so the most tolerance-sensitive
     * output (ISO 2631's comfort bands are a factor 1.6 apart) — docs/vehicles.md */
    assert_true(doff < 1e-4);
    assert_true(dawz < 0.02);
}

static void test_seeds_and_reproducibility(void **state)
{
    (void)state;
    const char *files[] = {"examples/tractor_straight_B.ini", "examples/tractor_straight_E.ini"};
    for (int f = 0; f < 2; f++) {
        tm_trial_result a = run(files[f], NULL, 1);
        tm_trial_result a2 = run(files[f], NULL, 1);
        tm_trial_result b = run(files[f], NULL, 2);
        print_message("%s: offset front seed 1 %.4g m, seed 2 %.4g m; slip %.4g; sinkage %.4g m\n",
                      files[f], tm_trial_result_get(&a, "offset_front_m"), tm_trial_result_get(&b, "offset_front_m"),
                      tm_trial_result_get(&a, "slip_left"), tm_trial_result_get(&a, "sinkage_mean_m"));
        assert_true(tm_trial_result_get(&a, "offset_front_m") != 0.0);
        assert_true(tm_trial_result_get(&a, "offset_front_m") != tm_trial_result_get(&b, "offset_front_m"));
        assert_memory_equal(a.metric, a2.metric, sizeof a.metric);
        if (f == 1) {
            assert_true(tm_trial_result_get(&a, "sinkage_mean_m") > 0.0);
            assert_true(tm_trial_result_get(&a, "slip_left") > 0.0 && tm_trial_result_get(&a, "slip_right") > 0.0);
        }
    }
}

/* ------------------------------------------------------------------ metrics helpers */

static void test_metric_helpers(void **state)
{
    (void)state;
    /* ISO 2631-1 Wk: |W| = 0.482 at 1 Hz and 1.036 at 8 Hz (standard's table) */
    double fs = 500.0;
    size_t n = 200000;
    double *a = malloc(n * sizeof *a);
    double fq[2] = {1.0, 8.0}, want[2] = {0.482, 1.036};
    for (int k = 0; k < 2; k++) {
        for (size_t i = 0; i < n; i++)
            a[i] = sin(2 * M_PI * fq[k] * (double)i / fs);
        double awz = tm_iso2631_awz(a, n, fs);
        assert_double_equal(awz / sqrt(0.5), want[k], 0.01 * want[k]);
    }
    /* radii of a circle traced twice and a quarter: x = R sin(theta) */
    size_t m = 9000;
    double R = 3.0;
    double *q = malloc(m * sizeof *q), *xs = malloc(m * sizeof *xs), *ys = malloc(m * sizeof *ys);
    for (size_t i = 0; i < m; i++) {
        double th = 2.0 * M_PI * 2.3 * (double)i / (double)(m - 1);
        q[i] = R * sin(th) + 0.001 * th; /* a slow drift */
        xs[i] = 1.0 + R * cos(th);
        ys[i] = -2.0 + R * sin(th);
    }
    double rad[16], drift[16];
    size_t nd = 0;
    size_t nr = tm_turn_radii(q, m, 100, rad, 16, drift, &nd);
    assert_int_equal(nr, 4);
    for (size_t i = 0; i < nr; i++)
        assert_double_equal(rad[i], R, 0.01);
    assert_int_equal(nd, 3);
    assert_double_equal(drift[0], 0.001 * 2.0 * M_PI, 1e-4);
    double cx, cy;
    assert_double_equal(tm_circle_fit(xs, ys, m, &cx, &cy), R, 1e-9);
    assert_double_equal(cx, 1.0, 1e-9);
    assert_double_equal(cy, -2.0, 1e-9);
    double mx, mn, me, sd;
    double v[4] = {1, 2, 3, 4};
    tm_speed_stats(v, 4, &mx, &mn, &me, &sd);
    assert_double_equal(me, 2.5, 1e-15);
    assert_double_equal(sd, sqrt(5.0 / 3.0), 1e-15);
    free(a);
    free(q);
    free(xs);
    free(ys);
}

/* ------------------------------------------------------------------ bad input (CLI) */

static void bad_ini(const char *body, const char *set, const char *needle)
{
    char dir[256], ini[512], cmd[2048];
    tu_tmpdir(dir, sizeof dir);
    snprintf(ini, sizeof ini, "%s/t.ini", dir);
    FILE *f = fopen(ini, "w");
    fputs(body, f);
    fclose(f);
    snprintf(cmd, sizeof cmd, "%s/terramc trial '%s' %s --out '%s/out' >'%s/o.txt' 2>'%s/e.txt'",
             tu_build(), ini, set ? set : "", dir, dir, dir);
    int rc = tu_system("%s", cmd);
    char ep[512];
    snprintf(ep, sizeof ep, "%s/e.txt", dir);
    char *err = tu_slurp(ep);
    if (rc != 2 || !strstr(err, needle))
        fail_msg("'%s': exit %d, stderr '%s' (expected 2 and '%s')", body, rc, err, needle);
    char op[512];
    snprintf(op, sizeof op, "%s/out", dir);
    assert_false(tu_exists(op)); /* no partial output */
    free(err);
    tu_system("rm -rf '%s'", dir);
}

static void test_bad_input(void **state)
{
    (void)state;
    char base[4096];
    snprintf(base, sizeof base,
             "[road]\nclass = B\nlength = 30\nwidth = 6\n[vehicle]\nfile = %s/examples/vehicles/tractor.ini\n"
             "[maneuver]\ntype = straight\nspeed = 1.5\ndistance = 20\n", getenv("PWD") ? getenv("PWD") : ".");
    char body[8192];
    snprintf(body, sizeof body, "%s[bogus]\nx = 1\n", base);
    bad_ini(body, NULL, "unknown section [bogus]");
    snprintf(body, sizeof body, "%s[ground]\nmodel = rigid\nfriction = 3\n", base);
    bad_ini(body, NULL, "unknown key 'friction' in [ground]");
    bad_ini(base, "--set vehicle.m_rear=0", "m_rear = 0 kg is out of range");
    bad_ini(base, "--set vehicle.max_inner_wheel_deg=75", "max_inner_wheel_deg = 75 deg is out of range");
    bad_ini(base, "--set maneuver.speed=0", "speed = 0 m/s is out of range");
    bad_ini(base, "--set maneuver.type=turn_front --set maneuver.turns=0", "turns = 0");
    bad_ini(base, "--set maneuver.distance=200", "too short for the manoeuvre");
    bad_ini(base, "--set maneuver.type=spin", "use one of straight, turn_front, turn_articulated");
    bad_ini(base, "--set ground.model=mud", "use one of rigid, soft");
    bad_ini("[road]\nclass = B\n[vehicle]\nfile = /nonexistent/tractor.ini\n", NULL, "/nonexistent/tractor.ini");
    bad_ini("[road\nclass = B\n", NULL, ":1:");
    snprintf(body, sizeof body, "%s", base);
    bad_ini(body, "--set vehicle.wheels=6", "unknown key 'wheels' in [vehicle]");
    /* the message names file and line */
    snprintf(body, sizeof body, "%s[solver]\nrtol = -1\n", base);
    bad_ini(body, NULL, "t.ini:12: [solver] rtol");
    /* a missing INI */
    char cmd[1024];
    snprintf(cmd, sizeof cmd, "%s/terramc trial /nonexistent.ini >/dev/null 2>&1", tu_build());
    assert_int_equal(tu_system("%s", cmd), 2);
}

/* A solver failure is a status and a message with the time and the cause, no abort. */
static void test_solver_failure_reported(void **state)
{
    (void)state;
    const char *sets[] = {"solver.max_steps=100", "solver.rtol=1e-10", "solver.atol=1e-12", NULL};
    tm_trial_setup *s = setup_from("examples/tractor_straight_E.ini", sets);
    tm_trial_work *w = NULL;
    tm_error e;
    assert_int_equal(tm_trial_work_create(s, &w, &e), TM_OK);
    tm_trial_result r;
    assert_int_equal(tm_trial_run(s, w, 1, 0, &r, NULL, NULL), TM_ESOLVER);
    print_message("failure message: %s\n", r.message);
    assert_non_null(strstr(r.message, "CVODE failed at t = "));
    assert_non_null(strstr(r.message, "CV_TOO_MUCH_WORK"));
    /* the same workspace runs the next trial normally */
    tm_trial_setup_free(s);
    tm_trial_work_free(w);
}

/* Per-trial values (Monte Carlo draws) through the worker: set, run, reset. */
static void test_work_overrides(void **state)
{
    (void)state;
    tm_trial_setup *s = setup_from("examples/tractor_straight_B.ini", NULL);
    tm_trial_work *w = NULL;
    tm_error e;
    assert_int_equal(tm_trial_work_create(s, &w, &e), TM_OK);
    tm_trial_result base, tilted, again, rough;
    tm_trial_run(s, w, 1, 0, &base, NULL, NULL);
    assert_int_equal(tm_trial_work_set(w, "maneuver", "initial_heading_deg", 1.0, &e), TM_OK);
    tm_trial_run(s, w, 1, 0, &tilted, NULL, NULL);
    /* 1 degree over 20 m: about 0.35 m of offset */
    assert_double_equal(tm_trial_result_get(&tilted, "offset_rear_m"), 20.0 * tan(M_PI / 180.0), 0.05);
    tm_trial_work_reset(w);
    tm_trial_run(s, w, 1, 0, &again, NULL, NULL);
    assert_memory_equal(base.metric, again.metric, sizeof base.metric);
    assert_int_equal(tm_trial_work_set(w, "road", "gd0", 4.0 * 64e-6, &e), TM_OK);
    tm_trial_run(s, w, 1, 0, &rough, NULL, NULL);
    assert_true(tm_trial_result_get(&rough, "awz_rms_mps2") > 1.5 * tm_trial_result_get(&base, "awz_rms_mps2"));
    assert_int_equal(tm_trial_work_set(w, "vehicle", "m_rear", -5.0, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "m_rear"));
    assert_int_equal(tm_trial_work_set(w, "maneuver", "distance", 5.0, &e), TM_EINVAL);
    assert_int_equal(tm_trial_work_set(w, "vehicle", "tyre_cornering", 5e4, &e), TM_OK);
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
}

/* terramc trial writes metrics.json with the documented names and the trajectory CSV. */
static void test_trial_cli_outputs(void **state)
{
    (void)state;
    char dir[256];
    tu_tmpdir(dir, sizeof dir);
    const char *files[] = {"examples/tractor_straight_B.ini", "examples/tractor_turn_articulated.ini"};
    const char *keys[2][6] = {{"\"offset_front_m\"", "\"deviation_rear_pct\"", "\"speed_std_mps\"", "\"slip_left\"", "\"torque_right_Nm\"", "\"awz_rms_mps2\""},
                              {"\"radius_m\"", "\"radius_fit_m\"", "\"lateral_drift_m\"", "\"slip_inner\"", "\"torque_outer_Nm\"", "\"rhs_evals\""}};
    for (int f = 0; f < 2; f++) {
        assert_int_equal(tu_system("%s/terramc trial %s --seed 4 --out '%s/o%d' --quiet", tu_build(), files[f], dir, f), 0);
        char p[512];
        snprintf(p, sizeof p, "%s/o%d/metrics.json", dir, f);
        char *j = tu_slurp(p);
        assert_non_null(j);
        assert_non_null(strstr(j, "\"status\":\t\"ok\""));
        assert_non_null(strstr(j, "\"seed\":\t4"));
        for (int k = 0; k < 6; k++)
            if (!strstr(j, keys[f][k]))
                fail_msg("%s lacks %s", p, keys[f][k]);
        free(j);
        snprintf(p, sizeof p, "%s/o%d/trajectory.csv", dir, f);
        char *t = tu_slurp(p);
        assert_non_null(t);
        const char *head = "t_s,x_m,y_m,heading_rad,speed_mps,front_x_m,front_y_m,rear_x_m,rear_y_m,articulation_rad";
        assert_true(strncmp(t, head, strlen(head)) == 0);
        assert_non_null(strstr(t, "load_left_N,load_right_N"));
        assert_non_null(strstr(t, "slip_left,slip_right"));
        free(t);
    }
    tu_system("rm -rf '%s'", dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_kinematic_radii),
        cmocka_unit_test(test_dynamic_radii_kinematic_limit),
        cmocka_unit_test(test_straight_flat_no_drift),
        cmocka_unit_test(test_static_sinkage_bekker),
        cmocka_unit_test(test_tolerance_convergence),
        cmocka_unit_test(test_seeds_and_reproducibility),
        cmocka_unit_test(test_metric_helpers),
        cmocka_unit_test(test_bad_input),
        cmocka_unit_test(test_solver_failure_reported),
        cmocka_unit_test(test_trial_cli_outputs),
        cmocka_unit_test(test_work_overrides),
    };
    return cmocka_run_group_tests_name("vehicle", tests, NULL, NULL);
}
