/*
 * test_steering.c — steering system ([S], docs/steering.md): linkage closure, mirror symmetry,
 * inner > outer for rear and front racks, Ackermann error, arm-angle optimisation, steering
 * ratio, kingpin geometry against hand-computed values, moment signs, rack force by virtual
 * work, M_sw = F_rack D / 2, bad input.
 */
#include "testutil.h"

#include "terramc/steering.h"

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif
#define DEG (M_PI / 180.0)
#define WHEELBASE 2.7

static tm_linkage_params rear_params(void)
{
    tm_linkage_params p = {
        .mount = TM_RACK_REAR,
        .kingpin_track = 1.5,
        .arm_length = 0.15,
        .arm_angle = 15.0 * DEG,
        .rack_half_length = 0.35,
        .rack_offset = -0.10,
        .rack_travel = 0.12,
        .max_outer_angle = 30.0 * DEG,
    };
    return p;
}

static tm_linkage_params front_params(void)
{
    tm_linkage_params p = rear_params();
    p.mount = TM_RACK_FRONT;
    p.arm_angle = -15.0 * DEG;
    p.rack_offset = 0.10;
    return p;
}

static tm_linkage make(const tm_linkage_params *p)
{
    tm_linkage lk;
    tm_error e;
    if (tm_linkage_create(&lk, p, &e) != TM_OK)
        fail_msg("%s", e.message);
    return lk;
}

static double dist(const double a[2], const double b[2]) { return hypot(a[0] - b[0], a[1] - b[1]); }

/* Tie rods keep their length and arms their radius over the whole steering range. */
static void check_closure(const tm_linkage_params *p)
{
    tm_linkage lk = make(p);
    tm_error e;
    for (int k = 0; k <= 200; k++) {
        double d = p->max_outer_angle * (k / 100.0 - 1.0), di, s;
        assert_int_equal(tm_linkage_inner_from_outer(&lk, d, &di, &s, &e), TM_OK);
        tm_side outer = d >= 0 ? TM_SIDE_RIGHT : TM_SIDE_LEFT;
        for (int i = 0; i < 2; i++) {
            double a[2], b[2];
            tm_linkage_joints(&lk, (tm_side)i, (tm_side)i == outer ? d : di, s, a, b);
            assert_double_equal(dist(a, b), lk.tie_rod_length, 1e-9);
            assert_double_equal(dist(a, lk.kingpin[i]), p->arm_length, 1e-9);
        }
        /* the inner wheel solved back from the rack gives the same rack position */
        double s2;
        assert_int_equal(tm_linkage_rack_from_wheel(&lk, outer == TM_SIDE_RIGHT ? TM_SIDE_LEFT
                                                                              : TM_SIDE_RIGHT,
                                                    di, &s2, &e),
                         TM_OK);
        assert_double_equal(s2, s, 1e-9);
    }
}

static void test_closure_rear(void **state)
{
    (void)state;
    tm_linkage_params p = rear_params();
    check_closure(&p);
}

static void test_closure_front(void **state)
{
    (void)state;
    tm_linkage_params p = front_params();
    check_closure(&p);
}

static void test_mirror_symmetry(void **state)
{
    (void)state;
    tm_linkage_params ps[2] = {rear_params(), front_params()};
    for (int m = 0; m < 2; m++) {
        tm_linkage lk = make(&ps[m]);
        for (int k = 1; k <= 30; k++) {
            double d = k * DEG, dip, dim, sp, sm;
            assert_int_equal(tm_linkage_inner_from_outer(&lk, d, &dip, &sp, NULL), TM_OK);
            assert_int_equal(tm_linkage_inner_from_outer(&lk, -d, &dim, &sm, NULL), TM_OK);
            assert_double_equal(dip, -dim, 1e-12);
            assert_double_equal(sp, -sm, 1e-12);
        }
    }
}

static void test_inner_turns_more(void **state)
{
    (void)state;
    tm_linkage_params ps[2] = {rear_params(), front_params()};
    for (int m = 0; m < 2; m++) {
        tm_linkage lk = make(&ps[m]);
        for (int k = 1; k <= 30; k++) {
            double d = k * DEG, di;
            assert_int_equal(tm_linkage_inner_from_outer(&lk, d, &di, NULL, NULL), TM_OK);
            if (!(di > d))
                fail_msg("mount %d: outer %g deg gives inner %g deg", m, d / DEG, di / DEG);
            assert_int_equal(tm_linkage_inner_from_outer(&lk, -d, &di, NULL, NULL), TM_OK);
            assert_true(di < -d);
        }
    }
}

