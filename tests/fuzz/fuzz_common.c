/* fuzz_common.c — see fuzz_common.h. */
#include "fuzz_common.h"

#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "config.h"
#include "shading.h"

void fuzz_fail(const char *file, int line, const char *cond, const char *fmt, ...)
{
    va_list ap;
    fprintf(stderr, "%s:%d: property broken: %s\n  ", file, line, cond);
    va_start(ap, fmt);
    vfprintf(stderr, fmt, ap);
    va_end(ap);
    fputc('\n', stderr);
    abort();
}

char *fuzz_cstr(const uint8_t *data, size_t size)
{
    char *s = malloc(size + 1);
    if (!s) abort();
    if (size) memcpy(s, data, size);
    s[size] = '\0';
    return s;
}

style_limits fuzz_daemon_limits(void)
{
    config c;
    config_defaults(&c);
    return (style_limits){.max_pixels = c.max_pixels,
                          .max_layers = (int)c.max_layers,
                          .max_lights = (int)c.max_lights,
                          .max_stops = (int)c.max_stops,
                          .max_depth = (int)c.max_depth};
}

mesh_limits fuzz_daemon_mesh_limits(void)
{
    config c;
    config_defaults(&c);
    return (mesh_limits){.max_vertices = (uint32_t)c.max_vertices, .max_triangles = (uint32_t)c.max_triangles};
}

/* Strict UTF-8 (no overlongs, no surrogates, at most U+10FFFF): what jansson accepts. */
static bool utf8_ok(const char *s)
{
    const unsigned char *p = (const unsigned char *)s;
    while (*p) {
        unsigned c = *p, n, min;
        if (c < 0x80) {
            p++;
            continue;
        } else if ((c & 0xe0) == 0xc0) {
            n = 1, min = 0x80, c &= 0x1f;
        } else if ((c & 0xf0) == 0xe0) {
            n = 2, min = 0x800, c &= 0x0f;
        } else if ((c & 0xf8) == 0xf0) {
            n = 3, min = 0x10000, c &= 0x07;
        } else {
            return false;
        }
        for (unsigned i = 1; i <= n; i++) {
            if ((p[i] & 0xc0) != 0x80) return false;
            c = (c << 6) | (p[i] & 0x3f);
        }
        if (c < min || c > 0x10ffff || (c >= 0xd800 && c <= 0xdfff)) return false;
        p += n + 1;
    }
    return true;
}

static bool in01(double x)
{
    return isfinite(x) && x >= 0.0 && x <= 1.0;
}

static void check_rgba(const float rgba[4], const char *what, int i)
{
    for (int k = 0; k < 4; k++) FUZZ_CHECK(in01(rgba[k]), "%s %d: channel %d is %g", what, i, k, (double)rgba[k]);
}

/* The ramp the shader samples, as the CPU reference samples it. */
static void check_ramp(const style_stop *stops, int n, const char *what, int layer)
{
    float at[STYLE_MAX_STOPS], rgba[4 * STYLE_MAX_STOPS];
    for (int i = 0; i < n; i++) {
        FUZZ_CHECK(in01(stops[i].at), "%s of layer %d: stop %d at %g", what, layer, i, (double)stops[i].at);
        FUZZ_CHECK(i == 0 || stops[i].at >= stops[i - 1].at, "%s of layer %d: stops out of order", what, layer);
        check_rgba(stops[i].rgba, what, layer);
        at[i] = stops[i].at;
        memcpy(rgba + 4 * i, stops[i].rgba, sizeof stops[i].rgba);
    }
    static const double xs[] = {0.0, 1e-7, 0.1, 0.25, 0.5, 0.75, 0.999999, 1.0};
    for (size_t j = 0; j < sizeof xs / sizeof xs[0] + (size_t)n; j++) {
        double x = j < sizeof xs / sizeof xs[0] ? xs[j] : stops[j - sizeof xs / sizeof xs[0]].at;
        double out[4];
        shading_ramp_sample(at, rgba, n, x, out);
        for (int k = 0; k < 4; k++)
            FUZZ_CHECK(in01(out[k]), "%s of layer %d sampled at %.17g: channel %d is %.17g", what, layer, x, k, out[k]);
    }
}

