"""Backend registry: which engines exist and how to make one."""

from __future__ import annotations

from ..config import Config
from ..errors import BackendUnavailableError, ConfigError

#: "cuda-fast" is the CUDA engine in its fast mode (FMA, several steps per launch): not
#: bit-identical to "cpu", but within a stated tolerance of a float64 reference.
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


def create_engine(backend: str, cfg: Config, threads: int | None, positions, velocities, pinned):
    if backend == "cpu":
        reason = cpu_unavailable_reason()
        if reason is not None:
            raise BackendUnavailableError(reason)
        from .cpu import CpuEngine

        return CpuEngine(cfg, threads, positions, velocities, pinned)
    if backend in ("cuda", "cuda-fast"):
        from . import cuda

        reason = cuda.unavailable_reason()
        if reason is not None:
            raise BackendUnavailableError(f"backend {backend!r} is not available: {reason}")
        mode = "fast" if backend == "cuda-fast" else "parity"
        return cuda.CudaEngine(cfg, threads, positions, velocities, pinned, mode=mode)
    raise ConfigError("backend", backend, f"one of {', '.join(BACKENDS)}")
