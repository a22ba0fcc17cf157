/* MPI check of the load stage (host/load/load.c). Run with mpirun -np 1, 2, 4 or
 * 8 and a scratch folder: load_check DIR [quick]. Rank 0 writes small
 * volumes of odd sizes (an attached uint8, a big-endian uint16, a
 * little-endian int16, a detached big-endian float with a byte skip, and an
 * anisotropic uint8 whose bricks are long and thin); every rank reads the
 * whole volume with the serial reader and, for every interleaving factor,
 * volume interleaving on and off, the filters tent and none with a default
 * and a one-plane slab bound and the opacity filter (filter.h, over a
 * transfer function that rises, peaks and falls) with the one-plane bound,
 * loads its member and checks:
 *   - the held bytes equal a serial reference computed here from the whole
 *     volume, per point, in the filter order load.h documents, bit for bit
 *     (memcmp, every type);
 *   - with the group exchange (groups of more than one member, volume
 *     interleaving on), the held bytes also equal those of the per-member
 *     path (load_member_own) bit for bit;
 *   - voxels held = member->held_voxels; bytes read: the own source box once
 *     per member, or with the exchange the group's read box (the union of
 *     its members' boxes) once per group plus at most 2 reach rows per
 *     member boundary, each member exactly the band of rows the layout
 *     gives it, on every plane;
 *   - peak bytes <= held bytes + one slab bound (with the exchange: a raw
 *     plane and the held planes it finishes, plus the per-plane work space
 *     of every member lattice), a filtering load never takes the whole
 *     source box as one slab, and a one-plane bound streams one plane per
 *     collective read;
 *   - with i = 0 or volume interleaving off the held voxels are the raw
 *     voxels of the brick plus its ghost layer, read by the serial reader;
 * then that a missing file fails on every rank naming the file, that a
 * truncated file fails exactly the ranks that read past its end (with the
 * exchange: every rank of a group one of whose members does, those naming
 * the truncation), and that an impossible allocation fails every rank, all
 * without hanging. "quick" (the AddressSanitizer run) checks the uint8 and
 * float volumes at every i with the three filters but only the one-plane slab
 * bound and volume interleaving on, then the failures. Calls
 * load_before_mpi_init() as the driver does (Open MPI 4.1.4's OMPIO loses
 * bytes otherwise, see load.h).
 * The reference shares with ivr the opacity filter's choice and extinction
 * (filter_choose, filter_sigma): tests/unit/test_filter.c holds both to
 * exact values (the extinction of the table's values, the kept and the
 * rescued choices), so this test checks the streamed passes around them. The
 * lsq taps' closed form, here and in plan/filter.c, is checked against the
 * Gram matrix's inverse computed numerically (check_lsq_formula).
 * Prints one line per check; exits non-zero if any failed. */
#include "mpi_check.h"
#include "plan/layout.h"
#include "load/load.h"
#include "input/tf.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define BYTE_SKIP 123

static const int SIZES[3] = {37, 29, 23};      /* the four typed volumes */
static const int ANISO_SIZES[3] = {71, 7, 11}; /* long thin bricks */

static int quick;
static const char *dir;

static void die(const char *what) {
    fprintf(stderr, "rank %d: %s\n", rank_world, what);
    MPI_Abort(MPI_COMM_WORLD, 2);
}

static size_t voxel_count(const int dims[3]) {
    return (size_t)dims[0] * (size_t)dims[1] * (size_t)dims[2];
}

/* ---- the files (rank 0) ---- */

static void put_bytes(unsigned char *p, uint32_t v, int size, int big) {
    for (int b = 0; b < size; b++) {
        p[big ? size - 1 - b : b] = (unsigned char)(v >> (8 * b));
    }
}

/* Random raw voxels of type `type` in the given byte order. */
static unsigned char *make_raw(ivr_voxel_type type, int big, uint64_t seed, const int dims[3],
                               size_t *bytes) {
    size_t n = voxel_count(dims), size = voxel_type_size(type);
    unsigned char *raw = malloc(n * size);
    if (!raw) {
        die("out of memory");
    }
    for (size_t i = 0; i < n; i++) {
        uint64_t r = rng_next(&seed);
        uint32_t v = (uint32_t)r;
        if (type == IVR_F32) {
            float f = (float)((int)(r % 2000001) - 1000000) / 997.0f;
            memcpy(&v, &f, sizeof v);
        }
        put_bytes(raw + i * size, v, (int)size, big);
    }
    *bytes = n * size;
    return raw;
}

static void join(char *out, const char *name) {
    if (snprintf(out, IVR_PATH_LEN, "%s/%s", dir, name) >= IVR_PATH_LEN) {
        die("path too long");
    }
}

static void write_file(const char *name, const void *a, size_t na, const void *b, size_t nb) {
    char path[IVR_PATH_LEN];
    join(path, name);
    FILE *f = fopen(path, "wb");
    if (!f || fwrite(a, 1, na, f) != na || (nb && fwrite(b, 1, nb, f) != nb) || fclose(f)) {
        die("cannot write a test file");
    }
}

