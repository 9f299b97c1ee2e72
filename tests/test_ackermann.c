/*
 * test_ackermann.c — the Ackermann front-steer vehicle with MF 5.2 tyres (vehicle/ackermann.c,
 * docs/vehicles.md §12): static equilibrium and per-wheel outputs, left/right mirror symmetry of a ramp
 * steer, the self-centring sign of the aligning torque and steering-wheel torque, straight
 * running on a flat road, steady cornering (lateral acceleration = speed x yaw rate),
 * consistency of the extra columns with the scalar outputs, and bad input through the CLI
 * (malformed / missing .tir, steering-wheel angle beyond the linkage, wrong manoeuvre).
 */
#include "testutil.h"

#include "terramc/vehicle.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define RAMP_INI "examples/ackermann_ramp_steer.ini"
#define STRAIGHT_INI "examples/ackermann_straight.ini"

/* The example's configuration, entries copied with their origin (so that tyre_file still
 * resolves relative to the vehicle file); flat: [road] class replaced by gd0 = 1e-14. */
static tm_config *config_of(const char *ini, int flat, const char *const *sets)
{
    tm_config *cfg = NULL, *c2 = NULL;
    tm_error e;
    if (tm_config_load(ini, &cfg, &e) != TM_OK)
        fail_msg("%s", e.message);
    assert_int_equal(tm_config_create(&c2), TM_OK);
    for (size_t i = 0; i < tm_config_count(cfg); i++) {
        const char *sec, *key, *val, *where;
        tm_config_entry(cfg, i, &sec, &key, &val, &where);
        if (flat && !strcmp(sec, "road") && !strcmp(key, "class"))
            continue;
        assert_int_equal(tm_config_set_value(c2, sec, key, val, where), TM_OK);
    }
    tm_config_free(cfg);
    if (flat)
        assert_int_equal(tm_config_set(c2, "road.gd0=1e-14", &e), TM_OK);
    for (size_t i = 0; sets && sets[i]; i++)
        if (tm_config_set(c2, sets[i], &e) != TM_OK)
            fail_msg("%s", e.message);
    return c2;
}

typedef struct run_out {
    tm_trial_result r;
    double *rec;   /* rows of ncol doubles (50 Hz) */
    size_t nrec, ncol;
    tm_trial_setup *s;
} run_out;

static void run_cfg(tm_config *cfg, run_out *o)
{
    tm_error e;
    memset(o, 0, sizeof *o);
    if (tm_trial_setup_create(cfg, &o->s, &e) != TM_OK)
        fail_msg("%s", e.message);
    tm_config_free(cfg);
    tm_trial_work *w = NULL;
    assert_int_equal(tm_trial_work_create(o->s, &w, &e), TM_OK);
    tm_trial_run(o->s, w, 1, 0, &o->r, &o->rec, &o->nrec);
    if (o->r.status != TM_OK)
        fail_msg("trial failed: %s", o->r.message);
    o->ncol = tm_trial_setup_ncolumns(o->s);
    tm_trial_work_free(w);
}

static void run_free(run_out *o)
{
    free(o->rec);
    tm_trial_setup_free(o->s);
}

static size_t col(const run_out *o, const char *name)
{
    for (size_t i = 0; i < o->ncol; i++)
        if (!strcmp(tm_trial_setup_channel(o->s, i)->name, name))
            return i;
    fail_msg("no column %s", name);
    return 0;
}

static double at(const run_out *o, size_t row, const char *name)
{
    return o->rec[row * o->ncol + col(o, name)];
}

/* Largest |column| over the rows. */
static double col_max_abs(const run_out *o, const char *name)
{
    double m = 0.0;
    for (size_t i = 0; i < o->nrec; i++)
        m = fmax(m, fabs(at(o, i, name)));
    return m;
}

/* ------------------------------------------------------------------ ops directly */

