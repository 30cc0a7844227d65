"""A vectorised float32 NumPy step: the benchmark baseline the engines are measured against.

This is a *baseline*, not a reference: it exists to say how far ahead of plain NumPy
the Rust and CUDA engines are. It evaluates docs/step-contract.md with whole-array
operations in the same float32 order (so it agrees with the engines to rounding, and
usually bit for bit), and is written to be a fair opponent: structure-of-arrays
layout, every temporary preallocated, each spring evaluated once and applied to both
of its points (the specification's hint), no Python loop over points.
"""

from __future__ import annotations

import numpy as np

from .. import grid
from ..config import Config
from ..errors import SimulationDiverged

U64_MASK = (1 << 64) - 1
GOLDEN = 0x9E3779B97F4A7C15
STEP_MUL = 0xD1B54A32D192ED03
INDEX_MUL = 0x8CB92BA72F3D8DD7
MIX1 = np.uint64(0xBF58476D1CE4E5B9)
MIX2 = np.uint64(0x94D049BB133111EB)
TWO_POW_M24 = np.float32(1.0 / 16_777_216.0)


class _Springs:
    """Workspace for one family of springs (horizontal or vertical) of one shape."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.dx = np.empty(shape, np.float32)
        self.dy = np.empty(shape, np.float32)
        self.dist = np.empty(shape, np.float32)
        self.num = np.empty(shape, np.float32)
        self.s = np.empty(shape, np.float32)
        self.tmp = np.empty(shape, np.float32)
        self.mask = np.empty(shape, np.bool_)

    def forces(self, px, py, qx, qy, spring_coeff, rest_length):
        """Force of each spring p->q on p, as (fx, fy) views of the workspace."""
        dx, dy, dist, num, s, tmp = self.dx, self.dy, self.dist, self.num, self.s, self.tmp
        np.subtract(qx, px, out=dx)
        np.subtract(qy, py, out=dy)
        np.multiply(dx, dx, out=dist)
        np.multiply(dy, dy, out=tmp)
        np.add(dist, tmp, out=dist)
        np.sqrt(dist, out=dist)
        # s = dist > 0 ? (k * (dist - rest)) / dist : 0, as a select.
        np.subtract(dist, rest_length, out=num)
        np.multiply(num, spring_coeff, out=num)
        np.greater(dist, 0, out=self.mask)
        s.fill(0)
        np.divide(num, dist, out=s, where=self.mask)
        np.multiply(s, dx, out=dx)
        np.multiply(s, dy, out=dy)
        return dx, dy


class NumpyCloth:
    """The mass-spring grid of a :class:`~softbody.Config`, stepped with NumPy.

    Offers the parts of the ``Simulation`` API a benchmark needs: ``step(n)``,
    ``positions``, ``velocities``, ``step_count``, ``gravity_enabled``,
    ``external_magnitude``, ``apply_force`` and ``clear_forces``.
    """

    backend = "numpy"
    threads = 1

    def __init__(
        self,
        config: Config | None = None,
        positions: np.ndarray | None = None,
        velocities: np.ndarray | None = None,
        pinned: np.ndarray | None = None,
    ) -> None:
        cfg = Config() if config is None else config
        self.config = cfg
        rows, cols = cfg.shape
        self.gravity_enabled = cfg.gravity_enabled
        self.external_magnitude = cfg.external_magnitude
        self.step_count = 0
        pos = grid.rest_positions(cfg) if positions is None else np.asarray(positions, np.float32)
        vel = np.zeros_like(pos) if velocities is None else np.asarray(velocities, np.float32)
        mask = grid.pin_mask(rows, cols, cfg.pin) if pinned is None else np.asarray(pinned, bool)
        if pos.shape != (rows, cols, 2) or vel.shape != pos.shape or mask.shape != (rows, cols):
            raise ValueError(f"state arrays must have shape {(rows, cols, 2)} / {(rows, cols)}")
        # Three position buffers rotate (prev, cur, next), as in the engines.
        self._x = [np.empty((rows, cols), np.float32) for _ in range(3)]
        self._y = [np.empty((rows, cols), np.float32) for _ in range(3)]
        self._x[1][...] = pos[:, :, 0]
        self._y[1][...] = pos[:, :, 1]
        self._vel = (np.ascontiguousarray(vel[:, :, 0]), np.ascontiguousarray(vel[:, :, 1]))
        self._pins = np.flatnonzero(mask)
        self._forces: dict[int, tuple[float, float]] = {}
        self._force_idx = np.zeros(0, np.int64)
        self._force_xy = np.zeros((0, 2), np.float32)
        self._vx = np.empty((rows, cols), np.float32)
        self._vy = np.empty((rows, cols), np.float32)
        self._fx = np.empty((rows, cols), np.float32)
        self._fy = np.empty((rows, cols), np.float32)
        self._finite = np.empty((rows, cols), np.bool_)
        self._horizontal = _Springs((rows, cols - 1)) if cols > 1 else None
        self._vertical = _Springs((rows - 1, cols)) if rows > 1 else None
        self._rng: tuple[np.ndarray, ...] | None = None
        f32 = np.float32
        self._dt = f32(cfg.dt)
        self._mass = f32(cfg.mass)
        self._neg_damping = -f32(cfg.damping_coeff)
        self._gravity_force = -(f32(cfg.gravity) * self._mass)
        self._half_dt2 = (f32(0.5) * self._dt) * self._dt
        self._spring_coeff = f32(cfg.spring_coeff)
        self._rest_length = f32(cfg.rest_length)

    # --- state ------------------------------------------------------------------
    @property
    def shape(self) -> tuple[int, int]:
        return self.config.shape

    @property
    def positions(self) -> np.ndarray:
        return np.stack([self._x[1], self._y[1]], axis=-1)

    @property
    def velocities(self) -> np.ndarray:
        if self._vel is not None:
            return np.stack(self._vel, axis=-1)
        vx = (self._x[1] - self._x[0]) / self._dt
        vy = (self._y[1] - self._y[0]) / self._dt
        return np.stack([vx, vy], axis=-1)

    def apply_force(self, row: int, col: int, fx: float, fy: float) -> None:
        i = row * self.config.cols + col
        ox, oy = self._forces.get(i, (np.float32(0), np.float32(0)))
        self._forces[i] = (ox + np.float32(fx), oy + np.float32(fy))
        self._sync_forces()

    def clear_forces(self) -> None:
        self._forces.clear()
        self._sync_forces()

    def _sync_forces(self) -> None:
        live = {i: f for i, f in self._forces.items() if f[0] != 0 or f[1] != 0}
        self._force_idx = np.array(sorted(live), dtype=np.int64)
        self._force_xy = np.array([live[i] for i in sorted(live)], np.float32).reshape(-1, 2)

    # --- stepping ---------------------------------------------------------------
    def step(self, n: int = 1) -> None:
        """Advance n steps; raises SimulationDiverged (state kept) on a non-finite position."""
        for _ in range(int(n)):
            if not self._step_once():
                raise SimulationDiverged(
                    self.step_count,
                    f"step {self.step_count} produced a non-finite position (numpy baseline)",
                )
            self.step_count += 1

    def _random_force(self, magnitude: np.float32) -> None:
        """fx += m * u(seed, step, i, 0); fy += m * u(seed, step, i, 1), vectorised in u64."""
        rows, cols = self.shape
        if self._rng is None:
            base = np.arange(rows * cols, dtype=np.uint64).reshape(rows, cols) * np.uint64(2)
            offset = np.uint64((self.config.seed * GOLDEN + GOLDEN) & U64_MASK)
            k0 = base * np.uint64(INDEX_MUL) + offset
            k1 = (base + np.uint64(1)) * np.uint64(INDEX_MUL) + offset
            z = np.empty_like(k0)
            self._rng = (k0, k1, z, np.empty_like(k0), np.empty((rows, cols), np.float32))
        k0, k1, z, t, u = self._rng
        step_term = np.uint64((self.step_count * STEP_MUL) & U64_MASK)
        for key, force in ((k0, self._fx), (k1, self._fy)):
            np.add(key, step_term, out=z)
            for shift, mul in ((30, MIX1), (27, MIX2)):
                np.right_shift(z, np.uint64(shift), out=t)
                np.bitwise_xor(z, t, out=z)
                np.multiply(z, mul, out=z)
            np.right_shift(z, np.uint64(31), out=t)
            np.bitwise_xor(z, t, out=z)
            np.right_shift(z, np.uint64(40), out=t)
            np.copyto(u, t, casting="unsafe")  # < 2**24: exact in float32
            np.multiply(u, TWO_POW_M24, out=u)
            np.multiply(u, np.float32(2), out=u)
            np.subtract(u, np.float32(1), out=u)
            np.multiply(u, magnitude, out=u)
            np.add(force, u, out=force)

    def _step_once(self) -> bool:
        (px, cx, nx), (py, cy, ny) = self._x, self._y
        vx, vy, fx, fy, dt = self._vx, self._vy, self._fx, self._fy, self._dt
        if self._vel is not None:
            np.copyto(vx, self._vel[0])
            np.copyto(vy, self._vel[1])
        else:
            np.subtract(cx, px, out=vx)
            np.divide(vx, dt, out=vx)
            np.subtract(cy, py, out=vy)
            np.divide(vy, dt, out=vy)
        np.multiply(vx, self._neg_damping, out=fx)
        np.multiply(vy, self._neg_damping, out=fy)
        if self.gravity_enabled:
            np.add(fy, self._gravity_force, out=fy)
        magnitude = np.float32(self.external_magnitude)
        if magnitude != 0:
            self._random_force(magnitude)
        k, rest = self._spring_coeff, self._rest_length
        # Per point the springs add in the contract's order: left, right, up, down.
        if self._horizontal is not None:
            sx, sy = self._horizontal.forces(cx[:, :-1], cy[:, :-1], cx[:, 1:], cy[:, 1:], k, rest)
            np.subtract(fx[:, 1:], sx, out=fx[:, 1:])  # left: the spring seen from its right end
            np.subtract(fy[:, 1:], sy, out=fy[:, 1:])
            np.add(fx[:, :-1], sx, out=fx[:, :-1])  # right
            np.add(fy[:, :-1], sy, out=fy[:, :-1])
        if self._vertical is not None:
            sx, sy = self._vertical.forces(cx[:-1], cy[:-1], cx[1:], cy[1:], k, rest)
            np.subtract(fx[1:], sx, out=fx[1:])  # up
            np.subtract(fy[1:], sy, out=fy[1:])
            np.add(fx[:-1], sx, out=fx[:-1])  # down
            np.add(fy[:-1], sy, out=fy[:-1])
        if self._force_idx.size:
            fx.reshape(-1)[self._force_idx] += self._force_xy[:, 0]
            fy.reshape(-1)[self._force_idx] += self._force_xy[:, 1]
        # next = (p + v dt) + (f / m) * half_dt2
        for p, v, f, out in ((cx, vx, fx, nx), (cy, vy, fy, ny)):
            np.divide(f, self._mass, out=f)
            np.multiply(f, self._half_dt2, out=f)
            np.multiply(v, dt, out=v)
            np.add(p, v, out=v)
            np.add(v, f, out=out)
        nx.reshape(-1)[self._pins] = cx.reshape(-1)[self._pins]
        ny.reshape(-1)[self._pins] = cy.reshape(-1)[self._pins]
        if not (
            np.isfinite(nx, out=self._finite).all() and np.isfinite(ny, out=self._finite).all()
        ):
            return False
        self._x = [cx, nx, px]
        self._y = [cy, ny, py]
        self._vel = None
        return True
