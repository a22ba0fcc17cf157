/* libivr (include/ivr.h; docs/library.md): the pipeline of the ivr program
 * (host/driver/run.h) behind a handle, on the caller's communicator, fed by
 * the caller's blocks (the load stage's in-memory source) or by a volume
 * file. Every call agrees on its failure across the ranks (ivr_agree, with
 * the message kept, never printed). What a change invalidates is redone
 * and nothing else: a camera renders the kept kernels, data and plan; new
 * values or a transfer function reload and rebuild the table; anything else
 * plans again on the open device. */
#include <ivr.h>

#include <stdlib.h>
#include <string.h>

#include "base/clock.h"
#include "base/node.h"
#include "driver/run.h"
#include "input/memory_grid.h"

/* What the next ivr_render must redo, from the least to the most. */
typedef enum { API_FRAME = 0, API_RELOAD = 1, API_REPLAN = 2 } api_redo;

struct ivr_session {
    ivr_run run;
    ivr_err err;
    char message[IVR_ERR_LEN]; /* the last agreed failure's, "" after a success */
    char **words;              /* the flags, copied: the options point into them */
    int nwords;
    int have_grid, have_block;
    ivr_volume_info grid; /* the caller's grid (IVR_SOURCE_MEMORY) */
    ivr_memory_block block;
    int set_up; /* the stages up to the upload have run */
    api_redo redo;
    int framed; /* the last ivr_render made a frame */
    double total_s, load_s;
};

/* ---- agreement ---- */

/* After an agreed step (rc its result, the same on every rank; the team
 * keeps the failure's message in s->message): the next step starts clean. */
static int api_settle(ivr_session *s, int rc) {
    if (rc == 0)
        s->message[0] = '\0';
    memset(&s->err, 0, sizeof s->err);
    return rc == 0 ? IVR_OK : IVR_ERROR;
}

/* Collective: every rank's failure agreed; the message (the lowest failing
 * rank's) kept on every rank. */
static int api_agree(ivr_session *s, int failed) {
    return api_settle(s, ivr_agree(&s->run.team, failed, &s->err));
}

static int api_fail(ivr_session *s, const char *what) {
    ivr_fail(&s->err, "%s", what);
    return -1;
}

/* ---- flags ---- */

static void api_free_words(char **words, int n) {
    for (int i = 0; i < n && words; i++)
        free(words[i]);
    free(words);
}

static char **api_copy_words(int argc, const char *const *argv) {
    char **w = calloc((size_t)argc + 1, sizeof *w);
    for (int i = 0; w && i < argc; i++)
        if (!(w[i] = strdup(argv[i] ? argv[i] : ""))) {
            api_free_words(w, i);
            return NULL;
        }
    return w;
}

/* The flags that change only what a frame reads (the camera, the shading
 * terms), and those that change the table or the filtered data. */
static const char *const frame_flags[] = {
    "--view",    "--eye",      "--center",         "--up",
    "--fov",     "--zoom",     "--ortho-scale",    "--ambient",
    "--diffuse", "--specular", "--specular-power", NULL};
static const char *const data_flags[] = {"--tf", "--range", "--fill", "--opacity-unit", NULL};

/* Whether word is one of set's flags (as FLAG or FLAG=VALUE). */
static int api_in(const char *const *set, const char *word) {
    size_t n = strcspn(word, "=");
    for (int i = 0; set && set[i]; i++)
        if (strlen(set[i]) == n && !strncmp(set[i], word, n))
            return 1;
    return 0;
}

/* The words of argv (after argv[0]) without the flags of sets a and b and
 * their values, joined, for comparing two sets of flags word for word. */
static char *api_words_without(int argc, char **argv, const char *const *a, const char *const *b) {
    size_t len = 1;
    for (int i = 1; i < argc; i++)
        len += strlen(argv[i]) + 1;
    char *out = malloc(len), *p = out;
    for (int i = 1; out && i < argc; i++) {
        if (api_in(a, argv[i]) || api_in(b, argv[i])) {
            i += strchr(argv[i], '=') == NULL; /* its value, as a separate word */
            continue;
        }
        size_t n = strlen(argv[i]);
        memcpy(p, argv[i], n);
        p += n, *p++ = '\n';
    }
    if (out)
        *p = '\0';
    return out;
}

