/*
 * test_mesh.c — TINs of a heightfield (terrain/mesh_cgal.cpp, issue #5) and `terramc mesh`.
 *
 * Checks, independently of the library's own measurement: the OBJ a mesh is written to is
 * parsed here, every grid node is located in its triangles by this file's own barycentric
 * code (physical coordinates, floating point), and the interpolated height is within
 * max_error of the grid's; 20000 random (x, v) points each lie in exactly one triangle
 * (no gaps, no overlaps) unless they sit on an edge. Also: planes and flat grids give two
 * triangles; the edge-collapse alternative keeps the same bound; OBJ, PLY and OFF read back
 * (CGAL IO) with the same vertex and face counts and the same measured errors; CGAL's
 * validity, manifold, disc and self-intersection checks pass; every bad input of the API
 * is rejected; the memory budget refuses, stops or builds as it should; the same seed gives
 * the same bytes, and the CLI's field matches the API's. The CLI's bad input (exit 2, one
 * message, no file) lives in the catalogue, tests/badinput/mesh.cases.
 */
#include "testutil.h"

#include <cjson/cJSON.h>

#include "terramc/terrain.h"

static char dir[256];
static char bin[512];

static int setup(void **state)
{
    (void)state;
    tu_cli_open(dir, sizeof dir, bin, sizeof bin);
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    tu_cli_close(dir);
    return 0;
}

static void in_dir(char *buf, size_t len, const char *name)
{
    snprintf(buf, len, "%s/%s", dir, name);
}

/* ------------------------------------------------------------------ grids */

/* A road field as `terramc mesh` generates it: x = 0.., v centred. z is malloc'ed. */
static tm_grid road_grid(char cls, double length, double width, double d, uint64_t seed)
{
    tm_road_spec s;
    tm_road_spec_init(&s);
    assert_int_equal(tm_iso8608_class(cls, &s.gd0, NULL, NULL), TM_OK);
    size_t nx = (size_t)floor(length / d + 1e-9) + 1, ny = (size_t)floor(width / d + 1e-9) + 1;
    tm_field_plan *p;
    tm_error e;
    if (tm_field_plan_create(&s, nx, ny, d, d, &p, &e) != TM_OK)
        fail_msg("%s", e.message);
    double *z = malloc(nx * ny * sizeof *z);
    assert_non_null(z);
    assert_int_equal(tm_field_generate(p, NULL, seed, 0, z, &e), TM_OK);
    tm_field_plan_free(p);
    tm_grid g = {nx, ny, d, d, 0.0, -(double)(ny - 1) * d / 2.0, z};
    return g;
}

/* ------------------------------------------------------------------ an OBJ, parsed here */

typedef struct obj {
    double *v;   /* 3 per vertex */
    size_t *f;   /* 3 per face, 0-based */
    size_t nv, nf;
} obj;

static obj read_obj(const char *path)
{
    FILE *fp = fopen(path, "r");
    if (!fp)
        fail_msg("cannot open %s", path);
    obj o = {NULL, NULL, 0, 0};
    size_t cv = 0, cf = 0;
    char line[512];
    while (fgets(line, sizeof line, fp)) {
        if (line[0] == 'v' && line[1] == ' ') {
            if (o.nv == cv) {
                cv = cv ? 2 * cv : 1024;
                o.v = realloc(o.v, 3 * cv * sizeof *o.v);
            }
            double *p = o.v + 3 * o.nv++;
            assert_int_equal(sscanf(line + 1, "%lf %lf %lf", p, p + 1, p + 2), 3);
        } else if (line[0] == 'f' && line[1] == ' ') {
            if (o.nf == cf) {
                cf = cf ? 2 * cf : 1024;
                o.f = realloc(o.f, 3 * cf * sizeof *o.f);
            }
            size_t *t = o.f + 3 * o.nf++;
            char extra[8];
            if (sscanf(line + 1, "%zu %zu %zu %7s", t, t + 1, t + 2, extra) != 3)
                fail_msg("%s: not a triangle: %s", path, line);
            for (int k = 0; k < 3; k++) {
                if (t[k] < 1 || t[k] > o.nv)
                    fail_msg("%s: bad vertex index in %s", path, line);
                t[k]--;
            }
        }
    }
    fclose(fp);
    return o;
}

static void obj_free(obj *o)
{
    free(o->v);
    free(o->f);
}