/* The example vehicle's parameters (read and prepared as the trial set-up does). */
static void example_params(double *params)
{
    tm_config *cfg = config_of(RAMP_INI, 0, NULL);
    tm_error e;
    const tm_vehicle_ops *ops = tm_vehicle_find("ackermann");
    assert_non_null(ops);
    ops->defaults(params);
    size_t n = 0;
    const tm_param_def *d = ops->param_table(&n);
    for (size_t i = 0; i < n; i++) {
        const char *v = tm_config_get(cfg, "vehicle", d[i].key, NULL);
        assert_non_null(v); /* the example file sets every parameter */
        *(double *)((char *)params + d[i].offset) = strtod(v, NULL);
        assert_true(d[i].unit && d[i].source && strlen(d[i].source) > 8);
        assert_true(d[i].lo <= *(double *)((char *)params + d[i].offset));
        assert_true(*(double *)((char *)params + d[i].offset) <= d[i].hi);
    }
    if (ops->configure(params, cfg, &e) != TM_OK)
        fail_msg("%s", e.message);
    if (ops->prepare(params, &e) != TM_OK)
        fail_msg("%s", e.message);
    tm_config_free(cfg);
}

static void test_static_equilibrium_and_outputs(void **state)
{
    (void)state;
    const tm_vehicle_ops *ops = &tm_ackermann_ops;
    double params[512];
    tm_error e;
    example_params(params);
    assert_true(ops->params_size <= sizeof params);
    size_t nx = 201, ny = 61;
    double *z = calloc(nx * ny, sizeof *z);
    tm_grid g = {nx, ny, 0.1, 0.1, 0.0, -3.0, z};
    tm_rigid_ground rg = {0.7, 0.005};
    tm_env env = {0};
    env.road = &g;
    env.ground = &tm_ground_rigid_ops;
    env.ground_params = &rg;
    env.gravity = 9.81;
    env.x0 = 6.0;
    tm_drive_request man = {0};
    man.maneuver = "straight";
    man.mode = TM_MODE_STRAIGHT;
    man.speed = 13.889;
    man.direction = 1;
    env.cmd.speed = man.speed;
    env.cmd.t_hold_end = env.cmd.t_off = INFINITY;
    assert_int_equal(ops->command(params, &man, &env.cmd, &e), TM_OK);
    assert_true(isinf(env.cmd.kin_radius));
    size_t ns = ops->state_size(params);
    double y[64], yd[64];
    assert_true(ns <= 64);
    assert_int_equal(ops->initial_state(params, &env, y, &e), TM_OK);
    assert_int_equal(ops->rhs(params, &env, 0.0, y, yd), 0);
    tm_vehicle_out o;
    for (size_t i = 0; i < sizeof o / sizeof(double); i++)
        ((double *)&o)[i] = NAN;
    ops->outputs(params, &env, 0.0, y, yd, 1, &o);
    /* rest on the springs: heave acceleration ~0, total load = weight, axle loads by statics */
    double m = 1800.0 + 4 * 60.0, g0 = 9.81, W = 2.7, a = 1.3;
    double total = o.load_left + o.load_right;
    print_message("static: loads L %.1f R %.1f front %.1f N (weight %.1f N); heave acc %.2e m/s^2\n",
                  o.load_left, o.load_right, o.load_front, m * g0, o.seat_acc);
    assert_double_equal(total, m * g0, 1e-6 * m * g0);
    /* the drive thrust at the ground balances the drag at the CG (C_d A 1.3 m^2, air 1.2
     * kg/m^3): pitch moment h_cg F_drag takes h F / W off the front axle */
    double drag = 0.5 * 1.2 * 1.3 * 13.889 * 13.889;
    assert_double_equal(o.load_front, 1800.0 * g0 * (W - a) / W + 2 * 60.0 * g0 - 0.75 * drag / W, 1e-4 * m * g0);
    assert_double_equal(o.load_left, o.load_right, 1e-6 * m * g0);
    assert_double_equal(o.seat_acc, 0.0, 1e-6);
    assert_double_equal(o.speed, 13.889, 1e-12);
    assert_double_equal(o.x, 6.0, 0.0);
    /* reference point between the axle centres, wheelbase apart */
    assert_double_equal(o.front_x - o.rear_x, W, 1e-12);

    /* steered at the full level from the start: the extra columns carry the scalars */
    env.cmd.shape = TM_SHAPE_LINEAR;
    env.cmd.t_on = -2.0;
    env.cmd.t_full = -1.0;
    env.cmd.steer = 70.0 * M_PI / 180.0;
    y[5] = 0.2; /* a yaw rate, so that every tyre runs at a slip angle */
    assert_int_equal(ops->rhs(params, &env, 0.0, y, yd), 0);
    ops->outputs(params, &env, 0.0, y, yd, 1, &o);
    size_t nc = 0;
    const tm_channel_def *names = ops->columns(params, &nc);
    assert_int_equal(nc, 21);
    assert_string_equal(names[0].name, "sw_angle_rad");
    assert_string_equal(names[0].unit, "rad");
    assert_string_equal(names[20].name, "sw_torque_Nm");
    assert_string_equal(names[20].unit, "N m");
    double fm = 0, mm = 0, am = 0;
    for (int i = 0; i < 4; i++) {
        am = fmax(am, fabs(o.extra[3 + i]));
        fm = fmax(fm, fabs(o.extra[7 + i]));
        mm = fmax(mm, fabs(o.extra[11 + i]));
    }
    assert_double_equal(o.extra[0], 70.0 * M_PI / 180.0, 1e-15);
    assert_true(o.extra[1] > o.extra[2] && o.extra[2] > 0.0); /* left (inner) wheel turns more */
    assert_double_equal(o.steer, 0.5 * (o.extra[1] + o.extra[2]), 1e-15);
    assert_true(fm > 100.0);
    assert_double_equal(o.fy_max, fm, 0.0);
    assert_double_equal(o.mz_max, mm, 0.0);
    assert_double_equal(o.slip_angle_max, am, 0.0);
    assert_double_equal(o.load_left, o.extra[15] + o.extra[17], 1e-9);
    assert_double_equal(o.load_right, o.extra[16] + o.extra[18], 1e-9);
    assert_double_equal(o.load_front, o.extra[15] + o.extra[16], 1e-9);
    assert_double_equal(o.rack_force, o.extra[19], 0.0);
    assert_double_equal(o.sw_torque, o.extra[20], 0.0);
    /* rack behind the axle: feel torque = F_rack D_pinion / 2 (docs/steering.md §4), D = 15 mm */
    assert_double_equal(o.sw_torque, o.rack_force * 0.015 / 2.0, 1e-12 * fabs(o.rack_force));
    free(z);
}

