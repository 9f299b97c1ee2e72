/*
 * steering.c — front-wheel (Ackermann) steering system ([S]; docs/steering.md).
 *
 * What it models
 *   1. The rack-and-tie-rod steering trapezoid, rack behind or in front of the axle, as a
 *      planar mechanism (top view). Per side: kingpin P, arm ball joint A on a circle of radius
 *      r_a about P, rack ball joint B = (x_r, +-h + s) on the rack, tie rod |A - B| = L_t.
 *        wheel -> rack (closed form):  s = A_y -+ h -+ sqrt(L_t^2 - (A_x - x_r)^2)
 *        rack -> wheel (circle-circle intersection of |A - P| = r_a and |A - B| = L_t), on the
 *        branch of the straight-ahead assembly (sign of (B - P) x (A - P) kept).
 *      Ideal Ackermann: cot(d_o) - cot(d_i) = K / W (docs/steering.md §2); the error is
 *      inner(linkage) - inner(ideal). The arm angle minimising its RMS over the steering range
 *      is found by a coarse scan then a golden-section search.
 *   2. Kingpin geometry ([S]; docs/steering.md §3): n = r tan nu + dx (trail), s_r = dy - r tan lambda
 *      (scrub radius), alpha_M = atan(n / s_r), l_M = sqrt(n^2 + s_r^2),
 *      beta = atan(sqrt(tan^2 nu + tan^2 lambda)).
 *      Moment about the kingpin: M_k = e . (rho x F) + e . (0, 0, M_z), e the upward kingpin
 *      unit vector (-tan nu, -tan lambda, 1) cos beta for the left wheel, rho = C - G from the
 *      kingpin's ground point G to the contact centre C = (-n, s_r, 0) at straight-ahead; when
 *      steered, the knuckle turns rigidly about e and C is the lowest point of the wheel disc.
 *   3. Transfer: each tie rod balances its kingpin: M_k + cos(beta) (a x t)_z F_t = 0; the rack
 *      needs F_rack = sum F_t t_y; steering wheel M_sw = F_rack D_pinion / 2 ([S]; docs/steering.md §4).
 *
 * Assumptions: rigid, frictionless, planar linkage (the arm plane is taken as horizontal; the
 * kingpin inclination enters the transfer only via cos beta); left/right mirror images.
 *
 * References: [S] M. Drakulić et al., IOP Conf. Ser. Mater. Sci. Eng. 1271 (2022) 012009.
 * See docs/steering.md for the sketch, sign conventions and test values.
 */
#include "terramc/steering.h"

#include <math.h>
#include <stddef.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define DEG (M_PI / 180.0)
/* arm/tie-rod and tie-rod/rack-normal must stay this far from alignment (dead centre) */
#define DEAD_CENTRE_SIN 0.052335956242943835 /* sin(3 deg) */
#define CLOSURE_SAMPLES 400
#define OPT_SAMPLES 61
#define OPT_SCAN 41

static double side_sign(tm_side side) { return side == TM_SIDE_LEFT ? 1.0 : -1.0; }
static double cross2(const double u[2], const double v[2]) { return u[0] * v[1] - u[1] * v[0]; }

/* ---- linkage kinematics (no messages: used in loops) -------------------------------------- */

enum fail { OK_ = 0, F_REACH, F_RACK_DEAD, F_NOCLOSE, F_ARM_DEAD };

/* Arm ball joint at steer angle delta: A = P + R(delta) (A0 - P). */
static void arm_at(const tm_linkage *lk, tm_side side, double delta, double a[2])
{
    const double *p = lk->kingpin[side], *a0 = lk->arm0[side];
    double vx = a0[0] - p[0], vy = a0[1] - p[1], c = cos(delta), sn = sin(delta);
    a[0] = p[0] + c * vx - sn * vy;
    a[1] = p[1] + sn * vx + c * vy;
}

static void rack_joint_at(const tm_linkage *lk, tm_side side, double s, double b[2])
{
    b[0] = lk->p.rack_offset;
    b[1] = side_sign(side) * lk->p.rack_half_length + s;
}

/* wheel -> rack, closed form: (A_x - x_r)^2 + (A_y - B_y)^2 = L_t^2 with A_y - B_y of the sign
 * it has at straight-ahead (ys: the tie rod runs outward from the rack). */
