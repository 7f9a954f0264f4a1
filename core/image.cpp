// image.cpp — image encoding and decoding: the project's one C++ file. See image.h.
//
// PNG is written with libpng directly: on this kind of machine OpenImageIO's PNG writer
// costs about 1.6x libpng at the same settings (docs/PERFORMANCE.md), and PNG is the
// service's hot path. JPEG, TIFF and EXR, and every decode, go through OpenImageIO.
#include "image.h"

#include <OpenImageIO/filesystem.h>
#include <OpenImageIO/imageio.h>
#include <png.h>

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <unistd.h>
#include <vector>

OIIO_NAMESPACE_USING

namespace {

struct png_sink {
    std::vector<uint8_t> bytes;
};

void png_write_cb(png_structp png, png_bytep data, png_size_t len)
{
    auto *sink = static_cast<png_sink *>(png_get_io_ptr(png));
    sink->bytes.insert(sink->bytes.end(), data, data + len);
}

void png_flush_cb(png_structp) {}

ps_code encode_png(const uint8_t *rgba, int w, int h, const image_encode_desc *d, png_sink *sink,
                   ps_error *err)
{
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, nullptr, nullptr, nullptr);
    png_infop info = png ? png_create_info_struct(png) : nullptr;
    if (!png || !info) {
        png_destroy_write_struct(&png, &info);
        return ps_error_set(err, PS_ERR_NOMEM, nullptr, "PNG encoder: out of memory");
    }
    // libpng reports errors by longjmp; nothing with a destructor lives in this frame
    // between here and the end but the sink, which the caller owns.
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return ps_error_set(err, PS_ERR_INTERNAL, nullptr, "PNG encoder failed");
    }
    int level = d->png_level == 0 ? 1 : d->png_level < 0 ? 0 : d->png_level > 9 ? 9 : d->png_level;
    png_set_write_fn(png, sink, png_write_cb, png_flush_cb);
    png_set_compression_level(png, level);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, d->png_filter == 1 ? PNG_ALL_FILTERS : PNG_FILTER_NONE);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 8, PNG_COLOR_TYPE_RGB_ALPHA, PNG_INTERLACE_NONE,
                 PNG_COMPRESSION_TYPE_BASE, PNG_FILTER_TYPE_BASE);
    png_write_info(png, info);
    for (int y = 0; y < h; y++) png_write_row(png, const_cast<png_bytep>(rgba + (size_t)y * (size_t)w * 4));
    png_write_end(png, info);
    png_destroy_write_struct(&png, &info);
    return PS_OK;
}

const char *ext_of(image_format f)
{
    switch (f) {
    case IMAGE_JPEG: return ".jpg";
    case IMAGE_TIFF: return ".tif";
    case IMAGE_EXR: return ".exr";
    default: return ".png";
    }
}

ps_code encode_oiio(const uint8_t *rgba, int w, int h, const image_encode_desc *d, std::vector<uint8_t> &out,
                    ps_error *err)
{
    Filesystem::IOVecOutput vec(out);
    std::string name = std::string("out") + ext_of(d->format);
    auto o = ImageOutput::create(name, &vec);
    if (!o) return ps_error_set(err, PS_ERR_UNSUPPORTED, nullptr, "no encoder for %s", ext_of(d->format));
    int channels = d->format == IMAGE_JPEG ? 3 : 4;
    ImageSpec spec(w, h, channels, d->format == IMAGE_EXR ? TypeDesc::HALF : TypeDesc::UINT8);
    if (d->format == IMAGE_JPEG) spec.attribute("Compression", "jpeg:" + std::to_string(d->jpeg_quality ? d->jpeg_quality : 90));
    spec.attribute("oiio:ioproxy", TypeDesc::PTR, &vec);
    if (!o->open(name, spec)) return ps_error_set(err, PS_ERR_INTERNAL, nullptr, "encoder: %s", o->geterror().c_str());
    bool ok;
    if (channels == 4) {
        ok = o->write_image(TypeDesc::UINT8, rgba);
    } else {
        // JPEG has no alpha: composite over white, as viewers would show it.
        std::vector<uint8_t> rgb((size_t)w * (size_t)h * 3);
        for (size_t i = 0; i < (size_t)w * (size_t)h; i++) {
            unsigned a = rgba[4 * i + 3];
            for (int c = 0; c < 3; c++) rgb[3 * i + c] = (uint8_t)((rgba[4 * i + c] * a + 255 * (255 - a) + 127) / 255);
        }
        ok = o->write_image(TypeDesc::UINT8, rgb.data());
    }
    if (!ok || !o->close()) return ps_error_set(err, PS_ERR_INTERNAL, nullptr, "encoder: %s", o->geterror().c_str());
    return PS_OK;
}

