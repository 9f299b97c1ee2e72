/*
 * trial.c — one trial: a seeded road, a ground model, a vehicle and a manoeuvre, integrated
 * with SUNDIALS CVODE, reduced to the metrics of SPEC §4 and §5.
 *
 * Set-up (once per study): the configuration's [road], [ground], [vehicle], [maneuver] and
 * [solver] sections are parsed and validated (every message names file:line, the key and
 * the valid range), the vehicle's derived parameters computed and the 2-D road field
 * planned (plan once, generate many).
 * Work (once per worker): one SUNContext, one CVODE memory with its dense matrix and linear
 * solver (or fixed-point iteration for Adams), the road field buffers and the sample
 * arrays; every trial re-uses them through CVodeReInit.
 * Run: the field for (seed, trial) is generated, the vehicle starts at rest-equilibrium at
 * the manoeuvre's pose, CVODE integrates in CV_NORMAL mode to every output time (its dense
 * output interpolates; derivatives from CVodeGetDky), and a root function ends the run:
 *   straight: the reference point has advanced `distance` along the line;
 *   turns:    the heading has turned `turns` full turns plus 0.3 of a turn (so that the
 *             last half-turn extremum, at turns + 1/4, lies inside the record).
 * The vehicle interface requires y[0], y[1], y[2] to be the reference point's x, y and the
 * reference body's heading (used by the root functions).
 */
#include "terramc/vehicle.h"

#include <cvode/cvode.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_context.h>
#include <sunlinsol/sunlinsol_dense.h>
#include <sunmatrix/sunmatrix_dense.h>
#include <sunnonlinsol/sunnonlinsol_fixedpoint.h>

#include <ctype.h>
#include <errno.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#ifndef M_PI
#define M_PI 3.14159265358979323846
#endif

#define MAX_PARAMS_BYTES 4096

struct tm_trial_setup {
    tm_road_spec road;          /* spectrum */
    double length, width, dx, dy;
    size_t nx, ny;
    uint64_t seed;
    tm_field_plan *plan;
    const tm_ground_ops *ground;
    tm_rigid_ground rigid;
    tm_soil soil;
    const tm_vehicle_ops *ops;
    double params[MAX_PARAMS_BYTES / sizeof(double)]; /* the model's parameter struct */
    tm_maneuver man;
    tm_solver_opts solver;
    tm_command cmd;             /* derived commands (with the kinematic radius / yaw rate) */
    double x0, y0;              /* start pose of the reference point */
    double t_end;               /* ramp_steer: end of the run [s] */
    char vehicle_name[32];
    size_t n_extra;             /* the vehicle's extra trajectory columns */
    const char *const *extra_names;
};

/* ================================================================ parsing helpers */

typedef struct parse_ctx {
    const tm_config *cfg;
    tm_error *err;
    tm_status st;
} parse_ctx;

/* A number for section.key in [lo, hi]; missing: *out keeps its default. */
static int get_num(parse_ctx *pc, const char *sec, const char *key, double lo, double hi,
                   const char *unit, double *out)
{
    if (pc->st != TM_OK)
        return -1;
    const char *where = NULL;
    const char *v = tm_config_get(pc->cfg, sec, key, &where);
    if (!v)
        return 0;
    char *end;
    errno = 0;
    double x = strtod(v, &end);
    while (*end && isspace((unsigned char)*end))
        end++;
    if (end == v || *end || errno == ERANGE || !isfinite(x)) {
        pc->st = tm_error_set(pc->err, TM_EINVAL, "%s: [%s] %s = '%s' is not a number (valid range [%g, %g] %s)",
                              where, sec, key, v, lo, hi, unit);
        return -1;
    }
    if (x < lo || x > hi) {
        pc->st = tm_error_set(pc->err, TM_EINVAL, "%s: [%s] %s = %g %s is out of range: valid range [%g, %g] %s",
                              where, sec, key, x, unit, lo, hi, unit);
        return -1;
    }
    *out = x;
    return 1;
}

/* Positive-only helper for "> 0" style ranges (lo exclusive). */
static int get_pos(parse_ctx *pc, const char *sec, const char *key, double hi, const char *unit, double *out)
{
    double v = *out;
    int r = get_num(pc, sec, key, -INFINITY, hi, unit, &v);
    if (r == 1 && !(v > 0.0)) {
        const char *where = NULL;
        tm_config_get(pc->cfg, sec, key, &where);
        pc->st = tm_error_set(pc->err, TM_EINVAL, "%s: [%s] %s = %g %s is out of range: it must be > 0 (at most %g)",
                              where, sec, key, v, unit, hi);
        return -1;
    }
    if (r == 1)
        *out = v;
    return r;
}

static const char *get_word(parse_ctx *pc, const char *sec, const char *key, const char *def,
                            const char *const *allowed)
{
    if (pc->st != TM_OK)
        return def;
    const char *where = NULL;
    const char *v = tm_config_get(pc->cfg, sec, key, &where);
    if (!v)
        return def;
    for (size_t i = 0; allowed[i]; i++)
        if (!strcmp(v, allowed[i]))
            return allowed[i];
    char list[256] = "";
    for (size_t i = 0; allowed[i]; i++) {
        strncat(list, i ? ", " : "", sizeof list - strlen(list) - 1);
        strncat(list, allowed[i], sizeof list - strlen(list) - 1);
    }
    pc->st = tm_error_set(pc->err, TM_EINVAL, "%s: [%s] %s = '%s' is not valid: use one of %s", where,
                          sec, key, v, list);
    return def;
}

/* The [maneuver] numbers a Monte Carlo trial may vary besides speed, heading and offset
 * (the model's commands are derived again): one range for the set-up and the draws. */
typedef struct man_key {
    const char *key;
    size_t offset;      /* of the double in tm_maneuver */
    double lo, hi;      /* valid range in the key's unit */
    int positive;       /* > 0 (lo exclusive) */
    double scale;       /* field = value * scale */
    const char *unit;
} man_key;

static const man_key MAN_KEYS[] = {
    {"drive_omega", offsetof(tm_maneuver, drive_omega), 0.0, 200.0, 0, 1.0, "rad/s"},
    {"speed_ratio", offsetof(tm_maneuver, speed_ratio), -1.0, 0.999, 0, 1.0, "-"},
    {"sw_angle_deg", offsetof(tm_maneuver, sw_angle), 0.0, 1080.0, 1, M_PI / 180.0, "deg"},
};

/* Every entry must be a known section and key. */
static tm_status check_keys(const tm_config *cfg, const tm_vehicle_ops *ops, tm_error *err)
{
    static const char *road[] = {"class", "gd0", "waviness", "band", "length", "width", "dx", "dy", "seed", NULL};
    static const char *ground[] = {"model", "soil", "mu", "K", "n", "kc", "kphi", "c", "phi_deg", "k0", "Au", NULL};
    static const char *maneuver[] = {"type", "speed", "distance", "turns", "initial_heading_deg",
                                     "lateral_offset", "direction", "start_x", "ramp_time",
                                     "step_start", "step_end", "drive_omega", "speed_ratio",
                                     "sw_angle_deg", "sw_rate_degps", "hold_time", "steer_start",
                                     "settle_time", NULL};
    static const char *solver[] = {"rtol", "atol", "method", "max_time", "output_hz", "max_steps", NULL};
    size_t npar = 0;
    const tm_param_def *defs = ops->param_table(&npar);
    for (size_t i = 0; i < tm_config_count(cfg); i++) {
        const char *sec, *key, *where;
        tm_config_entry(cfg, i, &sec, &key, NULL, &where);
        const char **known = NULL;
        if (!strcmp(sec, "road"))
            known = road;
        else if (!strcmp(sec, "ground"))
            known = ground;
        else if (!strcmp(sec, "maneuver"))
            known = maneuver;
        else if (!strcmp(sec, "solver"))
            known = solver;
        else if (!strcmp(sec, "study"))
            continue; /* the Monte Carlo engine's */
        else if (!strcmp(sec, "vehicle")) {
            if (!strcmp(key, "file") || !strcmp(key, "model"))
                continue;
            int ok = 0;
            for (size_t k = 0; k < npar; k++)
                if (!strcmp(defs[k].key, key))
                    ok = 1;
            for (size_t k = 0; ops->text_keys && ops->text_keys[k]; k++)
                if (!strcmp(ops->text_keys[k], key))
                    ok = 1;
            if (!ok)
                return tm_error_set(err, TM_EINVAL, "%s: unknown key '%s' in [vehicle] for model %s (see docs/vehicles.md for its parameters)",
                                    where, key, ops->name);
            continue;
        } else {
            return tm_error_set(err, TM_EINVAL, "%s: unknown section [%s]: valid sections are [road], [ground], [vehicle], [maneuver], [solver], [study]",
                                where, sec);
        }
        int ok = 0;
        for (size_t k = 0; known[k]; k++)
            if (!strcmp(known[k], key))
                ok = 1;
        if (!ok) {
            char list[512] = "";
            for (size_t k = 0; known[k]; k++) {
                strncat(list, k ? ", " : "", sizeof list - strlen(list) - 1);
                strncat(list, known[k], sizeof list - strlen(list) - 1);
            }
            return tm_error_set(err, TM_EINVAL, "%s: unknown key '%s' in [%s]: known keys are %s", where,
                                key, sec, list);
        }
    }
    return TM_OK;
}

