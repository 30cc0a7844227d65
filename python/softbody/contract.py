"""The engine contract as the Python side sees it: the limits, flag bits, validation
ranges and by-value struct layouts that rust/contract.rs owns, read from the native
module (never restated here). cuda/contract.h is generated from the same source."""

from __future__ import annotations

import numpy as np

from . import _core

_CONTRACT = _core.contract()
CONSTANTS: dict[str, int | float] = dict(_CONTRACT["constants"])
#: The allowed [low, high] of each real configuration field (finite values only).
RANGES: dict[str, tuple[float, float]] = dict(_CONTRACT["ranges"])

MAX_POINTS = int(CONSTANTS["MAX_POINTS"])
MAX_SIDE = int(CONSTANTS["MAX_SIDE"])
MAX_CIRCLES = int(CONSTANTS["MAX_CIRCLES"])
MAX_STEPS_PER_PASS = int(CONSTANTS["MAX_STEPS_PER_PASS"])
#: Largest user force component on one point, N.
MAX_FORCE = float(CONSTANTS["MAX_FORCE"])
SPECIAL_PINNED = int(CONSTANTS["SPECIAL_PINNED"])
SPECIAL_FORCED = int(CONSTANTS["SPECIAL_FORCED"])
MEMBER_EXT = int(CONSTANTS["MEMBER_EXT"])
MEMBER_VEL = int(CONSTANTS["MEMBER_VEL"])
TERM_SHEAR = int(CONSTANTS["TERM_SHEAR"])
TERM_BEND = int(CONSTANTS["TERM_BEND"])
TERM_TEAR = int(CONSTANTS["TERM_TEAR"])
TERM_OBSTACLES = int(CONSTANTS["TERM_OBSTACLES"])
RNG_GOLDEN = int(CONSTANTS["RNG_GOLDEN"])
RNG_STEP_MUL = int(CONSTANTS["RNG_STEP_MUL"])
RNG_INDEX_MUL = int(CONSTANTS["RNG_INDEX_MUL"])
RNG_MIX1 = int(CONSTANTS["RNG_MIX1"])
RNG_MIX2 = int(CONSTANTS["RNG_MIX2"])


def struct_dtype(name: str) -> np.dtype:
    """The NumPy image of a kernel struct (Phys, Control, Specials, Extended): the
    offsets and size that the Rust struct has, so a field filled by name lands where
    the kernel reads it."""
    s = _CONTRACT["structs"][name]
    names, formats, offsets = [], [], []
    for field, fmt, shape, offset in s["fields"]:
        names.append(field)
        formats.append((fmt, tuple(shape)) if shape else fmt)
        offsets.append(offset)
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": s["size"]})


def real_range(field: str) -> tuple[float, float]:
    low, high = RANGES[field]
    return float(low), float(high)
