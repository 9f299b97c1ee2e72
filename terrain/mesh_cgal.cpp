/*
 * mesh_cgal.cpp — triangulated irregular networks (TINs) of a heightfield, through CGAL 5.5.
 * The only C++ file of terrain/: it implements the "meshes" section of terramc/terrain.h
 * behind a C API (no exception crosses it: every entry point catches everything and maps it
 * to TM_ENOMEM or TM_EINTERNAL with a message).
 *
 * Greedy insertion (Garland & Heckbert 1995, algorithm III "greedy insertion with a priority
 * queue"): a Delaunay triangulation of the grid's xy projection
 * (CGAL::Delaunay_triangulation_2 over CGAL::Projection_traits_xy_3) starts from the four
 * corners. Every finite face knows its worst grid node — the node inside the closed triangle
 * with the largest vertical error |z_grid - z_plane| — found by scan conversion of the
 * triangle in grid-index space (exact integer edge functions; the plane is interpolated with
 * barycentric weights taken from the same integers). Faces whose worst error exceeds
 * max_error sit in a max-heap keyed by that error; the top node is inserted (located from its
 * face as a hint), and only the faces incident to the new vertex — exactly the faces the
 * insertion and its Delaunay flips changed — are rescanned and pushed with a new stamp;
 * entries with an old stamp are skipped when popped. It stops when no face has a node off by
 * more than max_error, so the bound holds at every node by construction. A node is inserted
 * at most once (a face never reports its own vertices), so it always terminates.
 *
 * Edge collapse (for comparison, docs/mesh.md): the full grid mesh (two triangles per cell)
 * simplified by CGAL::Surface_mesh_simplification::edge_collapse with halfedge collapses
 * (the kept endpoint's position), a cost equal to the exact vertical error of the collapsed
 * star at the grid nodes it covers, and a stop predicate "cost > max_error". Collapses that
 * fold a triangle in xy or move the rectangle's boundary are refused.
 *
 * Both produce a list of grid nodes and counter-clockwise (seen from +z) node triangles,
 * sorted into a canonical order and stored as a CGAL::Surface_mesh: vertex k = the k-th used
 * node in grid order, at (x0 + ix dx, v0 + iy dy, z) [m]. Files: CGAL's OFF, OBJ (ASCII, 17
 * digits), PLY (binary little-endian doubles), STL (binary, 32-bit floats) writers, into a
 * temporary file beside the target that is renamed when complete (tm_atomic_*). Checks: CGAL
 * is_valid_polygon_mesh, is_triangle_mesh, is_closed, Polygon_mesh_processing
 * non_manifold_vertices, extract_boundary_cycles and does_self_intersect.
 *
 * References: M. Garland, P. S. Heckbert, "Fast polygonal approximation of terrains and
 * height fields", CMU-CS-95-181 (1995); CGAL 5.5 manual: 2D Triangulation (Yvinec), Surface
 * Mesh (Sieger, Botsch), Triangulated Surface Mesh Simplification (Cacciola, Rouxel-Labbe,
 * Şenbaşlar), Polygon Mesh Processing (Loriot, Rouxel-Labbe, Tournois, Yaz), I/O Streams.
 */
#include "terramc/terrain.h"
#include "input_util.h"

#include <algorithm>
#include <array>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <new>
#include <queue>
#include <string>
#include <type_traits>
#include <vector>

/* GCC 12 at -O1 with sanitizers reports -Wmaybe-uninitialized inside CGAL's IO builders
 * (a default-constructed Constant_property_map, CGAL/property_map.h); only for these. */
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmaybe-uninitialized"
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/Projection_traits_xy_3.h>
#include <CGAL/Delaunay_triangulation_2.h>
#include <CGAL/Triangulation_vertex_base_with_info_2.h>
#include <CGAL/Triangulation_face_base_with_info_2.h>
#include <CGAL/Surface_mesh.h>
#include <CGAL/boost/graph/helpers.h>
#include <CGAL/boost/graph/IO/OBJ.h>
#include <CGAL/boost/graph/IO/STL.h>
#include <CGAL/Surface_mesh/IO/OFF.h>
#include <CGAL/Surface_mesh/IO/PLY.h>
#include <CGAL/Polygon_mesh_processing/border.h>
#include <CGAL/Polygon_mesh_processing/manifoldness.h>
#include <CGAL/Polygon_mesh_processing/self_intersections.h>
#include <CGAL/Surface_mesh_simplification/edge_collapse.h>
#pragma GCC diagnostic pop

