/* test_artifacts.c — regressions of rendering artefacts once seen.
 *
 * Back light on a closed mesh: near the silhouette the front and back surfaces meet at
 * almost the same depth; a back face that wins a sample there shades with its flipped
 * normal and lights a stray sample on the dark side (seen at pixel (19, 275) of this very
 * view before back faces got a depth bias). Built-in meshes are closed, so a frame culls
 * their back faces: the view is drawn both ways, and with render_options.keep_back_faces
 * the bias is what keeps the dark side dark.
 *
 * A mask on a context's first frame: creating the mask texture once bound it on the
 * active unit, displacing the UV buffer, so the first frame sampled the mask at constant
 * UVs (seen in the CLI, which renders one frame per context). */
#include "testutil.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "gl_backend.h"
#include "render.h"
#include "style.h"

static void test_back_light_silhouette(void **state)
{
    (void)state;
    ps_error err = {0};
    gl_context *ctx;
    render_ctx *r;
    tu_open_renderer(GL_BACKEND_EGL, &ctx, &r);
    const char *meshes[] = {"sphere", "blob"};
    for (int pass = 0; pass < 4; pass++) {
        int k = pass / 2, keep = pass % 2;
        char json[512];
        snprintf(json, sizeof json,
                 "{\"mesh\": \"builtin:%s\", \"width\": 384, \"height\": 384, \"background\": \"#000000\","
                 "\"camera\": {\"elevation\": 10}, \"lights\": [{\"direction\": [0.75, 0.2, -0.65], \"space\": \"world\"}],"
                 "\"layers\": [{\"extent\": 89, \"falloff\": 0, \"cutoff\": 0, \"color\": \"#ffffff\"}]}",
                 meshes[k]);
        style *s = malloc(sizeof *s);
        assert_int_equal(style_parse(json, strlen(json), NULL, s, &err), PS_OK);
        mesh *m = mesh_builtin(meshes[k], 0, &err);
        uint8_t *px = NULL;
        render_timing tm = {0};
        assert_int_equal(render_frame(r, s, m, s->mesh, &(render_options){.keep_back_faces = keep}, &px, &tm, &err),
                         PS_OK);
        assert_int_equal(tm.culled, !keep);
        /* The light comes from the right and behind: the left third of the image is the
         * dark side, silhouette included, and must have no lit sample at all. */
        int stray = 0;
        for (int y = 0; y < 384; y++)
            for (int x = 0; x < 128; x++) stray += px[4 * (y * 384 + x)] > 8;
        print_message("  %s, back faces %s: %d stray lit pixels on the dark side\n", meshes[k], keep ? "drawn" : "culled",
                      stray);
        assert_int_equal(stray, 0);
        /* and the lit side is lit */
        int lit = 0;
        for (int y = 0; y < 384; y++)
            for (int x = 256; x < 384; x++) lit += px[4 * (y * 384 + x)] > 200;
        assert_true(lit > 500);
        free(px);
        mesh_free(m);
        free(s);
    }
    tu_close_renderer(ctx, r);
}

static void test_mask_on_first_frame(void **state)
{
    (void)state;
    enum { MW = 16, MH = 8 };
    uint8_t mask[MW * MH * 4];
    for (int i = 0; i < MW * MH; i++) {
        uint8_t g = (i % MW) < MW / 2 ? 255 : 0;
        mask[4 * i] = mask[4 * i + 1] = mask[4 * i + 2] = g, mask[4 * i + 3] = 255;
    }
    render_mask rm = {mask, MW, MH, "first-frame"};
    render_options opts = {.masks = &rm, .nmasks = 1};
    const char *json = "{\"width\": 64, \"height\": 64, \"antialias\": 1, \"background\": \"#000000\","
                       "\"camera\": {\"projection\": \"orthographic\"}, \"layers\": [{\"extent\": 180, \"color\": \"#ff0000\","
                       "\"opacity\": {\"by\": \"mask\", \"image\": \"m.png\", \"to\": [0, 1]}}]}";
    ps_error err = {0};
    style *s = malloc(sizeof *s);
    assert_int_equal(style_parse(json, strlen(json), NULL, s, &err), PS_OK);
    mesh *m = mesh_builtin("sphere", 0, &err);
    gl_context *ctx;
    render_ctx *r;
    tu_open_renderer(GL_BACKEND_EGL, &ctx, &r); /* a fresh context: this is its first frame */
    uint8_t *px = NULL;
    assert_int_equal(render_frame(r, s, m, "builtin:sphere", &opts, &px, NULL, &err), PS_OK);
    assert_true(px[4 * (32 * 64 + 16)] > 200); /* left half of the sphere: masked in */
    assert_true(px[4 * (32 * 64 + 48)] < 10);  /* right half: masked out */
    free(px);
    tu_close_renderer(ctx, r);
    mesh_free(m);
    free(s);
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_back_light_silhouette),
                                       cmocka_unit_test(test_mask_on_first_frame)};
    return cmocka_run_group_tests_name("artifacts", tests, NULL, NULL);
}
