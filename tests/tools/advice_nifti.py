"""A 4-D oblique NIfTI-1 file (gzip) for tests/tools/advice.sh: 16x12x10
voxels x 3 volumes of float32, the sform rotated 20 degrees about z (qform
unset), values a smooth blob that differs per volume; with --plain a 3-D
axis-aligned one (what dcm2niix would write for a plain series).

  advice_nifti.py OUT.nii.gz [--plain]
"""
import gzip
import math
import struct
import sys

plain = "--plain" in sys.argv
nx, ny, nz, nt = 16, 12, 10, 1 if plain else 3
h = bytearray(352)
struct.pack_into("<i", h, 0, 348)
struct.pack_into("<8h", h, 40, 3 if plain else 4, nx, ny, nz, nt, 1, 1, 1)
struct.pack_into("<hh", h, 70, 16, 32)  # datatype float32, bitpix
struct.pack_into("<8f", h, 76, 1, 2, 2, 2, 1, 1, 1, 1)
struct.pack_into("<f", h, 108, 352)  # vox_offset
struct.pack_into("<f", h, 112, 1)  # scl_slope
struct.pack_into("<hh", h, 252, 0, 1)  # qform_code 0, sform_code 1
a = math.radians(0 if plain else 20)
c, s = math.cos(a), math.sin(a)
rows = [(2 * c, -2 * s, 0, -10), (2 * s, 2 * c, 0, -8), (0, 0, 2, -9)]
for r, row in enumerate(rows):
    struct.pack_into("<4f", h, 280 + 16 * r, *row)
h[344:348] = b"n+1\0"
vals = []
for t in range(nt):
    for z in range(nz):
        for y in range(ny):
            for x in range(nx):
                d2 = (x - 7.5) ** 2 + (y - 5.5) ** 2 + (z - 4.5) ** 2
                vals.append(100.0 * math.exp(-d2 / (18.0 + 6 * t)))
with gzip.open(sys.argv[1], "wb") as f:
    f.write(bytes(h) + struct.pack("<%df" % len(vals), *vals))
