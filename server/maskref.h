/* maskref.h — loading the mask images a style names ("by": "mask" mappings).
 *
 * Mask names are plain file names looked up in the mesh library folder (--mesh-dir),
 * confined to it like library meshes, and decoded with OpenImageIO (any format it reads;
 * greyscale in the red channel). The library is the operator's read-only folder, so its
 * images are decoded in-process.
 *
 * Does: resolve, decode and describe masks for render_options. Does NOT: cache (the GL
 * side keeps the last texture of each slot by key), or accept uploads.
 */
#ifndef PS_MASKREF_H
#define PS_MASKREF_H

#include <limits.h>

#include "error.h"
#include "render.h"
#include "style.h"

typedef struct maskref_set {
    int n;
    render_mask masks[STYLE_MAX_MASKS];     /* masks[i] borrows pixels[i] and keys[i] */
    uint8_t *pixels[STYLE_MAX_MASKS];
    char keys[STYLE_MAX_MASKS][PATH_MAX + 48];
} maskref_set;

/* Loads every mask s names from dir into out (zeroed first). Errors: PS_ERR_NOT_FOUND
 * with the JSON path of the first field naming the missing image (e.g.
 * "layers[1].opacity.image"), or the decoder's error. On failure out holds nothing. */
ps_code maskref_load(const style *s, const char *dir, maskref_set *out, ps_error *err);

/* Frees what maskref_load loaded; a zeroed set does nothing. */
void maskref_free(maskref_set *set);

/* The JSON path of the first field of s naming mask k into buf. */
void maskref_path(const style *s, int k, char *buf, size_t n);

#endif
