"""Initial grid geometry and pin masks, shared by every backend."""

from __future__ import annotations

import numpy as np

from .config import PIN_MODES, Config
from .errors import ConfigError


def rest_positions(cfg: Config, first: int = 0, stop: int | None = None) -> np.ndarray:
    """Point (r, c) at x = c*spacing, y = -r*spacing, as float32 (rows, cols, 2); only
    rows [first, stop) when given (a distributed run's band, the same bits)."""
    stop = cfg.rows if stop is None else stop
    pos = np.empty((stop - first, cfg.cols, 2), dtype=np.float32)
    pos[:, :, 0] = (np.arange(cfg.cols, dtype=np.float64) * cfg.spacing)[None, :]
    pos[:, :, 1] = (-np.arange(first, stop, dtype=np.float64) * cfg.spacing)[:, None]
    return pos


def pin_mask(
    rows: int, cols: int, mode: str, first: int = 0, stop: int | None = None
) -> np.ndarray:
    """The pinned points of a pin mode: 'corners', 'top' or 'none'; only rows
    [first, stop) of the grid when given."""
    stop = rows if stop is None else stop
    if mode not in PIN_MODES:
        raise ConfigError("pin", mode, f"one of {', '.join(PIN_MODES)}")
    mask = np.zeros((stop - first, cols), dtype=bool)
    if first == 0 < stop:  # the grid's top row is among these rows
        if mode == "corners":
            mask[0, 0] = mask[0, cols - 1] = True
        elif mode == "top":
            mask[0, :] = True
    return mask


def spring_pairs(rows: int, cols: int) -> np.ndarray:
    """Index pairs (k, 2) of every structural spring, horizontal first, for drawing."""
    idx = np.arange(rows * cols, dtype=np.uint32).reshape(rows, cols)
    horizontal = np.stack([idx[:, :-1].ravel(), idx[:, 1:].ravel()], axis=1)
    vertical = np.stack([idx[:-1, :].ravel(), idx[1:, :].ravel()], axis=1)
    return np.concatenate([horizontal, vertical])
