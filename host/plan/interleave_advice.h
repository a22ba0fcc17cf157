/* When pixel interleaving pays (docs/running.md: When interleaving pays): at i >= 1
 * a member's lattice coarser than the pixels it feeds shows the pixel
 * pattern; rank 0 warns before rendering. Pure. */
#ifndef IVR_INTERLEAVE_ADVICE_H
#define IVR_INTERLEAVE_ADVICE_H

#include <stddef.h>

#include "plan/layout.h"

/* Above this many of a member's pixels across per lattice point across,
 * pixel interleaving shows its pattern (docs/running.md: When interleaving pays). */
#define ADVICE_PIXELS_PER_POINT 2.0

/* Member pixels across the image per lattice point across the volume at
 * i >= 1 with member lattices (0 otherwise): the larger side of a member's
 * compact image over the largest lattice extent. */
double advice_pixels_per_point(const ivr_layout *lay);

/* When that exceeds ADVICE_PIXELS_PER_POINT, the warning ivr prints before
 * rendering (the expectation and what to do) into out, and 1; else 0. */
int advice_interleave(const ivr_layout *lay, char *out, size_t len);

#endif