static void write_volumes(void) {
    static const struct {
        const char *name, *fields;
        ivr_voxel_type type;
        int big;
        const int *dims;
    } att[] = {{"u8.nrrd", "type: uint8\n", IVR_U8, 0, SIZES},
               {"be16.nrrd", "type: uint16\nendian: big\n", IVR_U16, 1, SIZES},
               {"i16.nrrd", "type: int16\nendian: little\n", IVR_I16, 0, SIZES},
               {"aniso.nrrd", "type: uint8\n", IVR_U8, 0, ANISO_SIZES}};
    char head[512];
    size_t bytes;
    for (int v = 0; v < 4; v++) {
        const int *d = att[v].dims;
        unsigned char *raw = make_raw(att[v].type, att[v].big, 100 + (uint64_t)v, d, &bytes);
        int n = snprintf(head, sizeof head,
                         "NRRD0004\n%sdimension: 3\nsizes: %d %d %d\nencoding: raw\n\n",
                         att[v].fields, d[0], d[1], d[2]);
        write_file(att[v].name, head, (size_t)n, raw, bytes);
        if (v == 0) { /* a truncated copy of the uint8 data, headerless */
            write_file("trunc.raw", raw, bytes / 2, NULL, 0);
        }
        free(raw);
    }
    unsigned char *raw = make_raw(IVR_F32, 1, 200, SIZES, &bytes);
    unsigned char skip[BYTE_SKIP];
    memset(skip, 0xA5, sizeof skip);
    int n = snprintf(head, sizeof head,
                     "NRRD0004\ntype: float\nendian: big\ndimension: 3\nsizes: %d %d %d\n"
                     "encoding: raw\nbyte skip: %d\ndata file: f32.raw\n",
                     SIZES[0], SIZES[1], SIZES[2], BYTE_SKIP);
    write_file("f32.nhdr", head, (size_t)n, NULL, 0);
    write_file("f32.raw", skip, sizeof skip, raw, bytes);
    free(raw);
}

/* ---- the serial reference ---- */

typedef struct {
    const char *name;
    ivr_volume_info info;
    float *whole; /* every voxel as float, x fastest */
} test_volume;

static float voxel_as_float(ivr_voxel_type mtype, const void *data, size_t i) {
    const unsigned char *p = data;
    if (mtype == IVR_U8) {
        return p[i];
    }
    if (mtype == IVR_U16) {
        uint16_t u;
        memcpy(&u, p + 2 * i, sizeof u);
        return u;
    }
    float f;
    memcpy(&f, p + 4 * i, sizeof f);
    return f;
}

static void open_volume(test_volume *vol, const char *name) {
    char path[IVR_PATH_LEN];
    ivr_err err;
    join(path, name);
    vol->name = name;
    if (volume_read_header(path, &vol->info, &err) != 0) {
        die(err.msg);
    }
    const int *d = vol->info.dims;
    ivr_box3i all = {{0, 0, 0}, {d[0], d[1], d[2]}};
    size_t n = box_voxels(&all);
    ivr_voxel_type mtype = voxel_memory_type(vol->info.type);
    void *mem = malloc(n * voxel_type_size(mtype));
    vol->whole = malloc(n * sizeof *vol->whole);
    if (!mem || !vol->whole || volume_read_box(&vol->info, &all, mem, &err) != 0) {
        die(mem && vol->whole ? err.msg : "out of memory");
    }
    for (size_t i = 0; i < n; i++) {
        vol->whole[i] = voxel_as_float(mtype, mem, i);
    }
    free(mem);
}

static float whole_at(const test_volume *vol, int x, int y, int z) {
    const int *d = vol->info.dims;
    return vol->whole[((size_t)z * d[1] + y) * d[0] + x];
}

/* The taps of lattice position p along an axis of n voxels with stride s. */
/* How far a lattice point's taps reach along an axis of stride s: not at
 * all (wide 0: no filter), the tent's s - 1 (1), lsq's 2 s - 1 (2). */
static int reach_of(int wide, int s) {
    return s == 1 || wide == 0 ? 0 : wide == 1 ? s - 1 : 2 * s - 1;
}

/* The weight at distance d of the tent (s - d, d < s) or, with lsq and
 * s > 1, of lsq's kernel (load.c, filter.h): c0 tent(d) + c1 tent(d - s)
 * for d < 2 s, c0 and c1 the inverse Gram matrix's taps normalised to sum
 * 1; 0 beyond. */
static float lsq_weight(int s, int d);
static float lsq_weight_exact(int s, int d);

static float kernel_weight(int lsq, int s, int d) {
    if (!lsq || s == 1) {
        return d < s ? (float)(s - d) : 0.0f;
    }
    return d > 2 * s - 1 ? 0.0f : lsq_weight(s, d);
}

/* lsq's weight, remembered per stride (the test's strides are small). */
static float lsq_weight(int s, int d) {
    enum { MAX_S = 64 };
    static float table[MAX_S + 1][2 * MAX_S];
    static int made[MAX_S + 1];
    if (s > MAX_S) {
        die("stride too large for the test's lsq table");
    }
    if (made[s]) {
        return table[s][d];
    }
    made[s] = 1;
    for (int e = 0; e < 2 * s; e++) {
        table[s][e] = lsq_weight_exact(s, e);
    }
    return table[s][d];
}

