"""A progress bar over a study's chunks: tqdm where installed, else one stderr line."""

from __future__ import annotations

import sys


class Progress:
    def __init__(self, total: int, done: int = 0, enabled: bool = True) -> None:
        self.total, self.done, self._bar = total, done, None
        self.enabled = enabled
        if not enabled:
            return
        try:
            from tqdm import tqdm
        except ImportError:
            self._line()
        else:
            self._bar = tqdm(total=total, initial=done, unit="chunk", desc="sweep")

    def advance(self) -> None:
        self.done += 1
        if self._bar is not None:
            self._bar.update(1)
        elif self.enabled:
            self._line()

    def close(self) -> None:
        if self._bar is not None:
            self._bar.close()
        elif self.enabled:
            print(file=sys.stderr)

    def _line(self) -> None:
        print(f"\rsweep: {self.done}/{self.total} chunks", end="", file=sys.stderr, flush=True)
