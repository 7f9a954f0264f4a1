/* fuzz_style.c — libFuzzer harness of the style parser and validator (core/style.c):
 * the input is a style document, parsed as the daemon parses a POST /v1/render body
 * (its default limits) and with the hard caps only; see fuzz_style_check for what is
 * checked (canonical form parses back to itself, every value in range).
 * Seeds: corpus/style/ (the presets, the golden styles, hand-made edge cases);
 * dictionary: style.dict. */
#include <stddef.h>
#include <stdint.h>

#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    static style_limits daemon, caps;
    static int init;
    if (!init) {
        daemon = fuzz_daemon_limits();
        caps = (style_limits){0};
        init = 1;
    }
    /* Not NUL-terminated on purpose: style_parse must never read past len. */
    fuzz_style_check((const char *)data, size, &daemon);
    fuzz_style_check((const char *)data, size, &caps);
    return 0;
}
