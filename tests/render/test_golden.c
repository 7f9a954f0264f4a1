/* test_golden.c — golden images of multi-layer styles on the built-in meshes and of every
 * preset: each style is rendered on EGL and compared with its reviewed reference PNG.
 *
 * Styles: tests/render/golden/<name>.json and presets/<name>.json; references:
 * tests/render/golden/<name>.png and tests/render/golden/preset-<name>.png.
 * Tolerance: per channel |difference| <= 6/255 on all but 0.1% of the pixels, and a mean
 * absolute difference below 0.5/255: room for a different Mesa build's rounding, not for
 * a changed model. On failure the render and an amplified difference image are written
 * to $PS_TEST_OUT/golden/. PS_UPDATE_GOLDEN=1 rewrites the references instead, or a
 * comma-separated list of labels only those (review them before committing).
 *
 * Each style is also rendered with the unspecialised shading program (every feature on,
 * the layers in a loop: render_options.unspecialised), which must give the same pixels
 * as the program specialised to the style (core/render.c): at most SPEC_MAX_DIFF per
 * channel. Specialising must only remove code that the style cannot reach. And each is
 * rendered by a second context that reads the surface plane with texelFetch
 * (render_desc.no_image_load) where the first reads it through an image (llvmpipe has
 * image load/store): the same bytes. The built-in meshes are closed, so a frame culls
 * their back faces (mesh_closed): each style is drawn with them too
 * (render_options.keep_back_faces), and must give the same bytes. */
#include "testutil.h"

#include <dirent.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gl_backend.h"
#include "image.h"
#include "render.h"
#include "style.h"

#define SPEC_MAX_DIFF 1

static gl_context *ctx, *ctx_fetch;
static render_ctx *rc, *rc_fetch; /* rc_fetch: render_desc.no_image_load */

static int setup(void **state)
{
    (void)state;
    tu_open_renderer(GL_BACKEND_EGL, &ctx, &rc);
    ps_error err = {0};
    ctx_fetch = gl_backend_open(&(gl_backend_desc){.kind = GL_BACKEND_EGL}, &err);
    if (!ctx_fetch) fail_msg("a second EGL context: %s", err.message);
    rc_fetch = render_create(ctx_fetch, &(render_desc){.no_image_load = 1}, &err);
    if (!rc_fetch) fail_msg("render_create (no_image_load): %s", err.message);
    /* Mesa's llvmpipe (the machines the suite runs on) has image load/store: both paths run */
    if (strstr(gl_backend_renderer(ctx), "llvmpipe") && !render_reads_image(rc))
        fail_msg("llvmpipe: the default context does not read the surface plane through an image");
    if (render_reads_image(rc_fetch)) fail_msg("render_desc.no_image_load: the context reads through an image");
    if (!gl_backend_make_current(ctx)) fail_msg("cannot make the first context current");
    return 0;
}

static int teardown(void **state)
{
    (void)state;
    gl_backend_make_current(ctx);
    tu_close_renderer(ctx, rc);
    gl_backend_make_current(ctx_fetch);
    tu_close_renderer(ctx_fetch, rc_fetch);
    return 0;
}

/* How many of n values differ between a and b (*max: by how much at most). */
static size_t count_differ(const uint8_t *a, const uint8_t *b, size_t n, int *max)
{
    size_t differ = 0;
    *max = 0;
    for (size_t i = 0; i < n; i++) {
        int d = abs((int)a[i] - (int)b[i]);
        differ += d != 0;
        if (d > *max) *max = d;
    }
    return differ;
}