static enum fail rack_from_wheel(const tm_linkage *lk, tm_side side, double delta, double *s)
{
    double a[2], ys = side_sign(side), lt = lk->tie_rod_length;
    arm_at(lk, side, delta, a);
    double dxr = a[0] - lk->p.rack_offset;
    double q = lt * lt - dxr * dxr;
    if (!(q > 0.0))
        return F_REACH;
    double root = sqrt(q);
    *s = a[1] - ys * lk->p.rack_half_length - ys * root;
    if (root < DEAD_CENTRE_SIN * lt)
        return F_RACK_DEAD;
    return OK_;
}

/* rack -> wheel: intersection of the circles |A - P| = r_a and |A - B| = L_t. */
static enum fail wheel_from_rack(const tm_linkage *lk, tm_side side, double s, double *delta)
{
    const double *p = lk->kingpin[side], *a0 = lk->arm0[side];
    double b[2], ra = lk->p.arm_length, lt = lk->tie_rod_length;
    rack_joint_at(lk, side, s, b);
    double ux = b[0] - p[0], uy = b[1] - p[1];
    double d = hypot(ux, uy);
    if (!(d > 0.0))
        return F_NOCLOSE;
    ux /= d;
    uy /= d;
    double along = (ra * ra - lt * lt + d * d) / (2.0 * d);
    double h2 = ra * ra - along * along;
    if (!(h2 > 0.0))
        return F_NOCLOSE;
    double hh = lk->branch[side] * sqrt(h2);
    double v[2] = {along * ux - hh * uy, along * uy + hh * ux}; /* A - P */
    double v0[2] = {a0[0] - p[0], a0[1] - p[1]};
    *delta = atan2(cross2(v0, v), v0[0] * v[0] + v0[1] * v[1]);
    /* transmission angle between arm and tie rod: sin mu = (a x t) / (r_a L_t) */
    double t[2] = {b[0] - (p[0] + v[0]), b[1] - (p[1] + v[1])};
    if (fabs(cross2(v, t)) < DEAD_CENTRE_SIN * ra * lt)
        return F_ARM_DEAD;
    return OK_;
}

static const char *fail_text(enum fail f)
{
    switch (f) {
    case F_REACH: return "the tie rod cannot reach the rack";
    case F_RACK_DEAD: return "the tie rod is within 3 deg of perpendicular to the rack (dead centre)";
    case F_NOCLOSE: return "the arm and tie-rod circles do not intersect (linkage cannot close)";
    case F_ARM_DEAD: return "the arm and tie rod are within 3 deg of alignment (dead centre)";
    default: return "ok";
    }
}

/* outer angle -> (s, inner) with all checks; no messages. */
static enum fail solve_outer(const tm_linkage *lk, double delta_o, double *s, double *delta_i)
{
    tm_side outer = delta_o >= 0.0 ? TM_SIDE_RIGHT : TM_SIDE_LEFT;
    tm_side inner = outer == TM_SIDE_RIGHT ? TM_SIDE_LEFT : TM_SIDE_RIGHT;
    enum fail f = rack_from_wheel(lk, outer, delta_o, s);
    if (f != OK_)
        return f;
    /* the outer arm's own transmission angle */
    double a[2], b[2];
    arm_at(lk, outer, delta_o, a);
    rack_joint_at(lk, outer, *s, b);
    double v[2] = {a[0] - lk->kingpin[outer][0], a[1] - lk->kingpin[outer][1]};
    double t[2] = {b[0] - a[0], b[1] - a[1]};
    if (fabs(cross2(v, t)) < DEAD_CENTRE_SIN * lk->p.arm_length * lk->tie_rod_length)
        return F_ARM_DEAD;
    return wheel_from_rack(lk, inner, *s, delta_i);
}

/* ---- creation and validation --------------------------------------------------------------- */

static int finite_(double x) { return isfinite(x); }

