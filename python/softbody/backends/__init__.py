"""Backend registry: which engines exist and how to make one."""

from __future__ import annotations

import numpy as np

from ..config import Config
from ..errors import BackendUnavailableError, ConfigError
from .base import Engine

#: "cuda-fast" is the CUDA engine in its fast mode (FMA, several steps per launch): not
#: bit-identical to "cpu", but within a stated tolerance of a float64 reference. With
#: terms beyond the specification (``cfg.has_extras``) both CUDA backends run the exact
#: extended kernel, bit-identical to "cpu" (the documented slower path).
BACKENDS = ("cpu", "cuda", "cuda-fast")


def available_backends() -> list[str]:
    """The backends that can run on this machine, e.g. ["cpu", "cuda"]."""
    found = []
    if cpu_unavailable_reason() is None:
        found.append("cpu")
    from . import cuda

    if cuda.unavailable_reason() is None:
        found += ["cuda", "cuda-fast"]
    return found


def cpu_unavailable_reason() -> str | None:
    try:
        from .. import _core  # noqa: F401
    except ImportError as exc:  # pragma: no cover - only in a broken install
        return f"the native module softbody._core did not load ({exc}); reinstall softbody"
    return None


def steps_per_pass_options(backend: str) -> tuple[int, ...]:
    """The ``steps_per_pass`` values a backend accepts (``None``, the default, picks one).

    On "cpu" it is the temporal-blocking depth (steps each pass over memory advances);
    on "cuda"/"cuda-fast" the steps one kernel launch fuses. Results do not depend on it
    (on "cpu" and "cuda" they are bit-identical for every value).
    """
    check_backend(backend)
    if backend == "cpu":
        from .cpu import STEPS_PER_PASS

        return STEPS_PER_PASS
    from .cuda_loader import STEPS_PER_PASS as CUDA_STEPS_PER_PASS

    return CUDA_STEPS_PER_PASS


def check_backend(backend: object) -> str:
    if not isinstance(backend, str) or backend not in BACKENDS:
        raise ConfigError("backend", backend, f"one of {', '.join(BACKENDS)}")
    return backend


def check_steps_per_pass(backend: str, steps_per_pass: object) -> int | None:
    """``steps_per_pass`` validated for ``backend``: None or one of its options."""
    if steps_per_pass is None:
        return None
    allowed = steps_per_pass_options(backend)
    is_int = isinstance(steps_per_pass, (int, np.integer)) and not isinstance(steps_per_pass, bool)
    if not is_int or int(steps_per_pass) not in allowed:  # type: ignore[call-overload]
        raise ConfigError(
            "steps_per_pass", steps_per_pass, f"None or one of {allowed} on backend {backend!r}"
        )
    return int(steps_per_pass)  # type: ignore[call-overload]


def create_engine(
    backend: str,
    cfg: Config,
    threads: int | None,
    steps_per_pass: int | None,
    positions,
    velocities,
    pinned,
) -> Engine:
    check_backend(backend)
    steps_per_pass = check_steps_per_pass(backend, steps_per_pass)
    if backend == "cpu":
        reason = cpu_unavailable_reason()
        if reason is not None:
            raise BackendUnavailableError(reason)
        from .cpu import CpuEngine

        return CpuEngine(cfg, threads, steps_per_pass, positions, velocities, pinned)
    from . import cuda

    reason = cuda.unavailable_reason()
    if reason is not None:
        raise BackendUnavailableError(f"backend {backend!r} is not available: {reason}")
    mode = "fast" if backend == "cuda-fast" else "parity"
    return cuda.CudaEngine(
        cfg, threads, positions, velocities, pinned, mode=mode, steps_per_pass=steps_per_pass
    )
