#!/usr/bin/env python3
"""Compile cuda/softbody.cu with NVRTC for sm_90 in every mode; no GPU needed.

Uses PyPI's ``cuda-bindings`` and ``nvidia-cuda-nvrtc-cu12`` (the ``dev`` extra), the
same compile call, options and kernel instantiations as the engine
(softbody.backends.nvrtc.compile_program, cuda_loader.nvrtc_options):
each mode's module, and the extended step's module (compiled in EXTENDED_MODE only).
Exits non-zero on any compiler error or warning, printing NVRTC's log.

    python scripts/check_cuda_compile.py [--arch sm_90]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def _loader():
    try:
        from softbody.backends import cuda_loader
    except ImportError:
        sys.path.insert(0, str(REPO / "python"))
        from softbody.backends import cuda_loader
    return cuda_loader


def _program(mode: str, arch: str, names: tuple[str, ...] | None):
    """The module the engine would load for ``mode`` on an ``arch`` card: the same
    source, options and compile call (backends/nvrtc.py), through cuda-bindings."""
    loader = _loader()
    from softbody.backends import nvrtc

    names = loader.kernel_names() if names is None else names
    options = loader.nvrtc_options(mode, arch)
    return nvrtc.compile_program(
        nvrtc.BindingsNvrtc(), loader.read_source(), loader.SOURCE_NAME, options, names
    )


def compile_mode(
    mode: str, arch: str = "sm_90", names: tuple[str, ...] | None = None
) -> tuple[bool, str, dict[str, str]]:
    """Compile one mode's module (default: its kernel_names()): (ok, NVRTC log, {name
    expression: lowered name})."""
    from softbody.backends.nvrtc import CompileError

    try:
        program = _program(mode, arch, names)
    except CompileError as exc:
        return False, str(exc), {}
    return True, program.log, program.lowered


def _cubin(mode: str, arch: str, names: tuple[str, ...] | None = None) -> bytes:
    return _program(mode, arch, names).binary


def _nvdisasm() -> str | None:
    import shutil

    try:
        import nvidia  # the nvidia-cuda-nvdisasm wheel puts it under nvidia/cu*/bin
    except ImportError:
        return shutil.which("nvdisasm")
    for root in getattr(nvidia, "__path__", []):
        for path in sorted(Path(root).glob("cu*/bin/nvdisasm")):
            return str(path)
    return shutil.which("nvdisasm")


def ftz_arithmetic(
    mode: str, arch: str = "sm_90", names: tuple[str, ...] | None = None
) -> dict[str, list[str]] | None:
    """{kernel (mangled): its FADD/FMUL/FFMA .FTZ instructions} from the SASS of ``mode``
    (its module, or the kernels ``names``), or None when no nvdisasm is installed."""
    import re
    import subprocess
    import tempfile

    tool = _nvdisasm()
    if tool is None:
        return None
    with tempfile.NamedTemporaryFile(suffix=".cubin") as f:
        f.write(_cubin(mode, arch, names))
        f.flush()
        sass = subprocess.run([tool, "-c", f.name], capture_output=True, text=True, check=True)
    found: dict[str, list[str]] = {}
    kernel = None
    for line in sass.stdout.splitlines():
        head = re.match(r"^\.text\.(\S+):", line)
        if head:
            kernel = head.group(1)
            found[kernel] = []
        elif kernel and re.search(r"\b(FADD|FMUL|FFMA)\.[A-Z.]*FTZ", line):
            found[kernel].append(line.strip())
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arch", default="sm_90", help="GPU architecture (default sm_90)")
    args = parser.parse_args(argv)
    loader = _loader()
    from softbody.backends import nvrtc

    major, minor = nvrtc.BindingsNvrtc().version()
    print(f"NVRTC {major}.{minor}, target {args.arch}")
    failed = False
    modules = [(mode, mode, None) for mode in loader.MODES]
    modules.append(("extended", loader.EXTENDED_MODE, loader.extended_kernel_names()))
    for label, mode, names in modules:
        t0 = time.perf_counter()
        ok, log, lowered = compile_mode(mode, args.arch, names)
        took = time.perf_counter() - t0
        warned = bool(log) and "warning" in log.lower()
        verdict = "ok" if ok and not log else ("WARNINGS" if ok and warned else "FAILED")
        if ok and log and not warned:
            verdict = "FAILED (unexpected compiler output)"
        print(f"{label:>8}: {verdict}, {len(lowered)} kernels, {took:.1f} s")
        if log:
            print(log)
        failed |= verdict != "ok"
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
