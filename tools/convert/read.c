/* Picks the reader: headerless raw when the caller gave its parameters,
 * otherwise the file's first bytes (NRRD and VTK magic, NIfTI magic, a
 * MetaImage key, MRC's "MAP ", a VTK XML root, an OpenDX grid, TIFF's byte
 * order mark), then its name. A folder, pattern or glob of TIFFs is a TIFF
 * stack. DICOM is refused with the dcm2niix command that converts it. */
#include "cv_read.h"

#include <errno.h>
#include <stdio.h>
#include <string.h>
#include <strings.h>
#include <sys/stat.h>

/* The DICOM magic follows a 128-byte preamble. */
#define READ_DICOM_MAGIC_AT 128
/* MRC2014 word 53 holds "MAP " (byte 208); the header is 1024 bytes. */
#define READ_MRC_MAGIC_AT 208

static int read_ends_with(const char *s, const char *suffix) {
    size_t ls = strlen(s), lx = strlen(suffix);
    return ls >= lx && strcasecmp(s + ls - lx, suffix) == 0;
}

/* Whether needle occurs in the n bytes at b. */
static int read_contains(const unsigned char *b, size_t n, const char *needle) {
    size_t len = strlen(needle);
    for (size_t i = 0; i + len <= n; i++)
        if (memcmp(b + i, needle, len) == 0)
            return 1;
    return 0;
}

static cv_format read_format_from_bytes(const unsigned char *b, size_t n) {
    if (n >= 4 && memcmp(b, "NRRD", 4) == 0)
        return CV_FORMAT_NRRD;
    if (n >= 4 && (memcmp(b, "II*\0", 4) == 0 || memcmp(b, "MM\0*", 4) == 0 ||
                   memcmp(b, "II+\0", 4) == 0 || memcmp(b, "MM\0+", 4) == 0))
        return CV_FORMAT_TIFF; /* classic TIFF and BigTIFF, either byte order */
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
    /* Magic away from the start or anywhere in the first bytes: checked
     * after the formats that begin with theirs. */
    if (n >= READ_DICOM_MAGIC_AT + 4 && memcmp(b + READ_DICOM_MAGIC_AT, "DICM", 4) == 0)
        return CV_FORMAT_DICOM;
    if (n >= READ_MRC_MAGIC_AT + 4 && memcmp(b + READ_MRC_MAGIC_AT, "MAP ", 4) == 0)
        return CV_FORMAT_MRC;
    if (read_contains(b, n, "<VTKFile"))
        return CV_FORMAT_VTI;
    if (read_contains(b, n, "class gridpositions"))
        return CV_FORMAT_DX;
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
        {".vtk", CV_FORMAT_VTK},   {".vti", CV_FORMAT_VTI},      {".mrc", CV_FORMAT_MRC},
        {".map", CV_FORMAT_MRC},   {".ccp4", CV_FORMAT_MRC},     {".dx", CV_FORMAT_DX},
        {".cube", CV_FORMAT_CUBE}, {".cub", CV_FORMAT_CUBE},     {".tif", CV_FORMAT_TIFF},
        {".tiff", CV_FORMAT_TIFF}, {".dcm", CV_FORMAT_DICOM},
    };
    for (size_t i = 0; i < sizeof map / sizeof map[0]; i++)
        if (read_ends_with(path, map[i].suffix))
            return map[i].format;
    return CV_FORMAT_UNKNOWN;
}

/* DICOM is left to dcm2niix (a series is many files, with a geometry of its
 * own); the message gives both commands to run. */
static int read_refuse_dicom(const char *path, int is_folder, ivr_err *err) {
    char folder[512], word[600];
    const char *slash = strrchr(path, '/');
    if (is_folder)
        snprintf(folder, sizeof folder, "%s", path);
    else if (!slash)
        snprintf(folder, sizeof folder, ".");
    else
        snprintf(folder, sizeof folder, "%.*s", slash == path ? 1 : (int)(slash - path), path);
    ivr_shell_word(folder, word, sizeof word);
    return ivr_fail(err,
                    "%s: ivr-convert does not read DICOM; convert the series to NIfTI with "
                    "\"dcm2niix -z y -f volume -o . %s\" (Debian package dcm2niix), then run "
                    "\"ivr-convert volume.nii.gz OUTPUT.nrrd\" (several series give several "
                    "volume*.nii.gz files)",
                    is_folder ? "is a folder (a DICOM series?)" : "is a DICOM file", word);
}