/* ================================================================ set-up */

static const char *const MANEUVERS[] = {"straight", "turn_front", "turn_articulated", "unilateral",
                                        "pivot", "differential", "ramp_steer", NULL};

const char *tm_maneuver_name(tm_maneuver_type t)
{
    return (int)t >= 0 && t < TM_MANEUVER_COUNT ? MANEUVERS[t] : NULL;
}

int tm_maneuver_is_turn(tm_maneuver_type t)
{
    return t != TM_MANEUVER_STRAIGHT && t != TM_MANEUVER_RAMP_STEER && (int)t >= 0 && t < TM_MANEUVER_COUNT;
}

/* Smooth cubic STEP of SPEC §3.3 (the multibody STEP function): 0 at u <= 0, 1 at u >= 1,
 * u^2 (3 - 2u) between; *rate gets its derivative with respect to u. */
static double cubic_step(double u, double *rate)
{
    if (u <= 0.0 || u >= 1.0) {
        *rate = 0.0;
        return u <= 0.0 ? 0.0 : 1.0;
    }
    *rate = 6.0 * u * (1.0 - u);
    return u * u * (3.0 - 2.0 * u);
}

/* One edge of the profile: 0 before a, 1 after b. */
static double edge(tm_shape shape, double t, double a, double b, double *rate)
{
    if (!(b > a)) {
        *rate = 0.0;
        return t >= a ? 1.0 : 0.0;
    }
    double u = (t - a) / (b - a), du;
    double v;
    if (shape == TM_SHAPE_LINEAR) {
        v = u <= 0.0 ? 0.0 : u >= 1.0 ? 1.0 : u;
        du = (u > 0.0 && u < 1.0) ? 1.0 : 0.0;
    } else {
        v = cubic_step(u, &du);
    }
    *rate = du / (b - a);
    return v;
}

double tm_command_level(const tm_command *c, double t, double *rate)
{
    double r1, r2;
    double up = edge(c->shape, t, c->t_on, c->t_full, &r1);
    double down = isfinite(c->t_hold_end) ? edge(c->shape, t, c->t_hold_end, c->t_off, &r2) : (r2 = 0.0);
    if (rate)
        *rate = r1 - r2;
    return up - down;
}

void tm_trial_setup_free(tm_trial_setup *s)
{
    if (!s)
        return;
    tm_field_plan_free(s->plan);
    free(s);
}

const tm_maneuver *tm_trial_setup_maneuver(const tm_trial_setup *s) { return &s->man; }
const char *tm_trial_setup_vehicle_name(const tm_trial_setup *s) { return s->vehicle_name; }
uint64_t tm_trial_setup_seed(const tm_trial_setup *s) { return s->seed; }

/* Parse the vehicle parameters of the model's table from [vehicle]. */
static void parse_vehicle(parse_ctx *pc, const tm_vehicle_ops *ops, void *params)
{
    size_t n = 0;
    const tm_param_def *d = ops->param_table(&n);
    for (size_t i = 0; i < n && pc->st == TM_OK; i++) {
        double *v = (double *)((char *)params + d[i].offset);
        get_num(pc, "vehicle", d[i].key, d[i].lo, d[i].hi, d[i].unit, v);
    }
}

static void parse_soil(parse_ctx *pc, tm_soil *soil)
{
    static const char *const soils[] = {"sandy_loam", "clayey_soil", "custom", NULL};
    const char *name = get_word(pc, "ground", "soil", "sandy_loam", soils);
    if (pc->st != TM_OK)
        return;
    if (strcmp(name, "custom") != 0)
        tm_soil_preset(name, soil);
    else {
        tm_soil_preset("sandy_loam", soil); /* unloading values; the rest must be given */
        snprintf(soil->name, sizeof soil->name, "custom");
        static const char *const need[] = {"n", "kc", "kphi", "c", "phi_deg", "K"};
        for (size_t i = 0; i < 6; i++)
            if (!tm_config_get(pc->cfg, "ground", need[i], NULL)) {
                const char *where = NULL;
                tm_config_get(pc->cfg, "ground", "soil", &where);
                pc->st = tm_error_set(pc->err, TM_EINVAL, "%s: [ground] soil = custom needs %s (and n, kc, kphi, c, phi_deg, K)",
                                      where, need[i]);
                return;
            }
    }
    double phi_deg = soil->phi * 180.0 / M_PI;
    get_pos(pc, "ground", "n", 5.0, "-", &soil->n);
    get_num(pc, "ground", "kc", -1e9, 1e9, "N/m^(n+1)", &soil->kc);
    get_num(pc, "ground", "kphi", 0.0, 1e12, "N/m^(n+2)", &soil->kphi);
    get_num(pc, "ground", "c", 0.0, 1e7, "Pa", &soil->c);
    get_num(pc, "ground", "phi_deg", 0.0, 89.0, "deg", &phi_deg);
    get_pos(pc, "ground", "K", 10.0, "m", &soil->K);
    get_num(pc, "ground", "k0", 0.0, 1e12, "Pa/m", &soil->k0);
    get_num(pc, "ground", "Au", 0.0, 1e15, "Pa/m^2", &soil->Au);
    soil->phi = phi_deg * M_PI / 180.0;
}

/* Commands of the manoeuvre (the vehicle's own mapping) with the kinematic radius and yaw
 * rate; the error message is prefixed with the manoeuvre. */
static tm_status derive(const tm_vehicle_ops *ops, const void *params, const tm_maneuver *man,
                        tm_command *cmd, tm_error *err)
{
    memset(cmd, 0, sizeof *cmd);
    cmd->speed = man->speed;
    cmd->t_hold_end = cmd->t_off = INFINITY;
    cmd->kin_radius = INFINITY;
    return ops->command(params, man, cmd, err);
}

/* ramp_steer: a kinematic path with curvature level(t) / R over the run, to size the road
 * (the reference point's largest forward and lateral excursion, to one side). */
static void ramp_path(const tm_command *c, double v, double t_end, double *xmax, double *ymax)
{
    double x = 0.0, y = 0.0, h = 0.0, dt = 0.01;
    *xmax = *ymax = 0.0;
    for (double t = 0.0; t < t_end; t += dt) {
        double k = isfinite(c->kin_radius) && c->kin_radius > 0 ? tm_command_level(c, t, NULL) / c->kin_radius : 0.0;
        x += v * cos(h) * dt;
        y += v * sin(h) * dt;
        h += v * k * dt;
        *xmax = fmax(*xmax, fabs(x));
        *ymax = fmax(*ymax, fabs(y));
    }
}