tm_status tm_linkage_create(tm_linkage *lk, const tm_linkage_params *pp, tm_error *err)
{
    if (!lk || !pp)
        return tm_error_set(err, TM_EINVAL, "linkage: NULL argument");
    tm_linkage_params p = *pp;
    if (p.mount != TM_RACK_REAR && p.mount != TM_RACK_FRONT)
        return tm_error_set(err, TM_EINVAL, "linkage: mount = %d, valid: TM_RACK_REAR (0) or "
                            "TM_RACK_FRONT (1)", (int)p.mount);
    if (!finite_(p.kingpin_track) || p.kingpin_track <= 0.0)
        return tm_error_set(err, TM_EINVAL, "linkage: kingpin_track = %g m, valid: > 0",
                            p.kingpin_track);
    double half = 0.5 * p.kingpin_track;
    if (!finite_(p.arm_length) || p.arm_length <= 0.0 || p.arm_length >= half)
        return tm_error_set(err, TM_EINVAL, "linkage: arm_length = %g m, valid: (0, %g) "
                            "(half the kingpin track)", p.arm_length, half);
    if (!finite_(p.arm_angle) || fabs(p.arm_angle) >= 80.0 * DEG)
        return tm_error_set(err, TM_EINVAL, "linkage: arm_angle = %g deg, valid: (-80, 80) deg",
                            p.arm_angle / DEG);
    double joint_y = half - p.arm_length * sin(p.arm_angle);
    if (!finite_(p.rack_half_length) || p.rack_half_length < 0.0 ||
        p.rack_half_length >= joint_y)
        return tm_error_set(err, TM_EINVAL, "linkage: rack_half_length = %g m, valid: [0, %g) "
                            "(inboard of the arm ball joint)", p.rack_half_length, joint_y);
    if (!finite_(p.rack_offset) || (p.mount == TM_RACK_REAR && p.rack_offset >= 0.0) ||
        (p.mount == TM_RACK_FRONT && p.rack_offset <= 0.0))
        return tm_error_set(err, TM_EINVAL, "linkage: rack_offset = %g m, valid: %s for a %s "
                            "rack", p.rack_offset, p.mount == TM_RACK_REAR ? "< 0" : "> 0",
                            p.mount == TM_RACK_REAR ? "rear-mounted" : "front-mounted");
    if (!finite_(p.rack_travel) || p.rack_travel <= 0.0)
        return tm_error_set(err, TM_EINVAL, "linkage: rack_travel = %g m, valid: > 0",
                            p.rack_travel);
    if (!finite_(p.max_outer_angle) || p.max_outer_angle <= 0.0 ||
        p.max_outer_angle > 60.0 * DEG + 1e-12)
        return tm_error_set(err, TM_EINVAL, "linkage: max_outer_angle = %g deg, valid: (0, 60] "
                            "deg", p.max_outer_angle / DEG);

    tm_linkage l;
    l.p = p;
    double e = p.mount == TM_RACK_REAR ? -1.0 : 1.0;
    for (int i = 0; i < 2; i++) {
        double ys = side_sign((tm_side)i);
        l.kingpin[i][0] = 0.0;
        l.kingpin[i][1] = ys * half;
        l.arm0[i][0] = e * p.arm_length * cos(p.arm_angle);
        l.arm0[i][1] = ys * joint_y;
    }
    double b0[2];
    rack_joint_at(&l, TM_SIDE_LEFT, 0.0, b0);
    l.tie_rod_length = hypot(l.arm0[0][0] - b0[0], l.arm0[0][1] - b0[1]);
    for (int i = 0; i < 2; i++) {
        double b[2];
        rack_joint_at(&l, (tm_side)i, 0.0, b);
        double u[2] = {b[0] - l.kingpin[i][0], b[1] - l.kingpin[i][1]};
        double v[2] = {l.arm0[i][0] - l.kingpin[i][0], l.arm0[i][1] - l.kingpin[i][1]};
        double c = cross2(u, v);
        if (c == 0.0)
            return tm_error_set(err, TM_EINVAL, "linkage: arm_angle = %g deg puts the arm on "
                                "the kingpin-rack joint line at straight-ahead (dead centre); "
                                "valid: any other angle in (-80, 80) deg", p.arm_angle / DEG);
        l.branch[i] = c > 0.0 ? 1.0 : -1.0;
    }
    /* closure over the steering range */
    for (int k = 0; k <= CLOSURE_SAMPLES; k++) {
        double d = p.max_outer_angle * (2.0 * k / CLOSURE_SAMPLES - 1.0), s = 0.0, di = 0.0;
        enum fail f = solve_outer(&l, d, &s, &di);
        if (f != OK_)
            return tm_error_set(err, TM_EINVAL, "linkage does not close: at outer angle %.3f "
                                "deg %s; valid: a geometry that closes over +-max_outer_angle "
                                "= %.3f deg (change arm_angle = %.3f deg, rack_offset = %g m or "
                                "rack_half_length = %g m, or lower max_outer_angle)",
                                d / DEG, fail_text(f), p.max_outer_angle / DEG,
                                p.arm_angle / DEG, p.rack_offset, p.rack_half_length);
        if (fabs(s) > p.rack_travel * (1.0 + 1e-12))
            return tm_error_set(err, TM_EINVAL, "linkage does not close: outer angle %.3f deg "
                                "needs rack travel %.5f m, beyond rack_travel = %.5f m; valid: "
                                "rack_travel >= the travel needed at max_outer_angle = %.3f deg",
                                d / DEG, fabs(s), p.rack_travel, p.max_outer_angle / DEG);
    }
    *lk = l;
    tm_error_clear(err);
    return TM_OK;
}

