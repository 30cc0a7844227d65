"""A NumPy stand-in for the part of CuPy that the CUDA engine uses (tests/host_emulation/):
arrays in host memory, and the kernels of cuda/softbody.cu compiled for the host
(build.sh; $SOFTBODY_HOST_EMULATION names the folder of libemu-parity.so and
libemu-fast.so). A launch hands the library the bytes of each argument (as
cuLaunchKernel does); a stream being captured records its launches, arguments copied
by value then, and the graph replays them, the kernels reading memory as they run.
SOFTBODY_HOST_SMOKE=1: the stepping kernels do nothing. Not CuPy."""

import ctypes
import os
import time
import types

import numpy

# Only run.sh and run_parity.sh put this folder on the path, and they name the build: a
# process that finds it otherwise refuses it rather than stand in for a real CuPy.
_DIR = os.environ.get("SOFTBODY_HOST_EMULATION")
if not _DIR:
    raise ImportError(
        "this is the host emulation's stand-in for CuPy (tests/host_emulation/), not CuPy: "
        "it runs only under run.sh or run_parity.sh, which set $SOFTBODY_HOST_EMULATION"
    )
_LIBS: dict = {}


def _lib(mode):
    lib = _LIBS.get(mode)
    if lib is None:
        lib = ctypes.CDLL(os.path.join(_DIR, f"libemu-{mode}.so"))
        lib.emu_launch.argtypes = [ctypes.c_char_p] + [ctypes.c_uint] * 6 + [ctypes.c_void_p]
        lib.emu_arg_sizes.argtypes = [ctypes.c_char_p, ctypes.c_void_p, ctypes.c_int]
        _LIBS[mode] = lib
    return lib


float32, float64, uint8, int32, uint32, uint64 = (
    numpy.float32,
    numpy.float64,
    numpy.uint8,
    numpy.int32,
    numpy.uint32,
    numpy.uint64,
)


class _Data:
    def __init__(self, a):
        self.ptr = a.ctypes.data


class ndarray:
    def __init__(self, a):
        self._a = a

    shape = property(lambda s: s._a.shape)
    dtype = property(lambda s: s._a.dtype)
    size = property(lambda s: s._a.size)
    data = property(lambda s: _Data(s._a))
    nbytes = property(lambda s: s._a.nbytes)

    # The interchange protocols a CuPy array has (here: the host array's).
    @property
    def __cuda_array_interface__(self):
        return self._a.__array_interface__

    def __dlpack__(self, *args, **kwargs):
        return self._a.__dlpack__(*args, **kwargs)

    def reshape(self, *shape):
        return ndarray(self._a.reshape(*shape))

    def set(self, arr, stream=None):
        self._a[...] = arr

    def get(self, stream=None, out=None):
        if out is not None:
            out[...] = self._a
            return out
        return self._a.copy()

    def fill(self, v):
        self._a.fill(v)

    def copy(self):
        return ndarray(self._a.copy())

    def __getitem__(self, k):
        if isinstance(k, ndarray):
            return ndarray(self._a[k._a].copy())
        return ndarray(self._a[k])

    def __setitem__(self, k, v):
        k = k._a if isinstance(k, ndarray) else k
        self._a[k] = v._a if isinstance(v, ndarray) else v


def zeros(shape, dtype=float):
    return ndarray(numpy.zeros(shape, dtype))


def empty(shape, dtype=float):
    # NaN catches reads of unset data; smoke mode's kernels write nothing, so zeros there.
    nan = numpy.nan if not os.environ.get("SOFTBODY_HOST_SMOKE") else 0
    fill = nan if numpy.dtype(dtype).kind == "f" else 0
    return ndarray(numpy.full(shape, fill, dtype))


def full(shape, value, dtype=float):
    return ndarray(numpy.full(shape, value, dtype))


def ones(shape, dtype=float):
    return ndarray(numpy.ones(shape, dtype))


def empty_like(a):
    return ndarray(numpy.empty_like(a._a))


def copyto(dst, src):
    numpy.copyto(dst._a, src._a)


class _MemoryPool:
    def free_all_blocks(self):
        pass


def get_default_memory_pool():
    return _MemoryPool()


def asarray(a):
    return ndarray(numpy.array(a._a if isinstance(a, ndarray) else a))


class _Context:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


class Device(_Context):
    compute_capability = "90"

    def __init__(self, i=0):
        self.id = i

    def use(self):  # one emulated card: nothing to switch
        pass


_streams: list = []  # the streams entered, innermost last


class Stream(_Context):
    def __init__(self, non_blocking=False):
        self._capture = None

    def __enter__(self):
        _streams.append(self)
        return self

    def __exit__(self, *exc):
        _streams.pop()
        return False

    def synchronize(self):
        pass

    def begin_capture(self):
        assert self._capture is None, "capture already under way"
        self._capture = []

    def end_capture(self):
        graph, self._capture = _Graph(self._capture), None
        return graph


class Event:
    """Host-clock stand-in: the fake runs every launch synchronously, so an event's time
    is the host's when it is recorded."""

    def __init__(self, block=False, disable_timing=False, interprocess=False):
        self._t = None

    def record(self, stream=None):
        self._t = time.perf_counter()

    def synchronize(self):
        assert self._t is not None, "event never recorded"


