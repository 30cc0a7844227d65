#!/usr/bin/env python3
"""The hash of the engine's sources (rust/source_hash.rs, which build.rs compiles into
softbody._core), for this checkout.

python scripts/source_hash.py            # print the checkout's hash
python scripts/source_hash.py --check    # exit 1 unless the installed engine matches
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def source_hash(root: Path = REPO) -> str:
    """The checkout's hash, computed by the engine's own code (rust/source_hash.rs)."""
    from softbody import _core

    return _core.hash_checkout(root)


def main() -> int:
    from softbody import _core

    mine = source_hash()
    if "--check" not in sys.argv:
        print(mine)
        return 0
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
