"""Float volumes with missing voxels for tests/mpi/fill.sh (no numpy: the
MPI tests run on whatever python3 is first on PATH).

  fill_volume.py field OUT.nrrd MARK   40x36x32 values in 180..303, 10 % of
        the voxels MARK (a number, or nan), 3 NaN, 20 outliers of +-1e6;
        prints "lo hi fill nan": the 0.5/99.5 percentiles of the rest as
        ivr-convert --window auto defines them, and the missing counts
  fill_volume.py cube OUT.nrrd MARK    32^3, a cube of 200..300 in the
        middle, every other voxel MARK
  fill_volume.py lit PNG               the fraction of pixels not black
"""
import math
import struct
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "lib"))
from png_pixels import rgb_rows  # noqa: E402
THRESH = 128


def write(path, dims, values):
    head = ("NRRD0004\ntype: float\ndimension: 3\nsizes: %d %d %d\nencoding: raw\n"
            "endian: little\n\n" % dims)
    with open(path, "wb") as f:
        f.write(head.encode())
        f.write(struct.pack("<%df" % len(values), *values))


def mark_value(text):
    return float("nan") if text == "nan" else float(text)


def field(path, mark):
    dims = (40, 36, 32)
    values, kept, fill, nan = [], [], 0, 0
    n = dims[0] * dims[1] * dims[2]
    for v in range(n):
        x, y, z = v % dims[0], v // dims[0] % dims[1], v // (dims[0] * dims[1])
        t = 241.5 + 61.5 * math.sin(0.21 * x + 0.13 * y) * math.cos(0.17 * z)
        t = struct.unpack("<f", struct.pack("<f", t))[0]  # as float32 holds it
        h = (v * 2654435761) % 1000
        if h < 100:  # 10 % missing
            t = mark
        elif v % 2309 == 5:  # 20 outliers, both signs
            t = 1e6 if v % 2 else -1e6
        elif v in (77, 4444, 30001):
            t = float("nan")
        values.append(t)
        if math.isnan(t):
            nan += 1
        elif h < 100:
            fill += 1
        else:
            kept.append(t)
    write(path, dims, values)
    kept.sort()

    def pct(p):
        pos = p / 100 * (len(kept) - 1)
        k = int(math.floor(pos))
        return kept[k] if k + 1 >= len(kept) else kept[k] + (pos - k) * (kept[k + 1] - kept[k])

    print(repr(pct(0.5)), repr(pct(99.5)), fill, nan)


def cube(path, mark):
    d = 32
    values = []
    for v in range(d ** 3):
        x, y, z = v % d, v // d % d, v // (d * d)
        inside = all(8 <= c < 24 for c in (x, y, z))
        values.append(200.0 + 100.0 * ((x + y + z - 24) / 45.0) if inside else mark)
    write(path, (d, d, d), values)


def lit(path):
    w, h, rows = rgb_rows(path)
    count = sum(1 for row in rows for px in row if max(px) > THRESH)
    print("%.4f" % (count / (w * h)))

if __name__ == "__main__":
    kind = sys.argv[1]
    if kind == "field":
        field(sys.argv[2], mark_value(sys.argv[3]))
    elif kind == "cube":
        cube(sys.argv[2], mark_value(sys.argv[3]))
    else:
        lit(sys.argv[2])
