#!/usr/bin/python3
"""Gray-Scott reaction-diffusion in 3-D on any number of MPI ranks, rendered
in situ by ivr every K steps (docs/library.md: Python).

    mpirun -np 6 python3 examples/python/gray_scott.py --n 96 --steps 400 --every 50

The grid is split over a 3-D Cartesian grid of ranks (MPI.Compute_dims: 6
ranks are 3 x 2 x 1), each rank holding its block of u and v with one ghost
layer, exchanged with its six neighbours every step (periodic boundaries).
Every K steps the interior of v (a view, no copy) is handed to ivr, which
writes OUT/frame_STEP.png; rank 0 prints each frame's render time and its
share of the time since the last frame. The values depend only on the
global position, never on the decomposition, so every rank count gives the
same field. --dump FILE.nrrd gathers the last rendered v on rank 0 and writes
it as NRRD, for a post hoc `ivr FILE.nrrd` with the same flags.

The package: PYTHONPATH=python (in the source tree) or `make python`."""

import argparse
import os
import sys
import time

import numpy as np
from mpi4py import MPI

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "python"))
import ivr  # noqa: E402  (after the source tree's python/ joined the path)

# Diffusion rates (Du, Dv <= 1/6 keeps the explicit 7-point step stable),
# feed and kill rates (a pattern of spreading spots), time step.
DU, DV, FEED, KILL, DT = 0.16, 0.08, 0.035, 0.065, 1.0


def arguments():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n", type=int, default=48, help="grid edge, voxels (default 48)")
    p.add_argument("--steps", type=int, default=20, help="time steps (default 20)")
    p.add_argument("--every", type=int, default=10, help="render every K steps (default 10)")
    p.add_argument("--out", default="gray-scott", help="folder of the frames (default gray-scott)")
    p.add_argument("--size", default="256x256", help="image WxH (default 256x256)")
    p.add_argument("--view", default="30,20", help="camera azimuth,elevation (default 30,20)")
    p.add_argument("--tf", default="hot", help="transfer function (default hot)")
    p.add_argument("--interleave", type=int, default=0, help="ivr's -i (default 0)")
    p.add_argument("--dump", help="write the last rendered v as this NRRD (rank 0)")
    return p.parse_args()


class Block:
    """This rank's block of the grid on the Cartesian communicator, (z, y, x)."""

    def __init__(self, comm, n):
        self.cart = comm.Create_cart(MPI.Compute_dims(comm.size, 3), periods=[True] * 3)
        coords, dims = self.cart.Get_coords(self.cart.rank), self.cart.dims
        self.lo = tuple(n * c // d for c, d in zip(coords, dims))
        self.shape = tuple(n * (c + 1) // d - lo for c, d, lo in zip(coords, dims, self.lo))
        self.n = n

    def field(self):
        """u and v with one ghost layer: u = 1, v = 0, but a seeded cube in
        the middle and ripples that depend on the global index only."""
        z, y, x = np.meshgrid(*(np.arange(lo, lo + s) for lo, s in zip(self.lo, self.shape)), indexing="ij")
        n = self.n
        seed = (abs(z - n // 2) < n // 8) & (abs(y - n // 2) < n // 8) & (abs(x - n // 3) < n // 8)
        seed |= (abs(z - n // 3) < n // 10) & (abs(y - 2 * n // 3) < n // 10) & (abs(x - 2 * n // 3) < n // 10)
        ripple = 0.02 * np.sin(0.9 * x + 1.3 * y + 1.7 * z)
        u = np.ones([s + 2 for s in self.shape], np.float32)
        v = np.zeros_like(u)
        inner = (slice(1, -1),) * 3
        u[inner] = np.where(seed, 0.5, 1.0) + ripple
        v[inner] = np.where(seed, 0.25, 0.0) + np.abs(ripple)
        return u, v

    def exchange(self, a):
        """Fills a's ghost layers from the neighbours' faces, one axis after
        the other (the later axes carry the earlier ones' ghosts: edges and
        corners are right too, though the 7-point stencil needs faces only)."""
        for axis in range(3):
            lower, upper = self.cart.Shift(axis, 1)
            for send, recv, dest, src in ((-2, 0, upper, lower), (1, -1, lower, upper)):
                out = np.ascontiguousarray(np.take(a, send, axis=axis))
                into = np.empty_like(out)
                self.cart.Sendrecv(out, dest=dest, recvbuf=into, source=src)
                index = [slice(None)] * 3
                index[axis] = recv
                a[tuple(index)] = into


def laplacian(a):
    c = a[1:-1, 1:-1, 1:-1]
    return (
        a[:-2, 1:-1, 1:-1] + a[2:, 1:-1, 1:-1] + a[1:-1, :-2, 1:-1] + a[1:-1, 2:, 1:-1]
        + a[1:-1, 1:-1, :-2] + a[1:-1, 1:-1, 2:] - 6 * c
    )


def step(block, u, v):
    block.exchange(u)
    block.exchange(v)
    uc, vc = u[1:-1, 1:-1, 1:-1], v[1:-1, 1:-1, 1:-1]
    uvv = uc * vc * vc
    du = DU * laplacian(u) - uvv + FEED * (1 - uc)
    dv = DV * laplacian(v) + uvv - (FEED + KILL) * vc
    uc += np.float32(DT) * du
    vc += np.float32(DT) * dv


def gather(block, interior):
    """The whole field on rank 0 (None elsewhere), from every rank's block."""
    parts = block.cart.gather((block.lo, np.ascontiguousarray(interior)))
    if parts is None:
        return None
    whole = np.empty((block.n,) * 3, interior.dtype)
    for lo, part in parts:
        whole[tuple(slice(o, o + s) for o, s in zip(lo, part.shape))] = part
    return whole


def main():
    args = arguments()
    comm = MPI.COMM_WORLD
    block = Block(comm, args.n)
    u, v = block.field()
    if comm.rank == 0:
        os.makedirs(args.out, exist_ok=True)
        print(f"gray-scott: {args.n}^3 on {comm.size} ranks as {' x '.join(map(str, block.cart.dims))} blocks")
    flags = dict(size=args.size, view=args.view, tf=args.tf, interleave=args.interleave)
    render_total = sim_total = 0.0
    with ivr.Renderer(block.cart, (args.n,) * 3, dtype=np.float32, **flags) as r:
        t_last = time.perf_counter()
        for s in range(1, args.steps + 1):
            t0 = time.perf_counter()
            step(block, u, v)
            sim_total += time.perf_counter() - t0
            if s % args.every and s != args.steps:
                continue
            t0 = time.perf_counter()
            r.render(v[1:-1, 1:-1, 1:-1], origin=block.lo, path=os.path.join(args.out, f"frame_{s:04d}.png"))
            t1 = time.perf_counter()
            render_total += t1 - t0
            since = comm.reduce(t1 - t_last, op=MPI.MAX)
            took = comm.reduce(t1 - t0, op=MPI.MAX)
            if comm.rank == 0:
                print(f"step {s}: render {took:.3f} s, {100 * took / since:.0f} % of the {since:.3f} s since the last frame")
            t_last = t1
    if args.dump:
        whole = gather(block, v[1:-1, 1:-1, 1:-1])
        if whole is not None:
            ivr.write_nrrd(args.dump, whole)
    share = comm.reduce(render_total / max(render_total + sim_total, 1e-12), op=MPI.MAX)
    if comm.rank == 0:
        print(f"render share of the run (slowest rank): {100 * share:.0f} %")


if __name__ == "__main__":
    main()
