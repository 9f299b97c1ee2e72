/*
 * man_straight.c — the straight-line offset test (docs/vehicles.md §5, after [T] §4 and
 * GB/T 6229): the vehicle starts at rest on the marked line, heading initial_heading_deg off
 * it and lateral_offset beside it, drives `distance` metres at `speed`, and the lateral
 * offsets of its front and rear reference points from the line at the end are the result
 * (offset / distance x 100 is the deviation in %, the test's pass criterion <= 6 %).
 * Slips, torques and side pressures are means over the steady part: after the first tenth of
 * the samples and after the drive's run-up.
 */
#include "vehicle_internal.h"

#include <math.h>
#include <stddef.h>

typedef struct straight_params {
    double speed;           /* [m/s] */
    double distance;        /* [m] */
    double initial_heading; /* [rad] */
    double lateral_offset;  /* [m] */
    double start_x;         /* [m], < 0: automatic */
    double ramp_time;       /* [s] */
    double step_start, step_end; /* [s], NaN: the vehicle's default */
    double drive_omega;     /* [rad/s], 0: speed / radius */
} straight_params;

#define P(f) offsetof(straight_params, f)
#define PT TM_PARAM_PER_TRIAL
static const tm_param_def KEYS[] = {
    {"speed", "m/s", 0.0, 60.0, "test procedure (docs/vehicles.md §5): 1.5 m/s", P(speed), 0, TM_PARAM_LO_OPEN | PT},
    {"distance", "m", 0.0, 1e5, "test procedure: 20 m", P(distance), 0, TM_PARAM_LO_OPEN},
    {"initial_heading_deg", "deg", -30.0, 30.0, "the driver's alignment error, 0", P(initial_heading), 0, TM_PARAM_DEG | PT},
    {"lateral_offset", "m", -5.0, 5.0, "start offset from the line, 0", P(lateral_offset), 0, PT},
    {"start_x", "m", 0.0, 1e5, "automatic: rear extent + 0.5 m", P(start_x), 0, 0},
    {"ramp_time", "s", 0.0, 60.0, "commands rise over this time, 0", P(ramp_time), 0, 0},
    {"step_start", "s", 0.0, 60.0, "skid steering: the vehicle's default", P(step_start), 0, 0},
    {"step_end", "s", 0.0, 120.0, "skid steering: the vehicle's default", P(step_end), 0, 0},
    {"drive_omega", "rad/s", 0.0, 200.0, "skid steering: 0 = speed / drive radius", P(drive_omega), 0, PT},
};
#undef P
#undef PT

static void straight_defaults(void *vp)
{
    straight_params *p = vp;
    p->speed = 1.5;
    p->distance = 20.0;
    p->initial_heading = 0.0;
    p->lateral_offset = 0.0;
    p->start_x = -1.0;
    p->ramp_time = 0.0;
    p->step_start = p->step_end = NAN;
    p->drive_omega = 0.0;
}

static tm_status straight_configure(void *vp, const tm_config *cfg, tm_error *err)
{
    const straight_params *p = vp;
    return vi_check_step(p->step_start, p->step_end, cfg, err);
}

static void straight_request(const void *vp, tm_drive_request *r)
{
    const straight_params *p = vp;
    r->mode = TM_MODE_STRAIGHT;
    r->direction = 1;
    r->speed = p->speed;
    r->ramp_time = p->ramp_time;
    r->step_start = p->step_start;
    r->step_end = p->step_end;
    r->drive_omega = p->drive_omega;
}

static void straight_start(const void *vp, const tm_command *cmd, double front, double rear, double hw,
                           tm_start *st)
{
    (void)cmd;
    const straight_params *p = vp;
    st->x0 = p->start_x < 0.0 ? rear + 0.5 : p->start_x;
    st->y0 = p->lateral_offset;
    st->heading0 = p->initial_heading;
    st->need_length = st->x0 + p->distance + front + 1.0;
    st->need_width = 2.0 * (fabs(p->lateral_offset) + hw + 0.05 * p->distance + 0.5);
    st->duration = 3.0 * p->distance / p->speed;
}

