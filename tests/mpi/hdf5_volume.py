"""HDF5 volumes and the same data as NRRD, for tests/mpi/hdf5.sh (Debian's
/usr/bin/python3 with h5py and numpy).

  hdf5_volume.py pair OUT.h5 OUT.nrrd TYPE LAYOUT ORDER GEOMETRY
      TYPE uint8|uint16|int16|float32|float64, LAYOUT contiguous|chunked
      (chunks 8x8x8, deflate), ORDER little|big. The field is 37x29x23
      (x, y, z), written in C order (z slowest) as dataset /fields/density.
      GEOMETRY attrs: spacing 0.5,1,2 and origin -3,1,2.5 as the
      dataset's attributes; vtkhdf: the same as VTKHDF ImageData (WholeExtent
      0 36 0 28 0 22, point data /VTKHDF/PointData/density, the file's only
      3-D dataset); none: neither (unit spacing, origin 0). The NRRD holds
      the same values (float64 as float32), spacing and origin.
  hdf5_volume.py bad KIND OUT.h5   a file ivr must refuse (see hdf5.sh)
  hdf5_volume.py four OUT.h5   a 4-D uint8 dataset /fields/density of 4
      volumes (chunks 1x8x8x8, deflate; the attrs geometry): volume 2 is
      the pair's uint8 field, the others it shifted along x
  hdf5_volume.py series PATTERN COUNT   COUNT files PATTERN % i, each the
      uint8 field shifted by i, dataset /density
  hdf5_volume.py steps OUT.h5 COUNT   one file, datasets /step_%04d/density
  hdf5_volume.py nrrd-series PATTERN COUNT   the same steps as NRRD
"""
import sys

import h5py
import numpy as np

DIMS = (37, 29, 23)  # x, y, z
SPACING = (0.5, 1.0, 2.0)
ORIGIN = (-3.0, 1.0, 2.5)


def field(kind, shift=0):
    """A smooth blob with structure on every axis, as an array (z, y, x)."""
    z, y, x = np.meshgrid(np.arange(DIMS[2]), np.arange(DIMS[1]), np.arange(DIMS[0]),
                          indexing="ij")
    r = np.sqrt(((x - 18 - shift) / 14.0) ** 2 + ((y - 13) / 11.0) ** 2 + ((z - 10) / 9.0) ** 2)
    t = np.clip(1.0 - r, 0, 1) * (0.75 + 0.25 * np.sin(0.7 * x + 0.3 * y + 0.5 * z))
    if kind == "uint8":
        return np.round(t * 255).astype(np.uint8)
    if kind == "uint16":
        return np.round(t * 60000).astype(np.uint16)
    if kind == "int16":
        return np.round(t * 60000 - 30000).astype(np.int16)
    v = (t * 100.0 - 20.0).astype(np.float32)  # exact in float32, so float64 converts exactly
    return v.astype(np.float64) if kind == "float64" else v


NRRD_TYPES = {"uint8": "uchar", "uint16": "ushort", "int16": "short", "float32": "float",
              "float64": "float"}


def write_nrrd(path, data, kind, spacing, origin):
    data = data.astype(np.float32) if kind == "float64" else data
    head = ("NRRD0004\ntype: %s\ndimension: 3\nspace dimension: 3\nsizes: %d %d %d\n"
            "space directions: (%r,0,0) (0,%r,0) (0,0,%r)\nspace origin: (%r,%r,%r)\n"
            "encoding: raw\nendian: little\n\n"
            % ((NRRD_TYPES[kind],) + DIMS + tuple(spacing) + tuple(origin)))
    with open(path, "wb") as f:
        f.write(head.encode())
        f.write(data.astype(data.dtype.newbyteorder("<")).tobytes())


def store(group, name, data, layout, order):
    dtype = data.dtype.newbyteorder(">" if order == "big" else "<")
    opts = {"chunks": (8, 8, 8), "compression": "gzip", "compression_opts": 4} \
        if layout == "chunked" else {}
    return group.create_dataset(name, data=data.astype(dtype), dtype=dtype, **opts)


