"""The CUDA parity deviation reproduced on the CPU: a float32 emulation of the step contract.

Run with a built softbody (no GPU needed). Without flushing, the emulation matches the
CPU engine bit for bit after the 60 grabbed steps of tests/test_cuda_parity.py. Flushing
every subnormal result to zero gives the H200 CUDA result bit for bit: 2 values differ,
(26, 0, x) = -1.581329e-36. No single kind of operation reproduces it when flushed on its
own. So the CUDA parity build behaves as if FTZ were on, although the PTX that NVRTC makes
here from COMPILE_OPTIONS["parity"] has only add.rn/mul.rn/div.rn (no .ftz).
"""

from __future__ import annotations

import numpy as np
import softbody

F32 = np.float32
TINY = F32(np.finfo(np.float32).tiny)
STEPS = 60
GRAB = (20, 10)


def flusher(flush: bool):
    """Rounds to float32 and, when flush is set, sends subnormal results to signed zero."""

    def f(x):
        x = np.asarray(x, F32)
        if flush:
            x = np.where(np.abs(x) < TINY, np.copysign(F32(0), x), x).astype(F32)
        return x

    return f


def grab_force(step: int) -> tuple[float, float]:
    return 0.01 * (step % 7), -0.02


def emulate(flush: bool) -> np.ndarray:
    f = flusher(flush)
    cfg = softbody.Config(rows=40, cols=30)
    sim = softbody.Simulation(cfg)
    cur = sim.positions
    prev = cur.copy()
    pins = sim.pinned
    k, rest, m, dt = F32(cfg.spring_coeff), F32(cfg.rest_length), F32(cfg.mass), F32(cfg.dt)
    neg_damping = F32(-cfg.damping_coeff)
    gravity_force = -(F32(cfg.gravity) * m)
    half_dt2 = F32(0.5) * dt * dt
    for step in range(STEPS):
        v = np.zeros_like(cur) if step == 0 else f(f(cur - prev) / dt)
        force = np.stack([f(neg_damping * v[..., 0]), f(neg_damping * v[..., 1])], -1)
        force[..., 1] = f(force[..., 1] + gravity_force)
        # left, right, up, down: (this point's slice, its neighbour's slice)
        for mine, theirs in (
            (np.s_[:, 1:], np.s_[:, :-1]),
            (np.s_[:, :-1], np.s_[:, 1:]),
            (np.s_[1:, :], np.s_[:-1, :]),
            (np.s_[:-1, :], np.s_[1:, :]),
        ):
            d = f(cur[theirs] - cur[mine])
            dist = f(np.sqrt(f(f(d[..., 0] * d[..., 0]) + f(d[..., 1] * d[..., 1]))))
            with np.errstate(divide="ignore", invalid="ignore"):
                s = np.where(dist > 0, f(f(k * f(dist - rest)) / dist), F32(0)).astype(F32)
            force[mine] = f(force[mine] + f(s[..., None] * d))
        force[GRAB] = f(force[GRAB] + np.array(grab_force(step), F32))
        new = f(f(cur + f(v * dt)) + f(f(force / m) * half_dt2))
        new[pins] = cur[pins]
        prev, cur = cur, new
    return cur


def main() -> None:
    cpu = softbody.Simulation(softbody.Config(rows=40, cols=30))
    for step in range(STEPS):
        cpu.clear_forces(*GRAB)
        cpu.apply_force(*GRAB, *grab_force(step))
        cpu.step(1)
    ref = cpu.positions
    for flush in (False, True):
        out = emulate(flush)
        differ = int((out.view(np.uint32) != ref.view(np.uint32)).sum())
        name = "flush subnormals" if flush else "IEEE"
        print(f"{name}: {differ} values differ from the CPU engine; (26, 0, x) = {out[26, 0, 0]!r}")


if __name__ == "__main__":
    main()
