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
import sys
import zlib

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
    data = open(path, "rb").read()
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            assert depth == 8 and colour in (2, 6), path
            bpp = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, prev, stride = zlib.decompress(idat), bytearray(w * bpp), w * bpp
    lit, total = 0, 0
    for y in range(h):
        f = raw[y * (stride + 1)]
        row = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for x in range(stride):
            a = row[x - bpp] if x >= bpp else 0
            b, c = prev[x], prev[x - bpp] if x >= bpp else 0
            p = a + b - c
            pred = [0, a, b, (a + b) // 2,
                    a if abs(p - a) <= abs(p - b) and abs(p - a) <= abs(p - c)
                    else b if abs(p - b) <= abs(p - c) else c][f]
            row[x] = (row[x] + pred) & 255
        for x in range(w):
            m = max(row[x * bpp:x * bpp + 3])
            if m > 10:
                lit, total = lit + 1, total + m
        prev = row
    print("%.4f %.4f" % (lit / (w * h), total / 255 / lit if lit else 0))


if __name__ == "__main__":
    {"mri": lambda: mri(sys.argv[2]), "ct": lambda: ct(sys.argv[2]),
     "look": lambda: look(sys.argv[2])}[sys.argv[1]]()
