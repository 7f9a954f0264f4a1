/* test_reference.c — GL renders of the built-in sphere against the double-precision
 * reference evaluator (core/shading.c), on both backends.
 *
 * Set-up: orthographic camera, zoom 1 (the unit sphere's silhouette touches the image
 * border), antialias 1, opaque black background, one layer whose ramp is
 * K(u) = (u/pi, 1, 0): over black the pixel is then R = (u/pi) I(u), G = I(u), so one
 * render checks both u and I. The reference evaluates the analytic sphere at the pixel.
 *
 * Error bound (also in docs/RENDERING.md): for every pixel inside 0.95 of the silhouette
 * radius, each channel lies within [min, max] of the reference over the pixel's footprint
 * (the centre and 8 points half a pixel away), widened by 3/255; and the mean absolute
 * error over those pixels is below 0.75/255. The footprint absorbs the profile's steep
 * edges (step profiles, small fall-offs) where one pixel spans a jump; the 3/255 covers
 * 8-bit output, half-float intermediates and the tessellation of the sphere.
 *
 * test_perspective_plane does the same through a perspective camera on a flat quad whose
 * normal points away from the image plane (its view-space z < 0, seen only because the
 * rays at the side of a wide field of view are oblique): the reference intersects each
 * pixel's ray with the plane, so it checks what the G-buffer keeps and rebuilds (the
 * position from the depth, the view vector from it, the normal's z and its sign). */
#include "testutil.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "camera.h"
#include "gl_backend.h"
#include "image.h"
#include "render.h"
#include "shading.h"
#include "style.h"

#define W 96
#define H 96
#define DEG (M_PI / 180.0)

typedef struct fixture {
    gl_context *ctx;
    render_ctx *r;
    mesh *sphere;
    gl_backend_kind kind;
} fixture;

static int setup(void **state, gl_backend_kind kind)
{
    fixture *f = calloc(1, sizeof *f);
    ps_error err = {0};
    f->kind = kind;
    tu_open_renderer(kind, &f->ctx, &f->r);
    f->sphere = mesh_builtin("sphere", 0, &err);
    if (!f->sphere) fail_msg("mesh_builtin: %s", err.message);
    *state = f;
    return 0;
}
static int setup_egl(void **state) { return setup(state, GL_BACKEND_EGL); }
static int setup_osmesa(void **state) { return setup(state, GL_BACKEND_OSMESA); }

static int teardown(void **state)
{
    fixture *f = *state;
    tu_close_renderer(f->ctx, f->r);
    mesh_free(f->sphere);
    free(f);
    return 0;
}

typedef struct params {
    double alpha, tau_deg, f_deg, c_deg, lambda;
    double light[3];
    int geometric;
} params;

static void reference(const params *p, double x, double y, double out[2])
{
    double r2 = x * x + y * y;
    double n[3] = {x, y, sqrt(r2 < 1 ? 1 - r2 : 0)};
    double v[3] = {0, 0, 1}, t[3];
    shading_meridian_tangent(n, t);
    shading_params sp = {.alpha = p->alpha, .tau = p->tau_deg * DEG, .falloff = p->f_deg * DEG,
                         .cutoff = p->c_deg * DEG, .lambda = p->lambda, .geometric_term = p->geometric};
    shading_sample s = shading_eval(&sp, n, v, p->light, t, 0);
    out[0] = s.u / M_PI * s.intensity;
    out[1] = s.intensity;
}