static float lsq_weight_exact(int s, int d) {
    double g0 = 0, g1 = 0;
    for (int k = -(s - 1); k <= s - 1; k++) {
        g0 += (1.0 - abs(k) / (double)s) * (1.0 - abs(k) / (double)s);
    }
    for (int k = 1; k < s; k++) {
        g1 += (1.0 - k / (double)s) * (k / (double)s);
    }
    double r = (-g0 + sqrt(g0 * g0 - 4 * g1 * g1)) / (2 * g1);
    double c0 = 1 / (1 + 2 * r), c1 = r / (1 + 2 * r);
    double t0 = s - d > 0 ? s - d : 0, t1 = s - abs(d - s) > 0 ? s - abs(d - s) : 0;
    return (float)(c0 * t0 + c1 * t1);
}

/* lsq_weight_exact above and filter_lsq_weights (plan/filter.c) share one
 * closed form, so both are checked here by a second route: the Gram matrix of the stride-s tents on
 * a line of voxels, summed voxel by voxel, solved for the middle lattice
 * point's column of its inverse (Thomas algorithm); the three middle taps of
 * that column, normalised to sum 1, are c1, c0, c1. */
static void check_lsq_formula(int s) {
    enum { L = 41, MID = L / 2 };
    double diag[L], off[L], x[L], c[L];
    int voxels = (L - 1) * s + 1;
    for (int i = 0; i < L; i++) {
        diag[i] = off[i] = 0;
        for (int v = 0; v < voxels; v++) {
            double a = fmax(0.0, 1.0 - fabs(v - (double)i * s) / s);
            double b = fmax(0.0, 1.0 - fabs(v - (double)(i + 1) * s) / s);
            diag[i] += a * a;
            off[i] += a * b;
        }
        x[i] = i == MID;
    }
    for (int i = 1; i < L; i++) { /* forward sweep, then back substitution */
        double w = off[i - 1] / (i == 1 ? diag[0] : c[i - 1]);
        c[i] = diag[i] - w * off[i - 1];
        x[i] -= w * x[i - 1];
    }
    c[0] = diag[0];
    x[L - 1] /= c[L - 1];
    for (int i = L - 2; i >= 0; i--)
        x[i] = (x[i] - off[i] * x[i + 1]) / c[i];
    double sum = x[MID - 1] + x[MID] + x[MID + 1];
    double c0 = x[MID] / sum, c1 = x[MID + 1] / sum;
    float w[2 * 64];
    filter_lsq_weights(s, w);
    check(fabs(lsq_weight_exact(s, 0) - s * c0) < 1e-5 &&
              fabs(lsq_weight_exact(s, s) - s * c1) < 1e-5 && fabs(w[0] - s * c0) < 1e-5 &&
              fabs(w[s] - s * c1) < 1e-5,
          "lsq taps at stride %d: the closed form (the test's and filter.c's) equals the Gram "
          "matrix's inverse (c0 %.6f, c1 "
          "%.6f)",
          s, c0, c1);
}

/* The taps of lattice position p along an axis of n voxels with stride s
 * (the tent's, or lsq's twice as far) and their weight sum. */
static void taps(int p, int s, int n, int lsq, int *lo, int *hi, float *wsum) {
    int r = reach_of(lsq ? 2 : 1, s);
    *lo = p - r < 0 ? 0 : p - r;
    *hi = p + r > n - 1 ? n - 1 : p + r;
    *wsum = 0.0f;
    for (int q = *lo; q <= *hi; q++) {
        *wsum += kernel_weight(lsq, s, abs(q - p));
    }
}

/* The tent (1) or no filter (0) as the load takes it. */
static const filter_spec *plain_filter(int tent) {
    static filter_spec specs[2];
    filter_plain(tent ? FILTER_TENT : FILTER_NONE, &specs[tent ? 1 : 0]);
    return &specs[tent ? 1 : 0];
}

/* The opacity filter for member m over a transfer function that rises,
 * peaks and falls over the volume's values (so that windows straddling the
 * peak have far-off candidates); the caller frees it. */
static void opacity_filter(const test_volume *vol, const ivr_member *m, filter_spec *f) {
    const int *d = vol->info.dims;
    size_t n = (size_t)d[0] * d[1] * d[2];
    float lo = vol->whole[0], hi = vol->whole[0];
    for (size_t i = 1; i < n; i++) {
        lo = vol->whole[i] < lo ? vol->whole[i] : lo;
        hi = vol->whole[i] > hi ? vol->whole[i] : hi;
    }
    ivr_voxel_type mtype = voxel_memory_type(vol->info.type);
    if (mtype == IVR_U8) {
        lo = 0, hi = 255;
    }
    tf_function tf = {4,
                      {{lo, {0, 0, 0, 0}},
                       {lo + 0.4 * (hi - lo), {1, 1, 1, 0.05}},
                       {lo + 0.6 * (hi - lo), {1, 0, 0, 0.9}},
                       {hi, {0, 0, 1, 0.2}}}};
    ivr_err err;
    if (filter_opacity_build(&tf, lo, hi, mtype == IVR_U8 ? 256 : 4096, m->step_scale, mtype, f,
                             &err) != 0) {
        die(err.msg);
    }
}

/* Tent value at voxel p of data (x fastest over the volume's dims): x,
 * then y, then z, products as separate statements, taps ascending, each
 * pass divided by its weight sum. */