int cv_detect_format(const char *path, cv_format *format, ivr_err *err) {
    if (cv_is_hdf5(path)) { /* before the file is opened: FILE:/DATASET is no file */
        *format = CV_FORMAT_HDF5;
        return 0;
    }
    if (cv_tiff_is_stack(path)) {
        *format = CV_FORMAT_TIFF;
        return 0;
    }
    struct stat st;
    if (stat(path, &st) == 0 && S_ISDIR(st.st_mode))
        return read_refuse_dicom(path, 1, err);
    FILE *f = fopen(path, "rb");
    if (!f)
        return ivr_fail(err, "cannot open: %s", strerror(errno));
    unsigned char head[352];
    size_t n = fread(head, 1, sizeof head, f);
    fclose(f);
    *format = read_format_from_bytes(head, n);
    if (*format == CV_FORMAT_UNKNOWN)
        *format = read_format_from_name(path);
    if (*format == CV_FORMAT_DICOM)
        return read_refuse_dicom(path, 0, err);
    if (*format == CV_FORMAT_UNKNOWN)
        return ivr_fail(err, "unknown format (expected .nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd, "
                             ".vtk, .vti, .mrc, .map, .ccp4, .dx, .cube or .tif; raw data needs "
                             "--dims and --type)");
    return 0;
}

/* --volume and --array mean something for one format each. */
static int read_check_choice(cv_format format, const cv_read_choice *choice, ivr_err *err) {
    if (choice->volume >= 0 && format != CV_FORMAT_NIFTI && format != CV_FORMAT_HDF5)
        return ivr_fail(err, "--volume picks a volume of a 4-D NIfTI file or HDF5 dataset; this "
                             "input is neither");
    if (choice->array && format != CV_FORMAT_VTI)
        return ivr_fail(err, "--array picks a point-data array of a .vti file; this input is "
                             "not one");
    return 0;
}

int cv_read(const char *path, const cv_raw_params *raw, cv_volume *vol, ivr_err *err) {
    return cv_read_chosen(path, raw, &CV_READ_CHOICE_NONE, vol, err);
}

int cv_read_chosen(const char *path, const cv_raw_params *raw, const cv_read_choice *choice,
                   cv_volume *vol, ivr_err *err) {
    cv_volume_init(vol);
    cv_format format = CV_FORMAT_RAW;
    int rc = raw ? 0 : cv_detect_format(path, &format, err);
    if (rc == 0)
        rc = read_check_choice(format, choice, err);
    if (rc == 0) {
        switch (format) {
        case CV_FORMAT_NIFTI:
            rc = cv_read_nifti(path, choice->volume, vol, err);
            break;
        case CV_FORMAT_NRRD:
            rc = cv_read_nrrd(path, vol, err);
            break;
        case CV_FORMAT_HDF5:
            rc = cv_read_hdf5(path, choice->volume, vol, err);
            break;
        case CV_FORMAT_META:
            rc = cv_read_meta(path, vol, err);
            break;
        case CV_FORMAT_VTK:
            rc = cv_read_vtk(path, vol, err);
            break;
        case CV_FORMAT_MRC:
            rc = cv_read_mrc(path, vol, err);
            break;
        case CV_FORMAT_DX:
            rc = cv_read_dx(path, vol, err);
            break;
        case CV_FORMAT_VTI:
            rc = cv_read_vti(path, choice->array, vol, err);
            break;
        case CV_FORMAT_CUBE:
            rc = cv_read_cube(path, vol, err);
            break;
        case CV_FORMAT_TIFF:
            rc = cv_read_tiff(path, vol, err);
            break;
        default:
            rc = cv_read_raw(path, raw, vol, err);
            break;
        }
    }
    if (rc != 0) {
        cv_volume_free(vol);
        /* ivr's HDF5 messages name the file and the dataset already */
        return format == CV_FORMAT_HDF5 ? -1 : ivr_fail_prefix(err, "%s", path);
    }
    return 0;
}