static void make_style(const params *p, style *s)
{
    style_defaults(s);
    snprintf(s->mesh, sizeof s->mesh, "builtin:sphere");
    s->width = W, s->height = H, s->antialias = 1;
    s->camera.projection = STYLE_ORTHOGRAPHIC;
    s->background[0] = s->background[1] = s->background[2] = 0, s->background[3] = 1;
    s->nlights = 1;
    memset(&s->lights[0], 0, sizeof s->lights[0]);
    s->lights[0].type = STYLE_LIGHT_DIRECTIONAL;
    s->lights[0].space = STYLE_SPACE_CAMERA;
    double l = sqrt(p->light[0] * p->light[0] + p->light[1] * p->light[1] + p->light[2] * p->light[2]);
    for (int k = 0; k < 3; k++) s->lights[0].vec[k] = (float)(p->light[k] / l);
    s->nlayers = 1;
    style_layer *L = &s->layers[0];
    L->enabled = true;
    L->light = 0;
    L->specularity = (float)p->alpha;
    L->extent = (float)p->tau_deg;
    L->falloff = (float)p->f_deg;
    L->cutoff = (float)p->c_deg;
    L->anisotropy = (float)p->lambda;
    L->tangents = STYLE_TANGENTS_MERIDIAN;
    L->enhancement = 0;
    L->geometric_term = p->geometric;
    L->blend = STYLE_BLEND_ALPHA;
    L->opacity = 1;
    L->nstops = 2;
    L->stops[0] = (style_stop){.at = 0, .rgba = {0, 1, 0, 1}};
    L->stops[1] = (style_stop){.at = 1, .rgba = {1, 1, 0, 1}};
}

/* Renders p and compares; returns the number of pixels out of bound, and writes the
 * render and a diff image to the output folder when any is. */
static int compare(fixture *f, const params *p, double *mean_err)
{
    style s;
    make_style(p, &s);
    uint8_t *px = NULL;
    ps_error err = {0};
    if (render_frame(f->r, &s, f->sphere, "builtin:sphere", NULL, &px, NULL, &err) != PS_OK)
        fail_msg("render_frame: %s", err.message);
    int bad = 0, count = 0;
    double sum = 0;
    uint8_t *diff = calloc(W * H * 4, 1);
    for (int py = 0; py < H; py++)
        for (int pxl = 0; pxl < W; pxl++) {
            double x = (pxl + 0.5) / W * 2 - 1, y = 1 - (py + 0.5) / H * 2;
            uint8_t *d = diff + 4 * (py * W + pxl);
            d[3] = 255;
            if (x * x + y * y > 0.95 * 0.95) continue;
            double lo[2] = {1e9, 1e9}, hi[2] = {-1e9, -1e9}, centre[2];
            reference(p, x, y, centre);
            for (int j = -1; j <= 1; j++)
                for (int i = -1; i <= 1; i++) {
                    double e[2];
                    reference(p, x + i * 1.0 / W, y + j * 1.0 / H, e);
                    for (int k = 0; k < 2; k++) lo[k] = fmin(lo[k], e[k]), hi[k] = fmax(hi[k], e[k]);
                }
            count++;
            for (int k = 0; k < 2; k++) {
                double got = px[4 * (py * W + pxl) + k] / 255.0;
                sum += fabs(got - centre[k]) / 2;
                if (got < lo[k] - 3.0 / 255 || got > hi[k] + 3.0 / 255) {
                    bad++;
                    d[k] = 255;
                }
            }
        }
    *mean_err = sum / count;
    if (bad || *mean_err > 0.75 / 255) {
        char name[512];
        const char *dir = tu_out_dir("reference");
        snprintf(name, sizeof name, "%s/%s_a%.2f_t%.0f_f%.0f_c%.0f_l%.2f.png", dir,
                 f->kind == GL_BACKEND_EGL ? "egl" : "osmesa", p->alpha, p->tau_deg, p->f_deg, p->c_deg, p->lambda);
        image_write_file(name, px, W, H, NULL, &err);
        strcat(name, ".diff.png");
        image_write_file(name, diff, W, H, NULL, &err);
        print_message("  mismatch: %d channel values out of bound, mean error %.2f/255; render and diff in %s\n",
                      bad, *mean_err * 255, dir);
    }
    free(diff);
    free(px);
    return bad;
}