tm_status tm_trial_setup_create(const tm_config *cfg, tm_trial_setup **out, tm_error *err)
{
    *out = NULL;
    tm_trial_setup *s = calloc(1, sizeof *s);
    if (!s)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    parse_ctx pc = {cfg, err, TM_OK};

    /* vehicle model first: its table names the valid [vehicle] keys */
    const char *mname = tm_config_get(cfg, "vehicle", "model", NULL);
    s->ops = tm_vehicle_find(mname ? mname : "tractor");
    if (!s->ops) {
        const char *where = NULL;
        tm_config_get(cfg, "vehicle", "model", &where);
        tm_error_set(err, TM_EINVAL, "%s: [vehicle] model = '%s' is not a known model: use one of %s", where,
                     mname, tm_vehicle_names());
        tm_trial_setup_free(s);
        return TM_EINVAL;
    }
    snprintf(s->vehicle_name, sizeof s->vehicle_name, "%s", s->ops->name);
    if (s->ops->params_size > sizeof s->params) {
        tm_error_set(err, TM_EINTERNAL, "model %s: parameter block too large", s->ops->name);
        tm_trial_setup_free(s);
        return TM_EINTERNAL;
    }
    tm_status st = check_keys(cfg, s->ops, err);
    if (st != TM_OK) {
        tm_trial_setup_free(s);
        return st;
    }
    s->ops->defaults(s->params);
    parse_vehicle(&pc, s->ops, s->params);
    if (pc.st == TM_OK && s->ops->configure)
        pc.st = s->ops->configure(s->params, cfg, err);
    if (pc.st == TM_OK)
        pc.st = s->ops->prepare(s->params, err);
    s->extra_names = s->ops->columns ? s->ops->columns(s->params, &s->n_extra) : NULL;
    if (!s->extra_names || s->n_extra > TM_EXTRA_MAX)
        s->n_extra = 0;

    /* [road] */
    tm_road_spec_init(&s->road);
    s->length = 40.0;
    s->width = 6.0;
    s->dx = 0.1;
    s->dy = 0.1;
    double seed = 1;
    if (pc.st == TM_OK) {
        const char *where = NULL;
        const char *cls = tm_config_get(cfg, "road", "class", &where);
        if (cls && (strlen(cls) != 1 || tm_iso8608_class(cls[0], &s->road.gd0, NULL, NULL) != TM_OK))
            pc.st = tm_error_set(err, TM_EINVAL, "%s: [road] class = '%s' is not an ISO 8608 class: use one of A B C D E F G H", where, cls);
        if (!cls)
            tm_iso8608_class('B', &s->road.gd0, NULL, NULL);
        if (cls && tm_config_get(cfg, "road", "gd0", NULL) && pc.st == TM_OK)
            pc.st = tm_error_set(err, TM_EINVAL, "%s: give [road] class or gd0, not both", where);
    }
    get_pos(&pc, "road", "gd0", 10.0, "m^3", &s->road.gd0);
    get_num(&pc, "road", "waviness", 0.01, 10.0, "-", &s->road.waviness);
    if (pc.st == TM_OK) {
        const char *where = NULL;
        const char *band = tm_config_get(cfg, "road", "band", &where);
        if (band) {
            double a, b;
            char tail;
            if (sscanf(band, "%lf:%lf%c", &a, &b, &tail) != 2 || !(a > 0) || !(b > a))
                pc.st = tm_error_set(err, TM_EINVAL, "%s: [road] band = '%s' is not N1:N2 with 0 < N1 < N2 (cycles/m)", where, band);
            else {
                s->road.n1 = a;
                s->road.n2 = b;
            }
        }
    }
    get_pos(&pc, "road", "length", 1e5, "m", &s->length);
    get_pos(&pc, "road", "width", 1e4, "m", &s->width);
    get_pos(&pc, "road", "dx", 10.0, "m", &s->dx);
    get_pos(&pc, "road", "dy", 10.0, "m", &s->dy);
    get_num(&pc, "road", "seed", 0.0, 9007199254740992.0, "-", &seed);
    s->seed = (uint64_t)seed;

    /* [ground] */
    static const char *const models[] = {"rigid", "soft", NULL};
    const char *gm = get_word(&pc, "ground", "model", "rigid", models);
    s->rigid.mu = 0.7;   /* [T] Table 2 maximum friction coefficient */
    s->rigid.K = 0.005;  /* assumed: shear deformation of a rubber track pad on hard ground */
    if (pc.st == TM_OK && !strcmp(gm, "rigid")) {
        s->ground = &tm_ground_rigid_ops;
        get_num(&pc, "ground", "mu", 0.0, 5.0, "-", &s->rigid.mu);
        get_pos(&pc, "ground", "K", 10.0, "m", &s->rigid.K);
    } else if (pc.st == TM_OK) {
        s->ground = &tm_ground_soil_ops;
        parse_soil(&pc, &s->soil);
    }

    /* [maneuver] */
    s->man.type = TM_MANEUVER_STRAIGHT;
    s->man.speed = 1.5;
    s->man.distance = 20.0;
    s->man.turns = 2.0;
    s->man.direction = 1;
    s->man.start_x = -1.0; /* automatic */
    s->man.step_start = s->man.step_end = NAN;
    s->man.speed_ratio = 0.5;
    s->man.sw_angle = 70.0 * M_PI / 180.0;
    s->man.sw_rate = 70.0 * M_PI / 180.0;
    s->man.hold_time = 1.0;
    s->man.steer_start = 1.0;
    s->man.settle_time = 2.0;
    const char *mtype = get_word(&pc, "maneuver", "type", "straight", MANEUVERS);
    for (int i = 0; MANEUVERS[i]; i++)
        if (!strcmp(mtype, MANEUVERS[i]))
            s->man.type = (tm_maneuver_type)i;
    if (s->man.type == TM_MANEUVER_RAMP_STEER)
        s->man.speed = 50.0 / 3.6; /* SPEC §3.4 / issue #6: 50 km/h */
    get_pos(&pc, "maneuver", "speed", 60.0, "m/s", &s->man.speed);
    get_pos(&pc, "maneuver", "distance", 1e5, "m", &s->man.distance);
    get_pos(&pc, "maneuver", "turns", 20.0, "turns", &s->man.turns);
    double hd = 0.0;
    get_num(&pc, "maneuver", "initial_heading_deg", -30.0, 30.0, "deg", &hd);
    s->man.initial_heading = hd * M_PI / 180.0;
    get_num(&pc, "maneuver", "lateral_offset", -5.0, 5.0, "m", &s->man.lateral_offset);
    static const char *const dirs[] = {"left", "right", NULL};
    const char *dir = get_word(&pc, "maneuver", "direction", "left", dirs);
    s->man.direction = !strcmp(dir, "right") ? -1 : 1;
    get_num(&pc, "maneuver", "start_x", 0.0, 1e5, "m", &s->man.start_x);
    get_num(&pc, "maneuver", "ramp_time", 0.0, 60.0, "s", &s->man.ramp_time);
    get_num(&pc, "maneuver", "step_start", 0.0, 60.0, "s", &s->man.step_start);
    get_num(&pc, "maneuver", "step_end", 0.0, 120.0, "s", &s->man.step_end);
    if (pc.st == TM_OK && isfinite(s->man.step_start) != isfinite(s->man.step_end))
        pc.st = tm_error_set(err, TM_EINVAL, "[maneuver] step_start and step_end go together: give both or neither");
    if (pc.st == TM_OK && isfinite(s->man.step_start) && !(s->man.step_end >= s->man.step_start)) {
        const char *wh = NULL;
        tm_config_get(cfg, "maneuver", "step_end", &wh);
        pc.st = tm_error_set(err, TM_EINVAL, "%s: [maneuver] step_end = %g s is out of range: it must be >= step_start = %g s",
                             wh, s->man.step_end, s->man.step_start);
    }
    for (size_t i = 0; i < sizeof MAN_KEYS / sizeof MAN_KEYS[0]; i++) {
        const man_key *mk = &MAN_KEYS[i];
        double *f = (double *)((char *)&s->man + mk->offset), shown = *f / mk->scale;
        if (mk->positive)
            get_pos(&pc, "maneuver", mk->key, mk->hi, mk->unit, &shown);
        else
            get_num(&pc, "maneuver", mk->key, mk->lo, mk->hi, mk->unit, &shown);
        *f = shown * mk->scale;
    }
    double swr = s->man.sw_rate * 180.0 / M_PI;
    get_pos(&pc, "maneuver", "sw_rate_degps", 3000.0, "deg/s", &swr);
    s->man.sw_rate = swr * M_PI / 180.0;
    get_num(&pc, "maneuver", "hold_time", 0.0, 600.0, "s", &s->man.hold_time);
    get_num(&pc, "maneuver", "steer_start", 0.0, 600.0, "s", &s->man.steer_start);
    get_num(&pc, "maneuver", "settle_time", 0.0, 600.0, "s", &s->man.settle_time);
    if (pc.st == TM_OK && s->man.turns > TM_MAX_HALF_TURNS / 2 - 1) {
        const char *where = NULL;
        tm_config_get(cfg, "maneuver", "turns", &where);
        pc.st = tm_error_set(err, TM_EINVAL, "%s: [maneuver] turns = %g is out of range: valid range (0, %d]",
                             where ? where : "[maneuver]", s->man.turns, TM_MAX_HALF_TURNS / 2 - 1);
    }

    /* [solver] */
    s->solver.rtol = 1e-6;
    s->solver.atol = 5e-6;
    s->solver.bdf = 1;
    s->solver.max_time = 0.0;
    s->solver.output_dt = 1.0 / 250.0;
    s->solver.max_steps = 20000;
    get_pos(&pc, "solver", "rtol", 1e-2, "-", &s->solver.rtol);
    get_pos(&pc, "solver", "atol", 1.0, "-", &s->solver.atol);
    static const char *const methods[] = {"bdf", "adams", NULL};
    const char *meth = get_word(&pc, "solver", "method", "bdf", methods);
    s->solver.bdf = strcmp(meth, "adams") != 0;
    get_num(&pc, "solver", "max_time", 0.0, 1e6, "s", &s->solver.max_time);
    double hz = 250.0;
    get_num(&pc, "solver", "output_hz", 250.0, 1e5, "Hz", &hz);
    s->solver.output_dt = 1.0 / hz;
    double ms = (double)s->solver.max_steps;
    get_num(&pc, "solver", "max_steps", 100.0, 1e9, "steps", &ms);
    s->solver.max_steps = (long)ms;

    if (pc.st != TM_OK) {
        tm_trial_setup_free(s);
        return pc.st;
    }

    /* commands and geometry checks */
    if (derive(s->ops, s->params, &s->man, &s->cmd, err) != TM_OK) {
        tm_trial_setup_free(s);
        return TM_EINVAL;
    }
    const char *mt = MANEUVERS[s->man.type];
    double front, rear, hw;
    s->ops->extent(s->params, &front, &rear, &hw);
    double need_len, need_w;
    if (s->man.type == TM_MANEUVER_STRAIGHT) {
        if (s->man.start_x < 0.0)
            s->man.start_x = rear + 0.5;
        s->x0 = s->man.start_x;
        s->y0 = s->man.lateral_offset;
        need_len = s->x0 + s->man.distance + front + 1.0;
        need_w = 2.0 * (fabs(s->man.lateral_offset) + hw + 0.05 * s->man.distance + 0.5);
    } else if (s->man.type == TM_MANEUVER_RAMP_STEER) {
        s->t_end = (isfinite(s->cmd.t_off) ? s->cmd.t_off : s->cmd.t_full) + s->man.settle_time;
        double xm, ym;
        ramp_path(&s->cmd, s->man.speed, s->t_end, &xm, &ym);
        double margin = 0.15 * ym + hw + 1.0; /* the tyres' slip widens the kinematic path */
        if (s->man.start_x < 0.0)
            s->man.start_x = rear + 0.5;
        s->x0 = s->man.start_x;
        s->y0 = -s->man.direction * 0.5 * ym; /* the path's lateral span centred on the road */
        need_len = s->x0 + xm + front + 1.0;
        need_w = ym + 2.0 * margin;
    } else {
        double R = s->cmd.kin_radius;
        double reach = R + fmax(front, fmax(rear, hw)) + 1.0;
        if (s->man.start_x < 0.0)
            s->man.start_x = reach;
        s->x0 = s->man.start_x;
        s->y0 = -s->man.direction * R; /* the circle is centred on the road's centre line */
        need_len = s->x0 + reach;
        need_w = 2.0 * reach;
    }
    const char *where = NULL;
    if (s->length < need_len) {
        tm_config_get(cfg, "road", "length", &where);
        tm_error_set(err, TM_EINVAL, "%s: [road] length = %g m is too short for the manoeuvre (%s): it needs at least %.1f m",
                     where ? where : "[road]", s->length, mt, need_len);
        tm_trial_setup_free(s);
        return TM_EINVAL;
    }
    if (s->width < need_w) {
        tm_config_get(cfg, "road", "width", &where);
        tm_error_set(err, TM_EINVAL, "%s: [road] width = %g m is too narrow for the manoeuvre (%s): it needs at least %.1f m",
                     where ? where : "[road]", s->width, mt, need_w);
        tm_trial_setup_free(s);
        return TM_EINVAL;
    }
    if (s->solver.max_time <= 0.0) {
        double t_cmd = s->cmd.t_full > 0.0 ? s->cmd.t_full : 0.0;
        double tt;
        if (s->man.type == TM_MANEUVER_STRAIGHT)
            tt = 3.0 * s->man.distance / s->man.speed;
        else if (s->man.type == TM_MANEUVER_RAMP_STEER)
            tt = s->t_end;
        else
            tt = 3.0 * 2.0 * M_PI * (s->man.turns + 0.3) / fmax(fabs(s->cmd.kin_yaw_rate), 1e-3);
        s->solver.max_time = tt + 10.0 + t_cmd;
    }

    s->nx = (size_t)floor(s->length / s->dx + 1e-9) + 1;
    s->ny = (size_t)floor(s->width / s->dy + 1e-9) + 1;
    tm_error e2;
    st = tm_field_plan_create(&s->road, s->nx, s->ny, s->dx, s->dy, &s->plan, &e2);
    if (st != TM_OK) {
        tm_error_set(err, st, "[road]: %s", e2.message);
        tm_trial_setup_free(s);
        return st;
    }
    *out = s;
    return TM_OK;
}

