/* fuzz_ramp.c — libFuzzer harness of the colour ramps (core/style.c parse_ramp and
 * colour variations, core/shading.c shading_ramp_sample), through style documents.
 *
 * The first byte picks where the rest of the input goes as a JSON value: a layer's
 * "ramp", its "ramp_concave" (beside a valid ramp), its "color", or the document's
 * "background"; so that mutations spend their time inside the ramp grammar instead of
 * rediscovering the document around it. The document is then checked as in fuzz_style
 * (round trip; every stop and every sample of the ramp finite and in [0,1]).
 * Seeds: corpus/ramp/ (each starts with its selector byte). */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static const char *const before[] = {
        "{\"layers\":[{\"ramp\":",
        "{\"layers\":[{\"ramp\":[{\"at\":0,\"color\":\"#000000\"}],\"ramp_concave\":",
        "{\"layers\":[{\"color\":",
        "{\"background\":",
    };
    static const char *const after[] = {"}]}", "}]}", "}]}", "}"};
    if (size < 1) return 0;
    size_t k = data[0] % (sizeof before / sizeof before[0]);
    size_t a = strlen(before[k]), b = strlen(after[k]), n = size - 1;
    char *doc = malloc(a + n + b);
    if (!doc) return 0;
    memcpy(doc, before[k], a);
    memcpy(doc + a, data + 1, n);
    memcpy(doc + a + n, after[k], b);
    style_limits lim = fuzz_daemon_limits();
    fuzz_style_check(doc, a + n + b, &lim);
    free(doc);
    return 0;
}
