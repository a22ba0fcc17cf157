"""ivr: render a running simulation's own arrays in parallel (in situ), or a
volume file, from Python (docs/library.md: Python).

A thin ctypes layer over libivr (include/ivr.h), with numpy and mpi4py:

    from mpi4py import MPI
    import ivr
    with ivr.Renderer(MPI.COMM_WORLD, (nz, ny, nx), dtype="float32") as r:
        img = r.render(local, origin=(z0, y0, x0), view=(30, 20), tf="hot")
    # img: an (H, W, 3) uint8 array on rank 0, None on the other ranks

Axes are numpy's order throughout: shapes, origins, spacings and block
positions are (z, y, x), the array's last axis the fastest (ivr's x). Every
call on a Renderer is collective over its communicator: every rank makes the
same calls in the same order. A failure raises ivr.Error on every rank, with
the same message.

The library is found from the environment variable IVR_LIBRARY (a path to
libivr.so), else next to this package (libivr.so copied there by
`make python`), else in the source tree's build/opt/libivr.so, else as the
installed libivr.so (ldconfig's paths).

Flags: every keyword that is not one of the named parameters is an ivr flag
(docs/running.md), by the same name with dashes for underscores: True gives
the bare flag (shade=True -> --shade), False or None leaves it out, a tuple
or list is joined with commas, size=(w, h) becomes --size WxH and
view=(az, el) --view AZ,EL; anything else is passed as str(value)
(interleave=1 -> --interleave 1, tf="hot" -> --tf hot)."""

import ctypes
import ctypes.util
import os

import numpy as np
from mpi4py import MPI

__all__ = ["Error", "Renderer", "render_file", "write_nrrd", "library_path", "flags_to_argv"]


# IVR_API_VERSION of include/ivr.h: the library must speak the same.
API_VERSION = 1


class Error(RuntimeError):
    """A failure of ivr: the message is ivr's own (the same on every rank)."""


# ---- the library ----

# ivr_type (include/ivr.h): the voxel types the renderer takes.
_TYPES = {
    np.dtype(np.uint8): 0,
    np.dtype(np.uint16): 1,
    np.dtype(np.int16): 2,
    np.dtype(np.float32): 3,
}
_TYPE_NAMES = "uint8, uint16, int16, float32 (float64 is converted to float32)"


def _candidates():
    env = os.environ.get("IVR_LIBRARY")
    if env:
        return [env]
    here = os.path.dirname(os.path.abspath(__file__))
    found = [
        os.path.join(here, "libivr.so"),
        os.path.join(here, "..", "..", "build", "opt", "libivr.so"),
    ]
    installed = ctypes.util.find_library("ivr")
    return found + [installed or "libivr.so"]


def library_path():
    """The path of the libivr.so this package loads (see the module's help)."""
    cands = _candidates()
    for c in cands[:-1]:
        if os.path.exists(c):
            return os.path.normpath(c)
    return cands[-1]


# MPI_Comm is a pointer in Open MPI and an int in MPICH: the handle mpi4py
# gives (MPI._handleof) is passed as a value of MPI_Comm's own size.
_COMM = ctypes.c_int if MPI._sizeof(MPI.Comm) == ctypes.sizeof(ctypes.c_int) else ctypes.c_void_p
_INT3 = ctypes.c_int * 3
_DOUBLE3 = ctypes.c_double * 3
_PTRDIFF3 = ctypes.c_ssize_t * 3
_lib = None