/* ================================================================ work */

typedef struct sample {
    double t, x, y, fx, fy, speed, seat, slip_l, slip_r, tq_l, tq_r, sink, heading;
    double yaw, drive_l, drive_r, tread, steer_moment, p_l, p_r;
    double lat_acc, alpha_max, fy_max, mz_max, rack, swt;
} sample;

struct tm_trial_work {
    const tm_trial_setup *setup;
    /* this worker's copies of the values a Monte Carlo trial may change */
    double params[MAX_PARAMS_BYTES / sizeof(double)];
    tm_maneuver man;
    tm_soil soil;
    tm_rigid_ground rigid;
    double road_scale;          /* sqrt(gd0 / gd0 of the plan) */
    SUNContext ctx;
    N_Vector y, yd;
    void *cvode;
    SUNMatrix A;
    SUNLinearSolver LS;
    SUNNonlinearSolver NLS;
    tm_field_work *fw;
    double *z;
    tm_grid grid;
    tm_env env;
    sample *smp;
    size_t nsmp, capsmp;
    double *buf;     /* scratch for metric arrays */
    size_t capbuf;
    char cv_msg[256];
};

/* CVODE's error handler: keep the message for the trial result, never print. */
static void cv_err(int code, const char *module, const char *function, char *msg, void *user)
{
    (void)code;
    tm_trial_work *w = user;
    snprintf(w->cv_msg, sizeof w->cv_msg, "%s/%s: %s", module, function, msg);
}

static int cv_rhs(realtype t, N_Vector y, N_Vector yd, void *user)
{
    tm_trial_work *w = user;
    const tm_trial_setup *s = w->setup;
    int r = s->ops->rhs(w->params, &w->env, t, N_VGetArrayPointer(y), N_VGetArrayPointer(yd));
    return r ? 1 : 0;
}

static int cv_root(realtype t, N_Vector yv, realtype *g, void *user)
{
    tm_trial_work *w = user;
    const double *y = N_VGetArrayPointer(yv);
    if (w->man.type == TM_MANEUVER_STRAIGHT)
        g[0] = (y[0] - w->env.x0) - w->man.distance;
    else if (w->man.type == TM_MANEUVER_RAMP_STEER)
        g[0] = t - w->setup->t_end;
    else
        g[0] = w->man.direction * (y[2] - w->env.heading0) - 2.0 * M_PI * (w->man.turns + 0.3);
    return 0;
}

void tm_trial_work_free(tm_trial_work *w)
{
    if (!w)
        return;
    if (w->cvode)
        CVodeFree(&w->cvode);
    if (w->LS)
        SUNLinSolFree(w->LS);
    if (w->NLS)
        SUNNonlinSolFree(w->NLS);
    if (w->A)
        SUNMatDestroy(w->A);
    if (w->y)
        N_VDestroy(w->y);
    if (w->yd)
        N_VDestroy(w->yd);
    if (w->ctx)
        SUNContext_Free(&w->ctx);
    tm_field_work_free(w->fw);
    free(w->z);
    free(w->smp);
    free(w->buf);
    free(w);
}

tm_status tm_trial_work_create(const tm_trial_setup *s, tm_trial_work **out, tm_error *err)
{
    *out = NULL;
    tm_trial_work *w = calloc(1, sizeof *w);
    if (!w)
        return tm_error_set(err, TM_ENOMEM, "out of memory");
    w->setup = s;
    size_t n = s->ops->state_size(s->params);
    if (SUNContext_Create(NULL, &w->ctx) != 0)
        goto fail;
    w->y = N_VNew_Serial((sunindextype)n, w->ctx);
    w->yd = N_VNew_Serial((sunindextype)n, w->ctx);
    if (!w->y || !w->yd)
        goto fail;
    N_VConst(0.0, w->y);
    w->cvode = CVodeCreate(s->solver.bdf ? CV_BDF : CV_ADAMS, w->ctx);
    if (!w->cvode || CVodeInit(w->cvode, cv_rhs, 0.0, w->y) != CV_SUCCESS)
        goto fail;
    CVodeSetErrHandlerFn(w->cvode, cv_err, w);
    CVodeSetUserData(w->cvode, w);
    if (CVodeSStolerances(w->cvode, s->solver.rtol, s->solver.atol) != CV_SUCCESS)
        goto fail;
    CVodeSetMaxNumSteps(w->cvode, s->solver.max_steps);
    if (s->solver.bdf) {
        w->A = SUNDenseMatrix((sunindextype)n, (sunindextype)n, w->ctx);
        w->LS = w->A ? SUNLinSol_Dense(w->y, w->A, w->ctx) : NULL;
        if (!w->LS || CVodeSetLinearSolver(w->cvode, w->LS, w->A) != CV_SUCCESS)
            goto fail;
    } else {
        w->NLS = SUNNonlinSol_FixedPoint(w->y, 0, w->ctx);
        if (!w->NLS || CVodeSetNonlinearSolver(w->cvode, w->NLS) != CV_SUCCESS)
            goto fail;
    }
    if (CVodeRootInit(w->cvode, 1, cv_root) != CV_SUCCESS)
        goto fail;
    if (tm_field_work_create(s->plan, &w->fw, err) != TM_OK) {
        tm_trial_work_free(w);
        return TM_ENOMEM;
    }
    w->z = malloc(s->nx * s->ny * sizeof *w->z);
    if (!w->z)
        goto fail;
    w->grid = (tm_grid){s->nx, s->ny, s->dx, s->dy, 0.0, -(double)(s->ny - 1) * s->dy / 2.0, w->z};
    w->env.road = &w->grid;
    w->env.ground = s->ground;
    w->env.ground_params = s->ground == &tm_ground_rigid_ops ? (const void *)&w->rigid : (const void *)&w->soil;
    w->env.gravity = 9.81;
    tm_trial_work_reset(w);
    *out = w;
    return TM_OK;
fail:
    tm_trial_work_free(w);
    return tm_error_set(err, TM_ENOMEM, "cannot create the CVODE solver workspace");
}