/* ---- public kinematics ---------------------------------------------------------------------- */

static tm_status check_side(tm_side side, tm_error *err)
{
    if (side != TM_SIDE_LEFT && side != TM_SIDE_RIGHT)
        return tm_error_set(err, TM_EINVAL, "side = %d, valid: TM_SIDE_LEFT (0) or "
                            "TM_SIDE_RIGHT (1)", (int)side);
    return TM_OK;
}

tm_status tm_linkage_rack_from_wheel(const tm_linkage *lk, tm_side side, double delta,
                                     double *s, tm_error *err)
{
    if (check_side(side, err) != TM_OK)
        return TM_EINVAL;
    if (!isfinite(delta))
        return tm_error_set(err, TM_EINVAL, "wheel angle = %g, valid: finite", delta);
    enum fail f = rack_from_wheel(lk, side, delta, s);
    if (f == F_REACH)
        return tm_error_set(err, TM_EINVAL, "wheel angle %.3f deg: %s", delta / DEG,
                            fail_text(f));
    return TM_OK;
}

tm_status tm_linkage_wheel_from_rack(const tm_linkage *lk, tm_side side, double s,
                                     double *delta, tm_error *err)
{
    if (check_side(side, err) != TM_OK)
        return TM_EINVAL;
    if (!isfinite(s))
        return tm_error_set(err, TM_EINVAL, "rack displacement = %g, valid: finite", s);
    enum fail f = wheel_from_rack(lk, side, s, delta);
    if (f == F_NOCLOSE)
        return tm_error_set(err, TM_EINVAL, "rack displacement %g m: %s", s, fail_text(f));
    return TM_OK;
}

void tm_linkage_joints(const tm_linkage *lk, tm_side side, double delta, double s,
                       double arm_joint[2], double rack_joint[2])
{
    if (arm_joint)
        arm_at(lk, side, delta, arm_joint);
    if (rack_joint)
        rack_joint_at(lk, side, s, rack_joint);
}

static tm_status check_outer(const tm_linkage *lk, double delta_o, tm_error *err)
{
    if (!isfinite(delta_o) || fabs(delta_o) > lk->p.max_outer_angle * (1.0 + 1e-12))
        return tm_error_set(err, TM_EINVAL, "outer wheel angle = %g deg, valid: [-%g, %g] deg "
                            "(the steering range)", delta_o / DEG,
                            lk->p.max_outer_angle / DEG, lk->p.max_outer_angle / DEG);
    return TM_OK;
}

tm_status tm_linkage_inner_from_outer(const tm_linkage *lk, double delta_o, double *delta_i,
                                      double *s, tm_error *err)
{
    if (check_outer(lk, delta_o, err) != TM_OK)
        return TM_EINVAL;
    double sv = 0.0, di = 0.0;
    enum fail f = solve_outer(lk, delta_o, &sv, &di);
    if (f != OK_)
        return tm_error_set(err, TM_EINVAL, "outer angle %.3f deg: %s", delta_o / DEG,
                            fail_text(f));
    if (fabs(sv) > lk->p.rack_travel * (1.0 + 1e-12))
        return tm_error_set(err, TM_EINVAL, "outer angle %.3f deg needs rack travel %g m, "
                            "valid: <= rack_travel = %g m", delta_o / DEG, fabs(sv),
                            lk->p.rack_travel);
    *delta_i = di;
    if (s)
        *s = sv;
    return TM_OK;
}

tm_status tm_linkage_rack_from_outer(const tm_linkage *lk, double delta_o, double *s,
                                     tm_error *err)
{
    double di;
    return tm_linkage_inner_from_outer(lk, delta_o, &di, s, err);
}

/* Ideal Ackermann (docs/steering.md §2): cot(d_o) - cot(d_i) = K / W  =>  tan d_i = t / (1 - (K/W) t),
 * t = tan|d_o|; atan2 keeps d_i in (0, 180 deg) when the denominator passes zero. */
