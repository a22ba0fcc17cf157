/* PNG files written through libpng to a temporary name and renamed, so that
 * a failed run never leaves a partial image (RGBA float becomes RGB8 in the
 * gather stage, gather_convert). */
#ifndef IVR_IMAGE_H
#define IVR_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "base/error.h"

/* Writes a width x height RGB8 image (rows top first) to path atomically. */
int image_write_png(const char *path, const uint8_t *rgb, int width, int height, ivr_err *err);

/* Reads an 8-bit RGB or RGBA PNG into a new RGB8 buffer (tests and tools). */
int image_read_png(const char *path, uint8_t **rgb, int *width, int *height, ivr_err *err);

/* Checks that path's folder exists and is writable, before any work. */
int image_check_writable(const char *path, ivr_err *err);

/* Checks an output before any work: writable, and none of the n inputs
 * (NULL entries skipped), by name or by being the same file. */
int image_check_output(const char *output, const char *const *inputs, int n, ivr_err *err);

/* The image of frame `frame` of `frames`: output itself for one frame,
 * NAME_0007.png for frame 7 of an orbit (NAME: output less its extension;
 * .png when it has none). */
void image_frame_path(const char *output, int frame, int frames, char *path, size_t size);

#endif