/* What a change of flags from (an, a) to (bn, b) makes the next frame redo:
 * the same words but for frame flags, a frame; but for frame and data
 * flags, a reload; else a new plan. */
static api_redo api_change(int an, char **a, int bn, char **b) {
    char *x = api_words_without(an, a, frame_flags, NULL);
    char *y = api_words_without(bn, b, frame_flags, NULL);
    char *u = api_words_without(an, a, frame_flags, data_flags);
    char *v = api_words_without(bn, b, frame_flags, data_flags);
    api_redo r = !x || !y || !u || !v ? API_REPLAN
                 : !strcmp(x, y)      ? API_FRAME
                 : !strcmp(u, v)      ? API_RELOAD
                                      : API_REPLAN;
    free(x), free(y), free(u), free(v);
    return r;
}

static int api_parse(ivr_session *s, int argc, const char *const *argv, ivr_options *opt) {
    char **w =
        argc > 0 && argv ? api_copy_words(argc, argv) : api_copy_words(1, (const char *[]){"ivr"});
    int n = argc > 0 && argv ? argc : 1;
    if (!w)
        return api_fail(s, "out of memory for the flags");
    if (options_parse_library(n, w, opt, &s->err)) {
        api_free_words(w, n);
        return -1;
    }
    api_redo change = s->words ? api_change(s->nwords, s->words, n, w) : API_REPLAN;
    if (change > s->redo)
        s->redo = change;
    api_free_words(s->words, s->nwords);
    s->words = w, s->nwords = n;
    return 0;
}

/* ---- the session ---- */

int ivr_api_version(void) {
    return IVR_API_VERSION;
}

int ivr_create(MPI_Comm comm, int argc, const char *const *argv, ivr_session **out) {
    ivr_session *s = *out = calloc(1, sizeof *s);
    if (!s)
        return IVR_ERROR;
    ivr_run *run = &s->run;
    MPI_Comm_dup(comm, &run->team.comm);
    MPI_Comm_rank(run->team.comm, &run->team.rank);
    MPI_Comm_size(run->team.comm, &run->team.ranks);
    run->team.message = s->message; /* agreed failures kept, never printed */
    run->frame.comm = run->team.comm;
    run->frame.peers = MPI_COMM_NULL;
    run->frame.pattern_axis = -1;
    node_share share = node_share_cores(run->team.comm); /* PoCL's threads, before the device */
    run->team.rank_on_node = share.rank_on_node;
    int failed = api_parse(s, argc, argv, &run->opt) != 0;
    s->redo = API_REPLAN;
    return api_agree(s, failed);
}

int ivr_set_options(ivr_session *s, int argc, const char *const *argv) {
    ivr_options next;
    int failed = api_parse(s, argc, argv, &next) != 0;
    if (!failed) {
        options_free(&s->run.opt);
        s->run.opt = next;
    }
    return api_agree(s, failed);
}

int ivr_set_grid(ivr_session *s, const int dims[3], ivr_type type, const double spacing[3],
                 const double origin[3]) {
    static const double unit[3] = {1, 1, 1}, zero[3] = {0, 0, 0};
    ivr_memory_block keep = s->grid.block;
    int failed = memory_grid_info(dims, (ivr_voxel_type)type, spacing ? spacing : unit,
                                  origin ? origin : zero, &s->grid, &s->err) != 0;
    s->grid.block = keep;
    s->have_grid = !failed;
    s->redo = API_REPLAN;
    return api_agree(s, failed);
}