/* Barycentric coordinates of (x, y) in triangle t of o; returns twice the signed area. */
static double bary(const obj *o, size_t t, double x, double y, double l[3])
{
    const double *a = o->v + 3 * o->f[3 * t], *b = o->v + 3 * o->f[3 * t + 1],
                 *c = o->v + 3 * o->f[3 * t + 2];
    double A = (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0]);
    l[0] = ((b[0] - x) * (c[1] - y) - (b[1] - y) * (c[0] - x)) / A;
    l[1] = ((c[0] - x) * (a[1] - y) - (c[1] - y) * (a[0] - x)) / A;
    l[2] = 1.0 - l[0] - l[1];
    return A;
}

static double tri_z(const obj *o, size_t t, const double l[3])
{
    return l[0] * o->v[3 * o->f[3 * t] + 2] + l[1] * o->v[3 * o->f[3 * t + 1] + 2] +
           l[2] * o->v[3 * o->f[3 * t + 2] + 2];
}

/* Node index range [lo, hi] of the coordinates [a, b] on an axis x0 + k d, k < n. */
static void node_range(double a, double b, double x0, double d, size_t n, size_t *lo, size_t *hi)
{
    double l = ceil((a - x0) / d - 1e-6), h = floor((b - x0) / d + 1e-6);
    *lo = l < 0 ? 0 : (size_t)l;
    *hi = h > (double)(n - 1) ? n - 1 : (size_t)h;
}

/* Twice the signed xy area of triangle t, and the node index box [i0, i1] x [j0, j1] of
 * its bounding box. */
static double tri_box(const obj *o, size_t t, const tm_grid *g, size_t *i0, size_t *i1,
                      size_t *j0, size_t *j1)
{
    double xmin = INFINITY, xmax = -INFINITY, ymin = INFINITY, ymax = -INFINITY, l[3];
    for (int k = 0; k < 3; k++) {
        const double *p = o->v + 3 * o->f[3 * t + k];
        xmin = fmin(xmin, p[0]);
        xmax = fmax(xmax, p[0]);
        ymin = fmin(ymin, p[1]);
        ymax = fmax(ymax, p[1]);
    }
    node_range(xmin, xmax, g->x0, g->dx, g->nx, i0, i1);
    node_range(ymin, ymax, g->v0, g->dy, g->ny, j0, j1);
    return bary(o, t, xmin, ymin, l);
}

/*
 * The OBJ at path against g: every node located in the triangles (bounding box, then
 * barycentric coordinates >= -1e-9), worst |z_tin - z_grid| over the triangles holding it;
 * fails if a node is in no triangle or a triangle is not counter-clockwise seen from +z.
 * Returns the max error; the RMS, vertex and face counts go to rms, nv, nf (each may be NULL).
 */
static double obj_node_error(const char *path, const tm_grid *g, double *rms, size_t *nv,
                             size_t *nf)
{
    obj o = read_obj(path);
    size_t n = g->nx * g->ny;
    double *worst = malloc(n * sizeof *worst);
    assert_non_null(worst);
    for (size_t k = 0; k < n; k++)
        worst[k] = -1.0;
    for (size_t t = 0; t < o.nf; t++) {
        size_t i0, i1, j0, j1;
        double l[3];
        if (!(tri_box(&o, t, g, &i0, &i1, &j0, &j1) > 0.0))
            fail_msg("%s: face %zu is not counter-clockwise seen from +z", path, t);
        for (size_t i = i0; i <= i1; i++)
            for (size_t j = j0; j <= j1; j++) {
                bary(&o, t, g->x0 + (double)i * g->dx, g->v0 + (double)j * g->dy, l);
                if (l[0] < -1e-9 || l[1] < -1e-9 || l[2] < -1e-9)
                    continue;
                double e = fabs(tri_z(&o, t, l) - g->z[i * g->ny + j]);
                if (e > worst[i * g->ny + j])
                    worst[i * g->ny + j] = e;
            }
    }
    double emax = 0.0, s2 = 0.0;
    for (size_t k = 0; k < n; k++) {
        if (worst[k] < 0.0)
            fail_msg("%s: grid node (%zu, %zu) lies in no triangle", path, k / g->ny, k % g->ny);
        emax = fmax(emax, worst[k]);
        s2 += worst[k] * worst[k];
    }
    if (rms)
        *rms = sqrt(s2 / (double)n);
    if (nv)
        *nv = o.nv;
    if (nf)
        *nf = o.nf;
    free(worst);
    obj_free(&o);
    return emax;
}

/* 20000 random points of the grid's rectangle: each strictly inside exactly one triangle
 * of the OBJ, or on an edge (barycentric coordinate within 1e-9 of 0) of two or more. */
