/*
 * cmd_mesh.c — `terramc mesh`: a 2-D road field (or an OpenCRG file) as a TIN whose
 * vertical error is at most --max-error at every grid node, written as OFF/OBJ/PLY/STL.
 *
 * The field is generated exactly as `terramc road --width` does (tm_field_plan_create,
 * tm_field_generate; x = u from 0 along the road, v lateral with v_right = -(ny-1) dy / 2),
 * meshed by greedy Delaunay insertion (or the edge-collapse alternative), measured at every
 * node, checked (CGAL validity, manifold disc, self-intersections) and written atomically.
 * Bad input: one message on stderr, exit 2, and no file is created or truncated (the output
 * path is checked before any work). --max-memory bounds the field generation and then the
 * grid plus the TIN (tm_mesh_create_from_grid_limit). A failure of the machine is exit 1.
 */
#include "cli.h"
#include "report.h"

#include <getopt.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

#define STR2(x) #x
#define STR(x) STR2(x)

const char *const cli_help_mesh =
    "usage: terramc mesh [road options] [--max-error E] [-o FILE] [--json]\n"
    "\n"
    "Generate a 2-D road field (as `terramc road --width`) and approximate it by a TIN:\n"
    "a triangle mesh whose height differs from the field by at most E at every grid node.\n"
    "\n"
    "road (see 'terramc help road'):\n"
    "  --class X | --gd0 V  ISO 8608 class A..H (default C) or Gd(n0) in m^3\n"
    "  --waviness W         exponent w > 0 (default 2)\n"
    "  --band N1:N2         band in cycles/m (default 0.011:2.83)\n"
    "  --length L           length in m along the road (default 20)\n"
    "  --width W            lateral width in m (default 4)\n"
    "  --dx D, --dy D       spacings in m (default 0.05; dy default dx; at most 1/(2*N2))\n"
    "  --seed S             random seed (default 1); same seed, same bytes\n"
    "  --max-memory MiB     memory limit, in (0, 1e9] (default 2048), for the field (refused\n"
    "                       before any work when it needs more), then for the grid (8 bytes\n"
    "                       per node) plus the TIN: about " STR(TM_MESH_BYTES_PER_VERTEX) " bytes per vertex and\n"
    "                       " STR(TM_MESH_BYTES_PER_NODE) " per grid node (edge collapse: " STR(TM_MESH_COLLAPSE_BYTES_PER_NODE) " per node from the\n"
    "                       start); a TIN estimated from 16 sample windows to need over\n"
    "                       " STR(TM_MESH_ESTIMATE_MARGIN) " times what is left is refused at once, one that\n"
    "                       outgrows it during the build stops with a message\n"
    "  --input FILE.crg     mesh this OpenCRG grid instead of generating a road (a regular\n"
    "                       file of at most 1 GiB)\n"
    "mesh:\n"
    "  --max-error E        vertical tolerance in m, > 0 (default 0.001)\n"
    "  --algorithm A        greedy (Delaunay insertion, default) | collapse (edge\n"
    "                       collapse; fewer vertices, far slower)\n"
    "  -o FILE              .off | .obj (ASCII) | .ply (binary, doubles) | .stl (binary,\n"
    "                       floats); x along the road, y lateral (left), z up, in m\n"
    "  --json               one JSON object on stdout: vertices, faces, max_error_m,\n"
    "                       rms_error_m, grid_nodes, valid, manifold, self_intersections,\n"
    "                       seconds, ...\n"
    "\n"
    "example: terramc mesh --class C --length 20 --width 4 --max-error 0.001 -o road.ply --json\n";

enum {
    OPT_CLASS = 256, OPT_GD0, OPT_WAVINESS, OPT_BAND, OPT_LENGTH, OPT_WIDTH, OPT_DX, OPT_DY,
    OPT_SEED, OPT_MAXMEM, OPT_INPUT, OPT_MAXERR, OPT_ALGO, OPT_JSON, OPT_HELP
};

