"""The Python layer's checks under `mpirun -np 4` (tests/python/insitu.sh):
the in-situ image of a field, handed over in blocks, equals bit for bit the
post hoc image of the same field written as NRRD and rendered by
ivr.render_file with the same flags; decompositions all on rank 0 (the
others empty), 2 x 2 x 1 blocks with ghost layers (views, no copy), four
z slabs of unequal thickness (one a transposed, non-contiguous view), a
numpy memmap of the NRRD and a chunked h5py dataset, each read in the
blocks wanted_block() names; i = 0 and i = 1. A second camera, values
changed in place and float64 blocks render again on the same renderer. Bad
input (overlapping blocks, a hole, complex, int64 and uint8 blocks for a
float32 grid, a block leaving the grid, a 2-D block, grids that disagree,
an unknown flag, a missing file) raises ivr.Error on every rank with one
message, and the renderer renders again afterwards.

usage: check_insitu.py DIR   (writes DIR/field.nrrd, DIR/flags.txt and the
in-situ frames DIR/insitu_NAME_iI.png for the script to compare with the
ivr program's)"""

import os
import sys
import traceback

import h5py
import numpy as np
from mpi4py import MPI

import ivr

comm = MPI.COMM_WORLD
rank, nranks = comm.rank, comm.size
OUT = sys.argv[1]
SHAPE = (20, 24, 28)  # (z, y, x): no two axes alike, so a swapped axis shows
FLAGS = dict(size=(64, 48), view=(30, 20), tf="hot")
failures = 0


def abort_on_exception(kind, value, tb):
    # One rank's unexpected exception must not leave the others waiting in
    # a collective: the whole job stops, with the traceback.
    traceback.print_exception(kind, value, tb)
    sys.stdout.flush()
    comm.Abort(1)


sys.excepthook = abort_on_exception


def check(ok, what):
    """Counts a failure (rank 0 decides the image checks)."""
    global failures
    if ok:
        if rank == 0:  # the other ranks' passes stay quiet, so the log reads in order
            print(f"ok: {what}", flush=True)
    else:
        failures += 1
        print(f"FAIL: {what}", flush=True)


def field(zc=8):
    """A deterministic float32 field: an off-centre blob (at z = zc), a
    shell around it and ripples."""
    z, y, x = np.meshgrid(*(np.arange(n, dtype=np.float64) for n in SHAPE), indexing="ij")
    r = np.sqrt(((z - zc) / 20) ** 2 + ((y - 14) / 24) ** 2 + ((x - 10) / 28) ** 2)
    shell = np.exp(-(((r - 0.35) / 0.05) ** 2))
    blob = np.exp(-((r / 0.15) ** 2))
    ripple = 0.1 * np.sin(0.7 * x) * np.cos(0.5 * y + 0.3 * z)
    return (shell + 0.8 * blob + ripple + 0.2).astype(np.float32)


def same_on_rank0(img, ref, what):
    if rank == 0:
        ok = img is not None and ref is not None and img.shape == ref.shape and np.array_equal(img, ref)
        diff = "" if ok or img is None or ref is None or img.shape != ref.shape else (
            f" ({np.count_nonzero((img != ref).any(axis=2))} pixels differ)"
        )
        check(ok and ref.any(), what + diff)
    else:
        check(img is None, f"{what}: rank {rank} gets None")


# ---- the decompositions: per rank, (origin, block) of the field ----


def all_on_rank0(f):
    return ((0, 0, 0), f) if rank == 0 else ((0, 0, 0), None)


def blocks_2x2x1(f):
    """x and y halved (unequally: 13 + 15, 11 + 13), z whole; each block a
    view into an array with one ghost layer around it."""
    ys, xs = (0, 11, 24), (0, 13, 28)
    by, bx = divmod(rank, 2)
    lo = (0, ys[by], xs[bx])
    inner = f[:, ys[by] : ys[by + 1], xs[bx] : xs[bx + 1]]
    ghosted = np.full([n + 2 for n in inner.shape], -7.0, inner.dtype)
    ghosted[1:-1, 1:-1, 1:-1] = inner
    return lo, ghosted[1:-1, 1:-1, 1:-1]


