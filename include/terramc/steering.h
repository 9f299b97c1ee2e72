/*
 * terramc/steering.h — front-wheel (Ackermann) steering system: rack-and-tie-rod trapezoid
 * linkage, kingpin geometry, and the moment chain tyre -> kingpin -> tie rod -> rack ->
 * pinion -> steering wheel ([S]; docs/steering.md).
 *
 * What it models
 *   Linkage (top view, rigid links, planar): two kingpins a track K apart, a steering arm of
 *   length r_a on each knuckle, a tie rod of length L_t from each arm's ball joint to an inner
 *   ball joint on the rack, and a rack that slides laterally, either behind the axle
 *   (rear-mounted) or in front of it (front-mounted). Given one wheel angle the rack
 *   displacement follows in closed form; given the rack displacement the other wheel angle is a
 *   circle-circle intersection (arm circle about the kingpin, tie-rod circle about the rack
 *   joint) on the branch continuous with straight-ahead. Compared with the ideal Ackermann
 *   relation cot(d_o) - cot(d_i) = K / W.
 *   Kingpin ([S]; docs/steering.md §3): with static radius r, caster nu, kingpin inclination lambda and
 *   wheel-centre offsets dx, dy the ground-plane lever between the kingpin's ground point and
 *   the contact centre has length l_M and angle alpha_M; beta is the angle between the vertical
 *   and the kingpin axis. The moment about the kingpin of the contact forces and the
 *   self-aligning torque is the projection onto the kingpin unit vector of their moment.
 *   Rack force from the tie-rod lever arm; steering-wheel torque M_sw = F_rack * D_pinion / 2.
 *
 * Frame and signs (see docs/steering.md)
 *   Vehicle frame: x forward, y to the left, z up; origin on the steered axle's centre line.
 *   Wheel steer angle delta: rotation about +z, positive = wheel nose to the left (left turn).
 *   Rack displacement s: positive = rack moves to +y (left). In a left turn (delta > 0) the
 *   left wheel is the inner wheel and the right wheel the outer one. Outer angles passed to
 *   the "outer" functions are signed: > 0 is a left turn, < 0 a right turn.
 *   Moments about a kingpin: positive = about the upward kingpin axis (tends to steer left).
 *
 * Assumptions: rigid links, the arm and tie rod move in the horizontal plane (the kingpin
 * inclination enters the rack force only through the factor cos(beta)), no compliance,
 * friction or toe; the two sides are mirror images.
 *
 * References: [S] M. Drakulić et al., "Development of mathematical model for design of vehicle
 * steering system", IOP Conf. Ser. Mater. Sci. Eng. 1271 (2022) 012009; docs/steering.md.
 */
#ifndef TERRAMC_STEERING_H
#define TERRAMC_STEERING_H

#include "terramc/core.h"

