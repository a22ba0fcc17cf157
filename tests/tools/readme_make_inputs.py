#!/usr/bin/env python3
"""Small stand-ins for the inputs the README's examples name (used by
tests/tools/readme_examples.sh): a NIfTI-1 MRI, a 4-D NIfTI-1 fMRI series, a
MetaImage scan, an MRC cryo-EM map, the NIfTI a dcm2niix run writes, an APBS OpenDX potential and a
big-endian uint16 raw file, each small, written with the standard library
only, in folder DIR."""
import gzip
import math
import os
import struct
import sys

D = sys.argv[1]
N = 16  # voxels a side


def field(x, y, z):
    r = math.sqrt((x - 7.5) ** 2 + (y - 7.5) ** 2 + (z - 5.5) ** 2)
    return max(0.0, 200.0 - 25.0 * r)


def nifti(path, dims, values, datatype=16, bitpix=32, fmt="f"):
    """NIfTI-1 single file (.nii.gz), float32, RAS-aligned sform."""
    hdr = bytearray(348)
    struct.pack_into("<i", hdr, 0, 348)
    dim = [len(dims)] + list(dims) + [1] * (7 - len(dims))
    struct.pack_into("<8h", hdr, 40, *dim)
    struct.pack_into("<hh", hdr, 70, datatype, bitpix)
    struct.pack_into("<8f", hdr, 76, 1, 1, 1, 1, 1, 0, 0, 0)
    struct.pack_into("<f", hdr, 108, 352.0)  # vox_offset
    struct.pack_into("<f", hdr, 112, 1.0)  # scl_slope
    struct.pack_into("<hh", hdr, 252, 0, 1)  # qform_code 0, sform_code 1
    struct.pack_into("<4f", hdr, 280, 1, 0, 0, 0)
    struct.pack_into("<4f", hdr, 296, 0, 1, 0, 0)
    struct.pack_into("<4f", hdr, 312, 0, 0, 1, 0)
    hdr[344:348] = b"n+1\0"
    data = struct.pack("<%d%s" % (len(values), fmt), *values)
    with gzip.open(path, "wb") as f:
        f.write(bytes(hdr) + b"\0" * 4 + data)


def grid(nz=N):
    return [field(x, y, z) for z in range(nz) for y in range(N) for x in range(N)]


nifti(os.path.join(D, "brain.nii.gz"), (N, N, 12), grid(12))
# What the README's dcm2niix line writes (dcm2niix itself is no dependency).
nifti(os.path.join(D, "volume.nii.gz"), (N, N, 12), grid(12))
nifti(os.path.join(D, "bold.nii.gz"), (N, N, 12, 12), [v * (1 + t / 20) for t in range(12) for v in grid(12)])

with open(os.path.join(D, "scan.mha"), "wb") as f:
    f.write(b"ObjectType = Image\nNDims = 3\nDimSize = 16 16 12\nElementSpacing = 1 1 2\n"
            b"ElementType = MET_USHORT\nBinaryData = True\nBinaryDataByteOrderMSB = False\n"
            b"ElementDataFile = LOCAL\n")
    f.write(struct.pack("<%dH" % (N * N * 12), *[int(v * 10) for v in grid(12)]))

head = bytearray(1024)
for k, v in enumerate((N, N, 12)):
    struct.pack_into("<i", head, 4 * k, v)  # nx ny nz
    struct.pack_into("<i", head, 4 * (7 + k), v)  # mx my mz
    struct.pack_into("<f", head, 4 * (10 + k), float(v))  # cell: 1 A a voxel
    struct.pack_into("<f", head, 4 * (13 + k), 90.0)
    struct.pack_into("<i", head, 4 * (16 + k), k + 1)
struct.pack_into("<i", head, 12, 2)  # mode 2: float32
head[208:212] = b"MAP "
head[212:216] = bytes([0x44, 0x44, 0, 0])
with open(os.path.join(D, "emd_1234.map"), "wb") as f:
    f.write(bytes(head) + struct.pack("<%df" % (N * N * 12), *grid(12)))

lines = ["# POTENTIAL (kT/e)", "object 1 class gridpositions counts 8 8 8",
         "origin 0 0 0", "delta 0.5 0 0", "delta 0 0.5 0", "delta 0 0 0.5",
         "object 2 class gridconnections counts 8 8 8",
         "object 3 class array type double rank 0 items 512 data follows"]
