/* test_mesh.c — the mesh module: built-in meshes, import of real files through assimp,
 * malformed input, limits, checks and repair.
 *
 * Expected counts come from reading the files themselves (faces in an OBJ/PLY/OFF, facets
 * in an STL, index accessors of a glTF walked through its node tree), not from earlier
 * runs. Malformed input must give a clean PS_ERR_MESH or, where assimp salvages
 * something, a mesh that passes mesh_check; never a crash.
 */
#include <dirent.h>
#include <errno.h>
#include <fcntl.h>
#include <jansson.h>
#include <math.h>
#include <pthread.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

#include "mesh_internal.h"
#include "testutil.h"

/* ---------------------------------------------------------------------------------------
 * Helpers
 * ------------------------------------------------------------------------------------- */

static void sub3(const float *a, const float *b, double out[3])
{
    for (int k = 0; k < 3; k++) out[k] = (double)a[k] - (double)b[k];
}

static void cross3(const double a[3], const double b[3], double out[3])
{
    out[0] = a[1] * b[2] - a[2] * b[1];
    out[1] = a[2] * b[0] - a[0] * b[2];
    out[2] = a[0] * b[1] - a[1] * b[0];
}

static double dot3(const double a[3], const double b[3])
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static double dot3f(const double a[3], const float *b)
{
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
}

static double len3f(const float *v)
{
    return sqrt((double)v[0] * v[0] + (double)v[1] * v[1] + (double)v[2] * v[2]);
}

static void assert_valid(const mesh *m, const char *what)
{
    ps_error err = {0};
    if (!m) fail_msg("%s: no mesh", what);
    if (mesh_check(m, NULL, &err) != PS_OK) fail_msg("%s: mesh_check: %s", what, err.message);
}

static mesh *import_model(const char *rel, const char *hint)
{
    ps_error err = {0};
    mesh *m = mesh_import_file(tu_path("PS_ASSIMP_MODELS", rel), hint, NULL, &err);
    if (!m) fail_msg("%s: %s (%s)", rel, err.message, ps_error_code_name(err.code));
    assert_int_equal(err.code, PS_OK);
    assert_valid(m, rel);
    return m;
}

/* The outcome every broken input must have: NULL with PS_ERR_MESH and a message, or a
 * mesh that passes the checks. Returns whether a mesh came back. */
static bool expect_clean(mesh *m, const ps_error *err, const char *what)
{
    if (m) {
        assert_valid(m, what);
        mesh_free(m);
        return true;
    }
    if (err->code != PS_ERR_MESH)
        fail_msg("%s: expected PS_ERR_MESH, got %s: %s", what, ps_error_code_name(err->code), err->message);
    if (!err->message[0]) fail_msg("%s: error without a message", what);
    return false;
}

static void expect_mesh_error(const char *path, const char *hint, const char *needle)
{
    ps_error err = {0};
    mesh *m = mesh_import_file(path, hint, NULL, &err);
    if (m) fail_msg("%s: imported (%u triangles), expected an error", path, m->ntriangles);
    if (err.code != PS_ERR_MESH)
        fail_msg("%s: expected PS_ERR_MESH, got %s: %s", path, ps_error_code_name(err.code), err.message);
    if (needle && !strstr(err.message, needle))
        fail_msg("%s: message \"%s\" does not mention \"%s\"", path, err.message, needle);
}

/* For every triangle: its face normal agrees with the normals of its corners (dot of the
 * unit vectors >= min_dot), which holds only when the winding is consistently outward
 * with respect to the normals and the normals belong to the surface. Returns the worst. */
static double check_face_normals(const mesh *m, double min_dot)
{
    double worst = 1;
    for (uint32_t t = 0; t < m->ntriangles; t++) {
        const uint32_t *I = m->indices + 3 * t;
        for (int k = 0; k < 3; k++) assert_true(I[k] < m->nvertices);
        const float *a = m->positions + 3 * I[0], *b = m->positions + 3 * I[1], *c = m->positions + 3 * I[2];
        double e1[3], e2[3], fn[3];
        sub3(b, a, e1);
        sub3(c, a, e2);
        cross3(e1, e2, fn);
        double l = sqrt(dot3(fn, fn));
        if (!(l > 0)) fail_msg("triangle %u is degenerate", t);
        for (int k = 0; k < 3; k++) {
            double d = dot3f(fn, m->normals + 3 * I[k]) / l;
            if (d < worst) worst = d;
            if (d < min_dot) fail_msg("triangle %u: face normal . vertex normal = %f < %f", t, d, min_dot);
        }
    }
    return worst;
}

/* Tangents: unit, orthogonal to the normal, and pointing along dP/du as the triangle's UVs
 * give it, with handedness w matching the UV frame's orientation. */
static void check_tangents(const mesh *m, double max_normal_dot)
{
    assert_non_null(m->tangents);
    assert_non_null(m->uvs);
    for (uint32_t i = 0; i < m->nvertices; i++) {
        const float *t = m->tangents + 4 * i, *n = m->normals + 3 * i;
        assert_true(fabs(len3f(t) - 1) < 1e-5);
        double tn = (double)t[0] * n[0] + (double)t[1] * n[1] + (double)t[2] * n[2];
        if (fabs(tn) > max_normal_dot) fail_msg("vertex %u: tangent . normal = %g", i, tn);
        assert_true(t[3] == 1.0f || t[3] == -1.0f);
    }
}

static void check_uv_frame(const mesh *m)
{
    for (uint32_t t = 0; t < m->ntriangles; t++) {
        const uint32_t *I = m->indices + 3 * t;
        double e1[3], e2[3];
        sub3(m->positions + 3 * I[1], m->positions + 3 * I[0], e1);
        sub3(m->positions + 3 * I[2], m->positions + 3 * I[0], e2);
        const float *ua = m->uvs + 2 * I[0], *ub = m->uvs + 2 * I[1], *uc = m->uvs + 2 * I[2];
        double du1 = ub[0] - ua[0], dv1 = ub[1] - ua[1], du2 = uc[0] - ua[0], dv2 = uc[1] - ua[1];
        double det = du1 * dv2 - du2 * dv1;
        assert_true(fabs(det) > 0);
        double dpdu[3], dpdv[3], uxv[3];
        for (int k = 0; k < 3; k++) {
            dpdu[k] = (e1[k] * dv2 - e2[k] * dv1) / det;
            dpdv[k] = (e2[k] * du1 - e1[k] * du2) / det;
        }
        cross3(dpdu, dpdv, uxv);
        double lu = sqrt(dot3(dpdu, dpdu));
        for (int k = 0; k < 3; k++) {
            const float *tk = m->tangents + 4 * I[k];
            double along = dot3f(dpdu, tk) / lu;
            if (along < 0.9) fail_msg("triangle %u: tangent of corner %d is %f off dP/du", t, k, along);
            double hand = dot3f(uxv, m->normals + 3 * I[k]);
            if ((hand > 0) != (tk[3] > 0)) fail_msg("triangle %u: handedness w disagrees with the UVs", t);
        }
    }
}

/* What every built-in shares: valid, unit sphere at the origin, analytic frame. */
/* min_face_dot: how far a flat triangle may lean from the smooth normals at its corners,
 * set by the grid's angular step (64 steps around the knot's tube, 128 or more elsewhere). */
static void check_builtin(const mesh *m, const char *name, uint32_t min_triangles, double min_face_dot)
{
    assert_valid(m, name);
    if (m->ntriangles < min_triangles) fail_msg("%s: %u triangles < %u", name, m->ntriangles, min_triangles);
    assert_true(m->nvertices > m->ntriangles / 4);
    assert_true(m->radius <= 1.0f + 1e-5f);
    assert_true(m->radius >= 0.999f);
    for (int k = 0; k < 3; k++) assert_true(fabsf(m->center[k]) < 1e-5f);
    for (uint32_t i = 0; i < m->nvertices; i++) {
        assert_true(len3f(m->positions + 3 * i) <= 1.0 + 1e-5);
        assert_true(fabs(len3f(m->normals + 3 * i) - 1) < 1e-5);
    }
    check_tangents(m, 1e-5);
    for (uint32_t i = 0; i < m->nvertices; i++) assert_true(m->tangents[4 * i + 3] == 1.0f);
    double worst = check_face_normals(m, min_face_dot);
    assert_true(worst >= min_face_dot);
    check_uv_frame(m);
}

/* Discrete mean-curvature sign per vertex: the mean of its neighbours minus itself, along
 * the normal (> 0: concave there). Seam and pole vertices, whose neighbours lie on one side
 * only, are skipped. Counts convex and concave vertices. */
static void count_curvature(const mesh *m, uint32_t *convex, uint32_t *concave)
{
    double *sum = calloc((size_t)m->nvertices * 3, sizeof(double));
    uint32_t *cnt = calloc(m->nvertices, sizeof(uint32_t));
    assert_non_null(sum);
    assert_non_null(cnt);
    for (uint32_t t = 0; t < m->ntriangles; t++)
        for (int k = 0; k < 3; k++) {
            uint32_t a = m->indices[3 * t + k], b = m->indices[3 * t + (k + 1) % 3];
            for (int j = 0; j < 3; j++) {
                sum[3 * a + j] += m->positions[3 * b + j];
                sum[3 * b + j] += m->positions[3 * a + j];
            }
            cnt[a]++, cnt[b]++;
        }
    *convex = *concave = 0;
    for (uint32_t i = 0; i < m->nvertices; i++) {
        const float *uv = m->uvs + 2 * i;
        if (uv[0] == 0 || uv[0] == 1 || uv[1] == 0 || uv[1] == 1 || !cnt[i]) continue;
        double l[3];
        for (int j = 0; j < 3; j++) l[j] = sum[3 * i + j] / cnt[i] - m->positions[3 * i + j];
        double h = dot3f(l, m->normals + 3 * i);
        if (h > 1e-7) (*concave)++;
        if (h < -1e-7) (*convex)++;
    }
    free(sum);
    free(cnt);
}