int ivr_set_block(ivr_session *s, const int lo[3], const int size[3], const void *data,
                  const ptrdiff_t strides[3]) {
    int failed = 0;
    ivr_memory_block *b = &s->block;
    for (int a = 0; a < 3; a++)
        failed |= size[a] < 0;
    if (failed)
        ivr_fail(&s->err, "ivr_set_block: size %d,%d,%d: sizes cannot be negative", size[0],
                 size[1], size[2]);
    long long elem = 1;
    if (s->have_grid)
        elem = (long long)voxel_type_size(s->grid.type);
    long long packed[3] = {elem, elem * size[0], elem * size[0] * size[1]};
    for (int a = 0; a < 3 && !failed; a++) {
        b->box.lo[a] = lo[a];
        b->box.hi[a] = lo[a] + size[a];
        b->stride[a] = strides ? (long long)strides[a] : packed[a];
    }
    if (!failed && !data && size[0] * (long long)size[1] * size[2] > 0)
        failed = ivr_fail(&s->err, "ivr_set_block: a block of voxels needs its data") != 0;
    b->data = data;
    s->have_block = !failed;
    if (s->redo < API_RELOAD)
        s->redo = API_RELOAD;
    return api_agree(s, failed);
}

int ivr_data_changed(ivr_session *s) {
    if (s->redo < API_RELOAD)
        s->redo = API_RELOAD;
    return api_agree(s, 0);
}

/* ---- the stages ---- */

/* The caller's grid and blocks: every rank's grid the same, the blocks a
 * tiling of it. The same verdict on every rank. */
/* The grid's description as one rank gave it, the last value whether the
 * rank gave its block: dims, type, spacing, origin, have_block. */
#define API_GRID_VALUES 11

static int api_check_blocks(ivr_session *s) {
    ivr_team *t = &s->run.team;
    const ivr_volume_info *gr = &s->grid;
    double g[2 * API_GRID_VALUES], m[2 * API_GRID_VALUES];
    for (int a = 0; a < 3; a++) {
        g[a] = gr->dims[a];
        g[4 + a] = gr->spacing[a];
        g[7 + a] = gr->origin[a];
    }
    g[3] = gr->type, g[10] = s->have_block;
    for (int k = 0; k < API_GRID_VALUES; k++) /* the minimum and, negated, the maximum */
        g[API_GRID_VALUES + k] = -g[k];
    MPI_Allreduce(g, m, 2 * API_GRID_VALUES, MPI_DOUBLE, MPI_MIN, t->comm);
    if (m[10] == 0)
        return api_fail(s, "ivr_render: a rank has not called ivr_set_block (a rank that holds "
                           "nothing passes size 0,0,0)");
    for (int k = 0; k < API_GRID_VALUES; k++)
        if (m[k] != -m[API_GRID_VALUES + k])
            return api_fail(s, "ivr_render: the ranks disagree about the grid (ivr_set_grid's "
                               "dims, type, spacing or origin)");
    ivr_box3i *boxes = malloc(sizeof *boxes * (size_t)t->ranks);
    int ok = boxes != NULL, all = 0;
    MPI_Allreduce(&ok, &all, 1, MPI_INT, MPI_MIN, t->comm);
    if (!all) {
        free(boxes);
        return api_fail(s, "out of memory for the blocks' check");
    }
    MPI_Allgather(&s->block.box, 6, MPI_INT, boxes, 6, MPI_INT, t->comm);
    int rc = memory_blocks_check(gr->dims, boxes, t->ranks, &s->err);
    free(boxes);
    return rc;
}

/* The volume's header: the file's, or the caller's grid with this rank's
 * block. Agreed. */
static int api_source(ivr_session *s) {
    ivr_run *run = &s->run;
    ivr_volume_info *info = &run->source.info;
    int failed = 0;
    if (run->opt.volume)
        failed = volume_read_header_as(run->opt.volume, &run->opt.request, info, &s->err) != 0;
    else if (!s->have_grid)
        failed = api_fail(s, "ivr_render: no data: call ivr_set_grid and ivr_set_block (or "
                             "give a volume file among the flags)");
    else if (api_check_blocks(s) == 0) {
        *info = s->grid;
        info->block = s->block;
    } else
        failed = 1;
    return api_agree(s, failed);
}

