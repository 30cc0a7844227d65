"""Type stubs of the native CPU engine (rust/python.rs)."""

from typing import final

import numpy as np
import numpy.typing as npt

__all__ = [
    "Engine",
    "FairLock",
    "__version__",
    "build_commit",
    "cuda_source",
    "simd_level",
    "source_hash",
    "step_constants",
    "extra_constants",
]

__version__: str
build_commit: str
source_hash: str

@final
class Engine:
    """The Rust engine of one grid; driven by softbody.Simulation.

    Errors are softbody's own: a bad argument is a ConfigError naming it, a bad array a
    StateError, a refused allocation an OutOfMemoryError (a MemoryError). A call while
    another thread is inside ``step`` raises StateError ("busy"); Simulation waits instead.
    """

    def __new__(
        cls,
        rows: int,
        cols: int,
        spring_coeff: float,
        rest_length: float,
        damping_coeff: float,
        mass: float,
        gravity: float,
        dt: float,
        seed: int,
        threads: int | None = None,
        steps_per_pass: int | None = None,
    ) -> Engine: ...
    @property
    def threads(self) -> int: ...
    @property
    def steps_per_pass(self) -> int: ...
    def positions(self) -> npt.NDArray[np.float32]: ...
    def velocities(self) -> npt.NDArray[np.float32]: ...
    def set_extras(
        self,
        shear_coeff: float,
        bend_coeff: float,
        tear_strain: float | None,
        wind: tuple[float, float],
        wind_drag: float,
        floor: float | None,
        circles: list[tuple[float, float, float]],
        friction: float,
    ) -> None: ...
    def broken_springs(self) -> npt.NDArray[np.uint8] | None: ...
    def set_broken_springs(self, bits: npt.NDArray[np.uint8]) -> None: ...
    def previous_positions(self) -> npt.NDArray[np.float32] | None: ...
    def set_positions_pair(
        self, previous: npt.NDArray[np.float32], positions: npt.NDArray[np.float32]
    ) -> None: ...
    def set_state(
        self, positions: npt.NDArray[np.float32], velocities: npt.NDArray[np.float32]
    ) -> None: ...
    def set_pinned(self, pinned: npt.NDArray[np.bool_]) -> None: ...
    def set_forces(
        self, indices: npt.NDArray[np.int64], forces: npt.NDArray[np.float32]
    ) -> None: ...
    def step(
        self, n: int, first_step: int, gravity_enabled: bool, external_magnitude: float
    ) -> int:
        """Runs up to n steps with the GIL released; returns how many completed (fewer:
        the next one would have produced a non-finite position)."""

@final
class FairLock:
    """A reentrant lock that serves waiting threads first come first (rust/fair_lock.rs).

    Taking it and recording its owner happen in one native call, so a Ctrl-C cannot leave
    it held by nobody; Ctrl-C while waiting raises KeyboardInterrupt, holding nothing.
    ``release`` from a thread that does not hold it raises StateError.
    """

    def acquire(self) -> bool: ...
    def release(self) -> None: ...
    def __enter__(self) -> bool: ...
    def __exit__(self, *exc: object) -> None: ...

def cuda_source() -> str: ...
def simd_level() -> str: ...
def step_constants(
    rows: int,
    cols: int,
    spring_coeff: float,
    rest_length: float,
    damping_coeff: float,
    mass: float,
    gravity: float,
    dt: float,
    seed: int,
    gravity_enabled: bool,
    external_magnitude: float,
) -> list[tuple[str, float]]: ...
def extra_constants(
    rows: int,
    cols: int,
    spring_coeff: float,
    rest_length: float,
    damping_coeff: float,
    mass: float,
    gravity: float,
    dt: float,
    seed: int,
    gravity_enabled: bool,
    shear_coeff: float,
    bend_coeff: float,
    tear_strain: float | None,
    wind: tuple[float, float],
    wind_drag: float,
    floor: float | None,
    circles: list[tuple[float, float, float]],
    friction: float,
) -> tuple[list[tuple[str, float]], list[list[float]]]: ...
