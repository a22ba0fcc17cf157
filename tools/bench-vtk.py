#!/usr/bin/python3
"""bench-vtk.py: render ivr's frame with VTK's CPU ray caster and time it.

Renders VOLUME.nrrd with vtkFixedPointVolumeRayCastMapper using the camera,
transfer function and shading that ivr derives from the same flags (the
flags of datasets/NAME.args: --tf FILE.tf, --view AZ,EL, --up X,Y,Z, --zoom F,
--bg R,G,B), so that the two images show the same picture:

  camera   orthographic; centre = centre of the box of voxel centres
           (origin .. origin + (n-1)*spacing); parallel scale = ivr's framing
           (the largest half extent of the box's projected corners, height or
           width / aspect, times 1.02) / zoom; eye at 2*radius along
           cos el (cos az F + sin az U x F) + sin el U, with front F = +z and
           up U = +y, or F anterior and U superior for RAS/LAS/LPS volumes;
           view-up = --up, else the derivative of that direction along el,
           orthogonalised
  TF       ivr's text TF: "value r g b a" per line, '#' comments; opacity per
           the smallest spacing (SetScalarOpacityUnitDistance)
  sampling 0.5 x the smallest spacing, image sample distance 1, no automatic
           adjustment; trilinear interpolation
  shading  ambient 0.1, diffuse 0.7, specular 0.2, power 10 (VTK's headlight)

One warm-up render, then --runs timed renders (time.perf_counter around
renWin.Render(), camera Modified() before each so every call ray casts
again). Writes OUT/vtk.png and OUT/vtk.json; prints one line per render and
a summary. VTK needs an X display for its OpenGL context even though the
mapper casts rays on the CPU: run it under xvfb-run (tools/bench-vtk.sh does).
Use Debian's /usr/bin/python3 (python3-vtk9, python3-numpy).
"""

import argparse
import json
import math
import os
import statistics
import sys
import time

import numpy as np

# Only the modules needed: `import vtk` on Debian pulls in the MPI-parallel
# readers (vtkNrrdReader is overridden by vtkPNrrdReader, which fails without
# an MPI controller).
from vtkmodules.util import numpy_support
from vtkmodules.vtkCommonCore import vtkMultiThreader
from vtkmodules.vtkCommonDataModel import vtkImageData, vtkPiecewiseFunction
from vtkmodules.vtkIOImage import vtkPNGWriter
from vtkmodules.vtkRenderingCore import (vtkColorTransferFunction, vtkRenderer,
                                         vtkRenderWindow, vtkVolume,
                                         vtkVolumeProperty, vtkWindowToImageFilter)
from vtkmodules.vtkRenderingVolume import vtkFixedPointVolumeRayCastMapper
import vtkmodules.vtkRenderingOpenGL2  # noqa: F401  (render window factory)
import vtkmodules.vtkRenderingVolumeOpenGL2  # noqa: F401  (ray cast image display helper)


def fail(msg):
    print(f"bench-vtk.py: {msg}", file=sys.stderr)
    sys.exit(1)


# ---- NRRD (raw encoding, as ivr reads it) ----

NRRD_TYPES = {
    "uchar": "u1", "unsigned char": "u1", "uint8": "u1", "uint8_t": "u1",
    "ushort": "u2", "unsigned short": "u2", "uint16": "u2", "uint16_t": "u2",
    "unsigned short int": "u2",
    "short": "i2", "signed short": "i2", "int16": "i2", "int16_t": "i2", "short int": "i2",
    "signed short int": "i2",
    "float": "f4",
}


def parse_vector(text):
    text = text.strip()
    if not (text.startswith("(") and text.endswith(")")):
        fail(f"bad NRRD vector {text!r}")
    return [float(v) for v in text[1:-1].split(",")]


# ivr's base frame of --view for anatomical spaces: (front, up) (host/input/nrrd_header.c).
ANATOMICAL_FRAMES = {
    "right-anterior-superior": ((0, 1, 0), (0, 0, 1)), "ras": ((0, 1, 0), (0, 0, 1)),
    "left-anterior-superior": ((0, 1, 0), (0, 0, 1)), "las": ((0, 1, 0), (0, 0, 1)),
    "left-posterior-superior": ((0, -1, 0), (0, 0, 1)), "lps": ((0, -1, 0), (0, 0, 1)),
}


