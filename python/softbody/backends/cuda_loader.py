"""The one place that turns cuda/softbody.cu into loaded kernels, and the one table of
its shapes and flags.

Reads the source (a development checkout's file, else the copy embedded in the native
module), prepends a ``#line`` directive so NVRTC errors name lines of softbody.cu,
compiles it with NVRTC directly (``backends/nvrtc.py``: CuPy's own compile would add
``-ftz=true``) once per (device, mode), memoised and cached on disk, and loads the
cubin with CuPy. Every block size, tile shape and flag bit the kernels use reaches them
from the constants below, as ``-D`` options or template arguments. Nothing here imports
CuPy at import time; ``scripts/check_cuda_compile.py`` compiles the same source with the
same options and kernel names without CuPy or a GPU.
"""

from __future__ import annotations

import functools
import itertools
import os
from dataclasses import dataclass
from pathlib import Path

SOURCE_NAME = "softbody.cu"
#: Environment variable naming a .cu file to use instead of the packaged source.
SOURCE_ENV = "SOFTBODY_CUDA_SOURCE"

MODES = ("parity", "fast")

#: Bits of the one-byte-per-point special mask.
SPECIAL_PINNED = 1
SPECIAL_FORCED = 2
#: Threads per block of the velocity read-out.
VELOCITY_BLOCK = 256
#: Threads per block of the extended step (one thread per point).
EXTENDED_BLOCK = 256
#: Most circles the extended step takes (rust/extras.rs MAX_CIRCLES, config.MAX_CIRCLES).
MAX_CIRCLES = 16
#: Bits of the extended step's ``features`` word: which extra terms run.
EXT_SHEAR = 1
EXT_BEND = 2
EXT_TEAR = 4
EXT_OBSTACLES = 8
#: Spins (about 0.1 us each) a block of the resident kernel waits at the grid barrier
#: before giving up (then the engine takes the multi-launch path).
BARRIER_SPINS = 1 << 21


@dataclass(frozen=True)
class StreamShape:
    """stream_kernel's launch: P columns per lane, WARPS per block, rows per warp."""

    points_per_lane: int
    warps: int
    segment_rows: int


@dataclass(frozen=True)
class ResidentShape:
    """resident_kernel's tile (interior tx x ty points) and threads per block."""

    tx: int
    ty: int
    threads: int


#: Steps per launch of stream_kernel -> its shape. Measured on an H100
#: (docs/gpu-design.md, benches/results/).
STREAM_SHAPES: dict[int, StreamShape] = {
    1: StreamShape(2, 4, 64),
    2: StreamShape(2, 4, 64),
    4: StreamShape(2, 4, 128),
    8: StreamShape(2, 4, 128),
}
#: steps_per_pass values the CUDA engine accepts.
STEPS_PER_PASS: tuple[int, ...] = tuple(sorted(STREAM_SHAPES))
#: Steps per pass of the resident kernel, and its tiles, smallest first: a grid runs
#: resident with the first tile that needs no more blocks than the card has
#: multiprocessors.
RESIDENT_DEPTH = 8
RESIDENT_SHAPES: tuple[ResidentShape, ...] = (
    ResidentShape(16, 16, 256),
    ResidentShape(32, 16, 512),
)

#: NVRTC options per mode (nvrtc_options adds the target).
#: parity: no implicit fused multiply-add, IEEE operations, denormals kept: the exact
#: float32 arithmetic of docs/step-contract.md, bit-identical to the Rust engine.
#: fast: FMA and approximate maths, checked against a float64 reference instead.
_DEFINES = (
    f"-DSOFTBODY_SPECIAL_PINNED={SPECIAL_PINNED}",
    f"-DSOFTBODY_SPECIAL_FORCED={SPECIAL_FORCED}",
    f"-DSOFTBODY_VELOCITY_BLOCK={VELOCITY_BLOCK}",
    f"-DSOFTBODY_BARRIER_SPINS={BARRIER_SPINS}u",
    f"-DSOFTBODY_EXTENDED_BLOCK={EXTENDED_BLOCK}",
    f"-DSOFTBODY_MAX_CIRCLES={MAX_CIRCLES}",
    f"-DSOFTBODY_EXT_SHEAR={EXT_SHEAR}",
    f"-DSOFTBODY_EXT_BEND={EXT_BEND}",
    f"-DSOFTBODY_EXT_TEAR={EXT_TEAR}",
    f"-DSOFTBODY_EXT_OBSTACLES={EXT_OBSTACLES}",
)
COMPILE_OPTIONS: dict[str, tuple[str, ...]] = {
    "parity": (
        "-std=c++17",
        "-fmad=false",
        "-prec-sqrt=true",
        "-prec-div=true",
        "-ftz=false",
        "-DSOFTBODY_FAST=0",
        *_DEFINES,
    ),
    "fast": ("-std=c++17", "--use_fast_math", "-DSOFTBODY_FAST=1", *_DEFINES),
}

_BOOL = ("false", "true")


def stream_name(k: int, ext: bool, vel: bool) -> str:
    s = STREAM_SHAPES[k]
    return (
        f"softbody::stream_kernel<{k}, {s.points_per_lane}, {s.warps}, {_BOOL[ext]}, {_BOOL[vel]}>"
    )