double tm_ackermann_inner_ideal(double delta_o, double track, double wheelbase)
{
    if (!(track > 0.0) || !(wheelbase > 0.0))
        return NAN;
    if (delta_o == 0.0)
        return 0.0;
    double t = tan(fabs(delta_o));
    double di = atan2(t, 1.0 - track / wheelbase * t);
    return delta_o > 0.0 ? di : -di;
}

static tm_status check_wheelbase(double w, tm_error *err)
{
    if (!isfinite(w) || w <= 0.0)
        return tm_error_set(err, TM_EINVAL, "wheelbase = %g m, valid: > 0", w);
    return TM_OK;
}

tm_status tm_linkage_ackermann_error(const tm_linkage *lk, double delta_o, double wheelbase,
                                     tm_ackermann_error *out, tm_error *err)
{
    if (check_wheelbase(wheelbase, err) != TM_OK)
        return TM_EINVAL;
    double di;
    tm_status st = tm_linkage_inner_from_outer(lk, delta_o, &di, NULL, err);
    if (st != TM_OK)
        return st;
    out->inner_actual = di;
    out->inner_ideal = tm_ackermann_inner_ideal(delta_o, lk->p.kingpin_track, wheelbase);
    out->error = di - out->inner_ideal;
    out->error_pct = out->inner_ideal != 0.0 ? 100.0 * out->error / out->inner_ideal : 0.0;
    return TM_OK;
}

/* d(delta)/ds of the driving (outer) side: ds/dd = dA_y/dd + ys (A_x - x_r) dA_x/dd / root,
 * from differentiating s = A_y - ys h - ys sqrt(L_t^2 - (A_x - x_r)^2). */
tm_status tm_linkage_steering_ratio(const tm_linkage *lk, double delta_o, double *ratio,
                                    tm_error *err)
{
    double s;
    tm_status st = tm_linkage_rack_from_outer(lk, delta_o, &s, err);
    if (st != TM_OK)
        return st;
    tm_side side = delta_o >= 0.0 ? TM_SIDE_RIGHT : TM_SIDE_LEFT;
    double a[2], ys = side_sign(side), lt = lk->tie_rod_length;
    arm_at(lk, side, delta_o, a);
    double vx = a[0] - lk->kingpin[side][0], vy = a[1] - lk->kingpin[side][1];
    double dax = -vy, day = vx;
    double dxr = a[0] - lk->p.rack_offset;
    double root = sqrt(lt * lt - dxr * dxr);
    double ds = day + ys * dxr * dax / root;
    *ratio = 1.0 / ds;
    return TM_OK;
}

/* Pinion: rack travel = pinion radius x steering-wheel angle (docs/steering.md §2). */
tm_status tm_pinion_wheel_angle(double s, double pinion_radius, double *theta_sw, tm_error *err)
{
    if (!isfinite(pinion_radius) || pinion_radius <= 0.0)
        return tm_error_set(err, TM_EINVAL, "pinion radius = %g m, valid: > 0", pinion_radius);
    *theta_sw = s / pinion_radius;
    return TM_OK;
}

/* ---- arm-angle optimisation ----------------------------------------------------------------- */

static int rms_quiet(const tm_linkage *lk, double wheelbase, int n, double *rms, double *maxe)
{
    double sum = 0.0, mx = 0.0;
    for (int k = 0; k < n; k++) {
        double d = lk->p.max_outer_angle * k / (n - 1), s, di;
        if (solve_outer(lk, d, &s, &di) != OK_)
            return 0;
        double e = di - tm_ackermann_inner_ideal(d, lk->p.kingpin_track, wheelbase);
        sum += e * e;
        if (fabs(e) > mx)
            mx = fabs(e);
    }
    *rms = sqrt(sum / n);
    if (maxe)
        *maxe = mx;
    return 1;
}

tm_status tm_linkage_rms_error(const tm_linkage *lk, double wheelbase, int n, double *rms,
                               double *max_abs, tm_error *err)
{
    if (check_wheelbase(wheelbase, err) != TM_OK)
        return TM_EINVAL;
    if (n < 2)
        return tm_error_set(err, TM_EINVAL, "sample count n = %d, valid: >= 2", n);
    if (!rms_quiet(lk, wheelbase, n, rms, max_abs))
        return tm_error_set(err, TM_EINVAL, "linkage does not close over its steering range");
    return TM_OK;
}