def unequal_slabs(f):
    """z slabs 1, 3, 9 and 7 voxels thick; rank 2's a transposed copy seen
    back through a transpose (non-contiguous: x is not the fastest in memory)."""
    cuts = (0, 1, 4, 13, 20)
    slab = f[cuts[rank] : cuts[rank + 1]]
    if rank == 2:
        slab = np.ascontiguousarray(slab.transpose(2, 1, 0)).transpose(2, 1, 0)
        assert not slab.flags.c_contiguous
    return (cuts[rank], 0, 0), slab


DECOMPOSITIONS = {"rank0": all_on_rank0, "blocks": blocks_2x2x1, "slabs": unequal_slabs}


def nrrd_memmap(path):
    """The NRRD's voxels as a read-only memmap (the header ends at the first blank line)."""
    with open(path, "rb") as fh:
        offset = fh.read(4096).index(b"\n\n") + 2
    return np.memmap(path, dtype="<f4", mode="r", offset=offset, shape=SHAPE)


def expect_error(what, render_call, needle=None):
    """render_call must raise ivr.Error on every rank, with the same message
    everywhere (containing needle, when given)."""
    try:
        render_call()
        message = None
    except ivr.Error as e:
        message = str(e)
    messages = comm.allgather(message)
    if rank == 0:
        ok = all(m is not None for m in messages) and len(set(messages)) == 1
        ok = ok and (needle is None or needle in messages[0])
        check(ok, f"{what} refused on every rank: {messages[0] if ok else messages}")


def main():
    assert nranks == 4, "check_insitu.py runs on 4 ranks"
    f = field()
    nrrd = os.path.join(OUT, "field.nrrd")
    h5 = os.path.join(OUT, "field.h5")
    if rank == 0:
        ivr.write_nrrd(nrrd, f)
        with h5py.File(h5, "w") as fh:
            fh.create_dataset("field", data=f, chunks=(5, 8, 7))
        with open(os.path.join(OUT, "flags.txt"), "w") as fh:
            fh.write(" ".join(ivr.flags_to_argv(FLAGS)) + "\n")
    comm.Barrier()

    for i in (0, 1):
        ref = ivr.render_file(nrrd, comm, interleave=i, **FLAGS)
        with ivr.Renderer(comm, SHAPE, dtype=np.float32, interleave=i, **FLAGS) as r:
            for name, decompose in DECOMPOSITIONS.items():
                lo, block = decompose(f)
                img = r.render(block, origin=lo, path=os.path.join(OUT, f"insitu_{name}_i{i}.png"))
                same_on_rank0(img, ref, f"i={i} {name}: in situ == render_file")

            # Post hoc from a memmap: each rank reads only the block it is told.
            lo, shape = r.wanted_block()
            boxes = comm.allgather((lo, shape))
            if rank == 0:
                cover = np.zeros(SHAPE, np.int32)
                for blo, bshape in boxes:
                    cover[tuple(slice(o, o + n) for o, n in zip(blo, bshape))] += 1
                check((cover == 1).all(), f"i={i} wanted blocks {boxes} tile the grid once")
            mm = nrrd_memmap(nrrd)
            img = r.render(mm[tuple(slice(o, o + n) for o, n in zip(lo, shape))], origin=lo,
                           path=os.path.join(OUT, f"insitu_memmap_i{i}.png"))
            same_on_rank0(img, ref, f"i={i} memmap of wanted_block(): in situ == render_file")
            del mm
            # The same from an HDF5 dataset (h5py, serial: each rank opens
            # the file read-only and reads its box alone).
            with h5py.File(h5, "r") as fh:
                box = fh["field"][tuple(slice(o, o + n) for o, n in zip(lo, shape))]
            same_on_rank0(r.render(box, origin=lo), ref, f"i={i} h5py dataset in wanted_block()'s boxes")

            # The same renderer, another camera, then changed values (in place).
            img = r.render(blocks_2x2x1(f)[1], origin=blocks_2x2x1(f)[0], view=(75, -10))
            same_on_rank0(img, ivr.render_file(nrrd, comm, interleave=i, **dict(FLAGS, view=(75, -10))),
                          f"i={i} second camera on the same renderer")
            # Changed values in the same array (as a simulation's step does).
            r.set_flags(view=FLAGS["view"])
            lo, block = unequal_slabs(f)
            block = block.copy()
            same_on_rank0(r.render(block, origin=lo), ref, f"i={i} slabs again after the camera went back")
            g = field(zc=12)  # the blob moved: another picture, not just other numbers
            nrrd2 = os.path.join(OUT, f"field2_i{i}.nrrd")
            if rank == 0:
                ivr.write_nrrd(nrrd2, g)
            comm.Barrier()
            block[...] = g[lo[0] : lo[0] + block.shape[0]]
            img = r.render(block, origin=lo)
            same_on_rank0(img, ivr.render_file(nrrd2, comm, interleave=i, **FLAGS),
                          f"i={i} values changed in place, the same renderer")
            if rank == 0:
                check(not np.array_equal(img, ref), f"i={i} the changed values show in the image")

    # A float64 field is taken, converted to float32 (a copy).
    with ivr.Renderer(comm, SHAPE, dtype=np.float64, **FLAGS) as r:
        lo, block = blocks_2x2x1(f.astype(np.float64))
        assert block.dtype == np.float64
        same_on_rank0(r.render(block, origin=lo), ivr.render_file(nrrd, comm, **FLAGS), "float64 blocks")

    bad_input(f, nrrd)