def read_nrrd(path):
    """Returns (array indexed [z, y, x], origin[3], spacing[3], (front, up))."""
    with open(path, "rb") as f:
        magic = f.readline()
        if not magic.startswith(b"NRRD000"):
            fail(f"{path}: not a NRRD file")
        fields = {}
        while True:
            line = f.readline()
            if not line:
                fail(f"{path}: header has no blank line before the data")
            line = line.decode("latin-1").rstrip("\r\n")
            if line == "":
                break
            if line.startswith("#") or ":=" in line:
                continue
            key, _, value = line.partition(":")
            fields[key.strip().lower()] = value.strip()
        data_offset = f.tell()
    if fields.get("encoding", "raw") != "raw":
        fail(f"{path}: encoding {fields.get('encoding')!r} is not raw (ivr-convert it)")
    if int(fields.get("dimension", "0")) != 3:
        fail(f"{path}: not a 3-D volume")
    kind = NRRD_TYPES.get(fields.get("type", "").lower())
    if kind is None:
        fail(f"{path}: type {fields.get('type')!r} is not supported")
    sizes = [int(v) for v in fields["sizes"].split()]
    spacing = [1.0, 1.0, 1.0]
    if "space directions" in fields:
        dirs = fields["space directions"].split()
        for a, d in enumerate(dirs):
            vec = parse_vector(d)
            nonzero = [i for i, v in enumerate(vec) if v != 0]
            if nonzero != [a]:
                fail(f"{path}: space directions are not axis-aligned")
            spacing[a] = vec[a]
    elif "spacings" in fields:
        spacing = [float(v) for v in fields["spacings"].split()]
    origin = parse_vector(fields["space origin"]) if "space origin" in fields else [0.0, 0.0, 0.0]
    endian = fields.get("endian", "little")
    dtype = np.dtype(("<" if endian == "little" else ">") + kind)
    skip = int(fields.get("byte skip", "0"))
    data_file = fields.get("data file") or fields.get("datafile")
    count = sizes[0] * sizes[1] * sizes[2]
    if data_file:
        data_path = os.path.join(os.path.dirname(path), data_file)
        offset = 0
        line_skip = int(fields.get("line skip", "0"))
        with open(data_path, "rb") as f:
            for _ in range(line_skip):
                f.readline()
            offset = f.tell()
    else:
        data_path, offset = path, data_offset
    if skip == -1:
        offset = os.path.getsize(data_path) - count * dtype.itemsize
    else:
        offset += skip
    data = np.fromfile(data_path, dtype=dtype, count=count, offset=offset)
    if data.size != count:
        fail(f"{path}: data is short ({data.size} of {count} values)")
    frame = ANATOMICAL_FRAMES.get(fields.get("space", "").lower(), ((0, 0, 1), (0, 1, 0)))
    return data.reshape(sizes[2], sizes[1], sizes[0]), origin, spacing, frame


# ---- ivr's flags and transfer function ----

def parse_ivr_args(tokens):
    """The subset of ivr's flags that datasets/NAME.args use."""
    opts = {"tf": None, "view": (0.0, 0.0), "up": None, "zoom": 1.0,
            "bg": (0.0, 0.0, 0.0), "shade": True}
    i = 0
    while i < len(tokens):
        flag = tokens[i]
        if flag in ("--shade", "--no-shade"):
            opts["shade"] = flag == "--shade"
            i += 1
            continue
        if i + 1 >= len(tokens):
            fail(f"ivr flag {flag} has no value")
        value = tokens[i + 1]
        if flag == "--tf":
            opts["tf"] = value
        elif flag == "--view":
            opts["view"] = tuple(float(v) for v in value.split(","))
        elif flag == "--up":
            opts["up"] = tuple(float(v) for v in value.split(","))
        elif flag == "--zoom":
            opts["zoom"] = float(value)
        elif flag == "--bg":
            opts["bg"] = tuple(float(v) for v in value.split(","))
        else:
            fail(f"ivr flag {flag} is not reproduced in VTK (only --tf FILE.tf, --view, --up, --zoom, --bg, --shade, --no-shade)")
        i += 2
    return opts