/* RMS error of the linkage with arm angle g; +inf when it does not close. */
static double rms_at(const tm_linkage_params *p, double wheelbase, double g, int *evals)
{
    tm_linkage_params q = *p;
    q.arm_angle = g;
    tm_linkage lk;
    double r;
    (*evals)++;
    if (tm_linkage_create(&lk, &q, NULL) != TM_OK)
        return INFINITY;
    if (!rms_quiet(&lk, wheelbase, OPT_SAMPLES, &r, NULL))
        return INFINITY;
    return r;
}

tm_status tm_linkage_optimise_arm(const tm_linkage_params *params, double wheelbase,
                                  double gamma_lo, double gamma_hi, tm_arm_optimum *out,
                                  tm_error *err)
{
    if (!params || !out)
        return tm_error_set(err, TM_EINVAL, "optimise arm: NULL argument");
    if (check_wheelbase(wheelbase, err) != TM_OK)
        return TM_EINVAL;
    if (!isfinite(gamma_lo) || !isfinite(gamma_hi) || !(gamma_lo < gamma_hi) ||
        gamma_lo <= -80.0 * DEG || gamma_hi >= 80.0 * DEG)
        return tm_error_set(err, TM_EINVAL, "optimise arm: interval [%g, %g] deg, valid: "
                            "-80 < gamma_lo < gamma_hi < 80 deg", gamma_lo / DEG,
                            gamma_hi / DEG);
    int evals = 0, best = -1;
    double f[OPT_SCAN], g[OPT_SCAN];
    for (int i = 0; i < OPT_SCAN; i++) {
        g[i] = gamma_lo + (gamma_hi - gamma_lo) * i / (OPT_SCAN - 1);
        f[i] = rms_at(params, wheelbase, g[i], &evals);
        if (isfinite(f[i]) && (best < 0 || f[i] < f[best]))
            best = i;
    }
    if (best < 0)
        return tm_error_set(err, TM_EINVAL, "optimise arm: no arm angle in [%g, %g] deg gives "
                            "a linkage that closes over the steering range",
                            gamma_lo / DEG, gamma_hi / DEG);
    /* golden section on the bracket around the best scan point */
    double a = g[best > 0 ? best - 1 : 0], b = g[best < OPT_SCAN - 1 ? best + 1 : best];
    const double invphi = 0.6180339887498949;
    double c = b - invphi * (b - a), d = a + invphi * (b - a);
    double fc = rms_at(params, wheelbase, c, &evals), fd = rms_at(params, wheelbase, d, &evals);
    double xbest = g[best], fbest = f[best];
    while (b - a > 1e-7) {
        if (fc < fd) {
            b = d;
            d = c;
            fd = fc;
            c = b - invphi * (b - a);
            fc = rms_at(params, wheelbase, c, &evals);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + invphi * (b - a);
            fd = rms_at(params, wheelbase, d, &evals);
        }
        if (fc < fbest) {
            fbest = fc;
            xbest = c;
        }
        if (fd < fbest) {
            fbest = fd;
            xbest = d;
        }
    }
    tm_linkage_params q = *params;
    q.arm_angle = xbest;
    tm_linkage lk;
    tm_status st = tm_linkage_create(&lk, &q, err);
    if (st != TM_OK)
        return st;
    double rms = INFINITY, mx = INFINITY;
    if (!rms_quiet(&lk, wheelbase, OPT_SAMPLES, &rms, &mx))
        return tm_error_set(err, TM_EINTERNAL, "optimise arm: the optimal linkage does not "
                            "close over its steering range");
    out->arm_angle = xbest;
    out->rms_error = rms;
    out->max_abs_error = mx;
    out->tie_rod_length = lk.tie_rod_length;
    out->evaluations = evals;
    return TM_OK;
}

/* ---- kingpin geometry, [S] (docs/steering.md §3) ------------------------------------------- */

/* [S] (docs/steering.md §3): alpha_M = atan((r tan nu + dx) / (dy - r tan lambda)). */
double tm_kingpin_alpha_m(double r, double nu, double lambda, double dx, double dy)
{
    return atan2(r * tan(nu) + dx, dy - r * tan(lambda));
}

/* [S] (docs/steering.md §3): l_M = sqrt((r tan nu + dx)^2 + (dy - r tan lambda)^2). */
double tm_kingpin_lever(double r, double nu, double lambda, double dx, double dy)
{
    return hypot(r * tan(nu) + dx, dy - r * tan(lambda));
}