#ifdef __cplusplus
extern "C" {
#endif

/** Which side of the vehicle. */
typedef enum tm_side {
    TM_SIDE_LEFT = 0,  /**< the +y wheel */
    TM_SIDE_RIGHT = 1  /**< the -y wheel */
} tm_side;

/** Where the rack sits relative to the axle line. */
typedef enum tm_rack_mount {
    TM_RACK_REAR = 0,  /**< rack behind the axle, steering arms point rearward (x < 0) */
    TM_RACK_FRONT = 1  /**< rack in front of the axle, steering arms point forward (x > 0) */
} tm_rack_mount;

/** Linkage design parameters (input of tm_linkage_create). */
typedef struct tm_linkage_params {
    tm_rack_mount mount;     /**< rack behind or in front of the axle */
    double kingpin_track;    /**< K: distance between the two kingpin axes [m], > 0 */
    double arm_length;       /**< r_a: kingpin to arm ball joint, top view [m], (0, K/2) */
    double arm_angle;        /**< gamma_0: angle of each arm to the x axis at straight-ahead
                                  [rad], |gamma_0| < 80 deg; positive = ball joint nearer the
                                  centre line than the kingpin (classic trapezoid: > 0 for a
                                  rear rack, < 0 for a front rack) */
    double rack_half_length; /**< h: lateral position |y| of each inner (rack) ball joint at
                                  straight-ahead [m], 0 <= h < |y| of the arm ball joint */
    double rack_offset;      /**< x_r: signed longitudinal position of the rack axis [m];
                                  < 0 for TM_RACK_REAR, > 0 for TM_RACK_FRONT */
    double rack_travel;      /**< s_max: rack travel limit each way from centre [m], > 0 */
    double max_outer_angle;  /**< d_max: steering range, largest outer-wheel angle [rad],
                                  (0, 60 deg]; the linkage must close over [-d_max, d_max] */
} tm_linkage_params;

/**
 * A validated linkage. Plain value type filled by tm_linkage_create; read-only afterwards
 * (every field is derived from params). No free needed.
 */
typedef struct tm_linkage {
    tm_linkage_params p;   /**< the parameters it was built from */
    double tie_rod_length; /**< L_t: derived from the straight-ahead geometry [m] */
    double kingpin[2][2];  /**< kingpin (x, y) [m] per tm_side */
    double arm0[2][2];     /**< arm ball joint (x, y) at straight-ahead [m] per tm_side */
    double branch[2];      /**< +-1: side of the arm relative to kingpin->rack joint line at
                                straight-ahead (selects the circle-intersection branch) */
} tm_linkage;

/**
 * Validate params and build the linkage. TM_EINVAL with a message naming the offending value
 * and its valid range when a parameter is out of range or when the linkage does not close
 * over [-max_outer_angle, max_outer_angle] (tie rod cannot reach, rack travel beyond its
 * limit, or arm and tie rod within 3 deg of dead centre).
 */
tm_status tm_linkage_create(tm_linkage *lk, const tm_linkage_params *params, tm_error *err);

/** Rack displacement s [m] that puts wheel `side` at steer angle delta [rad] (closed form).
 *  TM_EINVAL if the tie rod cannot reach. Does not apply the travel limit. */
tm_status tm_linkage_rack_from_wheel(const tm_linkage *lk, tm_side side, double delta,
                                     double *s, tm_error *err);

/** Steer angle [rad] of wheel `side` for rack displacement s [m] (circle intersection on the
 *  straight-ahead branch). TM_EINVAL if the linkage does not close at s. */
tm_status tm_linkage_wheel_from_rack(const tm_linkage *lk, tm_side side, double s,
                                     double *delta, tm_error *err);

/** Joint positions for wheel `side` at steer angle delta and rack displacement s: arm ball
 *  joint (x, y) [m] and rack ball joint (x, y) [m]. Either output may be NULL. */
void tm_linkage_joints(const tm_linkage *lk, tm_side side, double delta, double s,
                       double arm_joint[2], double rack_joint[2]);

/** Rack displacement [m] for a signed outer-wheel angle delta_o [rad] (> 0 left turn: the
 *  outer wheel is the right one). TM_EINVAL beyond the steering range or rack travel. */
tm_status tm_linkage_rack_from_outer(const tm_linkage *lk, double delta_o, double *s,
                                     tm_error *err);

/** Inner-wheel angle [rad] (same sign as delta_o) and, when s != NULL, the rack
 *  displacement [m] for a signed outer-wheel angle delta_o [rad]. */
tm_status tm_linkage_inner_from_outer(const tm_linkage *lk, double delta_o, double *delta_i,
                                      double *s, tm_error *err);

/** Ideal Ackermann inner angle [rad] from cot(d_o) - cot(d_i) = K / W (docs/steering.md §2), signed
 *  like delta_o; 0 at delta_o = 0. track K [m] and wheelbase W [m] must be > 0 (else NaN). */
double tm_ackermann_inner_ideal(double delta_o, double track, double wheelbase);

/** Ackermann error of a linkage at one outer angle. */
typedef struct tm_ackermann_error {
    double inner_actual; /**< linkage inner angle [rad] */
    double inner_ideal;  /**< ideal Ackermann inner angle [rad] */
    double error;        /**< inner_actual - inner_ideal [rad] */
    double error_pct;    /**< 100 * error / inner_ideal [%] (0 at straight-ahead) */
} tm_ackermann_error;

/** Ackermann error at signed outer angle delta_o [rad] for wheelbase W [m] (> 0); the
 *  Ackermann track is the kingpin track K. */
tm_status tm_linkage_ackermann_error(const tm_linkage *lk, double delta_o, double wheelbase,
                                     tm_ackermann_error *out, tm_error *err);

/** Steering ratio at the outer wheel: d(delta_o)/ds [rad/m], signed (analytic derivative;
 *  negative for a rear rack: a left turn moves the rack to the right). */
tm_status tm_linkage_steering_ratio(const tm_linkage *lk, double delta_o, double *ratio,
                                    tm_error *err);

/** Steering-wheel angle [rad] from rack displacement s [m] through a pinion of pitch radius
 *  r_p [m] (> 0): s = r_p * theta_sw. A positive angle moves the rack to +y. */
tm_status tm_pinion_wheel_angle(double s, double pinion_radius, double *theta_sw,
                                tm_error *err);

/** Result of tm_linkage_optimise_arm. */
typedef struct tm_arm_optimum {
    double arm_angle;      /**< gamma_0 minimising the RMS Ackermann error [rad] */
    double rms_error;      /**< RMS of (inner actual - ideal) over the range at the optimum [rad] */
    double max_abs_error;  /**< max |inner actual - ideal| over the range at the optimum [rad] */
    double tie_rod_length; /**< L_t of the optimal linkage [m] */
    int evaluations;       /**< number of RMS evaluations used */
} tm_arm_optimum;

/** RMS Ackermann error [rad] of a linkage over n (>= 2) outer angles evenly spaced on
 *  [0, max_outer_angle] (by mirror symmetry the right turn gives the same), wheelbase W [m]. */
tm_status tm_linkage_rms_error(const tm_linkage *lk, double wheelbase, int n, double *rms,
                               double *max_abs, tm_error *err);

/**
 * Arm angle in [gamma_lo, gamma_hi] [rad] (gamma_lo < gamma_hi) that minimises the RMS
 * Ackermann error over [0, max_outer_angle] for wheelbase W [m]; every other field of params
 * is kept. A coarse scan (arm angles where the linkage does not close are skipped) brackets the
 * minimum, then a golden-section search refines it to 1e-7 rad. TM_EINVAL if no arm angle in
 * the interval gives a closing linkage.
 */
tm_status tm_linkage_optimise_arm(const tm_linkage_params *params, double wheelbase,
                                  double gamma_lo, double gamma_hi, tm_arm_optimum *out,
                                  tm_error *err);

/* ---- Kingpin (steering axis) geometry, [S] (docs/steering.md §3) ------------------------- */

/** Kingpin geometry parameters of one (left) wheel; the right wheel is its mirror image. */
typedef struct tm_kingpin_params {
    double static_radius; /**< r: wheel centre height above the ground [m], > 0 */
    double caster;        /**< nu: caster angle [rad], axis top tilted rearward when > 0,
                               |nu| < 45 deg */
    double inclination;   /**< lambda: kingpin inclination [rad], axis top tilted inboard
                               when > 0, |lambda| < 45 deg */
    double dx;            /**< kingpin axis ahead of the wheel centre at hub height [m],
                               |dx| <= r */
    double dy;            /**< wheel centre outboard of the kingpin axis at hub height [m],
                               |dy| <= r */
} tm_kingpin_params;

/** Derived kingpin geometry (value type filled by tm_kingpin_create). */
typedef struct tm_kingpin {
    tm_kingpin_params p; /**< the parameters */
    double trail;        /**< n = r tan(nu) + dx: kingpin ground point ahead of contact [m] */
    double scrub;        /**< s_r = dy - r tan(lambda): contact outboard of that point [m] */
    double alpha_m;      /**< alpha_M [rad] */
    double l_m;          /**< l_M [m] */
    double beta;         /**< beta: angle between z and the kingpin axis [rad] */
    double axis[3];      /**< upward kingpin unit vector, left wheel, vehicle frame */
} tm_kingpin;

/** alpha_M = atan((r tan nu + dx) / (dy - r tan lambda)) [rad] ([S]; docs/steering.md §3); atan2 is used
 *  so that a zero or negative scrub radius gives the angle in the correct quadrant. */
double tm_kingpin_alpha_m(double r, double nu, double lambda, double dx, double dy);

/** l_M = sqrt((r tan nu + dx)^2 + (dy - r tan lambda)^2) [m] ([S]; docs/steering.md §3). */
double tm_kingpin_lever(double r, double nu, double lambda, double dx, double dy);

/** beta = atan(sqrt(tan^2 nu + tan^2 lambda)) [rad] ([S]; docs/steering.md §3). */
double tm_kingpin_beta(double nu, double lambda);

/** Validate and derive. TM_EINVAL naming the value and range on bad input. */
tm_status tm_kingpin_create(tm_kingpin *kp, const tm_kingpin_params *params, tm_error *err);

/** Contact loads on one tyre, in the wheel's heading frame (x along the wheel, y to the
 *  vehicle's left, z up), acting on the tyre at the contact centre. */
typedef struct tm_contact_loads {
    double fx; /**< longitudinal force [N], + forward */
    double fy; /**< lateral force [N], + to the vehicle's left */
    double fz; /**< vertical force from the ground [N], + up (the wheel load) */
    double mz; /**< self-aligning torque about the vertical [N m], + counter-clockwise from above */
} tm_contact_loads;

/** Moment about the kingpin axis [N m], positive about the upward axis (tends to steer left),
 *  split by origin. */
typedef struct tm_kingpin_moment {
    double from_fz, from_fx, from_fy, from_mz; /**< contributions [N m] */
    double total;                              /**< their sum [N m] */
    double contact[3]; /**< contact centre relative to the kingpin's ground point [m], vehicle
                            frame; contact[2] < 0 means steering pushes the wheel into the
                            ground, i.e. lifts the vehicle by -contact[2] */
} tm_kingpin_moment;

/**
 * Moment about the kingpin of wheel `side` steered by delta [rad]:
 *   M_k = e . (rho x F) + e . (0, 0, M_z)
 * with e the upward kingpin unit vector, rho the vector from the kingpin's ground point to the
 * contact centre and F the contact force (fx along the wheel heading, fy across it, fz up).
 * When steered the knuckle turns rigidly about e by delta and the contact centre is the lowest
 * point of the wheel disc (so the vertical-load moment includes the kingpin "lifting" effect).
 * At delta = 0, left wheel: M_k = cos(beta) [ -Fz (s_r tan nu + n tan lambda) - n Fy - s_r Fx + Mz ].
 */
void tm_kingpin_moment_of(const tm_kingpin *kp, tm_side side, double delta,
                          const tm_contact_loads *loads, tm_kingpin_moment *out);

/** Forces in the linkage for given kingpin moments. */
typedef struct tm_rack_force {
    double lever[2];     /**< signed effective lever arm of the tie rod about each kingpin,
                              cos(beta) (a x t)_z [m], per tm_side (|lever| is the arm's
                              perpendicular distance to the tie rod times cos(beta)) */
    double tie_force[2]; /**< tie-rod force per side [N], + tension */
    double rack_force;   /**< force the pinion applies to the rack along +y to hold the
                              moments [N] */
} tm_rack_force;

/**
 * Tie-rod and rack forces at signed outer angle delta_o [rad] that balance the kingpin moments
 * m_left, m_right [N m] (as tm_kingpin_moment_of totals). kp may be NULL (vertical kingpin,
 * cos beta = 1). Each tie rod must satisfy M_k + cos(beta) (a x F_t t)_z = 0, a = arm vector,
 * t = unit vector arm joint -> rack joint. TM_EINVAL outside the steering range.
 */
tm_status tm_linkage_rack_force(const tm_linkage *lk, const tm_kingpin *kp, double delta_o,
                                double m_left, double m_right, tm_rack_force *out,
                                tm_error *err);

/** Steering-wheel torque M_sw = F_rack * D_pinion / 2 [N m] ([S]; docs/steering.md §4); D_pinion is the
 *  pinion pitch diameter [m], > 0. */
tm_status tm_steering_wheel_torque(double rack_force, double pinion_diameter, double *m_sw,
                                   tm_error *err);

#ifdef __cplusplus
}
#endif

#endif /* TERRAMC_STEERING_H */
