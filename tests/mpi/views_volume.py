"""An RAS volume with three markers for tests/mpi/views.sh, and where their
colours land in an image.

  views_volume.py make OUT.nrrd   32^3 uint8 in RAS (+x right, +y anterior,
      +z superior), background 0, a cube of 100 at the anterior face, 170
      at the superior face, 240 at the patient's right face
  views_volume.py where PNG       for red, green and blue (the markers under
      tests/mpi/views.sh's transfer function): "COLOUR DX DY" with DX > 0
      right of the image centre and DY > 0 above it, or "COLOUR none"
"""
import struct
import sys
import zlib


def make(path):
    d = 32
    v = bytearray(d ** 3)
    for z in range(d):
        for y in range(d):
            for x in range(d):
                near = lambda c: 12 <= c < 20
                if y >= 27 and near(x) and near(z):
                    v[x + d * (y + d * z)] = 100  # anterior
                elif z >= 27 and near(x) and near(y):
                    v[x + d * (y + d * z)] = 170  # superior
                elif x >= 27 and near(y) and near(z):
                    v[x + d * (y + d * z)] = 240  # right
    head = ("NRRD0004\ntype: uint8\ndimension: 3\nspace: right-anterior-superior\n"
            "sizes: 32 32 32\nspace directions: (1,0,0) (0,1,0) (0,0,1)\n"
            "space origin: (0,0,0)\nencoding: raw\n\n")
    open(path, "wb").write(head.encode() + bytes(v))


def pixels(path):
    data = open(path, "rb").read()
    pos, idat = 8, b""
    while pos < len(data):
        n, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + n]
        if kind == b"IHDR":
            w, h, depth, colour = struct.unpack(">IIBB", body[:10])
            bpp = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + n
    raw, prev, stride, rows = zlib.decompress(idat), bytearray(w * bpp), w * bpp, []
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
        rows.append([tuple(row[x * bpp:x * bpp + 3]) for x in range(w)])
        prev = row
    return w, h, rows


def where(path):
    w, h, rows = pixels(path)
    for k, name in enumerate(("red", "green", "blue")):
        sx = sy = n = 0
        for y in range(h):
            for x in range(w):
                p = rows[y][x]
                if p[k] > 60 and p[k] > 2 * max(p[j] for j in range(3) if j != k):
                    sx, sy, n = sx + x, sy + y, n + 1
        if n == 0:
            print(name, "none")
        else:
            print(name, "%.1f" % (sx / n - (w - 1) / 2), "%.1f" % ((h - 1) / 2 - sy / n))


if __name__ == "__main__":
    make(sys.argv[2]) if sys.argv[1] == "make" else where(sys.argv[2])
