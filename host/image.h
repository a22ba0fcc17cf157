/* Images: premultiplied RGBA float to RGB8 over a background, and PNG files
 * written through libpng to a temporary name and renamed, so that a failed
 * run never leaves a partial image. */
#ifndef IVR_IMAGE_H
#define IVR_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "error.h"

/* rgb = C + (1 - A) * bg, clamped to [0, 1], rounded to nearest. */
void image_to_rgb8(const float *rgba, size_t pixels, const double bg[3], uint8_t *rgb);

/* Writes a width x height RGB8 image (rows top first) to path atomically. */
int image_write_png(const char *path, const uint8_t *rgb, int width, int height, ivr_err *err);

/* Reads an 8-bit RGB or RGBA PNG into a new RGB8 buffer (tests and tools). */
int image_read_png(const char *path, uint8_t **rgb, int *width, int *height, ivr_err *err);

/* Checks that path's folder exists and is writable, before any work. */
int image_check_writable(const char *path, ivr_err *err);

#endif
