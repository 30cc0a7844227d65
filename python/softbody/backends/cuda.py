"""The CUDA backend (placeholder until the CUDA engine lands)."""

from __future__ import annotations


def unavailable_reason() -> str | None:
    return "the CUDA engine is not built yet"


class CudaEngine:  # pragma: no cover - replaced by the CUDA engine
    def __init__(self, *args, **kwargs) -> None:
        raise NotImplementedError