def bad_input(f, nrrd):
    ref = ivr.render_file(nrrd, comm, **FLAGS)
    with ivr.Renderer(comm, SHAPE, dtype=np.float32, **FLAGS) as r:
        lo, block = unequal_slabs(f)
        whole = np.ascontiguousarray(f)
        expect_error("overlapping blocks (ranks 0 and 1 both the whole grid)",
                     lambda: r.render(whole if rank < 2 else None), "overlap")
        expect_error("a hole (rank 3 holds nothing)", lambda: r.render(block if rank != 3 else None, origin=lo), "hole")
        for dtype, needle in ((np.complex64, "complex64"), (np.int64, "int64"), (np.uint8, "uint8")):
            expect_error(f"a {np.dtype(dtype)} block on rank 2",
                         lambda: r.render(block.astype(dtype) if rank == 2 else block, origin=lo), needle)
        big = np.concatenate([block, block[:1]]) if rank == 3 else block
        expect_error("a block leaving the grid (rank 3 one voxel too thick)",
                     lambda: r.render(big, origin=lo), "leaves the grid")
        expect_error("a 2-D block", lambda: r.render(block[0] if rank == 1 else block, origin=lo), "dimensions")
        same_on_rank0(r.render(block, origin=lo), ref, "the renderer renders again after the refusals")
    lo, block = unequal_slabs(f)
    with ivr.Renderer(comm, SHAPE if rank != 3 else (20, 24, 29), **FLAGS) as r:
        expect_error("grids that disagree (rank 3's x one voxel longer)", lambda: r.render(block, origin=lo))
    expect_error("an unknown flag", lambda: ivr.Renderer(comm, SHAPE, no_such_flag=True), "--no-such-flag")
    expect_error("a missing file", lambda: ivr.render_file(os.path.join(OUT, "missing.nrrd"), comm, **FLAGS),
                 "missing.nrrd")
    expect_error("a 2-D shape on rank 1", lambda: ivr.Renderer(comm, SHAPE[:2] if rank == 1 else SHAPE), "three numbers")
    expect_error("a complex grid", lambda: ivr.Renderer(comm, SHAPE, dtype=np.complex64), "complex64")


main()
total = comm.allreduce(failures)
if rank == 0:
    print(f"check_insitu: {total} failures" if total else "check_insitu: all checks passed", flush=True)
sys.exit(1 if total else 0)