/* Returns 1 when the render of json_path matches png_path. */
static int check_one(const char *json_path, const char *png_path, const char *label)
{
    size_t len;
    char *json = tu_read_file(json_path, &len);
    style s;
    ps_error err = {0};
    if (style_parse(json, len, NULL, &s, &err) != PS_OK) fail_msg("%s: %s: %s", json_path, err.path, err.message);
    free(json);
    mesh *m = mesh_builtin(s.mesh + 8, 0, &err);
    if (strncmp(s.mesh, "builtin:", 8) != 0 || !m) fail_msg("%s: golden styles use built-in meshes", json_path);
    uint8_t *px = NULL;
    render_timing tm = {0};
    if (render_frame(rc, &s, m, s.mesh, NULL, &px, &tm, &err) != PS_OK) fail_msg("%s: %s", json_path, err.message);
    /* the built-in meshes are closed: their back faces are culled, and drawing them too
     * must not change a byte */
    if (!tm.culled) fail_msg("%s: the built-in mesh's back faces were not culled", label);
    uint8_t *both = NULL;
    if (render_frame(rc, &s, m, s.mesh, &(render_options){.keep_back_faces = 1}, &both, &tm, &err) != PS_OK)
        fail_msg("%s (back faces drawn): %s", json_path, err.message);
    if (tm.culled) fail_msg("%s: render_options.keep_back_faces: the back faces were culled", label);
    const size_t nvalues = (size_t)s.width * (size_t)s.height * 4;
    int cull_max;
    size_t cull_differ = count_differ(px, both, nvalues, &cull_max);
    free(both);
    if (cull_differ)
        fail_msg("%s: with the back faces drawn too, %zu values differ, by up to %d/255", label, cull_differ, cull_max);
    uint8_t *plain = NULL;
    if (render_frame(rc, &s, m, s.mesh, &(render_options){.unspecialised = 1}, &plain, NULL, &err) != PS_OK)
        fail_msg("%s (unspecialised): %s", json_path, err.message);
    /* a thread draws with the context current on it */
    uint8_t *fetched = NULL;
    if (!gl_backend_make_current(ctx_fetch)) fail_msg("cannot make the second context current");
    if (render_frame(rc_fetch, &s, m, s.mesh, NULL, &fetched, NULL, &err) != PS_OK)
        fail_msg("%s (texelFetch): %s", json_path, err.message);
    if (!gl_backend_make_current(ctx)) fail_msg("cannot make the first context current");
    mesh_free(m);
    int spec_max, fetch_max;
    size_t spec_differ = count_differ(px, plain, nvalues, &spec_max);
    free(plain);
    size_t fetch_differ = count_differ(px, fetched, nvalues, &fetch_max);
    free(fetched);
    if (fetch_differ) fail_msg("%s: read with texelFetch, %zu values differ from the frame read through an image", label, fetch_differ);
    if (spec_max > SPEC_MAX_DIFF)
        fail_msg("%s: the specialised program differs from the unspecialised one by up to %d/255 (%zu values)", label,
                 spec_max, spec_differ);
    /* PS_UPDATE_GOLDEN=1 rewrites every reference; a comma-separated list of labels
     * (e.g. "knot-anisotropic,preset-gold") rewrites only those. */
    const char *update = getenv("PS_UPDATE_GOLDEN");
    int rewrite = 0;
    if (update && !strcmp(update, "1")) rewrite = 1;
    else if (update) {
        size_t ll = strlen(label);
        for (const char *p = update; (p = strstr(p, label)) != NULL; p += ll)
            if ((p == update || p[-1] == ',') && (p[ll] == ',' || p[ll] == 0)) rewrite = 1;
    }
    if (rewrite) {
        if (image_write_file(png_path, px, s.width, s.height, NULL, &err) != PS_OK) fail_msg("%s", err.message);
        print_message("  updated %s\n", png_path);
        free(px);
        return 1;
    }
    uint8_t *ref = NULL;
    int rw = 0, rh = 0;
    if (image_read_file(png_path, &ref, &rw, &rh, &err) != PS_OK)
        fail_msg("%s: no reference (%s); run with PS_UPDATE_GOLDEN=1 and review", label, err.message);
    if (rw != s.width || rh != s.height) fail_msg("%s: reference is %dx%d, render %dx%d", label, rw, rh, s.width, s.height);
    size_t n = (size_t)rw * (size_t)rh * 4, over = 0;
    double sum = 0;
    uint8_t *diff = malloc(n);
    for (size_t i = 0; i < n; i++) {
        int d = abs((int)px[i] - (int)ref[i]);
        sum += d;
        if (d > 6) over++;
        diff[i] = (i % 4 == 3) ? 255 : (uint8_t)(d * 16 > 255 ? 255 : d * 16);
    }
    double mean = sum / (double)n;
    int ok = over <= n / 1000 && mean < 0.5;
    print_message("  %-28s %zu values over 6/255, mean |diff| %.3f/255; against unspecialised: %zu values differ, "
                  "by at most %d%s\n",
                  label, over, mean, spec_differ, spec_max, ok ? "" : "  FAIL");
    if (!ok) {
        char path[1024];
        const char *dir = tu_out_dir("golden");
        snprintf(path, sizeof path, "%s/%s.png", dir, label);
        image_write_file(path, px, rw, rh, NULL, &err);
        snprintf(path, sizeof path, "%s/%s.diff.png", dir, label);
        image_write_file(path, diff, rw, rh, NULL, &err);
    }
    free(diff);
    free(ref);
    free(px);
    return ok;
}

static int run_folder(const char *json_dir_in, const char *prefix)
{
    char json_dir[1024]; /* a copy: tu_path's buffers rotate under the loop below */
    snprintf(json_dir, sizeof json_dir, "%s", json_dir_in);
    DIR *d = opendir(json_dir);
    if (!d) fail_msg("cannot open %s", json_dir);
    struct dirent *e;
    int count = 0, failed = 0;
    while ((e = readdir(d)) != NULL) {
        size_t l = strlen(e->d_name);
        if (l < 6 || strcmp(e->d_name + l - 5, ".json")) continue;
        char name[256], json_path[1536], png_path[1536];
        snprintf(name, sizeof name, "%s%.*s", prefix, (int)(l - 5), e->d_name);
        snprintf(json_path, sizeof json_path, "%s/%s", json_dir, e->d_name);
        snprintf(png_path, sizeof png_path, "%s/%s.png", tu_path("PS_SOURCE_DIR", "tests/render/golden"), name);
        failed += !check_one(json_path, png_path, name);
        count++;
    }
    closedir(d);
    if (count == 0) fail_msg("no styles in %s", json_dir);
    return failed;
}

static void test_golden_styles(void **state)
{
    (void)state;
    assert_int_equal(run_folder(tu_path("PS_SOURCE_DIR", "tests/render/golden"), ""), 0);
}

static void test_presets(void **state)
{
    (void)state;
    assert_int_equal(run_folder(tu_path("PS_SOURCE_DIR", "presets"), "preset-"), 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_golden_styles),
        cmocka_unit_test(test_presets),
    };
    return cmocka_run_group_tests_name("golden", tests, setup, teardown);
}