vals = ["%.6e" % (field(2 * x, 2 * y, 2 * z) - 50) for x in range(8) for y in range(8) for z in range(8)]
lines += [" ".join(vals[i:i + 3]) for i in range(0, len(vals), 3)]
lines += ['attribute "dep" string "positions"',
          'object "regular positions regular connections" class field',
          'component "positions" value 1', 'component "connections" value 2',
          'component "data" value 3']
with open(os.path.join(D, "pot.dx"), "w") as f:
    f.write("\n".join(lines) + "\n")

with open(os.path.join(D, "vol.raw"), "wb") as f:
    f.write(struct.pack(">%dH" % (16 * 16 * 8), *[int(field(x, y, z) * 100) for z in range(8)
                                                  for y in range(N) for x in range(N)]))


def tiff_pages(path, pages, bits, description=None):
    """A baseline TIFF (little-endian, uncompressed, grey, one strip a page)
    of N x N pages, each a list of N * N values; description on page 0."""
    fmt = {8: "B", 16: "H"}[bits]
    out = bytearray(b"II*\0\0\0\0\0")
    desc = (description.encode() + b"\0") if description else None
    next_at = 4  # where the offset of the next IFD goes
    for k, page in enumerate(pages):
        data = struct.pack("<%d%s" % (len(page), fmt), *page)
        strip = len(out)
        out += data
        extra = desc if k == 0 and desc else b""
        text_at = len(out)
        out += extra
        if len(out) % 2:
            out += b"\0"
        tags = [(256, 3, 1, N), (257, 3, 1, N), (258, 3, 1, bits), (259, 3, 1, 1),
                (262, 3, 1, 1), (273, 4, 1, strip), (277, 3, 1, 1), (278, 3, 1, N),
                (279, 4, 1, len(data))]
        if extra:
            tags.append((270, 2, len(extra), text_at))
        tags.sort()
        ifd = len(out)
        struct.pack_into("<I", out, next_at, ifd)
        out += struct.pack("<H", len(tags))
        for tag, kind, count, value in tags:
            packed = struct.pack("<H", value) + b"\0\0" if kind == 3 else struct.pack("<I", value)
            out += struct.pack("<HHI", tag, kind, count) + packed
        next_at = len(out)
        out += b"\0\0\0\0"
    with open(path, "wb") as f:
        f.write(bytes(out))


def plane(z, scale=1.0):
    return [int(field(x, y, z) * scale) for y in range(N) for x in range(N)]


OME = ('<?xml version="1.0" encoding="UTF-8"?><OME xmlns="http://www.openmicroscopy.org/'
       'Schemas/OME/2016-06"><Image ID="Image:0"><Pixels ID="Pixels:0" DimensionOrder="XYZCT" '
       'Type="uint16" SizeX="16" SizeY="16" SizeZ="12" SizeC="1" SizeT="1" '
       'PhysicalSizeX="0.2" PhysicalSizeY="0.2" PhysicalSizeZ="1.0"><TiffData/></Pixels>'
       '</Image></OME>')
tiff_pages(os.path.join(D, "cells.ome.tif"), [plane(z, 100) for z in range(12)], 16, OME)
os.makedirs(os.path.join(D, "slices"), exist_ok=True)
for z in range(12):
    tiff_pages(os.path.join(D, "slices", "z_%04d.tif" % z), [plane(z)], 8)

# A Gaussian cube: 2 comments, atoms + origin, 3 axes (Bohr), 1 atom, values
# with the last axis fastest, 6 a line.
cube = ["density stand-in", "total SCF density", "    1   -3.0 -3.0 -3.0",
        "    8    0.5 0.0 0.0", "    8    0.0 0.5 0.0", "    8    0.0 0.0 0.5",
        "    8    8.0  0.0 0.0 0.0"]
vals = ["%.5e" % (field(2 * x, 2 * y, 2 * z) / 200) for x in range(8) for y in range(8)
        for z in range(8)]
cube += [" ".join(vals[i:i + 6]) for i in range(0, len(vals), 6)]
with open(os.path.join(D, "density.cube"), "w") as f:
    f.write("\n".join(cube) + "\n")