const tm_grid *tm_trial_work_road(const tm_trial_work *w) { return &w->grid; }
const tm_road_spec *tm_trial_setup_road(const tm_trial_setup *s) { return &s->road; }

void tm_trial_work_reset(tm_trial_work *w)
{
    const tm_trial_setup *s = w->setup;
    memcpy(w->params, s->params, sizeof w->params);
    w->man = s->man;
    w->soil = s->soil;
    w->rigid = s->rigid;
    w->road_scale = 1.0;
    w->env.cmd = s->cmd;
    w->env.x0 = s->x0;
    w->env.y0 = s->y0;
    w->env.heading0 = s->man.type == TM_MANEUVER_STRAIGHT ? s->man.initial_heading : 0.0;
}

tm_status tm_trial_work_set(tm_trial_work *w, const char *section, const char *key, double v,
                            tm_error *err)
{
    const tm_trial_setup *s = w->setup;
    if (!isfinite(v))
        return tm_error_set(err, TM_EINVAL, "[%s] %s = %g is not a finite number", section, key, v);
    if (!strcmp(section, "vehicle")) {
        size_t n = 0;
        const tm_param_def *d = s->ops->param_table(&n);
        for (size_t i = 0; i < n; i++)
            if (!strcmp(d[i].key, key)) {
                if (v < d[i].lo || v > d[i].hi)
                    return tm_error_set(err, TM_EINVAL, "[vehicle] %s = %g %s is out of range: valid range [%g, %g] %s",
                                        key, v, d[i].unit, d[i].lo, d[i].hi, d[i].unit);
                *(double *)((char *)w->params + d[i].offset) = v;
                tm_status st = s->ops->prepare(w->params, err);
                if (st != TM_OK)
                    return st;
                return derive(s->ops, w->params, &w->man, &w->env.cmd, err);
            }
    } else if (!strcmp(section, "maneuver")) {
        if (!strcmp(key, "initial_heading_deg")) {
            if (fabs(v) > 30.0)
                return tm_error_set(err, TM_EINVAL, "[maneuver] initial_heading_deg = %g deg is out of range: valid range [-30, 30] deg", v);
            w->man.initial_heading = v * M_PI / 180.0;
            if (w->man.type == TM_MANEUVER_STRAIGHT)
                w->env.heading0 = w->man.initial_heading;
            return TM_OK;
        }
        if (!strcmp(key, "lateral_offset")) {
            if (fabs(v) > 5.0)
                return tm_error_set(err, TM_EINVAL, "[maneuver] lateral_offset = %g m is out of range: valid range [-5, 5] m", v);
            w->env.y0 += v - w->man.lateral_offset;
            w->man.lateral_offset = v;
            return TM_OK;
        }
        for (size_t i = 0; i < sizeof MAN_KEYS / sizeof MAN_KEYS[0]; i++) {
            const man_key *mk = &MAN_KEYS[i];
            if (strcmp(key, mk->key) != 0)
                continue;
            if (v < mk->lo || v > mk->hi || (mk->positive && !(v > 0.0)))
                return tm_error_set(err, TM_EINVAL, "[maneuver] %s = %g is out of range: valid range [%g, %g]%s", key, v,
                                    mk->lo, mk->hi, mk->positive ? " (> 0)" : "");
            *(double *)((char *)&w->man + mk->offset) = v * mk->scale;
            return derive(s->ops, w->params, &w->man, &w->env.cmd, err);
        }
        if (!strcmp(key, "speed")) {
            if (!(v > 0.0) || v > 60.0)
                return tm_error_set(err, TM_EINVAL, "[maneuver] speed = %g m/s is out of range: it must be > 0 (at most 60)", v);
            w->man.speed = v;
            return derive(s->ops, w->params, &w->man, &w->env.cmd, err);
        }
    } else if (!strcmp(section, "ground")) {
        double *t = NULL, lo = 0.0, hi = 1e15;
        double deg = 0.0;
        if (s->ground == &tm_ground_rigid_ops) {
            if (!strcmp(key, "mu")) { t = &w->rigid.mu; hi = 5.0; }
            else if (!strcmp(key, "K")) { t = &w->rigid.K; lo = 1e-6; hi = 10.0; }
        } else {
            if (!strcmp(key, "n")) { t = &w->soil.n; lo = 0.01; hi = 5.0; }
            else if (!strcmp(key, "kc")) { t = &w->soil.kc; lo = -1e9; hi = 1e9; }
            else if (!strcmp(key, "kphi")) { t = &w->soil.kphi; hi = 1e12; }
            else if (!strcmp(key, "c")) { t = &w->soil.c; hi = 1e7; }
            else if (!strcmp(key, "phi_deg")) { t = &deg; hi = 89.0; }
            else if (!strcmp(key, "K")) { t = &w->soil.K; lo = 1e-6; hi = 10.0; }
            else if (!strcmp(key, "k0")) { t = &w->soil.k0; hi = 1e12; }
            else if (!strcmp(key, "Au")) { t = &w->soil.Au; }
        }
        if (t) {
            if (v < lo || v > hi)
                return tm_error_set(err, TM_EINVAL, "[ground] %s = %g is out of range: valid range [%g, %g]", key, v, lo, hi);
            *t = v;
            if (t == &deg)
                w->soil.phi = v * M_PI / 180.0;
            return TM_OK;
        }
    } else if (!strcmp(section, "road") && !strcmp(key, "gd0")) {
        /* the field is linear in the amplitudes: a new Gd(n0) rescales it by sqrt(ratio) */
        if (!(v > 0.0) || v > 10.0)
            return tm_error_set(err, TM_EINVAL, "[road] gd0 = %g m^3 is out of range: it must be > 0 (at most 10)", v);
        w->road_scale = sqrt(v / s->road.gd0);
        return TM_OK;
    }
    return tm_error_set(err, TM_EINVAL, "[%s] %s cannot vary per trial: random values are allowed for [vehicle] "
                        "parameters, [maneuver] initial_heading_deg, lateral_offset, speed, speed_ratio, "
                        "drive_omega and sw_angle_deg, [ground] "
                        "friction and soil values and [road] gd0", section, key);
}

/* ================================================================ metrics */

static const tm_metric_def METRIC_DEFS[TM_M_COUNT] = {
    {"offset_front_m", "m", "lateral offset of the front reference point from the marked line at the end"},
    {"offset_rear_m", "m", "lateral offset of the rear reference point from the marked line at the end"},
    {"deviation_front_pct", "%", "front offset per distance driven"},
    {"deviation_rear_pct", "%", "rear offset per distance driven"},
    {"speed_max_mps", "m/s", "largest forward speed"},
    {"speed_min_mps", "m/s", "smallest forward speed"},
    {"speed_mean_mps", "m/s", "mean forward speed"},
    {"speed_std_mps", "m/s", "standard deviation of the forward speed"},
    {"radius_mean_m", "m", "mean half-turn radius (peak to trough of the relative position / 2)"},
    {"radius_fit_m", "m", "radius of the least-squares circle through the steady path"},
    {"lateral_drift_mean_m", "m", "mean shift of the turning circle between successive turns"},
    {"slip_inner", "-", "longitudinal slip of the inner side"},
    {"slip_outer", "-", "longitudinal slip of the outer side"},
    {"torque_inner_Nm", "N m", "mean drive torque of the inner side"},
    {"torque_outer_Nm", "N m", "mean drive torque of the outer side"},
    {"slip_left", "-", "longitudinal slip of the left side"},
    {"slip_right", "-", "longitudinal slip of the right side"},
    {"torque_left_Nm", "N m", "mean drive torque of the left side"},
    {"torque_right_Nm", "N m", "mean drive torque of the right side"},
    {"sinkage_mean_m", "m", "mean sinkage of the contact elements"},
    {"awz_rms_mps2", "m/s^2", "ISO 2631-1 Wk-weighted RMS seat acceleration"},
    {"distance_m", "m", "path length of the reference point"},
    {"time_s", "s", "duration of the run"},
    {"yaw_rate_mean_radps", "rad/s", "mean yaw rate in the steady window"},
    {"steering_moment_Nm", "N m", "steering resistance moment of the lateral ground forces"},
    {"pivot_time_360_s", "s", "time for 360 deg of heading once the drive is at full input"},
    {"pressure_left_Pa", "Pa", "mean hydrostatic pressure difference of the left side"},
    {"pressure_right_Pa", "Pa", "mean hydrostatic pressure difference of the right side"},
    {"pressure_inner_Pa", "Pa", "mean hydrostatic pressure difference of the inner side"},
    {"pressure_outer_Pa", "Pa", "mean hydrostatic pressure difference of the outer side"},
    {"yaw_rate_max_radps", "rad/s", "largest |yaw rate|"},
    {"lat_acc_max_mps2", "m/s^2", "largest |lateral acceleration|"},
    {"slip_angle_max_rad", "rad", "largest |tyre slip angle|"},
    {"fy_max_N", "N", "largest |tyre lateral force|"},
    {"mz_max_Nm", "N m", "largest |tyre aligning torque|"},
    {"rack_force_max_N", "N", "largest |steering rack force|"},
    {"sw_torque_max_Nm", "N m", "largest |steering-wheel torque|"}};

