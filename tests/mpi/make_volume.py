#!/usr/bin/env python3
"""Writes a deterministic test volume as raw NRRD: a hollow shell, a dense
off-centre blob and fine ripples, so that every brick and every view has
structure. usage: make_volume.py OUT.nrrd NX NY NZ [SX SY SZ]"""
import math
import sys

out, nx, ny, nz = sys.argv[1], int(sys.argv[2]), int(sys.argv[3]), int(sys.argv[4])
sp = [float(v) for v in sys.argv[5:8]] if len(sys.argv) >= 8 else [1.0, 1.0, 1.0]
data = bytearray(nx * ny * nz)
i = 0
for z in range(nz):
    dz = (z - (nz - 1) / 2) / (0.45 * nz)
    for y in range(ny):
        dy = (y - (ny - 1) / 2) / (0.45 * ny)
        for x in range(nx):
            dx = (x - (nx - 1) / 2) / (0.45 * nx)
            r = math.sqrt(dx * dx + dy * dy + dz * dz)
            v = 230 * math.exp(-((r - 0.75) / 0.12) ** 2)
            v += 250 * math.exp(-((dx - 0.3) ** 2 + (dy + 0.2) ** 2 + dz * dz) / 0.05)
            v += 40 * (1 + math.sin(x * 0.9) * math.sin(y * 0.7) * math.sin(z * 0.8)) * (r < 0.6)
            data[i] = max(0, min(255, int(v)))
            i += 1
with open(out + ".tmp", "wb") as f:
    f.write(b"NRRD0004\ntype: uint8\ndimension: 3\n")
    f.write(b"sizes: %d %d %d\nspacings: %g %g %g\nencoding: raw\n\n" % (nx, ny, nz, *sp))
    f.write(data)
import os
os.replace(out + ".tmp", out)
