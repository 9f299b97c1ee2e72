/*
 * test_maneuver.c — the vehicle-independent manoeuvre layer (issue #6): command time
 * profiles (cubic STEP of [C]'s drive input, linear ramps of ramp_steer), manoeuvre names, the
 * metric list of a set-up, a model refusing a manoeuvre it does not do (library message
 * and CLI exit 2), and the new [maneuver] keys' range checks.
 */
#include "testutil.h"

#include "terramc/vehicle.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

static tm_command profile(tm_shape shape, double on, double full, double hold_end, double off)
{
    tm_command c;
    memset(&c, 0, sizeof c);
    c.shape = shape;
    c.t_on = on;
    c.t_full = full;
    c.t_hold_end = hold_end;
    c.t_off = off;
    return c;
}

/* [C] drive input (docs/vehicles.md §9): 0 at 1 s, full at 3 s, u^2 (3 - 2u) between, C1. */
static void test_step_profile(void **state)
{
    (void)state;
    tm_command c = profile(TM_SHAPE_STEP, 1.0, 3.0, INFINITY, INFINITY);
    double r;
    assert_double_equal(tm_command_level(&c, 0.5, &r), 0.0, 0.0);
    assert_double_equal(r, 0.0, 0.0);
    assert_double_equal(tm_command_level(&c, 1.0, &r), 0.0, 1e-15);
    assert_double_equal(tm_command_level(&c, 2.0, &r), 0.5, 1e-15);
    assert_double_equal(r, 1.5 / 2.0, 1e-12); /* 6 u (1 - u) / T at u = 1/2, T = 2 s */
    assert_double_equal(tm_command_level(&c, 1.5, NULL), 0.25 * 0.25 * (3.0 - 0.5), 1e-15);
    assert_double_equal(tm_command_level(&c, 3.0, &r), 1.0, 1e-15);
    assert_double_equal(tm_command_level(&c, 50.0, &r), 1.0, 0.0);
    assert_double_equal(r, 0.0, 0.0);
    /* the rate is the derivative of the level (central difference) */
    for (double t = 1.05; t < 3.0; t += 0.1) {
        double h = 1e-6, rr;
        tm_command_level(&c, t, &rr);
        double fd = (tm_command_level(&c, t + h, NULL) - tm_command_level(&c, t - h, NULL)) / (2 * h);
        assert_double_equal(rr, fd, 1e-6);
    }
    /* no rise time: a jump at t_on */
    tm_command j = profile(TM_SHAPE_STEP, 0.0, 0.0, INFINITY, INFINITY);
    assert_double_equal(tm_command_level(&j, 0.0, &r), 1.0, 0.0);
    assert_double_equal(r, 0.0, 0.0);
}

/* ramp_steer: linear up over [1, 2] s, hold to 3 s, linear down to 0 at 4 s. */
static void test_trapezoid_profile(void **state)
{
    (void)state;
    tm_command c = profile(TM_SHAPE_LINEAR, 1.0, 2.0, 3.0, 4.0);
    double r;
    assert_double_equal(tm_command_level(&c, 0.9, &r), 0.0, 0.0);
    assert_double_equal(tm_command_level(&c, 1.25, &r), 0.25, 1e-15);
    assert_double_equal(r, 1.0, 1e-15);
    assert_double_equal(tm_command_level(&c, 2.5, &r), 1.0, 1e-15);
    assert_double_equal(r, 0.0, 0.0);
    assert_double_equal(tm_command_level(&c, 3.5, &r), 0.5, 1e-15);
    assert_double_equal(r, -1.0, 1e-15);
    assert_double_equal(tm_command_level(&c, 4.5, &r), 0.0, 1e-15);
}

static void test_maneuver_names(void **state)
{
    (void)state;
    static const char *const names[] = {"straight", "turn_front", "turn_articulated", "unilateral",
                                        "pivot", "differential", "ramp_steer"};
    for (size_t i = 0; i < sizeof names / sizeof *names; i++) {
        const tm_maneuver_ops *m = tm_maneuver_find(names[i]);
        assert_non_null(m);
        assert_string_equal(m->name, names[i]);
        /* the turning tests, and only they, drive circles (half-turn radii) */
        int circles = (m->flags & TM_MAN_CIRCLES) != 0;
        assert_int_equal(circles, i >= 1 && i <= 5);
    }
    assert_null(tm_maneuver_find("spin"));
    assert_null(tm_maneuver_find(NULL));
    char list[256];
    tm_maneuver_names_for(&tm_tractor_ops, list, sizeof list);
    assert_string_equal(list, "straight, turn_front or turn_articulated");
    tm_maneuver_names_for(&tm_crawler_ops, list, sizeof list);
    assert_string_equal(list, "straight, unilateral, pivot or differential");
}