static void test_grid(void **state)
{
    fixture *f = *state;
    const double alphas[] = {0, 0.5, 1};
    const double taus[] = {-30, 0, 40};
    const double fc[][2] = {{90, 90}, {90, 180}, {30, 60}, {0, 0}, {60, 150}};
    const double lambdas[] = {0, 0.6, -0.6};
    const double lights[][3] = {{0, 0, 1}, {1, 1, 1}, {-0.6, 0.3, 0.5}};
    int renders = 0, failures = 0;
    double worst = 0;
    for (size_t a = 0; a < 3; a++)
        for (size_t t = 0; t < 3; t++)
            for (size_t k = 0; k < 5; k++)
                for (size_t l = 0; l < 3; l++) {
                    params p = {alphas[a], taus[t], fc[k][0], fc[k][1], lambdas[l], {0, 0, 0}, 0};
                    memcpy(p.light, lights[(a + t + k + l) % 3], sizeof p.light);
                    double mean;
                    int bad = compare(f, &p, &mean);
                    if (bad || mean > 0.75 / 255) {
                        failures++;
                        print_message("  alpha %.2f tau %.0f f %.0f c %.0f lambda %.2f\n", p.alpha, p.tau_deg,
                                      p.f_deg, p.c_deg, p.lambda);
                    }
                    worst = fmax(worst, mean);
                    renders++;
                }
    print_message("  %d renders on %s, worst mean error %.3f/255\n", renders, gl_backend_name(f->ctx), worst * 255);
    assert_int_equal(failures, 0);
}

static void test_geometric_term(void **state)
{
    fixture *f = *state;
    params p = {0.7, 0, 40, 80, 0, {0.3, 0.5, 1}, 1};
    double mean;
    assert_int_equal(compare(f, &p, &mean), 0);
    assert_true(mean <= 0.75 / 255);
}

/* The classic cases of MODEL.md through the whole pipeline: Phong diffuse is cos u. */
static void test_lambert_is_cosine(void **state)
{
    fixture *f = *state;
    params p = {0, 0, 90, 90, 0, {0, 0, 1}, 0};
    style s;
    make_style(&p, &s);
    s.layers[0].nstops = 1;
    s.layers[0].stops[0] = (style_stop){.at = 0, .rgba = {1, 1, 1, 1}};
    uint8_t *px = NULL;
    ps_error err = {0};
    assert_int_equal(render_frame(f->r, &s, f->sphere, "builtin:sphere", NULL, &px, NULL, &err), PS_OK);
    /* The centre faces the light (I = 1); at radius 0.8, n.l = 0.6. */
    int cx = W / 2, cy = H / 2;
    assert_true(abs(px[4 * (cy * W + cx)] - 255) <= 2);
    int x8 = (int)((0.8 + 1) / 2 * W);
    double xx = (x8 + 0.5) / W * 2 - 1, yy = 1 - (cy + 0.5) / H * 2;
    double expect = sqrt(1 - xx * xx - yy * yy);
    assert_true(fabs(px[4 * (cy * W + x8)] / 255.0 - expect) <= 3.0 / 255);
    /* Outside the silhouette: the background, opaque black. */
    assert_int_equal(px[0], 0);
    assert_int_equal(px[3], 255);
    free(px);
}

/* A flat quad off the image's centre, seen through a 90-degree perspective camera, its
 * normal n (view space) pointing right and away from the viewer, so n.z < 0: visible only
 * because the rays there are oblique (n . v > 0). Built in view space and taken to world
 * space through the camera that render_frame will make for the same framing sphere. */
