/*
 * maneuver.c — the manoeuvre registry, the one range check of every parameter table, the
 * metric sink, and the metric helpers the manoeuvre families share (speed statistics, ride,
 * distance, steady-window means, skid-steering side slip).
 *
 * A manoeuvre is a tm_maneuver_ops instance in its own file (man_straight.c, man_turn.c,
 * man_ramp_steer.c, ...); adding one is a file and a line in REGISTRY below.
 */
#include "vehicle_internal.h"

#include <math.h>
#include <stdio.h>
#include <string.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

extern const tm_maneuver_ops tm_man_straight;
extern const tm_maneuver_ops tm_man_turn_front, tm_man_turn_articulated, tm_man_unilateral,
    tm_man_pivot, tm_man_differential;
extern const tm_maneuver_ops tm_man_ramp_steer;
extern const tm_maneuver_ops tm_man_iso4138;

static const tm_maneuver_ops *const REGISTRY[] = {
    &tm_man_straight, &tm_man_turn_front, &tm_man_turn_articulated, &tm_man_unilateral,
    &tm_man_pivot, &tm_man_differential, &tm_man_ramp_steer, &tm_man_iso4138,
};

#define N_MANEUVERS (sizeof REGISTRY / sizeof REGISTRY[0])

const tm_maneuver_ops *tm_maneuver_at(size_t i)
{
    return i < N_MANEUVERS ? REGISTRY[i] : NULL;
}

const tm_maneuver_ops *tm_maneuver_find(const char *name)
{
    for (size_t i = 0; name && i < N_MANEUVERS; i++)
        if (!strcmp(REGISTRY[i]->name, name))
            return REGISTRY[i];
    return NULL;
}

void tm_maneuver_names_for(const tm_vehicle_ops *v, char *buf, size_t len)
{
    size_t k = 0, total = 0;
    for (size_t i = 0; i < N_MANEUVERS; i++)
        total += !v || (v->modes & (1u << REGISTRY[i]->mode)) ? 1 : 0;
    buf[0] = '\0';
    for (size_t i = 0; i < N_MANEUVERS; i++) {
        if (v && !(v->modes & (1u << REGISTRY[i]->mode)))
            continue;
        size_t used = strlen(buf);
        snprintf(buf + used, len - used, "%s%s", k == 0 ? "" : (v && k + 1 == total) ? " or " : ", ",
                 REGISTRY[i]->name);
        k++;
    }
}

/* ================================================================ shared metric definitions */

const tm_metric_def vi_m_speed_max = {"speed_max_mps", "m/s", "largest forward speed", 0};
const tm_metric_def vi_m_speed_min = {"speed_min_mps", "m/s", "smallest forward speed", 0};
const tm_metric_def vi_m_speed_mean = {"speed_mean_mps", "m/s", "mean forward speed", 0};
const tm_metric_def vi_m_speed_std = {"speed_std_mps", "m/s", "standard deviation of the forward speed", 0};
const tm_metric_def vi_m_sinkage = {"sinkage_mean_m", "m", "mean sinkage of the contact elements", TM_VF_RIDE};
const tm_metric_def vi_m_awz = {"awz_rms_mps2", "m/s^2", "ISO 2631-1 Wk-weighted RMS of the seat's vertical acceleration", TM_VF_RIDE};
const tm_metric_def vi_m_distance = {"distance_m", "m", "path length of the reference point", 0};
const tm_metric_def vi_m_time = {"time_s", "s", "duration of the run", 0};
const tm_metric_def vi_m_slip_left = {"slip_left", "-", "longitudinal slip of the left side in the steady window", 0};
const tm_metric_def vi_m_slip_right = {"slip_right", "-", "longitudinal slip of the right side in the steady window", 0};
const tm_metric_def vi_m_torque_left = {"torque_left_Nm", "N m", "mean drive torque of the left side in the steady window", 0};
const tm_metric_def vi_m_torque_right = {"torque_right_Nm", "N m", "mean drive torque of the right side in the steady window", 0};
const tm_metric_def vi_m_pressure_left = {"pressure_left_Pa", "Pa", "mean hydrostatic pressure difference of the left side", TM_VF_HYDRO};
const tm_metric_def vi_m_pressure_right = {"pressure_right_Pa", "Pa", "mean hydrostatic pressure difference of the right side", TM_VF_HYDRO};

tm_status vi_check_step(double step_start, double step_end, const tm_config *cfg, tm_error *err)
{
    if (isfinite(step_start) != isfinite(step_end))
        return tm_error_set(err, TM_EINVAL, "[maneuver] step_start and step_end go together: give both or neither");
    if (isfinite(step_start) && !(step_end >= step_start)) {
        const char *wh = NULL;
        tm_config_get(cfg, "maneuver", "step_end", &wh);
        return tm_error_set(err, TM_EINVAL, "%s: [maneuver] step_end = %g s is out of range: it must be >= step_start = %g s",
                            wh, step_end, step_start);
    }
    return TM_OK;
}

tm_status vi_direction(const tm_config *cfg, int *direction, tm_error *err)
{
    const char *where = NULL;
    const char *v = tm_config_get(cfg, "maneuver", "direction", &where);
    *direction = 1;
    if (!v || !strcmp(v, "left"))
        return TM_OK;
    if (!strcmp(v, "right")) {
        *direction = -1;
        return TM_OK;
    }
    char q[300];
    return tm_error_set(err, TM_EINVAL, "%s: [maneuver] direction = '%s' is not valid: use one of left, right", where,
                        vi_as_written(cfg, "maneuver", "direction", q, sizeof q));
}

