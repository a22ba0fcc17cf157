#include "cv_options.h"

#include "cv_generate.h"
#include "input/step_path.h"

#include <errno.h>
#include <limits.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>

void cv_options_usage(FILE *out) {
    fprintf(out,
            "usage: ivr-convert INPUT OUTPUT.nrrd [options]\n"
            "       ivr-convert --generate NAME:SIZE OUTPUT.nrrd [options]\n"
            "       ivr-convert INPUT --info [options]\n"
            "\n"
            "Converts a volume to the raw-encoded NRRD that ivr reads (attached header,\n"
            "diagonal positive space directions, space origin, the input's world space).\n"
            "\n"
            "Inputs (recognised by content, then by name):\n"
            "  NIfTI-1/NIfTI-2 .nii .nii.gz .hdr/.img  the sform when sform_code > 0, else\n"
            "      the qform (with qfac); RAS world. Neither: pixdim spacing, origin 0\n"
            "  NRRD .nrrd .nhdr in any encoding (raw, gzip, bzip2, ascii, hex, detached);\n"
            "      space directions and space origin in the header's space (LAS becomes\n"
            "      RAS and 3D-left-handed right-handed by negating x or z), or spacings\n"
            "      (negative ones flip) and axis mins\n"
            "  MetaImage .mha .mhd (raw, CompressedData = True, or ASCII); ElementSpacing,\n"
            "      TransformMatrix (row k: index axis k) and Offset; LPS world (ITK)\n"
            "  VTK legacy .vtk STRUCTURED_POINTS (BINARY or ASCII, one scalar)\n"
            "  VTK XML image data .vti (ascii, binary, appended raw or base64, zlib or not;\n"
            "      identity Direction only): the active point scalars, else the first\n"
            "      one-component point array, or --array NAME\n"
            "  MRC/CCP4 .mrc .map .ccp4 (modes 0 int8, 1 int16, 2 float, 6 uint16, 12\n"
            "      float16; either byte order): axes put in x,y,z order from MAPC/MAPR/MAPS,\n"
            "      spacing cell/M, origin ORIGIN (else NXSTART.. x spacing); a skewed cell\n"
            "      (angles other than 90) is a sheared grid, resampled (see Orientation)\n"
            "  OpenDX .dx (APBS grids: gridpositions, origin, axis-aligned delta, ASCII\n"
            "      values)\n"
            "  Gaussian cube .cube .cub: origin and axis vectors (Bohr, or Angstrom for\n"
            "      negative counts, kept in the file's unit), atoms skipped, one value per\n"
            "      point, written as float; memory 8 bytes a voxel, not streamed\n"
            "  TIFF stacks .tif .tiff: one multi-page TIFF, a folder of 2-D TIFFs, a\n"
            "      pattern 'z_%%04d.tif' or a glob 'z_*.tif' (natural order); 8/16/32-bit\n"
            "      integers or float, one sample per pixel, any compression libtiff\n"
            "      decodes; spacing from OME-XML PhysicalSize, ImageJ or the resolution\n"
            "      tags (micrometres), else 1 (a note says which); memory 4 bytes a\n"
            "      voxel, not streamed\n"
            "  4-D NIfTI (fMRI): --volume K reads volume K (0-based); without it a 4-D\n"
            "      file is refused with its volume count\n"
            "  HDF5 FILE.h5:/DATASET (or FILE.h5 holding one 3-D dataset), as ivr reads\n"
            "      it: C order, geometry from VTKHDF or the spacing/origin attributes,\n"
            "      --volume K of a 4-D dataset; memory 4 bytes a voxel, not streamed\n"
            "  DICOM (a folder, .dcm): not read; convert with dcm2niix (Debian package):\n"
            "      dcm2niix -z y -f volume -o . DICOMDIR, then ivr-convert volume.nii.gz ...\n"
            "  raw: --dims X,Y,Z --type T [--endian little|big] [--skip BYTES]\n"
            "      [--spacing SX,SY,SZ] [--origin OX,OY,OZ]; T is any of int8 uint8 int16\n"
            "      uint16 int32 uint32 int64 uint64 float double\n"
            "\n"
            "Orientation: the input's index-to-world mapping is applied first. Flipped\n"
            "and permuted axes are reordered exactly: every voxel keeps its world\n"
            "position, the output's axes run along +x, +y, +z of the world, and the\n"
            "origin is the world position of the new voxel (0,0,0). The NRRD records the\n"
            "world: space right-anterior-superior (NIfTI, RAS NRRD), left-posterior-\n"
            "superior (MetaImage, LPS NRRD), else 3D-right-handed. An axis more than\n"
            "1e-4 rad off every world axis is oblique. A grid whose axes are not\n"
            "perpendicular (sheared: a skewed MRC/CCP4 cell, a cube file's axes, a\n"
            "sheared affine) is resampled as by --oblique resample, with a note; any\n"
            "other oblique grid (rotated) is refused unless:\n"
            "  --oblique resample  trilinear resampling onto an axis-aligned grid over the\n"
            "                world bounding box of the voxel centres, spacing = the\n"
            "                smallest input spacing on every axis, origin = the box's\n"
            "                lowest corner; points outside the input get its minimum value\n"
            "  --oblique nearest   snap each axis to its nearest world axis (flips and\n"
            "                permutations still applied), keeping the volume's centre and\n"
            "                voxels: the rotation is lost\n"
            "  --oblique refuse    refuse sheared grids too\n"
            "  Axes within 1e-4 rad are snapped the same way without asking.\n"
            "\n"
            "Generators (no INPUT): --generate NAME:SIZE, SIZE = N or NXxNYxNZ, on the\n"
            "  world box [-1,1]^3, values 0..1 scaled to 0..255 (uint8) by default:\n"
            "  marschner-lobb  Marschner-Lobb signal (fM = 6, alpha = 0.25)\n"
            "  hipip           molecular electron density (Fe4S4 cluster, backbone)\n"
            "  shockwave       thin bright spherical shock front with a decaying wake\n"
            "  skull           CT-like head phantom: air 0, soft tissue: 0.3, bone 1.0\n"
            "  shock-series    a time series: --generate shock-series:SIZE:STEPS\n"
            "                  OUTPUT_%%04d.nrrd writes STEPS volumes, OUTPUT a pattern\n"
            "                  (one %%d) numbered from 0, of a shock front expanding\n"
            "                  from radius 0.2 to 0.85 while its peak falls from 1 to\n"
            "                  0.5; render with ivr 'OUTPUT_%%04d.nrrd' --steps 0:STEPS-1\n"
            "\n"
            "Output:\n"
            "  --type uint8|uint16|float  output type (for raw input, --type is the file's\n"
            "                type and --out-type the output's). Default: the input's type\n"
            "                (uint8, uint16, int16 kept; int8 becomes int16; others float)\n"
            "  --out-type T  output type, whatever the input\n"
            "  --window LO,HI  map LO..HI linearly onto 0..max of the integer output type,\n"
            "                clamped and rounded (float output: onto 0..1); implies uint8\n"
            "                when no type is given. Default for an integer output from a\n"
            "                wider or float input: the %.1f %% and %.1f %% percentiles of the\n"
            "                values. --window auto forces that percentile window.\n"
            "  --fill VALUE  voxels equal to VALUE are missing, as NaN always is: left out\n"
            "                of the window and --info, written as NaN in float output\n"
            "                (ivr shows them transparent), as 0 in integer output\n"
            "  --detached    write the voxels to OUTPUT-stem.raw beside the header (also\n"
            "                implied by an OUTPUT ending in .nhdr). A raw dump whose voxels\n"
            "                stay as they are (type kept, no window, --fill or operation)\n"
            "                is not copied: the header names it in place (data file\n"
            "                relative to the header, byte skip, endian). A dump longer than\n"
            "                --skip + the voxels is read as that block, with a note\n"
            "\n"
            "Operations, applied after the orientation, in this order:\n"
            "  --spacing SX,SY,SZ / --origin OX,OY,OZ  override the reoriented geometry\n"
            "  --crop X0,Y0,Z0,X1,Y1,Z1  keep the half-open voxel box (indices of the\n"
            "                reoriented volume); the origin moves to the first kept voxel\n"
            "  --permute A,B,C  new axis i is old axis A/B/C (e.g. 2,0,1: new x = old z);\n"
            "                spacing and origin follow their axes\n"
            "  --flip x|y|z  mirror the voxels along an axis (repeatable); the box stays\n"
            "  --resample NX,NY,NZ  trilinear, voxel-centre aligned: first and last voxel\n"
            "                centres stay put, spacing becomes s*(n-1)/(N-1)\n"
            "\n"
            "  --info        print dims, type, spacing, origin, min/max/mean and a 10-bin\n"
            "                histogram of the result; writes nothing (OUTPUT optional)\n"
            "  --help        this text\n"
            "\n"
            "Memory: raw, NRRD (raw encoding), MetaImage (raw), NIfTI (uncompressed, no\n"
            "scl_slope), VTK legacy BINARY, MRC (x,y,z order, not float16) and HDF5 whose\n"
            "axes need no reordering convert slab by slab (about 32 MiB of float voxels at\n"
            "a time, under 100 MiB in all; HDF5 about 70 MiB more, the library's own\n"
            "chunk reads), --type, --window and --fill included. Anything\n"
            "else is read whole: compressed or ASCII data, .vti, OpenDX, reoriented\n"
            "inputs, --oblique, --crop, --permute, --flip, --resample, --info and the\n"
            "generators hold about 5-6x the volume for uint8 input (4 bytes a voxel as\n"
            "float, the file's bytes and the output's; +4 bytes a voxel for --window\n"
            "auto). No output is written over an input file.\n"
            "\n"
            "Nothing is left behind on failure: files are written under a temporary name\n"
            "in the output's folder and renamed at the end.\n",
            CV_AUTO_PERCENT_LO, CV_AUTO_PERCENT_HI);
}

