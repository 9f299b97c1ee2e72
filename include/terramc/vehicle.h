/*
 * terramc/vehicle.h — vehicle models on SUNDIALS CVODE over graded roads.
 *
 * Plug-in points are ops tables, as SUNDIALS does with N_Vector:
 *  - tm_ground_ops: normal and shear force at one contact element (rigid ground with
 *    penalty contact and a shear-displacement friction law; Bekker–Wong–Janosi soft soil);
 *  - tm_vehicle_ops: state size, initial state, right-hand side, outputs, parameter table
 *    (the articulated half-track tractor of [T]; the loader, crawler and Ackermann models
 *    of issue #6 plug in the same way).
 * A trial (tm_trial_*) couples one road, one ground, one vehicle and one manoeuvre, is
 * integrated by CVODE in a per-worker solver workspace, and yields the metrics of SPEC §4.
 *
 * Units: SI throughout (m, s, kg, N, rad). Frames: the road's x (along the road, OpenCRG u)
 * and y (lateral, OpenCRG v, positive to the left), z up; headings counter-clockwise from +x.
 * Sources are named by the tags of ../shared/SPEC.md ([T], [C], [W], ...). docs/vehicles.md
 * lists every equation and parameter.
 */
#ifndef TERRAMC_VEHICLE_H
#define TERRAMC_VEHICLE_H

#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#include "terramc/core.h"
#include "terramc/terrain.h"