static const struct option mesh_options[] = {
    {"class", required_argument, NULL, OPT_CLASS},
    {"gd0", required_argument, NULL, OPT_GD0},
    {"waviness", required_argument, NULL, OPT_WAVINESS},
    {"band", required_argument, NULL, OPT_BAND},
    {"length", required_argument, NULL, OPT_LENGTH},
    {"width", required_argument, NULL, OPT_WIDTH},
    {"dx", required_argument, NULL, OPT_DX},
    {"dy", required_argument, NULL, OPT_DY},
    {"seed", required_argument, NULL, OPT_SEED},
    {"max-memory", required_argument, NULL, OPT_MAXMEM},
    {"input", required_argument, NULL, OPT_INPUT},
    {"max-error", required_argument, NULL, OPT_MAXERR},
    {"algorithm", required_argument, NULL, OPT_ALGO},
    {"json", no_argument, NULL, OPT_JSON},
    {"help", no_argument, NULL, OPT_HELP},
    {"output", required_argument, NULL, 'o'},
    {NULL, 0, NULL, 0}
};

typedef struct mesh_args {
    tm_road_spec spec;
    int have_class, have_gd0, json;
    double length, width, dx, dy, max_mib, max_error;
    uint64_t seed;
    tm_mesh_method method;
    const char *out, *input;
} mesh_args;

static const char *CMD = "mesh";

/* A number option that must be > 0: parse into *v or print the message. */
static int positive(const char *opt, const char *s, const char *what, const char *unit,
                    double *v)
{
    if (cli_double(CMD, opt, s, v))
        return -1;
    if (!(*v > 0.0)) {
        cli_error(CMD, "%s %s is not valid: %s must be > 0 %s", opt, s, what, unit);
        return -1;
    }
    return 0;
}

/* Parse argv into a; -1 after printing a message (exit 2), 1 for --help. */
static int parse_args(int argc, char **argv, mesh_args *a)
{
    memset(a, 0, sizeof *a);
    tm_road_spec_init(&a->spec);
    a->length = 20.0;
    a->width = 4.0;
    a->dx = 0.05;
    a->max_mib = 2048.0;
    a->max_error = 1e-3;
    a->seed = 1;
    a->method = TM_MESH_GREEDY;
    opterr = 0;
    optind = 1;
    int c, bad = 0;
    while (!bad && (c = getopt_long(argc, argv, ":o:", mesh_options, NULL)) != -1) {
        switch (c) {
        case OPT_CLASS:
            if (strlen(optarg) != 1 || tm_iso8608_class(optarg[0], &a->spec.gd0, NULL, NULL)) {
                cli_error(CMD, "--class '%s' is not an ISO 8608 class: use one of A B C D E F G H", optarg);
                bad = 1;
            }
            a->have_class = 1;
            break;
        case OPT_GD0:
            bad = positive("--gd0", optarg, "Gd(n0)", "m^3", &a->spec.gd0);
            a->have_gd0 = 1;
            break;
        case OPT_WAVINESS: bad = cli_double(CMD, "--waviness", optarg, &a->spec.waviness); break;
        case OPT_BAND: bad = cli_range(CMD, "--band", optarg, &a->spec.n1, &a->spec.n2); break;
        case OPT_LENGTH: bad = positive("--length", optarg, "the length", "m", &a->length); break;
        case OPT_WIDTH: bad = positive("--width", optarg, "the width", "m", &a->width); break;
        case OPT_DX: bad = positive("--dx", optarg, "the spacing", "m", &a->dx); break;
        case OPT_DY: bad = positive("--dy", optarg, "the lateral spacing", "m", &a->dy); break;
        case OPT_SEED: bad = cli_u64(CMD, "--seed", optarg, &a->seed); break;
        case OPT_MAXMEM:
            bad = positive("--max-memory", optarg, "the limit", "MiB", &a->max_mib);
            if (!bad && a->max_mib > 1e9) {
                cli_error(CMD, "--max-memory %s is not valid: give MiB in (0, 1e9]", optarg);
                bad = 1;
            }
            break;
        case OPT_INPUT: a->input = optarg; break;
        case OPT_MAXERR:
            bad = positive("--max-error", optarg, "the vertical tolerance", "m", &a->max_error);
            break;
        case OPT_ALGO:
            if (!strcmp(optarg, "greedy"))
                a->method = TM_MESH_GREEDY;
            else if (!strcmp(optarg, "collapse"))
                a->method = TM_MESH_COLLAPSE;
            else {
                cli_error(CMD, "--algorithm '%s' is not valid: use greedy or collapse", optarg);
                bad = 1;
            }
            break;
        case 'o': a->out = optarg; break;
        case OPT_JSON: a->json = 1; break;
        case OPT_HELP: return 1;
        default:
            cli_unknown_option(CMD, argv[optind - 1]);
            return -1;
        }
    }
    if (bad)
        return -1;
    if (optind < argc) {
        cli_error(CMD, "unexpected argument '%s'; see 'terramc help mesh'", argv[optind]);
        return -1;
    }
    if (a->have_class && a->have_gd0) {
        cli_error(CMD, "give --class or --gd0, not both");
        return -1;
    }
    if (a->dy == 0.0)
        a->dy = a->dx;
    a->spec.mem_limit = (size_t)(a->max_mib * 1048576.0);
    return 0;
}

