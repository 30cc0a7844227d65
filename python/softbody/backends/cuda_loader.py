"""The one place that turns cuda/softbody.cu into loaded kernels.

Reads the source (a development checkout's file, else the copy embedded in the native
module), prepends a ``#line`` directive so NVRTC errors name lines of softbody.cu, and
compiles it with CuPy's ``RawModule`` once per (device, mode), memoised. Nothing here
imports CuPy at import time; ``scripts/check_cuda_compile.py`` uses the same source,
options and kernel names without CuPy or a GPU.
"""

from __future__ import annotations

import functools
import itertools
import os
from pathlib import Path

SOURCE_NAME = "softbody.cu"
#: Environment variable naming a .cu file to use instead of the packaged source.
SOURCE_ENV = "SOFTBODY_CUDA_SOURCE"

MODES = ("parity", "fast")

#: NVRTC options per mode (CuPy adds the -arch of the device it compiles for).
#: parity: no fused multiply-add, IEEE sqrt and division, denormals kept: the exact
#: float32 arithmetic of docs/step-contract.md, bit-identical to the Rust engine.
#: fast: FMA and approximate maths, checked against a float64 reference instead.
COMPILE_OPTIONS: dict[str, tuple[str, ...]] = {
    "parity": (
        "-std=c++17",
        "-fmad=false",
        "-prec-sqrt=true",
        "-prec-div=true",
        "-ftz=false",
        "-DSOFTBODY_FAST=0",
    ),
    "fast": ("-std=c++17", "--use_fast_math", "-DSOFTBODY_FAST=1"),
}

#: Steps per launch of fused_kernel, with its tile (interior width, height) and
#: threads per block. 1 means one step per launch (step_kernel + fixup_kernel).
#: Measured on an H100 (docs/gpu-design.md): K=4 is fastest in fast mode from 64^2 to
#: 16384^2; K=6 was never best and is not built.
FUSED_TILES: dict[int, tuple[int, int, int]] = {
    2: (64, 16, 256),
    4: (64, 32, 512),
    8: (64, 32, 512),
}

#: steps_per_pass values the CUDA engine accepts: 1 (one step per launch) or a fused K.
STEPS_PER_PASS: tuple[int, ...] = (1, *sorted(FUSED_TILES))

_BOOL = ("false", "true")


def step_name(velocity: bool, gravity: bool, external: bool) -> str:
    return f"softbody::step_kernel<{_BOOL[velocity]}, {_BOOL[gravity]}, {_BOOL[external]}>"


def fixup_name(velocity: bool, gravity: bool, external: bool) -> str:
    return f"softbody::fixup_kernel<{_BOOL[velocity]}, {_BOOL[gravity]}, {_BOOL[external]}>"


def fused_name(k: int, tile: tuple[int, int, int], gravity: bool, external: bool) -> str:
    tx, ty, nt = tile
    return f"softbody::fused_kernel<{k}, {tx}, {ty}, {nt}, {_BOOL[gravity]}, {_BOOL[external]}>"


VELOCITY_KERNEL = "softbody::velocity_kernel"
CONTROL_KERNEL = "softbody::set_control"


def kernel_names(tiles: dict[int, tuple[int, int, int]] | None = None) -> tuple[str, ...]:
    """Every kernel instantiation the engine may launch (the same list in both modes)."""
    tiles = FUSED_TILES if tiles is None else tiles
    names = [VELOCITY_KERNEL, CONTROL_KERNEL]
    for v, g, e in itertools.product((False, True), repeat=3):
        names += [step_name(v, g, e), fixup_name(v, g, e)]
    for k in sorted(tiles):
        for g, e in itertools.product((False, True), repeat=2):
            names.append(fused_name(k, tiles[k], g, e))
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


@functools.cache
def _module(device_id: int, mode: str, names: tuple[str, ...]):
    import cupy

    with cupy.cuda.Device(device_id):
        module = cupy.RawModule(
            code=read_source(),
            options=COMPILE_OPTIONS[mode],
            backend="nvrtc",
            name_expressions=list(names),
        )
        module.compile()
    return module


def load_module(mode: str, device_id: int | None = None, names: tuple[str, ...] | None = None):
    """The compiled RawModule for ``mode`` on a device (default: the current one)."""
    if mode not in COMPILE_OPTIONS:
        raise ValueError(f"mode {mode!r} is not one of {', '.join(MODES)}")
    import cupy

    dev = cupy.cuda.runtime.getDevice() if device_id is None else int(device_id)
    return _module(dev, mode, kernel_names() if names is None else tuple(names))
