/* --spacing and --origin over the header's geometry (volume.h): a volume
 * whose file has no geometry (an HDF5 dataset without attributes, a NRRD
 * without space directions) or a wrong one gets the user's
 * (docs/formats.md: HDF5, Geometry). */
#include "input/volume.h"

#include <stdio.h>
#include <string.h>

void volume_apply_geometry(ivr_volume_info *info, const volume_geometry *g) {
    if (!g->has_spacing && !g->has_origin)
        return;
    for (int a = 0; a < 3; a++) {
        if (g->has_spacing)
            info->spacing[a] = g->spacing[a];
        if (g->has_origin)
            info->origin[a] = g->origin[a];
    }
    const char *what = g->has_spacing && g->has_origin ? "spacing and origin"
                       : g->has_spacing                ? "spacing"
                                                       : "origin";
    size_t used = strlen(info->source_note);
    snprintf(info->source_note + used, sizeof info->source_note - used,
             "; %s from the command line", what);
}
