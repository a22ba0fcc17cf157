"""An RAS volume with three markers for tests/mpi/views.sh, and where their
colours land in an image.

  views_volume.py make OUT.nrrd   32^3 uint8 in RAS (+x right, +y anterior,
      +z superior), background 0, a cube of 100 at the anterior face, 170
      at the superior face, 240 at the patient's right face
  views_volume.py where PNG       for red, green and blue (the markers under
      tests/mpi/views.sh's transfer function): "COLOUR DX DY" with DX > 0
      right of the image centre and DY > 0 above it, or "COLOUR none"
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "lib"))
from png_pixels import rgb_rows  # noqa: E402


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


def where(path):
    w, h, rows = rgb_rows(path)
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