static float sum_point(const test_volume *vol, const float *data, const int p[3], const int s[3],
                       int lsq) {
    int lo[3], hi[3];
    float ws[3];
    for (int a = 0; a < 3; a++) {
        taps(p[a], s[a], vol->info.dims[a], lsq, &lo[a], &hi[a], &ws[a]);
    }
    float zacc = 0.0f;
    for (int z = lo[2]; z <= hi[2]; z++) {
        float yacc = 0.0f;
        for (int y = lo[1]; y <= hi[1]; y++) {
            float xacc = 0.0f;
            for (int x = lo[0]; x <= hi[0]; x++) {
                const int *d = vol->info.dims;
                float v = data[((size_t)z * d[1] + y) * d[0] + x];
                float prod = kernel_weight(lsq, s[0], abs(x - p[0])) * v;
                xacc += prod;
            }
            float prod = kernel_weight(lsq, s[1], abs(y - p[1])) * (xacc / ws[0]);
            yacc += prod;
        }
        float prod = kernel_weight(lsq, s[2], abs(z - p[2])) * (yacc / ws[1]);
        zacc += prod;
    }
    return zacc / ws[2];
}

/* The reference value stored in the memory type at dst. */
static void store_reference(ivr_voxel_type mtype, float v, unsigned char *dst) {
    if (mtype == IVR_U8) {
        *dst = (uint8_t)fminf(fmaxf(roundf(v), 0.0f), 255.0f);
    } else if (mtype == IVR_U16) {
        uint16_t u = (uint16_t)fminf(fmaxf(roundf(v), 0.0f), 65535.0f);
        memcpy(dst, &u, sizeof u);
    } else {
        memcpy(dst, &v, sizeof v);
    }
}

/* The opacity filter at voxel p: the tent of the extinction (sigma, per
 * voxel), the window's extremes, the voxel itself, chosen by filter.h. */
/* The extremes of the voxels in the tent's footprint around p. */
static void window_extremes(const test_volume *vol, const int p[3], const int s[3], float *vmin,
                            float *vmax) {
    int lo[3], hi[3];
    float ws;
    for (int a = 0; a < 3; a++) {
        taps(p[a], s[a], vol->info.dims[a], 0, &lo[a], &hi[a], &ws);
    }
    *vmin = INFINITY, *vmax = -INFINITY;
    for (int z = lo[2]; z <= hi[2]; z++)
        for (int y = lo[1]; y <= hi[1]; y++)
            for (int x = lo[0]; x <= hi[0]; x++) {
                float v = whole_at(vol, x, y, z);
                *vmin = v < *vmin ? v : *vmin;
                *vmax = v > *vmax ? v : *vmax;
            }
}

/* lsq at p: the fit clamped to the window's extremes. */
static float lsq_point(const test_volume *vol, const int p[3], const int s[3]) {
    float vmin, vmax, v = sum_point(vol, vol->whole, p, s, 1);
    window_extremes(vol, p, s, &vmin, &vmax);
    return v < vmin ? vmin : v > vmax ? vmax : v;
}

/* The opacity filter at p: lsq's value unless its transmittance is off,
 * chosen by filter.h from the tent of the extinction (sigma, per voxel) and
 * the window's extremes. */
static float opacity_point(const test_volume *vol, const float *sigma, const filter_spec *f,
                           const int p[3], const int s[3]) {
    float vmin, vmax;
    window_extremes(vol, p, s, &vmin, &vmax);
    return filter_choose(f, sum_point(vol, sigma, p, s, 0), vmin, vmax, lsq_point(vol, p, s));
}

/* Every voxel's extinction under f. */
static float *sigma_volume(const test_volume *vol, const filter_spec *f) {
    const int *d = vol->info.dims;
    size_t n = (size_t)d[0] * d[1] * d[2];
    float *sigma = malloc(n * sizeof *sigma);
    if (!sigma) {
        die("out of memory");
    }
    for (size_t i = 0; i < n; i++) {
        sigma[i] = filter_sigma(f, vol->whole[i]);
    }
    return sigma;
}

/* The member's held points, computed serially, as the loader stores them. */
static unsigned char *make_reference(const test_volume *vol, const ivr_member *m,
                                     const filter_spec *f) {
    int tent = f->kind == FILTER_TENT, lsq = f->kind == FILTER_LSQ;
    float *sigma = f->kind == FILTER_OPACITY ? sigma_volume(vol, f) : NULL;
    ivr_voxel_type mtype = voxel_memory_type(vol->info.type);
    size_t size = voxel_type_size(mtype);
    unsigned char *ref = malloc(m->held_voxels * size), *dst = ref;
    if (!ref) {
        die("out of memory");
    }
    int j[3], p[3];
    for (j[2] = 0; j[2] < m->held_dims[2]; j[2]++)
        for (j[1] = 0; j[1] < m->held_dims[1]; j[1]++)
            for (j[0] = 0; j[0] < m->held_dims[0]; j[0]++, dst += size) {
                for (int a = 0; a < 3; a++) {
                    p[a] = m->first_voxel[a] + m->stride[a] * j[a];
                }
                int strided = m->stride[0] > 1 || m->stride[1] > 1 || m->stride[2] > 1;
                float v = sigma && strided ? opacity_point(vol, sigma, f, p, m->stride)
                          : lsq && strided ? lsq_point(vol, p, m->stride)
                          : tent           ? sum_point(vol, vol->whole, p, m->stride, 0)
                                           : whole_at(vol, p[0], p[1], p[2]);
                store_reference(mtype, v, dst);
            }
    free(sigma);
    return ref;
}