static void test_ackermann(void **state)
{
    (void)state;
    /* ideal relation */
    for (int k = 1; k <= 40; k++) {
        double d = k * DEG, di = tm_ackermann_inner_ideal(d, 1.5, WHEELBASE);
        assert_double_equal(1.0 / tan(d) - 1.0 / tan(di), 1.5 / WHEELBASE, 1e-12);
        assert_double_equal(tm_ackermann_inner_ideal(-d, 1.5, WHEELBASE), -di, 0.0);
    }
    assert_double_equal(tm_ackermann_inner_ideal(0.0, 1.5, WHEELBASE), 0.0, 0.0);
    assert_true(isnan(tm_ackermann_inner_ideal(0.1, 1.5, 0.0)));
    /* the linkage: zero error at straight-ahead, error = actual - ideal elsewhere */
    tm_linkage_params ps[2] = {rear_params(), front_params()};
    for (int m = 0; m < 2; m++) {
        tm_linkage lk = make(&ps[m]);
        tm_ackermann_error ae;
        assert_int_equal(tm_linkage_ackermann_error(&lk, 0.0, WHEELBASE, &ae, NULL), TM_OK);
        assert_double_equal(ae.inner_actual, 0.0, 1e-12);
        assert_double_equal(ae.error, 0.0, 1e-12);
        assert_double_equal(ae.error_pct, 0.0, 0.0);
        assert_int_equal(tm_linkage_ackermann_error(&lk, 30 * DEG, WHEELBASE, &ae, NULL), TM_OK);
        assert_double_equal(ae.error, ae.inner_actual - ae.inner_ideal, 1e-15);
        assert_double_equal(ae.error_pct, 100.0 * ae.error / ae.inner_ideal, 1e-12);
    }
}

static void test_optimised_arm(void **state)
{
    (void)state;
    tm_linkage_params ps[2] = {rear_params(), front_params()};
    for (int m = 0; m < 2; m++) {
        tm_arm_optimum o;
        tm_error e;
        if (tm_linkage_optimise_arm(&ps[m], WHEELBASE, -40 * DEG, 40 * DEG, &o, &e) != TM_OK)
            fail_msg("%s", e.message);
        tm_linkage_params par = ps[m];
        par.arm_angle = 0.0;
        tm_linkage lk0 = make(&par);
        double rms0, rmsopt, mx;
        assert_int_equal(tm_linkage_rms_error(&lk0, WHEELBASE, 61, &rms0, &mx, NULL), TM_OK);
        par.arm_angle = o.arm_angle;
        tm_linkage lko = make(&par);
        assert_int_equal(tm_linkage_rms_error(&lko, WHEELBASE, 61, &rmsopt, &mx, NULL), TM_OK);
        assert_double_equal(rmsopt, o.rms_error, 1e-15);
        assert_double_equal(mx, o.max_abs_error, 1e-15);
        assert_double_equal(lko.tie_rod_length, o.tie_rod_length, 1e-15);
        if (!(o.rms_error < 0.5 * rms0))
            fail_msg("mount %d: optimum %g deg rms %g deg, parallel rms %g deg", m,
                     o.arm_angle / DEG, o.rms_error / DEG, rms0 / DEG);
        /* classic trapezoid: arm tips inward for a rear rack, outward for a front rack */
        assert_true(m == 0 ? o.arm_angle > 0 : o.arm_angle < 0);
        /* a local minimum: neighbours are not better */
        for (int sgn = -1; sgn <= 1; sgn += 2) {
            par.arm_angle = o.arm_angle + sgn * 0.5 * DEG;
            tm_linkage lkn = make(&par);
            double rn;
            assert_int_equal(tm_linkage_rms_error(&lkn, WHEELBASE, 61, &rn, NULL, NULL), TM_OK);
            assert_true(rn >= o.rms_error);
        }
        print_message("  mount %s: optimal arm angle %.4f deg, RMS error %.4f deg (max %.4f), "
                      "parallel arms %.4f deg, %d evaluations\n", m ? "front" : "rear",
                      o.arm_angle / DEG, o.rms_error / DEG, o.max_abs_error / DEG, rms0 / DEG,
                      o.evaluations);
    }
}

