/* test_variations.c — the dynamic side of the style (issue: variations): keyframes
 * against hand-computed values, mapping weights and eases, the validation of every
 * variation form with its path, cutoff >= falloff after evaluation, the illumination
 * frame and isolines fields, and the canonical round trip of all of it. */
#include "testutil.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "style.h"

static style *parse_ok(const char *json)
{
    style *s = malloc(sizeof *s);
    ps_error e = {0};
    if (style_parse(json, strlen(json), NULL, s, &e) != PS_OK)
        fail_msg("expected %s to be accepted, got %s: %s", json, e.path, e.message);
    return s;
}

static void expect_error(const char *json, const char *path, const char *substring)
{
    style *s = malloc(sizeof *s);
    ps_error e = {0};
    ps_code rc = style_parse(json, strlen(json), NULL, s, &e);
    free(s);
    if (rc == PS_OK || strcmp(e.path, path) != 0 || !strstr(e.message, substring))
        fail_msg("document %s\n  expected an error at \"%s\" containing \"%s\"\n  got %s at \"%s\": \"%s\"", json, path,
                 substring, ps_error_code_name(rc), e.path, e.message);
}

static void test_keys_interpolation(void **state)
{
    (void)state;
    style_vary v = {.kind = STYLE_VARY_KEYS, .nkeys = 3, .keys = {{0, 10}, {2, 30}, {3, 0}}};
    v.interp = STYLE_INTERP_LINEAR;
    assert_true(fabsf(style_keys_eval(&v, 1.0) - 20.0f) < 1e-6f);
    assert_true(fabsf(style_keys_eval(&v, 2.5) - 15.0f) < 1e-6f);
    assert_true(style_keys_eval(&v, -1.0) == 10.0f); /* constant before the first key */
    assert_true(style_keys_eval(&v, 9.0) == 0.0f);   /* and after the last */
    assert_true(style_keys_eval(&v, 2.0) == 30.0f);  /* exactly at a key */
    v.interp = STYLE_INTERP_STEP;
    assert_true(style_keys_eval(&v, 1.999) == 10.0f);
    assert_true(style_keys_eval(&v, 2.5) == 30.0f);
    v.interp = STYLE_INTERP_SMOOTH;
    /* w = 0.25, smoothstep(0.25) = 0.25^2 (3 - 0.5) = 0.15625 -> 10 + 20 * 0.15625 */
    assert_true(fabsf(style_keys_eval(&v, 0.5) - 13.125f) < 1e-5f);
    /* the midpoint of a smooth segment is the linear midpoint */
    assert_true(fabsf(style_keys_eval(&v, 1.0) - 20.0f) < 1e-5f);
}

static void test_map_weight_eases(void **state)
{
    (void)state;
    style_map m = {.by = STYLE_BY_DEPTH, .from = {0.2f, 0.6f}, .ease = STYLE_EASE_LINEAR};
    assert_true(fabs(style_map_weight(&m, 0.4) - 0.5) < 1e-6);
    assert_true(style_map_weight(&m, 0.0) == 0 && style_map_weight(&m, 1.0) == 1);
    m.ease = STYLE_EASE_IN;
    assert_true(fabs(style_map_weight(&m, 0.4) - 0.25) < 1e-6);
    m.ease = STYLE_EASE_OUT;
    assert_true(fabs(style_map_weight(&m, 0.4) - 0.75) < 1e-6);
    m.ease = STYLE_EASE_SMOOTH;
    assert_true(fabs(style_map_weight(&m, 0.3) - 0.15625) < 1e-6);
    /* a reversed range runs the other way */
    style_map r = {.by = STYLE_BY_FACING, .from = {180, 0}};
    assert_true(fabs(style_map_weight(&r, 45) - 0.75) < 1e-6);
}

/* Keyframes are evaluated at the document's time while parsing (and by
 * style_apply_time when the time changes), numbers and colours alike. */
static void test_time_evaluation(void **state)
{
    (void)state;
    style *s = parse_ok("{\"time\": 1.5, \"layers\": [{\"extent\": {\"keys\": [[1, 10], [2, 30]]},"
                        "\"color\": {\"keys\": [[0, \"#000000\"], [3, \"#ffffff\"]]},"
                        "\"opacity\": {\"keys\": [[0, 1], [1, 0.25]], \"interp\": \"step\"}}]}");
    assert_true(fabsf(s->layers[0].extent - 20.0f) < 1e-5f);
    assert_true(fabsf(s->layers[0].stops[0].rgba[0] - 0.5f) < 1e-5f);
    assert_true(s->layers[0].stops[0].rgba[3] == 1.0f);
    assert_true(s->layers[0].opacity == 0.25f);
    s->time = 0;
    style_apply_time(s);
    assert_true(s->layers[0].extent == 10.0f && s->layers[0].stops[0].rgba[0] == 0.0f && s->layers[0].opacity == 1.0f);
    free(s);
}

/* Where fall-off or cut-off vary, the cut-off is clamped to the fall-off after evaluation
 * instead of being refused. */
