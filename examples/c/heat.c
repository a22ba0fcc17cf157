/* heat: a 3-D heat equation on a block decomposition of the MPI ranks,
 * rendered in situ through libivr (include/ivr.h; docs/library.md) every
 * K steps. Each rank holds its block with one ghost layer, exchanges faces
 * with its neighbours every step and hands ivr the block's interior in
 * place (the ghost-layered array's strides: nothing is copied).
 *
 *   mpirun -np 6 heat [--grid NX,NY,NZ] [--decomp PXxPYxPZ | --z-planes N0,N1,...]
 *                     [--steps S] [--every K] [--frames PATTERN] [--dump FILE.nrrd]
 *                     [-- IVR-FLAGS...]
 *
 * --z-planes gives each rank a slab of that many z-planes (any thickness,
 * 0 for a rank that holds nothing); --frames names the images (printf
 * pattern of the step, default heat_%04d.png); --dump writes the field of
 * the last rendered step as NRRD (for rendering it post hoc with the ivr
 * program). Prints the render's share of each rendered step's time. */
#include <ivr.h>
#include <math.h>
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define MAX_RANKS 4096

typedef struct {
    int grid[3];
    int decomp[3];
    int planes[MAX_RANKS]; /* --z-planes, or none */
    int nplanes;
    int steps, every;
    const char *frames, *dump;
    int ivr_argc;
    const char **ivr_argv;
} heat_args;

/* One rank's block: its voxels [lo, lo + n) and the six neighbours. */
typedef struct {
    int lo[3], n[3];
    int coord[3];
    int next[3][2]; /* rank below and above on each axis, or MPI_PROC_NULL */
    float *u, *v;   /* (n + 2)^3 with ghosts: the field now and next */
    /* per axis and side: the face sent, and the ghost layer received on
     * the other side (made once, heat_faces) */
    MPI_Datatype send[3][2], recv[3][2];
} heat_block;

static int parse_list(const char *s, int *out, int max, const char *sep) {
    int n = 0;
    for (char *end; *s && n < max; s = *end ? end + 1 : end) {
        out[n++] = (int)strtol(s, &end, 10);
        if (*end && !strchr(sep, *end))
            return -1;
    }
    return n;
}

static int heat_parse(int argc, char **argv, heat_args *a) {
    *a = (heat_args){.grid = {48, 40, 36},
                     .decomp = {0, 0, 0},
                     .steps = 20,
                     .every = 10,
                     .frames = "heat_%04d.png"};
    static const char *ivr0[] = {"heat"};
    a->ivr_argc = 1, a->ivr_argv = ivr0;
    for (int i = 1; i < argc; i++) {
        const char *f = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(f, "--")) {
            argv[i] = "heat"; /* ivr's argv[0] */
            a->ivr_argc = argc - i, a->ivr_argv = (const char **)argv + i;
            return 0;
        }
        if (!v)
            return fprintf(stderr, "heat: %s needs a value\n", f), -1;
        i++;
        if (!strcmp(f, "--grid") && parse_list(v, a->grid, 3, ",") == 3)
            continue;
        if (!strcmp(f, "--decomp") && parse_list(v, a->decomp, 3, "x") == 3)
            continue;
        if (!strcmp(f, "--z-planes") && (a->nplanes = parse_list(v, a->planes, MAX_RANKS, ",")) > 0)
            continue;
        if (!strcmp(f, "--steps") && (a->steps = atoi(v)) > 0)
            continue;
        if (!strcmp(f, "--every") && (a->every = atoi(v)) > 0)
            continue;
        if (!strcmp(f, "--frames")) {
            a->frames = v;
            continue;
        }
        if (!strcmp(f, "--dump")) {
            a->dump = v;
            continue;
        }
        return fprintf(stderr, "heat: bad flag or value: %s %s\n", f, v), -1;
    }
    return 0;
}

/* Start of part p of n parts of `len`. */
static int part_start(int len, int p, int n) {
    return (int)((long long)len * p / n);
}

