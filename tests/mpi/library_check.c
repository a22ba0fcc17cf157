/* The library's checks under mpirun (tests/mpi/library.sh; docs/library.md):
 *
 *   library_check errors DIR          every bad grid, block and flag: one
 *                                     error on every rank, naming it, and
 *                                     no file written
 *   library_check changes DIR         a session that changes camera,
 *                                     transfer function, size and values
 *                                     gives, frame after frame, the images
 *                                     of fresh sessions with those flags
 *   library_check wanted DIR          ivr_wanted_block's boxes tile the
 *                                     grid and render as any other tiling
 *   library_check churn COUNT         COUNT sessions created, given data
 *                                     and destroyed (three of them render):
 *                                     under ASan, nothing leaks
 *
 * The field is analytic (field_value), so every rank makes its own block
 * of it, in a ghost-layered array where the case says so. Exit 0 when
 * every check holds; each failure prints "FAIL: ..." on the rank that saw
 * it. */
#include <ivr.h>
#include <math.h>
#include <mpi.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/stat.h>

static const int grid[3] = {40, 34, 30};
static int rank, ranks, failures;

static void fail(const char *what, const char *detail) {
    printf("FAIL: rank %d: %s%s%s\n", rank, what, detail ? ": " : "", detail ? detail : "");
    fflush(stdout);
    failures++;
}

static float field_value(int x, int y, int z, float phase) {
    float fx = (float)x / grid[0], fy = (float)y / grid[1], fz = (float)z / grid[2];
    float r = sqrtf((fx - 0.5f) * (fx - 0.5f) + (fy - 0.45f) * (fy - 0.45f) +
                    (fz - 0.55f) * (fz - 0.55f));
    return 100.0f * expf(-r * r * 18.0f) + 20.0f * sinf(12.0f * fx + phase) * fy;
}

/* A block of the field with `ghost` layers around it (ghost cells hold
 * garbage, which ivr must never read): its interior's first voxel and the
 * array's strides. */
typedef struct {
    int lo[3], n[3], ghost;
    float *array;
    const float *first;
    ptrdiff_t strides[3];
} block;

static void block_fill(block *b, float phase) {
    int g = b->ghost, w[3] = {b->n[0] + 2 * g, b->n[1] + 2 * g, b->n[2] + 2 * g};
    size_t cells = (size_t)w[0] * w[1] * w[2];
    free(b->array);
    b->array = malloc(cells * sizeof(float) + 1);
    for (size_t i = 0; i < cells; i++)
        b->array[i] = -1e30f; /* a ghost read shows in the image */
    for (int z = 0; z < b->n[2]; z++)
        for (int y = 0; y < b->n[1]; y++)
            for (int x = 0; x < b->n[0]; x++)
                b->array[((size_t)(z + g) * w[1] + (y + g)) * w[0] + (x + g)] =
                    field_value(b->lo[0] + x, b->lo[1] + y, b->lo[2] + z, phase);
    b->strides[0] = sizeof(float);
    b->strides[1] = (ptrdiff_t)(w[0] * sizeof(float));
    b->strides[2] = (ptrdiff_t)((size_t)w[0] * w[1] * sizeof(float));
    b->first = b->array + ((size_t)g * w[1] + g) * w[0] + g;
}

/* Rank r's block of a cut into px x py x pz parts. */
static block block_cut(int px, int py, int pz, int ghost) {
    int p[3] = {px, py, pz}, c[3] = {rank % px, rank / px % py, rank / px / py};
    block b = {.ghost = ghost};
    for (int a = 0; a < 3; a++) {
        b.lo[a] = (int)((long long)grid[a] * c[a] / p[a]);
        b.n[a] = (int)((long long)grid[a] * (c[a] + 1) / p[a]) - b.lo[a];
    }
    return b;
}

static int set_block(ivr_session *s, block *b) {
    return ivr_set_block(s, b->lo, b->n, b->first, b->strides);
}

static ivr_session *session(int argc, const char *const *argv) {
    ivr_session *s = NULL;
    if (ivr_create(MPI_COMM_WORLD, argc, argv, &s) != IVR_OK)
        fail("ivr_create", ivr_error(s));
    return s;
}