static void obj_random_cover(const char *path, const tm_grid *g, uint64_t seed)
{
    obj o = read_obj(path);
    enum { NP = 20000 };
    double *px = malloc(NP * sizeof *px), *py = malloc(NP * sizeof *py);
    int *inside = calloc(NP, sizeof *inside), *edge = calloc(NP, sizeof *edge);
    assert_true(px && py && inside && edge);
    tm_rng r;
    tm_rng_init(&r, seed, 0, TM_STREAM_USER + 5);
    double W = (double)(g->nx - 1) * g->dx, H = (double)(g->ny - 1) * g->dy;
    /* bucket the points by grid cell so each triangle tests only the points near it */
    size_t cx = g->nx - 1, cy = g->ny - 1, nc = cx * cy;
    size_t *start = calloc(nc + 1, sizeof *start), *order = malloc(NP * sizeof *order);
    size_t *cell = malloc(NP * sizeof *cell);
    assert_true(start && order && cell);
    for (size_t k = 0; k < NP; k++) {
        px[k] = g->x0 + W * tm_rng_uniform(&r);
        py[k] = g->v0 + H * tm_rng_uniform(&r);
        size_t i = (size_t)((px[k] - g->x0) / g->dx), j = (size_t)((py[k] - g->v0) / g->dy);
        cell[k] = (i < cx ? i : cx - 1) * cy + (j < cy ? j : cy - 1);
        start[cell[k] + 1]++;
    }
    for (size_t c = 0; c < nc; c++)
        start[c + 1] += start[c];
    size_t *fill = malloc(nc * sizeof *fill);
    assert_non_null(fill);
    memcpy(fill, start, nc * sizeof *fill);
    for (size_t k = 0; k < NP; k++)
        order[fill[cell[k]]++] = k;
    for (size_t t = 0; t < o.nf; t++) {
        size_t i0, i1, j0, j1;
        double l[3];
        tri_box(&o, t, g, &i0, &i1, &j0, &j1);
        i0 = i0 > 0 ? i0 - 1 : 0;
        j0 = j0 > 0 ? j0 - 1 : 0;
        for (size_t i = i0; i <= i1 && i < cx; i++)
            for (size_t j = j0; j <= j1 && j < cy; j++)
                for (size_t m = start[i * cy + j]; m < start[i * cy + j + 1]; m++) {
                    size_t k = order[m];
                    bary(&o, t, px[k], py[k], l);
                    double lo = fmin(l[0], fmin(l[1], l[2]));
                    if (lo > 1e-9)
                        inside[k]++;
                    else if (lo >= -1e-9)
                        edge[k]++;
                }
    }
    for (size_t k = 0; k < NP; k++)
        if (!((inside[k] == 1 && edge[k] == 0) || (inside[k] == 0 && edge[k] >= 2)))
            fail_msg("%s: point (%g, %g) is inside %d triangles and on the edge of %d", path,
                     px[k], py[k], inside[k], edge[k]);
    free(px);
    free(py);
    free(inside);
    free(edge);
    free(start);
    free(order);
    free(cell);
    free(fill);
    obj_free(&o);
}

/* Mesh g with method, write it as OBJ, check the bound independently. Returns the mesh. */
static tm_mesh *mesh_and_check(const tm_grid *g, double tol, tm_mesh_method method,
                               const char *name)
{
    tm_mesh *m = NULL;
    tm_error e;
    if (tm_mesh_create_from_grid_method(g, tol, method, &m, &e) != TM_OK)
        fail_msg("%s", e.message);
    char p[512];
    in_dir(p, sizeof p, name);
    if (tm_mesh_write(m, p, &e) != TM_OK)
        fail_msg("%s", e.message);
    double rms;
    size_t nv, nf;
    double emax = obj_node_error(p, g, &rms, &nv, &nf);
    if (!(emax <= tol * (1.0 + 1e-12)))
        fail_msg("%s: max node error %.17g m > tolerance %g m", name, emax, tol);
    assert_int_equal(nv, tm_mesh_vertex_count(m));
    assert_int_equal(nf, tm_mesh_face_count(m));
    /* the library's own measure agrees with this file's */
    tm_mesh_stats st;
    assert_int_equal(tm_mesh_measure(m, g, &st, &e), TM_OK);
    assert_int_equal(st.grid_nodes, g->nx * g->ny);
    assert_int_equal(st.uncovered_nodes, 0);
    assert_int_equal(st.vertices, nv);
    assert_int_equal(st.faces, nf);
    assert_double_equal(st.max_error, emax, 1e-12);
    assert_double_equal(st.rms_error, rms, 1e-12);
    assert_true(st.max_error <= tol);
    return m;
}

