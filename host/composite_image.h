/* The image layer of compositing, shared by the schedules in composite.c:
 * rectangles, span messages (the format composite.h documents) and blending.
 * Internal to the compositing stage; pure, no MPI. */
#ifndef IVR_COMPOSITE_IMAGE_H
#define IVR_COMPOSITE_IMAGE_H

#include <stddef.h>
#include <stdint.h>

#include "composite.h"

/* What a received message holds: its rectangle, the spans of its rows (NULL:
 * every row whole) and its pixels. */
struct composite_block {
    ivr_rect rect;
    const int32_t *spans;
    const float *pixels;
};
typedef struct composite_block composite_block;

/* A message of r's pixels whole (use_bbox = 0) into buf; returns its bytes. */
size_t composite_pack_block(unsigned char *buf, const float *image, int width, ivr_rect r);

/* A span message (use_bbox = 1) of the non-empty pixels of r into buf;
 * spans: scratch of one int32 pair per row of r. Returns its bytes. */
size_t composite_pack_spans(int32_t *spans, int width, unsigned char *buf, const float *image,
                            ivr_rect r);

/* Reads a received message of `bytes` bytes; fails unless it describes
 * pixels inside keep and exactly as many bytes as arrived. */
int composite_unpack(const unsigned char *buf, int bytes, int with_spans, ivr_rect keep,
                     composite_block *in, ivr_err *err);

/* Blends block `in` into image (width pixels a row), span by span: in over
 * image when incoming_front, image over in otherwise. */
void composite_blend(float *image, int width, const composite_block *in, int incoming_front);

/* Copies the pixels of r (packed rows) to dst and clears them in image. */
void composite_take(float *image, int width, ivr_rect r, float *dst);

#endif