/* n comma-separated numbers, nothing else. */
static int opt_doubles(const char *flag, const char *s, int n, double *out, ivr_err *err) {
    const char *p = s;
    for (int i = 0; i < n; i++) {
        char *end;
        out[i] = strtod(p, &end);
        if (end == p || !isfinite(out[i]) || (i + 1 < n ? *end != ',' : *end != '\0'))
            return ivr_fail(err, "%s needs %d comma-separated numbers, got \"%s\"", flag, n, s);
        p = end + 1;
    }
    return 0;
}

static int opt_ints(const char *flag, const char *s, int n, int *out, ivr_err *err) {
    double v[6];
    if (opt_doubles(flag, s, n, v, err) != 0)
        return -1;
    for (int i = 0; i < n; i++) {
        if (v[i] != floor(v[i]) || v[i] < INT_MIN || v[i] > INT_MAX)
            return ivr_fail(err, "%s needs %d comma-separated integers, got \"%s\"", flag, n, s);
        out[i] = (int)v[i];
    }
    return 0;
}

/* SIZE: N (cubic) or NXxNYxNZ. */
static int opt_size(const char *s, int dims[3], ivr_err *err) {
    char *end;
    long v[3];
    const char *p = s;
    int n = 0;
    while (n < 3) {
        v[n++] = strtol(p, &end, 10);
        if (end == p)
            break;
        if (*end != 'x')
            break;
        p = end + 1;
    }
    if (end == p || *end != '\0' || (n != 1 && n != 3))
        return ivr_fail(err, "generator size must be N or NXxNYxNZ, got \"%s\"", s);
    for (int a = 0; a < 3; a++) {
        dims[a] = (int)(n == 1 ? v[0] : v[a]);
        if ((n == 1 ? v[0] : v[a]) < 1 || (n == 1 ? v[0] : v[a]) > 65536)
            return ivr_fail(err, "generator size \"%s\" must be 1..65536 per axis", s);
    }
    return 0;
}