static void assert_valid(const tm_mesh *m)
{
    tm_mesh_validity v;
    tm_error e;
    assert_int_equal(tm_mesh_validate(m, &v, &e), TM_OK);
    assert_true(v.valid);
    assert_true(v.triangles);
    assert_true(v.manifold);
    assert_false(v.closed);
    assert_int_equal(v.boundary_cycles, 1);
    assert_int_equal(v.euler, 1);
    assert_int_equal(v.self_intersections, 0);
    assert_true(v.heightfield);
    assert_true(v.surface_with_boundary);
}

/* ------------------------------------------------------------------ the bound */

static void test_error_bound_road(void **state)
{
    (void)state;
    const char classes[] = {'B', 'E'};
    const double tols[] = {5e-4, 2e-3, 1e-2};
    for (size_t c = 0; c < 2; c++) {
        tm_grid g = road_grid(classes[c], 10.0, 2.0, 0.05, 7 + c);
        size_t prev = (size_t)-1;
        for (size_t t = 0; t < 3; t++) {
            tm_mesh *m = mesh_and_check(&g, tols[t], TM_MESH_GREEDY, "road.obj");
            /* a looser tolerance never needs more vertices here, and far fewer than nodes */
            assert_true(tm_mesh_vertex_count(m) <= prev);
            assert_true(tm_mesh_vertex_count(m) < g.nx * g.ny);
            prev = tm_mesh_vertex_count(m);
            if (t == 0) {
                assert_valid(m);
                char p[512];
                in_dir(p, sizeof p, "road.obj");
                obj_random_cover(p, &g, 3 + c);
            }
            tm_mesh_free(m);
        }
        free((double *)g.z);
    }
}

/* A plane (any tilt, any frame) is two triangles; a flat grid too; a spike is local. */
static void test_plane_flat_spike(void **state)
{
    (void)state;
    size_t nx = 37, ny = 23;
    double *z = malloc(nx * ny * sizeof *z);
    tm_grid g = {nx, ny, 0.1, 0.07, 100.0, -0.77, z};
    for (size_t i = 0; i < nx; i++)
        for (size_t j = 0; j < ny; j++)
            z[i * ny + j] = 0.3 + 0.02 * (g.x0 + (double)i * g.dx) - 0.05 * (g.v0 + (double)j * g.dy);
    tm_mesh *m = mesh_and_check(&g, 1e-9, TM_MESH_GREEDY, "plane.obj");
    assert_int_equal(tm_mesh_vertex_count(m), 4);
    assert_int_equal(tm_mesh_face_count(m), 2);
    assert_valid(m);
    tm_mesh_free(m);
    for (size_t k = 0; k < nx * ny; k++)
        z[k] = 0.0;
    z[10 * ny + 11] = 0.05;
    m = mesh_and_check(&g, 1e-3, TM_MESH_GREEDY, "spike.obj");
    assert_true(tm_mesh_vertex_count(m) >= 5 && tm_mesh_vertex_count(m) <= 12);
    assert_valid(m);
    tm_mesh_free(m);
    /* a tolerance below every difference keeps every node: the full grid */
    tm_grid g2 = road_grid('C', 2.0, 1.0, 0.05, 5);
    m = mesh_and_check(&g2, 1e-300, TM_MESH_GREEDY, "all.obj");
    assert_int_equal(tm_mesh_vertex_count(m), g2.nx * g2.ny);
    assert_int_equal(tm_mesh_face_count(m), 2 * (g2.nx - 1) * (g2.ny - 1));
    assert_valid(m);
    tm_mesh_free(m);
    free((double *)g2.z);
    free(z);
}

/* The edge-collapse alternative: the same bound, a valid disc, fewer vertices. */
static void test_collapse(void **state)
{
    (void)state;
    tm_grid g = road_grid('D', 5.0, 2.0, 0.05, 3);
    tm_mesh *mc = mesh_and_check(&g, 1e-3, TM_MESH_COLLAPSE, "collapse.obj");
    assert_valid(mc);
    char p[512];
    in_dir(p, sizeof p, "collapse.obj");
    obj_random_cover(p, &g, 9);
    tm_mesh *mg = mesh_and_check(&g, 1e-3, TM_MESH_GREEDY, "greedy.obj");
    assert_true(tm_mesh_vertex_count(mc) < tm_mesh_vertex_count(mg));
    tm_mesh_free(mc);
    tm_mesh_free(mg);
    free((double *)g.z);
}

/* ------------------------------------------------------------------ files */