#ifdef __cplusplus
extern "C" {
#endif

/* ================================================================ configuration (INI) */

/**
 * An INI configuration: ordered (section, key, value) entries with the file and line each
 * came from, read with inih. A key `file` in [vehicle] includes a vehicle file (path
 * relative to the including file) whose entries come first, so the main file's [vehicle]
 * keys override it. Later duplicates override earlier ones.
 */
typedef struct tm_config tm_config;

tm_status tm_config_load(const char *path, tm_config **cfg, tm_error *err);
/** An empty configuration (for building one in code). */
tm_status tm_config_create(tm_config **cfg);
void tm_config_free(tm_config *cfg);
/** Apply "section.key=value" (as --set does); the origin is recorded as "--set". */
tm_status tm_config_set(tm_config *cfg, const char *assignment, tm_error *err);
/** Override section.key with value, recording where it came from (e.g. the original
 *  "file:line" when a Monte Carlo distribution is replaced by its mean). */
tm_status tm_config_set_value(tm_config *cfg, const char *section, const char *key,
                              const char *value, const char *where);
/** Value of section.key or NULL; *where (optional) receives "file:line". */
const char *tm_config_get(const tm_config *cfg, const char *section, const char *key,
                          const char **where);
/** Number of entries and entry i (for iteration and the canonical text). */
size_t tm_config_count(const tm_config *cfg);
void tm_config_entry(const tm_config *cfg, size_t i, const char **section, const char **key,
                     const char **value, const char **where);
/** Canonical text of the configuration ("[section]\nkey = value\n" in a fixed order, after
 *  overrides): the fingerprint of a study. Caller frees. */
char *tm_config_canonical(const tm_config *cfg);

/* ================================================================ ground models */

/** Soil parameters of the Bekker–Wong–Janosi model ([C] eqs. 4.2-4.4, [W]). */
typedef struct tm_soil {
    char name[32];   /**< preset name or "custom" */
    double n;        /**< sinkage exponent [-] */
    double kc;       /**< cohesive modulus [N/m^(n+1)] */
    double kphi;     /**< frictional modulus [N/m^(n+2)] */
    double c;        /**< cohesion [Pa] */
    double phi;      /**< internal friction angle [rad] */
    double K;        /**< shear deformation modulus [m] */
    double k0;       /**< unloading stiffness at zero sinkage [Pa/m] ([C] eq. 4.3) */
    double Au;       /**< unloading stiffness growth with z_max [Pa/m^2] ([C] eq. 4.3) */
} tm_soil;

/** Soil presets of SPEC §2 (Wong's tables, SI): "sandy_loam", "clayey_soil". */
tm_status tm_soil_preset(const char *name, tm_soil *soil);

/** Rigid-ground contact parameters (penalty contact, [T] Table 2 / [C] eq. 4.1 style). */
typedef struct tm_rigid_ground {
    double mu;       /**< maximum friction coefficient [-] ([T]: 0.7) */
    double K;        /**< shear deformation modulus of the friction law [m] (assumed 0.005) */
} tm_rigid_ground;

/** One contact element as the ground model sees it. */
typedef struct tm_contact {
    double area;         /**< contact patch area [m^2] */
    double width;        /**< smaller patch dimension b [m] (Bekker kc/b) */
    double k_elem;       /**< vertical stiffness of the element itself [N/m] (tyre, track) */
    double c_elem;       /**< vertical damping of the element [N s/m] */
} tm_contact;

/** Result of a normal-force evaluation. */
typedef struct tm_normal {
    double force;        /**< normal force [N], >= 0 */
    double sinkage;      /**< soil sinkage [m] (0 on rigid ground) */
    double resistance;   /**< compaction (motion) resistance of new sinkage [N] */
} tm_normal;

/**
 * Ground-model interface. delta: penetration of the element's undeformed bottom below the
 * undisturbed surface [m] (> 0 in contact); rate: d(delta)/dt [m/s]; zmax: the largest
 * sinkage the soil under the element has already seen (soil memory: the elements ahead on
 * the same track) [m]. shear: the shear force capacity [N] of the element at shear
 * displacement j [m] under normal force N (Janosi–Hanamoto; Coulomb with the same law on
 * rigid ground). Both must be pure functions (no state), so a right-hand side stays one.
 */
typedef struct tm_ground_ops {
    const char *name;
    void (*normal)(const void *ground, const tm_contact *c, double delta, double rate,
                   double zmax, tm_normal *out);
    double (*shear)(const void *ground, const tm_contact *c, double normal, double j);
} tm_ground_ops;

extern const tm_ground_ops tm_ground_rigid_ops; /**< params: tm_rigid_ground */
extern const tm_ground_ops tm_ground_soil_ops;  /**< params: tm_soil */

/** Bekker pressure-sinkage p = (kc/b + kphi) z^n [Pa] ([C] eq. 4.2). */
double tm_bekker_pressure(const tm_soil *soil, double b, double z);
/** Static sinkage of a plate b x l under load W [m] (the closed form of eq. 4.2). */
double tm_bekker_static_sinkage(const tm_soil *soil, double b, double l, double W);
/** Janosi–Hanamoto shear stress tau = (c + p tan phi)(1 - exp(-j/K)) [Pa] ([C] eq. 4.4). */
double tm_janosi_shear(const tm_soil *soil, double p, double j);

/* ================================================================ vehicle models */

struct tm_maneuver;

/** Shape of a command's time profile (tm_command_level). */
typedef enum tm_shape {
    TM_SHAPE_STEP = 0,   /**< smooth cubic STEP (SPEC §3.3: the multibody STEP function) */
    TM_SHAPE_LINEAR = 1  /**< linear ramps (ramp_steer) */
} tm_shape;

/**
 * Commands of the manoeuvre to the vehicle's controllers, filled by the vehicle's command()
 * op from the manoeuvre. Every command is its full value times the level
 * tm_command_level(cmd, t) in [0, 1]: 0 before t_on, rising to 1 at t_full, held until
 * t_hold_end, falling back to 0 at t_off (t_hold_end = t_off = INFINITY: no return).
 */
typedef struct tm_command {
    double speed;        /**< commanded forward speed [m/s] (not scaled by the level for
                              vehicles that start rolling) */
    double steer;        /**< steering input [rad] (tractor: front wheel angle at the axle
                              centre; Ackermann vehicle: steering-wheel angle), positive left */
    double articulation; /**< articulation angle [rad] (positive: front body turned left) */
    double omega_left;   /**< left drive sprocket / wheel speed [rad/s] (skid steering) */
    double omega_right;  /**< right drive sprocket / wheel speed [rad/s] */
    tm_shape shape;      /**< profile shape */
    double t_on, t_full; /**< the profile rises from 0 at t_on to 1 at t_full [s] */
    double t_hold_end, t_off; /**< and falls back from 1 at t_hold_end to 0 at t_off [s] */
    /* kinematic values derived by the vehicle, read by the trial runner */
    double kin_radius;   /**< kinematic turning radius of the reference point at full
                              command [m] (INFINITY: straight) */
    double kin_yaw_rate; /**< kinematic yaw rate at full command [rad/s] (0: straight) */
} tm_command;

/** Level of the command profile at time t, in [0, 1]; *rate (optional) gets d/dt [1/s]. */
double tm_command_level(const tm_command *cmd, double t, double *rate);

/** Everything a right-hand side may look at besides the state. Read-only during a run. */
typedef struct tm_env {
    const tm_grid *road;          /**< the road under the vehicle */
    const tm_ground_ops *ground;  /**< ground model */
    const void *ground_params;    /**< its parameters */
    tm_command cmd;               /**< manoeuvre commands */
    double x0, y0, heading0;      /**< start pose of the reference point [m, m, rad] */
    double gravity;               /**< [m/s^2], 9.81 */
} tm_env;

/** Most vehicle-specific trajectory columns a model may add (tm_vehicle_ops.columns). */
#define TM_EXTRA_MAX 24

/**
 * Outputs of a vehicle at one instant (what trajectories and metrics are made of). The
 * trial runner fills every field with NaN before calling outputs(): a model sets what it
 * has; NaN means "not applicable" and is skipped by the metrics.
 */
typedef struct tm_vehicle_out {
    double x, y;                 /**< reference point [m] (tractor: rear track centre) */
    double heading;              /**< heading of the reference body [rad] */
    double speed;                /**< forward speed of the reference point [m/s] */
    double yaw_rate;             /**< [rad/s] */
    double front_x, front_y;     /**< front reference point [m] (tractor: front axle centre) */
    double rear_x, rear_y;       /**< rear reference point [m] (tractor: rear track centre) */
    double articulation;         /**< [rad] */
    double steer;                /**< front wheel angle at the axle centre [rad] */
    double load_left, load_right;     /**< normal load of the left/right track or side [N] */
    double load_front;                /**< normal load of the front axle [N] */
    double slip_left, slip_right;     /**< longitudinal slip 1 - v/(r omega) [-] (NaN when
                                           the side's drive stands still) */
    double torque_left, torque_right; /**< drive torque per side [N m] */
    double sinkage_mean;         /**< mean sinkage of the track elements [m] */
    double seat_acc;             /**< driver-seat vertical acceleration [m/s^2] */
    double heave;                /**< ride heave of the CG [m] */
    /* skid steering (loader, crawler) */
    double drive_left, drive_right; /**< rim / belt speed r omega of each side [m/s] */
    double tread;                /**< distance between the left and right contact centre
                                      lines [m] */
    double steer_moment;         /**< steering resistance moment: yaw moment of the ground's
                                      lateral (resisting) forces about the reference point,
                                      positive when it opposes the yaw rate [N m] (the
                                      moment of all ground forces is I_z dr/dt, ~0 when
                                      turning steadily; the drive forces' turning moment
                                      balances this one) */
    double pressure_left, pressure_right; /**< hydrostatic side pressure dp [Pa] */
    /* front steering system (Ackermann vehicle) */
    double lat_acc;              /**< lateral acceleration of the reference point [m/s^2] */
    double slip_angle_max;       /**< largest |tyre slip angle| over the wheels [rad] */
    double fy_max;               /**< largest |tyre lateral force| over the wheels [N] */
    double mz_max;               /**< largest |tyre aligning torque| over the wheels [N m] */
    double rack_force;           /**< steering rack force [N] */
    double sw_torque;            /**< steering-wheel torque [N m] */
    /** Vehicle-specific trajectory columns, named by tm_vehicle_ops.columns. */
    double extra[TM_EXTRA_MAX];
} tm_vehicle_out;

/** A named numeric parameter of a model, with its unit, range and source. */
typedef struct tm_param_def {
    const char *key;     /**< INI key in [vehicle] */
    const char *unit;    /**< e.g. "kg" */
    double lo, hi;       /**< valid range (inclusive) */
    const char *source;  /**< "published [T]", "derived (docs/vehicles.md)", "assumed" */
    size_t offset;       /**< offset of the double in the model's parameter struct */
} tm_param_def;

/** Vehicle-model interface (an implementation is a static const instance). */
typedef struct tm_vehicle_ops {
    const char *name;                                   /**< "tractor", ... */
    size_t params_size;                                 /**< bytes of the parameter struct */
    void (*defaults)(void *params);                     /**< fill defaults */
    const tm_param_def *(*param_table)(size_t *count);  /**< documented parameters */
    /** Finish parameters (derived values); TM_EINVAL with a message when inconsistent. */
    tm_status (*prepare)(void *params, tm_error *err);
    size_t (*state_size)(const void *params);
    /** Initial state at rest in static equilibrium at the start pose. */
    tm_status (*initial_state)(const void *params, const tm_env *env, double *y, tm_error *err);
    /** dy/dt; returns 0, or nonzero when the state is not valid (NaN, lost contact...). */
    int (*rhs)(const void *params, const tm_env *env, double t, const double *y, double *ydot);
    /** Outputs at state y with derivative ydot (from CVODE's dense output). With full == 0
     *  only what follows from y and ydot alone (pose, speeds, slips, torques, seat
     *  acceleration) — cheap enough for every ride sample; full == 1 adds the contact
     *  quantities (loads, sinkage), which cost a force evaluation. */
    void (*outputs)(const void *params, const tm_env *env, double t, const double *y,
                    const double *ydot, int full, tm_vehicle_out *out);
    /** Commands (and kinematic radius and yaw rate) for a manoeuvre. TM_EINVAL with a
     *  message naming the manoeuvre (or value) and what the model accepts otherwise. */
    tm_status (*command)(const void *params, const struct tm_maneuver *man, tm_command *cmd,
                         tm_error *err);
    /** Half the largest lateral and longitudinal extent from the reference point [m]. */
    void (*extent)(const void *params, double *front, double *rear, double *half_width);
    /** Names of the model's extra trajectory columns (tm_vehicle_out.extra), *n of them
     *  (<= TM_EXTRA_MAX), with units in the names ("fy_fl_N"); NULL: none. */
    const char *const *(*columns)(const void *params, size_t *n);
    /** Non-numeric [vehicle] keys the model accepts (NULL-terminated; NULL: none). */
    const char *const *text_keys;
    /** Read the text keys from cfg (e.g. a .tir file, relative to the file that names it);
     *  called after the numeric parameters, before prepare(). NULL: nothing to read. */
    tm_status (*configure)(void *params, const tm_config *cfg, tm_error *err);
    /** Capabilities (TM_VF_* bits): which metric groups apply. */
    unsigned features;
} tm_vehicle_ops;

/** tm_vehicle_ops.features bits. */
enum {
    TM_VF_SKID = 1u << 0,     /**< skid / track steering: drive speeds, tread, steering moment */
    TM_VF_HYDRO = 1u << 1,    /**< hydrostatic side pressures */
    TM_VF_FRONT_STEER = 1u << 2, /**< rack, steering wheel and tyre force outputs */
    TM_VF_RIDE = 1u << 3      /**< seat acceleration (ISO 2631 a_wz) and sinkage outputs */
};

/** Look up a model by name ("tractor", "loader", "crawler", "ackermann"); NULL if unknown. */
const tm_vehicle_ops *tm_vehicle_find(const char *name);
/** The registered models' names, comma separated (for messages). */
const char *tm_vehicle_names(void);

extern const tm_vehicle_ops tm_tractor_ops;   /**< vehicle/tractor.c, [T] */
extern const tm_vehicle_ops tm_loader_ops;    /**< vehicle/loader.c, [L], [U] */
extern const tm_vehicle_ops tm_crawler_ops;   /**< vehicle/crawler.c, [C] */
extern const tm_vehicle_ops tm_ackermann_ops; /**< vehicle/ackermann.c, [S], [P] */

/** Largest inner front wheel angle and articulation angle of the tractor [rad]. */
void tm_tractor_limits(const void *params, double *steer_max, double *artic_max);
/** Kinematic turning radius of the tractor's reference point for a front wheel angle at
 *  the axle centre delta and articulation phi [m] ([T] eq. 12 in steady form). */
double tm_tractor_kinematic_radius(const void *params, double delta, double phi);

/** Centre front-wheel angle [rad] at which the inner front wheel of the tractor stands at
 *  inner [rad] with articulation phi (ideal Ackermann about the kinematic centre). */
double tm_tractor_centre_angle(const void *params, double inner, double phi);

/* ================================================================ trials */

/** Manoeuvres of SPEC §3-4. */
typedef enum tm_maneuver_type {
    TM_MANEUVER_STRAIGHT = 0,        /**< straight-line offset test */
    TM_MANEUVER_TURN_FRONT = 1,      /**< tractor: maximum front-wheel angle, `turns` turns */
    TM_MANEUVER_TURN_ARTICULATED = 2,/**< tractor: maximum front angle plus maximum articulation */
    TM_MANEUVER_UNILATERAL = 3,      /**< skid steering: the inner side stopped (braked) */
    TM_MANEUVER_PIVOT = 4,           /**< skid steering: sides counter-rotating at equal speed */
    TM_MANEUVER_DIFFERENTIAL = 5,    /**< skid steering: inner/outer speed ratio speed_ratio */
    TM_MANEUVER_RAMP_STEER = 6,      /**< front steering: steering wheel ramps to sw_angle and back */
    TM_MANEUVER_COUNT = 7
} tm_maneuver_type;

/** INI word of a manoeuvre ("straight", "turn_front", ...), NULL when out of range. */
const char *tm_maneuver_name(tm_maneuver_type type);
/** 1 for the manoeuvres that turn in circles (turning-test metrics), else 0. */
int tm_maneuver_is_turn(tm_maneuver_type type);

typedef struct tm_maneuver {
    tm_maneuver_type type;
    double speed;               /**< [m/s], > 0 (skid steering: rim / belt speed of the
                                     outer side when drive_omega is not given) */
    double distance;            /**< straight: distance to drive [m] */
    double turns;               /**< turning tests: number of full turns */
    double initial_heading;     /**< straight: heading error at the start [rad] */
    double lateral_offset;      /**< straight: lateral offset of the CG from the line [m] */
    int direction;              /**< turning tests: +1 left, -1 right */
    double start_x;             /**< distance of the reference point from the road start [m] */
    double ramp_time;           /**< commands rise (cubic STEP) from 0 over this time [s] */
    double step_start, step_end;/**< skid steering: the drive input's cubic STEP runs from
                                     step_start to step_end [s] (SPEC §3.3: 1 s, 3 s); NaN:
                                     the vehicle's default */
    double drive_omega;         /**< skid steering: outer drive speed [rad/s] (SPEC §3.3:
                                     4.5); 0: speed / drive radius */
    double speed_ratio;         /**< differential: inner / outer drive speed, [-1, 1) */
    double sw_angle;            /**< ramp_steer: peak steering-wheel angle [rad] (70 deg) */
    double sw_rate;             /**< ramp_steer: steering-wheel rate of the ramps [rad/s] */
    double hold_time;           /**< ramp_steer: time at the peak angle [s] */
    double steer_start;         /**< ramp_steer: straight running before the ramp [s] */
    double settle_time;         /**< ramp_steer: running after the return to 0 [s] */
} tm_maneuver;

/** Solver settings. */
typedef struct tm_solver_opts {
    double rtol, atol;   /**< CVODE tolerances */
    int bdf;             /**< 1: BDF + dense Newton (default), 0: Adams + fixed point */
    double max_time;     /**< give up after this simulated time [s] */
    double output_dt;    /**< trajectory sample interval [s] (ride metrics need <= 1/250) */
    long max_steps;      /**< CVODE mxstep per output interval */
} tm_solver_opts;

/** Everything one trial needs, built once per study from a configuration. Immutable. */
typedef struct tm_trial_setup tm_trial_setup;

/** Build from a configuration: validates every section and key (unknown ones too; the
 *  message names file:line, the key and its valid range), builds the road plan. The
 *  [study] section is left to the Monte Carlo engine. */
tm_status tm_trial_setup_create(const tm_config *cfg, tm_trial_setup **setup, tm_error *err);
void tm_trial_setup_free(tm_trial_setup *setup);
const tm_maneuver *tm_trial_setup_maneuver(const tm_trial_setup *setup);
const char *tm_trial_setup_vehicle_name(const tm_trial_setup *setup);
uint64_t tm_trial_setup_seed(const tm_trial_setup *setup);

/** Per-worker memory: one SUNContext, CVODE memory, road field and work arrays, re-used
 *  for every trial of that worker (CVodeReInit). */
typedef struct tm_trial_work tm_trial_work;
tm_status tm_trial_work_create(const tm_trial_setup *setup, tm_trial_work **work, tm_error *err);
void tm_trial_work_free(tm_trial_work *work);

/** The road of the worker's last trial (valid until its next run or free). */
const tm_grid *tm_trial_work_road(const tm_trial_work *work);
/** The road specification of a set-up (its target spectrum). */
const tm_road_spec *tm_trial_setup_road(const tm_trial_setup *setup);

/** Restore the worker's copies of the varying values to the setup's (call before applying
 *  a trial's draws). */
void tm_trial_work_reset(tm_trial_work *work);
/** Set one value for the next trials of this worker (a Monte Carlo draw): any [vehicle]
 *  parameter, [maneuver] initial_heading_deg / lateral_offset / speed / speed_ratio /
 *  drive_omega / sw_angle_deg (the model's commands are derived again), [ground] mu, K and
 *  the soil values, [road] gd0 (rescales the field). TM_EINVAL naming the key and its
 *  range otherwise. */
tm_status tm_trial_work_set(tm_trial_work *work, const char *section, const char *key,
                            double value, tm_error *err);

/** Metric names of SPEC §3-4, in a fixed order; values NaN when not applicable. */
enum tm_metric_id {
    TM_M_OFFSET_FRONT, TM_M_OFFSET_REAR, TM_M_DEV_FRONT, TM_M_DEV_REAR,
    TM_M_SPEED_MAX, TM_M_SPEED_MIN, TM_M_SPEED_MEAN, TM_M_SPEED_STD,
    TM_M_RADIUS_MEAN, TM_M_RADIUS_FIT, TM_M_DRIFT_MEAN,
    TM_M_SLIP_INNER, TM_M_SLIP_OUTER, TM_M_TORQUE_INNER, TM_M_TORQUE_OUTER,
    TM_M_SLIP_LEFT, TM_M_SLIP_RIGHT, TM_M_TORQUE_LEFT, TM_M_TORQUE_RIGHT,
    TM_M_SINKAGE_MEAN, TM_M_AWZ, TM_M_DISTANCE, TM_M_TIME,
    /* skid steering (issue #6) */
    TM_M_YAW_RATE_MEAN, TM_M_STEER_MOMENT, TM_M_PIVOT_TIME_360,
    TM_M_PRESSURE_LEFT, TM_M_PRESSURE_RIGHT, TM_M_PRESSURE_INNER, TM_M_PRESSURE_OUTER,
    /* front steering, ramp_steer (issue #6) */
    TM_M_YAW_RATE_MAX, TM_M_LAT_ACC_MAX, TM_M_SLIP_ANGLE_MAX, TM_M_FY_MAX, TM_M_MZ_MAX,
    TM_M_RACK_FORCE_MAX, TM_M_SW_TORQUE_MAX,
    TM_M_COUNT
};
/** JSON name of metric i ("offset_front_m", ...). */
const char *tm_metric_name(int i);

/** A named result: its JSON / CSV name, SI unit ("m", "m/s", "-", "%") and a one-line
 *  description for people (axis labels, docs). */
typedef struct tm_metric_def {
    const char *name;        /**< "offset_front_m" */
    const char *unit;        /**< "m" */
    const char *description; /**< "lateral offset of the front axle centre from the line" */
} tm_metric_def;


/** Up to this many half-turn radii / drifts are reported. */
#define TM_MAX_HALF_TURNS 16

/** Result of one trial. */
typedef struct tm_trial_result {
    tm_status status;                 /**< TM_OK or the failure */
    char message[512];                /**< failure message (time and cause) */
    double metric[TM_M_COUNT];        /**< metrics, NaN where not applicable */
    size_t n_radius;                  /**< half-turn radii found */
    double radius[TM_MAX_HALF_TURNS]; /**< peak-to-trough half-turn radii [m] */
    size_t n_drift;
    double drift[TM_MAX_HALF_TURNS];  /**< lateral drift between successive extremes [m] */
    long steps, rhs_evals, failures;  /**< CVODE statistics (error-test + convergence fails) */
    double cpu_s;                     /**< CPU time of the integration [s] */
    size_t n_samples;                 /**< trajectory samples (if recorded) */
} tm_trial_result;

/** The metrics a set-up yields (by manoeuvre and the vehicle's features), in the enum's
 *  order: ids[0..return-1] (max >= TM_M_COUNT is always enough). */
size_t tm_trial_setup_metrics(const tm_trial_setup *setup, int *ids, size_t max);

/** The metrics a study reports for this set-up: defined (finite) for every successful
 *  trial, in a fixed order; i < tm_trial_setup_metric_count(). */
size_t tm_trial_setup_metric_count(const tm_trial_setup *setup);
const tm_metric_def *tm_trial_setup_metric(const tm_trial_setup *setup, size_t i);
/** Value of the set-up's study metric i in a trial's result (NaN when not computed). */
double tm_trial_metric_value(const tm_trial_setup *setup, const tm_trial_result *r, size_t i);
/** Value of the metric called name in a trial's result; NaN when the trial does not
 *  compute it (any metric of metrics.json, not only the study list). */
double tm_trial_result_get(const tm_trial_setup *setup, const tm_trial_result *r,
                           const char *name);

/** Common trajectory columns (trajectory.csv starts with these; then the vehicle's
 *  tm_trial_setup_columns() extra columns). */
#define TM_TRAJ_COLUMNS 20
const char *tm_traj_column(int i);
/** All trajectory columns of a set-up (common + the vehicle's): *n of them. Column i's
 *  name for i < *n. Rows recorded by tm_trial_run have *n doubles. */
const char *tm_trial_setup_column(const tm_trial_setup *setup, size_t i);
size_t tm_trial_setup_ncolumns(const tm_trial_setup *setup);

/**
 * Run trial (seed, trial): generate the road from the setup's plan with the worker's
 * arrays, integrate, compute the metrics. record != NULL: trajectory rows
 * (tm_trial_setup_ncolumns() doubles each) are appended to *record (realloc'ed; *nrec rows).
 * A solver failure is reported in result->status/message (never aborts).
 * Parameter overrides (Monte Carlo draws) go through the configuration, not here.
 */
tm_status tm_trial_run(const tm_trial_setup *setup, tm_trial_work *work, uint64_t seed,
                       uint64_t trial, tm_trial_result *result, double **record, size_t *nrec);

/** Write a trial's metrics.json to path (atomically: temp file in the directory, then
 *  rename): maneuver, vehicle, status, message, seed, the computed metrics by name (finite
 *  values only; turning tests add the radius_m and lateral_drift_m arrays), solver
 *  statistics. */
tm_status tm_trial_write_metrics(const tm_trial_setup *setup, uint64_t seed,
                                 const tm_trial_result *r, const char *path, tm_error *err);
/** Write recorded trajectory rows (tm_trial_run's record, nrec rows of
 *  tm_trial_setup_ncolumns() doubles) as CSV with the set-up's column names, atomically. */
tm_status tm_trial_write_trajectory(const tm_trial_setup *setup, const char *path,
                                    const double *rec, size_t nrec, tm_error *err);

/* ================================================================ metrics helpers */

/** Speed statistics: max, min, mean, standard deviation of v[0..n-1]. */
void tm_speed_stats(const double *v, size_t n, double *max, double *min, double *mean,
                    double *std);

/**
 * The alternating peaks and troughs of a turning test's relative position q[0..n-1], the
 * one rule tm_turn_radii and the relative-position figure use: local extrema (q[i] above
 * q[i-1] and not below q[i+1], or the reverse); a second extremum of the same kind in a
 * row replaces the first when it is more extreme; one of the other kind closer than
 * min_sep samples to the previous extremum is a wiggle, not a half turn: both go. Writes indices into idx and kinds (+1 peak, -1 trough) into type, stops after cap
 * extrema, and returns their number.
 */
size_t tm_turn_extrema(const double *q, size_t n, size_t min_sep, size_t *idx, int *type,
                       size_t cap);

/**
 * Turning-test radii (SPEC §4): from the relative position q(t) (one coordinate of the
 * reference point relative to the start), find alternating peaks and troughs
 * (tm_turn_extrema, at most 4 TM_MAX_HALF_TURNS + 4); each peak-to-trough difference / 2
 * is one half-turn radius; drifts are the changes between successive peaks and between
 * successive troughs. Returns the number of radii (<= max).
 */
size_t tm_turn_radii(const double *q, size_t n, size_t min_sep, double *radius, size_t max,
                     double *drift, size_t *n_drift);

/** Least-squares circle (Kasa fit) through points (x_i, y_i): radius [m]. */
double tm_circle_fit(const double *x, const double *y, size_t n, double *cx, double *cy);

/** ISO 2631-1 Wk-weighted RMS of vertical acceleration a[0..n-1] sampled at fs >= 250 Hz
 *  (SPEC §5: band limiting 0.4-100 Hz, a-v transition 12.5 Hz Q 0.63, upward step
 *  2.37/3.35 Hz Q 0.91), by bilinear-transform biquads. */
double tm_iso2631_awz(const double *a, size_t n, double fs);

#ifdef __cplusplus
}
#endif

#endif /* TERRAMC_VEHICLE_H */