const char *tm_metric_name(int i)
{
    return i >= 0 && i < TM_M_COUNT ? METRIC_DEFS[i].name : NULL;
}

static const char *const TRAJ[TM_TRAJ_COLUMNS] = {
    "t_s", "x_m", "y_m", "heading_rad", "speed_mps", "front_x_m", "front_y_m", "rear_x_m",
    "rear_y_m", "articulation_rad", "steer_rad", "load_left_N", "load_right_N", "load_front_N",
    "slip_left", "slip_right", "torque_left_Nm", "torque_right_Nm", "sinkage_m", "seat_acc_mps2"};

const char *tm_traj_column(int i)
{
    return i >= 0 && i < TM_TRAJ_COLUMNS ? TRAJ[i] : NULL;
}

size_t tm_trial_setup_ncolumns(const tm_trial_setup *s) { return TM_TRAJ_COLUMNS + s->n_extra; }

const char *tm_trial_setup_column(const tm_trial_setup *s, size_t i)
{
    if (i < TM_TRAJ_COLUMNS)
        return TRAJ[i];
    return i < TM_TRAJ_COLUMNS + s->n_extra ? s->extra_names[i - TM_TRAJ_COLUMNS] : NULL;
}

size_t tm_trial_setup_metrics(const tm_trial_setup *s, int *ids, size_t max)
{
    static const int straight[] = {
        TM_M_OFFSET_FRONT, TM_M_OFFSET_REAR, TM_M_DEV_FRONT, TM_M_DEV_REAR, TM_M_SPEED_MAX,
        TM_M_SPEED_MIN, TM_M_SPEED_MEAN, TM_M_SPEED_STD, TM_M_SLIP_LEFT, TM_M_SLIP_RIGHT,
        TM_M_TORQUE_LEFT, TM_M_TORQUE_RIGHT, TM_M_SINKAGE_MEAN, TM_M_AWZ, TM_M_DISTANCE, TM_M_TIME,
        TM_M_PRESSURE_LEFT, TM_M_PRESSURE_RIGHT, -1};
    static const int turn[] = {
        TM_M_RADIUS_MEAN, TM_M_RADIUS_FIT, TM_M_DRIFT_MEAN, TM_M_SLIP_INNER, TM_M_SLIP_OUTER,
        TM_M_TORQUE_INNER, TM_M_TORQUE_OUTER, TM_M_SPEED_MAX, TM_M_SPEED_MIN, TM_M_SPEED_MEAN,
        TM_M_SPEED_STD, TM_M_SINKAGE_MEAN, TM_M_AWZ, TM_M_DISTANCE, TM_M_TIME,
        TM_M_YAW_RATE_MEAN, TM_M_STEER_MOMENT, TM_M_PIVOT_TIME_360, TM_M_PRESSURE_LEFT,
        TM_M_PRESSURE_RIGHT, TM_M_PRESSURE_INNER, TM_M_PRESSURE_OUTER, -1};
    static const int ramp[] = {
        TM_M_SPEED_MAX, TM_M_SPEED_MIN, TM_M_SPEED_MEAN, TM_M_SPEED_STD, TM_M_AWZ,
        TM_M_DISTANCE, TM_M_TIME, TM_M_YAW_RATE_MAX, TM_M_LAT_ACC_MAX, TM_M_SLIP_ANGLE_MAX,
        TM_M_FY_MAX, TM_M_MZ_MAX, TM_M_RACK_FORCE_MAX, TM_M_SW_TORQUE_MAX, -1};
    const int *list = s->man.type == TM_MANEUVER_STRAIGHT ? straight
                      : s->man.type == TM_MANEUVER_RAMP_STEER ? ramp : turn;
    unsigned f = s->ops->features;
    size_t n = 0;
    for (size_t i = 0; list[i] >= 0 && n < max; i++) {
        int id = list[i];
        if ((id == TM_M_AWZ || id == TM_M_SINKAGE_MEAN) && !(f & TM_VF_RIDE))
            continue;
        if ((id == TM_M_STEER_MOMENT || id == TM_M_YAW_RATE_MEAN) && !(f & TM_VF_SKID))
            continue;
        if (id == TM_M_PIVOT_TIME_360 && s->man.type != TM_MANEUVER_PIVOT)
            continue;
        /* skid steering: the braked inner side of unilateral steering has no slip ratio
         * (its drive stands still, side_slip() is NaN); in pivot steering the reference
         * point (the chassis centre) barely moves, so half-turn extrema of its wandering
         * exist only by chance — both stay in the trial's result, not in every trial's list */
        if ((f & TM_VF_SKID) && s->man.type == TM_MANEUVER_UNILATERAL && id == TM_M_SLIP_INNER)
            continue;
        if ((f & TM_VF_SKID) && s->man.type == TM_MANEUVER_PIVOT &&
            (id == TM_M_RADIUS_MEAN || id == TM_M_DRIFT_MEAN))
            continue;
        if (id >= TM_M_PRESSURE_LEFT && id <= TM_M_PRESSURE_OUTER && !(f & TM_VF_HYDRO))
            continue;
        if (id >= TM_M_SLIP_ANGLE_MAX && id <= TM_M_SW_TORQUE_MAX && !(f & TM_VF_FRONT_STEER))
            continue;
        ids[n++] = id;
    }
    return n;
}

size_t tm_trial_setup_metric_count(const tm_trial_setup *s)
{
    int ids[TM_M_COUNT];
    return tm_trial_setup_metrics(s, ids, TM_M_COUNT);
}

const tm_metric_def *tm_trial_setup_metric(const tm_trial_setup *s, size_t i)
{
    int ids[TM_M_COUNT];
    size_t n = tm_trial_setup_metrics(s, ids, TM_M_COUNT);
    return i < n ? &METRIC_DEFS[ids[i]] : NULL;
}

double tm_trial_metric_value(const tm_trial_setup *s, const tm_trial_result *r, size_t i)
{
    int ids[TM_M_COUNT];
    size_t n = tm_trial_setup_metrics(s, ids, TM_M_COUNT);
    return i < n ? r->metric[ids[i]] : NAN;
}

double tm_trial_result_get(const tm_trial_setup *s, const tm_trial_result *r, const char *name)
{
    (void)s;
    for (int i = 0; i < TM_M_COUNT; i++)
        if (!strcmp(METRIC_DEFS[i].name, name))
            return r->metric[i];
    return NAN;
}

static double *scratch(tm_trial_work *w, size_t n)
{
    if (n > w->capbuf) {
        double *b = realloc(w->buf, 3 * n * sizeof *b);
        if (!b)
            return NULL;
        w->buf = b;
        w->capbuf = n;
    }
    return w->buf;
}

/* Mean of one sample field over samples [from, n), skipping NaN (fields that are only
 * evaluated at the 50 Hz contact samples). */
static void mean_of(const sample *s, size_t from, size_t n, size_t off, double *out)
{
    double sum = 0.0;
    size_t k = 0;
    for (size_t i = from; i < n; i++) {
        double v = *(const double *)((const char *)&s[i] + off);
        if (!isnan(v)) {
            sum += v;
            k++;
        }
    }
    *out = k ? sum / (double)k : NAN;
}

/* Largest |value| of one sample field over samples [0, n) (NaN fields skipped). */
static double max_abs_of(const sample *s, size_t n, size_t off)
{
    double m = NAN;
    for (size_t i = 0; i < n; i++) {
        double v = *(const double *)((const char *)&s[i] + off);
        if (!isnan(v) && !(fabs(v) <= m))
            m = fabs(v);
    }
    return m;
}

/* Slip of one side of a skid-steered vehicle over samples [from, n), SPEC §3.3:
 * delta = 1 - R_side / (r K) with R_side the side's turning radius and K the drive's
 * revolutions per chassis revolution; over the window both are integrals: the side's
 * actual path s = integral of (v - omega eta) dt (eta = +T/2 left, -T/2 right) against the
 * belt / rim path integral of r omega_s dt. NaN when the drive stands still. */
static double side_slip(const sample *sm, size_t from, size_t n, int left)
{
    double path = 0.0, belt = 0.0;
    for (size_t i = from + 1; i < n; i++) {
        double dt = sm[i].t - sm[i - 1].t;
        double eta0 = (left ? 0.5 : -0.5) * sm[i - 1].tread, eta1 = (left ? 0.5 : -0.5) * sm[i].tread;
        double u0 = sm[i - 1].speed - sm[i - 1].yaw * eta0, u1 = sm[i].speed - sm[i].yaw * eta1;
        double b0 = left ? sm[i - 1].drive_l : sm[i - 1].drive_r, b1 = left ? sm[i].drive_l : sm[i].drive_r;
        path += 0.5 * (u0 + u1) * dt;
        belt += 0.5 * (b0 + b1) * dt;
    }
    double tspan = sm[n - 1].t - sm[from].t;
    if (!(tspan > 0.0) || !(fabs(belt) > 1e-3 * tspan) || !isfinite(belt))
        return NAN;
    return 1.0 - path / belt;
}

