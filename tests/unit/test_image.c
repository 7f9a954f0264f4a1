/* test_image.c — the image module: PNG round trips at every compression setting, in
 * strips compressed on several threads too, RGB where every pixel is opaque, the other
 * formats decodable, and the animated PNG's structure (acTL, fcTL/fdAT sequence, CRCs)
 * with every frame recoverable bit for bit. */
#include "testutil.h"

#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <zlib.h>

#include "image.h"

static uint8_t *pattern(int w, int h, int seed)
{
    uint8_t *p = malloc((size_t)w * h * 4);
    for (int y = 0; y < h; y++)
        for (int x = 0; x < w; x++) {
            uint8_t *q = p + 4 * (y * w + x);
            q[0] = (uint8_t)(x * 7 + seed), q[1] = (uint8_t)(y * 5 + seed * 3), q[2] = (uint8_t)((x ^ y) + seed);
            q[3] = (uint8_t)(x + y < 20 ? 0 : 200 + (seed & 31));
        }
    return p;
}

static void test_png_round_trip(void **state)
{
    (void)state;
    const int w = 37, h = 23;
    uint8_t *px = pattern(w, h, 1);
    const image_encode_desc descs[] = {{.png_level = 0}, {.png_level = -1}, {.png_level = 9, .png_filter = 1},
                                       {.png_level = 6}};
    size_t sizes[4];
    for (int i = 0; i < 4; i++) {
        uint8_t *enc = NULL, *dec = NULL;
        size_t len = 0;
        int dw, dh;
        ps_error err = {0};
        assert_int_equal(image_encode(px, w, h, &descs[i], &enc, &len, &err), PS_OK);
        assert_true(len > 8 && !memcmp(enc, "\x89PNG", 4));
        assert_int_equal(image_decode(enc, len, &dec, &dw, &dh, &err), PS_OK);
        assert_int_equal(dw, w);
        assert_int_equal(dh, h);
        assert_memory_equal(dec, px, (size_t)w * h * 4); /* lossless, straight alpha kept */
        sizes[i] = len;
        free(enc);
        free(dec);
    }
    assert_true(sizes[1] > sizes[2]); /* "store" is larger than level 9 */
    free(px);
}

/* Walks a PNG's chunks (each CRC checked), inflates the IDATs' zlib stream (its Adler-32
 * checked by zlib) and returns how many IDAT chunks there were; the inflated length must
 * be the filtered rows' exactly. */
static int check_png_stream(const uint8_t *png, size_t len, int w, int h)
{
    assert_true(len > 8 && !memcmp(png, "\x89PNG\r\n\x1a\n", 8));
    size_t p = 8, zn = 0;
    uint8_t *z = NULL;
    int idat = 0, iend = 0;
    while (p + 12 <= len) {
        uint32_t n = (uint32_t)png[p] << 24 | (uint32_t)png[p + 1] << 16 | (uint32_t)png[p + 2] << 8 | png[p + 3];
        assert_true(p + 12 + n <= len);
        const uint8_t *type = png + p + 4, *c = png + p + 8 + n;
        assert_int_equal((uint32_t)c[0] << 24 | (uint32_t)c[1] << 16 | (uint32_t)c[2] << 8 | c[3],
                         (uint32_t)crc32(0, type, n + 4));
        if (!memcmp(type, "IDAT", 4)) {
            z = realloc(z, zn + n);
            memcpy(z + zn, type + 4, n);
            zn += n, idat++;
        }
        if (!memcmp(type, "IEND", 4)) iend = 1;
        p += 12 + n;
    }
    assert_int_equal(p, len);
    assert_true(iend);
    const int ctype = png[25]; /* IHDR's colour type: 6 RGBA, 2 RGB */
    assert_true(ctype == 6 || ctype == 2);
    const size_t raw = ((size_t)w * (ctype == 6 ? 4 : 3) + 1) * (size_t)h;
    uLongf got = (uLongf)raw + 16;
    uint8_t *rows = malloc(got);
    assert_int_equal(uncompress(rows, &got, z, (uLong)zn), Z_OK);
    assert_int_equal(got, raw);
    free(rows);
    free(z);
    return idat;
}

/* A large image is compressed in strips on several threads (image_encode_desc.threads),
 * joined into one zlib stream: at every setting, for 2, 3 and 8 strips, a valid PNG (its
 * CRCs, Adler-32 and length) that decodes to the pixels, not libpng's bytes (so the
 * strips were taken), and about libpng's size. An image under the strip size stays one
 * stream whatever the threads. */