/* ------------------------------------------------------------------ manoeuvres */

static void test_mirror_symmetry(void **state)
{
    (void)state;
    const char *left[] = {"maneuver.direction=left", NULL};
    const char *right[] = {"maneuver.direction=right", NULL};
    run_out L, R;
    run_cfg(config_of(RAMP_INI, 1, left), &L);
    run_cfg(config_of(RAMP_INI, 1, right), &R);
    assert_int_equal(L.nrec, R.nrec);
    double y0L = at(&L, 0, "y_m"), y0R = at(&R, 0, "y_m");
    double ymax = 0.0, dy = 0.0;
    for (size_t i = 0; i < L.nrec; i++) {
        double yl = at(&L, i, "y_m") - y0L, yr = at(&R, i, "y_m") - y0R;
        ymax = fmax(ymax, fabs(yl));
        dy = fmax(dy, fabs(yl + yr));
        assert_double_equal(at(&L, i, "x_m"), at(&R, i, "x_m"), 1e-3);
        /* left wheel in the left turn = right wheel in the right turn, mirrored */
        assert_double_equal(at(&L, i, "delta_fl_rad"), -at(&R, i, "delta_fr_rad"), 1e-12);
    }
    print_message("mirror: |y| up to %.2f m, |y_left + y_right| <= %.2e m\n", ymax, dy);
    assert_true(ymax > 10.0);      /* it really turned */
    assert_true(dy < 1e-3 * ymax); /* and mirrored */
    /* column a of the left turn against column b of the right turn, sign s: the largest
     * |a - s b| within 0.2 % of the column's peak (CVODE's tolerances, rtol 1e-6 and atol
     * 5e-6 on the millimetre-sized ride states, bound how exactly two runs agree) */
    struct { const char *a, *b; double s; } pairs[] = {
        {"heading_rad", "heading_rad", -1}, {"fy_fl_N", "fy_fr_N", -1}, {"fy_rl_N", "fy_rr_N", -1},
        {"mz_fl_Nm", "mz_fr_Nm", -1}, {"mz_fr_Nm", "mz_fl_Nm", -1}, {"fz_fr_N", "fz_fl_N", 1},
        {"fz_rl_N", "fz_rr_N", 1}, {"alpha_fl_rad", "alpha_fr_rad", -1},
        {"rack_force_N", "rack_force_N", -1}, {"sw_torque_Nm", "sw_torque_Nm", -1}};
    for (size_t k = 0; k < sizeof pairs / sizeof *pairs; k++) {
        double peak = col_max_abs(&L, pairs[k].a), diff = 0.0;
        for (size_t i = 0; i < L.nrec; i++)
            diff = fmax(diff, fabs(at(&L, i, pairs[k].a) - pairs[k].s * at(&R, i, pairs[k].b)));
        print_message("  %-13s vs %-13s peak %10.4g, largest mirror difference %.3g\n", pairs[k].a, pairs[k].b, peak, diff);
        assert_true(peak > 0.0);
        assert_true(diff <= 2e-3 * peak);
    }
    const char *const ids[] = {"yaw_rate_max_radps", "lat_acc_max_mps2", "slip_angle_max_rad", "fy_max_N",
                       "mz_max_Nm", "rack_force_max_N", "sw_torque_max_Nm"};
    for (size_t k = 0; k < sizeof ids / sizeof *ids; k++) {
        double a = tm_trial_result_get(&L.r, ids[k]), b = tm_trial_result_get(&R.r, ids[k]);
        print_message("  %-20s left %.6g right %.6g\n", ids[k], a, b);
        assert_true(a > 0.0);
        assert_double_equal(a, b, 2e-3 * a);
    }
    run_free(&L);
    run_free(&R);
}

