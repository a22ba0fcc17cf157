/* Picks the reader: headerless raw when the caller gave its parameters,
 * otherwise the file's first bytes (NRRD and VTK magic, NIfTI magic, a
 * MetaImage key), then its name. */
#include "cv_read.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>

static int read_ends_with(const char *s, const char *suffix) {
    size_t ls = strlen(s), lx = strlen(suffix);
    return ls >= lx && strcasecmp(s + ls - lx, suffix) == 0;
}

static cv_format read_format_from_bytes(const unsigned char *b, size_t n) {
    if (n >= 4 && memcmp(b, "NRRD", 4) == 0)
        return CV_FORMAT_NRRD;
    if (n >= 14 && memcmp(b, "# vtk DataFile", 14) == 0)
        return CV_FORMAT_VTK;
    if (n >= 8 && (memcmp(b + 4, "n+2\0", 4) == 0 || memcmp(b + 4, "ni2\0", 4) == 0))
        return CV_FORMAT_NIFTI; /* NIfTI-2 magic follows sizeof_hdr */
    if (n >= 348 && (memcmp(b + 344, "n+1\0", 4) == 0 || memcmp(b + 344, "ni1\0", 4) == 0))
        return CV_FORMAT_NIFTI;
    static const char *meta_keys[] = {"ObjectType", "NDims", "Comment"};
    for (size_t i = 0; i < 3; i++)
        if (n >= strlen(meta_keys[i]) && memcmp(b, meta_keys[i], strlen(meta_keys[i])) == 0)
            return CV_FORMAT_META;
    return CV_FORMAT_UNKNOWN;
}

static cv_format read_format_from_name(const char *path) {
    static const struct {
        const char *suffix;
        cv_format format;
    } map[] = {
        {".nii", CV_FORMAT_NIFTI}, {".nii.gz", CV_FORMAT_NIFTI}, {".hdr", CV_FORMAT_NIFTI},
        {".img", CV_FORMAT_NIFTI}, {".img.gz", CV_FORMAT_NIFTI}, {".nrrd", CV_FORMAT_NRRD},
        {".nhdr", CV_FORMAT_NRRD}, {".mha", CV_FORMAT_META},     {".mhd", CV_FORMAT_META},
        {".vtk", CV_FORMAT_VTK},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++)
        if (read_ends_with(path, map[i].suffix))
            return map[i].format;
    return CV_FORMAT_UNKNOWN;
}

int cv_detect_format(const char *path, cv_format *format, ivr_err *err) {
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    unsigned char head[352];
    size_t n = fread(head, 1, sizeof head, f);
    fclose(f);
    *format = read_format_from_bytes(head, n);
    if (*format == CV_FORMAT_UNKNOWN)
        *format = read_format_from_name(path);
    if (*format == CV_FORMAT_UNKNOWN)
        return ivr_fail(err, "unknown format (expected .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd "
                             "or .vtk; raw data needs --dims and --type)");
    return 0;
}

int cv_read(const char *path, const cv_raw_params *raw, cv_volume *vol, ivr_err *err) {
    cv_volume_init(vol);
    cv_format format = CV_FORMAT_RAW;
    int rc = raw ? 0 : cv_detect_format(path, &format, err);
    if (rc == 0) {
        switch (format) {
        case CV_FORMAT_NIFTI:
            rc = cv_read_nifti(path, vol, err);
            break;
        case CV_FORMAT_NRRD:
            rc = cv_read_nrrd(path, vol, err);
            break;
        case CV_FORMAT_META:
            rc = cv_read_meta(path, vol, err);
            break;
        case CV_FORMAT_VTK:
            rc = cv_read_vtk(path, vol, err);
            break;
        default:
            rc = cv_read_raw(path, raw, vol, err);
            break;
        }
    }
    if (rc != 0) {
        cv_volume_free(vol);
        return ivr_fail_prefix(err, "%s", path);
    }
    return 0;
}