static void test_png_strips(void **state)
{
    (void)state;
    const int w = 1103, h = 957; /* 1,055,571 pixels: up to 8 strips of at least 128k pixels */
    uint8_t *px = pattern(w, h, 3);
    /* a render's flat background over a third of the rows, which RLE and Up meet */
    for (int y = 0; y < h / 3; y++) memset(px + (size_t)y * w * 4, 0x20, (size_t)w * 4);
    const image_encode_desc settings[] = {{.png_level = 0}, {.png_level = -1}, {.png_level = 6}, {.png_filter = 2}};
    for (size_t i = 0; i < sizeof settings / sizeof *settings; i++) {
        uint8_t *ref = NULL;
        size_t ref_len = 0;
        ps_error err = {0};
        image_encode_desc one = settings[i];
        one.threads = 1;
        assert_int_equal(image_encode(px, w, h, &one, &ref, &ref_len, &err), PS_OK);
        const int threads[] = {2, 3, 8};
        for (int t = 0; t < 3; t++) {
            image_encode_desc d = settings[i];
            d.threads = threads[t];
            uint8_t *enc = NULL, *dec = NULL;
            size_t len = 0;
            int dw, dh;
            assert_int_equal(image_encode(px, w, h, &d, &enc, &len, &err), PS_OK);
            assert_int_equal(check_png_stream(enc, len, w, h), 1);
            assert_int_equal(image_decode(enc, len, &dec, &dw, &dh, &err), PS_OK);
            assert_int_equal(dw, w);
            assert_int_equal(dh, h);
            assert_memory_equal(dec, px, (size_t)w * h * 4);
            assert_true(len != ref_len || memcmp(enc, ref, len) != 0);
            print_message("setting %zu, %d strips: %zu bytes, libpng %zu\n", i, threads[t], len, ref_len);
            assert_true(len < ref_len + ref_len / 50 + 64); /* within 2% of one stream */
            free(enc);
            free(dec);
        }
        free(ref);
    }
    /* 256x256: one stream (libpng's bytes) even when asked for 8; 512x512 in 2 at most */
    uint8_t *small = pattern(256, 256, 5), *a = NULL, *b = NULL;
    size_t an = 0, bn = 0;
    ps_error err = {0};
    assert_int_equal(image_encode(small, 256, 256, &(image_encode_desc){.threads = 1}, &a, &an, &err), PS_OK);
    assert_int_equal(image_encode(small, 256, 256, &(image_encode_desc){.threads = 8}, &b, &bn, &err), PS_OK);
    assert_int_equal(an, bn);
    assert_memory_equal(a, b, an);
    check_png_stream(a, an, 256, 256);
    free(a);
    free(b);
    free(small);
    small = pattern(512, 512, 6);
    assert_int_equal(image_encode(small, 512, 512, &(image_encode_desc){.threads = 2}, &a, &an, &err), PS_OK);
    assert_int_equal(image_encode(small, 512, 512, &(image_encode_desc){.threads = 8}, &b, &bn, &err), PS_OK);
    assert_int_equal(an, bn);
    assert_memory_equal(a, b, an);
    free(a);
    free(b);
    free(small);
    free(px);
}

/* Every pixel opaque: an RGB PNG (colour type 2) at every setting, one stream and strips,
 * that decodes to the same pixels (alpha 255) and is smaller than the RGBA one that
 * png_keep_alpha asks for; one pixel short of opaque, RGBA. */