def resident_name(shape: ResidentShape, ext: bool) -> str:
    return (
        f"softbody::resident_kernel<{RESIDENT_DEPTH}, {shape.tx}, {shape.ty}, "
        f"{shape.threads}, {_BOOL[ext]}>"
    )


VELOCITY_KERNEL = "softbody::velocity_kernel"
CONTROL_KERNEL = "softbody::set_control"


def kernel_names() -> tuple[str, ...]:
    """Every kernel instantiation the engine may launch (the same list in both modes)."""
    names = [VELOCITY_KERNEL, CONTROL_KERNEL]
    for k, ext in itertools.product(sorted(STREAM_SHAPES), (False, True)):
        names.append(stream_name(k, ext, False))
        if k == 1:
            names.append(stream_name(k, ext, True))
    for shape, ext in itertools.product(RESIDENT_SHAPES, (False, True)):
        names.append(resident_name(shape, ext))
    return tuple(names)


#: The mode the extended step is compiled in, whichever backend runs it ("cuda" or
#: "cuda-fast"): exact, so both are bit-identical to the CPU engine with extras.
EXTENDED_MODE = "parity"


def extended_name(ext: bool, vel: bool) -> str:
    return f"softbody::extended_kernel<{_BOOL[ext]}, {_BOOL[vel]}>"


def extended_kernel_names() -> tuple[str, ...]:
    """The kernels of the extended step's module (compiled in EXTENDED_MODE only): its
    four instantiations and the velocity read-out."""
    names = [VELOCITY_KERNEL]
    for ext, vel in itertools.product((False, True), (False, True)):
        names.append(extended_name(ext, vel))
    return tuple(names)


def source_path() -> Path | None:
    """The .cu file of a development checkout (or $SOFTBODY_CUDA_SOURCE), if there is one."""
    override = os.environ.get(SOURCE_ENV)
    if override:
        return Path(override)
    path = Path(__file__).resolve().parents[3] / "cuda" / SOURCE_NAME
    return path if path.is_file() else None


def read_source() -> str:
    """The kernel source with a #line directive, so compiler messages name softbody.cu.

    A checkout's cuda/softbody.cu wins (it is what a developer just edited); an
    installed wheel uses the copy embedded in softbody._core.
    """
    path = source_path()
    if path is not None:
        text = path.read_text(encoding="utf-8")
    else:
        try:
            from .. import _core

            text = _core.cuda_source()
        except (ImportError, AttributeError) as exc:
            raise FileNotFoundError(
                f"no CUDA source: {SOURCE_NAME} is neither in a checkout nor embedded in "
                f"softbody._core ({exc}); reinstall softbody"
            ) from exc
    return f'#line 1 "{SOURCE_NAME}"\n{text}'


def nvrtc_options(mode: str, target: str) -> tuple[str, ...]:
    """Every option NVRTC gets for ``mode``: the target (``sm_90`` gives a cubin,
    ``compute_90`` PTX), then the mode's options. Nothing is appended after them."""
    return (f"-arch={target}", *COMPILE_OPTIONS[mode])


def target_for(capability: int, supported: tuple[int, ...]) -> str:
    """The device's own architecture where NVRTC knows it (a cubin), else PTX of the
    newest one NVRTC knows below it, for the driver to finish."""
    if capability in supported:
        return f"sm_{capability}"
    older = [a for a in supported if a <= capability]
    if not older:
        from ..errors import BackendUnavailableError

        raise BackendUnavailableError(
            f"this NVRTC compiles for {min(supported)}..{max(supported)}, not for the "
            f"GPU's compute capability {capability}; install a CuPy built for an older CUDA"
        )
    return f"compute_{max(older)}"


class Kernels:
    """A loaded module: ``get_function(name expression)`` gives CuPy's RawKernel, loaded
    on the current device at once (so never while a graph is being captured)."""

    def __init__(self, module, lowered: dict[str, str]) -> None:
        self._module = module
        self.lowered = lowered

    def get_function(self, name: str):
        return self._module.get_function(self.lowered[name])


@functools.cache
def _module(device_id: int, mode: str, names: tuple[str, ...]) -> Kernels:
    import cupy

    from . import nvrtc

    api = nvrtc.CupyNvrtc()
    with cupy.cuda.Device(device_id) as device:
        capability = int(device.compute_capability)
        target = target_for(capability, tuple(api.supported_archs()))
        options = nvrtc_options(mode, target)
        path, lowered = nvrtc.cached_module(api, read_source(), SOURCE_NAME, options, names)
        return Kernels(cupy.RawModule(path=str(path)), lowered)


def load_module(mode: str, device_id: int | None = None, names: tuple[str, ...] | None = None):
    """The loaded kernels of ``mode`` on a device (default: the current one)."""
    if mode not in COMPILE_OPTIONS:
        from ..errors import ConfigError

        raise ConfigError("mode", mode, f"one of {', '.join(MODES)}")
    import cupy

    dev = cupy.cuda.runtime.getDevice() if device_id is None else int(device_id)
    return _module(dev, mode, kernel_names() if names is None else tuple(names))
