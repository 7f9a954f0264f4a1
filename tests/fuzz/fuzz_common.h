/* fuzz_common.h — what the libFuzzer harnesses of tests/fuzz/ share: a NUL-terminated
 * copy of the input, the daemon's default style limits, and the style checks used by
 * both the style and the ramp harness.
 *
 * A broken property aborts (FUZZ_CHECK), which libFuzzer reports as a crash and saves as
 * an input to reproduce. Does: check. Does NOT: keep state between inputs.
 */
#ifndef PS_FUZZ_COMMON_H
#define PS_FUZZ_COMMON_H

#include <stddef.h>
#include <stdint.h>

#include "mesh.h"
#include "style.h"

#define FUZZ_CHECK(cond, ...)                                                                                          \
    do {                                                                                                               \
        if (!(cond)) fuzz_fail(__FILE__, __LINE__, #cond, __VA_ARGS__);                                                \
    } while (0)

void fuzz_fail(const char *file, int line, const char *cond, const char *fmt, ...)
    __attribute__((noreturn, format(printf, 4, 5)));

/* A malloc'd copy of data with a NUL after it (the caller frees). */
char *fuzz_cstr(const uint8_t *data, size_t size);

/* The limits `primshade serve` applies with its default settings (server/config.h). */
style_limits fuzz_daemon_limits(void);
mesh_limits fuzz_daemon_mesh_limits(void);

/* Parses json (len bytes, not NUL-terminated) under limits and checks every property the
 * rest of the program relies on: a failure is one of the documented codes with a UTF-8
 * message; a success writes a canonical form that parses again to the same canonical
 * form, and every value the renderer takes is finite and in its range (profiles, ramps,
 * keyframes). Returns the result of style_parse. */
ps_code fuzz_style_check(const char *json, size_t len, const style_limits *limits);

#endif