static void test_read_back(void **state)
{
    (void)state;
    tm_grid g = road_grid('C', 8.0, 3.0, 0.05, 11);
    tm_mesh *m = mesh_and_check(&g, 1e-3, TM_MESH_GREEDY, "m.obj");
    tm_mesh_stats s0;
    tm_error e;
    assert_int_equal(tm_mesh_measure(m, &g, &s0, &e), TM_OK);
    const char *names[] = {"m.obj", "m.ply", "m.off", "M.PLY"};
    for (size_t k = 0; k < 4; k++) {
        char p[512];
        in_dir(p, sizeof p, names[k]);
        assert_int_equal(tm_mesh_write(m, p, &e), TM_OK);
        tm_mesh *r = NULL;
        if (tm_mesh_read(p, &r, &e) != TM_OK)
            fail_msg("%s", e.message);
        assert_int_equal(tm_mesh_vertex_count(r), tm_mesh_vertex_count(m));
        assert_int_equal(tm_mesh_face_count(r), tm_mesh_face_count(m));
        tm_mesh_stats s;
        assert_int_equal(tm_mesh_measure(r, &g, &s, &e), TM_OK);
        assert_int_equal(s.uncovered_nodes, 0);
        /* 17 digits and doubles: the same numbers */
        assert_double_equal(s.max_error, s0.max_error, 0.0);
        assert_double_equal(s.rms_error, s0.rms_error, 0.0);
        assert_valid(r);
        tm_mesh_free(r);
    }
    /* STL: 32-bit floats; the faces survive, the heights to float precision */
    char p[512];
    in_dir(p, sizeof p, "m.stl");
    assert_int_equal(tm_mesh_write(m, p, &e), TM_OK);
    tm_mesh *r = NULL;
    assert_int_equal(tm_mesh_read(p, &r, &e), TM_OK);
    assert_int_equal(tm_mesh_face_count(r), tm_mesh_face_count(m));
    tm_mesh_stats s;
    assert_int_equal(tm_mesh_measure(r, &g, &s, &e), TM_OK);
    assert_true(s.max_error <= 1e-3 + 1e-6);
    tm_mesh_free(r);
    tm_mesh_free(m);
    free((double *)g.z);
}

/* ------------------------------------------------------------------ bad input, API */

/* The memory budget (issue #16): refused up front when the estimate is far over, stopped
 * during the build when it runs over, built when it fits; the full build is the same mesh
 * with or without a budget. 512 x 512 class C at 1 mm keeps about 87 000 vertices. */
static void test_budget(void **state)
{
    (void)state;
    tm_grid g = road_grid('C', 25.55, 25.55, 0.05, 1);
    assert_int_equal(g.nx, 512);
    size_t nodes = g.nx * g.ny;
    tm_mesh *m = NULL, *ref = NULL;
    tm_error e;
    assert_int_equal(tm_mesh_create_from_grid(&g, 1e-3, &ref, &e), TM_OK);
    size_t V = tm_mesh_vertex_count(ref);
    assert_true(V > 60000 && V < 120000);
    double need = (double)nodes * TM_MESH_BYTES_PER_NODE + (double)V * TM_MESH_BYTES_PER_VERTEX;
    /* far below the estimate: refused before the build, naming the estimate */
    assert_int_equal(tm_mesh_create_from_grid_limit(&g, 1e-3, TM_MESH_GREEDY,
                                                    (size_t)(need / 2.0), &m, &e), TM_ELIMIT);
    assert_null(m);
    assert_non_null(strstr(e.message, "estimated from 16 sample windows"));
    assert_non_null(strstr(e.message, "raise the memory limit"));
    /* within the estimate's margin but below the need: the build stops at the limit */
    assert_int_equal(tm_mesh_create_from_grid_limit(&g, 1e-3, TM_MESH_GREEDY,
                                                    (size_t)(need * 0.8), &m, &e), TM_ELIMIT);
    assert_null(m);
    assert_non_null(strstr(e.message, "outgrew the memory limit"));
    /* the per-node arrays alone over the limit */
    assert_int_equal(tm_mesh_create_from_grid_limit(&g, 1e-3, TM_MESH_GREEDY, nodes, &m, &e),
                     TM_ELIMIT);
    assert_non_null(strstr(e.message, "per-node arrays"));
    /* edge collapse needs its full grid mesh from the start */
    assert_int_equal(tm_mesh_create_from_grid_limit(&g, 1e-3, TM_MESH_COLLAPSE,
                                                    (size_t)(need * 2.0), &m, &e), TM_ELIMIT);
    assert_non_null(strstr(e.message, "edge collapse"));
    /* enough: the same TIN as without a budget */
    assert_int_equal(tm_mesh_create_from_grid_limit(&g, 1e-3, TM_MESH_GREEDY,
                                                    (size_t)(need * 1.1), &m, &e), TM_OK);
    assert_int_equal(tm_mesh_vertex_count(m), V);
    assert_int_equal(tm_mesh_face_count(m), tm_mesh_face_count(ref));
    tm_mesh_free(m);
    tm_mesh_free(ref);
    free((double *)g.z);
}