namespace {

using K = CGAL::Exact_predicates_inexact_constructions_kernel;
using Point = K::Point_3;
using Mesh = CGAL::Surface_mesh<Point>;

/* ------------------------------------------------------------------ grid access */

/* A triangle corner in grid-index space. */
struct Node {
    int64_t i, j;  /* ix, iy */
    double z;      /* height used for the plane */
};

/* The grid and its frame. Nodes are numbered n = ix*ny + iy as in tm_grid. */
struct Grid {
    const tm_grid *g;
    int64_t nx, ny;
    Node node(uint32_t n) const
    {
        int64_t i = (int64_t)n / ny, j = (int64_t)n % ny;
        return Node{i, j, g->z[n]};
    }
    uint32_t index(int64_t i, int64_t j) const { return (uint32_t)(i * ny + j); }
};

tm_status check_grid(const tm_grid *g, tm_error *err)
{
    if (!g || !g->z)
        return tm_error_set(err, TM_EINVAL, "no grid given (NULL)");
    if (g->nx < 2 || g->ny < 2)
        return tm_error_set(err, TM_EINVAL,
                            "grid of %zu x %zu samples: a mesh needs at least 2 x 2 samples",
                            g->nx, g->ny);
    if (!(g->dx > 0.0 && std::isfinite(g->dx)) || !(g->dy > 0.0 && std::isfinite(g->dy)))
        return tm_error_set(err, TM_EINVAL,
                            "grid spacing dx = %g m, dy = %g m: both must be finite and > 0",
                            g->dx, g->dy);
    if (!std::isfinite(g->x0) || !std::isfinite(g->v0))
        return tm_error_set(err, TM_EINVAL, "grid origin (%g, %g) m is not finite", g->x0, g->v0);
    if (g->nx > UINT32_MAX / g->ny)
        return tm_error_set(err, TM_ELIMIT,
                            "grid of %zu x %zu samples: a mesh takes at most 4294967295 nodes",
                            g->nx, g->ny);
    size_t n = g->nx * g->ny;
    for (size_t k = 0; k < n; k++)
        if (!std::isfinite(g->z[k]))
            return tm_error_set(err, TM_EINVAL,
                                "grid height at node (%zu, %zu) (x = %g m, v = %g m) is %g: "
                                "a mesh needs finite heights",
                                k / g->ny, k % g->ny, g->x0 + (double)(k / g->ny) * g->dx,
                                g->v0 + (double)(k % g->ny) * g->dy, g->z[k]);
    return TM_OK;
}

/* The smallest j with A j + B >= 0 (A > 0), or the largest (A < 0): a floating-point
 * quotient corrected to the exact integer answer (an integer division per edge and row
 * would cost more than the row's nodes). */
int64_t first_inside(int64_t A, int64_t B)
{
    int64_t j = (int64_t)std::ceil((double)-B / (double)A);
    while (A * j + B < 0)
        j++;
    while (A * (j - 1) + B >= 0)
        j--;
    return j;
}
int64_t last_inside(int64_t A, int64_t B)
{
    int64_t j = (int64_t)std::floor((double)-B / (double)A);
    while (A * j + B < 0)
        j--;
    while (A * (j + 1) + B >= 0)
        j++;
    return j;
}

/* Visit every grid node (i, j) of the closed triangle a, b, c (counter-clockwise in index
 * space, i.e. seen from +z) as visit(i, j, z_plane, at_vertex). The edge function of edge
 * p->q at (i, j) is E = (q.i - p.i)(j - p.j) - (q.j - p.j)(i - p.i), >= 0 inside; in a row
 * of fixed i it is linear in j, so each row's span comes from three exact integer bounds.
 * The plane height is the barycentric blend (E_bc z_a + E_ca z_b + E_ab z_c) / (2 area);
 * at_vertex marks the three corners, where the blend is replaced by the corner's z. */
template <class Visit>
void scan_triangle(const Node &a, const Node &b, const Node &c, int64_t ny, Visit &&visit)
{
    const Node *v[3] = {&a, &b, &c};
    int64_t area2 = (b.i - a.i) * (c.j - a.j) - (b.j - a.j) * (c.i - a.i);
    if (area2 <= 0)
        return;
    double inv = 1.0 / (double)area2;
    int64_t imin = std::min({a.i, b.i, c.i}), imax = std::max({a.i, b.i, c.i});
    for (int64_t i = imin; i <= imax; i++) {
        int64_t jlo = 0, jhi = ny - 1;
        int64_t e0[3], step[3]; /* edge k (opposite corner k) at j = 0, and its slope in j */
        for (int k = 0; k < 3; k++) {
            const Node &p = *v[(k + 1) % 3], &q = *v[(k + 2) % 3];
            int64_t A = q.i - p.i, B = -A * p.j - (q.j - p.j) * (i - p.i);
            e0[k] = B;
            step[k] = A;
            if (A > 0)
                jlo = std::max(jlo, first_inside(A, B));
            else if (A < 0)
                jhi = std::min(jhi, last_inside(A, B));
            else if (B < 0)
                jhi = -1;
        }
        for (int64_t j = jlo; j <= jhi; j++) {
            int64_t w0 = e0[0] + step[0] * j, w1 = e0[1] + step[1] * j, w2 = e0[2] + step[2] * j;
            if (w0 == area2)
                visit(i, j, a.z, true);
            else if (w1 == area2)
                visit(i, j, b.z, true);
            else if (w2 == area2)
                visit(i, j, c.z, true);
            else
                visit(i, j, ((double)w0 * a.z + (double)w1 * b.z + (double)w2 * c.z) * inv,
                      false);
        }
    }
}

/* The worst node of triangle (a, b, c) against the grid: its index and vertical error.
 * Corners are not candidates. err = -1 when the triangle holds no other node. */
struct Worst {
    uint32_t node;
    double err;
};

Worst worst_node(const Grid &G, const Node &a, const Node &b, const Node &c)
{
    Worst w{0, -1.0};
    const double *z = G.g->z;
    int64_t ny = G.ny;
    scan_triangle(a, b, c, ny, [&](int64_t i, int64_t j, double zp, bool corner) {
        double e = std::fabs(z[i * ny + j] - zp);
        if (e > w.err && !corner) {
            w.err = e;
            w.node = (uint32_t)(i * ny + j);
        }
    });
    return w;
}

/* ------------------------------------------------------------------ the TIN as node lists */

/* A TIN over grid nodes: used node numbers and counter-clockwise triangles of them. */
struct Tin {
    std::vector<uint32_t> nodes;
    std::vector<std::array<uint32_t, 3>> tris;
};

/* Canonical Surface_mesh of a TIN: vertices in grid order, each triangle rotated to start at
 * its smallest vertex, triangles sorted. Output bytes then depend only on the TIN. */
tm_status tin_to_mesh(const Grid &G, Tin &t, Mesh &sm, tm_error *err)
{
    std::sort(t.nodes.begin(), t.nodes.end());
    std::vector<uint32_t> vid((size_t)(G.nx * G.ny)); /* node -> vertex number */
    for (size_t k = 0; k < t.nodes.size(); k++)
        vid[t.nodes[k]] = (uint32_t)k;
    for (auto &f : t.tris) {
        for (auto &n : f)
            n = vid[n];
        std::rotate(f.begin(), std::min_element(f.begin(), f.end()), f.end());
    }
    std::sort(t.tris.begin(), t.tris.end());
    sm.clear();
    sm.reserve((Mesh::size_type)t.nodes.size(), (Mesh::size_type)(t.nodes.size() + t.tris.size()),
               (Mesh::size_type)t.tris.size());
    const tm_grid *g = G.g;
    for (uint32_t n : t.nodes) {
        Node p = G.node(n);
        sm.add_vertex(Point(g->x0 + (double)p.i * g->dx, g->v0 + (double)p.j * g->dy, p.z));
    }
    for (const auto &f : t.tris)
        if (sm.add_face(Mesh::Vertex_index(f[0]), Mesh::Vertex_index(f[1]),
                        Mesh::Vertex_index(f[2])) == Mesh::null_face())
            return tm_error_set(err, TM_EINTERNAL,
                                "TIN triangle (%u, %u, %u) is not manifold (a bug)", f[0], f[1],
                                f[2]);
    return TM_OK;
}

/* ------------------------------------------------------------------ greedy insertion */

using Gt = CGAL::Projection_traits_xy_3<K>;
struct Face_info {
    uint64_t stamp = 0; /* changes whenever the face is rescanned */
    uint32_t worst = 0; /* its worst node at that scan */
};
using Vb = CGAL::Triangulation_vertex_base_with_info_2<uint32_t, Gt>;
using Fb = CGAL::Triangulation_face_base_with_info_2<Face_info, Gt>;
using Tds = CGAL::Triangulation_data_structure_2<Vb, Fb>;
using Delaunay = CGAL::Delaunay_triangulation_2<Gt, Tds>;

/* A heap entry: a face's worst error when it was scanned (24 bytes: the heap's sifting is
 * a large part of the run time). */
struct Candidate {
    double err;
    uint64_t stamp;
    Delaunay::Face_handle face;
    /* max-heap on err; equal errors: the earlier scan first (deterministic on any library) */
    bool operator<(const Candidate &o) const
    {
        return err < o.err || (err == o.err && stamp > o.stamp);
    }
};

/* The memory budget of a TIN build (bytes; limit 0 = none): a fixed part per grid node and
 * a part per TIN vertex, plus the greedy heap's storage (see tm_mesh_create_from_grid_limit
 * in terramc/terrain.h for the constants and what they cover). */
struct Budget {
    double limit;   /* bytes, 0 = unlimited */
    double fixed;   /* nodes * TM_MESH_BYTES_PER_NODE */
    size_t nodes;
    bool over(size_t vertices, size_t heap_entries) const
    {
        if (limit <= 0.0)
            return false;
        /* a std::vector grows by doubling: up to twice the entries in storage */
        double heap = 2.0 * (double)heap_entries * (double)sizeof(Candidate);
        return fixed + (double)vertices * TM_MESH_BYTES_PER_VERTEX + heap > limit;
    }
    tm_status fail(size_t vertices, tm_error *err) const
    {
        return tm_error_set(err, TM_ELIMIT,
                            "the TIN outgrew the memory limit of %.0f MiB at %zu vertices (of "
                            "the grid's %zu nodes; about %d bytes per vertex and %d per node): "
                            "raise the vertical tolerance, coarsen the grid, or raise the "
                            "memory limit",
                            limit / 1048576.0, vertices, nodes, TM_MESH_BYTES_PER_VERTEX,
                            TM_MESH_BYTES_PER_NODE);
    }
};

tm_status greedy_tin(const Grid &G, double max_error, const Budget &budget, Tin &tin,
                     tm_error *err)
{
    const tm_grid *g = G.g;
    Delaunay dt;
    auto point = [&](uint32_t n) {
        Node p = G.node(n);
        return Point((double)p.i * g->dx, (double)p.j * g->dy, p.z);
    };
    auto corner = [&](Delaunay::Face_handle f, int k) { return G.node(f->vertex(k)->info()); };
    const uint32_t corners[4] = {G.index(0, 0), G.index(G.nx - 1, 0), G.index(G.nx - 1, G.ny - 1),
                                 G.index(0, G.ny - 1)};
    for (uint32_t n : corners)
        dt.insert(point(n))->info() = n;

    std::priority_queue<Candidate> pq;
    uint64_t stamp = 0;
    auto rescan = [&](Delaunay::Face_handle f) {
        Worst w = worst_node(G, corner(f, 0), corner(f, 1), corner(f, 2));
        f->info().stamp = ++stamp;
        f->info().worst = w.node;
        if (w.err > max_error)
            pq.push(Candidate{w.err, stamp, f});
    };
    for (auto f : dt.finite_face_handles())
        rescan(f);
    while (!pq.empty()) {
        Candidate c = pq.top();
        pq.pop();
        if (c.face->info().stamp != c.stamp)
            continue; /* the face changed since this entry was pushed */
        uint32_t node = c.face->info().worst;
        size_t before = dt.number_of_vertices();
        Delaunay::Vertex_handle v = dt.insert(point(node), c.face);
        if (dt.number_of_vertices() != before + 1) /* never: a face never reports a corner */
            return tm_error_set(err, TM_EINTERNAL, "greedy insertion: node %u is already a "
                                                   "vertex (a bug)", node);
        v->info() = node;
        Delaunay::Face_circulator fc = dt.incident_faces(v), end = fc;
        do {
            if (!dt.is_infinite(fc))
                rescan(fc);
        } while (++fc != end);
        if (budget.over(dt.number_of_vertices(), pq.size()))
            return budget.fail(dt.number_of_vertices(), err);
    }

    tin.nodes.clear();
    tin.tris.clear();
    tin.nodes.reserve(dt.number_of_vertices());
    tin.tris.reserve(dt.number_of_faces());
    for (auto v : dt.finite_vertex_handles())
        tin.nodes.push_back(v->info());
    for (auto f : dt.finite_face_handles())
        tin.tris.push_back({f->vertex(0)->info(), f->vertex(1)->info(), f->vertex(2)->info()});
    return TM_OK;
}

/* ------------------------------------------------------------------ bounded-error edge collapse */

namespace SMS = CGAL::Surface_mesh_simplification;
using Profile = SMS::Edge_profile<Mesh>;

/* Which vertex a collapse keeps and the error it leaves (shared by placement and cost). */
struct Collapse_state {
    const Grid *G;
    double max_error;
    Node node_of(const Point &p) const
    {
        return Node{std::llround(p.x() / G->g->dx), std::llround(p.y() / G->g->dy), p.z()};
    }
    bool corner(const Node &n) const
    {
        return (n.i == 0 || n.i == G->nx - 1) && (n.j == 0 || n.j == G->ny - 1);
    }
    /* May the vertex at r move onto k? Interior vertices may; a boundary vertex only along
     * its side of the rectangle, and the four corners never. */
    bool may_remove(const Node &r, const Node &k) const
    {
        if (corner(r))
            return false;
        if (r.i == 0 || r.i == G->nx - 1)
            return k.i == r.i;
        if (r.j == 0 || r.j == G->ny - 1)
            return k.j == r.j;
        return true;
    }
    /* Largest vertical error at the grid nodes of the triangles that change when the vertex
     * moved moves onto kept's position, or +inf when a triangle would fold or degenerate in
     * xy. The scan stops at the first error above max_error (the collapse is refused then,
     * however large the error). */
    double error(const Profile &pr, Mesh::Vertex_index moved, const Node &kept) const
    {
        const Mesh &sm = pr.surface_mesh();
        double e = 0.0;
        for (const auto &t : pr.triangles()) {
            if (t.v1 != moved || t.v0 == pr.v0() || t.v0 == pr.v1() || t.v2 == pr.v0() ||
                t.v2 == pr.v1())
                continue; /* unchanged, or one of the two faces the collapse removes */
            Node a = node_of(sm.point(t.v0)), b = node_of(sm.point(t.v1)),
                 c = node_of(sm.point(t.v2));
            int64_t before = (b.i - a.i) * (c.j - a.j) - (b.j - a.j) * (c.i - a.i);
            int64_t after = (kept.i - a.i) * (c.j - a.j) - (kept.j - a.j) * (c.i - a.i);
            if (after == 0 || (after > 0) != (before > 0))
                return HUGE_VAL;
            Worst w = after > 0 ? worst_node(*G, a, kept, c) : worst_node(*G, a, c, kept);
            e = std::max(e, w.err);
            if (e > max_error)
                break;
        }
        return e;
    }
    /* The better of the two halfedge collapses (keep v0 or keep v1): its error and the
     * kept endpoint, or +inf when neither is allowed. */
    std::pair<double, Point> best(const Profile &pr) const
    {
        Node n0 = node_of(pr.p0()), n1 = node_of(pr.p1());
        double e0 = may_remove(n1, n0) ? error(pr, pr.v1(), n0) : HUGE_VAL;
        double e1 = may_remove(n0, n1) ? error(pr, pr.v0(), n1) : HUGE_VAL;
        return e1 < e0 ? std::make_pair(e1, pr.p1()) : std::make_pair(e0, pr.p0());
    }
};

struct Collapse_placement {
    const Collapse_state *s;
    boost::optional<Point> operator()(const Profile &pr) const
    {
        auto b = s->best(pr);
        if (!std::isfinite(b.first))
            return boost::none;
        return b.second;
    }
};

struct Collapse_cost {
    const Collapse_state *s;
    /* Always a value (no collapse: +inf, which the stop predicate treats as the end; an
     * empty optional here trips GCC's -Wmaybe-uninitialized inside boost::optional). */
    boost::optional<double> operator()(const Profile &pr, const boost::optional<Point> &p) const
    {
        if (!p)
            return HUGE_VAL;
        bool keep0 = *p == pr.p0();
        return s->error(pr, keep0 ? pr.v1() : pr.v0(), s->node_of(keep0 ? pr.p0() : pr.p1()));
    }
};

struct Collapse_stop {
    double max_error;
    bool operator()(const double &cost, const Profile &, std::size_t, std::size_t) const
    {
        return cost > max_error;
    }
};

tm_status collapse_tin(const Grid &G, double max_error, const Budget &budget, Tin &tin,
                       tm_error *err)
{
    const tm_grid *g = G.g;
    /* the full grid mesh and the simplifier's per-edge data exist from the start */
    double need = budget.fixed + (double)budget.nodes * TM_MESH_COLLAPSE_BYTES_PER_NODE;
    if (budget.limit > 0.0 && need > budget.limit)
        return tm_error_set(err, TM_ELIMIT,
                            "edge collapse of a %lld x %lld grid starts from the full grid mesh "
                            "and needs about %.0f MiB, over the memory limit of %.0f MiB: use "
                            "greedy insertion, coarsen the grid, or raise the memory limit",
                            (long long)G.nx, (long long)G.ny, need / 1048576.0,
                            budget.limit / 1048576.0);
    Mesh sm;
    sm.reserve((Mesh::size_type)(G.nx * G.ny), (Mesh::size_type)(3 * G.nx * G.ny),
               (Mesh::size_type)(2 * G.nx * G.ny));
    for (int64_t i = 0; i < G.nx; i++)
        for (int64_t j = 0; j < G.ny; j++)
            sm.add_vertex(Point((double)i * g->dx, (double)j * g->dy, g->z[i * G.ny + j]));
    auto v = [&](int64_t i, int64_t j) { return Mesh::Vertex_index((uint32_t)(i * G.ny + j)); };
    for (int64_t i = 0; i + 1 < G.nx; i++)
        for (int64_t j = 0; j + 1 < G.ny; j++) {
            sm.add_face(v(i, j), v(i + 1, j), v(i + 1, j + 1));
            sm.add_face(v(i, j), v(i + 1, j + 1), v(i, j + 1));
        }
    Collapse_state st{&G, max_error};
    SMS::edge_collapse(sm, Collapse_stop{max_error},
                       CGAL::parameters::get_cost(Collapse_cost{&st})
                           .get_placement(Collapse_placement{&st}));
    tin.nodes.clear();
    tin.tris.clear();
    for (Mesh::Vertex_index u : sm.vertices()) {
        Node n = st.node_of(sm.point(u));
        tin.nodes.push_back(G.index(n.i, n.j));
    }
    for (Mesh::Face_index f : sm.faces()) {
        std::array<uint32_t, 3> t;
        int k = 0;
        for (Mesh::Vertex_index u : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
            if (k == 3)
                return tm_error_set(err, TM_EINTERNAL, "edge collapse left a non-triangle");
            Node n = st.node_of(sm.point(u));
            t[k++] = G.index(n.i, n.j);
        }
        tin.tris.push_back(t);
    }
    return TM_OK;
}

/* ------------------------------------------------------------------ C API plumbing */

/* Run body, turning any exception into a status (no exception crosses the C API). */
template <class Body>
tm_status guarded(tm_error *err, const char *what, Body &&body)
{
    try {
        return body();
    } catch (const std::bad_alloc &) {
        return tm_error_set(err, TM_ENOMEM, "%s: out of memory", what);
    } catch (const std::exception &e) {
        return tm_error_set(err, TM_EINTERNAL, "%s: %s", what, e.what());
    } catch (...) {
        return tm_error_set(err, TM_EINTERNAL, "%s: unknown C++ exception", what);
    }
}

enum class Format { NONE, OFF, OBJ, PLY, STL };

Format format_of(const char *path)
{
    const char *slash = std::strrchr(path, '/');
    const char *dot = std::strrchr(slash ? slash + 1 : path, '.');
    if (!dot)
        return Format::NONE;
    std::string ext(dot + 1);
    for (char &ch : ext)
        ch = (char)std::tolower((unsigned char)ch);
    return ext == "off" ? Format::OFF : ext == "obj" ? Format::OBJ : ext == "ply" ? Format::PLY
         : ext == "stl" ? Format::STL : Format::NONE;
}

/* Sample windows of the vertex-count estimate: MESH_WINDOWS x MESH_WINDOWS windows of at
 * most MESH_WINDOW x MESH_WINDOW nodes, evenly spread over the grid. */
constexpr int MESH_WINDOWS = 4;
constexpr size_t MESH_WINDOW = 65;

/* Fraction of the nodes a greedy TIN of each window keeps, over all windows. On class B-E
 * fields it is within 5 % of the whole grid's fraction from 13 % of the nodes up, and
 * overestimates it at sparse TINs (+24 % at 0.4 %), where each window's own corners and
 * borders weigh more (docs/mesh.md §6). */
tm_status sample_density(const tm_grid *g, double max_error, double *density, size_t *wx,
                         size_t *wy, tm_error *err)
{
    size_t nx = std::min(g->nx, MESH_WINDOW), ny = std::min(g->ny, MESH_WINDOW);
    std::vector<double> z(nx * ny);
    tm_grid w{nx, ny, g->dx, g->dy, 0.0, 0.0, z.data()};
    Grid W{&w, (int64_t)nx, (int64_t)ny};
    Budget none{0.0, 0.0, nx * ny};
    size_t kept = 0, total = 0;
    for (int a = 0; a < MESH_WINDOWS; a++)
        for (int b = 0; b < MESH_WINDOWS; b++) {
            size_t i0 = (size_t)((double)(g->nx - nx) * (a + 0.5) / MESH_WINDOWS);
            size_t j0 = (size_t)((double)(g->ny - ny) * (b + 0.5) / MESH_WINDOWS);
            for (size_t i = 0; i < nx; i++)
                std::memcpy(&z[i * ny], g->z + (i0 + i) * g->ny + j0, ny * sizeof(double));
            Tin tin;
            tm_status s = greedy_tin(W, max_error, none, tin, err);
            if (s != TM_OK)
                return s;
            kept += tin.nodes.size();
            total += nx * ny;
        }
    *density = (double)kept / (double)total;
    *wx = nx;
    *wy = ny;
    return TM_OK;
}

} /* namespace */