def read_tf(path):
    if not os.path.isfile(path):
        fail(f"--tf {path}: only text transfer-function files are reproduced (not presets)")
    points = []
    with open(path) as f:
        for lineno, line in enumerate(f, 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            values = [float(v) for v in line.split()]
            if len(values) != 5:
                fail(f"{path}:{lineno}: expected 'value r g b a'")
            points.append(values)
    if not points:
        fail(f"{path}: no control points")
    return points


# ---- the render ----

def framed_half_height(cam, lo, hi, center, aspect):
    """ivr's default orthographic framing (host/plan/camera.c): the projected box."""
    fwd = [cam.GetFocalPoint()[i] - cam.GetPosition()[i] for i in range(3)]
    n = math.sqrt(sum(v * v for v in fwd))
    fwd = [v / n for v in fwd]
    up = list(cam.GetViewUp())
    right = [fwd[1] * up[2] - fwd[2] * up[1], fwd[2] * up[0] - fwd[0] * up[2],
             fwd[0] * up[1] - fwd[1] * up[0]]
    half = 0.0
    for c in range(8):
        p = [hi[i] if c >> i & 1 else lo[i] for i in range(3)]
        rel = [p[i] - center[i] for i in range(3)]
        x = sum(rel[i] * right[i] for i in range(3))
        y = sum(rel[i] * up[i] for i in range(3))
        half = max(half, abs(y), abs(x) / aspect)
    return (half or 1.0) * 1.02


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("volume")
    ap.add_argument("--args", help="ivr flags, one per line (datasets/NAME.args)")
    ap.add_argument("--size", default="1024x1024", help="WxH")
    ap.add_argument("--runs", type=int, default=5, help="timed renders after one warm-up")
    ap.add_argument("--threads", type=int, default=0,
                    help="mapper threads (0: vtkMultiThreader's default, the core count)")
    ap.add_argument("--out", default="build/bench-vtk", help="folder for vtk.png and vtk.json")
    ap.add_argument("extra", nargs="*", help="more ivr flags (after --)")
    ap.add_argument("--shade", dest="shade", action="store_const", const="--shade",
                    help="as ivr --shade (after the --args flags)")
    ap.add_argument("--no-shade", dest="shade", action="store_const", const="--no-shade",
                    help="as ivr --no-shade: VTK's ShadeOff")
    a = ap.parse_args()

    tokens = []
    if a.args:
        with open(a.args) as f:
            for line in f:
                if not line.lstrip().startswith("#"):
                    tokens += line.split()
        # As ivr --args: a relative --tf path is taken from the file's folder.
        for i in range(1, len(tokens)):
            near = os.path.join(os.path.dirname(a.args), tokens[i])
            if tokens[i - 1] == "--tf" and not os.path.isabs(tokens[i]) and os.path.exists(near):
                tokens[i] = near
    tokens += a.extra + ([a.shade] if a.shade else [])
    opts = parse_ivr_args(tokens)
    width, height = (int(v) for v in a.size.lower().split("x"))
    if a.runs < 1:
        fail("--runs must be at least 1")

    vol, origin, spacing, (front, base_up) = read_nrrd(a.volume)
    nz, ny, nx = vol.shape
    dims = (nx, ny, nz)
    lo = list(origin)
    hi = [origin[i] + (dims[i] - 1) * spacing[i] for i in range(3)]
    center = [0.5 * (lo[i] + hi[i]) for i in range(3)]
    radius = 0.5 * math.sqrt(sum((hi[i] - lo[i]) ** 2 for i in range(3))) or 1.0
    min_spacing = min(abs(s) for s in spacing)

    image = vtkImageData()
    image.SetDimensions(*dims)
    image.SetOrigin(*origin)
    image.SetSpacing(*spacing)
    scalars = numpy_support.numpy_to_vtk(np.ascontiguousarray(vol).ravel(), deep=True)
    scalars.SetName("scalars")
    image.GetPointData().SetScalars(scalars)

    tf_path = opts["tf"]
    if tf_path is None:
        fail("no --tf FILE.tf in the ivr flags (the grey preset is not reproduced)")
    points = read_tf(tf_path)
    color = vtkColorTransferFunction()
    opacity = vtkPiecewiseFunction()
    for value, r, g, b, alpha in points:
        color.AddRGBPoint(value, r, g, b)
        opacity.AddPoint(value, alpha)
    color.ClampingOn()
    opacity.ClampingOn()

    prop = vtkVolumeProperty()
    prop.SetColor(color)
    prop.SetScalarOpacity(opacity)
    prop.SetScalarOpacityUnitDistance(min_spacing)
    prop.SetInterpolationTypeToLinear()
    if opts["shade"]:
        prop.ShadeOn()
    else:
        prop.ShadeOff()
    prop.SetAmbient(0.1)
    prop.SetDiffuse(0.7)
    prop.SetSpecular(0.2)
    prop.SetSpecularPower(10.0)

    mapper = vtkFixedPointVolumeRayCastMapper()
    mapper.SetInputData(image)
    mapper.SetBlendModeToComposite()
    mapper.AutoAdjustSampleDistancesOff()
    mapper.LockSampleDistanceToInputSpacingOff()
    mapper.SetSampleDistance(0.5 * min_spacing)
    mapper.SetInteractiveSampleDistance(0.5 * min_spacing)
    mapper.SetImageSampleDistance(1.0)
    mapper.SetMinimumImageSampleDistance(1.0)
    mapper.SetMaximumImageSampleDistance(1.0)
    if a.threads > 0:
        mapper.SetNumberOfThreads(a.threads)

    volume = vtkVolume()
    volume.SetMapper(mapper)
    volume.SetProperty(prop)

    renderer = vtkRenderer()
    renderer.AddVolume(volume)
    renderer.SetBackground(*opts["bg"])
    win = vtkRenderWindow()
    win.SetOffScreenRendering(1)
    win.SetMultiSamples(0)
    win.SetSize(width, height)
    win.AddRenderer(renderer)

    # ivr's --view (host/plan/camera.c): eye along cos el (cos az F + sin az R) + sin el U
    # with R = U x F; the view-up is the derivative along el unless --up is given.
    az, el = (math.radians(v) for v in opts["view"])
    right = (base_up[1] * front[2] - base_up[2] * front[1], base_up[2] * front[0] - base_up[0] * front[2],
             base_up[0] * front[1] - base_up[1] * front[0])
    horizontal = [math.cos(az) * front[i] + math.sin(az) * right[i] for i in range(3)]
    direction = [math.cos(el) * horizontal[i] + math.sin(el) * base_up[i] for i in range(3)]
    view_up = opts["up"] or [-math.sin(el) * horizontal[i] + math.cos(el) * base_up[i] for i in range(3)]
    cam = renderer.GetActiveCamera()
    cam.ParallelProjectionOn()
    cam.SetFocalPoint(*center)
    cam.SetPosition(*(center[i] + 2.0 * radius * direction[i] for i in range(3)))
    cam.SetViewUp(*view_up)
    cam.OrthogonalizeViewUp()
    cam.SetParallelScale(framed_half_height(cam, lo, hi, center, width / height) / opts["zoom"])
    # The volume lies between radius and 3 radius from the eye.
    cam.SetClippingRange(0.5 * radius, 3.5 * radius)

    threads = mapper.GetNumberOfThreads()
    print(f"vtk: VTK {__import__('vtkmodules.vtkCommonCore', fromlist=['vtkVersion']).vtkVersion.GetVTKVersion()}, "
          f"{nx}x{ny}x{nz} {vol.dtype}, {width}x{height}, mapper threads {threads} "
          f"(vtkMultiThreader default {vtkMultiThreader.GetGlobalDefaultNumberOfThreads()}, "
          f"{os.cpu_count()} cores), sample distance {mapper.GetSampleDistance():g}", flush=True)

    def render():
        cam.Modified()
        mapper.Modified()
        c0 = time.process_time()
        t0 = time.perf_counter()
        win.Render()
        t1 = time.perf_counter()
        c1 = time.process_time()
        return t1 - t0, c1 - c0, renderer.GetLastRenderTimeInSeconds()

    warm = render()
    print(f"vtk warm-up: {warm[0]:.3f} s (cpu {warm[1]:.3f} s, last render time {warm[2]:.3f} s)", flush=True)
    runs = []
    for k in range(a.runs):
        r = render()
        runs.append(r)
        print(f"vtk render {k + 1}/{a.runs}: {r[0]:.3f} s (cpu {r[1]:.3f} s, "
              f"last render time {r[2]:.3f} s)", flush=True)

    os.makedirs(a.out, exist_ok=True)
    grab = vtkWindowToImageFilter()
    grab.SetInput(win)
    grab.SetInputBufferTypeToRGB()
    grab.ReadFrontBufferOff()
    grab.Update()
    png_path = os.path.join(a.out, "vtk.png")
    writer = vtkPNGWriter()
    writer.SetFileName(png_path)
    writer.SetInputConnection(grab.GetOutputPort())
    writer.Write()

    wall = [r[0] for r in runs]
    cpu = [r[1] for r in runs]
    last = [r[2] for r in runs]
    summary = {
        "renderer": "vtkFixedPointVolumeRayCastMapper",
        "vtk_version": __import__('vtkmodules.vtkCommonCore', fromlist=['vtkVersion']).vtkVersion.GetVTKVersion(),
        "image": [width, height],
        "volume": {"dims": list(dims), "origin": origin, "spacing": spacing},
        "threads": threads,
        "cores": os.cpu_count(),
        "warmup_seconds": warm[0],
        "seconds": wall,
        "median_seconds": statistics.median(wall),
        "cpu_seconds": cpu,
        "median_cpu_seconds": statistics.median(cpu),
        "last_render_time_seconds": last,
        "median_last_render_time_seconds": statistics.median(last),
        "camera": {"position": list(cam.GetPosition()), "focal_point": list(cam.GetFocalPoint()),
                   "view_up": list(cam.GetViewUp()), "parallel_scale": cam.GetParallelScale()},
        "png": png_path,
    }
    with open(os.path.join(a.out, "vtk.json"), "w") as f:
        json.dump(summary, f, indent=1)
    print(f"vtk median: {summary['median_seconds']:.3f} s per frame over {a.runs} renders "
          f"(cpu {summary['median_cpu_seconds']:.3f} s = {summary['median_cpu_seconds'] / summary['median_seconds']:.2f} cores, "
          f"last render time {summary['median_last_render_time_seconds']:.3f} s); image {png_path}")


if __name__ == "__main__":
    main()