/* Everything the stages built, but the device. */
static void api_release_stages(ivr_run *run) {
    ivr_release_contexts(&run->frame);
    if (run->frame.peers != MPI_COMM_NULL)
        MPI_Comm_free(&run->frame.peers);
    render_destroy(run->renderer.render);
    run->renderer.render = NULL;
    tf_table_free(&run->renderer.table);
    filter_free(&run->loaded.filter);
    free(run->loaded.voxels);
    run->loaded.voxels = NULL;
}

/* The range and the load (the redistribution of the blocks), timed. */
static int api_load(ivr_session *s, ivr_loaded *into) {
    ivr_run *run = &s->run;
    double t0 = ivr_now();
    int rc = api_agree(s, ivr_scan_range(&run->opt, &run->team, &run->source, &s->err) != 0) ||
             api_agree(s, ivr_load(&run->opt, &run->team, &run->source, &run->plan, into,
                                   &run->stats, &s->err) != 0);
    s->load_s += ivr_now() - t0;
    return rc ? IVR_ERROR : IVR_OK;
}

/* The plan, the device, the memory check, the range, the load and the
 * upload: the batch program's stages, each agreed. */
static int api_set_up(ivr_session *s) {
    ivr_run *run = &s->run;
    ivr_team *team = &run->team;
    ivr_renderer *r = &run->renderer;
    ivr_err *err = &s->err;
    api_release_stages(run);
    s->set_up = 0;
    if (api_source(s) ||
        api_agree(s, ivr_make_layout(&run->opt, &run->source.info, team, &run->plan, err) != 0))
        return IVR_ERROR;
    MPI_Comm_split(team->comm, run->plan.local, run->plan.group, &run->frame.peers);
    if (!r->dev_open && api_agree(s, ivr_open_device(&run->opt, &run->source.info,
                                                     &run->plan.member, team, r, err) != 0))
        return IVR_ERROR;
    r->dev.build_report = 0; /* the library prints nothing */
    memory_request mem = ivr_memory_request(run, &run->plan.lay, 0);
    if (api_agree(s, ivr_check_memory(&run->opt, &mem, team, &run->stats.memory, &r->gradient_limit,
                                      err) != 0) ||
        api_load(s, &run->loaded) ||
        api_agree(s, ivr_prepare_device(&run->opt, &run->source, &run->plan, &run->loaded, r,
                                        &run->stats, err) != 0))
        return IVR_ERROR;
    s->set_up = 1;
    return IVR_OK;
}

/* New values (or a new transfer function) under the same plan: the table
 * and the voxels `next` holds, handed to the kept kernels; the old voxels
 * go once the renderer reads the new. On failure next is freed. */
static int api_install(ivr_run *run, ivr_loaded *next, ivr_err *err) {
    ivr_renderer *r = &run->renderer;
    render_times times = {0};
    tf_function *tf = ivr_load_tf(&run->opt, &run->source, err);
    int rc = !tf ||
             ivr_build_table(&run->opt, &run->source.info, run->plan.step, tf, &r->table, err) ||
             render_set_volume(r->render, &next->rbrick, NULL, NULL, &r->table, &times, err) ||
             render_set_tf(r->render, &r->table, &times, err);
    free(tf);
    if (rc) {
        filter_free(&next->filter);
        free(next->voxels);
        return -1;
    }
    filter_free(&run->loaded.filter);
    free(run->loaded.voxels);
    run->loaded = *next;
    if (!render_uses_host_voxels(r->render)) {
        free(run->loaded.voxels);
        run->loaded.voxels = NULL;
    }
    run->stats.seconds[STAGE_UPLOAD] += times.upload;
    return 0;
}

/* The blocks (which may have moved) or the file read again, under the
 * kept plan and kernels. */
static int api_reload(ivr_session *s) {
    ivr_run *run = &s->run;
    ivr_loaded next = {0};
    if ((!run->opt.volume && api_source(s)) || api_load(s, &next))
        return IVR_ERROR;
    return api_agree(s, api_install(run, &next, &s->err) != 0);
}