def _load():
    global _lib
    if _lib is not None:
        return _lib
    path = library_path()
    try:
        lib = ctypes.CDLL(path)
    except OSError as e:
        raise Error(
            f"cannot load libivr ({path}): {e}; build it with `make lib`, "
            "install it with `make python`, or set IVR_LIBRARY to its path"
        ) from None
    S = ctypes.c_void_p
    argv = ctypes.POINTER(ctypes.c_char_p)
    proto = {
        "ivr_create": (ctypes.c_int, [_COMM, ctypes.c_int, argv, ctypes.POINTER(S)]),
        "ivr_set_options": (ctypes.c_int, [S, ctypes.c_int, argv]),
        "ivr_set_grid": (ctypes.c_int, [S, _INT3, ctypes.c_int, _DOUBLE3, _DOUBLE3]),
        "ivr_set_block": (ctypes.c_int, [S, _INT3, _INT3, ctypes.c_void_p, _PTRDIFF3]),
        "ivr_data_changed": (ctypes.c_int, [S]),
        "ivr_wanted_block": (ctypes.c_int, [S, _INT3, _INT3]),
        "ivr_render": (ctypes.c_int, [S, ctypes.c_char_p]),
        "ivr_image": (
            ctypes.POINTER(ctypes.c_uint8),
            [S, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int)],
        ),
        "ivr_timings": (None, [S, ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_double)]),
        "ivr_error": (ctypes.c_char_p, [S]),
        "ivr_destroy": (None, [S]),
    }
    try:
        version = lib.ivr_api_version()
    except AttributeError:
        version = 0
    if version != API_VERSION:
        raise Error(
            f"{path}: libivr API version {version}, this package speaks version "
            f"{API_VERSION} (include/ivr.h's IVR_API_VERSION): install the matching "
            "libivr (make python installs both)"
        )
    for name, (res, args) in proto.items():
        f = getattr(lib, name)
        f.restype, f.argtypes = res, args
    _lib = lib
    return lib


# ---- flags ----


def _flag_value(key, value):
    if key == "size" and isinstance(value, (tuple, list)):
        return "x".join(str(int(v)) for v in value)
    if isinstance(value, (tuple, list)):
        return ",".join(str(v) for v in value)
    return str(value)


def flags_to_argv(flags):
    """The ivr command-line flags for keyword flags (see the module's help):
    flags_to_argv({"size": (640, 480), "view": (30, 20), "shade": True})
    == ["--size", "640x480", "--view", "30,20", "--shade"]."""
    argv = []
    for key, value in flags.items():
        if value is None or value is False:
            continue
        name = "--" + key.replace("_", "-")
        argv += [name] if value is True else [name, _flag_value(key, value)]
    return argv


def _c_argv(argv):
    # argv[0] is skipped by ivr as in main: a program name.
    items = [b"ivr"] + [os.fsencode(a) for a in argv]
    return len(items), (ctypes.c_char_p * len(items))(*items)


def _comm_handle(comm):
    if comm is None:
        comm = MPI.COMM_WORLD
    if not isinstance(comm, MPI.Comm):
        raise TypeError(f"comm must be an mpi4py communicator, not {type(comm).__name__}")
    return comm, _COMM(MPI._handleof(comm))


def _image(lib, session):
    w, h = ctypes.c_int(0), ctypes.c_int(0)
    px = lib.ivr_image(session, ctypes.byref(w), ctypes.byref(h))
    if not px:
        return None
    return np.ctypeslib.as_array(px, shape=(h.value, w.value, 3)).copy()


def _check_all_ranks(comm, problem):
    """Raises Error on every rank when any rank found a problem (a message
    or None): the problems of all ranks, each with its rank."""
    problems = comm.allgather(problem)
    ranks = {}
    for i, p in enumerate(problems):
        if p:
            ranks.setdefault(p, []).append(str(i))
    if ranks:
        raise Error("; ".join(("rank " if len(r) == 1 else "ranks ") + ", ".join(r) + ": " + p for p, r in ranks.items()))


# ---- the renderer ----


