/* A served frame's bytes (docs/design.md: Serving): PNG with fast
 * compression or JPEG, into memory. Pure: touches none of the server's
 * shared state (serve_internal.h). */
#include <png.h>
#include <stdio.h> /* before jpeglib.h, which needs FILE */
#include <jpeglib.h>
#include <stdlib.h>
#include <string.h>

#include "front/serve_internal.h"

static void serve_png_write(png_structp png, png_bytep data, size_t n) {
    serve_buffer *b = png_get_io_ptr(png);
    if (b->failed)
        return;
    if (b->length + n > b->capacity) {
        size_t cap = b->capacity ? 2 * b->capacity : 65536;
        while (cap < b->length + n)
            cap *= 2;
        unsigned char *grown = realloc(b->data, cap);
        if (!grown) {
            b->failed = 1;
            return;
        }
        b->data = grown, b->capacity = cap;
    }
    memcpy(b->data + b->length, data, n);
    b->length += n;
}

static void serve_png_flush(png_structp png) {
    (void)png;
}

/* Fast compression: the image crosses a local link, time matters more. */
int serve_encode_png(const unsigned char *rgb, int w, int h, serve_buffer *out) {
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!info || setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, info ? &info : NULL);
        return -1;
    }
    png_set_write_fn(png, out, serve_png_write, serve_png_flush);
    png_set_IHDR(png, info, (png_uint_32)w, (png_uint_32)h, 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    png_set_compression_level(png, 1);
    png_set_filter(png, 0, PNG_FILTER_SUB);
    png_write_info(png, info);
    for (int y = 0; y < h; y++)
        png_write_row(png, rgb + (size_t)y * w * 3);
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    return out->failed ? -1 : 0;
}

int serve_encode_jpeg(const unsigned char *rgb, int w, int h, int quality, serve_buffer *out) {
    struct jpeg_compress_struct c;
    struct jpeg_error_mgr jerr;
    c.err = jpeg_std_error(&jerr);
    jpeg_create_compress(&c);
    unsigned long length = 0;
    jpeg_mem_dest(&c, &out->data, &length);
    c.image_width = (JDIMENSION)w, c.image_height = (JDIMENSION)h;
    c.input_components = 3, c.in_color_space = JCS_RGB;
    jpeg_set_defaults(&c);
    jpeg_set_quality(&c, quality, TRUE);
    c.dct_method = JDCT_IFAST;
    jpeg_start_compress(&c, TRUE);
    while (c.next_scanline < c.image_height) {
        JSAMPROW row = (JSAMPROW)(rgb + (size_t)c.next_scanline * w * 3);
        jpeg_write_scanlines(&c, &row, 1);
    }
    jpeg_finish_compress(&c);
    jpeg_destroy_compress(&c);
    out->length = length;
    return 0;
}
