"""The save file: an .npz archive, written atomically, read with every member checked.

Writing goes to a temporary file beside the target, is flushed and fsynced, then
renamed over the target: a save that fails (full disk, file-size limit, Ctrl-C) leaves
the previous file as it was.

Reading checks the archive's directory, each member's .npy header (dtype, shape) and its
declared size against the file's real size before it reads any array data, so a small
file cannot make ``load`` allocate the grid its header claims. Bad content is a
``StateError`` (or a ``ConfigError`` for a bad configuration value); only I/O failures
are ``OSError``.

A format number maps to the member sets a file of it may hold (``FORMATS``); every
member has one rule (``MEMBERS``). Adding a format is a new entry in each: older files
keep loading. Format 2 adds the positions one step ago (``previous_positions``), so a
loaded run continues bit for bit; it is absent when the state was just set with
velocities (then, as in format 1, the first step reads the velocities).
"""

from __future__ import annotations

import json
import math
import os
import secrets
import stat
import zipfile
import zlib
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import EXTRA_FIELDS, Config, check_real
from .contract import MAX_FORCE
from .errors import ConfigError, StateError

#: The format save() writes.
SAVE_FORMAT = 2


@dataclass(frozen=True)
class Member:
    """What one member of the archive must be."""

    kinds: str  # accepted NumPy dtype kinds: "f" float, "iu" integer, "b" bool, "U" text
    itemsize: int | None  # bytes per item, or None for any
    shape: str  # "scalar", "grid"/"bits" (rows, cols) or "points" (rows, cols, 2), finite
    bound: float | None = None  # largest magnitude allowed, for "points" members


MEMBERS: dict[str, Member] = {
    "format": Member("iu", None, "scalar"),
    "config": Member("U", None, "scalar"),
    "positions": Member("f", 4, "points"),
    "velocities": Member("f", 4, "points"),
    "pinned": Member("b", 1, "grid"),
    "forces": Member("f", 4, "points", bound=MAX_FORCE),  # what apply_force enforces
    "step_count": Member("iu", None, "scalar"),
    "gravity_enabled": Member("b", 1, "scalar"),
    "external_magnitude": Member("f", None, "scalar"),
    "previous_positions": Member("f", 4, "points"),
    "broken_springs": Member("u", 1, "bits"),
}

_OPTIONAL_2 = ("previous_positions", "broken_springs")
_FORMAT_1 = frozenset(MEMBERS) - set(_OPTIONAL_2)
#: Format number -> the member sets a file of that format may hold, exactly. Format 2
#: adds the previous positions (absent right after a state was set with velocities) and
#: the broken springs (present when the config lets springs tear).
FORMATS: dict[int, tuple[frozenset[str], ...]] = {
    1: (_FORMAT_1,),
    2: tuple(
        _FORMAT_1 | {m for m, on in zip(_OPTIONAL_2, flags, strict=True) if on}
        for flags in ((1, 1), (1, 0), (0, 1), (0, 0))
    ),
}

#: The dtype each kind of member is converted to once read.
_NATIVE = {
    "points": np.dtype(np.float32),
    "grid": np.dtype(np.bool_),
    "bits": np.dtype(np.uint8),
}
#: Largest scalar member (the config JSON is a few hundred bytes).
_MAX_SCALAR_BYTES = 1 << 16
#: Deflate cannot expand data by more than about 1032:1; a member claiming more is forged.
_MAX_DEFLATE_RATIO = 1032
_MAX_STEP_COUNT = (1 << 63) - 1
#: What a broken archive or .npy header raises while being read (bad content, not I/O).
_BROKEN = (
    zipfile.BadZipFile,
    zlib.error,
    EOFError,
    ValueError,
    TypeError,
    SyntaxError,
    KeyError,
    NotImplementedError,
    RuntimeError,
)


