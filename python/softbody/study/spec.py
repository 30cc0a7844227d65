"""A study's specification: its members, how long they run, how they are chunked.

A spec is plain data (JSON-able) so that it hashes to a stable key for resuming and
travels to a Dask worker as it is; a chunk is a function of the spec and its index only.
"""

from __future__ import annotations

import functools
import hashlib
import itertools
import json
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypedDict

from ..config import Config
from ..errors import ConfigError
from .measure import RECORDS

#: Changes whenever what a chunk computes changes, so old stored chunks are not reused.
FORMAT = 1


def grid(**axes: Sequence[object]) -> list[dict[str, object]]:
    """The Cartesian product of the axes, the last varying fastest:
    ``grid(dt=[0.01, 0.02], seed=[0, 1])`` -> four members."""
    names = list(axes)
    return [dict(zip(names, values, strict=True)) for values in itertools.product(*axes.values())]


class Task(TypedDict):
    """One chunk's work as plain data (``Study.task``): the study's settings, the base
    Config's fields, and the chunk's own members from member index ``first`` on."""

    format: int
    base: dict[str, Any]
    params: list[dict[str, Any]]
    steps: int
    every: int
    chunk_size: int
    records: list[str]
    first: int


@dataclass(frozen=True)
class Study:
    base: Config
    members: tuple[Config, ...]
    params: tuple[dict[str, object], ...]  # each member's values of the varied fields
    steps: int
    every: int
    chunk_size: int
    records: tuple[str, ...]

    @property
    def sample_steps(self) -> list[int]:
        """The step counts at which kinetic energy is sampled: every, 2 every, ... steps."""
        return sample_steps(self.steps, self.every)

    def to_dict(self) -> dict[str, Any]:
        return dict(self._plain_dict)

    @functools.cached_property
    def _plain_dict(self) -> dict[str, Any]:
        base = self.base.to_dict()
        if self.base._rest_follows_spacing:  # kept following a varied spacing
            base["rest_length"] = None
        return {
            "format": FORMAT,
            "base": _plain(base),
            "params": [_plain(p) for p in self.params],
            "steps": self.steps,
            "every": self.every,
            "chunk_size": self.chunk_size,
            "records": list(self.records),
        }

    def task(self, index: int) -> Task:
        """What chunk ``index`` needs, and nothing more: the payload of one Dask task."""
        members = self.chunks()[index]
        d = self.to_dict()
        return Task(
            format=d["format"],
            base=d["base"],
            params=d["params"][members.start : members.stop],
            steps=self.steps,
            every=self.every,
            chunk_size=self.chunk_size,
            records=list(self.records),
            first=members.start,
        )

    def key(self) -> str:
        """A hash of everything that decides the results (16 hex digits)."""
        text = json.dumps(self.to_dict(), sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def chunks(self) -> list[range]:
        """Member index ranges: at most chunk_size members of one grid shape each."""
        return list(self._chunks)

    @functools.cached_property
    def _chunks(self) -> list[range]:
        out: list[range] = []
        start = 0
        for i in range(1, len(self.members) + 1):
            end_of_shape = (
                i == len(self.members) or self.members[i].shape != self.members[start].shape
            )
            if end_of_shape or i - start == self.chunk_size:
                out.append(range(start, i))
                start = i
        return out


def make_study(
    params: Mapping[str, Sequence[object]] | Sequence[Mapping[str, object]],
    base: Config | None,
    steps: int,
    every: int | None,
    chunk_size: int,
    records: Sequence[str] | None,
) -> Study:
    """A validated Study: ``params`` is a grid (field -> values) or a list of members."""
    base = Config() if base is None else base
    rows = grid(**params) if isinstance(params, Mapping) else [dict(p) for p in params]
    if not rows:
        raise ConfigError("params", params, "at least one member")
    members = tuple(base.replace(**p) for p in rows)  # each value validated by Config
    steps = _positive("steps", steps)
    every = steps if every is None else _positive("every", every)
    records = tuple(RECORDS if records is None else records)
    unknown = [r for r in records if r not in RECORDS]
    if unknown:
        raise ConfigError("records", unknown, f"a subset of {', '.join(RECORDS)}")
    params_plain = tuple(_plain(p) for p in rows)
    chunk = _positive("chunk_size", chunk_size)
    return Study(base, members, params_plain, steps, min(every, steps), chunk, records)


def sample_steps(steps: int, every: int) -> list[int]:
    return list(range(every, steps + 1, every))


def _positive(name: str, value: object) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(name, value, "a positive integer")
    return value


def _plain(d: Mapping[str, object]) -> dict[str, Any]:
    """Values as JSON has them (tuples as lists), for hashing and transport."""
    return json.loads(json.dumps(dict(d)))


def task_configs(task: Task) -> list[Config]:
    """The members' Configs of a ``Study.task``."""
    base = Config(**_config_fields(task["base"]))
    return [base.replace(**p) for p in task["params"]]


def _config_fields(d: Mapping[str, Any]) -> dict[str, Any]:
    """Config's fields from their JSON form (lists back to tuples)."""
    out = dict(d)
    out["wind_velocity"] = tuple(out["wind_velocity"])
    out["circles"] = tuple(tuple(c) for c in out["circles"])
    return out
