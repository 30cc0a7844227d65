"""Type stubs of the native CPU engine (rust/python.rs)."""

import os
from collections.abc import Sequence
from typing import Protocol, final

import numpy as np
import numpy.typing as npt

class _Params(Protocol):
    """What the native functions read from a configuration (``softbody.Config`` has it),
    by attribute name. rest_length is None in a Config only before it follows spacing;
    None here is a ConfigError."""

    @property
    def rows(self) -> int: ...
    @property
    def cols(self) -> int: ...
    @property
    def spring_coeff(self) -> float: ...
    @property
    def rest_length(self) -> float | None: ...
    @property
    def damping_coeff(self) -> float: ...
    @property
    def mass(self) -> float: ...
    @property
    def gravity(self) -> float: ...
    @property
    def dt(self) -> float: ...
    @property
    def seed(self) -> int: ...

class _Extras(Protocol):
    """The terms beyond the specification, by attribute name (``softbody.Config``)."""

    @property
    def shear_coeff(self) -> float: ...
    @property
    def bend_coeff(self) -> float: ...
    @property
    def tear_strain(self) -> float | None: ...
    @property
    def wind_velocity(self) -> tuple[float, float]: ...
    @property
    def wind_drag(self) -> float: ...
    @property
    def floor(self) -> float | None: ...
    @property
    def circles(self) -> tuple[tuple[float, float, float], ...]: ...
    @property
    def friction(self) -> float: ...

class _ExtendedParams(_Params, _Extras, Protocol): ...

__all__ = [
    "Engine",
    "Ensemble",
    "FairLock",
    "__version__",
    "build_commit",
    "cuda_source",
    "simd_level",
    "source_hash",
    "step_constants",
    "extra_constants",
    "contract",
    "cuda_contract_header",
    "hash_checkout",
    "possible_broken_bits",
    "phys_struct",
    "extended_struct",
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
        cls, config: _Params, threads: int | None = None, steps_per_pass: int | None = None
    ) -> Engine: ...
    @property
    def threads(self) -> int: ...
    @property
    def steps_per_pass(self) -> int: ...
    def positions(self) -> npt.NDArray[np.float32]: ...
    def velocities(self) -> npt.NDArray[np.float32]: ...
    def set_extras(self, config: _Extras) -> None: ...
    def broken_springs(self) -> npt.NDArray[np.uint8] | None: ...
    def set_broken_springs(self, bits: npt.NDArray[np.uint8]) -> None: ...
    def previous_positions(self) -> npt.NDArray[np.float32] | None: ...
    def set_positions_pair(
        self, previous: npt.NDArray[np.float32], positions: npt.NDArray[np.float32]
    ) -> None: ...
    def rows_pair(
        self, r0: int, r1: int
    ) -> tuple[npt.NDArray[np.float32], npt.NDArray[np.float32]]: ...
    def set_rows_pair(
        self, r0: int, previous: npt.NDArray[np.float32], positions: npt.NDArray[np.float32]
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
class Ensemble:
    """B grids of one shape stepped together (rust/ensemble.rs); driven by
    softbody.Ensemble. ``member`` arguments are indices in [0, B); errors name the
    member. Members start at the origin, gravity on, no random force; only the
    specification's fields of each config are read."""

    def __new__(cls, configs: Sequence[_Params], threads: int | None = None) -> Ensemble: ...
    def __len__(self) -> int: ...
    @property
    def threads(self) -> int: ...
    @property
    def stepping(self) -> str:
        """How step runs: "lanes" (groups of 8 or 16 members, one vector kernel) or
        "engines" (one engine per member)."""
    def positions(self) -> npt.NDArray[np.float32]: ...
    def velocities(self) -> npt.NDArray[np.float32]: ...
    def previous_positions(self, member: int) -> npt.NDArray[np.float32] | None: ...
    def set_state(
        self,
        member: int,
        positions: npt.NDArray[np.float32],
        velocities: npt.NDArray[np.float32],
    ) -> None: ...
    def set_positions_pair(
        self,
        member: int,
        previous: npt.NDArray[np.float32],
        positions: npt.NDArray[np.float32],
    ) -> None: ...
    def set_pinned(self, member: int, pinned: npt.NDArray[np.bool_]) -> None: ...
    def set_forces(
        self, member: int, indices: npt.NDArray[np.int64], forces: npt.NDArray[np.float32]
    ) -> None: ...
    def set_controls(
        self,
        member: int,
        step_count: int,
        gravity_enabled: bool,
        external_magnitude: float,
        diverged: int | None,
    ) -> None: ...
    def step_counts(self) -> npt.NDArray[np.uint64]: ...
    def diverged(self) -> list[tuple[int, int]]: ...
    def step(self, n: int) -> list[tuple[int, int]]:
        """Up to n steps of every running member, the GIL released; returns
        [(member, step)] for the members this call froze."""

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
    config: _Params, gravity_enabled: bool, external_magnitude: float
) -> list[tuple[str, float]]: ...
def extra_constants(
    config: _ExtendedParams, gravity_enabled: bool
) -> tuple[list[tuple[str, float]], list[list[float]]]: ...
def contract() -> dict[str, dict]: ...
def cuda_contract_header() -> str: ...
def hash_checkout(root: str | os.PathLike[str]) -> str: ...
def possible_broken_bits(
    rows: int, cols: int, shear: bool, bend: bool
) -> npt.NDArray[np.uint8]: ...
def phys_struct(config: _Params) -> bytes: ...
def extended_struct(
    config: _ExtendedParams, gravity_enabled: bool, external_magnitude: float
) -> bytes: ...
