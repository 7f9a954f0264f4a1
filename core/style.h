/* style.h — the style document: JSON in, a validated plain C struct out.
 *
 * The style document is the contract shared by the CLI, the HTTP API and the web page
 * (the field reference with defaults and ranges is docs/STYLE.md). This module parses it
 * with jansson, validates every field (unknown fields are errors), fills every default,
 * and writes the canonical JSON form back (every default filled, keys sorted) which is
 * used for cache keys and by /v1/validate.
 *
 * Does: parse, validate, default, canonicalise. Does NOT: touch GL, files or HTTP, or
 * resolve the mesh reference (that is the caller's job, see mesh.h).
 *
 * Units: angles are degrees in the document and in this struct; colours are
 * display-space RGBA in [0,1] (no linearisation). The shading module converts to radians.
 */
#ifndef PS_STYLE_H
#define PS_STYLE_H

#include <stdbool.h>
#include <stddef.h>

#include "error.h"

/* Hard caps of the document (the server may configure tighter ones, see style_limits). */
#define STYLE_MAX_LAYERS 16
#define STYLE_MAX_LIGHTS 8
#define STYLE_MAX_STOPS 16
#define STYLE_MAX_DIM 8192
#define STYLE_MAX_MESH_REF 160
#define STYLE_MAX_ID 32

typedef enum { STYLE_PERSPECTIVE = 0, STYLE_ORTHOGRAPHIC } style_projection;
typedef enum { STYLE_LIGHT_DIRECTIONAL = 0, STYLE_LIGHT_POINT } style_light_type;
typedef enum { STYLE_SPACE_CAMERA = 0, STYLE_SPACE_WORLD } style_space;
typedef enum { STYLE_TANGENTS_MESH = 0, STYLE_TANGENTS_MERIDIAN } style_tangents;
typedef enum { STYLE_BLEND_ALPHA = 0, STYLE_BLEND_ADD, STYLE_BLEND_MULTIPLY, STYLE_BLEND_SCREEN } style_blend;

typedef struct style_stop {
    float at;       /* position over u/pi, in [0,1]; stops sorted by at */
    float rgba[4];  /* display-space colour */
} style_stop;

typedef struct style_light {
    char id[STYLE_MAX_ID];  /* "" when the document gave none */
    style_light_type type;
    float vec[3];           /* directional: towards the light (normalised); point: position */
    style_space space;      /* camera: x right, y up, z towards the viewer */
} style_light;

typedef struct style_layer {
    char name[64];
    bool enabled;           /* default true */
    int light;              /* index into style.lights (the document may give an id) */
    float specularity;      /* alpha in [0,1], default 0 */
    float extent;           /* tau in degrees [-180,180], default 0 */
    float falloff;          /* f in degrees [0,180], default 90 */
    float cutoff;           /* c in degrees [f,180], default 90 */
    float anisotropy;       /* lambda in (-1,1), default 0 */
    style_tangents tangents;/* default mesh (falls back to meridian without UVs) */
    float enhancement;      /* mu in degrees added to tau at full convexity, default 0 */
    float transition;       /* chi, default 1 */
    bool geometric_term;    /* default false */
    int nstops;             /* >= 1; "color" gives one stop */
    style_stop stops[STYLE_MAX_STOPS];
    style_blend blend;      /* default alpha */
    float opacity;          /* [0,1], default 1 */
} style_layer;

typedef struct style_camera {
    style_projection projection; /* default perspective */
    float fov;                   /* degrees, vertical-or-shorter-side, (0,170), default 30 */
    float azimuth, elevation;    /* degrees, default 0: looking down -Z, world Y up */
    float zoom;                  /* > 0, default 1 */
} style_camera;

typedef struct style_curvature {
    float scale;  /* finite-difference half-width in output pixels, [0.5, 16], default 1 */
} style_curvature;

typedef struct style {
    char mesh[STYLE_MAX_MESH_REF]; /* "builtin:sphere" (default), a library file name, "sha256:<hex>" */
    int width, height;             /* output pixels, default 512 */
    float background[4];           /* default transparent (0,0,0,0) */
    int antialias;                 /* supersampling factor 1, 2 or 4, default 2 */
    style_camera camera;
    style_curvature curvature;
    int nlights;
    style_light lights[STYLE_MAX_LIGHTS];
    int nlayers;
    style_layer layers[STYLE_MAX_LAYERS];
} style;

/* Limits enforced on top of the hard caps; zero fields mean "the hard cap". */
typedef struct style_limits {
    long max_pixels;   /* width*height (before antialias), default 4096*4096 */
    int max_layers;    /* default STYLE_MAX_LAYERS */
    int max_lights;    /* default STYLE_MAX_LIGHTS */
    int max_stops;     /* default STYLE_MAX_STOPS */
    int max_depth;     /* JSON nesting depth, default 16 */
} style_limits;

/* Fills *s with the defaults of an empty document "{}". */
void style_defaults(style *s);

/* Parses and validates a JSON document of len bytes. limits may be NULL (hard caps).
 * On success fills *out and returns PS_OK. On failure returns PS_ERR_SYNTAX (line and
 * column set) or PS_ERR_INVALID / PS_ERR_TOO_LARGE (path set, first error only) and
 * leaves *out unspecified. Never reads past len; the text need not be NUL-terminated. */
ps_code style_parse(const char *json, size_t len, const style_limits *limits, style *out, ps_error *err);

/* Writes the canonical JSON of s (every default filled, keys sorted, compact) into a
 * malloc'd NUL-terminated string the caller frees; NULL on allocation failure.
 * style_parse(style_to_json(s)) gives back s. */
char *style_to_json(const style *s);

/* Parses "#rrggbb" or "#rrggbbaa" into rgba in [0,1]; false when malformed. */
bool style_parse_color(const char *text, float rgba[4]);

#endif