static void test_steering_ratio_and_pinion(void **state)
{
    (void)state;
    tm_linkage_params ps[2] = {rear_params(), front_params()};
    for (int m = 0; m < 2; m++) {
        tm_linkage lk = make(&ps[m]);
        for (int k = -30; k <= 30; k += 5) {
            double d = k * DEG, h = 1e-6, sp, sm, ratio;
            assert_int_equal(tm_linkage_steering_ratio(&lk, d, &ratio, NULL), TM_OK);
            tm_side outer = d >= 0 ? TM_SIDE_RIGHT : TM_SIDE_LEFT;
            assert_int_equal(tm_linkage_rack_from_wheel(&lk, outer, d + h, &sp, NULL), TM_OK);
            assert_int_equal(tm_linkage_rack_from_wheel(&lk, outer, d - h, &sm, NULL), TM_OK);
            assert_double_equal(ratio, 2 * h / (sp - sm), 1e-5 * fabs(ratio));
            /* rear rack: a left turn moves the rack right; front rack: left */
            assert_true(m == 0 ? ratio < 0 : ratio > 0);
        }
    }
    double th;
    assert_int_equal(tm_pinion_wheel_angle(0.05, 0.008, &th, NULL), TM_OK);
    assert_double_equal(th, 0.05 / 0.008, 0.0);
    tm_error e;
    assert_int_equal(tm_pinion_wheel_angle(0.05, 0.0, &th, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "pinion radius"));
}

static tm_kingpin make_kp(double nu, double lambda, double dx, double dy)
{
    tm_kingpin_params p = {.static_radius = 0.3, .caster = nu, .inclination = lambda,
                           .dx = dx, .dy = dy};
    tm_kingpin kp;
    tm_error e;
    if (tm_kingpin_create(&kp, &p, &e) != TM_OK)
        fail_msg("%s", e.message);
    return kp;
}

/* nu = 3 deg, lambda = 8 deg, r = 0.3 m, dx = 0, dy = 0.05 m, computed by hand:
 * n = 0.3 tan 3 = 0.015722333784912 m, s_r = 0.05 - 0.3 tan 8 = 0.007837749589283 m,
 * alpha_M = atan(n / s_r) = 63.503259894 deg, l_M = 0.017567643503569 m,
 * beta = atan(sqrt(tan^2 3 + tan^2 8)) = 8.530448361 deg. */