def get_elapsed_time(start, stop):
    """Milliseconds, as CuPy's."""
    return 1e3 * (stop._t - start._t)


def _arg_bytes(a):
    """The bytes a launch passes for argument a (a device array: its address)."""
    if isinstance(a, ndarray):
        return numpy.array([a.data.ptr], dtype=numpy.uint64)
    if isinstance(a, numpy.ndarray):
        assert a.size == 1, a.shape  # a struct passed by value
        return numpy.ascontiguousarray(a).copy()
    if isinstance(a, numpy.generic):
        return numpy.array(a)
    raise TypeError(f"kernel argument of type {type(a).__name__}: pass NumPy scalars")


class CUDADriverError(RuntimeError):
    pass


def _func_set_attribute(ptr, attribute, value):
    # $EMU_PORTABLE_CLUSTERS=1: a card that refuses clusters of more than 8 blocks.
    if attribute == 14 and os.environ.get("EMU_PORTABLE_CLUSTERS"):
        raise CUDADriverError("CUDA_ERROR_NOT_SUPPORTED: non-portable cluster size")


class _Kernel:
    kernel = types.SimpleNamespace(ptr=0)  # the CUfunction (nothing to point at here)
    num_regs = 0  # what CuPy's RawKernel reports (nothing to report here)
    local_size_bytes = 0

    def __init__(self, name, mode):
        self.name = name
        self.mode = mode
        lib = _lib(mode)
        sizes = (ctypes.c_int * 32)()
        count = lib.emu_arg_sizes(name.encode(), sizes, 32)
        assert count >= 0, f"{name} is not in the host emulation's {mode} library"
        self.sizes = list(sizes[:count])

    def __call__(self, grid, block, args):
        _check_args(self.name, grid, block, args)
        smoke = os.environ.get("SOFTBODY_HOST_SMOKE")
        stepping = ("point_kernel", "fused_kernel", "resident_kernel", "cluster_kernel")
        if smoke and any(k in self.name for k in stepping):
            return  # smoke mode: the host code runs, these kernels do nothing
        assert len(args) == len(self.sizes), (self.name, len(args), self.sizes)
        packed = [_arg_bytes(a) for a in args]
        for i, (b, size) in enumerate(zip(packed, self.sizes, strict=True)):
            assert b.nbytes == size, (self.name, i, b.dtype, size)
        launch = (self, tuple(grid), tuple(block), packed)
        stream = _streams[-1] if _streams else None
        if stream is not None and stream._capture is not None:
            stream._capture.append(launch)
        else:
            _run(launch)


def _run(launch):
    kernel, grid, block, packed = launch
    ptrs = (ctypes.c_void_p * max(1, len(packed)))(*[b.ctypes.data for b in packed])
    rc = _lib(kernel.mode).emu_launch(kernel.name.encode(), *grid, *block, ptrs)
    assert rc == 0, kernel.name


def _check_args(name, grid, block, args):
    """A sane shape and arguments CuPy can pass."""
    assert len(grid) == 3 and len(block) == 3, (name, grid, block)
    assert all(isinstance(g, int) and g >= 1 for g in grid), (name, grid)
    assert all(isinstance(b, int) and b >= 1 for b in block), (name, block)
    for a in args:
        assert isinstance(a, (ndarray, numpy.ndarray, numpy.generic)), (name, type(a))


class _Graph:
    def __init__(self, launches):
        self._launches = launches

    def launch(self, stream=None):
        for launch in self._launches:
            _run(launch)


class RawModule:
    """Loads what the fake NVRTC (cupy_backends.cuda.libs.nvrtc) wrote: the mode and
    the name expressions. The engine must compile itself: CuPy's own compile from
    code= would append -ftz=true (backends/nvrtc.py), so code= is refused here."""

    def __init__(self, *, code=None, path=None, options=(), backend="nvrtc", name_expressions=None):
        assert code is None and path is not None, "compile with NVRTC, load the cubin by path"
        import json

        with open(path, "rb") as f:
            made = json.loads(f.read())
        self.mode = made["mode"]
        self.names = set(made["names"])

    def get_function(self, name):
        assert name in self.names, name  # the lowered name the fake NVRTC gave
        return _Kernel(name, self.mode)


cuda = types.SimpleNamespace(
    Device=Device,
    Stream=Stream,
    Event=Event,
    get_elapsed_time=get_elapsed_time,
    alloc_pinned_memory=bytearray,
    runtime=types.SimpleNamespace(
        getDevice=lambda: 0,
        getDeviceCount=lambda: 1,
        getDeviceProperties=lambda i: {
            "name": b"host emulation",
            "multiProcessorCount": 132,
            "totalGlobalMem": 1 << 30,
            "major": 9,
            "minor": 0,
        },
        runtimeGetVersion=lambda: 12090,
        driverGetVersion=lambda: 12090,
    ),
    nvrtc=types.SimpleNamespace(getVersion=lambda: (12, 9)),
    driver=types.SimpleNamespace(
        CUDADriverError=CUDADriverError, funcSetAttribute=_func_set_attribute
    ),
)