/* Held points whose bytes differ from the reference (bit for bit). */
static size_t count_mismatches(const test_volume *vol, const ivr_member *m, const void *got,
                               const filter_spec *f) {
    size_t size = voxel_type_size(voxel_memory_type(vol->info.type)), bad = 0;
    unsigned char *ref = make_reference(vol, m, f);
    for (size_t i = 0; i < m->held_voxels; i++) {
        bad += memcmp(ref + i * size, (const unsigned char *)got + i * size, size) != 0;
    }
    free(ref);
    return bad;
}

/* ---- the per-configuration checks ---- */

static int some_stride(const ivr_member *m) {
    return m->stride[0] > 1 || m->stride[1] > 1 || m->stride[2] > 1;
}

/* What a member needs: the tent footprints, or the lattice span. */

/* What a member needs: every lattice point's taps (for the tent the
 * layout's source box), or the lattice span, clamped to the volume. */
static ivr_box3i expected_source(const ivr_member *m, int wide, const int dims[3]) {
    ivr_box3i b = m->source;
    if (wide == 1 && some_stride(m)) {
        return b;
    }
    for (int a = 0; a < 3; a++) {
        int r = some_stride(m) ? reach_of(wide, m->stride[a]) : 0;
        int last = m->first_voxel[a] + m->stride[a] * (m->held_dims[a] - 1);
        b.lo[a] = m->first_voxel[a] - r > 0 ? m->first_voxel[a] - r : 0;
        b.hi[a] = (last + r < dims[a] - 1 ? last + r : dims[a] - 1) + 1;
    }
    return b;
}

/* What a group's exchange reads: the union of its members' boxes. */
static ivr_box3i group_box(const ivr_layout *lay, int group, int wide) {
    ivr_box3i u = {{0, 0, 0}, {0, 0, 0}};
    for (int l = 0; l < lay->members; l++) {
        ivr_member m;
        layout_member(lay, group, l, &m);
        ivr_box3i b = expected_source(&m, wide, lay->dims);
        for (int a = 0; a < 3; a++) {
            u.lo[a] = l == 0 || b.lo[a] < u.lo[a] ? b.lo[a] : u.lo[a];
            u.hi[a] = l == 0 || b.hi[a] > u.hi[a] ? b.hi[a] : u.hi[a];
        }
    }
    return u;
}

static size_t plane_bytes(const test_volume *vol, const ivr_box3i *b) {
    return (size_t)(b->hi[0] - b->lo[0]) * (size_t)(b->hi[1] - b->lo[1]) *
           voxel_type_size(vol->info.type);
}

/* Held bytes plus the raw slab (at least one plane) plus four float planes of
 * the source box and the per-point tap tables. */
static size_t peak_bound(const test_volume *vol, const ivr_member *m, int wide, size_t budget,
                         size_t ch) {
    ivr_box3i src = expected_source(m, wide, vol->info.dims);
    size_t sx = (size_t)(src.hi[0] - src.lo[0]), sy = (size_t)(src.hi[1] - src.lo[1]);
    size_t plane = plane_bytes(vol, &src);
    size_t held = m->held_voxels * voxel_type_size(voxel_memory_type(vol->info.type));
    size_t taps = 64 * (size_t)(m->held_dims[0] + m->held_dims[1] + m->held_dims[2]);
    return held + (budget > plane ? budget : plane) + 6 * ch * sizeof(float) * sx * sy + taps;
}

/* With the exchange: held bytes plus one round at P = 1 (a raw plane of
 * the group's box and a held plane of every member's lattice) or the
 * budget, plus the X pass of a plane on every x lattice, a Y plane, two
 * accumulator planes of every member lattice, the tap tables and the
 * group's plan. */
static size_t exchange_peak_bound(const test_volume *vol, const ivr_layout *lay, int group,
                                  const ivr_member *m, size_t budget, size_t ch, int wide) {
    ivr_box3i u = group_box(lay, group, wide > 0 ? wide : 1);
    size_t sx = (size_t)(u.hi[0] - u.lo[0]), sy = (size_t)(u.hi[1] - u.lo[1]);
    size_t msize = voxel_type_size(voxel_memory_type(vol->info.type));
    size_t held = m->held_voxels * msize, planes = 0, largest = 0, dims = 0;
    size_t members = (size_t)lay->members;
    for (int l = 0; l < lay->members; l++) {
        ivr_member o;
        layout_member(lay, group, l, &o);
        size_t n = (size_t)o.held_dims[0] * (size_t)o.held_dims[1];
        planes += n;
        largest = n > largest ? n : largest;
        dims += (size_t)(o.held_dims[0] + o.held_dims[1] + o.held_dims[2]);
    }
    size_t round = plane_bytes(vol, &u) + planes * msize * (wide == 2 ? 2 : 1);
    size_t work =
        ch * sizeof(float) * (sy * (sx + (size_t)m->stride[0]) + largest + 4 * planes) + 12 * sx;
    size_t taps = 64 * dims, plan = members * (sizeof(ivr_member) + 128);
    return held + (budget > round ? budget : round) + work + taps + plan;
}