static void test_cutoff_clamped_when_varying(void **state)
{
    (void)state;
    style *s = parse_ok("{\"time\": 1, \"layers\": [{\"falloff\": {\"keys\": [[0, 20], [1, 120]]}, \"cutoff\": 100}]}");
    assert_true(s->layers[0].falloff == 120.0f);
    assert_true(s->layers[0].cutoff == 120.0f);
    s->time = 0;
    style_apply_time(s);
    /* clamping is not undone: the constant cut-off is only ever raised */
    assert_true(s->layers[0].falloff == 20.0f);
    free(s);
    /* with both constant, the rule still holds as an error */
    expect_error("{\"layers\": [{\"falloff\": 50, \"cutoff\": 40}]}", "layers[0].cutoff", "must be >= falloff");
}

static void test_mappings_parse(void **state)
{
    (void)state;
    style *s = parse_ok("{\"layers\": [{\"specularity\": {\"by\": \"depth\", \"to\": [0, 1]},"
                        "\"extent\": {\"by\": \"facing\", \"from\": [0, 180], \"to\": [0, 60], \"axis\": [0, 0, 2], \"ease\": \"smooth\"},"
                        "\"opacity\": {\"by\": \"mask\", \"image\": \"spots.png\", \"to\": [0, 1]},"
                        "\"enhancement\": {\"by\": \"height\", \"from\": [0.2, 0.8], \"to\": [0, 20]}}]}");
    const style_layer *l = &s->layers[0];
    assert_int_equal(l->vary[STYLE_P_SPECULARITY].kind, STYLE_VARY_MAP);
    assert_int_equal(l->vary[STYLE_P_SPECULARITY].map.by, STYLE_BY_DEPTH);
    assert_true(l->vary[STYLE_P_SPECULARITY].map.from[0] == 0 && l->vary[STYLE_P_SPECULARITY].map.from[1] == 1);
    assert_int_equal(l->vary[STYLE_P_EXTENT].map.ease, STYLE_EASE_SMOOTH);
    assert_true(l->vary[STYLE_P_EXTENT].map.axis[2] == 1.0f); /* normalised */
    assert_int_equal(l->vary[STYLE_P_OPACITY].map.by, STYLE_BY_MASK);
    assert_int_equal(s->nmasks, 1);
    assert_string_equal(s->masks[0], "spots.png");
    assert_true(l->vary[STYLE_P_ENHANCEMENT].to[1] == 20.0f);
    free(s);
}

static void test_variation_errors(void **state)
{
    (void)state;
    expect_error("{\"layers\": [{\"extent\": {\"keys\": [[0, 10], [0, 20]]}}]}", "layers[0].extent.keys[1][0]",
                 "greater than the previous key's time");
    expect_error("{\"layers\": [{\"extent\": {\"keys\": [[0, 190]]}}]}", "layers[0].extent.keys[0][1]",
                 "must be a number in [-180, 180]");
    expect_error("{\"layers\": [{\"extent\": {\"keys\": []}}]}", "layers[0].extent.keys", "non-empty array");
    expect_error("{\"layers\": [{\"extent\": {\"keys\": [[0]]}}]}", "layers[0].extent.keys[0]", "[time, value] pair");
    expect_error("{\"layers\": [{\"extent\": {\"keys\": [[0, 1]], \"by\": \"depth\"}}]}", "layers[0].extent",
                 "either \"keys\" or \"by\"");
    expect_error("{\"layers\": [{\"extent\": {}}]}", "layers[0].extent", "must be a value");
    expect_error("{\"layers\": [{\"extent\": {\"by\": \"size\", \"to\": [0, 1]}}]}", "layers[0].extent.by",
                 "must be one of \"depth\", \"facing\", \"height\", \"mask\"");
    expect_error("{\"layers\": [{\"extent\": {\"by\": \"depth\"}}]}", "layers[0].extent.to", "is required");
    expect_error("{\"layers\": [{\"extent\": {\"by\": \"depth\", \"to\": [0, 200]}}]}", "layers[0].extent.to[1]",
                 "must be a number in [-180, 180]");
    expect_error("{\"layers\": [{\"extent\": {\"by\": \"depth\", \"from\": [1, 1], \"to\": [0, 1]}}]}",
                 "layers[0].extent.from", "two different bounds");
    expect_error("{\"layers\": [{\"extent\": {\"by\": \"depth\", \"to\": [0, 1], \"axis\": [0, 1, 0]}}]}",
                 "layers[0].extent.axis", "only for \"by\": \"facing\"");
    expect_error("{\"layers\": [{\"extent\": {\"by\": \"mask\", \"to\": [0, 1]}}]}", "layers[0].extent.image",
                 "is required");
    expect_error("{\"layers\": [{\"extent\": {\"by\": \"mask\", \"image\": \"../x.png\", \"to\": [0, 1]}}]}",
                 "layers[0].extent.image", "without a path");
    expect_error("{\"layers\": [{\"extent\": {\"keys\": [[0, 1]], \"ease\": \"in\"}}]}", "layers[0].extent.ease",
                 "unknown field");
    expect_error("{\"layers\": [{\"color\": {\"keys\": [[0, \"#zzzzzz\"]]}}]}", "layers[0].color.keys[0][1]",
                 "must be a colour");
    expect_error("{\"layers\": [{\"ramp\": [{\"at\": 0, \"color\": {\"by\": \"depth\", \"to\": [\"#000000\", \"#ffffff\"]}},"
                 "{\"at\": 1, \"color\": {\"by\": \"height\", \"to\": [\"#000000\", \"#ffffff\"]}}]}]}",
                 "layers[0].ramp[1].color", "the same \"by\"");
    expect_error("{\"layers\": [{\"ramp_concave\": [{\"at\": 0, \"color\": {\"keys\": [[0, \"#000000\"]]}}]}]}",
                 "layers[0].ramp_concave[0].color", "cannot vary");
    expect_error("{\"layers\": [{\"color\": {\"by\": \"depth\", \"to\": [\"#000000\", \"#ffffff\"]},"
                 "\"ramp_concave\": [{\"at\": 0, \"color\": \"#000000\"}]}]}",
                 "layers[0].ramp_concave", "cannot be combined with per-pixel colour mappings");
    expect_error("{\"illumination\": {\"azimuth\": {\"by\": \"depth\", \"to\": [0, 90]}}}", "illumination.azimuth",
                 "keyframed but not mapped");
    expect_error("{\"illumination\": {\"roll\": 3}}", "illumination.roll", "unknown field");
    expect_error("{\"isolines\": {\"layer\": 3}}", "isolines.layer", "index of a layer");
    expect_error("{\"isolines\": {\"count\": 0}}", "isolines.count", "1..64");
    expect_error("{\"isolines\": {\"width\": 40}}", "isolines.width", "[0.25, 16]");
    expect_error("{\"time\": \"now\"}", "time", "must be a number");
    char json[2048] = "{\"layers\": [";
    for (int i = 0; i < 5; i++) {
        char one[200];
        snprintf(one, sizeof one, "%s{\"opacity\": {\"by\": \"mask\", \"image\": \"m%d.png\", \"to\": [0, 1]}}", i ? "," : "", i);
        strcat(json, one);
    }
    strcat(json, "]}");
    expect_error(json, "layers[4].opacity.image", "at most 4 mask images");
}

