/* fuzz_color.c — libFuzzer harness of the colour parser (style_parse_color).
 *
 * Checked: it accepts exactly "#" and 6 or 8 hex digits (an independent check here),
 * every channel it gives is k/255 for the digits given, alpha is 1 without them, and a
 * refused text leaves the output untouched; the same text inside a document parses the
 * same way (style_parse's "background"). Seeds: corpus/color/. */
#include <ctype.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "fuzz_common.h"

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size);

static int hexval(char c)
{
    return isdigit((unsigned char)c) ? c - '0' : tolower((unsigned char)c) - 'a' + 10;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    char *text = fuzz_cstr(data, size);
    size_t n = strlen(text); /* stops at an embedded NUL, as a C caller would */
    bool want = text[0] == '#' && (n == 7 || n == 9);
    for (size_t i = 1; want && i < n; i++) want = isxdigit((unsigned char)text[i]) != 0;

    float rgba[4] = {-1, -2, -3, -4};
    bool got = style_parse_color(text, rgba);
    FUZZ_CHECK(got == want, "style_parse_color(\"%s\") gave %d", text, got);
    if (got) {
        for (int k = 0; k < 4; k++) {
            double expect =
                (size_t)(1 + 2 * k) < n ? (hexval(text[1 + 2 * k]) * 16 + hexval(text[2 + 2 * k])) / 255.0 : 1.0;
            FUZZ_CHECK(fabs(rgba[k] - expect) < 1e-6, "\"%s\" channel %d: %g, expected %g", text, k, (double)rgba[k],
                       expect);
        }
    } else {
        FUZZ_CHECK(rgba[0] == -1 && rgba[1] == -2 && rgba[2] == -3 && rgba[3] == -4,
                   "a refused colour changed the output (\"%s\")", text);
    }

    /* In a document: a JSON string with the same bytes (escaped) as the background. */
    char *doc = malloc(6 * n + 64);
    if (!doc) abort();
    size_t o = (size_t)sprintf(doc, "{\"lights\":[],\"layers\":[],\"background\":\"");
    for (size_t i = 0; i < n; i++) {
        unsigned char c = (unsigned char)text[i];
        if (c < 0x20 || c == '"' || c == '\\' || c >= 0x80)
            o += (size_t)sprintf(doc + o, "\\u%04x", c);
        else
            doc[o++] = (char)c;
    }
    o += (size_t)sprintf(doc + o, "\"}");
    static style s;
    ps_error err = {0};
    ps_code rc = style_parse(doc, o, NULL, &s, &err);
    FUZZ_CHECK((rc == PS_OK) == got, "background \"%s\": style_parse gave %d (%s)", text, (int)rc, err.message);
    if (rc == PS_OK)
        for (int k = 0; k < 4; k++) FUZZ_CHECK(s.background[k] == rgba[k], "background channel %d differs", k);
    free(doc);
    free(text);
    return 0;
}