/* With stride 1 the member is its brick and one ghost layer, clamped. */
static int matches_raw_brick(const test_volume *vol, const ivr_layout *lay, int group,
                             const ivr_member *m, const void *got) {
    ivr_brick brick;
    ivr_box3i box;
    ivr_err err;
    layout_brick(lay, group, &brick);
    for (int a = 0; a < 3; a++) {
        box.lo[a] = brick.cell_lo[a] > 0 ? brick.cell_lo[a] - 1 : 0;
        box.hi[a] = (brick.cell_hi[a] + 1 < vol->info.dims[a] - 1 ? brick.cell_hi[a] + 1
                                                                  : vol->info.dims[a] - 1) +
                    1;
        if (m->first_voxel[a] != box.lo[a] || m->held_dims[a] != box.hi[a] - box.lo[a]) {
            return 0;
        }
    }
    size_t bytes = box_voxels(&box) * voxel_type_size(voxel_memory_type(vol->info.type));
    void *raw = malloc(bytes);
    int ok =
        raw && volume_read_box(&vol->info, &box, raw, &err) == 0 && memcmp(raw, got, bytes) == 0;
    free(raw);
    return ok;
}

typedef struct {
    int interleave, vi, filter; /* filter: FILTER_NONE, _TENT or _OPACITY */
    size_t budget;
} test_config;

/* Filters read the windows around the lattice points: the tent's
 * footprints (1), lsq's twice as wide (2), or nothing around them (0). */
static int filtered(const test_config *cfg) {
    return cfg->filter == FILTER_NONE ? 0 : cfg->filter == FILTER_TENT ? 1 : 2;
}

/* Float planes of work space per plane of a filter: one per channel. */
static size_t channels(const test_config *cfg) {
    return cfg->filter == FILTER_OPACITY ? 4 : cfg->filter == FILTER_LSQ ? 3 : 1;
}

/* The read rows (absolute y, lo .. hi - 1) of member `local` with the
 * exchange: the rows from the first held row centre of the group's members
 * to the last are cut into M contiguous bands (member p: lo + p n / M ..
 * lo + (p + 1) n / M - 1); a member finishes the held rows of every member
 * lattice centred in its band, on every plane, and reads their footprints
 * (with a filter, up to its reach beyond the band on each side). 0 rows:
 * lo = hi. */
static int exchange_rows(const ivr_layout *lay, int group, int local, int wide, int *lo, int *hi) {
    long long first = INT32_MAX, last = INT32_MIN, M = lay->members;
    for (int l = 0; l < lay->members; l++) {
        ivr_member o;
        layout_member(lay, group, l, &o);
        int top = o.first_voxel[1] + o.stride[1] * (o.held_dims[1] - 1);
        first = o.first_voxel[1] < first ? o.first_voxel[1] : first;
        last = top > last ? top : last;
    }
    long long n = last + 1 - first;
    int from = (int)(first + local * n / M), to = (int)(first + (local + 1) * n / M);
    *lo = INT32_MAX;
    *hi = INT32_MIN;
    for (int l = 0; l < lay->members; l++) {
        ivr_member o;
        layout_member(lay, group, l, &o);
        int s = o.stride[1], d = lay->dims[1];
        for (int j = 0; j < o.held_dims[1]; j++) {
            int c = o.first_voxel[1] + s * j;
            if (c < from || c >= to) {
                continue;
            }
            int r = some_stride(&o) ? reach_of(wide, s) : 0;
            int a = c - r > 0 ? c - r : 0;
            int b = c + r < d - 1 ? c + r : d - 1;
            *lo = a < *lo ? a : *lo;
            *hi = b + 1 > *hi ? b + 1 : *hi;
        }
    }
    if (*lo >= *hi) {
        *lo = *hi = 0;
    }
    return *hi - *lo;
}

/* The exchange's reads: each member its band of rows of every plane of the
 * group's box, the group together the box once, up to 2 reach rows more
 * per member boundary with a filter; and the held bytes equal the
 * per-member path's. */
static int check_exchange(const test_volume *vol, const ivr_layout *lay, int group,
                          const ivr_member *m, const test_config *cfg, const filter_spec *f,
                          const load_stats *st, const void *got) {
    ivr_box3i u = group_box(lay, group, filtered(cfg));
    size_t row = (size_t)(u.hi[0] - u.lo[0]) * voxel_type_size(vol->info.type);
    size_t total = 0, mine = st->bytes_read;
    MPI_Comm gcomm;
    MPI_Comm_split(MPI_COMM_WORLD, group, m->local, &gcomm);
    MPI_Allreduce(&mine, &total, 1, MPI_UNSIGNED_LONG, MPI_SUM, gcomm);
    MPI_Comm_free(&gcomm);
    int lo, hi, rows = exchange_rows(lay, group, m->local, filtered(cfg), &lo, &hi);
    int depth = u.hi[2] - u.lo[2], planes = rows > 0 ? depth : 0;
    size_t expect = 0, box_rows = (size_t)(u.hi[1] - u.lo[1]);
    for (int l = 0; l < lay->members; l++) {
        expect += (size_t)exchange_rows(lay, group, l, filtered(cfg), &lo, &hi);
    }
    size_t slack = 2 * (size_t)reach_of(filtered(cfg), m->stride[1]) * (size_t)(lay->members - 1);
    int reads_ok = st->exchange && total == expect * row * (size_t)depth && expect >= box_rows &&
                   expect <= box_rows + slack && st->planes_read == planes &&
                   mine == (size_t)planes * (size_t)rows * row &&
                   (cfg->budget != 1 || (st->slab_planes == 1 && st->slabs == planes));
    void *own = NULL;
    load_stats ost;
    ivr_err err;
    int rc = load_member_own(MPI_COMM_WORLD, &vol->info, lay, m, f, cfg->budget, &own, &ost, &err);
    size_t bytes = m->held_voxels * voxel_type_size(voxel_memory_type(vol->info.type));
    int same = rc == 0 && got && !ost.exchange && memcmp(own, got, bytes) == 0;
    if (!reads_ok || !same) {
        fprintf(stderr,
                "rank %d: exchange %d, group read %zu (box %zu rows of %zu bytes, %d planes, "
                "expected %zu rows), own %zu, rows %d, planes %d (expected %d), slabs %d x %d "
                "planes, same as per-member path %d\n",
                rank_world, st->exchange, total, box_rows, row, depth, expect, mine, rows,
                st->planes_read, planes, st->slabs, st->slab_planes, same);
    }
    free(own);
    return reads_ok && same;
}

