"""The ensemble save file: one .npz holding every member, read as savefile.py reads one.

Written atomically by ``savefile.write``; read with the same checks (each member's
.npy header, dtype and shape, and its declared size against the file's, before any
array data is read), the leading axis being the member. ``diverged`` holds each
member's diverged step, or -1 where it runs.
"""

from __future__ import annotations

import json
import os
import zipfile
from dataclasses import dataclass

import numpy as np

from . import savefile
from .config import Config
from .contract import MAX_FORCE
from .errors import ConfigError, StateError

#: The format Ensemble.save writes.
ENSEMBLE_FORMAT = 1
_M = savefile.Member
MEMBERS: dict[str, savefile.Member] = {
    "ensemble_format": _M("iu", None, "scalar"),
    "configs": _M("U", None, "scalar"),
    "positions": _M("f", 4, "points"),
    "previous_positions": _M("f", 4, "points"),
    "has_previous": _M("b", 1, "vector"),
    "velocities": _M("f", 4, "points"),
    "pinned": _M("b", 1, "grid"),
    "forces": _M("f", 4, "points", bound=MAX_FORCE),
    "step_counts": _M("i", 8, "vector"),
    "gravity_enabled": _M("b", 1, "vector"),
    "external_magnitude": _M("f", 8, "vector"),
    "diverged": _M("i", 8, "vector"),
}
_MAX_STEP = (1 << 63) - 1


@dataclass
class SavedEnsemble:
    """An ensemble file's content, every value checked; arrays lead with the member."""

    configs: list[Config]
    arrays: dict[str, np.ndarray]


def write(path: str | os.PathLike, configs: list[Config], arrays: dict[str, np.ndarray]) -> None:
    text = json.dumps([c.to_dict() for c in configs])
    savefile.write(
        path,
        {"ensemble_format": np.int64(ENSEMBLE_FORMAT), "configs": np.array(text), **arrays},
    )


def read(path: str | os.PathLike) -> SavedEnsemble:
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        try:
            archive = zipfile.ZipFile(f)
        except savefile._BROKEN as exc:
            raise StateError(f"{path} is not a softbody ensemble save: {exc}") from None
        with archive:
            return _Reader(path, archive, size).read_ensemble()


class _Reader(savefile._Reader):
    members = MEMBERS
    max_scalar_bytes = 1 << 26  # the configs' JSON, a few kB per member

    def shape_of(self, rule: savefile.Member, cfg: object) -> tuple[int, ...]:
        """The shape of a member of this rule; cfg is (members, rows, cols)."""
        if rule.shape == "scalar":
            return ()
        assert isinstance(cfg, tuple)
        count, rows, cols = cfg
        return {"vector": (count,), "grid": (count, rows, cols)}.get(
            rule.shape, (count, rows, cols, 2)
        )

    def read_ensemble(self) -> SavedEnsemble:
        names = self.archive.namelist()
        keys = [n.removesuffix(".npy") for n in names]
        if sorted(names) != sorted(f"{k}.npy" for k in MEMBERS):
            raise self.fail(f"not a softbody ensemble save: its members are {sorted(names)}")
        self.infos = dict(zip(keys, self.archive.infolist(), strict=True))
        for key, info in self.infos.items():
            self.check_stored_size(key, info)
        shape, fortran, dtype = self.header("ensemble_format", None)
        fmt = self.integer(
            "ensemble_format", self.data("ensemble_format", shape, fortran, dtype), 0, _MAX_STEP
        )
        if fmt != ENSEMBLE_FORMAT:
            raise self.fail(f"ensemble save format {fmt} is not {ENSEMBLE_FORMAT}")
        configs = self.configs()
        grid = (len(configs), *configs[0].shape)
        headers = {
            k: self.header(k, grid)
            for k in sorted(MEMBERS)
            if k not in ("configs", "ensemble_format")
        }
        arrays = {k: self.data(k, *h) for k, h in headers.items()}
        self.check_values(arrays)
        counts, div, ext = arrays["step_counts"], arrays["diverged"], arrays["external_magnitude"]
        for b in range(len(configs)):
            if counts[b] < 0:
                raise self.fail(f"member {b}: step_counts={counts[b]} is negative")
            if div[b] not in (-1, counts[b]):
                raise self.fail(f"member {b}: diverged={div[b]} is neither -1 nor its step count")
            if not (np.isfinite(ext[b]) and 0 <= ext[b] <= 1e9):
                raise self.fail(f"member {b}: external_magnitude={ext[b]} is not in [0, 1e9]")
        return SavedEnsemble(configs, arrays)

    def configs(self) -> list[Config]:
        shape, fortran, dtype = self.header("configs", None)
        try:
            items = json.loads(str(self.data("configs", shape, fortran, dtype)[()]))
        except (ValueError, RecursionError) as exc:
            raise self.fail(f"configs is not JSON: {exc}") from None
        if not isinstance(items, list) or not items:
            raise self.fail("configs is not a list of at least one configuration")
        out = []
        for b, fields in enumerate(items):
            if not isinstance(fields, dict) or not set(fields) <= set(Config.field_names()):
                raise self.fail(f"configs[{b}] does not have the fields of Config")
            try:
                out.append(Config(**fields))
            except (ConfigError, TypeError) as exc:
                raise self.fail(f"configs[{b}]: {exc}") from None
        if any(c.shape != out[0].shape for c in out):
            raise self.fail("its members are not all of one grid shape")
        return out