/* NAME:SIZE, or NAME:SIZE:STEPS for a time series. */
static int opt_generate(const char *s, cv_options *opt, ivr_err *err) {
    const char *colon = strchr(s, ':');
    if (!colon || colon == s || (size_t)(colon - s) >= sizeof opt->generator)
        return ivr_fail(err, "--generate needs NAME:SIZE, e.g. skull:128, got \"%s\"", s);
    snprintf(opt->generator, sizeof opt->generator, "%.*s", (int)(colon - s), s);
    opt->generate = 1;
    const char *steps = strchr(colon + 1, ':');
    char size[64];
    snprintf(size, sizeof size, "%.*s", steps ? (int)(steps - colon - 1) : 63, colon + 1);
    if (opt_size(size, opt->gen_dims, err) != 0)
        return -1;
    if (!steps)
        return 0;
    char *end;
    long n = strtol(steps + 1, &end, 10);
    if (end == steps + 1 || *end || n < 1 || n > 100000)
        return ivr_fail(err, "--generate %s: STEPS must be 1..100000, got \"%s\"", s, steps + 1);
    opt->gen_steps = (int)n;
    return 0;
}

static int opt_type(const char *flag, const char *s, cv_type *type, ivr_err *err) {
    if (cv_type_parse(s, type) != 0)
        return ivr_fail(err, "%s: unknown type \"%s\"", flag, s);
    return 0;
}

static int opt_window(const char *s, cv_window *w, ivr_err *err) {
    if (strcmp(s, "auto") == 0) {
        w->mode = CV_WINDOW_AUTO;
        return 0;
    }
    double v[2] = {0, 0};
    if (opt_doubles("--window", s, 2, v, err) != 0)
        return -1;
    if (!(v[0] < v[1]))
        return ivr_fail(err, "--window %s: LO must be below HI", s);
    *w = (cv_window){CV_WINDOW_VALUES, v[0], v[1]};
    return 0;
}