/* In a left ramp the front tyres' aligning torques and the steering-wheel torque oppose
 * the steering (they return the wheel); the lateral forces point into the turn. */
static void test_aligning_torque_sign(void **state)
{
    (void)state;
    for (int d = 0; d < 2; d++) {
        const char *sets[] = {d == 0 ? "maneuver.direction=left" : "maneuver.direction=right", NULL};
        run_out o;
        run_cfg(config_of(RAMP_INI, 1, sets), &o);
        double sgn = d == 0 ? 1.0 : -1.0;
        size_t n_hold = 0;
        for (size_t i = 0; i < o.nrec; i++) {
            double t = at(&o, i, "t_s");
            /* the hold at 70 deg: t in [2, 4] s (steer_start 1 s + 1 s ramp, hold 2 s) */
            if (t < 2.2 || t > 4.0)
                continue;
            n_hold++;
            assert_true(sgn * at(&o, i, "sw_angle_rad") > 1.2);
            assert_true(sgn * at(&o, i, "mz_fl_Nm") < 0.0);
            assert_true(sgn * at(&o, i, "mz_fr_Nm") < 0.0);
            assert_true(sgn * at(&o, i, "sw_torque_Nm") < -1.0);
            assert_true(sgn * at(&o, i, "rack_force_N") < 0.0);
            for (int k = 0; k < 4; k++) {
                static const char *fy[] = {"fy_fl_N", "fy_fr_N", "fy_rl_N", "fy_rr_N"};
                static const char *al[] = {"alpha_fl_rad", "alpha_fr_rad", "alpha_rl_rad", "alpha_rr_rad"};
                assert_true(sgn * at(&o, i, fy[k]) > 0.0);  /* towards the turn centre */
                assert_true(sgn * at(&o, i, al[k]) < 0.0);  /* ISO: alpha < 0 gives Fy > 0 */
            }
            /* outer wheels carry more load: the right ones in a left turn */
            assert_true(sgn * (at(&o, i, "fz_fr_N") - at(&o, i, "fz_fl_N")) > 1000.0);
            assert_true(sgn * (at(&o, i, "fz_rr_N") - at(&o, i, "fz_rl_N")) > 1000.0);
        }
        assert_true(n_hold > 80);
        run_free(&o);
    }
}