static void check_config(const test_volume *vol, const test_config *cfg) {
    filter_spec f;
    layout_request req = {size_world, cfg->interleave, cfg->vi, 64, 64};
    ivr_layout lay;
    ivr_member m;
    ivr_err err;
    if (layout_init(&req, &vol->info, &lay, &err) != 0) {
        die(err.msg);
    }
    int group = layout_group_of(&lay, rank_world);
    layout_member(&lay, group, layout_local_of(&lay, rank_world), &m);
    void *got = NULL;
    load_stats st;
    if (cfg->filter == FILTER_OPACITY) {
        opacity_filter(vol, &m, &f);
    } else {
        filter_plain(cfg->filter, &f);
    }
    int rc =
        load_member_slab(MPI_COMM_WORLD, &vol->info, &lay, &m, &f, cfg->budget, &got, &st, &err);
    if (rc != 0) {
        fprintf(stderr, "rank %d: %s\n", rank_world, err.msg);
    }
    int exchange = cfg->vi && lay.members > 1;
    size_t bad = rc == 0 ? count_mismatches(vol, &m, got, &f) : 1;
    ivr_box3i src = expected_source(&m, filtered(cfg), vol->info.dims);
    int one_plane = cfg->budget == 1;
    int streamed = !one_plane || (st.slab_planes == 1 && st.slabs == src.hi[2] - src.lo[2]);
    /* Filtering streams: the slab is never the whole source box. */
    int partial = !(filtered(cfg) && some_stride(&m)) || st.slab_planes < src.hi[2] - src.lo[2];
    int brick_ok = (cfg->interleave > 0 && cfg->vi) ||
                   (rc == 0 && matches_raw_brick(vol, &lay, group, &m, got));
    size_t bound = exchange ? exchange_peak_bound(vol, &lay, group, &m, cfg->budget, channels(cfg),
                                                  filtered(cfg))
                            : peak_bound(vol, &m, filtered(cfg), cfg->budget, channels(cfg));
    int reads_ok =
        exchange ? check_exchange(vol, &lay, group, &m, cfg, &f, &st, got)
                 : st.bytes_read == box_voxels(&src) * voxel_type_size(vol->info.type) && streamed;
    int ok = rc == 0 && bad == 0 && st.voxels_held == m.held_voxels && reads_ok &&
             st.peak_bytes <= bound && partial && brick_ok;
    if (!ok && rc == 0) {
        fprintf(stderr,
                "rank %d: %zu mismatches, held %zu/%zu, read %zu, peak %zu (bound %zu), "
                "slabs %d x %d planes, partial %d, brick %d\n",
                rank_world, bad, st.voxels_held, m.held_voxels, st.bytes_read, st.peak_bytes, bound,
                st.slabs, st.slab_planes, partial, brick_ok);
    }
    check(ok,
          "%-10s N=%d i=%d volume-interleave %-3s filter %-4s slab %-7s: reference, held, "
          "read, peak%s",
          vol->name, size_world, cfg->interleave, cfg->vi ? "on" : "off", filter_name(cfg->filter),
          one_plane ? "1 plane" : "16 MiB",
          exchange                           ? ", exchange = per-member, group box read once"
          : cfg->interleave == 0 || !cfg->vi ? ", raw brick+ghost"
                                             : "");
    free(got);
    filter_free(&f);
}

static int log2_ranks(void) {
    int k = 0;
    while ((1 << k) < size_world) {
        k++;
    }
    return k;
}

static void check_volume(const test_volume *vol) {
    for (int i = 0; i <= log2_ranks(); i++)
        for (int vi = 1; vi >= (quick ? 1 : 0); vi--)
            for (int filter = FILTER_LSQ; filter >= FILTER_NONE; filter--)
                for (int b = quick || filter >= FILTER_OPACITY ? 1 : 0; b < 2; b++) {
                    test_config cfg = {i, vi, filter, b ? 1 : LOAD_SLAB_BYTES};
                    check_config(vol, &cfg);
                }
}

/* ---- failures ---- */

static int load_at(const ivr_volume_info *info, int interleave, size_t budget, ivr_layout *lay,
                   ivr_member *m, void **got, ivr_err *err) {
    layout_request req = {size_world, interleave, 1, 64, 64};
    if (layout_init(&req, info, lay, err) != 0) {
        die(err->msg);
    }
    layout_member(lay, layout_group_of(lay, rank_world), layout_local_of(lay, rank_world), m);
    load_stats st;
    return load_member_slab(MPI_COMM_WORLD, info, lay, m, plain_filter(1), budget, got, &st, err);
}

