"""Volumes for tests/mpi/first_look.sh (no numpy: the MPI tests run on
whatever python3 is first on PATH), and the measure of its images.

  first_look_volume.py mri OUT.nrrd   48^3 uint16, an MRI-like head: a zero
        background with noise 0..24 (60 % of the voxels), brain at 280..460
        (grey matter outside, white matter inside), a bright scalp shell
        (1300..1500) and five voxels of 4000
  first_look_volume.py ct OUT.nrrd    48^3 int16, a CT-like body: air at
        -1000 +- 24 around an elliptic cylinder of soft tissue (20..60 HU)
        holding a bone ring (1000..1400)
  first_look_volume.py look PNG       "LIT MEAN": the share of pixels whose
        brightest channel exceeds 10 (of 255), and their mean brightness
        (the mean of that channel, 0..1)
"""
import math
import struct
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "lib"))
from png_pixels import rgb_rows  # noqa: E402

N = 48


def noise(v, span):
    return (v * 2654435761 >> 7) % (span + 1)


def write(path, kind, values):
    fmt = {"uint16": "H", "int16": "h"}[kind]
    head = ("NRRD0004\ntype: %s\ndimension: 3\nsizes: %d %d %d\nencoding: raw\n"
            "endian: little\n\n" % (kind, N, N, N))
    with open(path, "wb") as f:
        f.write(head.encode())
        f.write(struct.pack("<%d%s" % (len(values), fmt), *values))


def mri(path):
    values = []
    c = (N - 1) / 2
    for z in range(N):
        for y in range(N):
            for x in range(N):
                v = x + N * (y + N * z)
                r = math.sqrt(((x - c) / 19) ** 2 + ((y - c) / 21) ** 2 + ((z - c) / 18) ** 2)
                if r > 1:
                    t = noise(v, 24)
                elif r > 0.93:
                    t = 1300 + noise(v, 200)  # scalp fat
                elif r > 0.86:
                    t = 60 + noise(v, 40)  # skull: dark in T1
                else:
                    t = 280 + (180 if r < 0.5 else 0) + noise(v, 30)  # grey, white matter
                values.append(t)
    for k in range(5):
        values[(k * 9973 + 1234) % len(values)] = 4000
    write(path, "uint16", values)


def ct(path):
    values = []
    c = (N - 1) / 2
    for z in range(N):
        for y in range(N):
            for x in range(N):
                v = x + N * (y + N * z)
                r = math.sqrt(((x - c) / 21) ** 2 + ((y - c) / 15) ** 2)
                if r > 1 or z < 3 or z > N - 4:
                    t = -1024 + noise(v, 48)  # air
                elif 0.55 < r < 0.7:
                    t = 1000 + noise(v, 400)  # bone
                else:
                    t = 20 + noise(v, 40)  # soft tissue
                values.append(t)
    write(path, "int16", values)


def look(path):
    w, h, rows = rgb_rows(path)
    lit = [max(px) for row in rows for px in row if max(px) > 10]
    print("%.4f %.4f" % (len(lit) / (w * h), sum(lit) / 255 / len(lit) if lit else 0))

if __name__ == "__main__":
    {"mri": lambda: mri(sys.argv[2]), "ct": lambda: ct(sys.argv[2]),
     "look": lambda: look(sys.argv[2])}[sys.argv[1]]()