ps_code decode_into(std::unique_ptr<ImageInput> in, const char *what, uint8_t **out, int *w, int *h, ps_error *err)
{
    if (!in) return ps_error_set(err, PS_ERR_UNSUPPORTED, nullptr, "cannot read image %s: %s", what, OIIO::geterror().c_str());
    const ImageSpec &spec = in->spec();
    if (spec.width <= 0 || spec.height <= 0 || (long)spec.width * spec.height > 8192L * 8192L)
        return ps_error_set(err, PS_ERR_TOO_LARGE, nullptr, "image %s: size %dx%d out of range", what, spec.width, spec.height);
    int nc = spec.nchannels;
    std::vector<uint8_t> px((size_t)spec.width * (size_t)spec.height * (size_t)nc);
    if (!in->read_image(0, 0, 0, nc, TypeDesc::UINT8, px.data()))
        return ps_error_set(err, PS_ERR_UNSUPPORTED, nullptr, "cannot decode image %s: %s", what, in->geterror().c_str());
    size_t n = (size_t)spec.width * (size_t)spec.height;
    auto *rgba = static_cast<uint8_t *>(malloc(n * 4));
    if (!rgba) return ps_error_set(err, PS_ERR_NOMEM, nullptr, "out of memory");
    for (size_t i = 0; i < n; i++) {
        const uint8_t *p = &px[i * (size_t)nc];
        if (nc >= 3) {
            rgba[4 * i] = p[0], rgba[4 * i + 1] = p[1], rgba[4 * i + 2] = p[2];
            rgba[4 * i + 3] = nc >= 4 ? p[3] : 255;
        } else {
            rgba[4 * i] = rgba[4 * i + 1] = rgba[4 * i + 2] = p[0];
            rgba[4 * i + 3] = nc == 2 ? p[1] : 255;
        }
    }
    *out = rgba;
    *w = spec.width;
    *h = spec.height;
    return PS_OK;
}

} // namespace