static void test_kingpin_geometry(void **state)
{
    (void)state;
    tm_kingpin kp = make_kp(3 * DEG, 8 * DEG, 0.0, 0.05);
    assert_double_equal(kp.trail, 0.015722333784912362, 1e-15);
    assert_double_equal(kp.scrub, 0.007837749589282565, 1e-15);
    assert_double_equal(kp.alpha_m / DEG, 63.503259894425504, 1e-9);
    assert_double_equal(kp.l_m, 0.01756764350356916, 1e-15);
    assert_double_equal(kp.beta / DEG, 8.53044836125768, 1e-9);
    assert_double_equal(tm_kingpin_alpha_m(0.3, 3 * DEG, 8 * DEG, 0.0, 0.05), kp.alpha_m, 0.0);
    assert_double_equal(tm_kingpin_lever(0.3, 3 * DEG, 8 * DEG, 0.0, 0.05), kp.l_m, 0.0);
    assert_double_equal(tm_kingpin_beta(3 * DEG, 8 * DEG), kp.beta, 0.0);
    /* the axis is a unit vector at angle beta from z, top rearward and inboard */
    double n = sqrt(kp.axis[0] * kp.axis[0] + kp.axis[1] * kp.axis[1] + kp.axis[2] * kp.axis[2]);
    assert_double_equal(n, 1.0, 1e-15);
    assert_double_equal(acos(kp.axis[2]), kp.beta, 1e-12);
    assert_true(kp.axis[0] < 0 && kp.axis[1] < 0);

    /* moments at straight-ahead, left wheel, Fx = 200, Fy = 1000, Fz = 3000 N, Mz = 30 N m:
     * cos(beta) [-Fz (s_r tan nu + n tan lambda), -n Fy, -s_r Fx, Mz] */
    tm_contact_loads L = {.fx = 200, .fy = 1000, .fz = 3000, .mz = 30};
    tm_kingpin_moment M;
    tm_kingpin_moment_of(&kp, TM_SIDE_LEFT, 0.0, &L, &M);
    assert_double_equal(M.from_fz, -7.774200172691917, 1e-12);
    assert_double_equal(M.from_fy, -15.548400345383836, 1e-12);
    assert_double_equal(M.from_fx, -1.5502083862127132, 1e-12);
    assert_double_equal(M.from_mz, 29.668115226578948, 1e-12);
    assert_double_equal(M.total, M.from_fz + M.from_fy + M.from_fx + M.from_mz, 1e-12);
    /* the right wheel under the mirrored loads gives the mirrored moment */
    tm_contact_loads R = {.fx = 200, .fy = -1000, .fz = 3000, .mz = -30};
    tm_kingpin_moment MR;
    tm_kingpin_moment_of(&kp, TM_SIDE_RIGHT, 0.0, &R, &MR);
    assert_double_equal(MR.total, -M.total, 1e-12);
    /* equal vertical loads: the two vertical-load moments cancel at straight-ahead */
    tm_contact_loads Z = {.fz = 3000};
    tm_kingpin_moment_of(&kp, TM_SIDE_LEFT, 0.0, &Z, &M);
    tm_kingpin_moment_of(&kp, TM_SIDE_RIGHT, 0.0, &Z, &MR);
    assert_double_equal(M.total + MR.total, 0.0, 1e-12);
}

/* Caster with a lateral force toward the turn centre returns the wheel to straight-ahead:
 * left wheel steered left (delta > 0) with Fy > 0 gives M_k < 0 (steers it right). */
static void test_restoring_moment(void **state)
{
    (void)state;
    tm_kingpin kp = make_kp(5 * DEG, 0.0, 0.0, 0.0); /* pure caster: trail 0.026 m, no scrub */
    tm_contact_loads L = {.fy = 1500};
    tm_kingpin_moment M;
    for (int k = 0; k <= 30; k += 10) {
        tm_kingpin_moment_of(&kp, TM_SIDE_LEFT, k * DEG, &L, &M);
        assert_true(M.from_fy < 0);
        if (k == 0)
            assert_double_equal(M.total, -kp.trail * 1500 * cos(kp.beta), 1e-12);
    }
    /* right turn on the right wheel: Fy < 0, delta < 0 -> M_k > 0 */
    tm_contact_loads R = {.fy = -1500};
    tm_kingpin_moment_of(&kp, TM_SIDE_RIGHT, -20 * DEG, &R, &M);
    assert_true(M.from_fy > 0);
    /* negative caster reverses the sign */
    tm_kingpin kn = make_kp(-5 * DEG, 0.0, 0.0, 0.0);
    tm_kingpin_moment_of(&kn, TM_SIDE_LEFT, 0.0, &L, &M);
    assert_true(M.from_fy > 0);
    /* kingpin inclination with a spindle offset: steering either way pushes the wheel into
     * the ground (the vehicle is lifted), so the vertical load's moment opposes the steer, and
     * by virtual work M_fz = Fz d(contact_z)/d(delta) */
    tm_kingpin ki = make_kp(0.0, 10 * DEG, 0.0, 0.08);
    tm_contact_loads Z = {.fz = 3000};
    for (int k = -30; k <= 30; k += 10) {
        double d = k * DEG, h = 1e-6;
        tm_kingpin_moment m0, mp, mm;
        tm_kingpin_moment_of(&ki, TM_SIDE_LEFT, d, &Z, &m0);
        tm_kingpin_moment_of(&ki, TM_SIDE_LEFT, d + h, &Z, &mp);
        tm_kingpin_moment_of(&ki, TM_SIDE_LEFT, d - h, &Z, &mm);
        assert_double_equal(m0.from_fz, 3000 * (mp.contact[2] - mm.contact[2]) / (2 * h), 1e-5);
        if (k == 0) {
            assert_double_equal(m0.total, 0.0, 1e-12);
            assert_double_equal(m0.contact[2], 0.0, 0.0);
        } else {
            assert_true(m0.contact[2] < 0);
            assert_true(k > 0 ? m0.total < 0 : m0.total > 0);
        }
        /* mirror: the right wheel at -delta gives the opposite moment and the same lift */
        tm_kingpin_moment r0;
        tm_kingpin_moment_of(&ki, TM_SIDE_RIGHT, -d, &Z, &r0);
        assert_double_equal(r0.total, -m0.total, 1e-12);
        assert_double_equal(r0.contact[2], m0.contact[2], 1e-15);
        assert_double_equal(r0.contact[1], -m0.contact[1], 1e-15);
    }
}