static void check_vary(const style_vary *v, float lo, float hi, const char *what, int layer)
{
    if (v->kind != STYLE_VARY_KEYS) return;
    FUZZ_CHECK(v->nkeys >= 1 && v->nkeys <= STYLE_MAX_KEYS, "%s of layer %d: %d keys", what, layer, v->nkeys);
    static const double ts[] = {-1e9, -1.0, 0.0, 0.5, 1.0, 3.0, 1e9};
    for (size_t i = 0; i < sizeof ts / sizeof ts[0] + (size_t)v->nkeys; i++) {
        double t = i < sizeof ts / sizeof ts[0] ? ts[i] : v->keys[i - sizeof ts / sizeof ts[0]][0];
        float x = style_keys_eval(v, t);
        FUZZ_CHECK(isfinite(x) && x >= lo && x <= hi, "%s of layer %d at time %g: %g outside [%g, %g]", what, layer, t,
                   (double)x, (double)lo, (double)hi);
    }
}

/* Zero fields of style_limits mean the documented defaults (style.h). */
static style_limits effective(const style_limits *in)
{
    style_limits l = in ? *in : (style_limits){0};
    if (l.max_pixels <= 0) l.max_pixels = 4096L * 4096L;
    if (l.max_layers <= 0 || l.max_layers > STYLE_MAX_LAYERS) l.max_layers = STYLE_MAX_LAYERS;
    if (l.max_lights <= 0 || l.max_lights > STYLE_MAX_LIGHTS) l.max_lights = STYLE_MAX_LIGHTS;
    if (l.max_stops <= 0 || l.max_stops > STYLE_MAX_STOPS) l.max_stops = STYLE_MAX_STOPS;
    return l;
}

