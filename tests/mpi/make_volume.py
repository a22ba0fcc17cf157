#!/usr/bin/env python3
"""Writes a deterministic test volume as raw NRRD: a hollow shell, a dense
off-centre blob and fine ripples, so that every brick and every view has
structure.

usage: make_volume.py OUT.nrrd NX NY NZ [SX SY SZ] [--type uint8|uint16|float]
                      [--outlier V] [--scene plate]

--type uint16 scales the values by 200 and float by 0.37 (plus a small
offset), so 16-bit and float volumes keep the same picture with other
numbers; --outlier V sets three isolated voxels to V (what real scans have
and what the value range must not lose to filtering). --scene plate draws
instead what member-lattice filters must keep: a one-voxel-thin opaque plate
(255) at the odd plane x = NX/2 - 1, off the even lattice, a thin plate (200)
at y = NY/3 and a soft ball (120 at its centre)."""
import math
import os
import struct
import sys

args = sys.argv[1:]
kind, outlier = "uint8", None
if "--type" in args:
    k = args.index("--type")
    kind = args[k + 1]
    del args[k : k + 2]
scene = "default"
if "--scene" in args:
    k = args.index("--scene")
    scene = args[k + 1]
    del args[k : k + 2]
if "--outlier" in args:
    k = args.index("--outlier")
    outlier = float(args[k + 1])
    del args[k : k + 2]
out, nx, ny, nz = args[0], int(args[1]), int(args[2]), int(args[3])
sp = [float(v) for v in args[4:7]] if len(args) >= 7 else [1.0, 1.0, 1.0]
values = []


def plate_value(x, y, z):
    if x == nx // 2 - 1:
        return 255
    if y == ny // 3:
        return 200
    r = math.sqrt((x - 0.7 * nx) ** 2 + (y - 0.65 * ny) ** 2 + (z - 0.5 * nz) ** 2) / nx
    return int(120 * math.exp(-((r / 0.15) ** 2)))


for z in range(nz if scene == "plate" else 0):
    for y in range(ny):
        for x in range(nx):
            values.append(plate_value(x, y, z))
for z in range(nz if scene != "plate" else 0):
    dz = (z - (nz - 1) / 2) / (0.45 * nz)
    for y in range(ny):
        dy = (y - (ny - 1) / 2) / (0.45 * ny)
        for x in range(nx):
            dx = (x - (nx - 1) / 2) / (0.45 * nx)
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            v = 230 * math.exp(-((r - 0.75) / 0.12) ** 2)
            v += 250 * math.exp(-((dx - 0.3) ** 2 + (dy + 0.2) ** 2 + dz * dz) / 0.05)
            v += 40 * (1 + math.sin(x * 0.9) * math.sin(y * 0.7) * math.sin(z * 0.8)) * (r < 0.6)
            values.append(max(0, min(255, int(v))))
if kind == "uint16":
    values = [v * 200 for v in values]
elif kind == "float":
    values = [v * 0.37 - 3.0 for v in values]
if outlier is not None:
    for x, y, z in ((nx // 3, ny // 2, nz // 2), (nx - 2, 1, nz // 4), (1, ny - 3, nz - 2)):
        values[(z * ny + y) * nx + x] = outlier
code = {"uint8": "B", "uint16": "<H", "float": "<f"}[kind]
if kind == "uint8":
    data = bytes(values)
else:
    data = b"".join(struct.pack(code, int(v) if kind == "uint16" else v) for v in values)
with open(out + ".tmp", "wb") as f:
    f.write(b"NRRD0004\ntype: %s\ndimension: 3\n" % kind.encode())
    f.write(b"sizes: %d %d %d\nspacings: %g %g %g\n" % (nx, ny, nz, *sp))
    if kind != "uint8":
        f.write(b"endian: little\n")
    f.write(b"encoding: raw\n\n")
    f.write(data)
os.replace(out + ".tmp", out)