static void test_perspective_plane(void **state)
{
    fixture *f = *state;
    const double gam = 12 * DEG;                       /* n tilted 12 degrees away */
    const double n[3] = {cos(gam), 0, -sin(gam)};
    const double e1[3] = {sin(gam), 0, cos(gam)}, e2[3] = {0, 1, 0}; /* the quad's axes */
    const double half = 0.45;                          /* half of its side */
    style s;
    params base = {0, 0, 90, 180, 0, {0, 0, 1}, 0};
    make_style(&base, &s);
    s.camera.projection = STYLE_PERSPECTIVE;
    s.camera.fov = 90;
    camera_desc cd = {.orthographic = false, .fov_deg = s.camera.fov, .azimuth_deg = s.camera.azimuth,
                      .elevation_deg = s.camera.elevation, .zoom = s.camera.zoom, .center = {0, 0, 0},
                      .radius = 1, .width = W, .height = H};
    camera cam;
    camera_make(&cd, &cam);
    /* the quad's centre: on the view ray 55% of the way to the left edge, 0.35 nearer
     * than the framing sphere's centre */
    double dist = sqrt(cam.eye[0] * cam.eye[0] + cam.eye[1] * cam.eye[1] + cam.eye[2] * cam.eye[2]);
    double zc = -(dist - 0.35);
    const double P0[3] = {-0.55 * cam.half_w * -zc, 0, zc};
    const double vc[3] = {-P0[0], -P0[1], -P0[2]};
    assert_true(n[0] * vc[0] + n[2] * vc[2] > 0.1 * dist); /* faces the eye, obliquely */

    mesh *m = calloc(1, sizeof *m);
    m->nvertices = 4, m->ntriangles = 2;
    m->positions = malloc(4 * 3 * sizeof(float));
    m->normals = malloc(4 * 3 * sizeof(float));
    m->indices = malloc(6 * sizeof(uint32_t));
    const double corner[4][2] = {{-1, -1}, {1, -1}, {1, 1}, {-1, 1}};
    for (int c = 0; c < 4; c++) {
        double pv[3], nw[3], pw[3];
        for (int k = 0; k < 3; k++) pv[k] = P0[k] + half * (corner[c][0] * e1[k] + corner[c][1] * e2[k]);
        /* view -> world: the view is rigid, p_v = R p_w + T, so p_w = R^T (p_v - T) */
        for (int k = 0; k < 3; k++) {
            pw[k] = nw[k] = 0;
            for (int i = 0; i < 3; i++) {
                pw[k] += cam.view[k * 4 + i] * (pv[i] - cam.view[12 + i]);
                nw[k] += cam.view[k * 4 + i] * n[i];
            }
            m->positions[3 * c + k] = (float)pw[k];
            m->normals[3 * c + k] = (float)nw[k];
        }
    }
    /* e1 x e2 = -n: (0,2,1) and (0,3,2) run counter-clockwise seen from the side n faces
     * (a front face: the geometry pass would flip a back face's normal) */
    const uint32_t idx[6] = {0, 2, 1, 0, 3, 2};
    memcpy(m->indices, idx, sizeof idx);
    mesh_compute_bounds(m);
    for (int k = 0; k < 3; k++) m->center[k] = 0;
    m->radius = 1;

    /* a diffuse layer lit from the upper right (camera space), and a mirror one lit from
     * where the quad's centre reflects the eye: the first depends on the normal, the
     * second on the view vector too */
    const double r0 = -(vc[0] * n[0] + vc[2] * n[2]) / dist; /* -v.n at the centre */
    const double mirror[3] = {-vc[0] / dist - 2 * r0 * n[0], 0 - 2 * r0 * n[1], -vc[2] / dist - 2 * r0 * n[2]};
    const struct { double alpha; double light[3]; } cases[] = {{0, {0.3, 0.2, 0.93}},
                                                               {1, {mirror[0], mirror[1] + 0.2, mirror[2]}}};
    for (size_t c = 0; c < sizeof cases / sizeof cases[0]; c++) {
        params p = base;
        p.alpha = cases[c].alpha;
        memcpy(p.light, cases[c].light, sizeof p.light);
        make_style(&p, &s);
        s.camera.projection = STYLE_PERSPECTIVE;
        s.camera.fov = 90;
        uint8_t *px = NULL;
        ps_error err = {0};
        if (render_frame(f->r, &s, m, "test:perspective-plane", NULL, &px, NULL, &err) != PS_OK)
            fail_msg("render_frame: %s", err.message);
        shading_params sp = {.alpha = p.alpha, .falloff = p.f_deg * DEG, .cutoff = p.c_deg * DEG};
        double nflip[3] = {n[0], n[1], -n[2]}, t[3] = {0, 1, 0};
        int count = 0, bad = 0;
        double sum = 0, sum_flip = 0;
        for (int py = 0; py < H; py++)
            for (int pxl = 0; pxl < W; pxl++) {
                double lo[2] = {1e9, 1e9}, hi[2] = {-1e9, -1e9}, centre[2] = {0, 0}, flipped[2] = {0, 0};
                int inside = 1;
                /* the pixel's footprint: its centre and 8 points half a pixel away */
                for (int j = -1; j <= 1 && inside; j++)
                    for (int i = -1; i <= 1 && inside; i++) {
                        double X = (pxl + 0.5 + 0.5 * i) / W * 2 - 1, Y = 1 - (py + 0.5 + 0.5 * j) / H * 2;
                        double d[3] = {X * cam.half_w, Y * cam.half_h, -1};
                        double tt = (n[0] * P0[0] + n[1] * P0[1] + n[2] * P0[2]) / (n[0] * d[0] + n[1] * d[1] + n[2] * d[2]);
                        double hit[3] = {tt * d[0], tt * d[1], tt * d[2]}, q[3];
                        for (int k = 0; k < 3; k++) q[k] = hit[k] - P0[k];
                        double a = q[0] * e1[0] + q[1] * e1[1] + q[2] * e1[2], b = q[0] * e2[0] + q[1] * e2[1] + q[2] * e2[2];
                        /* a pixel away from the quad's edges */
                        if (tt <= 0 || fabs(a) > half * 0.97 || fabs(b) > half * 0.97) { inside = 0; break; }
                        double v[3] = {-hit[0], -hit[1], -hit[2]};
                        shading_sample e = shading_eval(&sp, n, v, p.light, t, 0);
                        double ev[2] = {e.u / M_PI * e.intensity, e.intensity};
                        for (int k = 0; k < 2; k++) lo[k] = fmin(lo[k], ev[k]), hi[k] = fmax(hi[k], ev[k]);
                        if (i == 0 && j == 0) {
                            centre[0] = ev[0], centre[1] = ev[1];
                            shading_sample ef = shading_eval(&sp, nflip, v, p.light, t, 0);
                            flipped[0] = ef.u / M_PI * ef.intensity, flipped[1] = ef.intensity;
                        }
                    }
                if (!inside) continue;
                count++;
                for (int k = 0; k < 2; k++) {
                    double got = px[4 * (py * W + pxl) + k] / 255.0;
                    sum += fabs(got - centre[k]) / 2;
                    sum_flip += fabs(got - flipped[k]) / 2;
                    if (got < lo[k] - 3.0 / 255 || got > hi[k] + 3.0 / 255) bad++;
                }
            }
        print_message("  %s, alpha %.0f: %d pixels on the quad, %d channel values out of bound, mean error %.2f/255 "
                      "(%.1f/255 against the normal with z flipped)\n",
                      gl_backend_name(f->ctx), p.alpha, count, bad, sum / count * 255, sum_flip / count * 255);
        assert_true(count > 300);
        assert_int_equal(bad, 0);
        assert_true(sum / count <= 0.75 / 255);
        assert_true(sum_flip / count > 10.0 / 255); /* the test can tell the sign of n.z */
        free(px);
    }
    mesh_free(m);
}

int main(void)
{
    const struct CMUnitTest egl[] = {
        cmocka_unit_test(test_lambert_is_cosine),
        cmocka_unit_test(test_grid),
        cmocka_unit_test(test_geometric_term),
        cmocka_unit_test(test_perspective_plane),
    };
    int rc = cmocka_run_group_tests_name("reference_egl", egl, setup_egl, teardown);
    rc |= cmocka_run_group_tests_name("reference_osmesa", egl, setup_osmesa, teardown);
    return rc;
}
