/*
 * trial.c — one trial: a seeded road, a ground model, a vehicle and a manoeuvre, integrated
 * with SUNDIALS CVODE, reduced to the manoeuvre's metrics (docs/vehicles.md §5, §9).
 *
 * The trial knows no model, ground or manoeuvre: each is an ops table found by name in its
 * registry (tm_vehicle_find, tm_ground_find, tm_maneuver_find) with its own parameter table.
 * Set-up (once per study): the configuration's [road], [ground], [vehicle], [maneuver] and
 * [solver] sections are parsed and validated against those tables (every message names
 * file:line, the key and the valid range), the vehicle's derived parameters computed, the
 * manoeuvre's commands derived and its start pose and road needs checked, and the 2-D road
 * field planned (plan once, generate many).
 * Work (once per worker): one SUNContext, one CVODE memory with its dense matrix and linear
 * solver (or fixed-point iteration for Adams), the road field buffers and the sample
 * arrays; every trial re-uses them through CVodeReInit.
 * Run: the field for (seed, trial) is generated, the vehicle starts at rest-equilibrium at
 * the manoeuvre's pose, CVODE integrates in CV_NORMAL mode to every output time (its dense
 * output interpolates; derivatives from CVodeGetDky), and the manoeuvre's stop function,
 * a CVODE root, ends the run. The vehicle interface requires y[0], y[1], y[2] to be the
 * reference point's x, y and the reference body's heading (used by the stop functions).
 */
#include "vehicle_internal.h"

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
    double ground_params[TM_GROUND_PARAMS_MAX / sizeof(double)];
    const tm_vehicle_ops *ops;
    double params[MAX_PARAMS_BYTES / sizeof(double)]; /* the model's parameter struct */
    const tm_maneuver_ops *man;
    double man_params[TM_MANEUVER_PARAMS_MAX / sizeof(double)]; /* the manoeuvre's */
    tm_solver_opts solver;
    tm_command cmd;             /* derived commands (with the kinematic radius / yaw rate) */
    tm_start start;             /* start pose, road needs, duration */
    char vehicle_name[32];
    size_t n_extra;             /* the vehicle's extra trajectory columns */
    const tm_channel_def *extra;
    const tm_metric_def *result[TM_METRIC_MAX]; /* what a trial computes (metrics.json) */
    size_t n_result;
    size_t study[TM_METRIC_MAX]; /* the study list: indices into result */
    size_t n_study;
};

/* ================================================================ parsing helpers */

typedef struct parse_ctx {
    const tm_config *cfg;
    tm_error *err;
    tm_status st;
} parse_ctx;