static int opt_flip(const char *s, int flip[3], ivr_err *err) {
    if (strlen(s) != 1 || !strchr("xyz", s[0]))
        return ivr_fail(err, "--flip needs x, y or z, got \"%s\"", s);
    flip[s[0] - 'x'] ^= 1;
    return 0;
}

static int opt_oblique(const char *s, cv_oblique *mode, ivr_err *err) {
    if (strcmp(s, "refuse") == 0)
        *mode = CV_OBLIQUE_REFUSE;
    else if (strcmp(s, "nearest") == 0)
        *mode = CV_OBLIQUE_NEAREST;
    else if (strcmp(s, "resample") == 0)
        *mode = CV_OBLIQUE_RESAMPLE;
    else
        return ivr_fail(err, "--oblique needs refuse, nearest or resample, got \"%s\"", s);
    return 0;
}

static int opt_endian(const char *s, int *big, ivr_err *err) {
    if (strcmp(s, "little") != 0 && strcmp(s, "big") != 0)
        return ivr_fail(err, "--endian needs little or big, got \"%s\"", s);
    *big = strcmp(s, "big") == 0;
    return 0;
}

static int opt_volume(const char *s, long long *volume, ivr_err *err) {
    char *end;
    errno = 0;
    *volume = strtoll(s, &end, 10);
    if (end == s || *end || *volume < 0 || errno == ERANGE)
        return ivr_fail(err, "--volume needs a volume number 0, 1, ..., got \"%s\"", s);
    return 0;
}

static int opt_array(const char *s, const char **array, ivr_err *err) {
    if (!*s)
        return ivr_fail(err, "--array needs the name of a point-data array");
    *array = s;
    return 0;
}

static int opt_skip(const char *s, long long *skip, ivr_err *err) {
    char *end;
    *skip = strtoll(s, &end, 10);
    if (end == s || *end || *skip < 0)
        return ivr_fail(err, "--skip needs a byte count, got \"%s\"", s);
    return 0;
}

/* Options with a value; returns 1 when `name` is not one of them. */
static int opt_valued(const char *name, const char *v, cv_options *o, int *endian_set,
                      ivr_err *err) {
    if (strcmp(name, "--generate") == 0)
        return opt_generate(v, o, err);
    if (strcmp(name, "--dims") == 0)
        return (o->raw = 1, opt_ints(name, v, 3, o->raw_params.dims, err));
    if (strcmp(name, "--type") == 0)
        return (o->has_type = 1, opt_type(name, v, &o->raw_params.type, err));
    if (strcmp(name, "--out-type") == 0)
        return (o->has_out_type = 1, opt_type(name, v, &o->out_type, err));
    if (strcmp(name, "--endian") == 0)
        return (*endian_set = 1, opt_endian(v, &o->raw_params.big_endian, err));
    if (strcmp(name, "--skip") == 0)
        return (*endian_set = 1, opt_skip(v, &o->raw_params.skip, err));
    if (strcmp(name, "--spacing") == 0)
        return (o->has_spacing = 1, opt_doubles(name, v, 3, o->spacing, err));
    if (strcmp(name, "--origin") == 0)
        return (o->has_origin = 1, opt_doubles(name, v, 3, o->origin, err));
    if (strcmp(name, "--window") == 0)
        return opt_window(v, &o->window, err);
    if (strcmp(name, "--fill") == 0)
        return (o->has_fill = 1, opt_doubles(name, v, 1, &o->fill, err));
    if (strcmp(name, "--crop") == 0)
        return (o->has_crop = 1, opt_ints(name, v, 6, o->crop, err));
    if (strcmp(name, "--resample") == 0)
        return (o->has_resample = 1, opt_ints(name, v, 3, o->resample, err));
    if (strcmp(name, "--permute") == 0)
        return (o->has_permute = 1, opt_ints(name, v, 3, o->permute, err));
    if (strcmp(name, "--flip") == 0)
        return opt_flip(v, o->flip, err);
    if (strcmp(name, "--oblique") == 0)
        return opt_oblique(v, &o->oblique, err);
    if (strcmp(name, "--volume") == 0)
        return opt_volume(v, &o->choice.volume, err);
    if (strcmp(name, "--array") == 0)
        return opt_array(v, &o->choice.array, err);
    return 1;
}

