#!/usr/bin/env python3
"""The hash of the engine's sources, as build.rs computes it into softbody._core.

python scripts/source_hash.py            # print the checkout's hash
python scripts/source_hash.py --check    # exit 1 unless the installed engine matches
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def engine_sources(root: Path = REPO) -> list[str]:
    files = ["Cargo.toml", "build.rs"]
    for folder, pattern in (("rust", "*.rs"), ("cuda", "*.cu")):
        files += [p.relative_to(root).as_posix() for p in (root / folder).rglob(pattern)]
    return sorted(files)


def source_hash(root: Path = REPO) -> str:
    h = 0xCBF29CE484222325
    for name in engine_sources(root):
        data = name.encode() + b"\0" + (root / name).read_bytes() + b"\0"
        for b in data:
            h = ((h ^ b) * 0x100000001B3) & 0xFFFFFFFFFFFFFFFF
    return f"{h:016x}"


def main() -> int:
    mine = source_hash()
    if "--check" not in sys.argv:
        print(mine)
        return 0
    from softbody import _core

    if _core.source_hash != mine:
        print(
            f"the installed engine was built from other sources (engine {_core.source_hash}, "
            f"commit {_core.build_commit}; checkout {mine}): rebuild the wheel from this commit",
            file=sys.stderr,
        )
        return 1
    print(f"engine matches the checkout: {mine} (commit {_core.build_commit})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