static void test_straight_flat(void **state)
{
    (void)state;
    run_out o;
    run_cfg(config_of(STRAIGHT_INI, 1, NULL), &o);
    double fz = 0.0;
    for (size_t i = 0; i < o.nrec; i++) {
        /* each axle's lateral forces cancel (the mirrored tyres' ply-steer and conicity) */
        assert_double_equal(at(&o, i, "fy_fl_N") + at(&o, i, "fy_fr_N"), 0.0, 5.0);
        assert_double_equal(at(&o, i, "fy_rl_N") + at(&o, i, "fy_rr_N"), 0.0, 5.0);
        fz = fmax(fz, at(&o, i, "fz_fl_N"));
    }
    double fy = fmax(col_max_abs(&o, "fy_fl_N"), col_max_abs(&o, "fy_rl_N"));
    print_message("flat straight: offset %.2e m over %.1f m, |Fy| <= %.1f N (Fz %.0f N), slip %.4f\n",
                  tm_trial_result_get(&o.r, "offset_front_m"), tm_trial_result_get(&o.r, "distance_m"), fy, fz, tm_trial_result_get(&o.r, "slip_left"));
    assert_true(fy < 0.02 * fz);
    assert_true(fabs(tm_trial_result_get(&o.r, "offset_front_m")) < 1e-3);
    assert_true(fabs(tm_trial_result_get(&o.r, "offset_rear_m")) < 1e-3);
    assert_true(col_max_abs(&o, "heading_rad") < 1e-5);
    assert_double_equal(tm_trial_result_get(&o.r, "speed_mean_mps"), 13.889, 0.01);
    /* the driven rear wheels slip a little forward to carry rolling resistance and drag */
    double sl = tm_trial_result_get(&o.r, "slip_left");
    assert_true(sl > 0.0 && sl < 0.02);
    assert_double_equal(sl, tm_trial_result_get(&o.r, "slip_right"), 1e-6);
    run_free(&o);
}

/* Steady cornering: a = u r. A long hold on a flat road; the lateral acceleration of the
 * positions' second differences and the peak metrics against speed x yaw rate. */
