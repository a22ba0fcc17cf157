/* MPI check of the load stage (host/load.c). Run with mpirun -np 1, 2, 4 or
 * 8 and a scratch folder: load_check DIR. Rank 0 writes small volumes (an
 * attached uint8, a big-endian uint16, a little-endian int16, a detached
 * big-endian float with a byte skip); every rank reads the whole volume with
 * the serial reader and, for every interleaving factor, volume interleaving
 * on and off, tent filter on and off, and a default and a one-plane slab
 * bound, loads its member and checks:
 *   - the held points equal a serial reference computed here from the whole
 *     volume, per point, in the filter order load.h documents (exact; float
 *     within 1e-6 relative);
 *   - voxels held = member->held_voxels; bytes read = the source box once;
 *   - peak bytes <= held bytes + one slab bound, a filtering load never
 *     takes the whole source box as one slab, and a one-plane bound streams
 *     one plane per collective read;
 *   - with i = 0 or volume interleaving off the held voxels are the raw
 *     voxels of the brick plus its ghost layer, read by the serial reader;
 * then that a missing file fails on every rank naming the file, that a
 * truncated file fails exactly the ranks that read past its end, and that
 * an impossible allocation fails every rank, all without hanging. Calls
 * load_before_mpi_init() as the driver does (Open MPI 4.1.4's OMPIO loses
 * bytes otherwise, see load.h).
 * Prints one line per check; exits non-zero if any failed. */
#include "layout.h"
#include "load.h"

#include <math.h>
#include <stdarg.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define NX 37
#define NY 29
#define NZ 23
#define BYTE_SKIP 123

static int rank_world, size_world;
static int checks, failures;
static const char *dir;

/* Collective: passes if ok on every rank; rank 0 prints the verdict. */
static void check(int ok, const char *fmt, ...) {
    int all = 0;
    MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_LAND, MPI_COMM_WORLD);
    checks++;
    failures += !all;
    if (rank_world == 0) {
        va_list ap;
        va_start(ap, fmt);
        printf("%s ", all ? "ok  " : "FAIL");
        vprintf(fmt, ap);
        printf("\n");
        va_end(ap);
    }
}

static void die(const char *what) {
    fprintf(stderr, "rank %d: %s\n", rank_world, what);
    MPI_Abort(MPI_COMM_WORLD, 2);
}