/* Every manoeuvre's tables are consistent: each study metric is one of its metrics, every
 * metric has a unit and a description, no name twice, and each key's default lies in its
 * range. */
static void test_maneuver_tables(void **state)
{
    (void)state;
    for (size_t i = 0; tm_maneuver_at(i); i++) {
        const tm_maneuver_ops *m = tm_maneuver_at(i);
        assert_true(m->n_metrics > 0 && m->n_metrics <= TM_METRIC_MAX);
        for (size_t k = 0; k < m->n_metrics; k++) {
            assert_non_null(m->metrics[k]->unit);
            assert_true(strlen(m->metrics[k]->description) > 5);
            for (size_t j = 0; j < k; j++)
                assert_string_not_equal(m->metrics[k]->name, m->metrics[j]->name);
        }
        for (size_t k = 0; m->study[k]; k++) {
            int found = 0;
            for (size_t j = 0; j < m->n_metrics; j++)
                found |= !strcmp(m->study[k], m->metrics[j]->name);
            if (!found)
                fail_msg("%s: study metric %s is not one of its metrics", m->name, m->study[k]);
        }
        double p[TM_MANEUVER_PARAMS_MAX / sizeof(double)];
        assert_true(m->params_size <= sizeof p);
        m->defaults(p);
        for (size_t k = 0; k < m->n_keys; k++) {
            const tm_param_def *d = &m->keys[k];
            double v = *(const double *)((const char *)p + d->offset);
            if (!strcmp(d->key, "start_x") || !strncmp(d->key, "step_", 5))
                continue; /* automatic / the vehicle's default */
            double shown = (d->flags & TM_PARAM_DEG) ? v * 180.0 / M_PI : d->scale != 0.0 ? v / d->scale : v;
            tm_error e;
            if (tm_param_check(d, "maneuver", shown, NULL, &e) != TM_OK)
                fail_msg("%s: default of %s: %s", m->name, d->key, e.message);
        }
    }
}

static tm_status setup_with(const char *const *sets, tm_trial_setup **s, tm_error *e)
{
    tm_config *cfg = NULL;
    if (tm_config_load("examples/tractor_straight_B.ini", &cfg, e) != TM_OK)
        fail_msg("%s", e->message);
    for (size_t i = 0; sets[i]; i++)
        if (tm_config_set(cfg, sets[i], e) != TM_OK)
            fail_msg("%s", e->message);
    tm_status st = tm_trial_setup_create(cfg, s, e);
    tm_config_free(cfg);
    return st;
}

/* The tractor's metric lists are the turning-test and straight-line lists of issue #3:
 * nothing of the skid-steer or front-steer groups. */
static void test_metric_lists(void **state)
{
    (void)state;
    tm_trial_setup *s = NULL;
    tm_error e;
    const char *straight[] = {NULL};
    assert_int_equal(setup_with(straight, &s, &e), TM_OK);
    size_t n = tm_trial_setup_metric_count(s);
    assert_int_equal(n, 16);
    assert_string_equal(tm_trial_setup_metric(s, 0)->name, "offset_front_m");
    assert_string_equal(tm_trial_setup_metric(s, 0)->unit, "m");
    for (size_t i = 0; i < n; i++)
        assert_int_equal(tm_trial_setup_metric(s, i)->needs & ~(unsigned)TM_VF_RIDE, 0);
    assert_null(tm_trial_setup_metric(s, n));
    tm_trial_setup_free(s);
    const char *turn[] = {"maneuver.type=turn_front", "road.length=24", "road.width=24", "road.dy=0.17", NULL};
    assert_int_equal(setup_with(turn, &s, &e), TM_OK);
    n = tm_trial_setup_metric_count(s);
    assert_int_equal(n, 15);
    assert_string_equal(tm_trial_setup_metric(s, 0)->name, "radius_mean_m");
    for (size_t i = 0; i < n; i++)
        assert_int_equal(tm_trial_setup_metric(s, i)->needs & ~(unsigned)TM_VF_RIDE, 0);
    /* the trajectory has the 20 common columns and no extra for the tractor */
    assert_int_equal(tm_trial_setup_ncolumns(s), TM_TRAJ_COLUMNS);
    assert_string_equal(tm_trial_setup_channel(s, 0)->name, "t_s");
    assert_null(tm_trial_setup_channel(s, TM_TRAJ_COLUMNS));
    tm_trial_setup_free(s);
}

