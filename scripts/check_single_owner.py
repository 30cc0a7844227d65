#!/usr/bin/env python3
"""Checks that every engine-contract constant has one owner, rust/contract.rs.

For each constant softbody._core.contract() names, no other source file may define it
(``NAME = value`` or ``const NAME: T = value``) or spell its value as a literal, where
the value is distinctive enough to grep for (large integers, hex patterns, reals);
cuda/contract.h is generated from the owner and is compared with it separately (cargo
test, tests/test_contract.py). Prints each violation; exits 1 if there are any.

    python scripts/check_single_owner.py
"""

from __future__ import annotations

import re
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
OWNER = Path("rust/contract.rs")
GENERATED = Path("cuda/contract.h")
#: Where the engine's rules are written: the Rust engine, the kernels, the Python
#: package, the scripts and the host emulation.
SOURCES = (
    "rust/**/*.rs",
    "cuda/*.cu",
    "cuda/*.h",
    "python/**/*.py",
    "scripts/*.py",
    "tests/host_emulation/*.h",
    "tests/host_emulation/*.cpp",
    "build.rs",
)


def spellings(name: str, value: int | float) -> list[str]:
    """Literal spellings of a value that would only be there if restated (none for small
    integers or powers of two, which appear everywhere for other reasons: sizes, shifts;
    the definition check catches those constants)."""
    if isinstance(value, float):
        out = {repr(value), f"{value:e}", f"{value:g}"}
        return [s for s in out if len(s) >= 4]
    if abs(value) < 1000 or value & (value - 1) == 0:
        return []
    out = [str(value), f"{value:_}", hex(value), _grouped_hex(value)]
    return out


def _grouped_hex(value: int) -> str:
    hx = f"{value:x}"
    groups = []
    while hx:
        groups.insert(0, hx[-4:])
        hx = hx[:-4]
    return "0x" + "_".join(groups)


def violations(repo: Path = REPO) -> list[str]:
    """Every restated contract constant under ``repo``, one line each."""
    try:
        from softbody import _core
    except ImportError:
        sys.path.insert(0, str(REPO / "python"))
        from softbody import _core

    constants = _core.contract()["constants"]
    files = sorted({p for pattern in SOURCES for p in repo.glob(pattern)})
    texts = {p.relative_to(repo): p.read_text(encoding="utf-8") for p in files}
    found = []
    for name, value in constants.items():
        define = re.compile(
            rf"^\s*(?:pub\s+)?(?:const(?:expr)?\s+)?(?:[\w:<>\s]+\s)?{name}\s*(?::\s*[\w:]+)?\s*=\s*[-\d(]",
            re.M,
        )
        literals = sorted(set(spellings(name, value)), key=len, reverse=True)
        for path, text in texts.items():
            if path in (OWNER, GENERATED):
                continue
            if define.search(text):
                found.append(f"{path}: defines {name} (rust/contract.rs owns it)")
            for lit in literals:
                pattern = rf"(?<![\w.]){re.escape(lit)}(?![\w.])"
                if re.search(pattern, text, re.I):
                    found.append(f"{path}: spells {name}'s value as {lit!r}")
                    break
    return found


def main() -> int:
    found = violations()
    for line in found:
        print(line)
    if found:
        print(
            f"{len(found)} restated contract constants: take them from softbody._core / "
            "softbody.contract (Python), crate::contract (Rust) or contract.h (CUDA)"
        )
        return 1
    print("every contract constant has one owner (rust/contract.rs)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