/* splitmix64: the same stream on every rank for the same seed. */
static uint64_t rng_next(uint64_t *s) {
    uint64_t z = (*s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

/* ---- the files (rank 0) ---- */

static void put_bytes(unsigned char *p, uint32_t v, int size, int big) {
    for (int b = 0; b < size; b++) {
        p[big ? size - 1 - b : b] = (unsigned char)(v >> (8 * b));
    }
}

/* Random raw voxels of type `type` in the given byte order. */
static unsigned char *make_raw(ivr_voxel_type type, int big, uint64_t seed, size_t *bytes) {
    size_t n = (size_t)NX * NY * NZ, size = voxel_type_size(type);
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
    static const char *common = "dimension: 3\nsizes: 37 29 23\nencoding: raw\n";
    static const struct {
        const char *name, *fields;
        ivr_voxel_type type;
        int big;
    } att[] = {{"u8.nrrd", "type: uint8\n", IVR_U8, 0},
               {"be16.nrrd", "type: uint16\nendian: big\n", IVR_U16, 1},
               {"i16.nrrd", "type: int16\nendian: little\n", IVR_I16, 0}};
    char head[512];
    size_t bytes;
    for (int v = 0; v < 3; v++) {
        unsigned char *raw = make_raw(att[v].type, att[v].big, 100 + (uint64_t)v, &bytes);
        int n = snprintf(head, sizeof head, "NRRD0004\n%s%s\n", att[v].fields, common);
        write_file(att[v].name, head, (size_t)n, raw, bytes);
        if (v == 0) { /* a truncated copy of the uint8 data, headerless */
            write_file("trunc.raw", raw, bytes / 2, NULL, 0);
        }
        free(raw);
    }
    unsigned char *raw = make_raw(IVR_F32, 1, 200, &bytes);
    unsigned char skip[BYTE_SKIP];
    memset(skip, 0xA5, sizeof skip);
    int n = snprintf(head, sizeof head,
                     "NRRD0004\ntype: float\nendian: big\n%sbyte skip: %d\ndata file: f32.raw\n",
                     common, BYTE_SKIP);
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
    ivr_box3i all = {{0, 0, 0}, {NX, NY, NZ}};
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
    return vol->whole[((size_t)z * NY + y) * NX + x];
}

/* The taps of lattice position p along an axis of n voxels with stride s. */
static void taps(int p, int s, int n, int *lo, int *hi, float *wsum) {
    *lo = p - (s - 1) < 0 ? 0 : p - (s - 1);
    *hi = p + (s - 1) > n - 1 ? n - 1 : p + (s - 1);
    *wsum = 0.0f;
    for (int q = *lo; q <= *hi; q++) {
        *wsum += (float)(s - abs(q - p));
    }
}

/* Tent value at voxel p: x, then y, then z, products as separate
 * statements, taps ascending, each pass divided by its weight sum. */
static float tent_point(const test_volume *vol, const int p[3], const int s[3]) {
    int lo[3], hi[3];
    float ws[3];
    for (int a = 0; a < 3; a++) {
        taps(p[a], s[a], vol->info.dims[a], &lo[a], &hi[a], &ws[a]);
    }
    float zacc = 0.0f;
    for (int z = lo[2]; z <= hi[2]; z++) {
        float yacc = 0.0f;
        for (int y = lo[1]; y <= hi[1]; y++) {
            float xacc = 0.0f;
            for (int x = lo[0]; x <= hi[0]; x++) {
                float prod = (float)(s[0] - abs(x - p[0])) * whole_at(vol, x, y, z);
                xacc += prod;
            }
            float prod = (float)(s[1] - abs(y - p[1])) * (xacc / ws[0]);
            yacc += prod;
        }
        float prod = (float)(s[2] - abs(z - p[2])) * (yacc / ws[1]);
        zacc += prod;
    }
    return zacc / ws[2];
}

/* The reference, stored as the memory type stores it, back as float. */
static float reference_point(const test_volume *vol, const ivr_member *m, const int j[3],
                             int tent) {
    int p[3];
    for (int a = 0; a < 3; a++) {
        p[a] = m->first_voxel[a] + m->stride[a] * j[a];
    }
    float v = tent ? tent_point(vol, p, m->stride) : whole_at(vol, p[0], p[1], p[2]);
    ivr_voxel_type mtype = voxel_memory_type(vol->info.type);
    if (mtype == IVR_U8) {
        return fminf(fmaxf(roundf(v), 0.0f), 255.0f);
    }
    if (mtype == IVR_U16) {
        return fminf(fmaxf(roundf(v), 0.0f), 65535.0f);
    }
    return v;
}

/* Mismatching held points (float: beyond 1e-6 relative). */
static size_t count_mismatches(const test_volume *vol, const ivr_member *m, const void *got,
                               int tent, double *worst) {
    ivr_voxel_type mtype = voxel_memory_type(vol->info.type);
    size_t bad = 0, i = 0;
    int j[3];
    *worst = 0;
    for (j[2] = 0; j[2] < m->held_dims[2]; j[2]++)
        for (j[1] = 0; j[1] < m->held_dims[1]; j[1]++)
            for (j[0] = 0; j[0] < m->held_dims[0]; j[0]++, i++) {
                float want = reference_point(vol, m, j, tent);
                float have = voxel_as_float(mtype, got, i);
                double diff = fabs((double)have - want);
                double tol = mtype == IVR_F32 ? 1e-6 * fmax(1.0, fabs(want)) : 0.0;
                *worst = fmax(*worst, diff);
                bad += !(diff <= tol);
            }
    return bad;
}

/* ---- the per-configuration checks ---- */

static int some_stride(const ivr_member *m) {
    return m->stride[0] > 1 || m->stride[1] > 1 || m->stride[2] > 1;
}

/* What the loader must read: the tent footprints, or the lattice span. */
static ivr_box3i expected_source(const ivr_member *m, int tent) {
    ivr_box3i b = m->source;
    if (!(tent && some_stride(m))) {
        for (int a = 0; a < 3; a++) {
            b.lo[a] = m->first_voxel[a];
            b.hi[a] = m->first_voxel[a] + m->stride[a] * (m->held_dims[a] - 1) + 1;
        }
    }
    return b;
}

/* Held bytes plus the raw slab (at least one plane) plus four float planes of
 * the source box and the per-point tap tables. */
static size_t peak_bound(const test_volume *vol, const ivr_member *m, int tent, size_t budget) {
    ivr_box3i src = expected_source(m, tent);
    size_t sx = (size_t)(src.hi[0] - src.lo[0]), sy = (size_t)(src.hi[1] - src.lo[1]);
    size_t plane = sx * sy * voxel_type_size(vol->info.type);
    size_t held = m->held_voxels * voxel_type_size(voxel_memory_type(vol->info.type));
    size_t taps = 64 * (size_t)(m->held_dims[0] + m->held_dims[1] + m->held_dims[2]);
    return held + (budget > plane ? budget : plane) + 4 * sizeof(float) * sx * sy + taps;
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
    int interleave, vi, tent;
    size_t budget;
} test_config;

static void check_config(const test_volume *vol, const test_config *cfg) {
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
    int rc = load_member_slab(MPI_COMM_WORLD, &vol->info, &lay, &m, cfg->tent, cfg->budget, &got,
                              &st, &err);
    if (rc != 0) {
        fprintf(stderr, "rank %d: %s\n", rank_world, err.msg);
    }
    double worst = 0;
    size_t bad = rc == 0 ? count_mismatches(vol, &m, got, cfg->tent, &worst) : 1;
    ivr_box3i src = expected_source(&m, cfg->tent);
    int one_plane = cfg->budget == 1;
    int streamed = !one_plane || (st.slab_planes == 1 && st.slabs == src.hi[2] - src.lo[2]);
    /* Filtering streams: the slab is never the whole source box. */
    int partial = !(cfg->tent && some_stride(&m)) || st.slab_planes < src.hi[2] - src.lo[2];
    int brick_ok = (cfg->interleave > 0 && cfg->vi) ||
                   (rc == 0 && matches_raw_brick(vol, &lay, group, &m, got));
    int ok = rc == 0 && bad == 0 && st.voxels_held == m.held_voxels &&
             st.bytes_read == box_voxels(&src) * voxel_type_size(vol->info.type) &&
             st.peak_bytes <= peak_bound(vol, &m, cfg->tent, cfg->budget) && streamed && partial &&
             brick_ok;
    if (!ok && rc == 0) {
        fprintf(stderr,
                "rank %d: %zu mismatches (worst %g), held %zu/%zu, read %zu, peak %zu "
                "(bound %zu), slabs %d x %d planes, partial %d, brick %d\n",
                rank_world, bad, worst, st.voxels_held, m.held_voxels, st.bytes_read, st.peak_bytes,
                peak_bound(vol, &m, cfg->tent, cfg->budget), st.slabs, st.slab_planes, partial,
                brick_ok);
    }
    check(ok,
          "%-9s N=%d i=%d volume-interleave %-3s filter %-4s slab %-7s: reference, held, "
          "read, peak%s",
          vol->name, size_world, cfg->interleave, cfg->vi ? "on" : "off",
          cfg->tent ? "tent" : "none", one_plane ? "1 plane" : "16 MiB",
          cfg->interleave == 0 || !cfg->vi ? ", raw brick+ghost" : "");
    free(got);
}

static void check_volume(const test_volume *vol) {
    int k = 0;
    while ((1 << k) < size_world) {
        k++;
    }
    for (int i = 0; i <= k; i++)
        for (int vi = 1; vi >= 0; vi--)
            for (int tent = 1; tent >= 0; tent--)
                for (int b = 0; b < 2; b++) {
                    test_config cfg = {i, vi, tent, b ? 1 : LOAD_SLAB_BYTES};
                    check_config(vol, &cfg);
                }
}

/* ---- failures ---- */

static int load_i0(const ivr_volume_info *info, size_t budget, ivr_member *m, void **got,
                   ivr_err *err) {
    layout_request req = {size_world, 0, 1, 64, 64};
    ivr_layout lay;
    if (layout_init(&req, info, &lay, err) != 0) {
        die(err->msg);
    }
    layout_member(&lay, layout_group_of(&lay, rank_world), 0, m);
    load_stats st;
    return load_member_slab(MPI_COMM_WORLD, info, &lay, m, 1, budget, got, &st, err);
}

static void check_missing(const test_volume *vol) {
    ivr_volume_info info = vol->info;
    ivr_member m;
    ivr_err err = {0};
    void *got = (void *)&info;
    join(info.data_path, "missing.raw");
    int rc = load_i0(&info, LOAD_SLAB_BYTES, &m, &got, &err);
    if (rank_world == 0) {
        printf("     missing file says: %s\n", err.msg);
    }
    check(rc == -1 && got == NULL && strstr(err.msg, "missing.raw") != NULL,
          "missing data file fails on every rank, naming the file");
}

/* Half of the uint8 data, no header: a rank fails iff it reads past the end. */
static void check_truncated(const test_volume *vol, size_t budget) {
    ivr_volume_info info = vol->info;
    ivr_member m;
    ivr_err err = {0};
    void *got = NULL;
    join(info.data_path, "trunc.raw");
    info.data_offset = 0;
    int rc = load_i0(&info, budget, &m, &got, &err);
    size_t size = (size_t)NX * NY * NZ / 2;
    const int *hi = m.source.hi;
    size_t last = ((size_t)(hi[2] - 1) * NY + (size_t)(hi[1] - 1)) * NX + (size_t)(hi[0] - 1);
    int should_fail = last >= size;
    int ok = should_fail ? rc == -1 && got == NULL && strstr(err.msg, "truncated") &&
                               strstr(err.msg, "trunc.raw")
                         : rc == 0 && count_mismatches(vol, &m, got, 1, &(double){0}) == 0;
    if (should_fail && rank_world == size_world - 1) {
        printf("     truncated file says: %s\n", err.msg);
    }
    check(ok, "truncated data file fails exactly the ranks reading past its end (slab %s)",
          budget == 1 ? "1 plane" : "16 MiB");
    free(got);
}

/* A header that promises 2^52 voxels: every rank runs out of memory. */
static void check_out_of_memory(const test_volume *vol) {
    ivr_volume_info info = vol->info;
    ivr_member m;
    ivr_err err = {0};
    void *got = NULL;
    info.dims[0] = info.dims[1] = 1 << 20;
    info.dims[2] = 1 << 12;
    int rc = load_i0(&info, LOAD_SLAB_BYTES, &m, &got, &err);
    if (rank_world == 0) {
        printf("     huge volume says: %s\n", err.msg);
    }
    check(rc == -1 && got == NULL && strstr(err.msg, "out of memory") && strstr(err.msg, "bytes"),
          "impossible allocation fails on every rank, saying how many bytes");
}

int main(int argc, char **argv) {
    load_before_mpi_init();
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_world);
    MPI_Comm_size(MPI_COMM_WORLD, &size_world);
    if (argc != 2) {
        die("usage: load_check SCRATCH_DIR");
    }
    dir = argv[1];
    if (rank_world == 0) {
        write_volumes();
    }
    MPI_Barrier(MPI_COMM_WORLD);
    static const char *names[] = {"u8.nrrd", "be16.nrrd", "i16.nrrd", "f32.nhdr"};
    test_volume vols[4];
    for (int v = 0; v < 4; v++) {
        open_volume(&vols[v], names[v]);
    }
    check(vols[3].info.data_offset == BYTE_SKIP, "detached float data starts at byte %d",
          BYTE_SKIP);
    for (int v = 0; v < 4; v++) {
        check_volume(&vols[v]);
    }
    check_missing(&vols[0]);
    check_truncated(&vols[0], LOAD_SLAB_BYTES);
    check_truncated(&vols[0], 1);
    check_out_of_memory(&vols[0]);
    for (int v = 0; v < 4; v++) {
        free(vols[v].whole);
    }
    if (rank_world == 0) {
        printf("%d checks, %d failed\n", checks, failures);
    }
    MPI_Finalize();
    return failures ? 1 : 0;
}