def vtkhdf_root(f):
    root = f.create_group("VTKHDF")
    root.attrs["Version"] = np.array([2, 1], dtype=np.int64)
    root.attrs.create("Type", np.bytes_("ImageData"), dtype=h5py.string_dtype("ascii", 9))
    root.attrs["WholeExtent"] = np.array([0, DIMS[0] - 1, 0, DIMS[1] - 1, 0, DIMS[2] - 1],
                                         dtype=np.int64)
    root.attrs["Origin"] = np.array(ORIGIN)
    root.attrs["Spacing"] = np.array(SPACING)
    root.attrs["Direction"] = np.eye(3).flatten()
    return root


def pair(h5, nrrd, kind, layout, order, geometry):
    data = field(kind)
    with h5py.File(h5, "w") as f:
        if geometry == "vtkhdf":
            store(vtkhdf_root(f).create_group("PointData"), "density", data, layout, order)
        else:
            d = store(f.create_group("fields"), "density", data, layout, order)
            f.create_dataset("fields/profile", data=np.arange(10.0))  # not 3-D: not a candidate
            if geometry == "attrs":
                d.attrs["spacing"] = np.array(SPACING)
                d.attrs["origin"] = np.array(ORIGIN)
    none = geometry == "none"
    write_nrrd(nrrd, data, kind, (1, 1, 1) if none else SPACING, (0, 0, 0) if none else ORIGIN)


def bad(kind, path):
    data = field("uint8")
    with h5py.File(path, "w") as f:
        if kind == "flat":
            f["density"] = data[0]
        elif kind == "four":
            f["density"] = np.stack([data, data])
        elif kind == "int32":
            f["density"] = data.astype(np.int32)
        elif kind == "lzf":  # h5py's own filter: the C library has none of it
            f.create_dataset("density", data=data, chunks=(8, 8, 8), compression="lzf")
        elif kind == "two":
            f["a"] = data
            f["b"] = data
        elif kind == "spacing":
            f["density"] = data
            f["density"].attrs["spacing"] = np.array([1.0, 0.0, 1.0])
        elif kind == "truncated":
            f["density"] = data
        elif kind == "damaged":  # one deflated chunk's bytes scrambled
            d = f.create_dataset("density", data=data, chunks=(8, 8, 8), compression="gzip")
            at = d.id.get_chunk_info(5).byte_offset
    if kind == "damaged":
        with open(path, "r+b") as g:
            g.seek(at + 10)
            g.write(b"\x5a" * 50)
    if kind == "truncated":
        with open(path, "r+b") as g:
            g.truncate(len(open(path, "rb").read()) * 2 // 3)


def four(path):
    data = np.stack([field("uint8", shift) for shift in (3, -3, 0, 6)])
    with h5py.File(path, "w") as f:
        d = f.create_group("fields").create_dataset("density", data=data, chunks=(1, 8, 8, 8),
                                                    compression="gzip")
        d.attrs["spacing"] = np.array(SPACING)
        d.attrs["origin"] = np.array(ORIGIN)


def series(pattern, count):
    for i in range(count):
        with h5py.File(pattern % i, "w") as f:
            f["density"] = field("uint8", i)


def steps(path, count):
    with h5py.File(path, "w") as f:
        for i in range(count):
            f["step_%04d/density" % i] = field("uint8", i)


def nrrd_series(pattern, count):
    for i in range(count):
        write_nrrd(pattern % i, field("uint8", i), "uint8", (1, 1, 1), (0, 0, 0))


def main(argv):
    if argv[0] == "pair":
        pair(*argv[1:7])
    elif argv[0] == "bad":
        bad(argv[1], argv[2])
    elif argv[0] == "four":
        four(argv[1])
    elif argv[0] == "series":
        series(argv[1], int(argv[2]))
    elif argv[0] == "steps":
        steps(argv[1], int(argv[2]))
    elif argv[0] == "nrrd-series":
        nrrd_series(argv[1], int(argv[2]))


if __name__ == "__main__":
    main(sys.argv[1:])
