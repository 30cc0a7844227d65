"""How a distributed run cuts the grid: one band of whole rows per rank, and the window
of rows each rank steps (its band with a halo of rows from its neighbours).

A point's step reads rows up to ``reach`` away (1; 2 with bend springs). A rank steps its
window as a grid of its own for K steps: rows near a window edge that is not the
grid's own edge miss their neighbours beyond it and go wrong, one ``reach`` further
inwards per step, so after K steps rows at least ``reach * K`` from that edge are still
exact. A halo of ``reach * K`` rows on each cut side therefore keeps the band exact; the
halo is then refreshed from the neighbours that own it (docs/distributed.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..config import Config
from ..contract import RNG_GOLDEN, RNG_INDEX_MUL
from ..errors import ConfigError

U64 = 1 << 64
#: Most steps between two halo exchanges (the engines' deepest blocking).
MAX_STEPS_PER_EXCHANGE = 32


@dataclass(frozen=True)
class Band:
    """Rank ``rank`` owns rows [first, stop) and steps rows [window_first, window_stop)."""

    rank: int
    first: int
    stop: int
    window_first: int
    window_stop: int

    @property
    def rows(self) -> int:
        return self.stop - self.first

    @property
    def window_rows(self) -> int:
        return self.window_stop - self.window_first

    @property
    def owned(self) -> slice:
        """The band's rows within the window."""
        return slice(self.first - self.window_first, self.stop - self.window_first)


def reach(cfg: Config) -> int:
    """How many rows away a point's step reads (bend springs reach the second row)."""
    return 2 if cfg.bend_coeff != 0.0 else 1


def band_rows(rows: int, ranks: int, bands: Sequence[int] | None) -> list[int]:
    """Rows per rank: ``bands`` as given (checked), else as even as possible."""
    if bands is None:
        if rows < ranks:
            raise ConfigError("rows", rows, f"at least one row per rank ({ranks} ranks)")
        return [(r + 1) * rows // ranks - r * rows // ranks for r in range(ranks)]
    counts = list(bands)
    ok = (
        len(counts) == ranks
        and all(isinstance(n, int) and not isinstance(n, bool) and n >= 1 for n in counts)
        and sum(counts) == rows
    )
    if not ok:
        raise ConfigError("bands", bands, f"{ranks} row counts >= 1 that sum to rows={rows}")
    return counts


def steps_per_exchange(cfg: Config, counts: Sequence[int], asked: int | None) -> int:
    """K: steps between halo exchanges. Each exchange costs a message per neighbour and
    ``2 * reach * K`` recomputed rows per band, so the default is the deepest K (up to
    32) whose halo stays within a sixteenth of the thinnest band, and even (the CPU
    engine's blocking depth on wide grids is 2). A halo may not be wider than a
    neighbour's band."""
    thinnest = min(counts)
    limit = MAX_STEPS_PER_EXCHANGE
    if len(counts) > 1:
        limit = min(limit, thinnest // reach(cfg))
    if limit < 1:
        raise ConfigError(
            "bands", list(counts), f"at least {reach(cfg)} rows per band (the step's reach)"
        )
    if asked is not None:
        if not isinstance(asked, int) or isinstance(asked, bool) or not 1 <= asked <= limit:
            raise ConfigError(
                "steps_per_exchange", asked, f"None or an integer in [1, {limit}] for these bands"
            )
        return asked
    k = max(1, min(limit, thinnest // (16 * reach(cfg))))
    return k - k % 2 if k > 1 else k


def cut(cfg: Config, counts: Sequence[int], k: int) -> list[Band]:
    """Every rank's band and window for K steps per exchange."""
    halo = reach(cfg) * k
    out, first = [], 0
    for rank, n in enumerate(counts):
        stop = first + n
        out.append(Band(rank, first, stop, max(0, first - halo), min(cfg.rows, stop + halo)))
        first = stop
    return out


def window_seed(seed: int, first_row: int, cols: int) -> int:
    """The seed that gives a window starting at ``first_row`` the grid's random force.

    The contract's hash starts from ``seed*GOLDEN + (2*index + comp)*INDEX_MUL + ...``
    with ``index = r*cols + c``; a window numbers its points from its first row, which
    lowers that sum by ``2*first_row*cols*INDEX_MUL``. GOLDEN is odd, so invertible
    modulo 2^64, and a seed larger by that amount over GOLDEN restores the sum exactly:
    the engines need no offset of their own."""
    shift = 2 * first_row * cols * RNG_INDEX_MUL * pow(RNG_GOLDEN, -1, U64)
    return (seed + shift) % U64