/* A manoeuvre the model does not do is refused, naming the manoeuvre and the model's own. */
static void test_tractor_refuses_skid_maneuvers(void **state)
{
    (void)state;
    static const char *const skid[] = {"pivot", "unilateral", "differential", "ramp_steer"};
    for (size_t i = 0; i < 4; i++) {
        char set[64];
        snprintf(set, sizeof set, "maneuver.type=%s", skid[i]);
        const char *sets[] = {set, NULL};
        tm_trial_setup *s = NULL;
        tm_error e;
        assert_int_equal(setup_with(sets, &s, &e), TM_EINVAL);
        assert_null(s);
        assert_non_null(strstr(e.message, skid[i]));
        assert_non_null(strstr(e.message, "turn_articulated"));
    }
}

/* Range checks of the new keys, one message each naming the key. */
static void test_new_keys_ranges(void **state)
{
    (void)state;
    static const char *const bad[][2] = {
        {"maneuver.speed_ratio=1", "speed_ratio"},
        {"maneuver.speed_ratio=-1.5", "speed_ratio"},
        {"maneuver.drive_omega=-1", "drive_omega"},
        {"maneuver.sw_angle_deg=0", "sw_angle_deg"},
        {"maneuver.sw_rate_degps=-5", "sw_rate_degps"},
        {"maneuver.hold_time=-1", "hold_time"},
        {"maneuver.step_start=1", "step_end"},
        {"maneuver.step_end=4", "step_start"},
        {"vehicle.model=bulldozer", "tractor"},
    };
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        const char *sets[3] = {bad[i][0], NULL, NULL};
        tm_trial_setup *s = NULL;
        tm_error e;
        assert_int_equal(setup_with(sets, &s, &e), TM_EINVAL);
        if (!strstr(e.message, bad[i][1]))
            fail_msg("'%s': message '%s' does not name %s", bad[i][0], e.message, bad[i][1]);
    }
    const char *order[] = {"maneuver.step_start=3", "maneuver.step_end=2", NULL};
    tm_trial_setup *s = NULL;
    tm_error e;
    assert_int_equal(setup_with(order, &s, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "step_end"));
}

/* One range per key: a value the set-up accepts is accepted as a per-trial draw, and one it
 * refuses is refused there too, with the same range in the message (soil n and K used to be
 * > 0 at set-up but >= 0.01 and >= 1e-6 when drawn). */
static void test_setup_and_draw_share_ranges(void **state)
{
    (void)state;
    static const struct { const char *sec, *key; double ok, bad; } cases[] = {
        {"ground", "n", 0.005, 0.0},     {"ground", "K", 1e-7, 0.0},   {"ground", "phi_deg", 89.0, 90.0},
        {"maneuver", "speed", 0.01, 61.0}, {"maneuver", "initial_heading_deg", -30.0, 31.0},
        {"maneuver", "drive_omega", 200.0, -1.0},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        for (int bad = 0; bad < 2; bad++) {
            double v = bad ? cases[i].bad : cases[i].ok;
            tm_config *cfg = NULL;
            tm_error e, e2;
            assert_int_equal(tm_config_load("examples/crawler_straight.ini", &cfg, &e), TM_OK);
            char set[128];
            snprintf(set, sizeof set, "%s.%s=%.17g", cases[i].sec, cases[i].key, v);
            assert_int_equal(tm_config_set(cfg, set, &e), TM_OK);
            tm_trial_setup *s = NULL;
            tm_status at_setup = tm_trial_setup_create(cfg, &s, &e);
            tm_config_free(cfg);
            assert_int_equal(tm_config_load("examples/crawler_straight.ini", &cfg, &e2), TM_OK);
            tm_trial_setup *s2 = NULL;
            assert_int_equal(tm_trial_setup_create(cfg, &s2, &e2), TM_OK);
            tm_config_free(cfg);
            tm_trial_work *w = NULL;
            assert_int_equal(tm_trial_work_create(s2, &w, &e2), TM_OK);
            tm_status drawn = tm_trial_work_set(w, cases[i].sec, cases[i].key, v, &e2);
            if ((at_setup == TM_OK) != !bad || (drawn == TM_OK) != !bad)
                fail_msg("%s: set-up %d, draw %d (%s | %s)", set, at_setup, drawn, e.message, e2.message);
            if (bad) {
                /* the same range text: what follows "is out of range" */
                const char *r1 = strstr(e.message, "out of range"), *r2 = strstr(e2.message, "out of range");
                assert_non_null(r1);
                assert_non_null(r2);
                assert_string_equal(r1, r2);
            }
            tm_trial_work_free(w);
            tm_trial_setup_free(s2);
            tm_trial_setup_free(s);
        }
    }
}