/* Time for 360 deg of heading change once the drive input is at its full value. */
static double time_360(const sample *sm, size_t n, double t_full)
{
    size_t a = 0;
    while (a < n && sm[a].t < t_full)
        a++;
    if (a >= n)
        return NAN;
    double h0 = sm[a].heading;
    for (size_t i = a + 1; i < n; i++) {
        double d1 = fabs(sm[i].heading - h0), d0 = fabs(sm[i - 1].heading - h0);
        if (d1 >= 2.0 * M_PI) {
            double f = (2.0 * M_PI - d0) / (d1 - d0);
            return sm[i - 1].t + f * (sm[i].t - sm[i - 1].t) - sm[a].t;
        }
    }
    return NAN;
}

/* The vehicle's footprint (the extent rectangle about the reference point, turned with the
 * heading) must stay on the road grid: outside it the road is only its edge extended flat.
 * The set-up sizes the road for the nominal manoeuvre; a Monte Carlo draw (a radius, a
 * steering angle, a speed) or a sliding vehicle can still leave it. 0 when it stayed on. */
static int left_road(const tm_trial_work *w, char *msg, size_t len)
{
    const tm_trial_setup *s = w->setup;
    const tm_grid *g = &w->grid;
    double front, rear, hw;
    s->ops->extent(w->params, &front, &rear, &hw);
    double xlo = g->x0, xhi = g->x0 + (double)(g->nx - 1) * g->dx;
    double ylo = g->v0, yhi = g->v0 + (double)(g->ny - 1) * g->dy;
    for (size_t i = 0; i < w->nsmp; i++) {
        const sample *sm = &w->smp[i];
        double c = cos(sm->heading), sn = sin(sm->heading);
        for (int k = 0; k < 4; k++) {
            double u = k < 2 ? front : -rear, v = (k % 2) ? hw : -hw;
            double px = sm->x + u * c - v * sn, py = sm->y + u * sn + v * c;
            if (px < xlo || px > xhi || py < ylo || py > yhi) {
                snprintf(msg, len, "the vehicle left the road at t = %.2f s (a corner of its footprint at x = %.2f m, "
                         "y = %.2f m; the road spans x [%.2f, %.2f] m, y [%.2f, %.2f] m): make [road] length or width larger",
                         sm->t, px, py, xlo, xhi, ylo, yhi);
                return 1;
            }
        }
    }
    return 0;
}

static void compute_metrics(tm_trial_work *w, tm_trial_result *r)
{
    const tm_trial_setup *s = w->setup;
    const sample *sm = w->smp;
    size_t n = w->nsmp;
    double *m = r->metric;
    unsigned feat = s->ops->features;
    if (n < 2)
        return;
    double *v = scratch(w, n);
    if (!v)
        return;
    for (size_t i = 0; i < n; i++)
        v[i] = sm[i].speed;
    tm_speed_stats(v, n, &m[TM_M_SPEED_MAX], &m[TM_M_SPEED_MIN], &m[TM_M_SPEED_MEAN], &m[TM_M_SPEED_STD]);
    if (feat & TM_VF_RIDE) {
        for (size_t i = 0; i < n; i++)
            v[i] = sm[i].seat;
        m[TM_M_AWZ] = tm_iso2631_awz(v, n, 1.0 / s->solver.output_dt);
        mean_of(sm, 0, n, offsetof(sample, sink), &m[TM_M_SINKAGE_MEAN]);
    }
    m[TM_M_TIME] = sm[n - 1].t;
    double dist = 0.0;
    for (size_t i = 1; i < n; i++) {
        double ddx = sm[i].x - sm[i - 1].x, ddy = sm[i].y - sm[i - 1].y;
        dist += sqrt(ddx * ddx + ddy * ddy);
    }
    m[TM_M_DISTANCE] = dist;
    if (w->man.type == TM_MANEUVER_RAMP_STEER) {
        m[TM_M_YAW_RATE_MAX] = max_abs_of(sm, n, offsetof(sample, yaw));
        m[TM_M_LAT_ACC_MAX] = max_abs_of(sm, n, offsetof(sample, lat_acc));
        m[TM_M_SLIP_ANGLE_MAX] = max_abs_of(sm, n, offsetof(sample, alpha_max));
        m[TM_M_FY_MAX] = max_abs_of(sm, n, offsetof(sample, fy_max));
        m[TM_M_MZ_MAX] = max_abs_of(sm, n, offsetof(sample, mz_max));
        m[TM_M_RACK_FORCE_MAX] = max_abs_of(sm, n, offsetof(sample, rack));
        m[TM_M_SW_TORQUE_MAX] = max_abs_of(sm, n, offsetof(sample, swt));
        return;
    }
    if (w->man.type == TM_MANEUVER_STRAIGHT) {
        /* the marked line: through the start, along the road axis (SPEC §4) */
        const sample *e = &sm[n - 1];
        double line = w->env.y0;
        m[TM_M_OFFSET_FRONT] = e->fy - line;
        m[TM_M_OFFSET_REAR] = e->y - line;
        m[TM_M_DEV_FRONT] = m[TM_M_OFFSET_FRONT] / w->man.distance * 100.0;
        m[TM_M_DEV_REAR] = m[TM_M_OFFSET_REAR] / w->man.distance * 100.0;
        size_t from = n / 10; /* skip the first tenth: slips settle from the initial state */
        while (from < n - 1 && sm[from].t < w->env.cmd.t_full)
            from++; /* and the drive's run-up */
        if (feat & TM_VF_SKID) {
            m[TM_M_SLIP_LEFT] = side_slip(sm, from, n, 1);
            m[TM_M_SLIP_RIGHT] = side_slip(sm, from, n, 0);
        } else {
            mean_of(sm, from, n, offsetof(sample, slip_l), &m[TM_M_SLIP_LEFT]);
            mean_of(sm, from, n, offsetof(sample, slip_r), &m[TM_M_SLIP_RIGHT]);
        }
        mean_of(sm, from, n, offsetof(sample, tq_l), &m[TM_M_TORQUE_LEFT]);
        mean_of(sm, from, n, offsetof(sample, tq_r), &m[TM_M_TORQUE_RIGHT]);
        if (feat & TM_VF_HYDRO) {
            mean_of(sm, from, n, offsetof(sample, p_l), &m[TM_M_PRESSURE_LEFT]);
            mean_of(sm, from, n, offsetof(sample, p_r), &m[TM_M_PRESSURE_RIGHT]);
        }
        return;
    }
    /* turning tests: relative position along the initial heading */
    double *q = v;
    for (size_t i = 0; i < n; i++)
        q[i] = sm[i].x - sm[0].x;
    double quarter_t = 0.5 * M_PI / fmax(fabs(w->env.cmd.kin_yaw_rate), 1e-6);
    size_t min_sep = (size_t)(0.5 * quarter_t / s->solver.output_dt);
    /* extrema only after the first eighth of a turn (the first true one is at a quarter
     * turn): a vehicle that starts at rest and waits for its drive (skid steering: the
     * STEP from t_on) creeps a little on the sloped road before it moves off, and that
     * creep is no half-turn extremum */
    size_t i0 = 0;
    while (i0 + 2 < n && fabs(sm[i0].heading - sm[0].heading) < 0.25 * M_PI)
        i0++;
    r->n_radius = tm_turn_radii(q + i0, n - i0, min_sep, r->radius, TM_MAX_HALF_TURNS, r->drift, &r->n_drift);
    double sum = 0.0;
    for (size_t i = 0; i < r->n_radius; i++)
        sum += r->radius[i];
    m[TM_M_RADIUS_MEAN] = r->n_radius ? sum / (double)r->n_radius : NAN;
    sum = 0.0;
    for (size_t i = 0; i < r->n_drift; i++)
        sum += fabs(r->drift[i]);
    m[TM_M_DRIFT_MEAN] = r->n_drift ? sum / (double)r->n_drift : NAN;
    /* circle fit and slips after the first quarter turn (steady turning), and once the
     * drive input is at its full value */
    size_t from = 0;
    while (from < n && (fabs(sm[from].heading - sm[0].heading) < 0.5 * M_PI || sm[from].t < w->env.cmd.t_full))
        from++;
    if (n - from >= 3) {
        double *cx = v + n, *cy = v + 2 * n;
        for (size_t i = from; i < n; i++) {
            cx[i - from] = sm[i].x;
            cy[i - from] = sm[i].y;
        }
        m[TM_M_RADIUS_FIT] = tm_circle_fit(cx, cy, n - from, NULL, NULL);
    }
    if (from >= n - 1)
        return;
    double sl, sr, tl, tr;
    if (feat & TM_VF_SKID) {
        sl = side_slip(sm, from, n, 1);
        sr = side_slip(sm, from, n, 0);
        double yaw, mo;
        mean_of(sm, from, n, offsetof(sample, yaw), &yaw);
        mean_of(sm, from, n, offsetof(sample, steer_moment), &mo);
        m[TM_M_YAW_RATE_MEAN] = yaw;
        m[TM_M_STEER_MOMENT] = mo;
        if (w->man.type == TM_MANEUVER_PIVOT)
            m[TM_M_PIVOT_TIME_360] = time_360(sm, n, w->env.cmd.t_full);
    } else {
        mean_of(sm, from, n, offsetof(sample, slip_l), &sl);
        mean_of(sm, from, n, offsetof(sample, slip_r), &sr);
    }
    mean_of(sm, from, n, offsetof(sample, tq_l), &tl);
    mean_of(sm, from, n, offsetof(sample, tq_r), &tr);
    int left = w->man.direction > 0;
    m[TM_M_SLIP_INNER] = left ? sl : sr;
    m[TM_M_SLIP_OUTER] = left ? sr : sl;
    m[TM_M_TORQUE_INNER] = left ? tl : tr;
    m[TM_M_TORQUE_OUTER] = left ? tr : tl;
    m[TM_M_SLIP_LEFT] = sl;
    m[TM_M_SLIP_RIGHT] = sr;
    m[TM_M_TORQUE_LEFT] = tl;
    m[TM_M_TORQUE_RIGHT] = tr;
    if (feat & TM_VF_HYDRO) {
        double pl, pr;
        mean_of(sm, from, n, offsetof(sample, p_l), &pl);
        mean_of(sm, from, n, offsetof(sample, p_r), &pr);
        m[TM_M_PRESSURE_LEFT] = pl;
        m[TM_M_PRESSURE_RIGHT] = pr;
        m[TM_M_PRESSURE_INNER] = left ? pl : pr;
        m[TM_M_PRESSURE_OUTER] = left ? pr : pl;
    }
}