static int api_frame(ivr_session *s, const char *path) {
    ivr_run *run = &s->run;
    ivr_camera cam;
    int failed = camera_setup(&run->opt.camera, run->plan.world_lo, run->plan.world_hi,
                              run->opt.width, run->opt.height, &cam, &s->err) != 0;
    if (api_agree(s, failed))
        return IVR_ERROR;
    return api_settle(s, ivr_frame(&run->team, &run->opt, &run->plan, &run->renderer, &run->frame,
                                   &run->stats, &cam, path, &s->err)); /* agreed inside */
}

int ivr_render(ivr_session *s, const char *path) {
    double t0 = ivr_now();
    s->framed = 0, s->load_s = 0;
    int rc = IVR_OK;
    if (!s->set_up || s->redo == API_REPLAN)
        rc = api_set_up(s);
    else if (s->redo == API_RELOAD)
        rc = api_reload(s);
    if (rc == IVR_OK)
        s->redo = API_FRAME;
    if (rc == IVR_OK)
        rc = api_frame(s, path);
    s->framed = rc == IVR_OK;
    s->total_s = ivr_now() - t0;
    return rc;
}

/* ---- what a caller reads ---- */

/* The blocks a rank should hold to hand over cheaply: its group's owned
 * voxels (the brick's cells, and the grid's last voxel where the brick
 * reaches it: the groups' boxes tile the grid), cut along its longest
 * axis into one slab per member. */
static void api_wanted(const ivr_plan_state *plan, const int dims[3], int lo[3], int size[3]) {
    const ivr_brick *b = &plan->brick;
    int hi[3], axis = 0;
    for (int a = 0; a < 3; a++) {
        lo[a] = b->cell_lo[a];
        hi[a] = b->cell_hi[a] == dims[a] - 1 ? dims[a] : b->cell_hi[a];
        if (hi[a] - lo[a] > hi[axis] - lo[axis])
            axis = a;
    }
    long long n = hi[axis] - lo[axis], m = plan->lay.members, l = plan->local;
    int first = lo[axis];
    lo[axis] = first + (int)(n * l / m);
    hi[axis] = first + (int)(n * (l + 1) / m);
    for (int a = 0; a < 3; a++)
        size[a] = hi[a] - lo[a];
}

int ivr_wanted_block(ivr_session *s, int lo[3], int size[3]) {
    ivr_run *run = &s->run;
    memset(lo, 0, 3 * sizeof *lo);
    memset(size, 0, 3 * sizeof *size);
    int failed = 0;
    ivr_volume_info info;
    if (run->opt.volume)
        failed = volume_read_header_as(run->opt.volume, &run->opt.request, &info, &s->err) != 0;
    else if (!s->have_grid)
        failed = api_fail(s, "ivr_wanted_block: call ivr_set_grid first");
    else
        info = s->grid;
    ivr_plan_state plan;
    if (!failed)
        failed = ivr_make_layout(&run->opt, &info, &run->team, &plan, &s->err) != 0;
    if (!failed)
        api_wanted(&plan, info.dims, lo, size);
    return api_agree(s, failed);
}

const uint8_t *ivr_image(const ivr_session *s, int *width, int *height) {
    int ok = s && s->framed && s->run.team.rank == 0;
    if (width)
        *width = ok ? s->run.opt.width : 0;
    if (height)
        *height = ok ? s->run.opt.height : 0;
    return ok ? s->run.frame.gath.screen : NULL;
}

void ivr_timings(const ivr_session *s, double *total, double *load) {
    if (total)
        *total = s ? s->total_s : 0;
    if (load)
        *load = s ? s->load_s : 0;
}

const char *ivr_error(const ivr_session *s) {
    return s ? s->message : "out of memory for the session";
}

void ivr_destroy(ivr_session *s) {
    if (!s)
        return;
    ivr_run *run = &s->run;
    api_release_stages(run);
    if (run->renderer.dev_open)
        device_close(&run->renderer.dev);
    options_free(&run->opt);
    if (run->frame.rgba_own)
        free(run->frame.rgba);
    MPI_Comm_free(&run->team.comm);
    api_free_words(s->words, s->nwords);
    free(s);
}