/* The block of `rank`: a Cartesian cut (--decomp, or MPI_Dims_create), or
 * the --z-planes slabs. Neighbours skip empty slabs. */
static int heat_decompose(const heat_args *a, int rank, int ranks, heat_block *b) {
    memset(b, 0, sizeof *b);
    if (a->nplanes) {
        if (a->nplanes != ranks)
            return fprintf(stderr, "heat: --z-planes gives %d slabs for %d ranks\n", a->nplanes,
                           ranks),
                   -1;
        int z = 0, total = 0;
        for (int r = 0; r < ranks; r++)
            total += a->planes[r];
        if (total != a->grid[2])
            return fprintf(stderr, "heat: --z-planes sum to %d, not the grid's %d\n", total,
                           a->grid[2]),
                   -1;
        for (int r = 0; r < rank; r++)
            z += a->planes[r];
        b->n[0] = a->grid[0], b->n[1] = a->grid[1], b->n[2] = a->planes[rank], b->lo[2] = z;
        for (int k = 0; k < 2; k++)
            b->next[0][k] = b->next[1][k] = MPI_PROC_NULL;
        b->next[2][0] = b->next[2][1] = MPI_PROC_NULL;
        for (int r = rank - 1; r >= 0 && b->n[2] > 0; r--)
            if (a->planes[r] > 0) {
                b->next[2][0] = r;
                break;
            }
        for (int r = rank + 1; r < ranks && b->n[2] > 0; r++)
            if (a->planes[r] > 0) {
                b->next[2][1] = r;
                break;
            }
        return 0;
    }
    int d[3] = {a->decomp[0], a->decomp[1], a->decomp[2]};
    if (!d[0] || !d[1] || !d[2]) {
        d[0] = d[1] = d[2] = 0;
        MPI_Dims_create(ranks, 3, d);
    }
    if (d[0] * d[1] * d[2] != ranks)
        return fprintf(stderr, "heat: --decomp %dx%dx%d is not %d ranks\n", d[0], d[1], d[2],
                       ranks),
               -1;
    int c[3] = {rank % d[0], rank / d[0] % d[1], rank / d[0] / d[1]};
    for (int k = 0; k < 3; k++) {
        b->coord[k] = c[k];
        b->lo[k] = part_start(a->grid[k], c[k], d[k]);
        b->n[k] = part_start(a->grid[k], c[k] + 1, d[k]) - b->lo[k];
        int step = k == 0 ? 1 : k == 1 ? d[0] : d[0] * d[1];
        b->next[k][0] = c[k] > 0 ? rank - step : MPI_PROC_NULL;
        b->next[k][1] = c[k] < d[k] - 1 ? rank + step : MPI_PROC_NULL;
    }
    return 0;
}

static size_t at(const heat_block *b, int x, int y, int z) { /* with ghosts: -1 .. n */
    return ((size_t)(z + 1) * (size_t)(b->n[1] + 2) + (size_t)(y + 1)) * (size_t)(b->n[0] + 2) +
           (size_t)(x + 1);
}

/* Three warm spheres of different sizes in a cold box. */
static void heat_initial(const heat_args *a, heat_block *b) {
    const double c[3][4] = {{0.3, 0.4, 0.5, 0.12}, {0.7, 0.6, 0.4, 0.18}, {0.5, 0.3, 0.75, 0.09}};
    for (int z = 0; z < b->n[2]; z++)
        for (int y = 0; y < b->n[1]; y++)
            for (int x = 0; x < b->n[0]; x++) {
                double p[3] = {(b->lo[0] + x + 0.5) / a->grid[0], (b->lo[1] + y + 0.5) / a->grid[1],
                               (b->lo[2] + z + 0.5) / a->grid[2]},
                       t = 0;
                for (int s = 0; s < 3; s++) {
                    double r2 = 0;
                    for (int k = 0; k < 3; k++)
                        r2 += (p[k] - c[s][k]) * (p[k] - c[s][k]);
                    t += r2 < c[s][3] * c[s][3] ? 1.0 : 0.0;
                }
                b->u[at(b, x, y, z)] = (float)t;
            }
}