/* ================================================================ run */

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int push_sample(tm_trial_work *w, const sample *s)
{
    if (w->nsmp == w->capsmp) {
        size_t nc = w->capsmp ? 2 * w->capsmp : 4096;
        sample *ns = realloc(w->smp, nc * sizeof *ns);
        if (!ns)
            return -1;
        w->smp = ns;
        w->capsmp = nc;
    }
    w->smp[w->nsmp++] = *s;
    return 0;
}

static int record_row(double **rec, size_t *nrec, const double *row, size_t ncol)
{
    size_t n = *nrec;
    /* grow geometrically: capacity is the next power of two of the row count */
    size_t cap = 1;
    while (cap < n)
        cap <<= 1;
    if (n == 0 || n == cap) {
        double *nr = realloc(*rec, (n ? 2 * cap : 1024) * ncol * sizeof *nr);
        if (!nr)
            return -1;
        *rec = nr;
    }
    memcpy(*rec + n * ncol, row, ncol * sizeof *row);
    *nrec = n + 1;
    return 0;
}

tm_status tm_trial_run(const tm_trial_setup *s, tm_trial_work *w, uint64_t seed, uint64_t trial,
                       tm_trial_result *r, double **record, size_t *nrec)
{
    memset(r, 0, sizeof *r);
    for (int i = 0; i < TM_M_COUNT; i++)
        r->metric[i] = NAN;
    r->status = TM_OK;
    tm_error e;
    if (tm_field_generate(s->plan, w->fw, seed, trial, w->z, &e) != TM_OK) {
        r->status = e.status;
        snprintf(r->message, sizeof r->message, "road: %.480s", e.message);
        return r->status;
    }
    double *y = N_VGetArrayPointer(w->y), *yd = N_VGetArrayPointer(w->yd);
    if (w->road_scale != 1.0)
        for (size_t i = 0; i < s->nx * s->ny; i++)
            w->z[i] *= w->road_scale;
    if (s->ops->initial_state(w->params, &w->env, y, &e) != TM_OK) {
        r->status = e.status;
        snprintf(r->message, sizeof r->message, "initial state: %.480s", e.message);
        return r->status;
    }
    w->cv_msg[0] = '\0';
    double c0 = cpu_now();
    CVodeReInit(w->cvode, 0.0, w->y);
    CVodeSetStopTime(w->cvode, s->solver.max_time);
    w->nsmp = 0;
    if (nrec)
        *nrec = 0;
    double t = 0.0, dt = s->solver.output_dt;
    long k = 0;
    int done = 0;
    int record_every = (int)fmax(1.0, nearbyint(0.02 / dt)); /* trajectories at 50 Hz */
    while (!done) {
        double tout = (double)(k + 1) * dt;
        int flag = 0;
        if (k >= 0) {
            flag = CVode(w->cvode, tout, w->y, &t, CV_NORMAL);
            if (flag < 0) {
                r->status = TM_ESOLVER;
                char *name = CVodeGetReturnFlagName(flag); /* malloc'ed by CVODE */
                snprintf(r->message, sizeof r->message, "CVODE failed at t = %.4f s (x = %.3f m): %s%s%.200s",
                         t, y[0], name ? name : "?", w->cv_msg[0] ? " — " : "", w->cv_msg);
                free(name);
                break;
            }
            if (flag == CV_ROOT_RETURN || flag == CV_TSTOP_RETURN)
                done = 1;
        }
        k++;
        CVodeGetDky(w->cvode, t, 1, w->yd);
        tm_vehicle_out o;
        _Static_assert(sizeof o % sizeof(double) == 0, "tm_vehicle_out holds doubles only");
        for (size_t i = 0; i < sizeof o / sizeof(double); i++)
            ((double *)&o)[i] = NAN;
        int full = done || (k % record_every) == 1; /* contact quantities at 50 Hz */
        s->ops->outputs(w->params, &w->env, t, y, yd, full, &o);
        sample sm = {t, o.x, o.y, o.front_x, o.front_y, o.speed, o.seat_acc, o.slip_left,
                     o.slip_right, o.torque_left, o.torque_right, o.sinkage_mean, o.heading,
                     o.yaw_rate, o.drive_left, o.drive_right, o.tread, o.steer_moment,
                     o.pressure_left, o.pressure_right, o.lat_acc, o.slip_angle_max, o.fy_max,
                     o.mz_max, o.rack_force, o.sw_torque};
        if (push_sample(w, &sm) != 0) {
            r->status = TM_ENOMEM;
            snprintf(r->message, sizeof r->message, "out of memory for the samples");
            break;
        }
        if (record && full) {
            double row[TM_TRAJ_COLUMNS + TM_EXTRA_MAX] = {
                t, o.x, o.y, o.heading, o.speed, o.front_x, o.front_y, o.rear_x, o.rear_y,
                o.articulation, o.steer, o.load_left, o.load_right, o.load_front, o.slip_left,
                o.slip_right, o.torque_left, o.torque_right, o.sinkage_mean, o.seat_acc};
            memcpy(row + TM_TRAJ_COLUMNS, o.extra, s->n_extra * sizeof *row);
            if (record_row(record, nrec, row, TM_TRAJ_COLUMNS + s->n_extra) != 0) {
                r->status = TM_ENOMEM;
                snprintf(r->message, sizeof r->message, "out of memory for the trajectory");
                break;
            }
        }
        if (flag == CV_TSTOP_RETURN && r->status == TM_OK) {
            r->status = TM_ESOLVER;
            snprintf(r->message, sizeof r->message,
                     "the manoeuvre did not finish within %.1f s (reached x = %.2f m, heading %.1f deg): "
                     "the vehicle is stuck or too slow",
                     s->solver.max_time, y[0], y[2] * 180.0 / M_PI);
        }
    }
    r->cpu_s = cpu_now() - c0;
    long nst = 0, nfe = 0, nfeLS = 0, netf = 0, ncf = 0;
    CVodeGetNumSteps(w->cvode, &nst);
    CVodeGetNumRhsEvals(w->cvode, &nfe);
    if (s->solver.bdf)
        CVodeGetNumLinRhsEvals(w->cvode, &nfeLS);
    CVodeGetNumErrTestFails(w->cvode, &netf);
    CVodeGetNumNonlinSolvConvFails(w->cvode, &ncf);
    r->steps = nst;
    r->rhs_evals = nfe + nfeLS;
    r->failures = netf + ncf;
    r->n_samples = w->nsmp;
    if (r->status == TM_OK) {
        if (left_road(w, r->message, sizeof r->message))
            r->status = TM_EINVAL;
        else
            compute_metrics(w, r);
    }
    for (int i = 0; i < TM_M_COUNT && r->status == TM_OK; i++)
        if (isinf(r->metric[i])) {
            r->status = TM_ESOLVER;
            snprintf(r->message, sizeof r->message, "metric %s is infinite", METRIC_DEFS[i].name);
        }
    return r->status;
}