class Renderer:
    """A parallel renderer of a grid that the ranks of comm hold in blocks.

    Renderer(comm, shape, spacing=(1, 1, 1), origin=(0, 0, 0),
             dtype="float32", **flags)

    comm     an mpi4py communicator (duplicated by ivr: its messages never
             meet yours); every call on the renderer is collective over it.
    shape    the global grid, numpy order (nz, ny, nx).
    spacing  the world distance between voxel centres, (dz, dy, dx).
    origin   the world position of voxel (0, 0, 0), (z, y, x).
    dtype    the voxel type: uint8, uint16, int16 or float32 (int16 is
             rendered as float). float64 is taken too, as float32: a
             float64 block is converted to float32 by each render, a copy.
    flags    ivr's flags as keywords (module help: Flags), e.g. size=(640,
             480), view=(30, 20), tf="hot", interleave=1, bg=(1, 1, 1).
             The flags that make the program render many frames or write
             its own output (output, frames, orbit, steps, serve, stats,
             ...: docs/library.md, Flags) are refused: one render() is
             one frame, written where its path says.

    Methods: render(array, origin) renders a frame; wanted_block() says
    which block a rank should read when it can read any part of the data
    cheaply; set_flags(**flags); timings(); close() (also `with ...:`).
    """

    def __init__(self, comm, shape, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0), dtype="float32", **flags):
        self._lib = _load()
        self._session = None
        self._held = None  # the block last handed to ivr (kept alive)
        self.comm, handle = _comm_handle(comm)
        # A rank with bad arguments must not leave the others in
        # ivr_create: every rank learns of every rank's problem first.
        try:
            spacing, origin = self._grid(shape, spacing, origin, dtype)
            problem = None
        except Error as e:
            problem = str(e)
        _check_all_ranks(self.comm, problem)
        self._flags = dict(flags)
        self._argv = flags_to_argv(self._flags)
        session = ctypes.c_void_p()
        argc, argv = _c_argv(self._argv)
        rc = self._lib.ivr_create(handle, argc, argv, ctypes.byref(session))
        if not session:
            raise Error("ivr_create: out of memory")
        self._session = session
        if rc != 0:
            self._fail_and_close()
        grid = (_INT3(*self.shape[::-1]), _TYPES[self._render_dtype], _DOUBLE3(*spacing[::-1]), _DOUBLE3(*origin[::-1]))
        if self._lib.ivr_set_grid(self._session, *grid) != 0:
            self._fail_and_close()

    def _grid(self, shape, spacing, origin, dtype):
        """Checks and keeps the grid's shape and type; spacing and origin as floats."""
        self.shape = _triple(shape, "shape", int)
        if any(n < 1 for n in self.shape):
            raise Error(f"shape {self.shape}: every axis needs at least one voxel")
        try:
            self.dtype = np.dtype(dtype)
        except TypeError:
            raise Error(f"dtype {dtype!r} is not a numpy type ({_TYPE_NAMES})") from None
        self._render_dtype = np.dtype(np.float32) if self.dtype == np.float64 else self.dtype
        if self._render_dtype not in _TYPES:
            raise Error(f"dtype {self.dtype} is not one ivr renders: {_TYPE_NAMES}")
        return _triple(spacing, "spacing", float), _triple(origin, "origin", float)

    # -- helpers --

    def _message(self):
        msg = self._lib.ivr_error(self._session)
        return msg.decode(errors="replace") if msg else "ivr: unknown error"

    def _fail_and_close(self):
        msg = self._message()
        self.close()
        raise Error(msg)

    def _call(self, fn, *args):
        if self._session is None:
            raise Error("the renderer is closed")
        if fn(self._session, *args) != 0:
            raise Error(self._message())

    # -- the public methods --

    def set_flags(self, **flags):
        """Changes flags (keywords as for the constructor; None drops one).
        What the change leaves valid is kept: a new camera renders with the
        same kernels, data and compositing plan. Collective."""
        merged = dict(self._flags)
        merged.update(flags)
        merged = {k: v for k, v in merged.items() if v is not None}
        argv = flags_to_argv(merged)
        if argv != self._argv:
            argc, c_argv = _c_argv(argv)
            self._call(self._lib.ivr_set_options, argc, c_argv)
            self._flags, self._argv = merged, argv
        return self

    @property
    def flags(self):
        """The flags now in force, as keywords."""
        return dict(self._flags)

    def render(self, array, origin=(0, 0, 0), path=None, **flags):
        """Renders one frame of the grid. Collective.

        array   this rank's block of the grid: a 3-D numpy array (z, y, x)
                of the renderer's dtype, or None (or an empty array) on a
                rank holding nothing. It may be a view, e.g. the interior
                a[1:-1, 1:-1, 1:-1] of an array with ghost layers: its
                strides are passed, nothing is copied; but a float64 block
                (of a float32 or float64 renderer) is converted to float32,
                a copy, and so is a block in another byte order. ivr reads
                it during this call only.
        origin  the block's first voxel in the grid, (z0, y0, x0). The
                blocks of all ranks must tile the grid without overlap.
        path    when given, rank 0 also writes the frame there as PNG.
        flags   flags for this frame and the next ones (as set_flags), e.g.
                view=(30, 20), tf="hot", size=(1024, 768).

        Returns the frame on rank 0, an (height, width, 3) uint8 array, row
        0 at the top; None on the other ranks."""
        if flags:
            self.set_flags(**flags)
        block, lo, size, problem = self._block(array, origin)
        _check_all_ranks(self.comm, problem)
        data = ctypes.c_void_p(block.ctypes.data if block is not None else None)
        strides = block.strides[::-1] if block is not None else (0, 0, 0)
        self._call(self._lib.ivr_set_block, _INT3(*lo[::-1]), _INT3(*size[::-1]), data, _PTRDIFF3(*strides))
        self._held = block
        self._call(self._lib.ivr_render, None if path is None else os.fsencode(path))
        return _image(self._lib, self._session)

    def _block(self, array, origin):
        """(block, lo, size, problem): the array as ivr takes it and this
        rank's problem with it (a message, or None)."""
        empty = (None, (0, 0, 0), (0, 0, 0), None)
        if array is None:
            return empty
        a = np.asarray(array)
        if a.ndim != 3:
            return empty[:3] + (f"the block has {a.ndim} dimensions, not 3 (z, y, x)",)
        if a.size == 0:
            return empty
        if not a.dtype.isnative:
            a = a.astype(a.dtype.newbyteorder("="))  # another byte order: a native copy
        if a.dtype != self._render_dtype and not (a.dtype == np.float64 and self._render_dtype == np.float32):
            return empty[:3] + (
                f"the block's dtype is {a.dtype}, the renderer's {self.dtype} (types ivr renders: {_TYPE_NAMES})",
            )
        if a.dtype != self._render_dtype:
            a = a.astype(self._render_dtype)
        try:
            lo = _triple(origin, "origin", int)
        except Error as e:
            return empty[:3] + (str(e),)
        size = tuple(int(n) for n in a.shape)
        for axis, name in enumerate("zyx"):
            if lo[axis] < 0 or lo[axis] + size[axis] > self.shape[axis]:
                return empty[:3] + (
                    f"the block at {lo} of shape {size} leaves the grid of shape {self.shape} "
                    f"along {name} ({lo[axis]}..{lo[axis] + size[axis] - 1} not in 0..{self.shape[axis] - 1})",
                )
        return a, lo, size, None

    def data_changed(self):
        """Says that the values of the last rendered block changed in place
        (the next render() sets the block again anyway). Collective."""
        self._call(self._lib.ivr_data_changed)

    def wanted_block(self):
        """(origin, shape), numpy order: the block this rank should hand to
        render() when it can read any part of the data cheaply (a numpy
        memmap, an h5py or zarr dataset). The blocks of all ranks tile the
        grid, about 1/N of it each, each within what this rank's share of
        the renderer needs: the rank reads no more than that. Collective.

            lo, shape = r.wanted_block()
            sl = tuple(slice(o, o + n) for o, n in zip(lo, shape))
            img = r.render(data[sl], origin=lo)"""
        lo, size = _INT3(), _INT3()
        self._call(self._lib.ivr_wanted_block, lo, size)
        return tuple(lo)[::-1], tuple(size)[::-1]

    def timings(self):
        """(total, load): seconds the last render spent on this rank, and
        its redistribution (load) share."""
        if self._session is None:
            raise Error("the renderer is closed")
        total, load = ctypes.c_double(0), ctypes.c_double(0)
        self._lib.ivr_timings(self._session, ctypes.byref(total), ctypes.byref(load))
        return total.value, load.value

    def close(self):
        """Frees the renderer (collective: every rank closes it). A second
        close() does nothing. Not done by the garbage collector, which
        cannot know that every rank collects at the same time."""
        if self._session is not None:
            self._lib.ivr_destroy(self._session)
            self._session = None
            self._held = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