@dataclass
class Saved:
    """A save file's content, every value checked."""

    config: Config
    positions: np.ndarray
    velocities: np.ndarray
    pinned: np.ndarray
    forces: np.ndarray
    step_count: int
    gravity_enabled: bool
    external_magnitude: float
    previous_positions: np.ndarray | None = None  # format 2 when the state has them
    broken_springs: np.ndarray | None = None  # format 2 when springs can tear


# --- writing ---------------------------------------------------------------------------
def write(path: str | os.PathLike, members: Mapping[str, np.ndarray | np.generic]) -> None:
    """Writes ``members`` as an .npz at ``path`` atomically: the old file survives any
    failure, and the OSError raised then says what happened and that it did."""
    target = Path(path)
    if target.is_symlink():  # replace the file the link points to, not the link
        target = Path(os.path.realpath(target))
    directory = target.parent
    tmp = None
    try:
        fd, tmp = _create_temporary(directory, target.name)
        with os.fdopen(fd, "wb") as f:
            np.savez(f, **members)  # type: ignore[arg-type]  # numpy's stub cannot tell members from allow_pickle
            f.flush()
            os.fsync(f.fileno())
        try:
            os.chmod(tmp, stat.S_IMODE(os.stat(target).st_mode))  # keep the old permissions
        except FileNotFoundError:
            pass
        os.replace(tmp, target)
        tmp = None
    except BaseException as exc:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
        if isinstance(exc, OSError):
            what = "could not save; the previous file there (if any) is untouched"
            if exc.errno is None:
                raise OSError(f"{exc}: {what}: {str(target)!r}") from exc
            raise OSError(exc.errno, f"{exc.strerror}; {what}", str(target)) from exc
        raise
    try:  # make the rename itself durable; not every file system can sync a directory
        dfd = os.open(directory, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)
    except OSError:
        pass


def write_saved(path: str | os.PathLike, state: Saved) -> None:
    """Writes a whole state in the save format (``write``'s atomicity); what
    ``Simulation.save`` and ``DistributedSimulation.save`` write and ``read`` reads."""
    optional = {
        name: value
        for name, value in (
            ("previous_positions", state.previous_positions),
            ("broken_springs", state.broken_springs),
        )
        if value is not None
    }
    write(
        path,
        {
            **optional,
            "format": np.int64(SAVE_FORMAT),
            "config": np.array(json.dumps(state.config.to_dict())),
            "positions": state.positions,
            "velocities": state.velocities,
            "pinned": state.pinned,
            "forces": state.forces,
            "step_count": np.int64(state.step_count),
            "gravity_enabled": np.bool_(state.gravity_enabled),
            "external_magnitude": np.float64(state.external_magnitude),
        },
    )


def _create_temporary(directory: Path, name: str) -> tuple[int, str]:
    """A new file beside the target, created with the usual permissions (umask)."""
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_CLOEXEC", 0)
    while True:
        tmp = str(directory / f".{name}.{secrets.token_hex(6)}.tmp")
        try:
            return os.open(tmp, flags, 0o666), tmp
        except FileExistsError:
            continue


# --- reading ---------------------------------------------------------------------------
def read(path: str | os.PathLike) -> Saved:
    """The checked content of a save file (see the module docstring)."""
    with open(path, "rb") as f:
        size = os.fstat(f.fileno()).st_size
        try:
            archive = zipfile.ZipFile(f)
        except _BROKEN as exc:
            raise StateError(
                f"{path} is not a softbody save: not an .npz archive ({exc})"
            ) from None
        with archive:
            return _Reader(path, archive, size).read()


