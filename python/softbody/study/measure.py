"""What a study records of a member's state: sag, spring strain, kinetic energy.

Each takes batched arrays (B, rows, cols, ...) and returns one float64 per member.
"""

from __future__ import annotations

import numpy as np

#: The quantities a study can record (columns of its table).
RECORDS = ("sag", "lowest_y", "max_strain", "diverged_step", "kinetic_energy")


def sag(positions: np.ndarray, rest: np.ndarray) -> np.ndarray:
    """The largest downward displacement from the rest position, m (B,)."""
    drop = rest[None, ..., 1].astype(np.float64) - positions[..., 1].astype(np.float64)
    return drop.reshape(len(positions), -1).max(axis=1)


def lowest_y(positions: np.ndarray) -> np.ndarray:
    """The lowest point's height, m (B,); the pinned top row starts at y = 0."""
    return positions[..., 1].astype(np.float64).reshape(len(positions), -1).min(axis=1)


def max_strain(positions: np.ndarray, rest_lengths: np.ndarray) -> np.ndarray:
    """The largest (length - rest) / rest over the structural springs (B,); 0 for 1x1."""
    p = positions.astype(np.float64)
    rest = np.asarray(rest_lengths, dtype=np.float64)
    out = np.zeros(len(p))
    for d in (p[:, :, 1:] - p[:, :, :-1], p[:, 1:, :] - p[:, :-1, :]):
        if d.size:
            length = np.sqrt((d**2).sum(-1)).reshape(len(p), -1)
            out = np.maximum(out, (length.max(axis=1) - rest) / rest)
    return out


def kinetic_energy(velocities: np.ndarray, masses: np.ndarray) -> np.ndarray:
    """Sum of m |v|^2 / 2 over the points, J (B,); pinned points have v = 0."""
    v = velocities.astype(np.float64)
    return 0.5 * np.asarray(masses, dtype=np.float64) * (v**2).reshape(len(v), -1).sum(axis=1)
