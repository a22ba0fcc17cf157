/* The conversion commands ivr prints for a volume it cannot read, made so
 * that they run as printed (docs/formats.md): the options the input
 * needs, read from its header, and an output name that is not taken. */
#ifndef IVR_ADVICE_H
#define IVR_ADVICE_H

#include <stddef.h>

/* The ivr-convert options a NIfTI file (.nii, .nii.gz, .hdr) needs, each
 * with a leading space: " --volume 0" for a 4-D image, " --oblique
 * resample" when an index axis runs more than ivr-convert's 1e-4 rad off
 * its world axis. Empty when the header cannot be read (ivr-convert then
 * says why). */
void advice_nifti_options(const char *path, char *out, size_t len);

/* STEM.nrrd, or the first of STEM-1.nrrd, STEM-2.nrrd, ... that does not
 * exist, so that the printed command overwrites nothing. */
void advice_free_output(const char *stem, char *out, size_t len);

/* The folder of a file, as dcm2niix takes it: "." for a bare name. */
void advice_folder_of(const char *path, char *out, size_t len);

#endif
