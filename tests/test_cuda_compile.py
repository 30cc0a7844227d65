"""cuda/softbody.cu compiles for sm_90 with NVRTC in every mode, without a GPU.

Needs ``cuda-bindings`` and ``nvidia-cuda-nvrtc-cu12`` (the ``dev`` extra); skipped with
the reason where they are missing. Runs scripts/check_cuda_compile.py's check.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest
from softbody.backends import cuda_loader

SCRIPT = Path(__file__).resolve().parents[1] / "scripts" / "check_cuda_compile.py"


def _nvrtc_reason() -> str | None:
    try:
        from cuda.bindings import nvrtc
    except ImportError as exc:
        return f"cuda-bindings is not installed ({exc}); pip install -e '.[dev]'"
    try:
        err, _, _ = nvrtc.nvrtcVersion()
    except Exception as exc:  # the NVRTC shared library itself is missing
        return f"NVRTC did not load ({exc}); pip install nvidia-cuda-nvrtc-cu12"
    if err != nvrtc.nvrtcResult.NVRTC_SUCCESS:
        return f"NVRTC did not load ({err}); pip install nvidia-cuda-nvrtc-cu12"
    return None


REASON = _nvrtc_reason()


@pytest.fixture(scope="module")
def checker():
    spec = importlib.util.spec_from_file_location("check_cuda_compile", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.skipif(REASON is not None, reason=f"NVRTC unavailable: {REASON}")
@pytest.mark.parametrize("mode", cuda_loader.MODES)
def test_compiles_without_errors_or_warnings(checker, mode):
    ok, log, lowered = checker.compile_mode(mode, "sm_90")
    assert ok, log
    assert log == "", f"NVRTC printed (warnings count as failures):\n{log}"
    assert set(lowered) == set(cuda_loader.kernel_names())


@pytest.mark.skipif(REASON is not None, reason=f"NVRTC unavailable: {REASON}")
def test_extended_module_compiles_without_errors_or_warnings(checker):
    # The extended step's own module (shear, bend, tearing, wind, obstacles): compiled
    # with the exact options only, for both CUDA backends.
    names = cuda_loader.extended_kernel_names()
    assert cuda_loader.EXTENDED_MODE == "parity"
    ok, log, lowered = checker.compile_mode(cuda_loader.EXTENDED_MODE, "sm_90", names)
    assert ok, log
    assert log == "", f"NVRTC printed (warnings count as failures):\n{log}"
    assert set(lowered) == set(names)
    assert sum("extended_kernel" in n for n in lowered) == 4


def test_source_has_a_line_directive():
    text = cuda_loader.read_source()
    assert text.startswith(f'#line 1 "{cuda_loader.SOURCE_NAME}"\n')
    assert "stream_kernel" in text and "resident_kernel" in text and "extended_kernel" in text


@pytest.mark.skipif(REASON is not None, reason=f"NVRTC unavailable: {REASON}")
def test_exact_kernels_have_no_flush_to_zero_arithmetic(checker):
    # The exact engine keeps subnormal results like the CPU: in its stepping kernels no
    # add, multiply or fused multiply-add may be an .FTZ instruction. (v1's IEEE
    # division and square root came as library sequences with FTZ multiplies inside.)
    found = checker.ftz_arithmetic("parity", "sm_90")
    if found is None:
        pytest.skip("nvdisasm is not installed (pip install nvidia-cuda-nvdisasm)")
    stepping = {k: v for k, v in found.items() if "stream_kernel" in k or "resident_kernel" in k}
    assert stepping and len(stepping) == sum(
        1 for n in cuda_loader.kernel_names() if "stream" in n or "resident" in n
    )
    assert all(not v for v in stepping.values()), {k: v[:3] for k, v in stepping.items() if v}
    # The extended step's module, in the mode both CUDA backends load it in.
    names = cuda_loader.extended_kernel_names()
    found = checker.ftz_arithmetic(cuda_loader.EXTENDED_MODE, "sm_90", names)
    extended = {k: v for k, v in found.items() if "extended_kernel" in k}
    assert len(extended) == sum(1 for n in names if "extended_kernel" in n) == 4
    assert all(not v for v in extended.values()), {k: v[:3] for k, v in extended.items() if v}


def test_options_differ_only_in_arithmetic():
    parity = cuda_loader.COMPILE_OPTIONS["parity"]
    assert {"-fmad=false", "-prec-sqrt=true", "-prec-div=true", "-ftz=false"} <= set(parity)
    assert "--use_fast_math" in cuda_loader.COMPILE_OPTIONS["fast"]
