"""The CUDA backend: cuda/softbody.cu run through CuPy, the state kept on the GPU.

``CudaEngine`` is the public engine; it puts together modules of one job each:

* ``cuda_plan``: what runs, decided without a GPU: the stepping path of a config on a
  card, the one-launch shapes a grid may take, the ops of a graph;
* ``cuda_state``: the grid in device memory (rotating position buffers, the velocity
  buffer of the first step after set_state, the special points, broken-spring bits,
  the control block and status words), read and set;
* one stepping strategy, chosen at construction: ``cuda_graphs`` (CUDA graphs of
  point_kernel or fused_kernel launches), ``cuda_resident`` (small grids, all steps of
  a call in one launch of a cluster or of tiles; where it cannot go on, the engine
  replaces it by the graphs) or ``cuda_extended`` (terms beyond the specification).

The host synchronises once per launch, graph or batch of extended launches to read the
status words (divergence). Positions and velocities are copied to the host only when
read.

Two arithmetic modes (``mode``): ``"parity"`` (backend "cuda"), the exact float32
operations of docs/step-contract.md, bit-identical to the CPU engine; ``"fast"``
(backend "cuda-fast"), approximate maths within a stated tolerance of a float64
reference (tests/test_cuda_parity.py). The extended step is exact in both.
"""

from __future__ import annotations

import functools

import numpy as np

from ..config import Config
from ..errors import ConfigError
from . import cuda_loader, cuda_plan
from .cuda_extended import ExtendedStepper
from .cuda_graphs import GraphStepper
from .cuda_plan import (
    CHUNK_STEPS,
    RESIDENT_CHUNK,
    STATUS_WORDS,
    Card,
    Op,
    ResidentKind,
    first_divergence,
    graph_steps,
    plan_ops,
    resident_shapes,
)
from .cuda_resident import LeaveResident, ResidentStepper
from .cuda_state import (
    CONTROL_DTYPE,
    EXTENDED_DTYPE,
    PHYS_DTYPE,
    SPECIALS_DTYPE,
    DeviceState,
)

__all__ = [
    "CHUNK_STEPS",
    "CONTROL_DTYPE",
    "EXTENDED_DTYPE",
    "PHYS_DTYPE",
    "RESIDENT_CHUNK",
    "SPECIALS_DTYPE",
    "STATUS_WORDS",
    "Card",
    "CudaEngine",
    "Op",
    "first_divergence",
    "graph_steps",
    "plan_ops",
    "resident_shapes",
    "unavailable_reason",
]

INSTALL_HINT = "pip install 'softbody[cuda]' (CUDA 12 drivers) or 'softbody[cuda13]' (CUDA 13)"


@functools.cache
def unavailable_reason() -> str | None:
    """Why the CUDA backend cannot run here (with how to fix it), or None when it can."""
    try:
        import cupy
    except Exception as exc:  # ImportError, or a broken CUDA library underneath
        return f"CuPy is not importable ({exc}); install it with {INSTALL_HINT}"
    try:
        count = cupy.cuda.runtime.getDeviceCount()
    except Exception as exc:
        return (
            f"no usable CUDA device ({exc}); check the NVIDIA driver and that the CuPy "
            f"wheel matches its CUDA version: {INSTALL_HINT}"
        )
    if count == 0:
        return "no CUDA device found; the CUDA backend needs an NVIDIA GPU"
    try:
        cupy.cuda.nvrtc.getVersion()
    except Exception as exc:
        return f"NVRTC (CUDA's run-time compiler) did not load ({exc}); reinstall CuPy"
    return None


Stepper = GraphStepper | ResidentStepper | ExtendedStepper


