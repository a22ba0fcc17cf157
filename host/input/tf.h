/* Transfer functions: control points from a text file (docs/design.md: Transfer functions), a named
 * preset, or a ParaView colour-map JSON; sampled into the table the kernels
 * read, with opacity corrected for the sampling step. Pure. */
#ifndef IVR_TF_H
#define IVR_TF_H

#include <stddef.h>

#include "base/error.h"
#include "input/volume.h"

#define TF_MAX_POINTS 4096

typedef struct {
    double value;   /* data value */
    double rgba[4]; /* colour and opacity at the opacity unit distance, in [0,1] */
} tf_point;

typedef struct {
    int count;
    tf_point points[TF_MAX_POINTS]; /* ascending value */
} tf_function;

/* The table uploaded to the device: `entries` RGBA entries covering data
 * values [lo, hi] uniformly (entry e at lo + e*(hi-lo)/(entries-1)); the
 * kernel interpolates linearly between entries and clamps outside. Alpha is
 * already corrected for the step; colour is not premultiplied. */
typedef struct {
    int entries;
    float lo, hi;
    float *rgba; /* entries*4 floats, owned */
} tf_table;

/* The "auto" preset (docs/design.md: Transfer functions): grey to white
 * and a rising opacity placed at values of the data's foreground (range.h:
 * range_marks), so that median foreground is mid-bright whatever the
 * values. */
#define TF_AUTO_MARKS 5
typedef struct {
    double at[TF_AUTO_MARKS]; /* ascending values: the foreground's 5, 25, 50, 75, 95 % */
    int falling;    /* the background lies at the top: brightness and opacity rise downwards */
    double opacity; /* the median's opacity at the opacity unit distance, in (0, 1) */
} tf_auto_spec;

/* The auto preset's points from spec. */
int tf_auto(const tf_auto_spec *spec, tf_function *tf, ivr_err *err);

/* The opacity at the median that makes a ray crossing an eighth of a
 * volume `depth` opacity units across through median foreground half
 * opaque (the rest of the ramp follows), so the look does not depend on the
 * resolution: 1 - 0.5^(8 / depth), at most TF_AUTO_OPACITY_MAX. */
#define TF_AUTO_OPACITY_MAX 0.5
double tf_auto_opacity(double depth);

/* Loads `spec`: a preset name (see tf_preset_names), a text file (values in
 * data units), or a ParaView JSON preset (by .json extension or a leading
 * '[' / '{'). Presets and JSON presets are stretched over the data range
 * [lo, hi], as ParaView does when it applies a preset; text files are not. */
int tf_load(const char *spec, double lo, double hi, tf_function *tf, ivr_err *err);
/* tf_load and tf_preset with the auto preset's spec: "auto" is built from
 * it; without one (NULL, as in tf_load and tf_preset) its marks divide
 * lo..hi evenly, with the opacity 0.1. */
int tf_load_with(const char *spec, double lo, double hi, const tf_auto_spec *autos, tf_function *tf,
                 ivr_err *err);
int tf_preset_with(const char *name, double lo, double hi, const tf_auto_spec *autos,
                   tf_function *tf, ivr_err *err);
int tf_parse_text(const char *text, const char *name, tf_function *tf, ivr_err *err);
int tf_parse_paraview_json(const char *text, const char *name, double lo, double hi,
                           tf_function *tf, ivr_err *err);
/* Preset scaled to a data range: presets are defined on [0,1] and stretched
 * over [lo, hi] (the type's range for integers, the data range for floats). */
int tf_preset(const char *name, double lo, double hi, tf_function *tf, ivr_err *err);
const char *const *tf_preset_names(void); /* NULL-terminated */
/* The preset names as "grey, ct-bone, ..." in buf (cut short if it is too
 * small); returns buf. For help texts and messages. */
const char *tf_preset_list(char *buf, size_t size);

/* Piecewise linear, constant outside the control points. */
void tf_evaluate(const tf_function *tf, double value, double rgba[4]);

/* alpha' = 1 - (1 - a)^(step/unit). */
double tf_correct_opacity(double alpha, double step, double unit);

/* The span and size of tf's render table: the control points' span (the
 * lookup is constant outside it) in 4096 entries, or all of 0..255 in 256
 * entries for 8-bit data, one per value. */
void tf_table_span(const tf_function *tf, int eight_bit, double *lo, double *hi, int *entries);

/* Samples tf over [lo, hi] into `entries` entries with opacity corrected for
 * step/unit. */
int tf_table_build(const tf_function *tf, double lo, double hi, int entries, double step,
                   double unit, tf_table *table, ivr_err *err);
void tf_table_free(tf_table *table);

/* The table's entries for voxels of memory type `type`: one per value of
 * 8-bit data, 4096 otherwise. */
int tf_table_entries(ivr_voxel_type type);

/* The host bytes of building a table of `entries` (memory model,
 * host/run/memory.h): the table (16 bytes an entry) and the parsed function it
 * is sampled from. */
size_t tf_table_bytes(int entries);

#endif