static void test_png_rgb_when_opaque(void **state)
{
    (void)state;
    const int sizes[][2] = {{37, 23}, {1103, 957}};
    const image_encode_desc settings[] = {{.png_level = 0}, {.png_level = -1}, {.png_level = 6, .png_filter = 1},
                                          {.png_filter = 2}, {.threads = 1}, {.threads = 3}};
    for (int z = 0; z < 2; z++) {
        const int w = sizes[z][0], h = sizes[z][1];
        uint8_t *px = pattern(w, h, 7);
        for (size_t i = 0; i < (size_t)w * h; i++) px[4 * i + 3] = 255;
        for (size_t k = 0; k < sizeof settings / sizeof *settings; k++) {
            ps_error err = {0};
            uint8_t *enc = NULL, *dec = NULL, *rgba = NULL;
            size_t len = 0, rgba_len = 0;
            int dw, dh;
            image_encode_desc d = settings[k];
            assert_int_equal(image_encode(px, w, h, &d, &enc, &len, &err), PS_OK);
            assert_int_equal(enc[25], 2);
            check_png_stream(enc, len, w, h);
            assert_int_equal(image_decode(enc, len, &dec, &dw, &dh, &err), PS_OK);
            assert_int_equal(dw, w);
            assert_int_equal(dh, h);
            assert_memory_equal(dec, px, (size_t)w * h * 4);
            d.png_keep_alpha = 1;
            assert_int_equal(image_encode(px, w, h, &d, &rgba, &rgba_len, &err), PS_OK);
            assert_int_equal(rgba[25], 6);
            print_message("%dx%d, setting %zu: RGB %zu bytes, RGBA %zu\n", w, h, k, len, rgba_len);
            assert_true(len < rgba_len);
            free(enc);
            free(dec);
            free(rgba);
        }
        /* one pixel not quite opaque: RGBA, and its alpha kept */
        px[4 * ((size_t)w * h / 2) + 3] = 254;
        uint8_t *enc = NULL, *dec = NULL;
        size_t len = 0;
        int dw, dh;
        ps_error err = {0};
        assert_int_equal(image_encode(px, w, h, NULL, &enc, &len, &err), PS_OK);
        assert_int_equal(enc[25], 6);
        assert_int_equal(image_decode(enc, len, &dec, &dw, &dh, &err), PS_OK);
        assert_memory_equal(dec, px, (size_t)w * h * 4);
        free(enc);
        free(dec);
        free(px);
    }
}

/* A file on disk decodes with straight alpha too (OpenImageIO would premultiply). */
static void test_read_file_keeps_straight_alpha(void **state)
{
    (void)state;
    const int w = 8, h = 8;
    uint8_t *px = pattern(w, h, 3);
    char path[1024];
    snprintf(path, sizeof path, "%s/alpha.png", tu_out_dir("image"));
    ps_error err = {0};
    assert_int_equal(image_write_file(path, px, w, h, NULL, &err), PS_OK);
    uint8_t *dec = NULL;
    int dw, dh;
    assert_int_equal(image_read_file(path, &dec, &dw, &dh, &err), PS_OK);
    assert_memory_equal(dec, px, (size_t)w * h * 4);
    free(dec);
    free(px);
}

static void test_other_formats(void **state)
{
    (void)state;
    const int w = 16, h = 12;
    uint8_t *px = pattern(w, h, 2);
    const image_format fmts[] = {IMAGE_JPEG, IMAGE_TIFF, IMAGE_EXR};
    for (int i = 0; i < 3; i++) {
        image_encode_desc d = {.format = fmts[i]};
        uint8_t *enc = NULL, *dec = NULL;
        size_t len = 0;
        int dw, dh;
        ps_error err = {0};
        if (image_encode(px, w, h, &d, &enc, &len, &err) != PS_OK) fail_msg("format %d: %s", i, err.message);
        assert_true(len > 16);
        assert_int_equal(image_decode(enc, len, &dec, &dw, &dh, &err), PS_OK);
        assert_int_equal(dw, w);
        assert_int_equal(dh, h);
        /* TIFF is lossless and keeps straight (unassociated) alpha through the decoder */
        if (fmts[i] == IMAGE_TIFF) assert_memory_equal(dec, px, (size_t)w * h * 4);
        free(enc);
        free(dec);
    }
    image_format f;
    assert_true(image_format_from_path("a/b.JPG", &f) == 1 && f == IMAGE_JPEG);
    assert_true(image_format_from_path("a.b/c", &f) == 1 && f == IMAGE_PNG);
    assert_true(image_format_from_path("x.gif", &f) == -1);
    assert_string_equal(image_format_mime(IMAGE_EXR), "image/x-exr");
    free(px);
}

static uint32_t be32(const uint8_t *p) { return (uint32_t)p[0] << 24 | (uint32_t)p[1] << 16 | (uint32_t)p[2] << 8 | p[3]; }