static void test_steady_lateral_acceleration(void **state)
{
    (void)state;
    const char *sets[] = {"maneuver.hold_time=4", "road.width=130", "road.length=110", NULL};
    run_out o;
    run_cfg(config_of(RAMP_INI, 1, sets), &o);
    double worst = 0.0;
    size_t n = 0;
    for (size_t i = 1; i + 1 < o.nrec; i++) {
        double t = at(&o, i, "t_s");
        if (t < 4.0 || t > 6.0) /* the steady part of the hold (2 s after the ramp) */
            continue;
        double h = at(&o, i + 1, "t_s") - at(&o, i - 1, "t_s");
        double ax = (at(&o, i + 1, "x_m") - 2 * at(&o, i, "x_m") + at(&o, i - 1, "x_m")) / (0.25 * h * h);
        double ay = (at(&o, i + 1, "y_m") - 2 * at(&o, i, "y_m") + at(&o, i - 1, "y_m")) / (0.25 * h * h);
        double psi = at(&o, i, "heading_rad");
        double alat = -ax * sin(psi) + ay * cos(psi);
        double r = (at(&o, i + 1, "heading_rad") - at(&o, i - 1, "heading_rad")) / h;
        double ur = at(&o, i, "speed_mps") * r;
        worst = fmax(worst, fabs(alat - ur) / ur);
        n++;
    }
    double alat_max = tm_trial_result_get(&o.r, "lat_acc_max_mps2"), r_max = tm_trial_result_get(&o.r, "yaw_rate_max_radps");
    double v = tm_trial_result_get(&o.r, "speed_mean_mps");
    print_message("steady hold: |a - u r| / (u r) <= %.3f %% over %zu samples; peaks a %.3f m/s^2, u r %.3f m/s^2\n",
                  100 * worst, n, alat_max, v * r_max);
    assert_true(n > 80);
    assert_true(worst < 0.02);
    assert_true(fabs(alat_max - v * r_max) / alat_max < 0.03);
    /* a plausible level for 70 deg at 50 km/h, below the tyres' friction */
    assert_true(alat_max > 2.0 && alat_max < 0.85 * 9.81);
    /* understeer: the yaw rate stays below the kinematic u tan(delta) / W */
    double delta = 0.5 * (at(&o, o.nrec / 2, "delta_fl_rad") + at(&o, o.nrec / 2, "delta_fr_rad"));
    assert_true(r_max < v * tan(delta) / 2.7);
    run_free(&o);
}

/* Metrics at 250 Hz vs the 50 Hz rows: each peak metric is the largest of its per-wheel
 * columns, reached between rows (the smooth flat-road signal: within 2 %). */
static void test_columns_match_metrics(void **state)
{
    (void)state;
    run_out o;
    run_cfg(config_of(RAMP_INI, 1, NULL), &o);
    struct { const char *id; const char *cols[4]; } m[] = {
        {"fy_max_N", {"fy_fl_N", "fy_fr_N", "fy_rl_N", "fy_rr_N"}},
        {"mz_max_Nm", {"mz_fl_Nm", "mz_fr_Nm", "mz_rl_Nm", "mz_rr_Nm"}},
        {"slip_angle_max_rad", {"alpha_fl_rad", "alpha_fr_rad", "alpha_rl_rad", "alpha_rr_rad"}},
        {"rack_force_max_N", {"rack_force_N", NULL, NULL, NULL}},
        {"sw_torque_max_Nm", {"sw_torque_Nm", NULL, NULL, NULL}},
    };
    for (size_t k = 0; k < sizeof m / sizeof *m; k++) {
        double rows = 0.0;
        for (int c = 0; c < 4 && m[k].cols[c]; c++)
            rows = fmax(rows, col_max_abs(&o, m[k].cols[c]));
        double met = tm_trial_result_get(&o.r, m[k].id);
        assert_true(met >= rows * (1.0 - 1e-12));
        assert_true(met <= rows * 1.02);
    }
    for (size_t i = 0; i < o.nrec; i++) {
        assert_double_equal(at(&o, i, "load_left_N"), at(&o, i, "fz_fl_N") + at(&o, i, "fz_rl_N"), 1e-6);
        assert_double_equal(at(&o, i, "load_right_N"), at(&o, i, "fz_fr_N") + at(&o, i, "fz_rr_N"), 1e-6);
        assert_double_equal(at(&o, i, "load_front_N"), at(&o, i, "fz_fl_N") + at(&o, i, "fz_fr_N"), 1e-6);
        assert_double_equal(at(&o, i, "steer_rad"), 0.5 * (at(&o, i, "delta_fl_rad") + at(&o, i, "delta_fr_rad")), 1e-15);
    }
    /* the steering wheel returns to 0 after the ramp down (t_off = 5 s) */
    assert_double_equal(at(&o, o.nrec - 1, "sw_angle_rad"), 0.0, 0.0);
    assert_double_equal(col_max_abs(&o, "sw_angle_rad"), 70.0 * M_PI / 180.0, 1e-12);
    run_free(&o);
}

/* ------------------------------------------------------------------ bad input */