/* [S] (docs/steering.md §3): beta = atan(sqrt(tan^2 nu + tan^2 lambda)). */
double tm_kingpin_beta(double nu, double lambda)
{
    double tn = tan(nu), tl = tan(lambda);
    return atan(sqrt(tn * tn + tl * tl));
}

tm_status tm_kingpin_create(tm_kingpin *kp, const tm_kingpin_params *pp, tm_error *err)
{
    if (!kp || !pp)
        return tm_error_set(err, TM_EINVAL, "kingpin: NULL argument");
    tm_kingpin_params p = *pp;
    if (!isfinite(p.static_radius) || p.static_radius <= 0.0)
        return tm_error_set(err, TM_EINVAL, "kingpin: static_radius = %g m, valid: > 0",
                            p.static_radius);
    if (!isfinite(p.caster) || fabs(p.caster) >= 45.0 * DEG)
        return tm_error_set(err, TM_EINVAL, "kingpin: caster = %g deg, valid: (-45, 45) deg",
                            p.caster / DEG);
    if (!isfinite(p.inclination) || fabs(p.inclination) >= 45.0 * DEG)
        return tm_error_set(err, TM_EINVAL, "kingpin: inclination = %g deg, valid: (-45, 45) "
                            "deg", p.inclination / DEG);
    if (!isfinite(p.dx) || fabs(p.dx) > p.static_radius)
        return tm_error_set(err, TM_EINVAL, "kingpin: dx = %g m, valid: |dx| <= static_radius "
                            "= %g m", p.dx, p.static_radius);
    if (!isfinite(p.dy) || fabs(p.dy) > p.static_radius)
        return tm_error_set(err, TM_EINVAL, "kingpin: dy = %g m, valid: |dy| <= static_radius "
                            "= %g m", p.dy, p.static_radius);
    kp->p = p;
    double r = p.static_radius, tn = tan(p.caster), tl = tan(p.inclination);
    kp->trail = r * tn + p.dx;
    kp->scrub = p.dy - r * tl;
    kp->alpha_m = tm_kingpin_alpha_m(r, p.caster, p.inclination, p.dx, p.dy);
    kp->l_m = tm_kingpin_lever(r, p.caster, p.inclination, p.dx, p.dy);
    kp->beta = tm_kingpin_beta(p.caster, p.inclination);
    double cb = cos(kp->beta); /* = 1 / sqrt(1 + tan^2 nu + tan^2 lambda) */
    kp->axis[0] = -tn * cb;
    kp->axis[1] = -tl * cb;
    kp->axis[2] = cb;
    tm_error_clear(err);
    return TM_OK;
}