extern "C" {

int image_format_parse(const char *name, image_format *out)
{
    if (!strcmp(name, "png")) *out = IMAGE_PNG;
    else if (!strcmp(name, "jpeg") || !strcmp(name, "jpg")) *out = IMAGE_JPEG;
    else if (!strcmp(name, "tiff") || !strcmp(name, "tif")) *out = IMAGE_TIFF;
    else if (!strcmp(name, "exr")) *out = IMAGE_EXR;
    else return 0;
    return 1;
}

int image_format_from_path(const char *path, image_format *out)
{
    const char *dot = strrchr(path, '.');
    const char *slash = strrchr(path, '/');
    if (!dot || (slash && dot < slash)) {
        *out = IMAGE_PNG;
        return 1;
    }
    std::string ext(dot + 1);
    for (auto &ch : ext) ch = (char)tolower((unsigned char)ch);
    return image_format_parse(ext.c_str(), out) ? 1 : -1;
}

const char *image_format_mime(image_format f)
{
    switch (f) {
    case IMAGE_JPEG: return "image/jpeg";
    case IMAGE_TIFF: return "image/tiff";
    case IMAGE_EXR: return "image/x-exr";
    default: return "image/png";
    }
}

ps_code image_encode(const uint8_t *rgba, int w, int h, const image_encode_desc *desc, uint8_t **out,
                     size_t *out_len, ps_error *err)
{
    static const image_encode_desc defaults = {};
    if (!desc) desc = &defaults;
    if (w <= 0 || h <= 0) return ps_error_set(err, PS_ERR_INTERNAL, nullptr, "image of size %dx%d", w, h);
    try {
        std::vector<uint8_t> bytes;
        ps_code rc;
        if (desc->format == IMAGE_PNG) {
            png_sink sink;
            sink.bytes.reserve((size_t)w * (size_t)h);
            rc = encode_png(rgba, w, h, desc, &sink, err);
            bytes.swap(sink.bytes);
        } else {
            rc = encode_oiio(rgba, w, h, desc, bytes, err);
        }
        if (rc != PS_OK) return rc;
        *out = static_cast<uint8_t *>(malloc(bytes.size() ? bytes.size() : 1));
        if (!*out) return ps_error_set(err, PS_ERR_NOMEM, nullptr, "out of memory");
        memcpy(*out, bytes.data(), bytes.size());
        *out_len = bytes.size();
        return PS_OK;
    } catch (const std::bad_alloc &) {
        return ps_error_set(err, PS_ERR_NOMEM, nullptr, "out of memory encoding an image");
    }
}

ps_code image_write_file(const char *path, const uint8_t *rgba, int w, int h, const image_encode_desc *desc,
                         ps_error *err)
{
    uint8_t *bytes = nullptr;
    size_t len = 0;
    ps_code rc = image_encode(rgba, w, h, desc, &bytes, &len, err);
    if (rc != PS_OK) return rc;
    std::string tmp = std::string(path) + ".tmp" + std::to_string(getpid());
    FILE *f = fopen(tmp.c_str(), "wb");
    if (!f) {
        free(bytes);
        return ps_error_set(err, PS_ERR_IO, nullptr, "cannot write %s: %s", path, strerror(errno));
    }
    bool ok = fwrite(bytes, 1, len, f) == len;
    ok = (fclose(f) == 0) && ok;
    free(bytes);
    if (!ok || rename(tmp.c_str(), path) != 0) {
        int e = errno;
        unlink(tmp.c_str());
        return ps_error_set(err, e == ENOSPC ? PS_ERR_NO_SPACE : PS_ERR_IO, nullptr, "cannot write %s: %s", path, strerror(e));
    }
    return PS_OK;
}

ps_code image_read_file(const char *path, uint8_t **out, int *w, int *h, ps_error *err)
{
    if (access(path, R_OK) != 0) return ps_error_set(err, PS_ERR_NOT_FOUND, nullptr, "image %s not found", path);
    return decode_into(ImageInput::open(path), path, out, w, h, err);
}

ps_code image_decode(const void *data, size_t len, uint8_t **out, int *w, int *h, ps_error *err)
{
    Filesystem::IOMemReader mem(const_cast<void *>(data), len);
    // Sniff the format from the magic bytes: OpenImageIO picks readers by name.
    const unsigned char *b = static_cast<const unsigned char *>(data);
    const char *name = "in.png";
    if (len >= 3 && b[0] == 0xff && b[1] == 0xd8) name = "in.jpg";
    else if (len >= 4 && ((b[0] == 'I' && b[1] == 'I') || (b[0] == 'M' && b[1] == 'M'))) name = "in.tif";
    else if (len >= 4 && b[0] == 0x76 && b[1] == 0x2f && b[2] == 0x31 && b[3] == 0x01) name = "in.exr";
    ImageSpec config;
    config.attribute("oiio:ioproxy", TypeDesc::PTR, &mem);
    return decode_into(ImageInput::open(name, &config, &mem), "in memory", out, w, h, err);
}

} // extern "C"