static void test_apng_structure(void **state)
{
    (void)state;
    const int w = 20, h = 10, n = 4;
    uint8_t *frames[4];
    for (int i = 0; i < n; i++) frames[i] = pattern(w, h, 10 * i);
    uint8_t *enc = NULL;
    size_t len = 0;
    ps_error err = {0};
    assert_int_equal(image_encode_apng((const uint8_t *const *)frames, n, w, h, 1, 24, NULL, &enc, &len, &err), PS_OK);
    /* walk the chunks: CRCs, acTL, sequence numbers, one fcTL per frame */
    size_t p = 8;
    uint32_t expect_seq = 0;
    int fctl = 0, actl_frames = -1, idat = 0;
    uint8_t ihdr[13];
    /* each frame's data, to rebuild a still PNG of it */
    uint8_t *data[4] = {0};
    size_t dlen[4] = {0};
    while (p + 12 <= len) {
        uint32_t cn = be32(enc + p);
        const uint8_t *type = enc + p + 4, *body = enc + p + 8;
        assert_true(p + 12 + cn <= len);
        assert_int_equal(be32(body + cn), (uint32_t)crc32(0, type, cn + 4));
        if (!memcmp(type, "IHDR", 4)) memcpy(ihdr, body, 13);
        if (!memcmp(type, "acTL", 4)) actl_frames = (int)be32(body);
        if (!memcmp(type, "fcTL", 4)) {
            assert_int_equal(be32(body), expect_seq++);
            assert_int_equal(be32(body + 4), w);
            assert_int_equal(body[20] << 8 | body[21], 1);
            assert_int_equal(body[22] << 8 | body[23], 24);
            fctl++;
        }
        if (!memcmp(type, "IDAT", 4) || !memcmp(type, "fdAT", 4)) {
            int f = fctl - 1;
            const uint8_t *d = body;
            size_t dn = cn;
            if (!memcmp(type, "fdAT", 4)) {
                assert_int_equal(be32(body), expect_seq++);
                d += 4, dn -= 4;
            } else {
                idat++;
            }
            data[f] = realloc(data[f], dlen[f] + dn);
            memcpy(data[f] + dlen[f], d, dn);
            dlen[f] += dn;
        }
        p += 12 + cn;
    }
    assert_int_equal(actl_frames, n);
    assert_int_equal(fctl, n);
    assert_int_equal(idat, 1);
    /* every frame, rewrapped as a still PNG, decodes to its own pixels */
    for (int f = 0; f < n; f++) {
        size_t sl = 8 + 25 + 12 + dlen[f] + 12;
        uint8_t *still = malloc(sl), *q = still;
        memcpy(q, "\x89PNG\r\n\x1a\n", 8), q += 8;
        uint8_t hdr[21] = {0, 0, 0, 13, 'I', 'H', 'D', 'R'};
        memcpy(hdr + 8, ihdr, 13);
        uint32_t c = (uint32_t)crc32(0, hdr + 4, 17);
        memcpy(q, hdr, 21), q += 21;
        *q++ = (uint8_t)(c >> 24), *q++ = (uint8_t)(c >> 16), *q++ = (uint8_t)(c >> 8), *q++ = (uint8_t)c;
        uint32_t dn = (uint32_t)dlen[f];
        *q++ = (uint8_t)(dn >> 24), *q++ = (uint8_t)(dn >> 16), *q++ = (uint8_t)(dn >> 8), *q++ = (uint8_t)dn;
        memcpy(q, "IDAT", 4);
        memcpy(q + 4, data[f], dn);
        c = (uint32_t)crc32(0, q, dn + 4);
        q += 4 + dn;
        *q++ = (uint8_t)(c >> 24), *q++ = (uint8_t)(c >> 16), *q++ = (uint8_t)(c >> 8), *q++ = (uint8_t)c;
        memcpy(q, "\0\0\0\0IEND\xae\x42\x60\x82", 12);
        uint8_t *dec = NULL;
        int dw, dh;
        assert_int_equal(image_decode(still, sl, &dec, &dw, &dh, &err), PS_OK);
        assert_memory_equal(dec, frames[f], (size_t)w * h * 4);
        free(dec);
        free(still);
        free(data[f]);
    }
    /* a viewer without APNG support shows the first frame */
    uint8_t *first = NULL;
    int dw, dh;
    assert_int_equal(image_decode(enc, len, &first, &dw, &dh, &err), PS_OK);
    assert_memory_equal(first, frames[0], (size_t)w * h * 4);
    free(first);
    free(enc);
    for (int i = 0; i < n; i++) free(frames[i]);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_png_round_trip),
        cmocka_unit_test(test_png_strips),
        cmocka_unit_test(test_png_rgb_when_opaque),
        cmocka_unit_test(test_read_file_keeps_straight_alpha),
        cmocka_unit_test(test_other_formats),
        cmocka_unit_test(test_apng_structure),
    };
    return cmocka_run_group_tests_name("image", tests, NULL, NULL);
}