static void check_missing(const test_volume *vol) {
    ivr_volume_info info = vol->info;
    ivr_layout lay;
    ivr_member m;
    ivr_err err = {0};
    void *got = (void *)&info;
    join(info.data_path, "missing.raw");
    int rc = load_at(&info, 0, LOAD_SLAB_BYTES, &lay, &m, &got, &err);
    if (rank_world == 0) {
        printf("     missing file says: %s\n", err.msg);
    }
    check(rc == -1 && got == NULL && strstr(err.msg, "missing.raw") != NULL,
          "missing data file fails on every rank, naming the file");
}

/* Half of the uint8 data, no header: at i = 0 a rank fails iff it reads
 * past the end; with the exchange (i > 0) every rank of a group whose box
 * reaches past the end fails, naming the file, and at least one of them
 * says the file is truncated. */
static void check_truncated(const test_volume *vol, int interleave, size_t budget) {
    ivr_volume_info info = vol->info;
    ivr_layout lay;
    ivr_member m;
    ivr_err err = {0};
    void *got = NULL;
    join(info.data_path, "trunc.raw");
    info.data_offset = 0;
    int rc = load_at(&info, interleave, budget, &lay, &m, &got, &err);
    const int *d = info.dims;
    size_t size = voxel_count(d) / 2;
    int group = layout_group_of(&lay, rank_world);
    ivr_box3i box = interleave > 0 ? group_box(&lay, group, 1) : m.source;
    const int *hi = box.hi;
    size_t last = ((size_t)(hi[2] - 1) * d[1] + (size_t)(hi[1] - 1)) * d[0] + (size_t)(hi[0] - 1);
    int should_fail = last >= size;
    int says = rc == -1 && strstr(err.msg, "truncated") != NULL, group_says = says;
    MPI_Comm gcomm;
    MPI_Comm_split(MPI_COMM_WORLD, group, m.local, &gcomm);
    MPI_Allreduce(&says, &group_says, 1, MPI_INT, MPI_LOR, gcomm);
    MPI_Comm_free(&gcomm);
    int ok = should_fail ? rc == -1 && got == NULL && strstr(err.msg, "trunc.raw") &&
                               (interleave > 0 ? group_says : says)
                         : rc == 0 && count_mismatches(vol, &m, got, plain_filter(1)) == 0;
    if (should_fail && says && rank_world == size_world - 1) {
        printf("     truncated file says: %s\n", err.msg);
    }
    check(ok, "truncated data file at i=%d fails exactly the %s reading past its end (slab %s)",
          interleave, interleave > 0 ? "groups" : "ranks", budget == 1 ? "1 plane" : "16 MiB");
    free(got);
}

/* A header that promises 2^52 voxels: every rank runs out of memory. */
static void check_out_of_memory(const test_volume *vol) {
    ivr_volume_info info = vol->info;
    ivr_layout lay;
    ivr_member m;
    ivr_err err = {0};
    void *got = NULL;
    info.dims[0] = info.dims[1] = 1 << 20;
    info.dims[2] = 1 << 12;
    int rc = load_at(&info, 0, LOAD_SLAB_BYTES, &lay, &m, &got, &err);
    if (rank_world == 0) {
        printf("     huge volume says: %s\n", err.msg);
    }
    check(rc == -1 && got == NULL && strstr(err.msg, "out of memory") && strstr(err.msg, "bytes"),
          "impossible allocation fails on every rank, saying how many bytes");
}

int main(int argc, char **argv) {
    load_before_mpi_init();
    mpi_check_init(&argc, &argv);
    if (argc < 2 || argc > 3 || (argc == 3 && strcmp(argv[2], "quick") != 0)) {
        die("usage: load_check SCRATCH_DIR [quick]");
    }
    dir = argv[1];
    quick = argc == 3;
    if (rank_world == 0) {
        write_volumes();
    }
    MPI_Barrier(MPI_COMM_WORLD);
    static const char *names[] = {"u8.nrrd", "be16.nrrd", "i16.nrrd", "f32.nhdr", "aniso.nrrd"};
    enum { VOLUMES = 5 };
    test_volume vols[VOLUMES];
    for (int v = 0; v < VOLUMES; v++) {
        open_volume(&vols[v], names[v]);
    }
    check(vols[3].info.data_offset == BYTE_SKIP, "detached float data starts at byte %d",
          BYTE_SKIP);
    for (int s = 2; s <= 8; s *= 2)
        check_lsq_formula(s);
    for (int v = 0; v < VOLUMES; v++) {
        if (!quick || v == 0 || v == 3) {
            check_volume(&vols[v]);
        }
    }
    check_missing(&vols[0]);
    check_truncated(&vols[0], 0, LOAD_SLAB_BYTES);
    check_truncated(&vols[0], 0, 1);
    for (int i = 1; i <= log2_ranks(); i++) {
        check_truncated(&vols[0], i, 1);
    }
    check_out_of_memory(&vols[0]);
    for (int v = 0; v < VOLUMES; v++) {
        free(vols[v].whole);
    }
    return mpi_check_finish("load_check");
}