static void test_round_trip_with_variations(void **state)
{
    (void)state;
    const char *doc =
        "{\"time\": 0.75, \"illumination\": {\"azimuth\": {\"keys\": [[0, 0], [1, 90]], \"interp\": \"smooth\"}, \"elevation\": 10},"
        "\"isolines\": {\"layer\": 1, \"count\": 5, \"color\": \"#ff000080\", \"width\": 2},"
        "\"layers\": [{\"extent\": {\"by\": \"facing\", \"from\": [30, 150], \"to\": [-20, 40], \"axis\": [0, 1, 0]},"
        "\"ramp_concave\": [{\"at\": 0, \"color\": \"#000000\"}]},"
        "{\"ramp\": [{\"at\": 0, \"color\": {\"by\": \"mask\", \"image\": \"a.png\", \"to\": [\"#102030\", \"#405060\"]}},"
        "{\"at\": 1, \"color\": \"#ffffff\"}],"
        "\"opacity\": {\"keys\": [[0, 0], [2, 1]], \"interp\": \"step\"}}]}";
    style *a = parse_ok(doc);
    char *text = style_to_json(a);
    assert_non_null(text);
    style *b = parse_ok(text);
    char *again = style_to_json(b);
    assert_string_equal(text, again); /* stable canonical form */
    assert_true(a->illumination.azimuth == b->illumination.azimuth);
    assert_true(fabsf(a->illumination.azimuth - 90 * 0.84375f) < 1e-3f); /* smoothstep(0.75) = 0.84375 */
    assert_int_equal(b->layers[0].vary[STYLE_P_EXTENT].kind, STYLE_VARY_MAP);
    assert_true(b->layers[0].vary[STYLE_P_EXTENT].map.axis[1] == 1.0f);
    assert_int_equal(b->layers[0].nconcave, 1);
    assert_int_equal(b->layers[1].stops[0].vary.kind, STYLE_VARY_MAP);
    assert_string_equal(b->masks[b->layers[1].stops[0].vary.map.mask], "a.png");
    assert_int_equal(b->isolines.layer, 1);
    assert_int_equal(b->isolines.count, 5);
    assert_true(b->layers[1].opacity == 0.0f); /* step: time 0.75 < 2 */
    free(text);
    free(again);
    free(a);
    free(b);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_keys_interpolation),     cmocka_unit_test(test_map_weight_eases),
        cmocka_unit_test(test_time_evaluation),        cmocka_unit_test(test_cutoff_clamped_when_varying),
        cmocka_unit_test(test_mappings_parse),         cmocka_unit_test(test_variation_errors),
        cmocka_unit_test(test_round_trip_with_variations),
    };
    return cmocka_run_group_tests_name("variations", tests, NULL, NULL);
}