/* ---------------------------------------------------------------------------------------
 * Built-in meshes
 * ------------------------------------------------------------------------------------- */

static void test_builtin_names(void **state)
{
    (void)state;
    int n = 0;
    for (const char *const *p = mesh_builtin_names; *p; p++, n++) {
        ps_error err = {0};
        mesh *m = mesh_builtin(*p, 0, &err);
        if (!m) fail_msg("builtin %s: %s", *p, err.message);
        assert_valid(m, *p);
        mesh_free(m);
    }
    assert_int_equal(n, 4);
    const char *bad[] = {"cube", "", "builtin:sphere", "Sphere"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        ps_error err = {0};
        assert_null(mesh_builtin(bad[i], 0, &err));
        assert_int_equal(err.code, PS_ERR_NOT_FOUND);
        assert_non_null(strstr(err.message, "sphere")); /* names what is known */
    }
    ps_error err = {0};
    assert_null(mesh_builtin(NULL, 0, &err));
    assert_int_equal(err.code, PS_ERR_NOT_FOUND);
    int subs[] = {-1, 3, 100};
    for (size_t i = 0; i < 3; i++) {
        ps_error e2 = {0};
        assert_null(mesh_builtin("sphere", subs[i], &e2));
        assert_int_equal(e2.code, PS_ERR_INVALID);
    }
}

static void test_builtin_sphere(void **state)
{
    (void)state;
    ps_error err = {0};
    mesh *m = mesh_builtin("sphere", 0, &err);
    check_builtin(m, "sphere", 60000, 0.999);
    /* 256 segments x 128 rings, the seam column duplicated, one triangle per pole quad. */
    assert_int_equal(m->nvertices, 257 * 129);
    assert_int_equal(m->ntriangles, 2 * 256 * 128 - 2 * 256);
    for (uint32_t i = 0; i < m->nvertices; i++)
        for (int k = 0; k < 3; k++) assert_true(fabsf(m->normals[3 * i + k] - m->positions[3 * i + k]) < 1e-5f);
    for (uint32_t t = 0; t < m->ntriangles; t++) {
        const uint32_t *I = m->indices + 3 * t;
        double e1[3], e2[3], fn[3], c[3];
        sub3(m->positions + 3 * I[1], m->positions + 3 * I[0], e1);
        sub3(m->positions + 3 * I[2], m->positions + 3 * I[0], e2);
        cross3(e1, e2, fn);
        for (int k = 0; k < 3; k++)
            c[k] = ((double)m->positions[3 * I[0] + k] + m->positions[3 * I[1] + k] + m->positions[3 * I[2] + k]) / 3;
        assert_true(dot3(fn, c) > 0);
    }
    uint32_t convex, concave;
    count_curvature(m, &convex, &concave);
    assert_int_equal(concave, 0); /* the curvature measure itself: a sphere is convex */
    assert_true(convex > m->nvertices / 2);
    mesh_free(m);
}

static void test_builtin_torus(void **state)
{
    (void)state;
    ps_error err = {0};
    mesh *m = mesh_builtin("torus", 0, &err);
    check_builtin(m, "torus", 60000, 0.999);
    /* Every vertex 0.3 from the circle of radius 0.7 in the XY plane, normal pointing away. */
    for (uint32_t i = 0; i < m->nvertices; i++) {
        const float *p = m->positions + 3 * i, *n = m->normals + 3 * i;
        double rxy = sqrt((double)p[0] * p[0] + (double)p[1] * p[1]);
        double q[3] = {p[0] - 0.7 * p[0] / rxy, p[1] - 0.7 * p[1] / rxy, p[2]};
        double d = sqrt(dot3(q, q));
        assert_true(fabs(d - 0.3) < 1e-5);
        assert_true(dot3f(q, n) / d > 1 - 1e-6);
    }
    mesh_free(m);
}

static void test_builtin_blob(void **state)
{
    (void)state;
    ps_error err = {0};
    mesh *m = mesh_builtin("blob", 0, &err);
    check_builtin(m, "blob", 60000, 0.99);
    /* Bumps and dents: radius varies, normals leave the radial direction, and the surface
     * has both convex and concave parts. */
    double rmin = 10, rmax = 0, min_radial = 1;
    for (uint32_t i = 0; i < m->nvertices; i++) {
        double r = len3f(m->positions + 3 * i);
        if (r < rmin) rmin = r;
        if (r > rmax) rmax = r;
        const float *p = m->positions + 3 * i;
        double pd[3] = {p[0] / r, p[1] / r, p[2] / r};
        double radial = dot3f(pd, m->normals + 3 * i);
        if (radial < min_radial) min_radial = radial;
    }
    assert_true(rmax / rmin > 1.2);
    assert_true(min_radial < 0.95);
    assert_true(min_radial > 0); /* still star-shaped: the normal never faces inwards */
    uint32_t convex, concave;
    count_curvature(m, &convex, &concave);
    if (concave < m->nvertices / 50 || convex < m->nvertices / 2)
        fail_msg("blob: %u convex, %u concave of %u vertices", convex, concave, m->nvertices);
    mesh_free(m);
}

typedef struct column {
    float u;
    uint32_t i;
} column;

static int column_cmp(const void *a, const void *b)
{
    const column *x = a, *y = b;
    return x->u < y->u ? -1 : x->u > y->u ? 1 : (x->i > y->i) - (x->i < y->i);
}

static void test_builtin_knot(void **state)
{
    (void)state;
    ps_error err = {0};
    mesh *m = mesh_builtin("knot", 0, &err);
    check_builtin(m, "knot", 2 * 512 * 48, 0.995);
    /* A tube: the vertices of each u column (v = 1 repeats v = 0) lie on one circle around
     * their centroid, at one radius for the whole knot, with the normal pointing away. */
    column *cols = malloc(m->nvertices * sizeof *cols);
    assert_non_null(cols);
    uint32_t n = 0;
    for (uint32_t i = 0; i < m->nvertices; i++)
        if (m->uvs[2 * i + 1] < 1.0f) cols[n++] = (column){m->uvs[2 * i], i};
    qsort(cols, n, sizeof *cols, column_cmp);
    double (*centres)[3] = malloc(n * sizeof *centres);
    assert_non_null(centres);
    uint32_t ncols = 0;
    double rho_min = 10, rho_max = 0;
    for (uint32_t s = 0; s < n;) {
        uint32_t e = s;
        while (e < n && cols[e].u == cols[s].u) e++;
        assert_true(e - s >= 48);
        double c[3] = {0, 0, 0};
        for (uint32_t k = s; k < e; k++)
            for (int j = 0; j < 3; j++) c[j] += m->positions[3 * cols[k].i + j] / (double)(e - s);
        for (uint32_t k = s; k < e; k++) {
            const float *p = m->positions + 3 * cols[k].i;
            double d[3] = {p[0] - c[0], p[1] - c[1], p[2] - c[2]};
            double r = sqrt(dot3(d, d));
            if (r < rho_min) rho_min = r;
            if (r > rho_max) rho_max = r;
            assert_true(dot3f(d, m->normals + 3 * cols[k].i) / r > 0.9999);
        }
        memcpy(centres[ncols++], c, sizeof c);
        s = e;
    }
    assert_true(ncols >= 512);
    assert_true(rho_max - rho_min < 1e-4 * rho_max);
    assert_true(rho_min > 0.12 && rho_max < 0.18); /* ~0.15 of the unit radius */
    /* The tube never meets itself: centres far apart along the knot stay over 2 rho apart. */
    double closest = 10;
    for (uint32_t a = 0; a < ncols; a++)
        for (uint32_t b = a + ncols / 12; b < ncols && b + ncols / 12 < a + ncols; b++) {
            double d[3] = {centres[a][0] - centres[b][0], centres[a][1] - centres[b][1], centres[a][2] - centres[b][2]};
            double l = sqrt(dot3(d, d));
            if (l < closest) closest = l;
        }
    assert_true(closest > 2 * rho_max);
    free(centres);
    free(cols);
    mesh_free(m);
}

static void test_builtin_subdivision(void **state)
{
    (void)state;
    for (const char *const *p = mesh_builtin_names; *p; p++) {
        ps_error err = {0};
        mesh *a = mesh_builtin(*p, 0, &err), *b = mesh_builtin(*p, 1, &err);
        assert_non_null(a);
        assert_non_null(b);
        double ratio = (double)b->ntriangles / a->ntriangles;
        if (ratio < 3.9 || ratio > 4.1) fail_msg("%s: subdivision 1 has %.2fx the triangles", *p, ratio);
        check_builtin(b, *p, a->ntriangles, 0.99);
        /* The finest allowed still passes mesh_check under the default limits. */
        mesh *c = mesh_builtin(*p, 2, &err);
        assert_non_null(c);
        ratio = (double)c->ntriangles / b->ntriangles;
        if (ratio < 3.9 || ratio > 4.1) fail_msg("%s: subdivision 2 has %.2fx the triangles of 1", *p, ratio);
        assert_valid(c, *p);
        mesh_free(a);
        mesh_free(b);
        mesh_free(c);
    }
}

/* ---------------------------------------------------------------------------------------
 * Bounds, checks, repair, bytes
 * ------------------------------------------------------------------------------------- */

/* A tetrahedron (0,0,0), (2,0,0), (0,4,0), (0,0,-6), outward-wound, with UVs and tangents. */
static mesh *make_tetra(void)
{
    mesh *m = mesh_alloc(4, 4, true, true);
    assert_non_null(m);
    const float p[12] = {0, 0, 0, 2, 0, 0, 0, 4, 0, 0, 0, -6};
    const uint32_t idx[12] = {0, 2, 1, 0, 1, 3, 0, 3, 2, 1, 2, 3};
    memcpy(m->positions, p, sizeof p);
    memcpy(m->indices, idx, sizeof idx);
    /* Normals pointing away from the centroid (0.5, 1, -1.5); zero tangents, which the
     * repair replaces with some perpendicular (w = +1). */
    for (uint32_t i = 0; i < 4; i++) {
        m->normals[3 * i] = p[3 * i] - 0.5f;
        m->normals[3 * i + 1] = p[3 * i + 1] - 1.0f;
        m->normals[3 * i + 2] = p[3 * i + 2] + 1.5f;
        m->uvs[2 * i] = (float)i;
        m->uvs[2 * i + 1] = 0;
    }
    mesh_repair(m);
    mesh_compute_bounds(m);
    return m;
}

