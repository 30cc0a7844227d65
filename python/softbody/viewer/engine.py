"""What runs the physics, in words a readout can show: engine, device, threads."""

from __future__ import annotations

import platform
import re
import time
from dataclasses import asdict, dataclass

from .. import Config, Simulation, SimulationDiverged
from ..machine import available_cpus

SPEED_MIN_SECONDS = 0.3  # the sustained-speed measurement steps at least this long
ENGINE_NAMES = {"cpu": "CPU engine", "cuda": "CUDA engine", "cuda-fast": "CUDA engine (fast maths)"}


@dataclass(frozen=True)
class EngineInfo:
    """The engine behind a run and the machine it ran on."""

    backend: str
    device: str  # the CPU model or the GPU's name
    threads: int | None  # CPU worker threads; None on CUDA
    host: str = ""
    cores: int = 0

    @property
    def label(self) -> str:
        """e.g. 'CPU engine, 2 threads on 2 cores · Intel Xeon' or 'CUDA engine · NVIDIA H100'."""
        name = ENGINE_NAMES.get(self.backend, f"{self.backend} engine")
        if self.threads is not None:
            name += f", {self.threads} thread{'s' if self.threads != 1 else ''}"
            if self.cores:
                name += f" on {self.cores} core{'s' if self.cores != 1 else ''}"
        return f"{name} · {self.device}" if self.device else name

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> EngineInfo:
        return cls(**{k: d[k] for k in ("backend", "device", "threads", "host", "cores") if k in d})


def describe(sim: Simulation) -> EngineInfo:
    """The engine a Simulation runs on, with its device named."""
    backend = sim.backend
    name = sim.device_name
    device = name if backend.startswith("cuda") else short_cpu_name(name)
    return EngineInfo(
        backend=backend,
        device=device,
        threads=sim.threads if backend == "cpu" else None,
        host=platform.node(),
        cores=available_cpus(),
    )


def short_cpu_name(model: str) -> str:
    """'Intel(R) Xeon(R) CPU @ 2.20GHz' -> 'Intel Xeon 2.20GHz'."""
    text = re.sub(r"\((R|TM|tm|r)\)", "", model)
    text = re.sub(r"\b(CPU|Processor|\d+-Core)\b", "", text)
    text = text.replace("@", " ")
    return " ".join(text.split())


def sustained_speed(cfg: Config, backend: str, threads: int | None) -> float:
    """Steps per second of one long step() call on a fresh simulation of this grid."""
    sim = Simulation(cfg, backend=backend, threads=threads)
    try:
        sim.step(5)  # warm-up: pools, kernels, caches
        n = 8
        while True:
            t0 = time.perf_counter()
            sim.step(n)
            seconds = time.perf_counter() - t0
            if seconds >= SPEED_MIN_SECONDS or n >= 1 << 22:
                return n / seconds
            n *= 4
    except SimulationDiverged:
        return 0.0
