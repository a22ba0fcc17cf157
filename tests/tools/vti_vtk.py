"""VTK XML image data written by VTK itself (vtkXMLImageDataWriter), for
tests/tools/vti_vtk.sh.

  vti_vtk.py write DIR   writes DIR/NAME.vti in every encoding VTK has and
                         DIR/cases (one NAME a line); exit 77 without vtk
  vti_vtk.py check NRRD ARRAY
                         exact voxel values, spacing and origin of an
                         ivr-convert --type float output of array ARRAY
"""
import sys

import numpy as np

DIMS = (30, 20, 10)  # x, y, z: 6000 voxels, 24000 bytes of Float32
ORIGIN = (1.5, -2.0, 0.25)
SPACING = (0.5, 1.0, 2.0)


def arrays():
    """The point-data arrays, x fastest: every value exact in float32."""
    k, j, i = np.meshgrid(range(DIMS[2]), range(DIMS[1]), range(DIMS[0]), indexing="ij")
    density = ((i + 100 * j + 10000 * k) * 0.25).astype(np.float32).ravel()
    label = (i * 37 - j * 11 + k * 300 - 1500).astype(np.int16).ravel()
    return {"density": density, "label": label}


# (name, data mode, appended encoded as base64, compressed, header UInt64,
#  block size, big-endian): VTK's own default is appended base64 zlib with
#  one partial block of 32768 bytes and a UInt32 header.
def cases():
    out = [("ascii", "ascii", False, False, False, 32768, False)]
    for mode, b64 in (("binary", True), ("appended", False), ("appended", True)):
        tag = mode if mode == "binary" else "appended-" + ("base64" if b64 else "raw")
        for h64 in (False, True):
            hdr = "u64" if h64 else "u32"
            out.append((f"{tag}-plain-{hdr}", mode, b64, False, h64, 32768, False))
            # one partial block; several with a partial last; several full ones
            for block in (32768, 4096, 8000):
                out.append((f"{tag}-zlib-{hdr}-b{block}", mode, b64, True, h64, block, False))
    out.append(("appended-raw-zlib-u64-b4096-be", "appended", False, True, True, 4096, True))
    out.append(("binary-plain-u32-be", "binary", True, False, False, 32768, True))
    return out


def write(folder):
    try:
        from vtkmodules.util.numpy_support import numpy_to_vtk
        from vtkmodules.vtkCommonDataModel import vtkImageData
        from vtkmodules.vtkIOXML import vtkXMLImageDataWriter
    except ImportError as e:
        print(f"SKIP: cannot import vtk ({e}); install python3-vtk9")
        sys.exit(77)
    image = vtkImageData()
    image.SetDimensions(*DIMS)
    image.SetOrigin(*ORIGIN)
    image.SetSpacing(*SPACING)
    for name, values in arrays().items():
        a = numpy_to_vtk(values, deep=1)
        a.SetName(name)
        image.GetPointData().AddArray(a)
    image.GetPointData().SetActiveScalars("density")
    names = []
    for name, mode, b64, zlib, h64, block, be in cases():
        w = vtkXMLImageDataWriter()
        w.SetInputData(image)
        w.SetFileName(f"{folder}/{name}.vti")
        {"ascii": w.SetDataModeToAscii, "binary": w.SetDataModeToBinary,
         "appended": w.SetDataModeToAppended}[mode]()
        w.SetEncodeAppendedData(1 if b64 else 0)
        if zlib:
            w.SetCompressorTypeToZLib()
        else:
            w.SetCompressorTypeToNone()
        if h64:
            w.SetHeaderTypeToUInt64()
        else:
            w.SetHeaderTypeToUInt32()
        w.SetBlockSize(block)
        if be:
            w.SetByteOrderToBigEndian()
        else:
            w.SetByteOrderToLittleEndian()
        if w.Write() != 1:
            sys.exit(f"vtk could not write {name}.vti")
        names.append(name)
    with open(f"{folder}/cases", "w") as f:
        f.write("\n".join(names) + "\n")


def nrrd(path):
    """Header fields and the float32 voxels of an attached raw NRRD."""
    with open(path, "rb") as f:
        data = f.read()
    head, _, body = data.partition(b"\n\n")
    fields = {}
    for line in head.decode().splitlines()[1:]:
        if ": " in line and not line.startswith("#"):
            key, value = line.split(": ", 1)
            fields[key] = value
    assert fields["type"] == "float" and fields["encoding"] == "raw", fields
    order = "<" if fields.get("endian", "little") == "little" else ">"
    return fields, np.frombuffer(body, dtype=order + "f4")


def check(path, array):
    fields, got = nrrd(path)
    want = arrays()[array].astype(np.float32)
    problems = []
    if fields["sizes"] != " ".join(map(str, DIMS)):
        problems.append(f"sizes {fields['sizes']}")
    if fields["space directions"] != "(0.5,0,0) (0,1,0) (0,0,2)":
        problems.append(f"space directions {fields['space directions']}")
    if fields["space origin"] != "(1.5,-2,0.25)":
        problems.append(f"space origin {fields['space origin']}")
    if got.size != want.size:
        problems.append(f"{got.size} voxels, want {want.size}")
    else:
        bad = np.nonzero(got != want)[0]
        if bad.size:
            v = bad[0]
            problems.append(f"{bad.size} voxels differ, first #{v}: {got[v]} (want {want[v]})")
    if problems:
        print(f"{path}: " + "; ".join(problems))
        sys.exit(1)


if __name__ == "__main__":
    if sys.argv[1] == "write":
        write(sys.argv[2])
    else:
        check(sys.argv[2], sys.argv[3])