static void expect_einval(tm_status st, const tm_error *e, const char *needle)
{
    assert_int_equal(st, TM_EINVAL);
    if (!strstr(e->message, needle))
        fail_msg("message '%s' lacks '%s'", e->message, needle);
}

/* tm_mesh_arrays: the numbering of the OFF file, every vertex a grid node, faces CCW. */
static void test_arrays(void **state)
{
    (void)state;
    tm_grid g = road_grid('C', 6.0, 2.0, 0.1, 5);
    tm_mesh *m = mesh_and_check(&g, 1e-3, TM_MESH_GREEDY, "a.obj");
    size_t nv = tm_mesh_vertex_count(m), nf = tm_mesh_face_count(m);
    double *v = malloc(3 * nv * sizeof *v);
    int64_t *f = malloc(3 * nf * sizeof *f);
    assert_non_null(v);
    assert_non_null(f);
    tm_error e;
    assert_int_equal(tm_mesh_arrays(m, v, f, &e), TM_OK);
    assert_int_equal(tm_mesh_arrays(m, NULL, NULL, &e), TM_OK);
    char p[512];
    in_dir(p, sizeof p, "a.off");
    assert_int_equal(tm_mesh_write(m, p, &e), TM_OK);
    FILE *fp = fopen(p, "r");
    assert_non_null(fp);
    char magic[8];
    size_t fnv, fnf, ne;
    assert_int_equal(fscanf(fp, "%7s %zu %zu %zu", magic, &fnv, &fnf, &ne), 4);
    assert_string_equal(magic, "OFF");
    assert_int_equal(fnv, nv);
    assert_int_equal(fnf, nf);
    for (size_t k = 0; k < nv; k++) {
        double x, y, z;
        assert_int_equal(fscanf(fp, "%lf %lf %lf", &x, &y, &z), 3);
        assert_double_equal(v[3 * k], x, 0.0); /* 17 digits: exact */
        assert_double_equal(v[3 * k + 1], y, 0.0);
        assert_double_equal(v[3 * k + 2], z, 0.0);
        double ix = (x - g.x0) / g.dx, iy = (y - g.v0) / g.dy;
        assert_true(fabs(ix - round(ix)) < 1e-9 && fabs(iy - round(iy)) < 1e-9);
    }
    for (size_t k = 0; k < nf; k++) {
        long a, b, c;
        int three;
        assert_int_equal(fscanf(fp, "%d %ld %ld %ld", &three, &a, &b, &c), 4);
        assert_int_equal(three, 3);
        assert_int_equal(f[3 * k], a);
        assert_int_equal(f[3 * k + 1], b);
        assert_int_equal(f[3 * k + 2], c);
        const double *pa = v + 3 * a, *pb = v + 3 * b, *pc = v + 3 * c;
        double area2 = (pb[0] - pa[0]) * (pc[1] - pa[1]) - (pb[1] - pa[1]) * (pc[0] - pa[0]);
        assert_true(area2 > 0.0); /* counter-clockwise seen from +z */
    }
    fclose(fp);
    expect_einval(tm_mesh_arrays(NULL, v, f, &e), &e, "no mesh");
    free(v);
    free(f);
    tm_mesh_free(m);
    free((double *)g.z);
}