static void test_cli_bad_input(void **state)
{
    (void)state;
    char dir[256], bin[512], args[2048];
    tu_cli_open(dir, sizeof dir, bin, sizeof bin);
    /* a .tir with a malformed value on line 7 */
    char tir[512];
    snprintf(tir, sizeof tir, "%s/bad.tir", dir);
    FILE *f = fopen(tir, "w");
    assert_non_null(f);
    fputs("[UNITS]\nLENGTH = 'meter'\nFORCE = 'newton'\nANGLE = 'radians'\n"
          "[DIMENSION]\nUNLOADED_RADIUS = 0.39\nWIDTH = 0.2x05\n", f);
    fclose(f);
    snprintf(args, sizeof args, "trial %s --out %s/o --set vehicle.tyre_file=%s", RAMP_INI, dir, tir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    char *err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    print_message("malformed .tir: %s", err ? err : "");
    assert_non_null(strstr(err, "bad.tir:7"));
    assert_non_null(strstr(err, "tyre_file"));
    free(err);
    snprintf(args, sizeof args, "%s/o/metrics.json", dir);
    assert_false(tu_exists(args)); /* nothing written */
    /* the same through terramc run */
    snprintf(args, sizeof args, "run %s --out %s/r --trials 2 --quiet --set vehicle.tyre_file=%s", RAMP_INI, dir, tir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    /* a missing .tir */
    snprintf(args, sizeof args, "trial %s --out %s/o --set vehicle.tyre_file=%s/none.tir", RAMP_INI, dir, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    assert_non_null(strstr(err, "none.tir"));
    free(err);
    /* a steering-wheel angle beyond the linkage's range is rejected, not clamped */
    snprintf(args, sizeof args, "trial %s --out %s/o --set maneuver.sw_angle_deg=700", RAMP_INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    print_message("sw angle: %s", err ? err : "");
    assert_non_null(strstr(err, "sw_angle_deg = 700"));
    assert_non_null(strstr(err, "valid sw_angle_deg <="));
    free(err);
    /* a manoeuvre the model does not drive */
    snprintf(args, sizeof args, "trial %s --out %s/o --set maneuver.type=pivot", RAMP_INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    assert_non_null(strstr(err, "not a manoeuvre of the ackermann model"));
    free(err);
    /* soft soil is refused at set-up (the MF tyres are road tyres) */
    snprintf(args, sizeof args, "trial %s --out %s/o --set ground.model=soft", RAMP_INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    assert_non_null(strstr(err, "model = rigid"));
    free(err);
    /* the rigid ground's friction is not used: the .tir carries it */
    snprintf(args, sizeof args, "trial %s --out %s/o --set ground.mu=0.9", RAMP_INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    assert_non_null(strstr(err, "[ground] mu is not used by the ackermann model"));
    free(err);
    /* out-of-range parameter and a linkage that does not close */
    snprintf(args, sizeof args, "trial %s --out %s/o --set vehicle.a_cg=3", RAMP_INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    snprintf(args, sizeof args, "trial %s --out %s/o --set vehicle.rack_travel=0.03", RAMP_INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    err = tu_slurp_in(dir, "err.txt");
    assert_non_null(err);
    assert_non_null(strstr(err, "rack_travel"));
    free(err);
    /* the example itself runs (exit 0) and writes its metrics */
    snprintf(args, sizeof args, "trial %s --out %s/ok", RAMP_INI, dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 0);
    char *js = tu_slurp_in(dir, "ok/metrics.json");
    assert_non_null(js);
    assert_non_null(strstr(js, "\"sw_torque_max_Nm\""));
    free(js);
    tu_cli_close(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_static_equilibrium_and_outputs),
        cmocka_unit_test(test_mirror_symmetry),
        cmocka_unit_test(test_aligning_torque_sign),
        cmocka_unit_test(test_straight_flat),
        cmocka_unit_test(test_steady_lateral_acceleration),
        cmocka_unit_test(test_columns_match_metrics),
        cmocka_unit_test(test_cli_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