static void test_compute_bounds(void **state)
{
    (void)state;
    mesh *m = make_tetra();
    const float lo[3] = {0, 0, -6}, hi[3] = {2, 4, 0}, c[3] = {1, 2, -3};
    for (int k = 0; k < 3; k++) {
        assert_true(m->bounds_min[k] == lo[k]);
        assert_true(m->bounds_max[k] == hi[k]);
        assert_true(m->center[k] == c[k]);
    }
    assert_true(fabs(m->radius - sqrt(14.0)) < 1e-5);
    for (uint32_t i = 0; i < 4; i++) {
        double d[3];
        sub3(m->positions + 3 * i, m->center, d);
        assert_true(sqrt(dot3(d, d)) <= m->radius); /* rounded up, never down */
    }
    assert_valid(m, "tetrahedron");
    mesh_free(m);
}

static void test_check_rejects(void **state)
{
    (void)state;
    struct {
        const char *what;
        ps_code want;
        const char *needle;
    } cases[] = {
        {"nan position", PS_ERR_MESH, "vertex 2 has a non-finite position"},
        {"inf position", PS_ERR_MESH, "non-finite position"},
        {"index out of range", PS_ERR_MESH, "triangle 3 refers to vertex 4"},
        {"zero normal", PS_ERR_MESH, "vertex 1 has a normal"},
        {"long normal", PS_ERR_MESH, "normal"},
        {"nan uv", PS_ERR_MESH, "texture coordinate"},
        {"tangent w", PS_ERR_MESH, "tangent"},
        {"nan tangent", PS_ERR_MESH, "tangent"},
        {"no triangles", PS_ERR_MESH, "no triangles"},
        {"zero extent", PS_ERR_MESH, "zero extent"},
        {"too many vertices", PS_ERR_TOO_LARGE, "4 vertices, over the limit of 3"},
        {"too many triangles", PS_ERR_TOO_LARGE, "4 triangles, over the limit of 2"},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        mesh *m = make_tetra();
        mesh_limits lim = {0};
        switch (i) {
        case 0: m->positions[6] = NAN; break;
        case 1: m->positions[11] = INFINITY; break;
        case 2: m->indices[11] = 4; break;
        case 3: m->normals[3] = m->normals[4] = m->normals[5] = 0; break;
        case 4: m->normals[3] = 2; break;
        case 5: m->uvs[3] = NAN; break;
        case 6: m->tangents[7] = 0.5f; break;
        case 7: m->tangents[4] = NAN; break;
        case 8: m->ntriangles = 0; break;
        case 9:
            for (int k = 3; k < 12; k++) m->positions[k] = m->positions[k % 3];
            mesh_compute_bounds(m);
            break;
        case 10: lim.max_vertices = 3; break;
        case 11: lim.max_triangles = 2; break;
        }
        ps_error err = {0};
        ps_code got = mesh_check(m, &lim, &err);
        if (got != cases[i].want || !strstr(err.message, cases[i].needle))
            fail_msg("%s: got %s \"%s\"", cases[i].what, ps_error_code_name(got), err.message);
        mesh_free(m);
    }
    /* Limits exactly at the counts pass; NULL is refused. */
    mesh *m = make_tetra();
    ps_error err = {0};
    assert_int_equal(mesh_check(m, &(mesh_limits){.max_vertices = 4, .max_triangles = 4}, &err), PS_OK);
    assert_int_equal(mesh_check(NULL, NULL, &err), PS_ERR_MESH);
    mesh_free(m);
}

