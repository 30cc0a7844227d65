"""A NumPy stand-in for the part of CuPy that the CUDA engine's extended path uses
(scripts/host_emulation/run.sh): arrays in host memory, and extended_kernel run from
cuda/softbody.cu compiled for the host ($SOFTBODY_HOST_EMULATION). Not CuPy."""

import ctypes
import os
import re
import types

import numpy

_lib = ctypes.CDLL(os.environ["SOFTBODY_HOST_EMULATION"])
_lib.run_ext.argtypes = (
    [ctypes.c_int, ctypes.c_int]
    + [ctypes.c_void_p] * 7
    + [ctypes.c_ulonglong, ctypes.c_int, ctypes.c_void_p, ctypes.c_int]
)
float32, uint8, int32, uint32, uint64 = (
    numpy.float32,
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


def asarray(a):
    return ndarray(numpy.array(a._a if isinstance(a, ndarray) else a))


class _Context:
    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return False


class Device(_Context):
    def __init__(self, i=0):
        self.id = i


class Stream(_Context):
    def __init__(self, non_blocking=False):
        pass

    def synchronize(self):
        pass

    def begin_capture(self):
        pass

    def end_capture(self):
        return _Graph()


class _Kernel:
    kernel = None

    def __init__(self, name):
        self.name = name
        m = re.fullmatch(r"softbody::extended_kernel<(true|false), (true|false)>", name)
        self.flags = None if m is None else (m.group(1) == "true", m.group(2) == "true")

    def __call__(self, grid, block, args):
        if self.name == "softbody::velocity_kernel":
            prev, cur, out, _, dt = args
            out._a[...] = (cur._a - prev._a) / numpy.float32(dt)
            return
        if self.flags is None:
            if os.environ.get("SOFTBODY_HOST_SMOKE"):
                _check_args(self.name, grid, block, args)
                return  # smoke mode: the host code runs, the kernel does nothing
            raise NotImplementedError(f"{self.name} does not run on the host emulation")
        x, prev, cur, out, broken, broken_out, sp, step, op, status = args
        assert x.dtype.itemsize == _lib.ext_size() and sp.dtype.itemsize == _lib.sp_size()
        ptrs = [a.data.ptr for a in (prev, cur, out, broken, broken_out)]
        _lib.run_ext(
            int(self.flags[0]),
            int(self.flags[1]),
            x.ctypes.data,
            *ptrs,
            sp.ctypes.data,
            int(step),
            int(op),
            status.data.ptr,
            int(grid[0]),
        )


def _check_args(name, grid, block, args):
    """Smoke mode's only check of a launch: a sane shape and arguments CuPy can pass."""
    assert all(isinstance(g, int) and g >= 1 for g in grid), (name, grid)
    assert all(isinstance(b, int) and b >= 1 for b in block), (name, block)
    for a in args:
        assert isinstance(a, (ndarray, numpy.ndarray, numpy.generic, int, float)), (name, type(a))


class _Graph:
    def launch(self, stream=None):
        pass


class RawModule:
    def __init__(self, code=None, options=(), backend="nvrtc", name_expressions=()):
        self.names = list(name_expressions)

    def compile(self):
        pass

    def get_function(self, name):
        assert name in self.names, name
        return _Kernel(name)


cuda = types.SimpleNamespace(
    Device=Device,
    Stream=Stream,
    alloc_pinned_memory=bytearray,
    runtime=types.SimpleNamespace(
        getDevice=lambda: 0,
        getDeviceCount=lambda: 1,
        getDeviceProperties=lambda i: {"name": b"host emulation", "multiProcessorCount": 132},
    ),
    nvrtc=types.SimpleNamespace(getVersion=lambda: (12, 9)),
)