struct tm_mesh {
    Mesh sm;
};

extern "C" {

tm_status tm_mesh_create_from_grid_method(const tm_grid *grid, double max_error,
                                          tm_mesh_method method, tm_mesh **mesh, tm_error *err)
{
    return tm_mesh_create_from_grid_limit(grid, max_error, method, 0, mesh, err);
}

tm_status tm_mesh_create_from_grid_limit(const tm_grid *grid, double max_error,
                                         tm_mesh_method method, size_t mem_limit,
                                         tm_mesh **mesh, tm_error *err)
{
    tm_error_clear(err);
    if (!mesh)
        return tm_error_set(err, TM_EINVAL, "no output pointer given (NULL)");
    *mesh = nullptr;
    if (!(max_error > 0.0) || !std::isfinite(max_error))
        return tm_error_set(err, TM_EINVAL,
                            "max_error = %g m is not valid: the vertical tolerance must be a "
                            "finite number > 0 m", max_error);
    /* A C caller may pass any int; in C++ loading an enum outside its values' range is
     * undefined, so look at the bits as an integer. */
    std::underlying_type_t<tm_mesh_method> raw;
    std::memcpy(&raw, &method, sizeof raw);
    if (raw != TM_MESH_GREEDY && raw != TM_MESH_COLLAPSE)
        return tm_error_set(err, TM_EINVAL, "mesh method %lld is not valid: use TM_MESH_GREEDY "
                                            "(0) or TM_MESH_COLLAPSE (1)", (long long)raw);
    tm_status st = check_grid(grid, err);
    if (st != TM_OK)
        return st;
    size_t nodes = grid->nx * grid->ny;
    Budget budget{(double)mem_limit, (double)nodes * TM_MESH_BYTES_PER_NODE, nodes};
    if (budget.over(4, 0))
        return tm_error_set(err, TM_ELIMIT,
                            "a TIN of a %zu x %zu grid needs more than %.0f MiB for its per-node "
                            "arrays alone (%d bytes per node), over the memory limit of %.0f "
                            "MiB: coarsen the grid or raise the memory limit",
                            grid->nx, grid->ny, budget.fixed / 1048576.0, TM_MESH_BYTES_PER_NODE,
                            budget.limit / 1048576.0);
    return guarded(err, "mesh", [&]() -> tm_status {
        Grid G{grid, (int64_t)grid->nx, (int64_t)grid->ny};
        if (method == TM_MESH_GREEDY && budget.over(nodes, 0)) {
            /* Even the whole grid as a TIN would not fit: estimate the vertex count from
             * sample windows before spending minutes on a build that would fail. */
            double density = 0.0;
            size_t wx = 0, wy = 0;
            tm_status s = sample_density(grid, max_error, &density, &wx, &wy, err);
            if (s != TM_OK)
                return s;
            double est = density * (double)nodes;
            double need = budget.fixed + est * TM_MESH_BYTES_PER_VERTEX;
            if (need > TM_MESH_ESTIMATE_MARGIN * budget.limit)
                return tm_error_set(err, TM_ELIMIT,
                                    "the TIN of this %zu x %zu grid would have about %.3g vertices "
                                    "(%.1f %% of the nodes, estimated from %d sample windows of "
                                    "%zu x %zu nodes) and need about %.0f MiB, over the memory "
                                    "limit of %.0f MiB: raise the vertical tolerance, coarsen the "
                                    "grid, or raise the memory limit",
                                    grid->nx, grid->ny, est, 100.0 * density,
                                    MESH_WINDOWS * MESH_WINDOWS, wx, wy, need / 1048576.0,
                                    budget.limit / 1048576.0);
        }
        Tin tin;
        tm_status s = method == TM_MESH_GREEDY ? greedy_tin(G, max_error, budget, tin, err)
                                               : collapse_tin(G, max_error, budget, tin, err);
        if (s != TM_OK)
            return s;
        tm_mesh *m = new tm_mesh;
        s = tin_to_mesh(G, tin, m->sm, err);
        if (s != TM_OK) {
            delete m;
            return s;
        }
        *mesh = m;
        return TM_OK;
    });
}

tm_status tm_mesh_create_from_grid(const tm_grid *grid, double max_error, tm_mesh **mesh,
                                   tm_error *err)
{
    return tm_mesh_create_from_grid_method(grid, max_error, TM_MESH_GREEDY, mesh, err);
}

void tm_mesh_free(tm_mesh *mesh)
{
    delete mesh;
}

size_t tm_mesh_vertex_count(const tm_mesh *mesh)
{
    return mesh ? (size_t)mesh->sm.number_of_vertices() : 0;
}

size_t tm_mesh_face_count(const tm_mesh *mesh)
{
    return mesh ? (size_t)mesh->sm.number_of_faces() : 0;
}

tm_status tm_mesh_arrays(const tm_mesh *mesh, double *vertices, int64_t *faces, tm_error *err)
{
    tm_error_clear(err);
    if (!mesh)
        return tm_error_set(err, TM_EINVAL, "no mesh given (NULL)");
    return guarded(err, "mesh arrays", [&]() -> tm_status {
        const Mesh &sm = mesh->sm;
        /* the numbering of CGAL's writers (Generic_facegraph_printer): vertices in iteration
         * order, each face from the target of its halfedge around the face */
        std::vector<int64_t> id(sm.number_of_vertices() + sm.number_of_removed_vertices(), -1);
        int64_t k = 0;
        for (Mesh::Vertex_index v : sm.vertices()) {
            const Point &p = sm.point(v);
            if (vertices) {
                vertices[3 * k] = p.x();
                vertices[3 * k + 1] = p.y();
                vertices[3 * k + 2] = p.z();
            }
            id[(size_t)v] = k++;
        }
        size_t f3 = 0;
        for (Mesh::Face_index f : sm.faces()) {
            size_t m = 0;
            for (Mesh::Vertex_index v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
                if (m == 3)
                    return tm_error_set(err, TM_EINVAL, "face %zu has more than 3 vertices: "
                                        "not a triangle mesh", f3 / 3);
                if (faces)
                    faces[f3 + m] = id[(size_t)v];
                m++;
            }
            if (m != 3)
                return tm_error_set(err, TM_EINVAL, "face %zu has %zu vertices: not a triangle "
                                    "mesh", f3 / 3, m);
            f3 += 3;
        }
        return TM_OK;
    });
}

tm_status tm_mesh_measure(const tm_mesh *mesh, const tm_grid *grid, tm_mesh_stats *stats,
                          tm_error *err)
{
    tm_error_clear(err);
    if (!mesh || !stats)
        return tm_error_set(err, TM_EINVAL, "no mesh or stats given (NULL)");
    tm_status st = check_grid(grid, err);
    if (st != TM_OK)
        return st;
    return guarded(err, "mesh measure", [&]() -> tm_status {
        Grid G{grid, (int64_t)grid->nx, (int64_t)grid->ny};
        const Mesh &sm = mesh->sm;
        size_t n = grid->nx * grid->ny;
        std::vector<double> worst(n, -1.0); /* -1: no face holds the node */
        for (Mesh::Face_index f : sm.faces()) {
            Node c[3];
            int k = 0;
            for (Mesh::Vertex_index v : CGAL::vertices_around_face(sm.halfedge(f), sm)) {
                if (k == 3)
                    return tm_error_set(err, TM_EINVAL, "mesh face %u is not a triangle",
                                        (unsigned)f);
                const Point &p = sm.point(v);
                double ti = (p.x() - grid->x0) / grid->dx, tj = (p.y() - grid->v0) / grid->dy;
                double ri = std::nearbyint(ti), rj = std::nearbyint(tj);
                if (!(std::fabs(ti - ri) <= 1e-3 && std::fabs(tj - rj) <= 1e-3 && ri >= 0 &&
                      rj >= 0 && ri < (double)G.nx && rj < (double)G.ny))
                    return tm_error_set(err, TM_EINVAL,
                                        "mesh vertex (%g, %g) m is not on a node of the grid "
                                        "(x0 = %g, v0 = %g, dx = %g, dy = %g m, %zu x %zu)",
                                        p.x(), p.y(), grid->x0, grid->v0, grid->dx, grid->dy,
                                        grid->nx, grid->ny);
                c[k++] = Node{(int64_t)ri, (int64_t)rj, p.z()};
            }
            if (k != 3)
                return tm_error_set(err, TM_EINVAL, "mesh face %u is not a triangle",
                                    (unsigned)f);
            int64_t a2 = (c[1].i - c[0].i) * (c[2].j - c[0].j) - (c[1].j - c[0].j) * (c[2].i - c[0].i);
            if (a2 < 0)
                std::swap(c[1], c[2]); /* a fold: still measure what it covers */
            scan_triangle(c[0], c[1], c[2], G.ny, [&](int64_t i, int64_t j, double zp, bool) {
                size_t m = (size_t)(i * G.ny + j);
                worst[m] = std::max(worst[m], std::fabs(zp - grid->z[m]));
            });
        }
        double emax = 0.0, sum2 = 0.0;
        size_t uncovered = 0;
        for (double e : worst) {
            if (e < 0.0) {
                uncovered++;
                continue;
            }
            emax = std::max(emax, e);
            sum2 += e * e;
        }
        stats->vertices = (size_t)sm.number_of_vertices();
        stats->faces = (size_t)sm.number_of_faces();
        stats->grid_nodes = n;
        stats->uncovered_nodes = uncovered;
        stats->max_error = emax;
        stats->rms_error = n > uncovered ? std::sqrt(sum2 / (double)(n - uncovered)) : 0.0;
        return TM_OK;
    });
}

tm_status tm_mesh_validate(const tm_mesh *mesh, tm_mesh_validity *out, tm_error *err)
{
    tm_error_clear(err);
    if (!mesh || !out)
        return tm_error_set(err, TM_EINVAL, "no mesh or result given (NULL)");
    return guarded(err, "mesh check", [&]() -> tm_status {
        namespace PMP = CGAL::Polygon_mesh_processing;
        const Mesh &sm = mesh->sm;
        tm_mesh_validity v;
        std::memset(&v, 0, sizeof v);
        v.valid = CGAL::is_valid_polygon_mesh(sm);
        v.triangles = CGAL::is_triangle_mesh(sm);
        v.closed = CGAL::is_closed(sm);
        std::vector<Mesh::Halfedge_index> nm;
        PMP::non_manifold_vertices(sm, std::back_inserter(nm));
        v.manifold = nm.empty();
        std::vector<Mesh::Halfedge_index> cycles;
        PMP::extract_boundary_cycles(sm, std::back_inserter(cycles));
        v.boundary_cycles = cycles.size();
        v.euler = (long)sm.number_of_vertices() - (long)sm.number_of_edges() +
                  (long)sm.number_of_faces();
        v.self_intersections = v.triangles && v.valid ? PMP::does_self_intersect(sm) : -1;
        v.heightfield = 1;
        for (Mesh::Face_index f : sm.faces()) {
            Mesh::Halfedge_index h = sm.halfedge(f);
            const Point &p = sm.point(sm.source(h)), &q = sm.point(sm.target(h)),
                        &r = sm.point(sm.target(sm.next(h)));
            if (CGAL::orientation(K::Point_2(p.x(), p.y()), K::Point_2(q.x(), q.y()),
                                  K::Point_2(r.x(), r.y())) != CGAL::LEFT_TURN) {
                v.heightfield = 0;
                break;
            }
        }
        v.surface_with_boundary = v.valid && v.triangles && v.manifold && !v.closed &&
                                  v.boundary_cycles == 1 && v.euler == 1;
        *out = v;
        return TM_OK;
    });
}

tm_status tm_mesh_check_path(const char *path, tm_error *err)
{
    tm_error_clear(err);
    if (!path || !*path)
        return tm_error_set(err, TM_EINVAL, "empty mesh path");
    if (format_of(path) == Format::NONE)
        return tm_error_set(err, TM_EINVAL,
                            "'%s': unsupported mesh format; use .off, .obj, .ply or .stl", path);
    return TM_OK;
}

tm_status tm_mesh_write(const tm_mesh *mesh, const char *path, tm_error *err)
{
    if (!mesh)
        return tm_error_set(err, TM_EINVAL, "no mesh given (NULL)");
    tm_status st = tm_mesh_check_path(path, err);
    if (st != TM_OK)
        return st;
    tm_atomic_file f;
    st = tm_atomic_open(&f, path, err);
    if (st != TM_OK)
        return st;
    st = guarded(err, "mesh write", [&]() -> tm_status {
        /* CGAL writes to a stream on the temporary file; tm_atomic_commit then syncs it and
         * renames it over the target. errno after a failed write is the reason. */
        errno = 0;
        std::ofstream os(f.tmp, std::ios::out | std::ios::trunc | std::ios::binary);
        auto np = CGAL::parameters::stream_precision(17);
        bool ok = os.good();
        switch (format_of(path)) {
        case Format::OFF:
            ok = ok && CGAL::IO::write_OFF(os, mesh->sm, np);
            break;
        case Format::OBJ:
            ok = ok && CGAL::IO::write_OBJ(os, mesh->sm, np);
            break;
        case Format::PLY:
            CGAL::IO::set_mode(os, CGAL::IO::BINARY);
            ok = ok && CGAL::IO::write_PLY(os, mesh->sm,
                                           "terramc " TM_VERSION_STRING " TIN (x, y, z) [m]");
            break;
        case Format::STL:
            CGAL::IO::set_mode(os, CGAL::IO::BINARY);
            ok = ok && CGAL::IO::write_STL(os, mesh->sm);
            break;
        case Format::NONE:
            break;
        }
        int e = errno;
        os.close();
        if (!e)
            e = errno;
        if (!ok || os.fail())
            return tm_error_set(err, TM_EIO, "cannot write '%s': %s", path,
                                e ? std::strerror(e) : "write error");
        return TM_OK;
    });
    if (st != TM_OK) {
        tm_atomic_abort(&f);
        return st;
    }
    return tm_atomic_commit(&f, err);
}

tm_status tm_mesh_read(const char *path, tm_mesh **mesh, tm_error *err)
{
    tm_error_clear(err);
    if (!mesh)
        return tm_error_set(err, TM_EINVAL, "no output pointer given (NULL)");
    *mesh = nullptr;
    tm_status st = tm_mesh_check_path(path, err);
    if (st != TM_OK)
        return st;
    {
        /* a regular file of at most TM_MESH_MAX_BYTES, never a FIFO or a device */
        FILE *fp = nullptr;
        st = tm__open_input(path, "a mesh file", TM_MESH_MAX_BYTES, &fp, err);
        if (st != TM_OK)
            return st;
        std::fclose(fp);
    }
    return guarded(err, "mesh read", [&]() -> tm_status {
        tm_mesh *m = new tm_mesh;
        bool ok = false;
        switch (format_of(path)) {
        case Format::OFF: ok = CGAL::IO::read_OFF(path, m->sm); break;
        case Format::OBJ: ok = CGAL::IO::read_OBJ(path, m->sm); break;
        case Format::PLY: ok = CGAL::IO::read_PLY(path, m->sm); break;
        case Format::STL: ok = CGAL::IO::read_STL(path, m->sm); break;
        case Format::NONE: break;
        }
        if (!ok) {
            delete m;
            return tm_error_set(err, TM_EFORMAT, "'%s' is not a readable polygon mesh", path);
        }
        *mesh = m;
        return TM_OK;
    });
}

} /* extern "C" */
