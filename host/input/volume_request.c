/* The command line's request over the volume's header (volume.h:
 * volume_request): --volume K picks one volume of a 4-D HDF5 dataset, and
 * --spacing and --origin give a volume whose file has no geometry (an HDF5
 * dataset without attributes, a NRRD without space directions), or a wrong
 * one, the user's (docs/formats.md: HDF5). */
#include "input/hdf5.h"
#include "input/volume.h"

#include <stdio.h>
#include <string.h>

static void volume_apply_geometry(ivr_volume_info *info, const volume_request *req) {
    if (!req->has_spacing && !req->has_origin)
        return;
    for (int a = 0; a < 3; a++) {
        if (req->has_spacing)
            info->spacing[a] = req->spacing[a];
        if (req->has_origin)
            info->origin[a] = req->origin[a];
    }
    const char *what = req->has_spacing && req->has_origin ? "spacing and origin"
                       : req->has_spacing                  ? "spacing"
                                                           : "origin";
    size_t used = strlen(info->source_note);
    snprintf(info->source_note + used, sizeof info->source_note - used,
             "; %s from the command line", what);
}

int volume_read_header_as(const char *path, const volume_request *req, ivr_volume_info *info,
                          ivr_err *err) {
    static const volume_request none = {0};
    req = req ? req : &none;
    int hdf5 = hdf5_is_name(path);
    if (req->has_volume && !hdf5)
        return ivr_fail(err,
                        "--volume %d: %s is NRRD, one volume; --volume picks one volume of a 4-D "
                        "HDF5 dataset: drop it",
                        req->volume, path);
    int rc = hdf5 ? hdf5_read_header(path, req->has_volume ? req->volume : -1, info, err)
                  : volume_read_header(path, info, err);
    if (rc == 0) {
        volume_apply_geometry(info, req);
        info->read_mode = (ivr_read_mode)req->read_mode;
    }
    return rc;
}