/* The face of the block on axis k, side (0 low, 1 high), as an MPI type
 * over the ghost-layered array; ghost: the layer outside it. */
static MPI_Datatype face_type(const heat_block *b, int k, int side, int ghost) {
    int sizes[3] = {b->n[2] + 2, b->n[1] + 2, b->n[0] + 2}; /* C order: z slowest */
    int sub[3] = {b->n[2], b->n[1], b->n[0]}, start[3] = {1, 1, 1};
    int ck = 2 - k;
    sub[ck] = 1;
    start[ck] = side ? (ghost ? b->n[k] + 1 : b->n[k]) : (ghost ? 0 : 1);
    MPI_Datatype t;
    MPI_Type_create_subarray(3, sizes, sub, start, MPI_ORDER_C, MPI_FLOAT, &t);
    MPI_Type_commit(&t);
    return t;
}

/* The exchange's face types (free: release them instead). */
static void heat_faces(heat_block *b, int free_them) {
    if (b->n[0] * b->n[1] * b->n[2] == 0)
        return;
    for (int k = 0; k < 3; k++)
        for (int side = 0; side < 2; side++) {
            if (free_them) {
                MPI_Type_free(&b->send[k][side]);
                MPI_Type_free(&b->recv[k][side]);
            } else {
                b->send[k][side] = face_type(b, k, side, 0);
                b->recv[k][side] = face_type(b, k, 1 - side, 1);
            }
        }
}

static void heat_exchange(heat_block *b) {
    if (b->n[0] * b->n[1] * b->n[2] == 0)
        return;
    for (int k = 0; k < 3; k++)
        for (int side = 0; side < 2; side++)
            MPI_Sendrecv(b->u, 1, b->send[k][side], b->next[k][side], k, b->u, 1, b->recv[k][side],
                         b->next[k][1 - side], k, MPI_COMM_WORLD, MPI_STATUS_IGNORE);
}

/* One explicit step of u_t = alpha * laplacian(u), zero at the box's faces
 * (the ghosts where there is no neighbour stay 0). */
static void heat_step(heat_block *b) {
    const float alpha = 0.12f;
    heat_exchange(b);
    for (int z = 0; z < b->n[2]; z++)
        for (int y = 0; y < b->n[1]; y++)
            for (int x = 0; x < b->n[0]; x++) {
                size_t i = at(b, x, y, z);
                float lap = b->u[at(b, x - 1, y, z)] + b->u[at(b, x + 1, y, z)] +
                            b->u[at(b, x, y - 1, z)] + b->u[at(b, x, y + 1, z)] +
                            b->u[at(b, x, y, z - 1)] + b->u[at(b, x, y, z + 1)] - 6 * b->u[i];
                b->v[i] = b->u[i] + alpha * lap;
            }
    float *t = b->u;
    b->u = b->v, b->v = t;
}

/* The field as NRRD: rank 0 the header, every rank its block through an
 * MPI-IO subarray view after it. */
