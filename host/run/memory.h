/* The memory model (docs/design.md: Memory; docs/memory.md): the
 * bytes one rank allocates, part by part, from the header, the layout and
 * the options alone, before anything is allocated. Each part comes from
 * the module that owns the buffers (load_model, load_range_bytes,
 * render_brick_bytes, gradient_bytes, render_table_bytes, render_frame_bytes,
 * tf_table_bytes, filter_table_bytes, composite_buffer_bytes,
 * gather_buffer_bytes), computed by the same code that sizes them; two
 * parts are allowances for memory that ivr does not allocate itself: the
 * MPI-IO library's during a collective read (load_model) and the
 * runtimes' (Open MPI, PoCL), measured.
 *
 * The parts are held in three phases, one after the other: the value-range
 * scan; the load (volume + load staging + MPI-IO); the frames (volume +
 * grid + packed gradients + table + images + compositing + gather; with a time series also
 * the next step's volume, staging, MPI-IO and grid, which the reader
 * thread loads meanwhile). A rank's peak is the runtime allowance plus its
 * largest phase. --mem-limit refuses, on every rank together and before
 * the scan or the load allocates, a run in which some rank's peak would
 * exceed the limit. */
#ifndef IVR_MEMORY_H
#define IVR_MEMORY_H

#include <mpi.h>
#include <stddef.h>
#include <stdint.h>

#include "composite/composite.h"
#include "base/error.h"
#include "output/gather.h"
#include "plan/layout.h"
#include "input/range.h"
#include "render/render.h"
#include "input/volume.h"

typedef enum {
    MEMORY_VOLUME,    /* the member's held voxels */
    MEMORY_LOAD,      /* load staging: slab, filter work space, accumulators, exchange buffer */
    MEMORY_MPI_IO,    /* allowance: the MPI-IO library during one collective read */
    MEMORY_RANGE,     /* the value-range scan of 16-bit and float data */
    MEMORY_GRID,      /* the empty-space grid and its scan */
    MEMORY_GRADIENTS, /* --gradients packed: a shaded 8-bit brick's packed gradients */
    MEMORY_TABLE,     /* the transfer-function table, its device copy, the filter's tables */
    MEMORY_IMAGES,    /* the device image and the sample counts */
    MEMORY_COMPOSITE, /* the partial image's memory file, compositing's buffers and messages */
    MEMORY_GATHER,    /* the gather buffers (rank 0: every tile and both screens) */
    MEMORY_RUNTIME,   /* allowance: Open MPI and the OpenCL runtime's own memory */
    MEMORY_PARTS
} memory_part;

typedef enum { MEMORY_SCAN, MEMORY_LOADING, MEMORY_FRAMES, MEMORY_PHASES } memory_phase;

typedef struct {
    uint64_t part[MEMORY_PARTS];
    uint64_t phase[MEMORY_PHASES]; /* the parts each phase holds at once */
    uint64_t peak;                 /* the runtime allowance plus the largest phase */
} memory_model;

/* What the model needs besides the rank: the run's header, layout and
 * options. */
typedef struct {
    const ivr_volume_info *info;
    const ivr_layout *lay;
    /* lay's compositing rounds (composite_schedule_of), or NULL: the model
     * plans them itself, once per call of memory_model_rank */
    const composite_schedule *schedule;
    int filter; /* --filter (filter.h: filter_kind) */
    const range_request *range;
    int composite;     /* --composite (composite_strategy) */
    int series;        /* 1: a time series (a reader thread loads the next step) */
    int gradients;     /* 1: frames may be shaded with packed gradients (--gradients packed) */
    int preintegrated; /* 1: --classification preintegrated (render_preint_bytes) */
} memory_request;

/* The runtime allowance: the private memory that Open MPI (with its MPI-IO
 * components) and PoCL hold in a run of a 16^3 volume at 64x64, measured
 * at 21 to 24 MB on 1 to 8 ranks and 1 to 16 PoCL threads, with a margin.
 * The runtimes' code (about 76 MB of shared libraries, mostly LLVM) is
 * file-backed, shared by every rank of a node and not counted. */
#define MEMORY_RUNTIME_BYTES ((uint64_t)32 << 20)

/* Call before MPI_Init: buffers of 128 KiB and more get their own mapping
 * and go back to the system when freed (glibc otherwise raises that
 * threshold as large blocks are freed, and the heap then keeps what one
 * stage freed, such as the load's slabs, resident for the rest of the run). */
void memory_before_mpi_init(void);

/* The model of rank `rank` of req->lay. Fails (without MPI) only for a
 * request the stages themselves would refuse. */
int memory_model_rank(const memory_request *req, int rank, memory_model *out, ivr_err *err);

/* Collective over comm (the layout's ranks, rank r of comm being rank r of
 * the layout): every rank computes its own model into *mine; when limit >
 * 0 and some rank's peak exceeds it, fails on every rank, the worst rank's
 * message naming its peak and its parts, the limit that would fit every
 * rank and about how many ranks would fit this limit (or that none of those
 * tried would); the others' messages echo it (err->echo). Returns 0 or -1,
 * the same on every rank. */
int memory_check(MPI_Comm comm, const memory_request *req, double limit, memory_model *mine,
                 ivr_err *err);

/* The frame buffers this rank holds now (measured from the contexts, for
 * the statistics beside the model): the renderer's images, compositing's
 * and gathering's buffers; any of them may be NULL or zeroed. */
uint64_t memory_frame_bytes(const render_context *render, const composite_ctx *comp,
                            const gather_ctx *gath);

/* "volume", "load_staging", "mpi_io", "range_scan", "grid", "table",
 * "images", "compositing", "gather", "runtime": the JSON keys. */
const char *memory_part_name(memory_part part);

#endif