/* ================================================================ metric sink */

void tm_metric_put(tm_metric_sink *s, const char *name, double value)
{
    for (size_t i = 0; i < s->n; i++)
        if (!strcmp(s->defs[i]->name, name)) {
            s->value[i] = value;
            return;
        }
}

/* ================================================================ shared metric helpers */

double vi_mean_of(const tm_trial_samples *s, size_t from, size_t off)
{
    double sum = 0.0;
    size_t k = 0;
    for (size_t i = from; i < s->n; i++) {
        double v = *(const double *)((const char *)&s->out[i] + off);
        if (!isnan(v)) {
            sum += v;
            k++;
        }
    }
    return k ? sum / (double)k : NAN;
}

double vi_max_abs_of(const tm_trial_samples *s, size_t off)
{
    double m = NAN;
    for (size_t i = 0; i < s->n; i++) {
        double v = *(const double *)((const char *)&s->out[i] + off);
        if (!isnan(v) && !(fabs(v) <= m))
            m = fabs(v);
    }
    return m;
}

/* Slip of one side of a skid-steered vehicle over samples [from, n), [C] §3 (docs/vehicles.md
 * §9): delta = 1 - R_side / (r K), R_side the side's turning radius and K the drive's
 * revolutions per chassis revolution; over the window both are integrals: the side's actual
 * path s = integral of (v - omega eta) dt (eta = +T/2 left, -T/2 right) against the belt /
 * rim path integral of r omega_s dt. NaN when the drive stands still. */
double vi_side_slip(const tm_trial_samples *s, size_t from, int left)
{
    const tm_vehicle_out *o = s->out;
    size_t n = s->n;
    double path = 0.0, belt = 0.0;
    for (size_t i = from + 1; i < n; i++) {
        double dt = s->t[i] - s->t[i - 1];
        double eta0 = (left ? 0.5 : -0.5) * o[i - 1].tread, eta1 = (left ? 0.5 : -0.5) * o[i].tread;
        double u0 = o[i - 1].speed - o[i - 1].yaw_rate * eta0, u1 = o[i].speed - o[i].yaw_rate * eta1;
        double b0 = left ? o[i - 1].drive_left : o[i - 1].drive_right, b1 = left ? o[i].drive_left : o[i].drive_right;
        path += 0.5 * (u0 + u1) * dt;
        belt += 0.5 * (b0 + b1) * dt;
    }
    double tspan = s->t[n - 1] - s->t[from];
    if (!(tspan > 0.0) || !(fabs(belt) > 1e-3 * tspan) || !isfinite(belt))
        return NAN;
    return 1.0 - path / belt;
}

/* Speed statistics, ride (ISO 2631-1 a_wz and mean sinkage, TM_VF_RIDE), run time and path
 * length: the metrics every manoeuvre reports. */
void vi_common_metrics(const tm_trial_samples *s, tm_metric_sink *out)
{
    size_t n = s->n;
    double *v = s->scratch;
    for (size_t i = 0; i < n; i++)
        v[i] = s->out[i].speed;
    double mx, mn, mean, sd;
    tm_speed_stats(v, n, &mx, &mn, &mean, &sd);
    tm_metric_put(out, "speed_max_mps", mx);
    tm_metric_put(out, "speed_min_mps", mn);
    tm_metric_put(out, "speed_mean_mps", mean);
    tm_metric_put(out, "speed_std_mps", sd);
    if (s->features & TM_VF_RIDE) {
        for (size_t i = 0; i < n; i++)
            v[i] = s->out[i].seat_acc;
        tm_metric_put(out, "awz_rms_mps2", tm_iso2631_awz(v, n, 1.0 / s->dt));
        tm_metric_put(out, "sinkage_mean_m", vi_mean_of(s, 0, offsetof(tm_vehicle_out, sinkage_mean)));
    }
    tm_metric_put(out, "time_s", s->t[n - 1]);
    double dist = 0.0;
    for (size_t i = 1; i < n; i++) {
        double ddx = s->out[i].x - s->out[i - 1].x, ddy = s->out[i].y - s->out[i - 1].y;
        dist += sqrt(ddx * ddx + ddy * ddy);
    }
    tm_metric_put(out, "distance_m", dist);
}

/* Slips, torques and side pressures of the left and right sides over samples [from, n):
 * skid steering by vi_side_slip, otherwise the mean of the model's own slip outputs. */
void vi_side_metrics(const tm_trial_samples *s, size_t from, double lr[6])
{
    if (s->features & TM_VF_SKID) {
        lr[0] = vi_side_slip(s, from, 1);
        lr[1] = vi_side_slip(s, from, 0);
    } else {
        lr[0] = vi_mean_of(s, from, offsetof(tm_vehicle_out, slip_left));
        lr[1] = vi_mean_of(s, from, offsetof(tm_vehicle_out, slip_right));
    }
    lr[2] = vi_mean_of(s, from, offsetof(tm_vehicle_out, torque_left));
    lr[3] = vi_mean_of(s, from, offsetof(tm_vehicle_out, torque_right));
    lr[4] = lr[5] = NAN;
    if (s->features & TM_VF_HYDRO) {
        lr[4] = vi_mean_of(s, from, offsetof(tm_vehicle_out, pressure_left));
        lr[5] = vi_mean_of(s, from, offsetof(tm_vehicle_out, pressure_right));
    }
}
