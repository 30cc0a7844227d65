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
#: The contract header softbody.cu includes (generated from rust/contract.rs).
HEADER_NAME = "contract.h"
#: Environment variable naming a .cu file to use instead of the packaged source.
SOURCE_ENV = "SOFTBODY_CUDA_SOURCE"

MODES = ("parity", "fast")

#: Threads per block of the velocity read-out.
VELOCITY_BLOCK = 256
#: Threads per block of the one-thread-per-mass step (point_kernel).
POINT_BLOCK = 256
#: Threads per block of the extended step (one thread per point).
EXTENDED_BLOCK = 256
#: Spins (about 0.1 us each) a block of the resident kernel waits at the grid barrier
#: before giving up (then the engine takes the multi-launch path).
BARRIER_SPINS = 1 << 21


@dataclass(frozen=True)
class FusedLaunch:
    """A launch of fused_kernel: k steps, P columns per lane, WARPS per block and the rows
    each warp sweeps."""

    k: int
    points_per_lane: int
    warps: int
    segment_rows: int


@dataclass(frozen=True)
class ResidentShape:
    """resident_kernel's steps per pass, tile (interior tx x ty points) and threads per
    block."""

    depth: int
    tx: int
    ty: int
    threads: int


@dataclass(frozen=True)
class ClusterShape:
    """cluster_kernel's blocks (one cluster), threads per block, points per thread and
    widest grid. One step per barrier."""

    blocks: int
    threads: int
    per_thread: int
    max_cols: int
    depth: int = 1

    def fits(self, rows: int, cols: int) -> bool:
        band = -(-rows // self.blocks)
        return cols <= self.max_cols and band * cols <= self.threads * self.per_thread


# The tables below are chosen from scripts/gpu_tune.py's sweeps (their JSON is in
# benches/results/, the choice explained in docs/gpu-design.md).

#: fused_kernel's instantiations: (steps per launch, columns per lane) -> warps per block.
#: One step per launch is point_kernel: the specification's design, one thread per mass.
FUSED_SHAPES: dict[tuple[int, int], int] = {(2, 1): 4, (4, 1): 4, (4, 2): 4, (6, 2): 4, (8, 2): 4}
#: steps_per_pass values the CUDA engine accepts.
STEPS_PER_PASS: tuple[int, ...] = (1, *sorted({k for k, _ in FUSED_SHAPES}))
#: Up to this many points a 4-step launch gives each lane one column, per mode (more
#: strips, so more warps for a small grid; exact arithmetic keeps more values live, and
#: two columns a lane then cost more than they save at every size); above it two.
ONE_COLUMN_POINTS = {"parity": 1 << 62, "fast": 1 << 20}
#: Rows each warp sweeps, per mode: (most points, segment rows), first fit. Short
#: segments give a small grid enough warps to fill the card; long ones spend less of a
#: big grid's work on the halo.
SEGMENT_ROWS: dict[str, tuple[tuple[int, int], ...]] = {
    "parity": ((1 << 20, 32), (1 << 24, 64), (1 << 62, 128)),
    "fast": ((1 << 22, 32), (1 << 62, 128)),
}
#: steps_per_pass when none is asked for and the grid is not resident, per mode:
#: (most points, steps per launch), first fit.
DEFAULT_DEPTH: dict[str, tuple[tuple[int, int], ...]] = {
    "parity": ((1 << 62, 4),),
    "fast": ((1 << 62, 4),),
}
#: The resident kernel's shapes, in order of preference: a grid runs resident with the
#: first whose tiles need no more blocks than the card has multiprocessors.
RESIDENT_SHAPES: tuple[ResidentShape, ...] = (
    ResidentShape(8, 8, 8, 576),
    ResidentShape(8, 32, 16, 768),
    ResidentShape(4, 64, 32, 960),
)


#: The cluster kernel's shapes (compute capability 9.0 and later), in order of
#: preference: a grid runs in one cluster with the first that holds it, else resident.
#: Clusters of more than PORTABLE_CLUSTER blocks are "non-portable": a card may refuse
#: them, and the engine then takes the next shape that is portable.
CLUSTER_SHAPES: tuple[ClusterShape, ...] = (
    ClusterShape(16, 256, 1, 128),
    ClusterShape(16, 1024, 1, 256),
    ClusterShape(8, 512, 1, 128),
)
#: The oldest compute capability with thread-block clusters.
CLUSTER_CAPABILITY = 90
#: The cluster size every such card launches.
PORTABLE_CLUSTER = 8


def fused_launch(rows: int, cols: int, k: int, mode: str = "parity") -> FusedLaunch:
    """How fused_kernel runs k steps per launch on a rows x cols grid."""
    points = rows * cols
    p = 1 if k == 2 or (k == 4 and points <= ONE_COLUMN_POINTS[mode]) else 2
    seg = next(rows_ for most, rows_ in SEGMENT_ROWS[mode] if points <= most)
    return FusedLaunch(k, p, FUSED_SHAPES[(k, p)], seg)


def default_depth(rows: int, cols: int, mode: str) -> int:
    """The steps per launch the engine takes for a rows x cols grid by default."""
    return next(k for most, k in DEFAULT_DEPTH[mode] if rows * cols <= most)


#: NVRTC options per mode (nvrtc_options adds the target).
#: parity: no implicit fused multiply-add, IEEE operations, denormals kept: the exact
#: float32 arithmetic of docs/step-contract.md, bit-identical to the Rust engine.
#: fast: FMA and approximate maths, checked against a float64 reference instead.
_DEFINES = (
    f"-DSOFTBODY_VELOCITY_BLOCK={VELOCITY_BLOCK}",
    f"-DSOFTBODY_BARRIER_SPINS={BARRIER_SPINS}u",
    f"-DSOFTBODY_POINT_BLOCK={POINT_BLOCK}",
    f"-DSOFTBODY_EXTENDED_BLOCK={EXTENDED_BLOCK}",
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


def point_name(ext: bool, vel: bool) -> str:
    """point_kernel: one thread per mass, one step per launch."""
    return f"softbody::point_kernel<{_BOOL[ext]}, {_BOOL[vel]}>"


def fused_name(k: int, points_per_lane: int, ext: bool) -> str:
    """fused_kernel: k steps per launch, points_per_lane columns per lane."""
    warps = FUSED_SHAPES[(k, points_per_lane)]
    return f"softbody::fused_kernel<{k}, {points_per_lane}, {warps}, {_BOOL[ext]}, false>"


def resident_name(shape: ResidentShape, ext: bool) -> str:
    return (
        f"softbody::resident_kernel<{shape.depth}, {shape.tx}, {shape.ty}, "
        f"{shape.threads}, {_BOOL[ext]}>"
    )


def cluster_name(shape: ClusterShape, ext: bool) -> str:
    return (
        f"softbody::cluster_kernel<{shape.blocks}, {shape.threads}, {shape.per_thread}, "
        f"{shape.max_cols}, {_BOOL[ext]}>"
    )


VELOCITY_KERNEL = "softbody::velocity_kernel"
CONTROL_KERNEL = "softbody::set_control"
#: One step of every member of an ensemble (backends/cuda_ensemble.py).
ENSEMBLE_KERNEL = "softbody::ensemble_kernel"


def kernel_names() -> tuple[str, ...]:
    """Every kernel instantiation the engine may launch (the same list in both modes)."""
    names = [VELOCITY_KERNEL, CONTROL_KERNEL, ENSEMBLE_KERNEL]
    for ext, vel in itertools.product((False, True), (False, True)):
        names.append(point_name(ext, vel))
    for (k, p), ext in itertools.product(sorted(FUSED_SHAPES), (False, True)):
        names.append(fused_name(k, p, ext))
    for shape, ext in itertools.product(RESIDENT_SHAPES, (False, True)):
        names.append(resident_name(shape, ext))
    for shape, ext in itertools.product(CLUSTER_SHAPES, (False, True)):
        names.append(cluster_name(shape, ext))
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
    """The kernel source with #line directives, so compiler messages name softbody.cu,
    and the contract header (cuda/contract.h, as softbody._core writes it) in place of
    its #include: NVRTC is given one self-contained text.

    A checkout's cuda/softbody.cu wins (it is what a developer just edited); an
    installed wheel uses the copy embedded in softbody._core.
    """
    from .. import _core

    path = source_path()
    if path is not None:
        text = path.read_text(encoding="utf-8")
    else:
        try:
            text = _core.cuda_source()
        except (ImportError, AttributeError) as exc:
            raise FileNotFoundError(
                f"no CUDA source: {SOURCE_NAME} is neither in a checkout nor embedded in "
                f"softbody._core ({exc}); reinstall softbody"
            ) from exc
    include = f'#include "{HEADER_NAME}"\n'
    if text.count(include) != 1:
        raise FileNotFoundError(f"{SOURCE_NAME} must include {HEADER_NAME} once")
    before, after = text.split(include)
    line = before.count("\n") + 2
    return (
        f'#line 1 "{SOURCE_NAME}"\n{before}#line 1 "{HEADER_NAME}"\n'
        f'{_core.cuda_contract_header()}#line {line} "{SOURCE_NAME}"\n{after}'
    )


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