static void check_valid(const style *s, const style_limits *given)
{
    style_limits eff = effective(given);
    const style_limits *lim = &eff;
    FUZZ_CHECK(s->width >= 1 && s->width <= STYLE_MAX_DIM && s->height >= 1 && s->height <= STYLE_MAX_DIM, "size %dx%d",
               s->width, s->height);
    FUZZ_CHECK((long)s->width * s->height <= lim->max_pixels, "%dx%d over %ld pixels", s->width, s->height,
               lim->max_pixels);
    FUZZ_CHECK(s->antialias == 1 || s->antialias == 2 || s->antialias == 4, "antialias %d", s->antialias);
    FUZZ_CHECK(s->nlights >= 0 && s->nlights <= lim->max_lights, "%d lights", s->nlights);
    FUZZ_CHECK(s->nlayers >= 0 && s->nlayers <= lim->max_layers, "%d layers", s->nlayers);
    FUZZ_CHECK(memchr(s->mesh, '\0', sizeof s->mesh) != NULL, "mesh reference not terminated");
    check_rgba(s->background, "background", 0);
    for (int i = 0; i < s->nlights; i++)
        for (int k = 0; k < 3; k++)
            FUZZ_CHECK(isfinite(s->lights[i].vec[k]), "light %d: component %d is %g", i, k,
                       (double)s->lights[i].vec[k]);
    for (int i = 0; i < s->nlayers; i++) {
        const style_layer *l = &s->layers[i];
        FUZZ_CHECK(l->light >= 0 && l->light < s->nlights, "layer %d: light %d of %d", i, l->light, s->nlights);
        FUZZ_CHECK(l->falloff >= 0 && l->falloff <= l->cutoff && l->cutoff <= 180, "layer %d: falloff %g cutoff %g", i,
                   (double)l->falloff, (double)l->cutoff);
        FUZZ_CHECK(in01(l->specularity) && in01(l->opacity), "layer %d: specularity %g opacity %g", i,
                   (double)l->specularity, (double)l->opacity);
        FUZZ_CHECK(l->anisotropy > -1 && l->anisotropy < 1, "layer %d: anisotropy %g", i, (double)l->anisotropy);
        FUZZ_CHECK(l->nstops >= 1 && l->nstops <= lim->max_stops, "layer %d: %d stops", i, l->nstops);
        FUZZ_CHECK(l->nconcave >= 0 && l->nconcave <= lim->max_stops, "layer %d: %d concave stops", i, l->nconcave);
        check_ramp(l->stops, l->nstops, "ramp", i);
        if (l->nconcave) check_ramp(l->concave, l->nconcave, "ramp_concave", i);
        check_vary(&l->vary[STYLE_P_FALLOFF], 0, 180, "falloff", i);
        check_vary(&l->vary[STYLE_P_CUTOFF], 0, 180, "cutoff", i);
        check_vary(&l->vary[STYLE_P_SPECULARITY], 0, 1, "specularity", i);
        check_vary(&l->vary[STYLE_P_OPACITY], 0, 1, "opacity", i);
        check_vary(&l->vary[STYLE_P_EXTENT], -180, 180, "extent", i);
        /* The profile the shader evaluates, from the values at the style's time. */
        const double rad = 3.14159265358979323846 / 180.0;
        shading_profile p = shading_profile_make(l->falloff * rad, l->cutoff * rad);
        FUZZ_CHECK(isfinite(p.beta) && isfinite(p.gamma), "layer %d: beta %g gamma %g", i, p.beta, p.gamma);
        for (int k = 0; k <= 16; k++) {
            double u = k * 3.14159265358979323846 / 16;
            double I = shading_intensity(&p, u);
            FUZZ_CHECK(in01(I), "layer %d: I(%g) = %g (f %g, c %g)", i, u, I, (double)l->falloff, (double)l->cutoff);
        }
    }
}

ps_code fuzz_style_check(const char *json, size_t len, const style_limits *limits)
{
    static style s, again; /* large: kept off the stack */
    ps_error err = {0};
    ps_code rc = style_parse(json, len, limits, &s, &err);
    if (rc != PS_OK) {
        FUZZ_CHECK(rc == PS_ERR_SYNTAX || rc == PS_ERR_INVALID || rc == PS_ERR_TOO_LARGE, "code %d", (int)rc);
        FUZZ_CHECK(err.code == rc, "err.code %d, returned %d", (int)err.code, (int)rc);
        FUZZ_CHECK(err.message[0], "an error without a message");
        FUZZ_CHECK(utf8_ok(err.message), "message is not UTF-8: %s", err.message);
        FUZZ_CHECK(utf8_ok(err.path), "path is not UTF-8: %s", err.path);
        if (rc == PS_ERR_SYNTAX)
            FUZZ_CHECK(err.line >= 1 && err.column >= 1, "syntax error at %d:%d", err.line, err.column);
        return rc;
    }
    check_valid(&s, limits);
    char *canon = style_to_json(&s);
    FUZZ_CHECK(canon != NULL, "style_to_json failed on a valid style%s", "");
    FUZZ_CHECK(utf8_ok(canon), "canonical form is not UTF-8: %s", canon);
    ps_error err2 = {0};
    ps_code rc2 = style_parse(canon, strlen(canon), limits, &again, &err2);
    FUZZ_CHECK(rc2 == PS_OK, "the canonical form does not parse again (%s at %s): %s", err2.message, err2.path, canon);
    char *canon2 = style_to_json(&again);
    FUZZ_CHECK(canon2 && !strcmp(canon, canon2), "the canonical form is not stable:\n  %s\n  %s", canon,
               canon2 ? canon2 : "(null)");
    free(canon);
    free(canon2);
    return rc;
}