static void test_bad_api(void **state)
{
    (void)state;
    double z[12] = {0};
    tm_grid g = {4, 3, 0.1, 0.1, 0.0, 0.0, z};
    tm_mesh *m = (tm_mesh *)1;
    tm_error e;
    expect_einval(tm_mesh_create_from_grid(&g, 0.0, &m, &e), &e, "max_error = 0");
    assert_null(m);
    expect_einval(tm_mesh_create_from_grid(&g, -1e-3, &m, &e), &e, "> 0 m");
    expect_einval(tm_mesh_create_from_grid(&g, NAN, &m, &e), &e, "nan");
    expect_einval(tm_mesh_create_from_grid(&g, INFINITY, &m, &e), &e, "finite");
    expect_einval(tm_mesh_create_from_grid(NULL, 1e-3, &m, &e), &e, "NULL");
    expect_einval(tm_mesh_create_from_grid_method(&g, 1e-3, (tm_mesh_method)7, &m, &e), &e,
                  "method 7");
    tm_grid small = {1, 3, 0.1, 0.1, 0.0, 0.0, z};
    expect_einval(tm_mesh_create_from_grid(&small, 1e-3, &m, &e), &e, "1 x 3");
    tm_grid empty = {0, 0, 0.1, 0.1, 0.0, 0.0, z};
    expect_einval(tm_mesh_create_from_grid(&empty, 1e-3, &m, &e), &e, "at least 2 x 2");
    tm_grid bad_dx = {4, 3, 0.0, 0.1, 0.0, 0.0, z};
    expect_einval(tm_mesh_create_from_grid(&bad_dx, 1e-3, &m, &e), &e, "dx = 0");
    z[2 * 3 + 1] = NAN;
    expect_einval(tm_mesh_create_from_grid(&g, 1e-3, &m, &e), &e, "node (2, 1)");
    z[2 * 3 + 1] = INFINITY;
    expect_einval(tm_mesh_create_from_grid(&g, 1e-3, &m, &e), &e, "finite heights");
    z[2 * 3 + 1] = 0.0;
    assert_null(m);

    /* formats and files */
    expect_einval(tm_mesh_check_path("road.png", &e), &e, ".off, .obj, .ply or .stl");
    expect_einval(tm_mesh_check_path("road", &e), &e, "unsupported");
    assert_int_equal(tm_mesh_check_path("dir.v2/road.Obj", &e), TM_OK);
    assert_int_equal(tm_mesh_create_from_grid(&g, 1e-3, &m, &e), TM_OK);
    char p[512];
    in_dir(p, sizeof p, "x.png");
    expect_einval(tm_mesh_write(m, p, &e), &e, "unsupported");
    assert_false(tu_exists(p));
    assert_int_equal(tm_mesh_write(m, "/nonexistent/dir/x.ply", &e), TM_EIO);
    assert_non_null(strstr(e.message, "No such file or directory")); /* the errno text */
    assert_non_null(strstr(e.message, "/nonexistent/dir/x.ply"));
    /* measured against a grid it does not sit on */
    tm_grid other = {4, 3, 0.1, 0.1, 0.05, 0.0, z};
    tm_mesh_stats st;
    expect_einval(tm_mesh_measure(m, &other, &st, &e), &e, "not on a node");
    tm_mesh_free(m);
    tm_mesh_free(NULL);

    tm_mesh *r = NULL;
    /* a path that cannot be read, or is not a regular file: bad input, refused unread */
    assert_int_equal(tm_mesh_read("/nonexistent/x.obj", &r, &e), TM_EINVAL);
    assert_null(r);
    in_dir(p, sizeof p, "adir.obj");
    assert_int_equal(mkdir(p, 0700), 0);
    assert_int_equal(tm_mesh_read(p, &r, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "a directory"));
    rmdir(p);
    in_dir(p, sizeof p, "fifo.off");
    assert_int_equal(mkfifo(p, 0600), 0);
    assert_int_equal(tm_mesh_read(p, &r, &e), TM_EINVAL);
    assert_non_null(strstr(e.message, "a FIFO"));
    unlink(p);
    assert_null(r);
    in_dir(p, sizeof p, "junk.off");
    FILE *f = fopen(p, "w");
    fputs("OFF\n3 1 0\n0 0 0\nnot a number\n", f);
    fclose(f);
    assert_int_equal(tm_mesh_read(p, &r, &e), TM_EFORMAT);
    assert_null(r);
}

/* ------------------------------------------------------------------ the command line */

static int run(const char *args)
{
    return tu_cli_run(bin, dir, args);
}

static char *read_in_dir(const char *name)
{
    return tu_slurp_in(dir, name);
}

/* One bad input (every '@' in args stands for the test directory; outputs go to @/bad):
 * exit 2, one line on stderr containing needle, no mesh file, no temporary file. */
static cJSON *stdout_json(void)
{
    char *s = read_in_dir("out.txt");
    assert_non_null(s);
    cJSON *j = cJSON_Parse(s);
    if (!j)
        fail_msg("stdout is not JSON: %s", s);
    free(s);
    return j;
}

static double jnum(const cJSON *j, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(j, key);
    if (!cJSON_IsNumber(v))
        fail_msg("JSON key %s missing or not a number", key);
    return v->valuedouble;
}