/* The rack force balances the kingpin moments: by virtual work (vertical kingpins)
 * F_rack ds + M_L d(delta_L) + M_R d(delta_R) = 0. */
static void test_rack_force_virtual_work(void **state)
{
    (void)state;
    tm_linkage_params ps[2] = {rear_params(), front_params()};
    for (int m = 0; m < 2; m++) {
        tm_linkage lk = make(&ps[m]);
        for (int k = -28; k <= 28; k += 7) {
            double d = k * DEG, h = 1e-6, ML = 40.0, MR = -25.0;
            tm_rack_force f;
            assert_int_equal(tm_linkage_rack_force(&lk, NULL, d, ML, MR, &f, NULL), TM_OK);
            double dip, dim, sp, sm;
            assert_int_equal(tm_linkage_inner_from_outer(&lk, d + h, &dip, &sp, NULL), TM_OK);
            assert_int_equal(tm_linkage_inner_from_outer(&lk, d - h, &dim, &sm, NULL), TM_OK);
            tm_side outer = d >= 0 ? TM_SIDE_RIGHT : TM_SIDE_LEFT;
            double ddo = 2 * h, ddi = dip - dim, ds = sp - sm;
            double ddl = outer == TM_SIDE_LEFT ? ddo : ddi, ddr = outer == TM_SIDE_LEFT ? ddi : ddo;
            double work = f.rack_force * ds + ML * ddl + MR * ddr;
            assert_double_equal(work / (fabs(ML * ddl) + fabs(MR * ddr)), 0.0, 1e-6);
            for (int i = 0; i < 2; i++)
                assert_double_equal(f.tie_force[i] * f.lever[i], -(i ? MR : ML), 1e-9);
        }
        /* with an inclined kingpin the lever shrinks by cos(beta) */
        tm_kingpin kp = make_kp(3 * DEG, 8 * DEG, 0.0, 0.05);
        tm_rack_force f0, f1;
        assert_int_equal(tm_linkage_rack_force(&lk, NULL, 0.2, 10, 10, &f0, NULL), TM_OK);
        assert_int_equal(tm_linkage_rack_force(&lk, &kp, 0.2, 10, 10, &f1, NULL), TM_OK);
        assert_double_equal(f1.lever[0], f0.lever[0] * cos(kp.beta), 1e-15);
        assert_double_equal(f1.rack_force, f0.rack_force / cos(kp.beta), 1e-9);
    }
}

static void test_steering_wheel_torque(void **state)
{
    (void)state;
    double m;
    const double F[] = {1234.5, -800.0, 0.0, 3e4};
    const double D[] = {0.03, 0.0125, 0.02, 0.018};
    for (int i = 0; i < 4; i++) {
        assert_int_equal(tm_steering_wheel_torque(F[i], D[i], &m, NULL), TM_OK);
        assert_true(m == F[i] * D[i] / 2.0);
    }
    tm_error e;
    assert_int_equal(tm_steering_wheel_torque(100, -0.02, &m, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "pinion diameter"));
}

static void expect_bad(tm_linkage_params p, const char *needle)
{
    tm_linkage lk;
    tm_error e;
    assert_int_equal(tm_linkage_create(&lk, &p, &e), TM_EINVAL);
    assert_int_equal(e.status, TM_EINVAL);
    if (!strstr(e.message, needle))
        fail_msg("message \"%s\" lacks \"%s\"", e.message, needle);
    if (!strstr(e.message, "valid"))
        fail_msg("message \"%s\" gives no valid range", e.message);
}