/* A number for section.key (the road's and the solver's own keys) checked against def. */
static void get_param(parse_ctx *pc, const char *sec, const tm_param_def *def, double *out)
{
    if (pc->st != TM_OK)
        return;
    tm_param_def d = *def;
    d.offset = 0;
    pc->st = vi_params_parse(pc->cfg, sec, &d, 1, out, pc->err);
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

/* The keys of [road] and [solver] (the trial's own sections). */
static const char *const ROAD_KEYS[] = {"class", "gd0", "waviness", "band", "length", "width", "dx", "dy", "seed", NULL};
static const char *const SOLVER_KEYS[] = {"rtol", "atol", "method", "max_time", "output_hz", "max_steps", NULL};

/* Is key one of a table's, or of a NULL-terminated word list? */
static int in_table(const tm_param_def *d, size_t n, const char *key)
{
    return vi_params_find(d, n, key) != NULL;
}

static int in_words(const char *const *w, const char *key)
{
    for (size_t i = 0; w && w[i]; i++)
        if (!strcmp(w[i], key))
            return 1;
    return 0;
}

/* Append word to a ", "-separated list unless it is there already. */
static void list_add(char *list, size_t len, const char *word)
{
    size_t wl = strlen(word);
    for (const char *p = list; (p = strstr(p, word)); p += wl)
        if ((p == list || p[-1] == ' ') && (p[wl] == ',' || p[wl] == '\0'))
            return;
    size_t used = strlen(list);
    snprintf(list + used, len - used, "%s%s", used ? ", " : "", word);
}

/* The [ground] keys of every registered ground, or the [maneuver] keys of every manoeuvre. */
static void known_list(const char *sec, char *list, size_t len)
{
    list[0] = '\0';
    if (!strcmp(sec, "ground")) {
        list_add(list, len, "model");
        for (size_t g = 0; tm_ground_at(g); g++) {
            const tm_ground_ops *o = tm_ground_at(g);
            if (o->preset_key)
                list_add(list, len, o->preset_key);
            for (size_t k = 0; k < o->n_params; k++)
                list_add(list, len, o->params[k].key);
        }
        return;
    }
    list_add(list, len, "type");
    for (size_t m = 0; tm_maneuver_at(m); m++) {
        const tm_maneuver_ops *o = tm_maneuver_at(m);
        for (size_t k = 0; k < o->n_keys; k++)
            list_add(list, len, o->keys[k].key);
        for (size_t k = 0; o->text_keys && o->text_keys[k]; k++)
            list_add(list, len, o->text_keys[k]);
    }
}

static int known_key(const char *sec, const char *key)
{
    char list[1024];
    known_list(sec, list, sizeof list);
    char tmp[1024];
    snprintf(tmp, sizeof tmp, "%s", list);
    for (char *t = strtok(tmp, ", "); t; t = strtok(NULL, ", "))
        if (!strcmp(t, key))
            return 1;
    return 0;
}

/* Every entry must be a known section and key. */
static tm_status check_keys(const tm_config *cfg, const tm_vehicle_ops *ops, tm_error *err)
{
    size_t npar = 0;
    const tm_param_def *defs = ops->param_table(&npar);
    for (size_t i = 0; i < tm_config_count(cfg); i++) {
        const char *sec, *key, *where;
        tm_config_entry(cfg, i, &sec, &key, NULL, &where);
        char list[1024] = "";
        int ok;
        if (!strcmp(sec, "road") || !strcmp(sec, "solver")) {
            const char *const *w = !strcmp(sec, "road") ? ROAD_KEYS : SOLVER_KEYS;
            ok = in_words(w, key);
            for (size_t k = 0; !ok && w[k]; k++)
                list_add(list, sizeof list, w[k]);
        } else if (!strcmp(sec, "ground") || !strcmp(sec, "maneuver")) {
            ok = known_key(sec, key);
            if (!ok)
                known_list(sec, list, sizeof list);
        } else if (!strcmp(sec, "study")) {
            continue; /* the Monte Carlo engine's */
        } else if (!strcmp(sec, "vehicle")) {
            if (!strcmp(key, "file") || !strcmp(key, "model") || in_table(defs, npar, key) || in_words(ops->text_keys, key))
                continue;
            return tm_error_set(err, TM_EINVAL, "%s: unknown key '%s' in [vehicle] for model %s (see docs/vehicles.md for its parameters)",
                                where, key, ops->name);
        } else {
            return tm_error_set(err, TM_EINVAL, "%s: unknown section [%s]: valid sections are [road], [ground], [vehicle], [maneuver], [solver], [study]",
                                where, sec);
        }
        if (!ok)
            return tm_error_set(err, TM_EINVAL, "%s: unknown key '%s' in [%s]: known keys are %s", where, key, sec, list);
    }
    return TM_OK;
}

/* ================================================================ command profiles */

/* Smooth cubic STEP ([C] §3: the multibody STEP function, docs/vehicles.md §9): 0 at u <= 0,
 * 1 at u >= 1, u^2 (3 - 2u) between; *rate gets its derivative with respect to u. */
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

double tm_command_speed(const tm_command *c, double t)
{
    if (!(c->speed_rate > 0.0) || t <= c->t_speed)
        return c->speed;
    return fmin(c->speed + c->speed_rate * (t - c->t_speed), c->speed_max);
}

/* ================================================================ set-up */

void tm_trial_setup_free(tm_trial_setup *s)
{
    if (!s)
        return;
    tm_field_plan_free(s->plan);
    free(s);
}

const tm_maneuver_ops *tm_trial_setup_maneuver(const tm_trial_setup *s) { return s->man; }
const tm_vehicle_ops *tm_trial_setup_vehicle(const tm_trial_setup *s) { return s->ops; }

double tm_trial_setup_value(const tm_trial_setup *s, const char *section, const char *key)
{
    const tm_param_def *d = NULL;
    const void *params = NULL;
    if (!strcmp(section, "vehicle")) {
        size_t n = 0;
        const tm_param_def *defs = s->ops->param_table(&n);
        d = vi_params_find(defs, n, key);
        params = s->params;
    } else if (!strcmp(section, "maneuver")) {
        d = vi_params_find(s->man->keys, s->man->n_keys, key);
        params = s->man_params;
    } else if (!strcmp(section, "ground")) {
        d = vi_params_find(s->ground->params, s->ground->n_params, key);
        params = s->ground_params;
    }
    return d ? vi_params_get(d, params) : NAN;
}
const char *tm_trial_setup_vehicle_name(const tm_trial_setup *s) { return s->vehicle_name; }
uint64_t tm_trial_setup_seed(const tm_trial_setup *s) { return s->seed; }

/* [ground]: the model by name, its preset, then its parameter table. */
static void parse_ground(parse_ctx *pc, tm_trial_setup *s)
{
    char names[256];
    snprintf(names, sizeof names, "%s", tm_ground_names());
    const char *allowed[8] = {NULL};
    size_t k = 0;
    for (char *t = strtok(names, ", "); t && k < 7; t = strtok(NULL, ", "))
        allowed[k++] = t;
    const char *gm = get_word(pc, "ground", "model", "rigid", allowed);
    if (pc->st != TM_OK)
        return;
    const tm_ground_ops *g = tm_ground_find(gm);
    s->ground = g;
    const char *preset = g->default_preset;
    if (g->preset_key) {
        preset = get_word(pc, "ground", g->preset_key, g->default_preset, g->presets);
        if (pc->st != TM_OK)
            return;
    }
    g->preset(preset, s->ground_params);
    const char *const *need = g->required ? g->required(preset) : NULL;
    for (size_t i = 0; need && need[i]; i++)
        if (!tm_config_get(pc->cfg, "ground", need[i], NULL)) {
            const char *where = NULL;
            tm_config_get(pc->cfg, "ground", g->preset_key, &where);
            char all[256] = "";
            for (size_t j = 0; need[j]; j++)
                list_add(all, sizeof all, need[j]);
            pc->st = tm_error_set(pc->err, TM_EINVAL, "%s: [ground] %s = %s needs %s (and %s)", where, g->preset_key,
                                  preset, need[i], all);
            return;
        }
    pc->st = vi_params_parse(pc->cfg, "ground", g->params, g->n_params, s->ground_params, pc->err);
}

/* [maneuver]: the manoeuvre by name, its defaults, keys and cross-checks. */
static void parse_maneuver(parse_ctx *pc, tm_trial_setup *s)
{
    if (pc->st != TM_OK)
        return;
    const char *where = NULL;
    const char *type = tm_config_get(pc->cfg, "maneuver", "type", &where);
    s->man = tm_maneuver_find(type ? type : "straight");
    if (!s->man) {
        char list[256] = "";
        for (size_t i = 0; tm_maneuver_at(i); i++)
            list_add(list, sizeof list, tm_maneuver_at(i)->name);
        pc->st = tm_error_set(pc->err, TM_EINVAL, "%s: [maneuver] type = '%s' is not valid: use one of %s", where, type, list);
        return;
    }
    if (s->man->params_size > sizeof s->man_params || s->man->n_columns > TM_MAN_COLUMNS_MAX) {
        pc->st = tm_error_set(pc->err, TM_EINTERNAL, "manoeuvre %s: parameter block too large", s->man->name);
        return;
    }
    s->man->defaults(s->man_params);
    pc->st = vi_params_parse(pc->cfg, "maneuver", s->man->keys, s->man->n_keys, s->man_params, pc->err);
    /* a key of another manoeuvre (a file shared by a study's manoeuvres) is not used here,
     * but it is checked against its own range all the same */
    for (size_t i = 0; pc->st == TM_OK && i < tm_config_count(pc->cfg); i++) {
        const char *sec, *key;
        tm_config_entry(pc->cfg, i, &sec, &key, NULL, NULL);
        if (strcmp(sec, "maneuver") || vi_params_find(s->man->keys, s->man->n_keys, key))
            continue;
        for (size_t m = 0; tm_maneuver_at(m); m++) {
            const tm_maneuver_ops *o = tm_maneuver_at(m);
            const tm_param_def *d = vi_params_find(o->keys, o->n_keys, key);
            if (!d)
                continue;
            double scratch[TM_MANEUVER_PARAMS_MAX / sizeof(double)] = {0};
            tm_param_def one = *d;
            one.offset = 0;
            pc->st = vi_params_parse(pc->cfg, "maneuver", &one, 1, scratch, pc->err);
            break;
        }
    }
    if (pc->st == TM_OK && s->man->configure)
        pc->st = s->man->configure(s->man_params, pc->cfg, pc->err);
}

/* Commands of the manoeuvre: its request to the vehicle (the vehicle's own mapping, with the
 * kinematic radius and yaw rate), then the manoeuvre's own time profile. */
static tm_status derive(const tm_vehicle_ops *ops, const void *params, const tm_maneuver_ops *man,
                        const void *mp, tm_command *cmd, tm_error *err)
{
    tm_drive_request req;
    memset(&req, 0, sizeof req);
    req.maneuver = man->name;
    man->request(mp, &req);
    if (!(ops->modes & (1u << req.mode))) {
        char list[256];
        tm_maneuver_names_for(ops, list, sizeof list);
        return tm_error_set(err, TM_EINVAL, "[maneuver] type = %s is not a manoeuvre of the %s model: use %s", man->name,
                            ops->name, list);
    }
    memset(cmd, 0, sizeof *cmd);
    cmd->speed = req.speed;
    cmd->t_hold_end = cmd->t_off = INFINITY;
    cmd->kin_radius = INFINITY;
    tm_status st = ops->command(params, &req, cmd, err);
    if (st == TM_OK && man->profile)
        man->profile(mp, cmd);
    return st;
}

/* The set-up's lists of metrics: what a trial computes (the manoeuvre's, for the vehicle's
 * features) and what a study reports. */
static tm_status metric_lists(tm_trial_setup *s, tm_error *err)
{
    unsigned f = s->ops->features;
    s->n_result = s->n_study = 0;
    for (size_t i = 0; i < s->man->n_metrics; i++) {
        const tm_metric_def *d = s->man->metrics[i];
        if ((d->needs & f) != d->needs)
            continue;
        if (s->n_result == TM_METRIC_MAX)
            return tm_error_set(err, TM_EINTERNAL, "manoeuvre %s: more than %d metrics", s->man->name, TM_METRIC_MAX);
        s->result[s->n_result++] = d;
    }
    for (size_t k = 0; s->man->study[k]; k++) {
        const char *name = s->man->study[k];
        if (s->man->in_study && !s->man->in_study(s->man_params, f, name))
            continue;
        for (size_t i = 0; i < s->n_result; i++)
            if (!strcmp(s->result[i]->name, name))
                s->study[s->n_study++] = i;
    }
    return TM_OK;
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
    size_t npar = 0;
    const tm_param_def *pdefs = s->ops->param_table(&npar);
    pc.st = vi_params_parse(cfg, "vehicle", pdefs, npar, s->params, err);
    if (pc.st == TM_OK && s->ops->configure)
        pc.st = s->ops->configure(s->params, cfg, err);
    if (pc.st == TM_OK)
        pc.st = s->ops->prepare(s->params, err);
    s->extra = s->ops->columns ? s->ops->columns(s->params, &s->n_extra) : NULL;
    if (!s->extra || s->n_extra > TM_EXTRA_MAX)
        s->n_extra = 0;

    /* [road] */
    static const tm_param_def ROAD[] = {
        {"gd0", "m^3", 0.0, 10.0, "ISO 8608 class or given", 0, 0, TM_PARAM_LO_OPEN},
        {"waviness", "-", 0.01, 10.0, "ISO 8608: 2", 0, 0, 0},
        {"length", "m", 0.0, 1e5, "40 m", 0, 0, TM_PARAM_LO_OPEN},
        {"width", "m", 0.0, 1e4, "6 m", 0, 0, TM_PARAM_LO_OPEN},
        {"dx", "m", 0.0, 10.0, "0.1 m", 0, 0, TM_PARAM_LO_OPEN},
        {"dy", "m", 0.0, 10.0, "0.1 m", 0, 0, TM_PARAM_LO_OPEN},
        {"seed", "-", 0.0, 9007199254740992.0, "1", 0, 0, 0},
    };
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
    get_param(&pc, "road", &ROAD[0], &s->road.gd0);
    get_param(&pc, "road", &ROAD[1], &s->road.waviness);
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
    get_param(&pc, "road", &ROAD[2], &s->length);
    get_param(&pc, "road", &ROAD[3], &s->width);
    get_param(&pc, "road", &ROAD[4], &s->dx);
    get_param(&pc, "road", &ROAD[5], &s->dy);
    get_param(&pc, "road", &ROAD[6], &seed);
    s->seed = (uint64_t)seed;

    /* [ground], [maneuver] */
    if (pc.st == TM_OK)
        parse_ground(&pc, s);
    parse_maneuver(&pc, s);

    /* [solver] */
    static const tm_param_def SOLVER[] = {
        {"rtol", "-", 0.0, 1e-2, "1e-6", 0, 0, TM_PARAM_LO_OPEN},
        {"atol", "-", 0.0, 1.0, "5e-6", 0, 0, TM_PARAM_LO_OPEN},
        {"max_time", "s", 0.0, 1e6, "0: from the manoeuvre", 0, 0, 0},
        {"output_hz", "Hz", 250.0, 1e5, "250 Hz (ISO 2631 needs >= 250)", 0, 0, 0},
        {"max_steps", "steps", 100.0, 1e9, "20000", 0, 0, 0},
    };
    s->solver.rtol = 1e-6;
    s->solver.atol = 5e-6;
    s->solver.bdf = 1;
    s->solver.max_time = 0.0;
    s->solver.output_dt = 1.0 / 250.0;
    s->solver.max_steps = 20000;
    get_param(&pc, "solver", &SOLVER[0], &s->solver.rtol);
    get_param(&pc, "solver", &SOLVER[1], &s->solver.atol);
    static const char *const methods[] = {"bdf", "adams", NULL};
    const char *meth = get_word(&pc, "solver", "method", "bdf", methods);
    s->solver.bdf = strcmp(meth, "adams") != 0;
    get_param(&pc, "solver", &SOLVER[2], &s->solver.max_time);
    double hz = 250.0;
    get_param(&pc, "solver", &SOLVER[3], &hz);
    s->solver.output_dt = 1.0 / hz;
    double ms = (double)s->solver.max_steps;
    get_param(&pc, "solver", &SOLVER[4], &ms);
    s->solver.max_steps = (long)ms;

    if (pc.st != TM_OK) {
        tm_trial_setup_free(s);
        return pc.st;
    }

    /* commands, metrics and geometry checks */
    if (derive(s->ops, s->params, s->man, s->man_params, &s->cmd, err) != TM_OK ||
        metric_lists(s, err) != TM_OK) {
        tm_trial_setup_free(s);
        return TM_EINVAL;
    }
    double front, rear, hw;
    s->ops->extent(s->params, &front, &rear, &hw);
    s->man->start(s->man_params, &s->cmd, front, rear, hw, &s->start);
    const char *where = NULL;
    if (s->length < s->start.need_length) {
        tm_config_get(cfg, "road", "length", &where);
        tm_error_set(err, TM_EINVAL, "%s: [road] length = %g m is too short for the manoeuvre (%s): it needs at least %.1f m",
                     where ? where : "[road]", s->length, s->man->name, s->start.need_length);
        tm_trial_setup_free(s);
        return TM_EINVAL;
    }
    if (s->width < s->start.need_width) {
        tm_config_get(cfg, "road", "width", &where);
        tm_error_set(err, TM_EINVAL, "%s: [road] width = %g m is too narrow for the manoeuvre (%s): it needs at least %.1f m",
                     where ? where : "[road]", s->width, s->man->name, s->start.need_width);
        tm_trial_setup_free(s);
        return TM_EINVAL;
    }
    if (s->solver.max_time <= 0.0) {
        double t_cmd = s->cmd.t_full > 0.0 ? s->cmd.t_full : 0.0;
        s->solver.max_time = s->start.duration + 10.0 + t_cmd;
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

struct tm_trial_work {
    const tm_trial_setup *setup;
    /* this worker's copies of the values a Monte Carlo trial may change */
    double params[MAX_PARAMS_BYTES / sizeof(double)];
    double man_params[TM_MANEUVER_PARAMS_MAX / sizeof(double)];
    double ground_params[TM_GROUND_PARAMS_MAX / sizeof(double)];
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
    double *st;                 /* sample times */
    tm_vehicle_out *so;         /* the vehicle's outputs at each sample */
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
    g[0] = w->setup->man->stop(w->man_params, &w->env, t, N_VGetArrayPointer(yv));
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
    free(w->st);
    free(w->so);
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
    w->env.ground_params = w->ground_params;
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

static void set_pose(tm_env *env, const tm_start *st)
{
    env->x0 = st->x0;
    env->y0 = st->y0;
    env->heading0 = st->heading0;
}

void tm_trial_work_reset(tm_trial_work *w)
{
    const tm_trial_setup *s = w->setup;
    memcpy(w->params, s->params, sizeof w->params);
    memcpy(w->man_params, s->man_params, sizeof w->man_params);
    memcpy(w->ground_params, s->ground_params, sizeof w->ground_params);
    w->road_scale = 1.0;
    w->env.cmd = s->cmd;
    set_pose(&w->env, &s->start);
}

/* After a vehicle or manoeuvre value changed: the commands and the start pose again. */
static tm_status rederive(tm_trial_work *w, tm_error *err)
{
    const tm_trial_setup *s = w->setup;
    tm_status st = derive(s->ops, w->params, s->man, w->man_params, &w->env.cmd, err);
    if (st != TM_OK)
        return st;
    double front, rear, hw;
    tm_start start;
    s->ops->extent(w->params, &front, &rear, &hw);
    s->man->start(w->man_params, &w->env.cmd, front, rear, hw, &start);
    set_pose(&w->env, &start);
    return TM_OK;
}

/* The keys of a table marked TM_PARAM_PER_TRIAL ("a, b and c") into list. */
static void per_trial_keys(const tm_param_def *d, size_t n, char *list, size_t len)
{
    list[0] = '\0';
    for (size_t i = 0; i < n; i++)
        if (d[i].flags & TM_PARAM_PER_TRIAL)
            list_add(list, len, d[i].key);
}

tm_status tm_trial_work_set(tm_trial_work *w, const char *section, const char *key, double v,
                            tm_error *err)
{
    const tm_trial_setup *s = w->setup;
    if (!isfinite(v))
        return tm_error_set(err, TM_EINVAL, "[%s] %s = %g is not a finite number", section, key, v);
    const tm_param_def *d;
    if (!strcmp(section, "vehicle")) {
        size_t n = 0;
        const tm_param_def *defs = s->ops->param_table(&n);
        if ((d = vi_params_find(defs, n, key))) {
            tm_status st = vi_params_set(d, section, w->params, v, err);
            if (st == TM_OK)
                st = s->ops->prepare(w->params, err);
            return st != TM_OK ? st : rederive(w, err);
        }
    } else if (!strcmp(section, "maneuver")) {
        if ((d = vi_params_find(s->man->keys, s->man->n_keys, key)) && (d->flags & TM_PARAM_PER_TRIAL)) {
            tm_status st = vi_params_set(d, section, w->man_params, v, err);
            return st != TM_OK ? st : rederive(w, err);
        }
    } else if (!strcmp(section, "ground")) {
        if ((d = vi_params_find(s->ground->params, s->ground->n_params, key)))
            return vi_params_set(d, section, w->ground_params, v, err);
    } else if (!strcmp(section, "road") && !strcmp(key, "gd0")) {
        /* the field is linear in the amplitudes: a new Gd(n0) rescales it by sqrt(ratio) */
        if (!(v > 0.0) || v > 10.0)
            return tm_error_set(err, TM_EINVAL, "[road] gd0 = %g m^3 is out of range: it must be > 0 (at most 10)", v);
        w->road_scale = sqrt(v / s->road.gd0);
        return TM_OK;
    }
    char mk[256], gk[256];
    per_trial_keys(s->man->keys, s->man->n_keys, mk, sizeof mk);
    gk[0] = '\0';
    for (size_t i = 0; i < s->ground->n_params; i++)
        list_add(gk, sizeof gk, s->ground->params[i].key);
    return tm_error_set(err, TM_EINVAL, "[%s] %s cannot vary per trial: random values are allowed for [vehicle] "
                        "parameters, [maneuver] %s (manoeuvre %s), [ground] %s (ground %s) and [road] gd0",
                        section, key, mk, s->man->name, gk, s->ground->name);
}

/* ================================================================ metrics and columns */

size_t tm_trial_setup_result_count(const tm_trial_setup *s) { return s->n_result; }

const tm_metric_def *tm_trial_setup_result_metric(const tm_trial_setup *s, size_t i)
{
    return i < s->n_result ? s->result[i] : NULL;
}

size_t tm_trial_setup_metric_count(const tm_trial_setup *s) { return s->n_study; }

const tm_metric_def *tm_trial_setup_metric(const tm_trial_setup *s, size_t i)
{
    return i < s->n_study ? s->result[s->study[i]] : NULL;
}

double tm_trial_metric_value(const tm_trial_setup *s, const tm_trial_result *r, size_t i)
{
    return i < s->n_study ? r->metric[s->study[i]] : NAN;
}

double tm_trial_result_get(const tm_trial_result *r, const char *name)
{
    for (size_t i = 0; i < r->n_metric; i++)
        if (!strcmp(r->def[i]->name, name))
            return r->metric[i];
    return NAN;
}

/* The common trajectory columns: t, then fields of tm_vehicle_out. */
typedef struct traj_column {
    tm_channel_def def;
    size_t offset; /* in tm_vehicle_out; SIZE_MAX: the time */
} traj_column;

#define O(f) offsetof(tm_vehicle_out, f)
static const traj_column TRAJ[TM_TRAJ_COLUMNS] = {
    {{"t_s", "s", "time"}, SIZE_MAX},
    {{"x_m", "m", "reference point, along the road"}, O(x)},
    {{"y_m", "m", "reference point, lateral (left positive)"}, O(y)},
    {{"heading_rad", "rad", "heading of the reference body"}, O(heading)},
    {{"speed_mps", "m/s", "forward speed of the reference point"}, O(speed)},
    {{"front_x_m", "m", "front reference point, along the road"}, O(front_x)},
    {{"front_y_m", "m", "front reference point, lateral"}, O(front_y)},
    {{"rear_x_m", "m", "rear reference point, along the road"}, O(rear_x)},
    {{"rear_y_m", "m", "rear reference point, lateral"}, O(rear_y)},
    {{"articulation_rad", "rad", "articulation angle"}, O(articulation)},
    {{"steer_rad", "rad", "front wheel angle at the axle centre"}, O(steer)},
    {{"load_left_N", "N", "normal load of the left side"}, O(load_left)},
    {{"load_right_N", "N", "normal load of the right side"}, O(load_right)},
    {{"load_front_N", "N", "normal load of the front axle"}, O(load_front)},
    {{"slip_left", "-", "longitudinal slip of the left side"}, O(slip_left)},
    {{"slip_right", "-", "longitudinal slip of the right side"}, O(slip_right)},
    {{"torque_left_Nm", "N m", "drive torque of the left side"}, O(torque_left)},
    {{"torque_right_Nm", "N m", "drive torque of the right side"}, O(torque_right)},
    {{"sinkage_m", "m", "mean sinkage of the contact elements"}, O(sinkage_mean)},
    {{"seat_acc_mps2", "m/s^2", "driver-seat vertical acceleration"}, O(seat_acc)},
};
#undef O

const tm_channel_def *tm_traj_channel(size_t i)
{
    return i < TM_TRAJ_COLUMNS ? &TRAJ[i].def : NULL;
}

size_t tm_trial_setup_ncolumns(const tm_trial_setup *s)
{
    return TM_TRAJ_COLUMNS + s->n_extra + s->man->n_columns;
}

const tm_channel_def *tm_trial_setup_channel(const tm_trial_setup *s, size_t i)
{
    if (i < TM_TRAJ_COLUMNS)
        return &TRAJ[i].def;
    if (i < TM_TRAJ_COLUMNS + s->n_extra)
        return &s->extra[i - TM_TRAJ_COLUMNS];
    i -= TM_TRAJ_COLUMNS + s->n_extra;
    return i < s->man->n_columns ? &s->man->columns[i] : NULL;
}

long tm_trial_setup_column_index(const tm_trial_setup *s, const char *name)
{
    for (size_t i = 0; i < tm_trial_setup_ncolumns(s); i++)
        if (!strcmp(tm_trial_setup_channel(s, i)->name, name))
            return (long)i;
    return -1;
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
        const tm_vehicle_out *o = &w->so[i];
        double c = cos(o->heading), sn = sin(o->heading);
        for (int k = 0; k < 4; k++) {
            double u = k < 2 ? front : -rear, v = (k % 2) ? hw : -hw;
            double px = o->x + u * c - v * sn, py = o->y + u * sn + v * c;
            if (px < xlo || px > xhi || py < ylo || py > yhi) {
                snprintf(msg, len, "the vehicle left the road at t = %.2f s (a corner of its footprint at x = %.2f m, "
                         "y = %.2f m; the road spans x [%.2f, %.2f] m, y [%.2f, %.2f] m): make [road] length or width larger",
                         w->st[i], px, py, xlo, xhi, ylo, yhi);
                return 1;
            }
        }
    }
    return 0;
}

static void compute_metrics(tm_trial_work *w, tm_trial_result *r)
{
    const tm_trial_setup *s = w->setup;
    if (w->nsmp < 2)
        return;
    double *buf = scratch(w, w->nsmp);
    if (!buf)
        return;
    tm_trial_samples smp = {w->nsmp, w->st, w->so, s->solver.output_dt, s->ops->features, &w->env, buf, r};
    tm_metric_sink sink = {s->result, s->n_result, r->metric};
    s->man->compute(w->man_params, &smp, &sink);
}

/* ================================================================ run */

static double cpu_now(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int push_sample(tm_trial_work *w, double t, const tm_vehicle_out *o)
{
    if (w->nsmp == w->capsmp) {
        size_t nc = w->capsmp ? 2 * w->capsmp : 4096;
        double *nt = realloc(w->st, nc * sizeof *nt);
        if (!nt)
            return -1;
        w->st = nt;
        tm_vehicle_out *no = realloc(w->so, nc * sizeof *no);
        if (!no)
            return -1;
        w->so = no;
        w->capsmp = nc;
    }
    w->st[w->nsmp] = t;
    w->so[w->nsmp++] = *o;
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
    for (int i = 0; i < TM_METRIC_MAX; i++)
        r->metric[i] = NAN;
    r->n_metric = s->n_result;
    memcpy(r->def, s->result, s->n_result * sizeof *r->def);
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
    size_t ncol = tm_trial_setup_ncolumns(s);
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
        if (push_sample(w, t, &o) != 0) {
            r->status = TM_ENOMEM;
            snprintf(r->message, sizeof r->message, "out of memory for the samples");
            break;
        }
        if (record && full) {
            double row[TM_TRAJ_COLUMNS + TM_EXTRA_MAX + TM_MAN_COLUMNS_MAX];
            row[0] = t;
            for (size_t c = 1; c < TM_TRAJ_COLUMNS; c++)
                row[c] = *(const double *)((const char *)&o + TRAJ[c].offset);
            memcpy(row + TM_TRAJ_COLUMNS, o.extra, s->n_extra * sizeof *row);
            if (s->man->n_columns)
                s->man->column_values(w->man_params, &w->env, t, &o, row + TM_TRAJ_COLUMNS + s->n_extra);
            if (record_row(record, nrec, row, ncol) != 0) {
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
    for (size_t i = 0; i < s->n_result && r->status == TM_OK; i++)
        if (isinf(r->metric[i])) {
            r->status = TM_ESOLVER;
            snprintf(r->message, sizeof r->message, "metric %s is infinite", s->result[i]->name);
        }
    return r->status;
}