class _Reader:
    members = MEMBERS  # the rule of each member (a subclass reads another kind of file)
    max_scalar_bytes = _MAX_SCALAR_BYTES

    def __init__(self, path, archive: zipfile.ZipFile, size: int) -> None:
        self.path = path
        self.archive = archive
        self.size = size
        self.infos: dict[str, zipfile.ZipInfo] = {}

    def fail(self, message: str) -> StateError:
        return StateError(f"{self.path}: {message}")

    def read(self) -> Saved:
        names = self.archive.namelist()
        keys = [n[: -len(".npy")] if n.endswith(".npy") else n for n in names]
        if len(set(names)) != len(names) or not all(n.endswith(".npy") for n in names):
            raise self.fail(f"not a softbody save: its members are {sorted(names)}")
        self.infos = dict(zip(keys, self.archive.infolist(), strict=True))
        for key, info in self.infos.items():
            self.check_stored_size(key, info)
        if "format" not in self.infos:
            raise StateError(
                f"{self.path} is not a softbody save: it holds {sorted(keys)}, "
                f"expected {sorted(FORMATS[SAVE_FORMAT][0])}"
            )
        fmt = self.scalar("format")
        if fmt not in FORMATS:
            raise self.fail(f"save format {fmt} is not one of {sorted(FORMATS)}")
        if set(keys) not in FORMATS[fmt]:
            raise StateError(
                f"{self.path} is not a softbody save of format {fmt}: it holds "
                f"{sorted(keys)}, expected {' or '.join(str(sorted(k)) for k in FORMATS[fmt])}"
            )
        cfg = self.config()
        # Every header first: nothing large is read before all of them are right.
        headers = {key: self.header(key, cfg) for key in sorted(keys) if key != "config"}
        arrays = {key: self.data(key, *headers[key]) for key in headers}
        step_count = self.integer("step_count", arrays["step_count"], 0, _MAX_STEP_COUNT)
        ext = arrays["external_magnitude"][()]
        try:
            external_magnitude = check_real("external_magnitude", float(ext), 0.0, 1e9)
        except ConfigError as exc:
            raise self.fail(f"external_magnitude={ext!r} is not {exc.allowed}") from None
        self.check_values(arrays)
        return Saved(
            config=cfg,
            positions=arrays["positions"],
            velocities=arrays["velocities"],
            pinned=arrays["pinned"],
            forces=arrays["forces"],
            step_count=step_count,
            gravity_enabled=bool(arrays["gravity_enabled"][()]),
            external_magnitude=external_magnitude,
            previous_positions=arrays.get("previous_positions"),
            broken_springs=arrays.get("broken_springs"),
        )

    def check_values(self, arrays: Mapping[str, np.ndarray]) -> None:
        """Each array's values within its rule: finite positions, bounded forces."""
        for key, arr in arrays.items():
            rule = self.members[key]
            if rule.shape == "points" and not np.all(np.isfinite(arr)):
                raise self.fail(f"{key} must be finite everywhere")
            if rule.bound is not None and np.any(np.abs(arr) > rule.bound):
                raise self.fail(f"{key} must be within ±{rule.bound:g} per component")

    def check_stored_size(self, key: str, info: zipfile.ZipInfo) -> None:
        if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
            raise self.fail(f"{key} uses zip compression method {info.compress_type}")
        if not 0 <= info.header_offset < self.size:
            raise self.fail(f"{key} starts at byte {info.header_offset} of a {self.size}-byte file")
        if info.compress_size > self.size:
            raise self.fail(f"{key} claims {info.compress_size} bytes in a {self.size}-byte file")
        stored = info.compress_type == zipfile.ZIP_STORED
        limit = info.compress_size if stored else info.compress_size * _MAX_DEFLATE_RATIO
        if info.file_size > limit:
            raise self.fail(f"{key} claims {info.file_size} bytes of data it cannot hold")

    def open(self, key: str):
        try:
            return self.archive.open(self.infos[key])
        except _BROKEN as exc:
            raise self.fail(f"{key} cannot be read: {exc}") from None

    def header(self, key: str, cfg: object) -> tuple[tuple[int, ...], bool, np.dtype]:
        """The member's .npy header, checked against its rule (and the grid of cfg)."""
        rule = self.members[key]
        with self.open(key) as fp:
            try:
                version = np.lib.format.read_magic(fp)
                if version == (1, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_1_0(fp)
                elif version == (2, 0):
                    shape, fortran, dtype = np.lib.format.read_array_header_2_0(fp)
                else:
                    raise self.fail(f"{key}: .npy format version {version} is not supported")
                offset = fp.tell()
            except _BROKEN as exc:
                raise self.fail(f"{key} is not a valid .npy array: {exc}") from None
        if dtype.kind not in rule.kinds or (rule.itemsize and dtype.itemsize != rule.itemsize):
            raise self.fail(f"{key} has dtype {dtype}, expected {_describe(rule)}")
        want = self.shape_of(rule, cfg)
        if tuple(shape) != want:
            raise self.fail(f"{key} has shape {tuple(shape)}, expected {want}")
        nbytes = math.prod(want) * dtype.itemsize
        if rule.shape == "scalar" and nbytes > self.max_scalar_bytes:
            raise self.fail(f"{key} holds {nbytes} bytes, more than a scalar needs")
        if self.infos[key].file_size != offset + nbytes:
            raise self.fail(
                f"{key} holds {self.infos[key].file_size - offset} bytes of data, "
                f"its header says {nbytes}"
            )
        return want, fortran, dtype

    def shape_of(self, rule: Member, cfg: object) -> tuple[int, ...]:
        """The shape a member of this rule must have (in the grid of cfg, a Config)."""
        if rule.shape == "scalar":
            return ()
        assert isinstance(cfg, Config)
        return cfg.shape if rule.shape in ("grid", "bits") else (*cfg.shape, 2)

    def data(self, key: str, shape: tuple[int, ...], fortran: bool, dtype: np.dtype) -> np.ndarray:
        """The member's array, read after its header was checked."""
        nbytes = math.prod(shape) * dtype.itemsize
        with self.open(key) as fp:
            try:
                fp.seek(self.infos[key].file_size - nbytes)
                raw = fp.read(nbytes)
                extra = fp.read(1)
            except _BROKEN as exc:
                raise self.fail(f"{key} cannot be read: {exc}") from None
        if len(raw) != nbytes or extra:
            raise self.fail(f"{key} holds {len(raw)} bytes of data, expected {nbytes}")
        rule = self.members[key]
        if rule.kinds == "b" and np.frombuffer(raw, np.uint8).max(initial=0) > 1:
            raise self.fail(f"{key} holds bytes other than 0 and 1 in a bool array")
        arr = np.frombuffer(raw, dtype).reshape(shape, order="F" if fortran else "C")
        native = _NATIVE.get(rule.shape, dtype.newbyteorder("="))
        return np.asarray(arr, dtype=native, order="C")  # copies only when it must

    def scalar(self, key: str) -> int:
        shape, fortran, dtype = self.header(key, None)
        return self.integer(key, self.data(key, shape, fortran, dtype), 0, _MAX_STEP_COUNT)

    def integer(self, key: str, value: np.ndarray, low: int, high: int) -> int:
        x = int(value[()])
        if not low <= x <= high:
            raise self.fail(f"{key}={x} is not an integer in [{low}, {high}]")
        return x

    def config(self) -> Config:
        shape, fortran, dtype = self.header("config", None)
        text = str(self.data("config", shape, fortran, dtype)[()])
        try:
            fields = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise self.fail(f"config is not JSON: {exc}") from None
        required = set(Config.field_names()) - set(EXTRA_FIELDS)
        if not isinstance(fields, dict) or not required <= set(fields) <= set(Config.field_names()):
            raise self.fail("its config does not have the fields of Config")
        try:
            return Config(**fields)
        except ConfigError as exc:
            raise ConfigError(
                exc.field, exc.value, f"{exc.allowed} (config of {self.path})"
            ) from None


def _describe(rule: Member) -> str:
    kinds = {"f": "float", "i": "int", "u": "uint", "b": "bool", "U": "text"}
    names = " or ".join(kinds[k] for k in rule.kinds)
    return f"{names}{rule.itemsize * 8 if rule.itemsize and rule.kinds != 'b' else ''}"
