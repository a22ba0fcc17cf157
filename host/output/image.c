#include "output/image.h"

#include <errno.h>
#include <png.h>
#include <zlib.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>
#include <unistd.h>

static int image_png_rows(FILE *f, const uint8_t *rgb, int width, int height) {
    png_structp png = png_create_write_struct(PNG_LIBPNG_VER_STRING, NULL, NULL, NULL);
    png_infop info = png ? png_create_info_struct(png) : NULL;
    if (!info) {
        png_destroy_write_struct(&png, NULL);
        return -1;
    }
    if (setjmp(png_jmpbuf(png))) {
        png_destroy_write_struct(&png, &info);
        return -1;
    }
    png_init_io(png, f);
    png_set_IHDR(png, info, (png_uint_32)width, (png_uint_32)height, 8, PNG_COLOR_TYPE_RGB,
                 PNG_INTERLACE_NONE, PNG_COMPRESSION_TYPE_DEFAULT, PNG_FILTER_TYPE_DEFAULT);
    /* Fast: images are large and written per frame. One filter (UP) instead
     * of libpng's per-row choice of five and run-length matches at level 1
     * write a rendered 1024^2 frame ~3x faster than level 3 did, within
     * ~15% of its size (docs/design.md: Performance). */
    png_set_compression_level(png, 1);
    png_set_filter(png, PNG_FILTER_TYPE_BASE, PNG_FILTER_UP);
    png_set_compression_strategy(png, Z_RLE);
    png_write_info(png, info);
    for (int y = 0; y < height; y++)
        png_write_row(png, (png_const_bytep)(rgb + (size_t)y * width * 3));
    png_write_end(png, NULL);
    png_destroy_write_struct(&png, &info);
    return 0;
}

int image_write_png(const char *path, const uint8_t *rgb, int width, int height, ivr_err *err) {
    char tmp[4096];
    if (snprintf(tmp, sizeof tmp, "%s.tmp.%ld", path, (long)getpid()) >= (int)sizeof tmp)
        return ivr_fail(err, "%s: path too long", path);
    FILE *f = fopen(tmp, "wb");
    if (!f)
        return ivr_fail(err, "%s: cannot create the image (%s)", path, strerror(errno));
    int bad = image_png_rows(f, rgb, width, height);
    bad |= fclose(f) != 0;
    if (bad || rename(tmp, path) != 0) {
        remove(tmp);
        return ivr_fail(err, "%s: cannot write the image", path);
    }
    return 0;
}

int image_read_png(const char *path, uint8_t **rgb, int *width, int *height, ivr_err *err) {
    png_image img;
    memset(&img, 0, sizeof img);
    img.version = PNG_IMAGE_VERSION;
    if (!png_image_begin_read_from_file(&img, path))
        return ivr_fail(err, "%s: not a readable PNG (%s)", path, img.message);
    img.format = PNG_FORMAT_RGB;
    size_t bytes = PNG_IMAGE_SIZE(img);
    *rgb = malloc(bytes);
    if (!*rgb || !png_image_finish_read(&img, NULL, *rgb, 0, NULL)) {
        free(*rgb);
        *rgb = NULL;
        png_image_free(&img);
        return ivr_fail(err, "%s: cannot decode the PNG", path);
    }
    *width = (int)img.width;
    *height = (int)img.height;
    return 0;
}

int image_check_writable(const char *path, ivr_err *err) {
    char dir[4096];
    snprintf(dir, sizeof dir, "%s", path);
    char *slash = strrchr(dir, '/');
    if (!slash)
        snprintf(dir, sizeof dir, ".");
    else if (slash == dir)
        dir[1] = 0;
    else
        *slash = 0;
    struct stat st;
    if (stat(dir, &st) != 0 || !S_ISDIR(st.st_mode))
        return ivr_fail(err, "%s: the folder %s does not exist (create it first: mkdir -p %s)",
                        path, dir, dir);
    if (access(dir, W_OK | X_OK) != 0)
        return ivr_fail(err, "%s: the folder %s is not writable (%s)", path, dir, strerror(errno));
    return 0;
}

static int image_same_file(const char *a, const char *b) {
    struct stat sa, sb;
    return stat(a, &sa) == 0 && stat(b, &sb) == 0 && sa.st_dev == sb.st_dev &&
           sa.st_ino == sb.st_ino;
}

int image_check_output(const char *output, const char *const *inputs, int n, ivr_err *err) {
    for (int i = 0; i < n; i++)
        if (inputs[i] && (image_same_file(output, inputs[i]) || !strcmp(output, inputs[i])))
            return ivr_fail(err, "%s: the output would overwrite the input %s", output, inputs[i]);
    return image_check_writable(output, err);
}

void image_frame_path(const char *output, int frame, int frames, char *path, size_t size) {
    if (frames == 1) {
        snprintf(path, size, "%s", output);
        return;
    }
    const char *dot = strrchr(output, '.'), *slash = strrchr(output, '/');
    int has_ext = dot && (!slash || dot > slash);
    int stem = has_ext ? (int)(dot - output) : (int)strlen(output);
    snprintf(path, size, "%.*s_%04d%s", stem, output, frame, has_ext ? dot : ".png");
}
