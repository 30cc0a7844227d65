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


def test_source_has_a_line_directive():
    text = cuda_loader.read_source()
    assert text.startswith(f'#line 1 "{cuda_loader.SOURCE_NAME}"\n')
    assert "fused_kernel" in text


def test_options_differ_only_in_arithmetic():
    parity = cuda_loader.COMPILE_OPTIONS["parity"]
    assert {"-fmad=false", "-prec-sqrt=true", "-prec-div=true", "-ftz=false"} <= set(parity)
    assert "--use_fast_math" in cuda_loader.COMPILE_OPTIONS["fast"]
