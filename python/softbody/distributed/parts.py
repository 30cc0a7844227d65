"""A save in parts: one file per rank of its own rows, and a manifest, for grids too
large to gather on one rank (a 65536² grid's positions alone are 34 GB, and a gather of
more than 2^31 elements overflows MPI's counts).

``<dir>/part-g000004-00003.npz`` holds rank 3's rows of the 4th save into ``<dir>``;
``<dir>/manifest.json`` names the config, the scalars, the save's number and each
part's rows. Each save writes new parts (atomically, savefile.write), then, once every
rank has written its part, the manifest, and only then removes the previous save's
parts: a manifest only ever names complete parts, and a save cut short leaves the
previous one loadable.
Any number of ranks, cut any way, loads it: each rank reads the parts its window
overlaps."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .. import savefile
from ..config import Config
from ..errors import StateError

MANIFEST = "manifest.json"
PARTS_FORMAT = 1
FIELDS = ("positions", "velocities", "previous_positions", "pinned", "forces", "broken_springs")


def part_name(generation: int, rank: int) -> str:
    return f"part-g{generation:06d}-{rank:05d}.npz"


def next_generation(directory: Path) -> int:
    """The number of the next save into ``directory`` (1 for the first)."""
    try:
        return int(json.loads((directory / MANIFEST).read_text())["generation"]) + 1
    except (OSError, ValueError, KeyError, TypeError):
        return 1


def write_part(
    directory: Path, generation: int, rank: int, arrays: dict[str, np.ndarray | None]
) -> None:
    members = {k: v for k, v in arrays.items() if v is not None}
    savefile.write(directory / part_name(generation, rank), members)


def remove_other_generations(directory: Path, generation: int) -> None:
    keep = f"part-g{generation:06d}-"
    for old in directory.glob("part-g*-*.npz"):
        if not old.name.startswith(keep):
            old.unlink(missing_ok=True)


def write_manifest(directory: Path, manifest: dict) -> None:
    """Atomically, like the parts (a temporary file renamed over the old manifest)."""
    tmp = directory / f".{MANIFEST}.{os.getpid()}.tmp"
    with open(tmp, "w") as f:
        json.dump(manifest, f, indent=1)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, directory / MANIFEST)


def read_manifest(directory: Path) -> tuple[dict, Config]:
    path = directory / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except OSError:
        raise
    except ValueError as exc:
        raise StateError(f"{path} is not a softbody manifest: {exc}") from None
    if not isinstance(manifest, dict) or manifest.get("format") != PARTS_FORMAT:
        raise StateError(f"{path} is not a softbody manifest of format {PARTS_FORMAT}")
    cfg = Config(**manifest["config"])
    rows = [(int(a), int(b)) for a, b in manifest["parts"]]
    if (
        not rows
        or rows[0][0] != 0
        or rows[-1][1] != cfg.rows
        or any(b[0] != a[1] or b[0] >= b[1] for a, b in zip(rows, rows[1:], strict=False))
    ):
        raise StateError(f"{path}: its parts do not cover rows [0, {cfg.rows}) in order")
    return manifest, cfg


def read_rows(directory: Path, manifest: dict, cfg: Config, first: int, stop: int) -> dict:
    """Rows [first, stop) of every field, from the parts that hold them."""
    out: dict[str, list] = {name: [] for name in FIELDS}
    for rank, (a, b) in enumerate(manifest["parts"]):
        lo, hi = max(a, first), min(b, stop)
        if lo >= hi:
            continue
        path = directory / part_name(int(manifest["generation"]), rank)
        with np.load(path, allow_pickle=False) as part:
            for name in FIELDS:
                if name not in part.files:
                    out[name].append(None)
                    continue
                arr = part[name]
                want = _shape(name, b - a, cfg.cols)
                if arr.shape != want or arr.dtype != _dtype(name):
                    raise StateError(
                        f"{path}: {name} must be {_dtype(name)} {want}, got {arr.dtype} {arr.shape}"
                    )
                if arr.dtype == np.float32 and not np.all(np.isfinite(arr)):
                    raise StateError(f"{path}: {name} must be finite everywhere")
                out[name].append(arr[lo - a : hi - a])
    joined: dict = {}
    for name, pieces in out.items():
        if any(p is None for p in pieces):
            if not all(p is None for p in pieces):
                raise StateError(f"{directory}: {name} is in some parts and not in others")
            joined[name] = None
        else:
            joined[name] = np.ascontiguousarray(np.concatenate(pieces))
    return joined


def _shape(name: str, rows: int, cols: int) -> tuple[int, ...]:
    return (rows, cols) if name in ("pinned", "broken_springs") else (rows, cols, 2)


def _dtype(name: str) -> np.dtype:
    return np.dtype(
        {"pinned": np.bool_, "broken_springs": np.uint8}.get(name, np.float32)  # type: ignore[arg-type]
    )