/* `terramc help maneuvers` prints every registered manoeuvre with each of its keys (the
 * text comes from the tables the checks use). */
static void test_help_lists_the_tables(void **state)
{
    (void)state;
    char dir[256], bin[512];
    tu_cli_open(dir, sizeof dir, bin, sizeof bin);
    assert_int_equal(tu_cli_run(bin, dir, "help maneuvers"), 0);
    char *out = tu_slurp_in(dir, "out.txt");
    assert_non_null(out);
    for (size_t i = 0; tm_maneuver_at(i); i++) {
        const tm_maneuver_ops *m = tm_maneuver_at(i);
        char line[128];
        snprintf(line, sizeof line, "type = %s ", m->name);
        assert_non_null(strstr(out, line));
        for (size_t k = 0; k < m->n_keys; k++)
            assert_non_null(strstr(out, m->keys[k].key));
    }
    free(out);
    assert_int_equal(tu_cli_run(bin, dir, "help grounds"), 0);
    out = tu_slurp_in(dir, "out.txt");
    assert_non_null(strstr(out, "model = soft, soil"));
    assert_non_null(strstr(out, "phi_deg"));
    free(out);
    tu_cli_close(dir);
}

/* A draw that makes the vehicle leave the road (here a longer tractor: a larger turning
 * circle on a road sized for the nominal one) fails the trial with a message saying so,
 * instead of driving on the road's edge extended flat. The nominal trial stays on. */
static void test_leaving_the_road_fails(void **state)
{
    (void)state;
    tm_config *cfg = NULL;
    tm_error e;
    assert_int_equal(tm_config_load("examples/tractor_turn_front.ini", &cfg, &e), TM_OK);
    assert_int_equal(tm_config_set(cfg, "maneuver.turns=1", &e), TM_OK);
    tm_trial_setup *s = NULL;
    assert_int_equal(tm_trial_setup_create(cfg, &s, &e), TM_OK);
    tm_config_free(cfg);
    tm_trial_work *w = NULL;
    assert_int_equal(tm_trial_work_create(s, &w, &e), TM_OK);
    tm_trial_result r;
    tm_trial_run(s, w, 1, 0, &r, NULL, NULL);
    assert_int_equal(r.status, TM_OK);
    tm_trial_work_reset(w);
    assert_int_equal(tm_trial_work_set(w, "vehicle", "L2", 5.0, &e), TM_OK);
    tm_trial_run(s, w, 1, 0, &r, NULL, NULL);
    assert_int_equal(r.status, TM_EINVAL);
    if (!strstr(r.message, "left the road") || !strstr(r.message, "[road] length or width"))
        fail_msg("message: %s", r.message);
    tm_trial_work_free(w);
    tm_trial_setup_free(s);
}

/* The command line: one message, exit status 2, no output written. */
static void test_cli_refuses_maneuver(void **state)
{
    (void)state;
    char dir[512], bin[600], args[2048];
    tu_cli_open(dir, sizeof dir, bin, sizeof bin);
    snprintf(args, sizeof args, "trial examples/tractor_straight_B.ini --set maneuver.type=pivot --out '%s/o' --quiet",
             dir);
    assert_int_equal(tu_cli_run(bin, dir, args), 2);
    char *msg = tu_slurp_in(dir, "err.txt");
    assert_non_null(msg);
    assert_non_null(strstr(msg, "pivot"));
    size_t lines = 0;
    for (const char *c = msg; *c; c++)
        lines += *c == '\n';
    assert_int_equal(lines, 1);
    free(msg);
    assert_false(tu_exists(strcat(dir, "/o/metrics.json")));
    dir[strlen(dir) - strlen("/o/metrics.json")] = '\0';
    tu_cli_close(dir);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_step_profile),
        cmocka_unit_test(test_trapezoid_profile),
        cmocka_unit_test(test_maneuver_names),
        cmocka_unit_test(test_maneuver_tables),
        cmocka_unit_test(test_metric_lists),
        cmocka_unit_test(test_tractor_refuses_skid_maneuvers),
        cmocka_unit_test(test_new_keys_ranges),
        cmocka_unit_test(test_setup_and_draw_share_ranges),
        cmocka_unit_test(test_help_lists_the_tables),
        cmocka_unit_test(test_leaving_the_road_fails),
        cmocka_unit_test(test_cli_refuses_maneuver),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