/* A session of flags over block b: its frame's pixels (rank 0), copied. */
static unsigned char *render_fresh(int argc, const char *const *argv, block *b, size_t *bytes) {
    ivr_session *s = session(argc, argv);
    unsigned char *copy = NULL;
    *bytes = 0;
    if (s && ivr_set_grid(s, grid, IVR_TYPE_FLOAT32, NULL, NULL) == IVR_OK &&
        set_block(s, b) == IVR_OK && ivr_render(s, NULL) == IVR_OK && rank == 0) {
        int w, h;
        const uint8_t *px = ivr_image(s, &w, &h);
        *bytes = (size_t)w * h * 3;
        copy = malloc(*bytes);
        memcpy(copy, px, *bytes);
    } else if (rank == 0)
        fail("a fresh session's frame", ivr_error(s));
    ivr_destroy(s);
    return copy;
}

static void same_image(const char *what, const ivr_session *s, const unsigned char *want,
                       size_t bytes) {
    int w, h;
    const uint8_t *px = ivr_image(s, &w, &h);
    if (rank != 0)
        return;
    if (!px || (size_t)w * h * 3 != bytes || memcmp(px, want, bytes))
        fail(what, "not the fresh session's image, byte for byte");
    else
        printf("ok: %s: the fresh session's image, byte for byte\n", what);
}

/* ---- errors ---- */

/* A call sequence that must fail on every rank with `words` in the message
 * and leave `path` unwritten. */
