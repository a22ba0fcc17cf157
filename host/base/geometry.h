/* The shapes the stages hand each other (docs/design.md: Pixel
 * interleaving, Compositing): one rectangle of compact pixels, one pixel
 * lattice, one continuous screen box, and the integer divisions that place
 * lattice points. Layout, render, composite, gather and serve speak only
 * these, so the driver never translates between vocabularies. Pure. */
#ifndef IVR_GEOMETRY_H
#define IVR_GEOMETRY_H

/* A half-open rectangle [x0, x1) x [y0, y1) of a compact image; empty when
 * x0 >= x1 or y0 >= y1 (the functions below return an empty one as all
 * zero). */
typedef struct {
    int x0, y0, x1, y1;
} ivr_rect;

/* A member's pixel lattice: compact pixel (u, v) is screen pixel
 * (stride[0] * u + offset[0], stride[1] * v + offset[1]), 0 <= offset <
 * stride; the compact image is compact[0] x compact[1] pixels, ceil((W -
 * offset) / stride) of a W-pixel axis. */
typedef struct {
    int stride[2], offset[2];
    int compact[2];
} ivr_pixel_lattice;

/* A continuous rectangle of the screen in pixel units (x right, y down). */
typedef struct {
    double x0, y0, x1, y1;
} ivr_screen_box;

static inline int ivr_rect_empty(ivr_rect r) {
    return r.x0 >= r.x1 || r.y0 >= r.y1;
}

static inline long long ivr_rect_area(ivr_rect r) {
    return ivr_rect_empty(r) ? 0 : (long long)(r.x1 - r.x0) * (r.y1 - r.y0);
}

static inline int ivr_int_min(int a, int b) {
    return a < b ? a : b;
}

static inline int ivr_int_max(int a, int b) {
    return a > b ? a : b;
}

static inline ivr_rect ivr_rect_intersect(ivr_rect a, ivr_rect b) {
    ivr_rect r = {ivr_int_max(a.x0, b.x0), ivr_int_max(a.y0, b.y0), ivr_int_min(a.x1, b.x1),
                  ivr_int_min(a.y1, b.y1)};
    return ivr_rect_empty(r) ? (ivr_rect){0, 0, 0, 0} : r;
}

/* The bounding rectangle of both; an empty operand adds nothing. */
static inline ivr_rect ivr_rect_union(ivr_rect a, ivr_rect b) {
    if (ivr_rect_empty(a))
        return ivr_rect_empty(b) ? (ivr_rect){0, 0, 0, 0} : b;
    if (ivr_rect_empty(b))
        return a;
    return (ivr_rect){ivr_int_min(a.x0, b.x0), ivr_int_min(a.y0, b.y0), ivr_int_max(a.x1, b.x1),
                      ivr_int_max(a.y1, b.y1)};
}

static inline int ivr_rect_inside(ivr_rect inner, ivr_rect outer) {
    return inner.x0 >= outer.x0 && inner.y0 >= outer.y0 && inner.x1 <= outer.x1 &&
           inner.y1 <= outer.y1;
}

/* Division rounding toward minus infinity; b > 0. Lattice indices of points
 * left of a lattice's offset are negative, where C's division would round
 * the wrong way. */
static inline int ivr_floor_div(int a, int b) {
    return a >= 0 ? a / b : -((-a + b - 1) / b);
}

static inline int ivr_ceil_div(int a, int b) { /* b > 0 */
    return -ivr_floor_div(-a, b);
}

/* The compact size of a lattice on a width x height screen. */
static inline void ivr_lattice_fit(ivr_pixel_lattice *lat, int width, int height) {
    lat->compact[0] = ivr_ceil_div(width - lat->offset[0], lat->stride[0]);
    lat->compact[1] = ivr_ceil_div(height - lat->offset[1], lat->stride[1]);
}

#endif