static int jbool(const cJSON *j, const char *key)
{
    const cJSON *v = cJSON_GetObjectItemCaseSensitive(j, key);
    if (!cJSON_IsBool(v))
        fail_msg("JSON key %s missing or not a boolean", key);
    return cJSON_IsTrue(v);
}

static int same_file(const char *a, const char *b)
{
    return tu_system("cmp -s '%s/%s' '%s/%s'", dir, a, dir, b) == 0;
}

/* JSON keys; the CLI's field equals the API's; same seed, same bytes; other seed differs. */
static void test_cli_json_and_determinism(void **state)
{
    (void)state;
    char cmd[1024];
    const char *args = "--class E --length 6 --width 2 --max-error 0.002";
    snprintf(cmd, sizeof cmd, "mesh %s --seed 4 -o '%s/a.ply' --json", args, dir);
    assert_int_equal(run(cmd), 0);
    cJSON *j = stdout_json();
    tm_grid g = road_grid('E', 6.0, 2.0, 0.05, 4);
    assert_double_equal(jnum(j, "grid_nodes"), (double)(g.nx * g.ny), 0);
    assert_true(jnum(j, "max_error_m") <= 0.002);
    assert_true(jnum(j, "rms_error_m") > 0.0 && jnum(j, "rms_error_m") < jnum(j, "max_error_m"));
    assert_true(jnum(j, "vertices") > 4 && jnum(j, "faces") > 2);
    assert_true(jnum(j, "seconds") >= 0.0);
    assert_true(jbool(j, "valid"));
    assert_true(jbool(j, "manifold"));
    assert_false(jbool(j, "self_intersections"));
    /* the API's mesh of the API's field gives the same bytes */
    tm_mesh *m;
    tm_error e;
    assert_int_equal(tm_mesh_create_from_grid(&g, 0.002, &m, &e), TM_OK);
    assert_double_equal(jnum(j, "vertices"), (double)tm_mesh_vertex_count(m), 0);
    assert_double_equal(jnum(j, "faces"), (double)tm_mesh_face_count(m), 0);
    char p[512];
    in_dir(p, sizeof p, "api.ply");
    assert_int_equal(tm_mesh_write(m, p, &e), TM_OK);
    assert_true(same_file("a.ply", "api.ply"));
    tm_mesh_free(m);
    cJSON_Delete(j);

    snprintf(cmd, sizeof cmd, "mesh %s --seed 4 -o '%s/b.ply'", args, dir);
    assert_int_equal(run(cmd), 0);
    assert_true(same_file("a.ply", "b.ply"));
    snprintf(cmd, sizeof cmd, "mesh %s --seed 4 -o '%s/a.obj'", args, dir);
    assert_int_equal(run(cmd), 0);
    snprintf(cmd, sizeof cmd, "mesh %s --seed 4 -o '%s/b.obj'", args, dir);
    assert_int_equal(run(cmd), 0);
    assert_true(same_file("a.obj", "b.obj"));
    in_dir(p, sizeof p, "a.obj");
    assert_true(obj_node_error(p, &g, NULL, NULL, NULL) <= 0.002);
    snprintf(cmd, sizeof cmd, "mesh %s --seed 5 -o '%s/c.ply'", args, dir);
    assert_int_equal(run(cmd), 0);
    assert_false(same_file("a.ply", "c.ply"));
    free((double *)g.z);

    /* help, text output, an OpenCRG input */
    assert_int_equal(run("help mesh"), 0);
    char *s = read_in_dir("out.txt");
    assert_non_null(strstr(s, "--max-error"));
    free(s);
    assert_int_equal(run("mesh --help"), 0);
    snprintf(cmd, sizeof cmd, "road --class C --length 4 --width 1 -o '%s/f.crg'", dir);
    assert_int_equal(run(cmd), 0);
    snprintf(cmd, sizeof cmd, "mesh --input '%s/f.crg' --max-error 0.001 -o '%s/f.off'", dir, dir);
    assert_int_equal(run(cmd), 0);
    s = read_in_dir("out.txt");
    assert_non_null(strstr(s, "81 x 21 nodes"));
    free(s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_error_bound_road),
        cmocka_unit_test(test_plane_flat_spike),
        cmocka_unit_test(test_collapse),
        cmocka_unit_test(test_read_back),
        cmocka_unit_test(test_arrays),
        cmocka_unit_test(test_bad_api),
        cmocka_unit_test(test_budget),
        cmocka_unit_test(test_cli_json_and_determinism),
    };
    return cmocka_run_group_tests_name("meshes", tests, setup, teardown);
}