static void test_repair(void **state)
{
    (void)state;
    /* A unit quad in z = 0, wound counter-clockwise seen from +z. */
    mesh *m = mesh_alloc(4, 2, true, true);
    assert_non_null(m);
    const float p[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    const uint32_t idx[6] = {0, 1, 2, 0, 2, 3};
    memcpy(m->positions, p, sizeof p);
    memcpy(m->indices, idx, sizeof idx);
    const float n[12] = {0, 0, 0, NAN, 0, 1, 0, 0, 5, 1, 0, 0};
    memcpy(m->normals, n, sizeof n);
    const float t[16] = {0, 0, 1, 0.3f, NAN, 0, 0, 1, 2, 0, 3, -4, 0, 1, 0, INFINITY};
    memcpy(m->tangents, t, sizeof t);
    m->uvs[0] = NAN;
    mesh_repair(m);
    mesh_compute_bounds(m);
    assert_valid(m, "repaired quad");
    /* zero and NaN normals: from the faces; a long one: renormalised; a good one: kept */
    const float want[12] = {0, 0, 1, 0, 0, 1, 0, 0, 1, 1, 0, 0};
    for (int k = 0; k < 12; k++) assert_true(fabsf(m->normals[k] - want[k]) < 1e-6f);
    for (uint32_t i = 0; i < 4; i++) {
        const float *ti = m->tangents + 4 * i, *ni = m->normals + 3 * i;
        assert_true(fabs(len3f(ti) - 1) < 1e-6);
        assert_true(fabsf(ti[0] * ni[0] + ti[1] * ni[1] + ti[2] * ni[2]) < 1e-6f);
    }
    /* (2,0,3) orthogonalised against +z is +x; the handedness signs survive */
    assert_true(fabsf(m->tangents[8] - 1) < 1e-6f);
    assert_true(m->tangents[11] == -1.0f && m->tangents[3] == 1.0f && m->tangents[15] == 1.0f);
    assert_true(m->uvs[0] == 0);
    mesh_free(m);
}

/* ---------------------------------------------------------------------------------------
 * Closed surfaces (mesh_closed)
 * ------------------------------------------------------------------------------------- */

/* A mesh of the given positions and triangles (normals +z: mesh_closed reads neither
 * normals nor UVs). */
static mesh *make_soup(const float *p, uint32_t nv, const uint32_t *idx, uint32_t nt)
{
    mesh *m = mesh_alloc(nv, nt, false, false);
    assert_non_null(m);
    memcpy(m->positions, p, (size_t)nv * 3 * sizeof *p);
    memcpy(m->indices, idx, (size_t)nt * 3 * sizeof *idx);
    for (uint32_t i = 0; i < nv; i++) m->normals[3 * i + 2] = 1;
    mesh_compute_bounds(m);
    return m;
}

/* The cube [lo, lo + size]^3: 8 corners (24 with split, 4 per face: the same positions
 * over again, as importers leave them at creases), 12 triangles, each wound so that its
 * normal (p1 - p0) x (p2 - p0) points away from the cube's centre, checked here from the
 * geometry. Appended at *np, *nt. */
static void add_cube(float *p, uint32_t *np, uint32_t *idx, uint32_t *nt, float lo, float size, int split)
{
    const int face[6][4] = {{0, 1, 3, 2}, {4, 6, 7, 5}, {0, 4, 5, 1}, {2, 3, 7, 6}, {0, 2, 6, 4}, {1, 5, 7, 3}};
    uint32_t base = *np;
    if (!split)
        for (int c = 0; c < 8; c++, (*np)++)
            for (int k = 0; k < 3; k++) p[3 * *np + k] = lo + size * (float)((c >> k) & 1);
    for (int f = 0; f < 6; f++) {
        uint32_t v[4];
        for (int j = 0; j < 4; j++) {
            if (split) {
                for (int k = 0; k < 3; k++) p[3 * *np + k] = lo + size * (float)((face[f][j] >> k) & 1);
                v[j] = (*np)++;
            } else {
                v[j] = base + (uint32_t)face[f][j];
            }
        }
        const uint32_t tri[2][3] = {{v[0], v[1], v[2]}, {v[0], v[2], v[3]}};
        for (int t = 0; t < 2; t++) {
            double e1[3], e2[3], n[3], out[3];
            sub3(p + 3 * tri[t][1], p + 3 * tri[t][0], e1);
            sub3(p + 3 * tri[t][2], p + 3 * tri[t][0], e2);
            cross3(e1, e2, n);
            for (int k = 0; k < 3; k++) out[k] = p[3 * tri[t][0] + k] - (lo + size / 2);
            int flip = dot3(n, out) < 0;
            idx[3 * *nt] = tri[t][0];
            idx[3 * *nt + 1] = tri[t][flip ? 2 : 1];
            idx[3 * *nt + 2] = tri[t][flip ? 1 : 2];
            (*nt)++;
        }
    }
}

static bool closed_of(const float *p, uint32_t nv, const uint32_t *idx, uint32_t nt)
{
    mesh *m = make_soup(p, nv, idx, nt);
    bool c = mesh_closed(m);
    mesh_free(m);
    return c;
}

static void test_closed_cases(void **state)
{
    (void)state;
    float p[3 * 64];
    uint32_t idx[3 * 64], np = 0, nt = 0;
    add_cube(p, &np, idx, &nt, 0, 1, 0);
    assert_true(closed_of(p, np, idx, nt));
    /* the same cube with a vertex per face corner: welded by position */
    uint32_t sp_n = 0, st_n = 0;
    float sp[3 * 64];
    uint32_t sidx[3 * 64];
    add_cube(sp, &sp_n, sidx, &st_n, 0, 1, 1);
    assert_int_equal(sp_n, 24);
    assert_true(closed_of(sp, sp_n, sidx, st_n));
    /* -0 is +0 */
    sp[0] = -0.0f;
    assert_true(closed_of(sp, sp_n, sidx, st_n));

    uint32_t t[3 * 64];
    /* inside out */
    for (uint32_t i = 0; i < nt; i++) t[3 * i] = idx[3 * i], t[3 * i + 1] = idx[3 * i + 2], t[3 * i + 2] = idx[3 * i + 1];
    assert_false(closed_of(p, np, t, nt));
    /* one triangle wound the other way */
    memcpy(t, idx, sizeof idx);
    t[3 * 5 + 1] = idx[3 * 5 + 2], t[3 * 5 + 2] = idx[3 * 5 + 1];
    assert_false(closed_of(p, np, t, nt));
    /* a hole: one triangle left out */
    assert_false(closed_of(p, np, idx, nt - 1));
    /* a moved vertex opens the split cube's seams */
    float moved[3 * 64];
    memcpy(moved, sp, sizeof sp);
    moved[3 * 5] = nextafterf(moved[3 * 5], 2.0f);
    assert_false(closed_of(moved, sp_n, sidx, st_n));
    /* a triangle without area (two welded corners) covers nothing and changes nothing */
    memcpy(t, idx, sizeof idx);
    t[3 * nt] = 0, t[3 * nt + 1] = 0, t[3 * nt + 2] = 3;
    assert_true(closed_of(p, np, t, nt + 1));
    /* a fin on an edge: three triangles there */
    memcpy(t, idx, sizeof idx);
    float pf[3 * 64];
    memcpy(pf, p, sizeof p);
    pf[3 * np] = 2, pf[3 * np + 1] = 2, pf[3 * np + 2] = 2;
    t[3 * nt] = idx[0], t[3 * nt + 1] = idx[1], t[3 * nt + 2] = np;
    assert_false(closed_of(pf, np + 1, t, nt + 1));

    /* two cubes apart: closed; one of them inside out, or inside the other inside out
     * (a hollow box, seen from outside it would do, but a piece faces inward): not */
    uint32_t np2 = np, nt2 = nt;
    float p2[3 * 64];
    uint32_t idx2[3 * 64];
    memcpy(p2, p, sizeof p);
    memcpy(idx2, idx, sizeof idx);
    add_cube(p2, &np2, idx2, &nt2, 3, 1, 0);
    assert_true(closed_of(p2, np2, idx2, nt2));
    memcpy(t, idx2, sizeof idx2);
    for (uint32_t i = nt; i < nt2; i++) t[3 * i + 1] = idx2[3 * i + 2], t[3 * i + 2] = idx2[3 * i + 1];
    assert_false(closed_of(p2, np2, t, nt2));
    np2 = np, nt2 = nt;
    add_cube(p2, &np2, idx2, &nt2, 0.25f, 0.5f, 0);
    memcpy(t, idx2, sizeof idx2);
    for (uint32_t i = nt; i < nt2; i++) t[3 * i + 1] = idx2[3 * i + 2], t[3 * i + 2] = idx2[3 * i + 1];
    assert_false(closed_of(p2, np2, t, nt2));

    /* a flat square, both sides: every edge twice, opposite ways, and no volume */
    const float sq[12] = {0, 0, 0, 1, 0, 0, 1, 1, 0, 0, 1, 0};
    const uint32_t two[12] = {0, 1, 2, 0, 2, 3, 0, 2, 1, 0, 3, 2};
    assert_false(closed_of(sq, 4, two, 4));
    /* nothing but triangles without area: nothing to close */
    const uint32_t flat[6] = {0, 0, 1, 2, 2, 3};
    assert_false(closed_of(sq, 4, flat, 2));
    assert_false(mesh_closed(NULL));
}

static void test_closed_meshes(void **state)
{
    (void)state;
    ps_error err = {0};
    for (int i = 0; mesh_builtin_names[i]; i++)
        for (int sub = 0; sub <= 1; sub++) {
            mesh *m = mesh_builtin(mesh_builtin_names[i], sub, &err);
            assert_non_null(m);
            if (!mesh_closed(m)) fail_msg("builtin:%s at subdivision %d is not closed", mesh_builtin_names[i], sub);
            assert_true(m->closed); /* mesh_builtin sets it */
            mesh_free(m);
        }
    mesh *b = tu_load_bunny();
    assert_true(mesh_closed(b)); /* genus 0 and closed: test_bunny */
    mesh_free(b);
    mesh *m = import_model("OFF/Cube.off", NULL);
    assert_true(mesh_closed(m));
    assert_true(m->closed); /* the importer sets it */
    mesh_free(m);
    /* open: a sphere with a hole, a model with holes, a CAD assembly whose parts are
     * open (13k edges of 2CylinderEngine have one triangle) */
    const char *open_models[] = {"STL/sphereWithHole.stl", "OFF/Wuson.off",
                                 "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"};
    for (size_t i = 0; i < sizeof open_models / sizeof open_models[0]; i++) {
        m = import_model(open_models[i], NULL);
        if (mesh_closed(m) || m->closed) fail_msg("%s is open, mesh_closed says closed", open_models[i]);
        mesh_free(m);
    }
}

static void test_bytes_and_free(void **state)
{
    (void)state;
    mesh_free(NULL);
    assert_int_equal(mesh_bytes(NULL), 0);
    ps_error err = {0};
    mesh *m = mesh_builtin("torus", 0, &err);
    assert_non_null(m);
    size_t want = sizeof *m + (size_t)m->nvertices * (3 + 3 + 2 + 4) * sizeof(float) +
                  (size_t)m->ntriangles * 3 * sizeof(uint32_t);
    assert_int_equal(mesh_bytes(m), want);
    mesh_free(m);
}

/* ---------------------------------------------------------------------------------------
 * Counting what a file holds
 * ------------------------------------------------------------------------------------- */

static bool same3(const float *a, const float *b)
{
    return a[0] == b[0] && a[1] == b[1] && a[2] == b[2];
}

/* Triangles of an OBJ: a face of k corners makes k - 2, unless two of its corners are at
 * one position (the import drops such faces whole). */
static uint32_t obj_triangles(const char *path)
{
    char *s = tu_read_file(path, NULL);
    float *v = NULL;
    size_t nv = 0, cap = 0;
    uint32_t n = 0;
    for (char *line = strtok(s, "\n"); line; line = strtok(NULL, "\n")) {
        if (line[0] == 'v' && (line[1] == ' ' || line[1] == '\t')) {
            if (nv == cap) {
                cap = cap ? 2 * cap : 1024;
                v = realloc(v, cap * 3 * sizeof *v);
                assert_non_null(v);
            }
            char *e = line + 1;
            for (int k = 0; k < 3; k++) v[3 * nv + k] = strtof(e, &e);
            nv++;
        }
        if (line[0] != 'f' || (line[1] != ' ' && line[1] != '\t')) continue;
        long idx[64];
        int k = 0;
        for (char *q = line + 1; *q && k < 64;) {
            while (*q == ' ' || *q == '\t' || *q == '\r') q++;
            if (!*q) break;
            long i = strtol(q, NULL, 10);
            idx[k++] = i > 0 ? i - 1 : (long)nv + i;
            while (*q && *q != ' ' && *q != '\t' && *q != '\r') q++;
        }
        bool degenerate = false;
        for (int i = 0; i < k; i++)
            for (int j = i + 1; j < k; j++) {
                assert_true(idx[i] >= 0 && (size_t)idx[i] < nv && idx[j] >= 0 && (size_t)idx[j] < nv);
                if (same3(v + 3 * idx[i], v + 3 * idx[j])) degenerate = true;
            }
        if (!degenerate) n += (uint32_t)(k - 2);
    }
    free(v);
    free(s);
    return n;
}

/* Triangles of an ASCII PLY or OFF: after the vertex lines, each face line starts with its
 * corner count. */
static uint32_t ascii_poly_triangles(const char *path)
{
    char *s = tu_read_file(path, NULL);
    long nv = 0, nf = 0;
    char *body;
    if (strncmp(s, "ply", 3) == 0) {
        char *v = strstr(s, "element vertex"), *f = strstr(s, "element face");
        assert_non_null(v);
        assert_non_null(f);
        nv = strtol(v + 14, NULL, 10);
        nf = strtol(f + 12, NULL, 10);
        body = strstr(s, "end_header");
        assert_non_null(body);
        body = strchr(body, '\n') + 1;
    } else {
        assert_true(strncmp(s, "OFF", 3) == 0);
        char *e;
        body = s + 3;
        nv = strtol(body, &e, 10);
        nf = strtol(e, &e, 10);
        strtol(e, &e, 10);
        body = strchr(e, '\n') + 1;
    }
    for (long i = 0; i < nv; i++) body = strchr(body, '\n') + 1;
    uint32_t n = 0;
    for (long i = 0; i < nf; i++) {
        n += (uint32_t)(strtol(body, NULL, 10) - 2);
        body = strchr(body, '\n');
        if (body) body++;
    }
    free(s);
    return n;
}

/* Facets of an STL, less those with two coincident corners (dropped by the import). */
static uint32_t stl_triangles(const char *path, uint32_t *facets)
{
    size_t len;
    char *s = tu_read_file(path, &len);
    uint32_t n = 0, degenerate = 0;
    if (strncmp(s, "solid", 5) == 0 && strstr(s, "facet")) {
        float v[3][3];
        int k = 0;
        for (char *q = strstr(s, "vertex"); q; q = strstr(q, "vertex")) {
            char *e = q + 6;
            for (int j = 0; j < 3; j++) v[k][j] = strtof(e, &e);
            q = e;
            if (++k == 3) {
                n++;
                if (same3(v[0], v[1]) || same3(v[1], v[2]) || same3(v[0], v[2])) degenerate++;
                k = 0;
            }
        }
    } else {
        uint32_t count;
        memcpy(&count, s + 80, 4);
        assert_true(84 + (size_t)count * 50 == len);
        for (uint32_t i = 0; i < count; i++) {
            float v[3][3];
            memcpy(v, s + 84 + 50 * (size_t)i + 12, sizeof v);
            n++;
            if (same3(v[0], v[1]) || same3(v[1], v[2]) || same3(v[0], v[2])) degenerate++;
        }
    }
    free(s);
    *facets = n;
    return n - degenerate;
}

/* A glTF file read for counting: its JSON and its one buffer. */
typedef struct gltf_doc {
    json_t *g;
    unsigned char *bin; /* buffers[0]: the glb BIN chunk, a data: URI, or a file beside */
    size_t bin_len;
} gltf_doc;

static int b64_value(int c)
{
    if (c >= 'A' && c <= 'Z') return c - 'A';
    if (c >= 'a' && c <= 'z') return c - 'a' + 26;
    if (c >= '0' && c <= '9') return c - '0' + 52;
    if (c == '+') return 62;
    if (c == '/') return 63;
    return -1;
}

static unsigned char *b64_decode(const char *s, size_t *len)
{
    size_t n = strlen(s);
    unsigned char *out = malloc(n / 4 * 3 + 3);
    assert_non_null(out);
    size_t o = 0;
    uint32_t acc = 0;
    int bits = 0;
    for (size_t i = 0; i < n; i++) {
        int v = b64_value((unsigned char)s[i]);
        if (v < 0) continue;
        acc = (acc << 6) | (uint32_t)v;
        bits += 6;
        if (bits >= 8) {
            bits -= 8;
            out[o++] = (unsigned char)(acc >> bits);
        }
    }
    *len = o;
    return out;
}

static gltf_doc gltf_load(const char *path)
{
    gltf_doc d = {0};
    size_t len;
    char *s = tu_read_file(path, &len);
    json_error_t jerr;
    if (len >= 20 && memcmp(s, "glTF", 4) == 0) {
        uint32_t chunk, bin_chunk;
        memcpy(&chunk, s + 12, 4);
        assert_memory_equal(s + 16, "JSON", 4);
        d.g = json_loadb(s + 20, chunk, 0, &jerr);
        if (20 + (size_t)chunk + 8 <= len) {
            memcpy(&bin_chunk, s + 20 + chunk, 4);
            assert_memory_equal(s + 24 + chunk, "BIN", 3);
            d.bin = malloc(bin_chunk);
            assert_non_null(d.bin);
            memcpy(d.bin, s + 28 + chunk, bin_chunk);
            d.bin_len = bin_chunk;
        }
    } else {
        d.g = json_loadb(s, len, 0, &jerr);
    }
    free(s);
    if (!d.g) fail_msg("%s: %s", path, jerr.text);
    json_t *buffers = json_object_get(d.g, "buffers");
    if (json_array_size(buffers) > 1) fail_msg("%s: more than one buffer", path);
    const char *uri = json_string_value(json_object_get(json_array_get(buffers, 0), "uri"));
    if (uri && strncmp(uri, "data:", 5) == 0) {
        const char *comma = strchr(uri, ',');
        assert_non_null(comma);
        d.bin = b64_decode(comma + 1, &d.bin_len);
    } else if (uri) {
        char side[1400];
        const char *slash = strrchr(path, '/');
        snprintf(side, sizeof side, "%.*s/%s", (int)(slash ? slash - path : 1), slash ? path : ".", uri);
        d.bin = (unsigned char *)tu_read_file(side, &d.bin_len);
    }
    return d;
}

/* Element `i` of accessor `a`, as up to 3 doubles. */
static void gltf_element(const gltf_doc *d, json_int_t a, size_t i, double out[3])
{
    json_t *acc = json_array_get(json_object_get(d->g, "accessors"), (size_t)a);
    json_t *view = json_array_get(json_object_get(d->g, "bufferViews"),
                                  (size_t)json_integer_value(json_object_get(acc, "bufferView")));
    assert_non_null(acc);
    assert_non_null(view);
    int ct = (int)json_integer_value(json_object_get(acc, "componentType"));
    const char *type = json_string_value(json_object_get(acc, "type"));
    int comps = strcmp(type, "SCALAR") == 0 ? 1 : strcmp(type, "VEC3") == 0 ? 3 : 0;
    assert_true(comps > 0);
    size_t csize = ct == 5121 ? 1 : ct == 5123 ? 2 : 4;
    size_t stride = (size_t)json_integer_value(json_object_get(view, "byteStride"));
    if (!stride) stride = csize * (size_t)comps;
    size_t off = (size_t)json_integer_value(json_object_get(view, "byteOffset")) +
                 (size_t)json_integer_value(json_object_get(acc, "byteOffset")) + i * stride;
    assert_true(off + csize * (size_t)comps <= d->bin_len);
    for (int k = 0; k < comps; k++) {
        const unsigned char *p = d->bin + off + csize * (size_t)k;
        if (ct == 5121) out[k] = p[0];
        else if (ct == 5123) out[k] = p[0] | p[1] << 8;
        else if (ct == 5125) out[k] = (double)((uint32_t)p[0] | (uint32_t)p[1] << 8 | (uint32_t)p[2] << 16 | (uint32_t)p[3] << 24);
        else {
            float f;
            memcpy(&f, p, 4);
            out[k] = f;
        }
    }
}

/* Triangles of one node and its children: every triangle primitive of its mesh, less
 * triangles with two corners alike (same index or same position: the import drops them). */
static uint64_t gltf_node_triangles(const gltf_doc *d, json_int_t node, int depth)
{
    assert_true(depth < 64);
    json_t *n = json_array_get(json_object_get(d->g, "nodes"), (size_t)node);
    assert_non_null(n);
    uint64_t tris = 0;
    json_t *mi = json_object_get(n, "mesh");
    if (mi) {
        json_t *prims = json_object_get(
            json_array_get(json_object_get(d->g, "meshes"), (size_t)json_integer_value(mi)), "primitives");
        size_t i;
        json_t *p;
        json_array_foreach(prims, i, p) {
            json_t *mode = json_object_get(p, "mode");
            if (mode && json_integer_value(mode) != 4) continue;
            json_t *ind = json_object_get(p, "indices");
            json_int_t pos = json_integer_value(json_object_get(json_object_get(p, "attributes"), "POSITION"));
            json_int_t counted = ind ? json_integer_value(ind) : pos;
            json_t *acc = json_array_get(json_object_get(d->g, "accessors"), (size_t)counted);
            size_t count = (size_t)json_integer_value(json_object_get(acc, "count"));
            for (size_t t = 0; t < count / 3; t++) {
                double v[3][3], idx[3];
                for (int k = 0; k < 3; k++) {
                    double e[3];
                    if (ind) gltf_element(d, json_integer_value(ind), 3 * t + (size_t)k, e);
                    idx[k] = ind ? e[0] : (double)(3 * t + (size_t)k);
                    gltf_element(d, pos, (size_t)idx[k], v[k]);
                }
                bool degenerate = false;
                for (int a = 0; a < 3; a++) {
                    int b = (a + 1) % 3;
                    if (idx[a] == idx[b] || (v[a][0] == v[b][0] && v[a][1] == v[b][1] && v[a][2] == v[b][2]))
                        degenerate = true;
                }
                if (!degenerate) tris++;
            }
        }
    }
    size_t i;
    json_t *c;
    json_array_foreach(json_object_get(n, "children"), i, c) tris += gltf_node_triangles(d, json_integer_value(c), depth + 1);
    return tris;
}

/* Triangles of a glTF 2.0 file's default scene, every node instance counted. */
static uint64_t gltf_triangles(const char *path)
{
    gltf_doc d = gltf_load(path);
    json_t *si = json_object_get(d.g, "scene");
    json_t *scene = json_array_get(json_object_get(d.g, "scenes"), si ? (size_t)json_integer_value(si) : 0);
    uint64_t tris = 0;
    size_t i;
    json_t *n;
    json_array_foreach(json_object_get(scene, "nodes"), i, n) tris += gltf_node_triangles(&d, json_integer_value(n), 0);
    json_decref(d.g);
    free(d.bin);
    return tris;
}

/* ---------------------------------------------------------------------------------------
 * Real files
 * ------------------------------------------------------------------------------------- */

static void assert_bounds(const mesh *m, const float lo[3], const float hi[3])
{
    for (int k = 0; k < 3; k++) {
        if (fabsf(m->bounds_min[k] - lo[k]) > 1e-5f || fabsf(m->bounds_max[k] - hi[k]) > 1e-5f)
            fail_msg("bounds[%d] = [%g, %g], expected [%g, %g]", k, (double)m->bounds_min[k],
                     (double)m->bounds_max[k], (double)lo[k], (double)hi[k]);
    }
}

static void test_import_obj(void **state)
{
    (void)state;
    const char *rel = "OBJ/box.obj";
    mesh *m = import_model(rel, NULL);
    assert_int_equal(m->ntriangles, obj_triangles(tu_path("PS_ASSIMP_MODELS", rel)));
    assert_int_equal(m->ntriangles, 12); /* 6 quads; the counter above must agree */
    /* 8 corners in the file; at most one vertex per face corner after joining. */
    assert_true(m->nvertices >= 8 && m->nvertices <= 24);
    assert_bounds(m, (float[3]){-0.5f, -0.5f, -0.5f}, (float[3]){0.5f, 0.5f, 0.5f});
    assert_true(fabsf(m->radius - sqrtf(0.75f)) < 1e-5f);
    assert_null(m->uvs); /* no vt lines */
    assert_null(m->tangents);
    check_face_normals(m, 0.5); /* smooth normals of a cube: 54.7 degrees off each face */
    mesh_free(m);

    rel = "OBJ/spider.obj"; /* several groups with texture coordinates */
    m = import_model(rel, NULL);
    uint32_t want = obj_triangles(tu_path("PS_ASSIMP_MODELS", rel));
    if (m->ntriangles != want) fail_msg("%s: %u triangles, the file has %u", rel, m->ntriangles, want);
    assert_non_null(m->uvs);
    assert_non_null(m->tangents);
    check_tangents(m, 1e-3);
    mesh_free(m);
}

static void test_import_ply(void **state)
{
    (void)state;
    mesh *m = import_model("PLY/cube.ply", NULL);
    assert_int_equal(m->ntriangles, ascii_poly_triangles(tu_path("PS_ASSIMP_MODELS", "PLY/cube.ply")));
    assert_int_equal(m->ntriangles, 12);
    assert_bounds(m, (float[3]){0, 0, 0}, (float[3]){1, 1, 1});
    assert_null(m->uvs);
    mesh_free(m);

    /* The same cube in binary PLY. */
    m = import_model("PLY/cube_binary.ply", NULL);
    assert_int_equal(m->ntriangles, 12);
    mesh_free(m);

    /* 24 vertices with normals and s/t: UVs, and tangents from them. */
    m = import_model("PLY/cube_uv.ply", NULL);
    assert_int_equal(m->ntriangles, ascii_poly_triangles(tu_path("PS_ASSIMP_MODELS", "PLY/cube_uv.ply")));
    assert_int_equal(m->nvertices, 24);
    assert_non_null(m->uvs);
    assert_non_null(m->tangents);
    check_tangents(m, 1e-3);
    check_face_normals(m, 0.99); /* flat faces with the file's own normals */
    assert_bounds(m, (float[3]){-1, -1, -1}, (float[3]){1, 1, 1});
    mesh_free(m);
}

static void test_import_stl(void **state)
{
    (void)state;
    const char *files[] = {"STL/Spider_ascii.stl", "STL/Spider_binary.stl"};
    uint32_t counts[2];
    for (int i = 0; i < 2; i++) {
        uint32_t facets;
        uint32_t want = stl_triangles(tu_path("PS_ASSIMP_MODELS", files[i]), &facets);
        assert_true(facets > 1000);
        mesh *m = import_model(files[i], NULL);
        if (m->ntriangles != want) fail_msg("%s: %u triangles, expected %u", files[i], m->ntriangles, want);
        assert_null(m->uvs);
        for (int k = 0; k < 3; k++) assert_true(m->bounds_min[k] < m->bounds_max[k]);
        counts[i] = m->ntriangles;
        mesh_free(m);
    }
    assert_int_equal(counts[0], counts[1]); /* the same spider twice */
}

static void test_import_off(void **state)
{
    (void)state;
    mesh *m = import_model("OFF/Cube.off", NULL);
    assert_int_equal(m->ntriangles, ascii_poly_triangles(tu_path("PS_ASSIMP_MODELS", "OFF/Cube.off")));
    assert_int_equal(m->ntriangles, 12);
    assert_bounds(m, (float[3]){-0.5f, -0.5f, -0.5f}, (float[3]){0.5f, 0.5f, 0.5f});
    mesh_free(m);
}

static void test_import_gltf(void **state)
{
    (void)state;
    const char *files[] = {"glTF2/BoxTextured-glTF/BoxTextured.gltf", "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb",
                           "glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf"};
    for (int i = 0; i < 3; i++) {
        mesh *m = import_model(files[i], NULL);
        uint64_t want = gltf_triangles(tu_path("PS_ASSIMP_MODELS", files[i]));
        assert_int_equal(want, 12);
        assert_int_equal(m->ntriangles, want);
        assert_int_equal(m->nvertices, 24); /* 4 per face: normals and UVs differ per face */
        assert_non_null(m->uvs);
        assert_non_null(m->tangents);
        check_tangents(m, 1e-3);
        /* The root node rotates the box; positions and normals must turn together. */
        check_face_normals(m, 0.999);
        assert_bounds(m, (float[3]){-0.5f, -0.5f, -0.5f}, (float[3]){0.5f, 0.5f, 0.5f});
        mesh_free(m);
    }
}

static void test_import_gltf_engine(void **state)
{
    (void)state;
    const char *rel = "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb";
    uint64_t want = gltf_triangles(tu_path("PS_ASSIMP_MODELS", rel));
    assert_true(want > 100000);
    mesh *m = import_model(rel, NULL);
    if (m->ntriangles != want)
        fail_msg("%s: %u triangles, the file has %llu", rel, m->ntriangles, (unsigned long long)want);
    assert_true(m->radius > 0 && isfinite(m->radius));
    mesh_free(m);
}

static void test_import_transforms(void **state)
{
    (void)state;
    /* One triangle translated, one mirrored in x, one scaled 4x in y under a translated
     * parent (tests/data/meshes/transforms.gltf, embedded buffer). */
    ps_error err = {0};
    const char *path = tu_path("PS_SOURCE_DIR", "tests/data/meshes/transforms.gltf");
    mesh *m = mesh_import_file(path, NULL, NULL, &err);
    if (!m) fail_msg("%s", err.message);
    assert_int_equal(m->ntriangles, gltf_triangles(path));
    assert_int_equal(m->ntriangles, 3);
    assert_bounds(m, (float[3]){-1, 0, -5}, (float[3]){11, 4, 0});
    /* Winding flipped under the mirror, normals by the inverse-transpose under the scale:
     * every face normal agrees with its vertex normals. */
    check_face_normals(m, 0.9999);
    mesh_free(m);
}

static void test_import_memory(void **state)
{
    (void)state;
    struct {
        const char *rel, *hint;
    } cases[] = {
        {"OBJ/box.obj", "obj"},
        {"STL/Spider_binary.stl", "stl"},
        {"STL/Spider_ascii.stl", ".STL"},
        {"PLY/cube_binary.ply", "ply"},
        {"OFF/Cube.off", "off"},
        {"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", "glb"},
        {"glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf", "gltf"},
        /* no hint: assimp recognises the bytes */
        {"glTF2/BoxTextured-glTF-Binary/BoxTextured.glb", NULL},
        {"glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf", NULL},
        {"PLY/cube_uv.ply", NULL},
        {"OBJ/spider.obj", NULL},
        {"STL/Spider_ascii.stl", NULL},
        {"OFF/Cube.off", NULL},
    };
    for (size_t i = 0; i < sizeof cases / sizeof cases[0]; i++) {
        mesh *f = import_model(cases[i].rel, NULL);
        size_t len;
        char *bytes = tu_read_file(tu_path("PS_ASSIMP_MODELS", cases[i].rel), &len);
        ps_error err = {0};
        mesh *m = mesh_import_memory(bytes, len, cases[i].hint, NULL, &err);
        free(bytes);
        if (!m) fail_msg("%s from memory (hint %s): %s", cases[i].rel, cases[i].hint ? cases[i].hint : "none",
                         err.message);
        assert_valid(m, cases[i].rel);
        assert_int_equal(m->ntriangles, f->ntriangles);
        assert_int_equal(m->nvertices, f->nvertices);
        assert_true((m->uvs == NULL) == (f->uvs == NULL));
        assert_bounds(m, f->bounds_min, f->bounds_max);
        mesh_free(m);
        mesh_free(f);
    }
}

static void test_import_memory_no_file_access(void **state)
{
    (void)state;
    /* BoxTextured.gltf names its buffer "BoxTextured0.bin". From disk it is found next to
     * the file; from memory nothing outside the bytes may be read, even when the working
     * directory holds that very file. */
    const char *dir = tu_path("PS_ASSIMP_MODELS", "glTF2/BoxTextured-glTF");
    char gltf[1100];
    snprintf(gltf, sizeof gltf, "%s/BoxTextured.gltf", dir);
    mesh *f = mesh_import_file(gltf, NULL, NULL, &(ps_error){0});
    assert_non_null(f);
    mesh_free(f);
    size_t len;
    char *bytes = tu_read_file(gltf, &len);
    char cwd[4096];
    assert_non_null(getcwd(cwd, sizeof cwd));
    assert_int_equal(chdir(dir), 0);
    ps_error err = {0};
    mesh *m = mesh_import_memory(bytes, len, "gltf", NULL, &err);
    assert_int_equal(chdir(cwd), 0);
    free(bytes);
    assert_null(m);
    assert_int_equal(err.code, PS_ERR_MESH);
}

static void test_import_file_hint(void **state)
{
    (void)state;
    /* An OBJ under a name that says nothing: the hint decides. */
    size_t len;
    char *bytes = tu_read_file(tu_path("PS_ASSIMP_MODELS", "OBJ/box.obj"), &len);
    char path[1100];
    snprintf(path, sizeof path, "%s/box_obj.dat", tu_out_dir("mesh"));
    FILE *fp = fopen(path, "wb");
    assert_non_null(fp);
    assert_int_equal(fwrite(bytes, 1, len, fp), len);
    fclose(fp);
    free(bytes);
    ps_error err = {0};
    mesh *m = mesh_import_file(path, "obj", NULL, &err);
    if (!m) fail_msg("%s with hint obj: %s", path, err.message);
    assert_int_equal(m->ntriangles, 12);
    mesh_free(m);
    /* A hint that is not a plain extension is refused before anything is read. */
    const char *bad[] = {"", ".", "o/bj", "../obj", "averyveryverylongextension"};
    for (size_t i = 0; i < sizeof bad / sizeof bad[0]; i++) {
        ps_error e2 = {0};
        assert_null(mesh_import_file(path, bad[i], NULL, &e2));
        assert_int_equal(e2.code, PS_ERR_MESH);
        assert_null(mesh_import_memory("v 0 0 0", 7, bad[i], NULL, &e2));
        assert_int_equal(e2.code, PS_ERR_MESH);
    }
}

/* ---------------------------------------------------------------------------------------
 * The bunny
 * ------------------------------------------------------------------------------------- */

/* Counts the [a,b,c] triples after `key` in the bunny's JS, independently of testutil. */
static uint32_t bunny_count(const char *js, const char *key)
{
    const char *p = strstr(js, key);
    assert_non_null(p);
    p = strchr(p, '[');
    assert_non_null(p);
    uint32_t n = 0;
    for (p++; *p && *p != ']'; p++)
        if (*p == '[') {
            n++;
            p = strchr(p, ']');
            assert_non_null(p);
        }
    return n;
}

static void test_bunny(void **state)
{
    (void)state;
    char *js = tu_read_file(tu_env("PS_BUNNY_JS"), NULL);
    uint32_t want_v = bunny_count(js, "exports.positions"), want_t = bunny_count(js, "exports.cells");
    free(js);
    assert_true(want_t > 3000);
    mesh *b = tu_load_bunny();
    assert_int_equal(b->nvertices, want_v);
    assert_int_equal(b->ntriangles, want_t);
    assert_valid(b, "npm bunny");
    /* A closed surface of genus 0: V - E + F = 2 with E = 3F/2. */
    assert_int_equal(2 * (int)b->nvertices - (int)b->ntriangles, 4);

    char path[1100];
    snprintf(path, sizeof path, "%s/bunny.obj", tu_out_dir("mesh"));
    FILE *fp = fopen(path, "w");
    assert_non_null(fp);
    fprintf(fp, "# npm bunny, written by test_mesh\n");
    for (uint32_t i = 0; i < b->nvertices; i++)
        fprintf(fp, "v %.9g %.9g %.9g\n", (double)b->positions[3 * i], (double)b->positions[3 * i + 1],
                (double)b->positions[3 * i + 2]);
    for (uint32_t t = 0; t < b->ntriangles; t++)
        fprintf(fp, "f %u %u %u\n", b->indices[3 * t] + 1, b->indices[3 * t + 1] + 1, b->indices[3 * t + 2] + 1);
    assert_int_equal(fclose(fp), 0);

    ps_error err = {0};
    mesh *m = mesh_import_file(path, NULL, NULL, &err);
    if (!m) fail_msg("bunny.obj: %s", err.message);
    assert_int_equal(m->ntriangles, b->ntriangles);
    /* Smooth normals are one per position on this crease-free surface, so joining
     * identical vertices gives back exactly the file's vertices. */
    assert_int_equal(m->nvertices, b->nvertices);
    assert_bounds(m, b->bounds_min, b->bounds_max);
    assert_true(fabsf(m->radius - b->radius) < 1e-5f);
    /* assimp's smooth normals agree with the test's own area-weighted ones. */
    uint32_t agree = 0;
    for (uint32_t i = 0; i < m->nvertices; i++) {
        const float *p = m->positions + 3 * i;
        for (uint32_t k = 0; k < b->nvertices; k++)
            if (same3(p, b->positions + 3 * k)) {
                const float *a = m->normals + 3 * i, *c = b->normals + 3 * k;
                if (a[0] * c[0] + a[1] * c[1] + a[2] * c[2] > 0.9f) agree++;
                break;
            }
    }
    assert_true(agree >= m->nvertices * 95 / 100);
    mesh_free(m);
    mesh_free(b);
}

/* ---------------------------------------------------------------------------------------
 * Malformed input
 * ------------------------------------------------------------------------------------- */

static void test_point_cloud_and_missing(void **state)
{
    (void)state;
    expect_mesh_error(tu_path("PS_ASSIMP_MODELS", "PLY/pond.0.ply"), NULL, "no triangles");
    expect_mesh_error(tu_path("PS_SOURCE_DIR", "tests/data/meshes/lines_only.obj"), NULL, "no triangles");

    ps_error err = {0};
    assert_null(mesh_import_file(tu_path("PS_ASSIMP_MODELS", "OBJ/no_such_file.obj"), NULL, NULL, &err));
    assert_int_equal(err.code, PS_ERR_NOT_FOUND);
    assert_non_null(strstr(err.message, "no_such_file.obj"));
    assert_null(mesh_import_file(tu_path("PS_ASSIMP_MODELS", "OBJ/box.obj/inside"), NULL, NULL, &err));
    assert_int_equal(err.code, PS_ERR_NOT_FOUND);
    assert_null(mesh_import_file("", NULL, NULL, &err));
    assert_int_equal(err.code, PS_ERR_NOT_FOUND);
    assert_null(mesh_import_file(NULL, NULL, NULL, &err));
    assert_int_equal(err.code, PS_ERR_NOT_FOUND);
    /* a directory is not a mesh */
    assert_null(mesh_import_file(tu_path("PS_ASSIMP_MODELS", "OBJ"), NULL, NULL, &err));
    assert_int_not_equal(err.code, PS_OK);
}

static void test_fixtures(void **state)
{
    (void)state;
    expect_mesh_error(tu_path("PS_SOURCE_DIR", "tests/data/meshes/index_out_of_range.obj"), NULL, NULL);
    expect_mesh_error(tu_path("PS_SOURCE_DIR", "tests/data/meshes/nan_vertex.obj"), NULL, "non-finite");
    expect_mesh_error(tu_path("PS_SOURCE_DIR", "tests/data/meshes/inf_vertex.obj"), NULL, "non-finite");
    expect_mesh_error(tu_path("PS_SOURCE_DIR", "tests/data/meshes/header_only.ply"), NULL, NULL);
    /* Counts far beyond what the bytes can hold: refused from the header, quickly, where
     * assimp would first reserve gigabytes (from memory too). */
    expect_mesh_error(tu_path("PS_SOURCE_DIR", "tests/data/meshes/huge_count.ply"), NULL, "PLY header declares");
    expect_mesh_error(tu_path("PS_SOURCE_DIR", "tests/data/meshes/huge_count.off"), NULL, "OFF header declares");
    size_t hlen;
    char *huge = tu_read_file(tu_path("PS_SOURCE_DIR", "tests/data/meshes/huge_count.ply"), &hlen);
    ps_error herr = {0};
    assert_null(mesh_import_memory(huge, hlen, NULL, NULL, &herr));
    assert_int_equal(herr.code, PS_ERR_MESH);
    assert_non_null(strstr(herr.message, "400000000 vertices"));
    free(huge);
    /* Zero normals in the file: repaired, not refused. */
    ps_error err = {0};
    mesh *m = mesh_import_file(tu_path("PS_SOURCE_DIR", "tests/data/meshes/zero_normals.obj"), NULL, NULL, &err);
    if (!m) fail_msg("zero_normals.obj: %s", err.message);
    assert_valid(m, "zero_normals.obj");
    assert_int_equal(m->ntriangles, 2);
    for (uint32_t i = 0; i < m->nvertices; i++) assert_true(fabsf(m->normals[3 * i + 2]) > 0.999f);
    mesh_free(m);
}

static void test_garbage(void **state)
{
    (void)state;
    unsigned char junk[4096];
    uint32_t x = 12345;
    for (size_t i = 0; i < sizeof junk; i++) {
        x = x * 1664525u + 1013904223u;
        junk[i] = (unsigned char)(x >> 24);
    }
    const char *hints[] = {NULL, "obj", "stl", "ply", "off", "gltf", "glb", "fbx", "3ds", "dae"};
    for (size_t i = 0; i < sizeof hints / sizeof hints[0]; i++) {
        ps_error err = {0};
        char what[64];
        snprintf(what, sizeof what, "garbage as %s", hints[i] ? hints[i] : "(sniffed)");
        expect_clean(mesh_import_memory(junk, sizeof junk, hints[i], NULL, &err), &err, what);
        /* text garbage too */
        ps_error e2 = {0};
        const char *text = "hello world\nthis is not a mesh at all\n1 2 3\n";
        expect_clean(mesh_import_memory(text, strlen(text), hints[i], NULL, &e2), &e2, what);
    }
    /* empty input */
    ps_error err = {0};
    assert_null(mesh_import_memory(junk, 0, "obj", NULL, &err));
    assert_int_equal(err.code, PS_ERR_MESH);
    assert_null(mesh_import_memory(NULL, 10, "obj", NULL, &err));
    assert_int_equal(err.code, PS_ERR_MESH);
    expect_mesh_error(tu_path("PS_ASSIMP_MODELS", "invalid/empty.obj"), NULL, NULL);
}

static void test_truncated(void **state)
{
    (void)state;
    /* A binary STL cut inside its 11th facet: the header promises more than is there. */
    size_t len;
    char *stl = tu_read_file(tu_path("PS_ASSIMP_MODELS", "STL/Spider_binary.stl"), &len);
    ps_error err = {0};
    size_t cut = 84 + 50 * 10 + 17;
    assert_true(len > cut);
    assert_null(mesh_import_memory(stl, cut, "stl", NULL, &err));
    assert_int_equal(err.code, PS_ERR_MESH);
    for (size_t n = 1; n < 200; n += 7) {
        ps_error e2 = {0};
        expect_clean(mesh_import_memory(stl, n, "stl", NULL, &e2), &e2, "truncated stl");
    }
    free(stl);
    /* The first 100 bytes of a real glb. */
    char *glb = tu_read_file(tu_path("PS_ASSIMP_MODELS", "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"), &len);
    assert_null(mesh_import_memory(glb, 100, "glb", NULL, &err));
    assert_int_equal(err.code, PS_ERR_MESH);
    assert_null(mesh_import_memory(glb, 100, NULL, NULL, &err));
    assert_int_equal(err.code, PS_ERR_MESH);
    free(glb);
    /* A .gltf cut in half (invalid JSON). */
    char *gltf = tu_read_file(tu_path("PS_ASSIMP_MODELS", "glTF2/BoxTextured-glTF-Embedded/BoxTextured.gltf"), &len);
    assert_null(mesh_import_memory(gltf, len / 2, "gltf", NULL, &err));
    assert_int_equal(err.code, PS_ERR_MESH);
    free(gltf);
}

/* Every file of assimp-testmodels' deliberately broken folders. */
static void test_broken_folders(void **state)
{
    (void)state;
    const char *dirs[] = {"glTF2/wrongTypes",       "glTF2/SchemaFailures", "glTF2/issue_3269",
                          "glTF2/IndexOutOfRange",  "glTF2/IncorrectVertexArrays", "glTF2/MissingBin",
                          "glTF2/RecursiveNodes",   "glTF2/TestNoRootNode", "glTF2/BoxWithInfinites-glTF-Binary",
                          "invalid"};
    for (size_t d = 0; d < sizeof dirs / sizeof dirs[0]; d++) {
        const char *dir = tu_path("PS_ASSIMP_MODELS", dirs[d]);
        char dirbuf[1100];
        snprintf(dirbuf, sizeof dirbuf, "%s", dir);
        DIR *dh = opendir(dirbuf);
        if (!dh) fail_msg("%s: %s", dirbuf, strerror(errno));
        int files = 0;
        struct dirent *e;
        while ((e = readdir(dh))) {
            char path[1400];
            snprintf(path, sizeof path, "%s/%s", dirbuf, e->d_name);
            struct stat st;
            if (stat(path, &st) != 0 || !S_ISREG(st.st_mode)) continue;
            files++;
            ps_error err = {0};
            expect_clean(mesh_import_file(path, NULL, NULL, &err), &err, path);
            /* and the same bytes from memory, sniffed */
            size_t len;
            char *bytes = tu_read_file(path, &len);
            ps_error e2 = {0};
            if (len) expect_clean(mesh_import_memory(bytes, len, NULL, NULL, &e2), &e2, path);
            free(bytes);
        }
        closedir(dh);
        if (files == 0) fail_msg("%s: no files", dirbuf);
    }
    /* Files named without an extension: assimp recognises them by their bytes. */
    mesh *f = import_model("OFF/formatDetection", NULL);
    assert_int_equal(f->ntriangles, ascii_poly_triangles(tu_path("PS_ASSIMP_MODELS", "OFF/formatDetection")));
    mesh_free(f);
    uint32_t facets;
    f = import_model("STL/formatDetection", NULL);
    assert_int_equal(f->ntriangles, stl_triangles(tu_path("PS_ASSIMP_MODELS", "STL/formatDetection"), &facets));
    mesh_free(f);
    /* The file that claims 353 billion vertices is refused from its header, before assimp
     * would reserve gigabytes for it. */
    expect_mesh_error(tu_path("PS_ASSIMP_MODELS", "invalid/OutOfMemory.off"), NULL, "OFF header declares");
    /* Infinite positions are fatal; bad normals are repaired. */
    expect_mesh_error(tu_path("PS_ASSIMP_MODELS", "glTF2/BoxWithInfinites-glTF-Binary/BoxWithInfinites.glb"), NULL,
                      "non-finite");
    mesh *m = import_model("glTF2/BoxBadNormals-glTF-Binary/BoxBadNormals.glb", NULL);
    assert_true(m->ntriangles > 0);
    mesh_free(m);
}

static void test_limits(void **state)
{
    (void)state;
    const char *rel = "STL/Spider_binary.stl";
    mesh *m = import_model(rel, NULL);
    uint32_t nt = m->ntriangles, nv = m->nvertices;
    mesh_free(m);
    ps_error err = {0};
    const char *path = tu_path("PS_ASSIMP_MODELS", rel);
    assert_null(mesh_import_file(path, NULL, &(mesh_limits){.max_triangles = nt - 1}, &err));
    assert_int_equal(err.code, PS_ERR_TOO_LARGE);
    assert_non_null(strstr(err.message, "triangles"));
    assert_null(mesh_import_file(path, NULL, &(mesh_limits){.max_vertices = nv - 1}, &err));
    assert_int_equal(err.code, PS_ERR_TOO_LARGE);
    assert_non_null(strstr(err.message, "vertices"));
    m = mesh_import_file(path, NULL, &(mesh_limits){.max_vertices = nv, .max_triangles = nt}, &err);
    assert_non_null(m);
    mesh_free(m);
    size_t len;
    char *bytes = tu_read_file(path, &len);
    assert_null(mesh_import_memory(bytes, len, "stl", &(mesh_limits){.max_triangles = 10}, &err));
    assert_int_equal(err.code, PS_ERR_TOO_LARGE);
    free(bytes);
    /* the 121k-triangle engine under a limit of 100k */
    assert_null(mesh_import_file(tu_path("PS_ASSIMP_MODELS", "glTF2/2CylinderEngine-glTF-Binary/2CylinderEngine.glb"),
                                 NULL, &(mesh_limits){.max_triangles = 100000}, &err));
    assert_int_equal(err.code, PS_ERR_TOO_LARGE);
}

/* assimp's messages go to the per-import log only: nothing on stdout or stderr, no
 * AssimpLog.txt, for imports that succeed and for ones that make assimp log errors. */
static void test_import_prints_nothing(void **state)
{
    (void)state;
    char path[1100];
    snprintf(path, sizeof path, "%s/import_output.txt", tu_out_dir("mesh"));
    fflush(stdout);
    fflush(stderr);
    int fd = open(path, O_WRONLY | O_CREAT | O_TRUNC, 0644);
    assert_true(fd >= 0);
    int so = dup(1), se = dup(2);
    assert_true(so >= 0 && se >= 0);
    dup2(fd, 1);
    dup2(fd, 2);
    ps_error e1 = {0}, e2 = {0}, e3 = {0}, e4 = {0};
    mesh *ok = mesh_import_file(tu_path("PS_ASSIMP_MODELS", "OBJ/box.obj"), NULL, NULL, &e1);
    mesh *bad1 = mesh_import_file(tu_path("PS_SOURCE_DIR", "tests/data/meshes/nan_vertex.obj"), NULL, NULL, &e2);
    mesh *bad2 = mesh_import_file(tu_path("PS_ASSIMP_MODELS", "PLY/pond.0.ply"), NULL, NULL, &e3);
    mesh *bad3 = mesh_import_memory("solid x\nfacet\n", 14, "stl", NULL, &e4);
    fflush(stdout);
    fflush(stderr);
    dup2(so, 1);
    dup2(se, 2);
    close(so);
    close(se);
    close(fd);
    assert_non_null(ok);
    assert_null(bad1);
    assert_null(bad2);
    expect_clean(bad3, &e4, "two-line stl");
    mesh_free(ok);
    struct stat st;
    assert_int_equal(stat(path, &st), 0);
    if (st.st_size != 0) fail_msg("imports wrote %lld bytes to stdout/stderr (see %s)", (long long)st.st_size, path);
    assert_int_not_equal(access("AssimpLog.txt", F_OK), 0);
}

/* Imports from several threads at once: each gets its own result and its own error
 * message (assimp's C API keeps the last error in a global). */
typedef struct import_worker {
    int kind;
    int done;
    char failure[400];
} import_worker;

static void *import_worker_run(void *arg)
{
    import_worker *w = arg;
    static const char *const rel[] = {"OBJ/box.obj", "PLY/pond.0.ply", "tests/data/meshes/nan_vertex.obj",
                                      "glTF2/BoxTextured-glTF-Binary/BoxTextured.glb"};
    const char *root = getenv(w->kind == 2 ? "PS_SOURCE_DIR" : "PS_ASSIMP_MODELS");
    char path[1100];
    snprintf(path, sizeof path, "%s/%s", root ? root : ".", rel[w->kind]);
    for (int i = 0; i < 6; i++) {
        ps_error err = {0};
        mesh *m = mesh_import_file(path, NULL, NULL, &err);
        bool ok;
        switch (w->kind) {
        case 0: ok = m && m->ntriangles == 12 && !m->uvs; break;
        case 1: ok = !m && strstr(err.message, "no triangles"); break;
        case 2: ok = !m && strstr(err.message, "non-finite"); break;
        default: ok = m && m->ntriangles == 12 && m->uvs; break;
        }
        if (!ok) {
            snprintf(w->failure, sizeof w->failure, "%s, round %d: %s", rel[w->kind], i, m ? "imported" : err.message);
            mesh_free(m);
            return NULL;
        }
        mesh_free(m);
        w->done++;
    }
    return NULL;
}

static void test_concurrent_imports(void **state)
{
    (void)state;
    import_worker w[8];
    pthread_t th[8];
    for (int i = 0; i < 8; i++) {
        w[i] = (import_worker){.kind = i % 4};
        assert_int_equal(pthread_create(&th[i], NULL, import_worker_run, &w[i]), 0);
    }
    for (int i = 0; i < 8; i++) assert_int_equal(pthread_join(th[i], NULL), 0);
    for (int i = 0; i < 8; i++) {
        if (w[i].failure[0]) fail_msg("thread %d: %s", i, w[i].failure);
        assert_int_equal(w[i].done, 6);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_builtin_names),
        cmocka_unit_test(test_builtin_sphere),
        cmocka_unit_test(test_builtin_torus),
        cmocka_unit_test(test_builtin_blob),
        cmocka_unit_test(test_builtin_knot),
        cmocka_unit_test(test_builtin_subdivision),
        cmocka_unit_test(test_compute_bounds),
        cmocka_unit_test(test_check_rejects),
        cmocka_unit_test(test_repair),
        cmocka_unit_test(test_bytes_and_free),
        cmocka_unit_test(test_closed_cases),
        cmocka_unit_test(test_closed_meshes),
        cmocka_unit_test(test_import_obj),
        cmocka_unit_test(test_import_ply),
        cmocka_unit_test(test_import_stl),
        cmocka_unit_test(test_import_off),
        cmocka_unit_test(test_import_gltf),
        cmocka_unit_test(test_import_gltf_engine),
        cmocka_unit_test(test_import_transforms),
        cmocka_unit_test(test_import_memory),
        cmocka_unit_test(test_import_memory_no_file_access),
        cmocka_unit_test(test_import_file_hint),
        cmocka_unit_test(test_bunny),
        cmocka_unit_test(test_point_cloud_and_missing),
        cmocka_unit_test(test_fixtures),
        cmocka_unit_test(test_garbage),
        cmocka_unit_test(test_truncated),
        cmocka_unit_test(test_broken_folders),
        cmocka_unit_test(test_limits),
        cmocka_unit_test(test_import_prints_nothing),
        cmocka_unit_test(test_concurrent_imports),
    };
    /* PS_TEST_FILTER=test_bunny runs one test (a glob), for working on one part. */
    const char *filter = getenv("PS_TEST_FILTER");
    if (filter && *filter) cmocka_set_test_filter(filter);
    return cmocka_run_group_tests(tests, NULL, NULL);
}