static double now(void)
{
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

/* The grid to mesh: read from --input or generated. *z or *crg owns the heights. Returns
 * the exit status (after the message when not 0). */
static int make_grid(const mesh_args *a, tm_grid *g, double **z, tm_crg **crg)
{
    tm_error err;
    if (a->input) {
        tm_status st = tm_crg_read(a->input, crg, &err);
        if (st != TM_OK)
            return report_lib_error(CMD, st, &err, NULL);
        *g = *tm_crg_grid(*crg);
        return TM_EXIT_OK;
    }
    size_t nx = 0, ny = 0;
    if (report_samples_2d(CMD, a->length, a->dx, a->width, a->dy, a->max_mib * 1048576.0, &nx, &ny))
        return TM_EXIT_USAGE;
    if (nx < 2 || ny < 2) {
        cli_error(CMD, "--length %g m x --width %g m at dx = %g m, dy = %g m gives %zu x %zu "
                       "samples: a mesh needs at least 2 x 2 (length >= dx, width >= dy)",
                  a->length, a->width, a->dx, a->dy, nx, ny);
        return TM_EXIT_USAGE;
    }
    tm_field_plan *plan = NULL;
    tm_status st = tm_field_plan_create(&a->spec, nx, ny, a->dx, a->dy, &plan, &err);
    if (st != TM_OK)
        return report_lib_error(CMD, st, &err, "--max-memory MiB");
    *z = malloc(nx * ny * sizeof **z);
    if (!*z) {
        tm_field_plan_free(plan);
        cli_error(CMD, "out of memory for %zu x %zu samples", nx, ny);
        return TM_EXIT_FAIL;
    }
    st = tm_field_generate(plan, NULL, a->seed, 0, *z, &err);
    tm_field_plan_free(plan);
    if (st != TM_OK) {
        cli_error(CMD, "%s", err.message);
        return TM_EXIT_FAIL;
    }
    *g = (tm_grid){nx, ny, a->dx, a->dy, 0.0, -(double)(ny - 1) * a->dy / 2.0, *z};
    return TM_EXIT_OK;
}

static void print_json(const mesh_args *a, const tm_mesh_stats *s, const tm_mesh_validity *v,
                       double seconds)
{
    cJSON *j = cJSON_CreateObject();
    cJSON_AddNumberToObject(j, "vertices", (double)s->vertices);
    cJSON_AddNumberToObject(j, "faces", (double)s->faces);
    cJSON_AddNumberToObject(j, "max_error_m", s->max_error);
    cJSON_AddNumberToObject(j, "rms_error_m", s->rms_error);
    cJSON_AddNumberToObject(j, "grid_nodes", (double)s->grid_nodes);
    cJSON_AddNumberToObject(j, "tolerance_m", a->max_error);
    cJSON_AddBoolToObject(j, "valid", v->valid && v->triangles);
    cJSON_AddBoolToObject(j, "manifold", v->manifold);
    cJSON_AddBoolToObject(j, "self_intersections", v->self_intersections != 0);
    cJSON_AddBoolToObject(j, "disc", v->surface_with_boundary);
    cJSON_AddBoolToObject(j, "heightfield", v->heightfield);
    cJSON_AddNumberToObject(j, "seconds", seconds);
    cJSON_AddStringToObject(j, "algorithm", a->method == TM_MESH_GREEDY ? "greedy" : "collapse");
    if (!a->input) {
        cJSON_AddNumberToObject(j, "gd0_target", a->spec.gd0);
        cJSON_AddNumberToObject(j, "seed", (double)a->seed);
    }
    report_print_json(j);
    cJSON_Delete(j);
}

int cmd_mesh(int argc, char **argv)
{
    mesh_args a;
    int rc = parse_args(argc, argv, &a);
    if (rc == 1) {
        fputs(cli_help_mesh, stdout);
        return TM_EXIT_OK;
    }
    if (rc < 0)
        return TM_EXIT_USAGE;
    tm_error err;
    if (a.out) {
        /* the format and a usable path before any work (tm_mesh_write is atomic) */
        if (tm_mesh_check_path(a.out, &err) != TM_OK) {
            cli_error(CMD, "%s", err.message);
            return TM_EXIT_USAGE;
        }
        const char *paths[1] = {a.out};
        static const char *const opts[1] = {"-o"};
        if (report_check_outputs(CMD, paths, opts, 1, &rc))
            return rc;
    }
    tm_grid g;
    double *z = NULL;
    tm_crg *crg = NULL;
    tm_mesh *mesh = NULL;
    rc = make_grid(&a, &g, &z, &crg);
    if (rc != TM_EXIT_OK)
        goto done;
    /* --max-memory covers the grid and the TIN: the TIN gets what the grid leaves */
    double limit = a.max_mib * 1048576.0, grid_bytes = (double)g.nx * (double)g.ny * 8.0;
    if (!(grid_bytes < limit)) {
        cli_error(CMD, "the %zu x %zu grid%s%s%s takes %.0f MiB, the whole memory limit of %.0f "
                       "MiB, and leaves nothing for the TIN: raise the memory limit with "
                       "--max-memory MiB", g.nx, g.ny, a.input ? " of '" : "",
                  a.input ? a.input : "", a.input ? "'" : "", grid_bytes / 1048576.0,
                  limit / 1048576.0);
        rc = TM_EXIT_USAGE;
        goto done;
    }
    double t0 = now();
    tm_status st = tm_mesh_create_from_grid_limit(&g, a.max_error, a.method,
                                                  (size_t)(limit - grid_bytes), &mesh, &err);
    double seconds = now() - t0;
    tm_mesh_stats stats;
    tm_mesh_validity v;
    if (st == TM_OK)
        st = tm_mesh_measure(mesh, &g, &stats, &err);
    if (st == TM_OK)
        st = tm_mesh_validate(mesh, &v, &err);
    if (st != TM_OK) {
        rc = report_lib_error(CMD, st, &err, "--max-memory MiB");
        goto done;
    }
    if (!(stats.max_error <= a.max_error) || stats.uncovered_nodes || !v.surface_with_boundary ||
        !v.heightfield || v.self_intersections) {
        cli_error(CMD, "internal error: the TIN fails its checks (max error %g m, %zu nodes "
                       "uncovered, disc %d, heightfield %d, self-intersections %d); nothing written",
                  stats.max_error, stats.uncovered_nodes, v.surface_with_boundary, v.heightfield,
                  v.self_intersections);
        rc = TM_EXIT_FAIL;
        goto done;
    }
    if (a.out) {
        st = tm_mesh_write(mesh, a.out, &err);
        if (st != TM_OK) {
            /* the path was checked before the work: what fails now is the machine (no space,
             * an I/O error), whatever status the writer gives */
            cli_error(CMD, "%s", err.message);
            rc = TM_EXIT_FAIL;
            goto done;
        }
    }
    if (a.json) {
        print_json(&a, &stats, &v, seconds);
    } else {
        printf("grid            %zu x %zu nodes, dx = %g m, dy = %g m%s\n", g.nx, g.ny, g.dx, g.dy,
               a.input ? "" : " (generated road field)");
        printf("tin             %zu vertices, %zu faces (%s, %.3f s)\n", stats.vertices,
               stats.faces, a.method == TM_MESH_GREEDY ? "greedy insertion" : "edge collapse",
               seconds);
        printf("vertical error  max %.6g m (tolerance %g m), rms %.6g m over %zu nodes\n",
               stats.max_error, a.max_error, stats.rms_error, stats.grid_nodes);
        printf("checks          valid, 2-manifold disc, no self-intersections\n");
        if (a.out)
            printf("wrote           %s\n", a.out);
    }
    rc = TM_EXIT_OK;
done:
    tm_mesh_free(mesh);
    tm_crg_free(crg);
    free(z);
    return rc;
}