def render_file(volume, comm=None, path=None, **flags):
    """Renders a volume file (a raw NRRD or an HDF5 dataset, as the ivr
    program takes) post hoc, with ivr's flags as keywords (module help:
    Flags). Collective over comm (default MPI.COMM_WORLD). With path, rank
    0 also writes the frame there as PNG. Returns the frame on rank 0, an
    (height, width, 3) uint8 array, None on the other ranks."""
    lib = _load()
    comm, handle = _comm_handle(comm)
    argc, argv = _c_argv(flags_to_argv(flags) + [os.fspath(volume)])
    session = ctypes.c_void_p()
    rc = lib.ivr_create(handle, argc, argv, ctypes.byref(session))
    if not session:
        raise Error("ivr_create: out of memory")
    try:
        if rc == 0:
            rc = lib.ivr_render(session, None if path is None else os.fsencode(path))
        if rc != 0:
            msg = lib.ivr_error(session)
            raise Error(msg.decode(errors="replace") if msg else "ivr: unknown error")
        return _image(lib, session)
    finally:
        lib.ivr_destroy(session)


def write_nrrd(path, array, spacing=(1.0, 1.0, 1.0), origin=(0.0, 0.0, 0.0)):
    """Writes a whole 3-D array (z, y, x) as a raw NRRD that ivr reads
    (docs/formats.md), for a post hoc render of a field rendered in situ:
    spacing (dz, dy, dx) and origin (z, y, x) as for Renderer. float64 is
    written as float32. Written to PATH.tmp, then renamed. Not collective:
    call it on the rank that holds the array."""
    a = np.asarray(array)
    if a.ndim != 3:
        raise Error(f"write_nrrd: the array has {a.ndim} dimensions, not 3 (z, y, x)")
    if a.dtype == np.float64:
        a = a.astype(np.float32)
    names = {np.dtype(np.uint8): "uint8", np.dtype(np.uint16): "uint16", np.dtype(np.int16): "int16",
             np.dtype(np.float32): "float"}
    if a.dtype.newbyteorder("=") not in names:
        raise Error(f"write_nrrd: dtype {a.dtype} is not one ivr renders: {_TYPE_NAMES}")
    a = np.ascontiguousarray(a, dtype=a.dtype.newbyteorder("<"))
    sz, sy, sx = _triple(spacing, "spacing", float)
    oz, oy, ox = _triple(origin, "origin", float)
    nz, ny, nx = a.shape
    head = [f"NRRD0004", f"type: {names[a.dtype.newbyteorder('=')]}", "dimension: 3", f"sizes: {nx} {ny} {nz}"]
    head += [
        "space dimension: 3",
        f"space directions: ({sx!r},0,0) (0,{sy!r},0) (0,0,{sz!r})",
        f"space origin: ({ox!r},{oy!r},{oz!r})",
    ]
    if a.dtype.itemsize > 1:
        head.append("endian: little")
    head.append("encoding: raw")
    tmp = os.fspath(path) + ".tmp"
    with open(tmp, "wb") as f:
        f.write(("\n".join(head) + "\n\n").encode())
        a.tofile(f)
    os.replace(tmp, path)


def _triple(value, what, kind):
    try:
        t = tuple(kind(v) for v in value)
    except (TypeError, ValueError):
        raise Error(f"{what} must be three numbers (z, y, x), not {value!r}") from None
    if len(t) != 3:
        raise Error(f"{what} must be three numbers (z, y, x), not {len(t)}: {value!r}")
    return t