class CudaEngine:
    """The grid on one CUDA device. See the module docstring for modes and paths."""

    def __init__(
        self,
        cfg: Config,
        threads: int | None,
        positions: np.ndarray,
        velocities: np.ndarray,
        pinned: np.ndarray,
        *,
        mode: str = "parity",
        steps_per_pass: int | None = None,
        device: int | None = None,
    ) -> None:
        import cupy

        if mode not in cuda_loader.MODES:
            raise ConfigError("mode", mode, f"one of {', '.join(cuda_loader.MODES)}")
        self._cfg = cfg
        self._mode = mode
        self._device = cupy.cuda.Device(cupy.cuda.runtime.getDevice() if device is None else device)
        props = cupy.cuda.runtime.getDeviceProperties(self._device.id)
        name = props["name"]
        self._card = Card(
            self._device.id,
            name.decode() if isinstance(name, bytes) else str(name),
            int(props["multiProcessorCount"]),
            int(self._device.compute_capability),
        )
        path = cuda_plan.choose_path(cfg, mode, steps_per_pass, self._card)
        self._extended = path.kind == "extended"
        #: The graphs of launches (on the resident path too: for the first step after
        #: set_state, and where that path cannot go on); None for the extended step.
        self._graphs: GraphStepper | None = None
        self._one_launch: ResidentStepper | None = None
        self._stepper: Stepper
        with self._device:
            module = cuda_loader.load_module(path.compile_mode, self._device.id, path.kernel_names)
            get = module.get_function
            self._stream = cupy.cuda.Stream(non_blocking=True)
            self._state = DeviceState(
                cupy,
                cfg,
                self._device,
                self._stream,
                path.buffers,
                get(cuda_loader.VELOCITY_KERNEL),
                None if self._extended else get(cuda_loader.CONTROL_KERNEL),
            )
            self._state.set_state(positions, velocities)
            self._state.set_pinned(pinned)
            if self._extended:
                self._stepper = ExtendedStepper(self._state, module, cfg)
            else:
                self._graphs = GraphStepper(self._state, module, mode, path.graph_depth)
                if path.candidates:  # (timed from the state just set)
                    self._one_launch = ResidentStepper.take(
                        cupy, self._state, module, mode, self._card, self._graphs, path.candidates
                    )
                self._stepper = self._one_launch if self._one_launch is not None else self._graphs

    # --- what it is -------------------------------------------------------------------
    @property
    def name(self) -> str:
        """The backend this engine is: "cuda" (parity mode) or "cuda-fast"."""
        return "cuda-fast" if self._mode == "fast" else "cuda"

    @property
    def threads(self) -> None:
        """None: a GPU runs one thread per point (or a few), not a pool."""
        return None

    @property
    def mode(self) -> str:
        return self._mode

    @property
    def steps_per_pass(self) -> int:
        return self._stepper.steps_per_pass

    @property
    def resident(self) -> bool:
        """True when step(n) runs all its steps in one launch (small grids)."""
        return isinstance(self._stepper, ResidentStepper)

    @property
    def resident_shape(self) -> ResidentKind | None:
        """The cluster or tile shape of the one-launch path, None off it."""
        return self._stepper.shape if isinstance(self._stepper, ResidentStepper) else None

    @property
    def resident_times(self) -> dict[ResidentKind, float]:
        """Seconds per step the candidate one-launch shapes took (empty: not timed)."""
        return dict(self._one_launch.times) if self._one_launch is not None else {}

    @property
    def graph_captures(self) -> int:
        """How many graphs this engine has captured (for benchmarks)."""
        return self._graphs.captures if self._graphs is not None else 0

    @property
    def card(self) -> Card:
        """The device as the plan sees it."""
        return self._card

    @property
    def kernel(self) -> str:
        """What runs the steps: "extended" (terms beyond the specification), "resident"
        (every step of a call in one launch), "per-mass" (the specification's design:
        one CUDA thread per mass, one launch per step) or "fused" (several steps per
        launch over strips of the grid)."""
        return self._stepper.kernel

    @property
    def extended(self) -> bool:
        """True when the config has terms beyond the specification: every step then runs
        the exact extended kernel (also on "cuda-fast"), one step per launch."""
        return self._extended

    @property
    def stream(self):
        """The CuPy stream every launch of this engine goes to (for event timing)."""
        return self._stream

    @property
    def device_name(self) -> str:
        return self._card.name

    # --- state --------------------------------------------------------------------------
    @property
    def device_positions(self):
        """The current positions on the GPU: CuPy float32 (rows, cols, 2), no copy."""
        return self._state.bufs[self._state.cur]

    @property
    def device_velocities(self):
        """The velocities on the GPU, as a fresh CuPy float32 (rows, cols, 2) array."""
        return self._state.device_velocities

    def positions(self) -> np.ndarray:
        return self._state.positions()

    def velocities(self) -> np.ndarray:
        return self._state.velocities()

    def previous_positions(self) -> np.ndarray | None:
        return self._state.previous_positions()

    def broken_springs(self) -> np.ndarray | None:
        """Broken-spring bits, uint8 (rows, cols), or None when nothing can tear."""
        return self._state.broken_springs()

    def set_broken_springs(self, bits: np.ndarray) -> None:
        """Restores the broken-spring state; every bit must name a spring of this grid."""
        self._state.set_broken_springs(bits)

    def set_state(self, positions: np.ndarray, velocities: np.ndarray) -> None:
        self._state.set_state(positions, velocities)

    def set_positions_pair(self, previous: np.ndarray, positions: np.ndarray) -> None:
        self._state.set_positions_pair(previous, positions)

    def rows_pair(self, r0: int, r1: int) -> tuple[np.ndarray, np.ndarray]:
        """Rows [r0, r1) as host (previous positions, positions): a distributed run's halo."""
        return self._state.rows_pair(r0, r1)

    def set_rows_pair(self, r0: int, previous: np.ndarray, positions: np.ndarray) -> None:
        self._state.set_rows_pair(r0, previous, positions)

    def snapshot(self) -> tuple:
        """The state kept on the card (DistributedSimulation's checkpoint)."""
        return self._state.snapshot()

    def restore(self, snap: tuple) -> None:
        self._state.restore(snap)

    def set_pinned(self, pinned: np.ndarray) -> None:
        self._state.set_pinned(pinned)

    def set_forces(self, indices: np.ndarray, forces: np.ndarray) -> None:
        self._state.set_forces(indices, forces)

    # --- running ------------------------------------------------------------------------
    def step(
        self, n: int, first_step: int, gravity_enabled: bool, external_magnitude: float
    ) -> int:
        """Run up to n steps; return how many completed before the first non-finite one.

        The state is left as it was after the completed steps (the diverging step is not
        committed), exactly as on the CPU.
        """
        gravity, external = bool(gravity_enabled), float(external_magnitude)
        with self._device, self._stream:
            try:
                return self._stepper.step(n, first_step, gravity, external)
            except LeaveResident as stop:
                # The state is intact: the graphs take over from here on.
                assert self._graphs is not None
                self._stepper = self._graphs
                done = stop.done
                return done + self._stepper.step(n - done, first_step + done, gravity, external)

    def __repr__(self) -> str:
        return (
            f"CudaEngine({self._cfg.rows}x{self._cfg.cols}, mode={self._mode!r}, "
            f"{self._stepper.describe()}, device={self._card.id} {self._card.name})"
        )