static int opt_flag(const char *name, cv_options *o) {
    if (strcmp(name, "--help") == 0 || strcmp(name, "-h") == 0)
        return (o->help = 1, 0);
    if (strcmp(name, "--info") == 0)
        return (o->info = 1, 0);
    if (strcmp(name, "--detached") == 0)
        return (o->detached = 1, 0);
    return 1;
}

/* --generate NAME:SIZE:STEPS writes STEPS files named by the OUTPUT pattern. */
static int opt_resolve_series(const cv_options *o, ivr_err *err) {
    if (!cv_generator_varies(o->generator))
        return ivr_fail(err,
                        "--generate %s: only shock-series varies from step to step; drop "
                        ":STEPS for a single volume",
                        o->generator);
    if (o->info || !o->output)
        return ivr_fail(err,
                        "--generate %s with STEPS writes a series: give an OUTPUT pattern "
                        "such as run_%%04d.nrrd instead of --info",
                        o->generator);
    if (step_pattern_check(o->output, err) != 0)
        return ivr_fail_prefix(err, "--generate %s:...:%d", o->generator, o->gen_steps);
    return 0;
}

/* What the flags mean together: --type's role, positional arguments. */
static int opt_resolve(cv_options *o, const char *pos[], int npos, int raw_only, ivr_err *err) {
    if (o->raw && !o->has_type)
        return ivr_fail(err, "raw input (--dims) needs --type");
    if (raw_only && !o->raw)
        return ivr_fail(err, "--endian and --skip are for raw input: add --dims and --type");
    if (o->has_type && !o->raw) {
        cv_type t = o->raw_params.type;
        if (t != CV_UINT8 && t != CV_UINT16 && t != CV_FLOAT)
            return ivr_fail(err, "--type %s: the output type is uint8, uint16 or float",
                            cv_type_name(t));
        if (!o->has_out_type)
            o->out_type = t;
        o->has_out_type = 1;
    }
    if (o->has_out_type && o->out_type != CV_UINT8 && o->out_type != CV_UINT16 &&
        o->out_type != CV_FLOAT && o->out_type != CV_INT16)
        return ivr_fail(err, "output type %s: use uint8, uint16 or float",
                        cv_type_name(o->out_type));
    if (o->generate && o->raw)
        return ivr_fail(err, "--generate and --dims exclude each other");
    if ((o->generate || o->raw) && (o->choice.volume >= 0 || o->choice.array))
        return ivr_fail(err, "--volume and --array pick part of an input file; not for %s",
                        o->generate ? "--generate" : "raw input");
    int want = o->generate ? 0 : 1;
    if (npos > want + 1)
        return ivr_fail(err, "too many arguments (\"%s\"); see --help", pos[want + 1]);
    if (npos < want)
        return ivr_fail(err, "missing INPUT (or --generate NAME:SIZE); see --help");
    o->input = want ? pos[0] : NULL;
    o->output = npos > want ? pos[want] : NULL;
    if (!o->output && !o->info)
        return ivr_fail(err, "missing OUTPUT.nrrd (or --info); see --help");
    return o->gen_steps ? opt_resolve_series(o, err) : 0;
}

int cv_options_parse(int argc, char **argv, cv_options *opt, ivr_err *err) {
    memset(opt, 0, sizeof *opt);
    opt->choice = CV_READ_CHOICE_NONE;
    const char *pos[3];
    int npos = 0, raw_only = 0;
    for (int i = 1; i < argc; i++) {
        const char *arg = argv[i];
        if (strncmp(arg, "--", 2) != 0 && strcmp(arg, "-h") != 0) {
            if (npos == 3)
                return ivr_fail(err, "too many arguments (\"%s\"); see --help", arg);
            pos[npos++] = arg;
            continue;
        }
        if (opt_flag(arg, opt) == 0)
            continue;
        char name[64];
        const char *eq = strchr(arg, '='), *value;
        if (eq && (size_t)(eq - arg) < sizeof name) {
            snprintf(name, sizeof name, "%.*s", (int)(eq - arg), arg);
            value = eq + 1;
        } else {
            snprintf(name, sizeof name, "%s", arg);
            value = i + 1 < argc ? argv[i + 1] : NULL;
        }
        int rc = opt_valued(name, value ? value : "", opt, &raw_only, err);
        if (rc == 1)
            return ivr_fail(err, "unknown option %s; see --help", name);
        if (!value)
            return ivr_fail(err, "%s needs a value; see --help", name);
        if (rc != 0)
            return -1;
        if (!eq)
            i++;
    }
    if (opt->help)
        return 0;
    return opt_resolve(opt, pos, npos, raw_only, err);
}