static void cross3(const double a[3], const double b[3], double c[3])
{
    c[0] = a[1] * b[2] - a[2] * b[1];
    c[1] = a[2] * b[0] - a[0] * b[2];
    c[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

/* Moment about the axis e of force f applied at rho: e . (rho x f). */
static double axis_moment(const double e[3], const double rho[3], const double f[3])
{
    double m[3];
    cross3(rho, f, m);
    return dot3(e, m);
}

/* Rotate v about the unit axis e by angle a (Rodrigues). */
static void rotate3(const double e[3], double a, const double v[3], double out[3])
{
    double c = cos(a), sn = sin(a), ed = dot3(e, v), exv[3];
    cross3(e, v, exv);
    for (int i = 0; i < 3; i++)
        out[i] = v[i] * c + exv[i] * sn + e[i] * ed * (1.0 - c);
}

static void normalise3(double v[3])
{
    double n = sqrt(dot3(v, v));
    for (int i = 0; i < 3; i++)
        v[i] /= n;
}

/* Left-wheel moment; the right wheel is handled by mirroring (y -> -y). Origin: the kingpin's
 * ground point G. The knuckle (wheel centre W and spin axis w) turns rigidly about e by delta;
 * the contact centre is the lowest point of the wheel disc, C = W + r d, d the unit vector of
 * -z projected on the wheel plane (at delta = 0: C = (-n, s_r, 0)). */
static void moment_left(const tm_kingpin *kp, double delta, const tm_contact_loads *L,
                        tm_kingpin_moment *out)
{
    const double *e = kp->axis, r = kp->p.static_radius;
    const double w0c[3] = {-kp->trail, kp->scrub, r}, w0[3] = {0.0, 1.0, 0.0};
    const double z[3] = {0.0, 0.0, 1.0};
    double wc[3], w[3], d[3], fwd[3], lat[3], rho[3];
    rotate3(e, delta, w0c, wc);
    rotate3(e, delta, w0, w);
    double zw = dot3(z, w);
    for (int i = 0; i < 3; i++)
        d[i] = -(z[i] - zw * w[i]);
    normalise3(d);
    for (int i = 0; i < 3; i++)
        rho[i] = wc[i] + r * d[i];
    if (delta == 0.0) /* exact straight-ahead lever, free of rounding */
        rho[0] = -kp->trail, rho[1] = kp->scrub, rho[2] = 0.0;
    /* heading frame on the ground: forward = w x z, lateral = z x forward */
    cross3(w, z, fwd);
    fwd[2] = 0.0;
    normalise3(fwd);
    cross3(z, fwd, lat);
    double fx[3], fy[3], fz[3] = {0.0, 0.0, L->fz};
    for (int i = 0; i < 3; i++) {
        fx[i] = L->fx * fwd[i];
        fy[i] = L->fy * lat[i];
        out->contact[i] = rho[i];
    }
    out->from_fx = axis_moment(e, rho, fx);
    out->from_fy = axis_moment(e, rho, fy);
    out->from_fz = axis_moment(e, rho, fz);
    out->from_mz = e[2] * L->mz;
    out->total = out->from_fx + out->from_fy + out->from_fz + out->from_mz;
}

void tm_kingpin_moment_of(const tm_kingpin *kp, tm_side side, double delta,
                          const tm_contact_loads *loads, tm_kingpin_moment *out)
{
    if (side == TM_SIDE_LEFT) {
        moment_left(kp, delta, loads, out);
        return;
    }
    /* mirror image: y -> -y flips lateral force, yaw torque, steer angle and the moment */
    tm_contact_loads m = *loads;
    m.fy = -m.fy;
    m.mz = -m.mz;
    moment_left(kp, -delta, &m, out);
    out->from_fx = -out->from_fx;
    out->from_fy = -out->from_fy;
    out->from_fz = -out->from_fz;
    out->from_mz = -out->from_mz;
    out->total = -out->total;
    out->contact[1] = -out->contact[1];
}

/* ---- transfer to the rack and the steering wheel ------------------------------------------- */

tm_status tm_linkage_rack_force(const tm_linkage *lk, const tm_kingpin *kp, double delta_o,
                                double m_left, double m_right, tm_rack_force *out,
                                tm_error *err)
{
    double s, di;
    tm_status st = tm_linkage_inner_from_outer(lk, delta_o, &di, &s, err);
    if (st != TM_OK)
        return st;
    if (!isfinite(m_left) || !isfinite(m_right))
        return tm_error_set(err, TM_EINVAL, "kingpin moments (%g, %g) N m, valid: finite",
                            m_left, m_right);
    tm_side outer = delta_o >= 0.0 ? TM_SIDE_RIGHT : TM_SIDE_LEFT;
    double cb = kp ? cos(kp->beta) : 1.0;
    double mk[2] = {m_left, m_right};
    out->rack_force = 0.0;
    for (int i = 0; i < 2; i++) {
        double d = (tm_side)i == outer ? delta_o : di, a[2], b[2];
        arm_at(lk, (tm_side)i, d, a);
        rack_joint_at(lk, (tm_side)i, s, b);
        double v[2] = {a[0] - lk->kingpin[i][0], a[1] - lk->kingpin[i][1]};
        double t[2] = {b[0] - a[0], b[1] - a[1]};
        double tl = hypot(t[0], t[1]);
        t[0] /= tl;
        t[1] /= tl;
        out->lever[i] = cb * cross2(v, t);
        /* M_k + lever F_t = 0 */
        out->tie_force[i] = -mk[i] / out->lever[i];
        /* rack equilibrium along y: F_pinion - F_t t_y = 0 per tie rod */
        out->rack_force += out->tie_force[i] * t[1];
    }
    return TM_OK;
}

/* [S] (docs/steering.md §4): M_sw = F_rack * D_pinion / 2. */
tm_status tm_steering_wheel_torque(double rack_force, double pinion_diameter, double *m_sw,
                                   tm_error *err)
{
    if (!isfinite(pinion_diameter) || pinion_diameter <= 0.0)
        return tm_error_set(err, TM_EINVAL, "pinion diameter = %g m, valid: > 0",
                            pinion_diameter);
    *m_sw = rack_force * pinion_diameter / 2.0;
    return TM_OK;
}