static void test_bad_input(void **state)
{
    (void)state;
    tm_linkage_params p;
    p = rear_params(); p.kingpin_track = 0;          expect_bad(p, "kingpin_track");
    p = rear_params(); p.kingpin_track = NAN;        expect_bad(p, "kingpin_track");
    p = rear_params(); p.arm_length = 0.8;           expect_bad(p, "arm_length");
    p = rear_params(); p.arm_angle = 85 * DEG;       expect_bad(p, "arm_angle");
    p = rear_params(); p.rack_half_length = 0.72;    expect_bad(p, "rack_half_length");
    p = rear_params(); p.rack_half_length = -0.1;    expect_bad(p, "rack_half_length");
    p = rear_params(); p.rack_offset = 0.15;         expect_bad(p, "rack_offset");
    p = front_params(); p.rack_offset = -0.15;       expect_bad(p, "rack_offset");
    p = rear_params(); p.rack_travel = 0;            expect_bad(p, "rack_travel");
    p = rear_params(); p.rack_travel = 0.03;         expect_bad(p, "rack_travel");
    p = rear_params(); p.max_outer_angle = 70 * DEG; expect_bad(p, "max_outer_angle");
    p = rear_params(); p.max_outer_angle = 0;        expect_bad(p, "max_outer_angle");
    p = rear_params(); p.mount = (tm_rack_mount)7;   expect_bad(p, "mount");
    /* a linkage that toggles through dead centre inside the range */
    p = rear_params(); p.arm_angle = 60 * DEG; p.rack_half_length = 0.5;
    p.max_outer_angle = 60 * DEG; p.rack_travel = 1.0;
    expect_bad(p, "does not close");

    tm_linkage lk = make((tm_linkage_params[]){rear_params()});
    tm_error e;
    double x;
    assert_int_equal(tm_linkage_inner_from_outer(&lk, 40 * DEG, &x, NULL, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "outer wheel angle"));
    tm_ackermann_error ae;
    assert_int_equal(tm_linkage_ackermann_error(&lk, 0.1, 0.0, &ae, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "wheelbase"));
    assert_int_equal(tm_linkage_rms_error(&lk, WHEELBASE, 1, &x, NULL, &e), TM_EINVAL);
    assert_int_equal(tm_linkage_wheel_from_rack(&lk, TM_SIDE_LEFT, 5.0, &x, &e), TM_EINVAL);
    assert_int_equal(tm_linkage_rack_from_wheel(&lk, (tm_side)3, 0.1, &x, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "side"));
    tm_arm_optimum o;
    assert_int_equal(tm_linkage_optimise_arm((tm_linkage_params[]){rear_params()}, WHEELBASE,
                                             0.3, 0.1, &o, &e),
                     TM_EINVAL);
    assert_non_null(strstr(e.message, "interval"));

    tm_kingpin kp;
    tm_kingpin_params kpp = {.static_radius = 0.3, .caster = 3 * DEG, .inclination = 8 * DEG,
                             .dx = 0, .dy = 0.05};
    tm_kingpin_params q;
    q = kpp; q.static_radius = -1;
    assert_int_equal(tm_kingpin_create(&kp, &q, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "static_radius"));
    q = kpp; q.caster = 50 * DEG;
    assert_int_equal(tm_kingpin_create(&kp, &q, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "caster"));
    q = kpp; q.inclination = NAN;
    assert_int_equal(tm_kingpin_create(&kp, &q, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "inclination"));
    q = kpp; q.dy = 1.0;
    assert_int_equal(tm_kingpin_create(&kp, &q, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "dy"));
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_closure_rear),
        cmocka_unit_test(test_closure_front),
        cmocka_unit_test(test_mirror_symmetry),
        cmocka_unit_test(test_inner_turns_more),
        cmocka_unit_test(test_ackermann),
        cmocka_unit_test(test_optimised_arm),
        cmocka_unit_test(test_steering_ratio_and_pinion),
        cmocka_unit_test(test_kingpin_geometry),
        cmocka_unit_test(test_restoring_moment),
        cmocka_unit_test(test_rack_force_virtual_work),
        cmocka_unit_test(test_steering_wheel_torque),
        cmocka_unit_test(test_bad_input),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