/* The run ends when the reference point has advanced `distance` along the line. */
static double straight_stop(const void *vp, const tm_env *env, double t, const double *y)
{
    (void)t;
    const straight_params *p = vp;
    return (y[0] - env->x0) - p->distance;
}

static const tm_metric_def M_OFFSET_FRONT = {"offset_front_m", "m", "lateral offset of the front reference point from the marked line at the end", 0};
static const tm_metric_def M_OFFSET_REAR = {"offset_rear_m", "m", "lateral offset of the rear reference point from the marked line at the end", 0};
static const tm_metric_def M_DEV_FRONT = {"deviation_front_pct", "%", "front offset per distance driven", 0};
static const tm_metric_def M_DEV_REAR = {"deviation_rear_pct", "%", "rear offset per distance driven", 0};

static const tm_metric_def *const METRICS[] = {
    &M_OFFSET_FRONT, &M_OFFSET_REAR, &M_DEV_FRONT, &M_DEV_REAR, &vi_m_speed_max, &vi_m_speed_min,
    &vi_m_speed_mean, &vi_m_speed_std, &vi_m_slip_left, &vi_m_slip_right, &vi_m_torque_left,
    &vi_m_torque_right, &vi_m_sinkage, &vi_m_awz, &vi_m_distance, &vi_m_time, &vi_m_pressure_left,
    &vi_m_pressure_right};

static const char *const STUDY[] = {
    "offset_front_m", "offset_rear_m", "deviation_front_pct", "deviation_rear_pct", "speed_max_mps",
    "speed_min_mps", "speed_mean_mps", "speed_std_mps", "slip_left", "slip_right", "torque_left_Nm",
    "torque_right_Nm", "sinkage_mean_m", "awz_rms_mps2", "distance_m", "time_s", "pressure_left_Pa",
    "pressure_right_Pa", NULL};

static void straight_compute(const void *vp, const tm_trial_samples *s, tm_metric_sink *out)
{
    const straight_params *p = vp;
    size_t n = s->n;
    vi_common_metrics(s, out);
    /* the marked line: through the start, along the road axis */
    const tm_vehicle_out *e = &s->out[n - 1];
    double line = s->env->y0;
    double of = e->front_y - line, orr = e->y - line;
    tm_metric_put(out, "offset_front_m", of);
    tm_metric_put(out, "offset_rear_m", orr);
    tm_metric_put(out, "deviation_front_pct", of / p->distance * 100.0);
    tm_metric_put(out, "deviation_rear_pct", orr / p->distance * 100.0);
    size_t from = n / 10; /* skip the first tenth: slips settle from the initial state */
    while (from < n - 1 && s->t[from] < s->env->cmd.t_full)
        from++; /* and the drive's run-up */
    double lr[6];
    vi_side_metrics(s, from, lr);
    tm_metric_put(out, "slip_left", lr[0]);
    tm_metric_put(out, "slip_right", lr[1]);
    tm_metric_put(out, "torque_left_Nm", lr[2]);
    tm_metric_put(out, "torque_right_Nm", lr[3]);
    tm_metric_put(out, "pressure_left_Pa", lr[4]);
    tm_metric_put(out, "pressure_right_Pa", lr[5]);
}

const tm_maneuver_ops tm_man_straight = {
    "straight",
    "straight-line test",
    "straight-line offset test: drive `distance` along the marked line",
    TM_MODE_STRAIGHT,
    0,
    sizeof(straight_params),
    KEYS,
    sizeof KEYS / sizeof KEYS[0],
    NULL,
    straight_defaults,
    straight_configure,
    straight_request,
    NULL,
    straight_start,
    straight_stop,
    METRICS,
    sizeof METRICS / sizeof METRICS[0],
    STUDY,
    NULL,
    straight_compute,
    NULL, 0, NULL, /* no columns of its own */
    NULL, 0,       /* no figures of its own */
};
