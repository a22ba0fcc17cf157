/* Pre-integrated classification (Engel, Kraus and Ertl 2001; docs/design.md:
 * Pre-integrated classification): a table of the emission-absorption
 * integral over one ray segment, indexed by the scalar at its front and
 * back ends, built from the render table (host/input/tf.h), which already
 * holds the opacity of one step. Pure. */
#ifndef IVR_PREINTEGRATE_H
#define IVR_PREINTEGRATE_H

#include <stddef.h>

#include "base/error.h"
#include "input/tf.h"

/* Nodes per side: the render table's own entries up to this many (8-bit
 * data: 256, one per value), else this many over the same span. */
#define PREINT_MAX_SIDE 512

/* side x side nodes over the render table's [lo, hi]; node (i, j) is the
 * segment from value lo + i*(hi-lo)/(side-1) (front) to the same of j
 * (back). rgba[4*(i*side + j) + c]: colour (not premultiplied, as the
 * render table's) and opacity of the whole segment. */
typedef struct {
    int side;
    float lo, hi;
    float *rgba; /* side*side*4 floats, owned */
} preint_table;

int preint_side(int entries);

/* Builds the table of `side` nodes from the render table (its opacity for
 * one step, the segment's length): the extinction sigma = -ln(1 - a) of
 * the entries, linear between them, integrated in closed form; the
 * segment's opacity is 1 - exp(-mean sigma), its colour the
 * sigma-weighted mean colour (exact for a constant function), node (i, i)
 * the render table's own value there. */
int preint_build(const tf_table *table, int side, preint_table *out, ivr_err *err);
void preint_free(preint_table *t);

/* Entries of render table a block's values may reach through the table's
 * interpolation (render_classify's margin): one node spacing and one entry
 * for rounding. */
int preint_margin(int entries, int side);

size_t preint_bytes(int side);

#endif
