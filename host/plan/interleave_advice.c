/* When interleaving pays (interleave_advice.h): a member's pixels against
 * its lattice points, read from the layout alone. */
#include "plan/interleave_advice.h"

#include <stdio.h>

/* A member's compact image: the i bits alternate between the screen axes,
 * the longer side first (docs/design.md: Pixel interleaving). */
static void advice_compact(const ivr_layout *lay, int compact[2]) {
    int long_bits = (lay->interleave + 1) / 2, short_bits = lay->interleave / 2;
    int wide = lay->width >= lay->height;
    int sx = 1 << (wide ? long_bits : short_bits), sy = 1 << (wide ? short_bits : long_bits);
    compact[0] = (lay->width + sx - 1) / sx;
    compact[1] = (lay->height + sy - 1) / sy;
}

static int advice_lattice_across(const ivr_layout *lay, int points[3]) {
    int most = 1;
    for (int a = 0; a < 3; a++) {
        points[a] = (lay->dims[a] + lay->lattice_stride[a] - 1) / lay->lattice_stride[a];
        most = points[a] > most ? points[a] : most;
    }
    return most;
}

double advice_pixels_per_point(const ivr_layout *lay) {
    if (lay->interleave < 1 || !lay->volume_interleave)
        return 0;
    int compact[2], points[3];
    advice_compact(lay, compact);
    int across = compact[0] > compact[1] ? compact[0] : compact[1];
    return (double)across / advice_lattice_across(lay, points);
}

int advice_interleave(const ivr_layout *lay, char *out, size_t len) {
    double ratio = advice_pixels_per_point(lay);
    if (!(ratio > ADVICE_PIXELS_PER_POINT))
        return 0;
    int compact[2], points[3];
    advice_compact(lay, compact);
    advice_lattice_across(lay, points);
    double scale = ADVICE_PIXELS_PER_POINT / ratio;
    int w = (int)(lay->width * scale), h = (int)(lay->height * scale);
    snprintf(
        out, len,
        "-i %d on this %dx%dx%d volume at %dx%d: each member renders %dx%d pixels from a "
        "lattice of %dx%dx%d points, %.1f pixels across per lattice point, so neighbouring "
        "pixels come from different lattices and the pixel pattern may show (measured on "
        "MRI data at -i 1 against -i 0: PSNR 24.6 dB at 12 pixels a point, 31.7 dB at 3, "
        "36.5 dB at 2); use -i 0, or an image of at most %dx%d at -i %d (docs/running.md: When "
        "interleaving pays)",
        lay->interleave, lay->dims[0], lay->dims[1], lay->dims[2], lay->width, lay->height,
        compact[0], compact[1], points[0], points[1], points[2], ratio, w > 1 ? w : 1,
        h > 1 ? h : 1, lay->interleave);
    return 1;
}
