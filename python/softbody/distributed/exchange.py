"""The halo exchange: after every K steps each rank sends the rows its neighbours' halos
hold (both positions of the state pair, and torn-spring bits) and receives its own.

Two ``Sendrecv`` sweeps over MPI (upwards, then downwards), with contiguous NumPy
buffers: no pickling, no transport of our own. The GPU backends stage the rows through
host memory (rows_pair), which works for ranks that share one card as for one card per
rank; the halo is a few rows of the band (docs/distributed.md)."""

from __future__ import annotations

import numpy as np

from .bands import Band
from .window import Window


class Halo:
    def __init__(self, comm, bands: list[Band], rank: int, cols: int, tear: bool) -> None:
        from mpi4py import MPI

        self.comm = comm
        self.tear = tear
        me = bands[rank]
        self.up = rank - 1 if rank > 0 else MPI.PROC_NULL
        self.down = rank + 1 if rank + 1 < len(bands) else MPI.PROC_NULL
        # What this rank sends: its first rows to the rank above (that rank's lower
        # halo), its last rows to the rank below; what it receives: its own halos.
        above = bands[rank - 1] if rank > 0 else None
        below = bands[rank + 1] if rank + 1 < len(bands) else None
        self.send_up = (me.first, above.window_stop) if above else (me.first, me.first)
        self.send_down = (below.window_first, me.stop) if below else (me.stop, me.stop)
        self.recv_above = (me.window_first, me.first)
        self.recv_below = (me.stop, me.window_stop)
        self.cols = cols

    def exchange(self, window: Window) -> None:
        """Refreshes the window's halo from its neighbours (collective with them)."""
        bits = window.broken_springs() if self.tear else None  # read once for both sweeps
        got_below = self._sweep(window, bits, self.send_up, self.up, self.recv_below, self.down)
        got_above = self._sweep(window, bits, self.send_down, self.down, self.recv_above, self.up)
        for (first, _), got in ((self.recv_below, got_below), (self.recv_above, got_above)):
            if got is not None:
                pair, broken = got
                window.set_rows_pair(first, pair[0], pair[1])
                if bits is not None:
                    bits[window.local(first) : window.local(first) + len(broken)] = broken
        if bits is not None and (got_below or got_above):
            window.set_broken_springs(bits)

    def _sweep(
        self, window: Window, bits, send: tuple[int, int], dest, recv: tuple[int, int], source
    ):
        """Sends rows ``send`` to ``dest`` and receives rows ``recv`` from ``source``."""
        pair_out, broken_out = self._pack(window, bits, *send)
        n_in = recv[1] - recv[0]
        pair_in = np.empty((2, n_in, self.cols, 2), dtype=np.float32)
        self.comm.Sendrecv(
            pair_out, dest=dest, sendtag=1, recvbuf=pair_in, source=source, recvtag=1
        )
        broken_in = None
        if bits is not None:
            broken_in = np.empty((n_in, self.cols), dtype=np.uint8)
            self.comm.Sendrecv(
                broken_out, dest=dest, sendtag=2, recvbuf=broken_in, source=source, recvtag=2
            )
        return (pair_in, broken_in) if n_in else None

    def _pack(self, window: Window, bits, first: int, stop: int):
        """Rows [first, stop) of the pair (and of ``bits``), contiguous for MPI."""
        if stop <= first:
            empty = np.empty((2, 0, self.cols, 2), dtype=np.float32)
            return empty, np.empty((0, self.cols), dtype=np.uint8)
        prev, cur = window.rows_pair(first, stop)
        broken = None
        if bits is not None:
            broken = np.ascontiguousarray(bits[window.local(first) : window.local(stop)])
        return np.stack([prev, cur]), broken