static int heat_dump(const heat_args *a, const heat_block *b, const char *path, int rank) {
    char header[256];
    int len = snprintf(header, sizeof header,
                       "NRRD0004\ntype: float\ndimension: 3\nsizes: %d %d %d\nspacings: 1 1 1\n"
                       "endian: little\nencoding: raw\n\n",
                       a->grid[0], a->grid[1], a->grid[2]);
    MPI_File f;
    if (MPI_File_open(MPI_COMM_WORLD, path, MPI_MODE_CREATE | MPI_MODE_WRONLY, MPI_INFO_NULL, &f))
        return fprintf(stderr, "heat: cannot write %s\n", path), -1;
    MPI_File_set_size(f, 0);
    if (rank == 0)
        MPI_File_write_at(f, 0, header, len, MPI_CHAR, MPI_STATUS_IGNORE);
    int empty = b->n[0] * b->n[1] * b->n[2] == 0;
    int gsize[3] = {a->grid[2], a->grid[1], a->grid[0]};
    int sub[3] = {empty ? 1 : b->n[2], empty ? 1 : b->n[1], empty ? 1 : b->n[0]};
    int start[3] = {empty ? 0 : b->lo[2], empty ? 0 : b->lo[1], empty ? 0 : b->lo[0]};
    int asize[3] = {b->n[2] + 2, b->n[1] + 2, b->n[0] + 2}, astart[3] = {1, 1, 1};
    MPI_Datatype file, mem;
    MPI_Type_create_subarray(3, gsize, sub, start, MPI_ORDER_C, MPI_FLOAT, &file);
    MPI_Type_commit(&file);
    if (!empty) {
        MPI_Type_create_subarray(3, asize, sub, astart, MPI_ORDER_C, MPI_FLOAT, &mem);
        MPI_Type_commit(&mem);
    }
    MPI_File_set_view(f, len, MPI_FLOAT, file, "native", MPI_INFO_NULL);
    MPI_File_write_all(f, empty ? NULL : b->u, empty ? 0 : 1, empty ? MPI_FLOAT : mem,
                       MPI_STATUS_IGNORE);
    MPI_Type_free(&file);
    if (!empty)
        MPI_Type_free(&mem);
    MPI_File_close(&f);
    return 0;
}

/* Hands ivr the block's interior where it lies, then renders step s. */
static int heat_render(ivr_session *r, const heat_args *a, const heat_block *b, int s) {
    size_t row = (size_t)(b->n[0] + 2) * sizeof(float);
    ptrdiff_t strides[3] = {sizeof(float), (ptrdiff_t)row,
                            (ptrdiff_t)(row * (size_t)(b->n[1] + 2))};
    char path[1024];
    snprintf(path, sizeof path, a->frames, s);
    if (ivr_set_block(r, b->lo, b->n, b->u + at(b, 0, 0, 0), strides) != IVR_OK)
        return -1;
    return ivr_render(r, path);
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    int rank, ranks, failed = 0;
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    heat_args a;
    heat_block b;
    if (heat_parse(argc, argv, &a) || heat_decompose(&a, rank, ranks, &b))
        MPI_Abort(MPI_COMM_WORLD, 2);
    size_t cells = (size_t)(b.n[0] + 2) * (size_t)(b.n[1] + 2) * (size_t)(b.n[2] + 2);
    b.u = calloc(cells, sizeof(float));
    b.v = calloc(cells, sizeof(float));
    heat_initial(&a, &b);
    heat_faces(&b, 0);
    ivr_session *r = NULL;
    int rc = ivr_create(MPI_COMM_WORLD, a.ivr_argc, a.ivr_argv, &r);
    if (rc == IVR_OK)
        rc = ivr_set_grid(r, a.grid, IVR_TYPE_FLOAT32, NULL, NULL);
    double solve = 0;
    for (int s = 1; s <= a.steps && rc == IVR_OK; s++) {
        double t0 = MPI_Wtime();
        heat_step(&b);
        solve += MPI_Wtime() - t0;
        if (s % a.every)
            continue;
        t0 = MPI_Wtime();
        rc = heat_render(r, &a, &b, s);
        double render = MPI_Wtime() - t0, load = 0;
        ivr_timings(r, NULL, &load);
        if (rc == IVR_OK && rank == 0)
            printf("step %d: render %.3f s (redistribution %.3f s) = %.0f %% of the step's %.3f s "
                   "with the %d solver steps before it\n",
                   s, render, load, 100 * render / (render + solve), render + solve, a.every);
        solve = 0;
        if (rc == IVR_OK && a.dump && s + a.every > a.steps)
            failed = heat_dump(&a, &b, a.dump, rank) != 0;
    }
    if (rc != IVR_OK) {
        if (rank == 0)
            fprintf(stderr, "heat: ivr: %s\n", ivr_error(r));
        failed = 1;
    }
    ivr_destroy(r);
    heat_faces(&b, 1);
    free(b.u);
    free(b.v);
    MPI_Finalize();
    return failed;
}