static void expect_error(const char *name, int rc, const ivr_session *s, const char *words,
                         const char *path) {
    int bad = rc != IVR_ERROR || !strstr(ivr_error(s), words), any = 0;
    MPI_Allreduce(&bad, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    struct stat st;
    if (bad)
        fail(name, rc == IVR_ERROR ? ivr_error(s) : "accepted");
    else if (path && stat(path, &st) == 0)
        fail(name, "a file was written");
    else if (rank == 0 && !any)
        printf("ok: %s: every rank: %s\n", name, ivr_error(s));
}

/* Renders the field with rank r's block replaced by `lo`/`n` on rank
 * `who` (all ranks when who < 0). */
static int render_blocks(ivr_session *s, int who, const int lo[3], const int n[3],
                         const char *path) {
    block b = block_cut(1, 1, ranks, 0);
    int mine = who < 0 || who == rank;
    for (int a = 0; a < 3 && mine; a++) /* room for the block asked for, which ivr refuses */
        b.n[a] = n[a] > b.n[a] ? n[a] : b.n[a];
    block_fill(&b, 0);
    if (mine)
        memcpy(b.lo, lo, sizeof b.lo), memcpy(b.n, n, sizeof b.n);
    int rc = ivr_set_grid(s, grid, IVR_TYPE_FLOAT32, NULL, NULL);
    if (rc == IVR_OK)
        rc = set_block(s, &b);
    if (rc == IVR_OK)
        rc = ivr_render(s, path);
    free(b.array);
    return rc;
}

static void check_errors(const char *dir) {
    char path[1024];
    snprintf(path, sizeof path, "%s/never.png", dir);
    const char *argv[] = {"t", "--size", "64x48"};
    block mine = block_cut(1, 1, ranks, 0);
    int lo[3] = {mine.lo[0], mine.lo[1], mine.lo[2]}, n[3] = {mine.n[0], mine.n[1], mine.n[2]};
    ivr_session *s;

    s = session(3, argv); /* rank 1's slab one plane thicker: it meets rank 2's */
    int n1[3] = {n[0], n[1], n[2] + 1};
    expect_error("overlapping blocks", render_blocks(s, 1, lo, n1, path), s, "overlap", path);
    ivr_destroy(s);

    s = session(3, argv); /* rank 1's slab one plane thinner: a hole */
    int n2[3] = {n[0], n[1], n[2] - 1};
    expect_error("a hole", render_blocks(s, 1, lo, n2, path), s, "in no rank's block", path);
    ivr_destroy(s);

    s = session(3, argv);
    int lo3[3] = {lo[0] + 5, lo[1], lo[2]};
    expect_error("a block outside the grid", render_blocks(s, ranks - 1, lo3, n, path), s,
                 "reaches outside", path);
    ivr_destroy(s);

    s = session(3, argv);
    int neg[3] = {-1, n[1], n[2]};
    expect_error("a negative size", render_blocks(s, 0, lo, neg, path), s, "cannot be negative",
                 path);
    ivr_destroy(s);

    s = session(3, argv); /* rank 0 sees another grid */
    int other[3] = {grid[0], grid[1] + (rank == 0), grid[2]};
    int rc = ivr_set_grid(s, other, IVR_TYPE_FLOAT32, NULL, NULL);
    block b = block_cut(1, 1, ranks, 0);
    block_fill(&b, 0);
    if (rc == IVR_OK)
        rc = set_block(s, &b);
    if (rc == IVR_OK)
        rc = ivr_render(s, path);
    expect_error("ranks that disagree about the grid", rc, s, "disagree about the grid", path);
    ivr_destroy(s);
    free(b.array);

    s = session(3, argv);
    expect_error("a voxel type the renderer does not take",
                 ivr_set_grid(s, grid, (ivr_type)9, NULL, NULL), s, "the renderer takes", NULL);
    ivr_destroy(s);

    s = session(3, argv);
    expect_error("a grid of one plane",
                 ivr_set_grid(s, (int[3]){40, 34, 1}, IVR_TYPE_UINT8, NULL, NULL), s, "2 or more",
                 NULL);
    ivr_destroy(s);

    const char *frames[] = {"t", "--frames", "4"};
    rc = ivr_create(MPI_COMM_WORLD, 3, frames, &s);
    expect_error("a flag of the program", rc, s, "flag of the ivr program", NULL);
    ivr_destroy(s);

    const char *typo[] = {"t", "--sise", "64x48"};
    rc = ivr_create(MPI_COMM_WORLD, 3, typo, &s);
    expect_error("an unknown flag", rc, s, "--sise", NULL);
    ivr_destroy(s);

    s = session(3, argv);
    expect_error("no data", ivr_render(s, path), s, "no data", path);
    ivr_destroy(s);
}

/* ---- changes ---- */

static void check_changes(const char *dir) {
    (void)dir;
    block b = block_cut(1, ranks, 1, 2); /* slabs in y, two ghost layers */
    block_fill(&b, 0);
    const char *a0[] = {"t", "--size", "96x64", "--view", "30,20"};
    const char *a1[] = {"t", "--size", "96x64", "--view", "120,-10"};                /* camera */
    const char *a2[] = {"t", "--size", "96x64", "--view", "120,-10", "--tf", "hot"}; /* table */
    const char *a3[] = {"t", "--size", "80x72", "--view", "120,-10", "--tf", "hot", "-i", "1"};
    const char *const *steps[] = {a0, a1, a2, a3};
    int counts[] = {5, 5, 7, 9};
    const char *names[] = {"the first frame", "a new camera", "a new transfer function",
                           "a new size and interleaving"};
    ivr_session *s = session(5, a0);
    if (!s || ivr_set_grid(s, grid, IVR_TYPE_FLOAT32, NULL, NULL) != IVR_OK ||
        set_block(s, &b) != IVR_OK)
        fail("set-up", ivr_error(s));
    for (int k = 0; k < 4; k++) {
        if (k > 0 && ivr_set_options(s, counts[k], steps[k]) != IVR_OK)
            fail("ivr_set_options", ivr_error(s));
        if (ivr_render(s, NULL) != IVR_OK)
            fail(names[k], ivr_error(s));
        size_t bytes;
        unsigned char *want = render_fresh(counts[k], steps[k], &b, &bytes);
        same_image(names[k], s, want, bytes);
        free(want);
    }
    /* New values in a new array (the block moved; ivr read the old one
     * during ivr_render only, so it may go). */
    block_fill(&b, 1.5f);
    if (set_block(s, &b) != IVR_OK || ivr_render(s, NULL) != IVR_OK)
        fail("new values", ivr_error(s));
    size_t bytes;
    unsigned char *want = render_fresh(9, a3, &b, &bytes);
    same_image("new values in a moved block", s, want, bytes);
    free(want);
    /* In place: the same array, new values, ivr_data_changed. */
    int g = b.ghost, w0 = b.n[0] + 2 * g, w1 = b.n[1] + 2 * g;
    for (int z = 0; z < b.n[2]; z++)
        for (int y = 0; y < b.n[1]; y++)
            for (int x = 0; x < b.n[0]; x++)
                b.array[((size_t)(z + g) * w1 + (y + g)) * w0 + (x + g)] =
                    field_value(b.lo[0] + x, b.lo[1] + y, b.lo[2] + z, 3.0f);
    if (ivr_data_changed(s) != IVR_OK || ivr_render(s, NULL) != IVR_OK)
        fail("values changed in place", ivr_error(s));
    want = render_fresh(9, a3, &b, &bytes);
    same_image("values changed in place", s, want, bytes);
    free(want);
    ivr_destroy(s);
    free(b.array);
}

/* ---- wanted blocks ---- */

static void check_wanted(const char *dir) {
    char path[1024], ref[1024];
    snprintf(path, sizeof path, "%s/wanted.png", dir);
    snprintf(ref, sizeof ref, "%s/cut.png", dir);
    const char *argv[] = {"t", "--size", "96x80", "-i", ranks % 2 ? "0" : "1"};
    ivr_session *s = session(5, argv);
    block b = {.ghost = 0};
    if (ivr_set_grid(s, grid, IVR_TYPE_FLOAT32, NULL, NULL) != IVR_OK ||
        ivr_wanted_block(s, b.lo, b.n) != IVR_OK)
        fail("ivr_wanted_block", ivr_error(s));
    long long mine = (long long)b.n[0] * b.n[1] * b.n[2], all = 0;
    MPI_Allreduce(&mine, &all, 1, MPI_LONG_LONG, MPI_SUM, MPI_COMM_WORLD);
    if (rank == 0)
        printf("ok: wanted blocks hold %lld voxels of %d (rank 0's: %d,%d,%d + %dx%dx%d)\n", all,
               grid[0] * grid[1] * grid[2], b.lo[0], b.lo[1], b.lo[2], b.n[0], b.n[1], b.n[2]);
    block_fill(&b, 0);
    if (set_block(s, &b) != IVR_OK || ivr_render(s, path) != IVR_OK)
        fail("rendering the wanted blocks", ivr_error(s)); /* a gap or overlap fails here */
    ivr_destroy(s);
    free(b.array);
    block c = block_cut(1, 1, ranks, 1);
    block_fill(&c, 0);
    s = session(5, argv);
    if (ivr_set_grid(s, grid, IVR_TYPE_FLOAT32, NULL, NULL) != IVR_OK || set_block(s, &c) ||
        ivr_render(s, ref) != IVR_OK)
        fail("rendering slabs", ivr_error(s));
    ivr_destroy(s);
    free(c.array);
}

/* ---- churn ---- */

static void check_churn(int count) {
    block b = block_cut(ranks, 1, 1, 1);
    block_fill(&b, 0);
    const char *argv[] = {"t", "--size", "32x24"};
    for (int k = 0; k < count; k++) {
        ivr_session *s = session(3, argv);
        int render = k < 3;
        if (ivr_set_grid(s, grid, IVR_TYPE_FLOAT32, NULL, NULL) != IVR_OK ||
            set_block(s, &b) != IVR_OK || (render && ivr_render(s, NULL) != IVR_OK))
            fail("a session", ivr_error(s));
        ivr_destroy(s);
    }
    if (rank == 0)
        printf("ok: %d sessions created and destroyed (3 rendered)\n", count);
    free(b.array);
}

int main(int argc, char **argv) {
    MPI_Init(&argc, &argv);
    MPI_Comm_rank(MPI_COMM_WORLD, &rank);
    MPI_Comm_size(MPI_COMM_WORLD, &ranks);
    const char *mode = argc > 1 ? argv[1] : "", *arg = argc > 2 ? argv[2] : ".";
    if (!strcmp(mode, "errors"))
        check_errors(arg);
    else if (!strcmp(mode, "changes"))
        check_changes(arg);
    else if (!strcmp(mode, "wanted"))
        check_wanted(arg);
    else if (!strcmp(mode, "churn"))
        check_churn(atoi(arg));
    else
        fail("usage: library_check errors|changes|wanted|churn ARG", NULL);
    int any = 0;
    MPI_Allreduce(&failures, &any, 1, MPI_INT, MPI_MAX, MPI_COMM_WORLD);
    MPI_Finalize();
    return any ? 1 : 0;
}
