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
    for kernel in ("point_kernel", "fused_kernel", "resident_kernel", "extended_kernel"):
        assert kernel in text


@pytest.mark.skipif(REASON is not None, reason=f"NVRTC unavailable: {REASON}")
def test_exact_kernels_have_no_flush_to_zero_arithmetic(checker):
    # The exact engine keeps subnormal results like the CPU: in its stepping kernels no
    # add, multiply or fused multiply-add may be an .FTZ instruction (IEEE division and
    # square root, which the contract avoids, come as library sequences with FTZ inside).
    found = checker.ftz_arithmetic("parity", "sm_90")
    if found is None:
        pytest.skip("nvdisasm is not installed (pip install nvidia-cuda-nvdisasm)")
    kinds = ("point_kernel", "fused_kernel", "resident_kernel")
    stepping = {k: v for k, v in found.items() if any(kind in k for kind in kinds)}
    assert stepping and len(stepping) == sum(
        1 for n in cuda_loader.kernel_names() if any(kind in n for kind in kinds)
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


def test_nvrtc_gets_the_modes_options_last():
    # NVRTC keeps the last of repeated options: CuPy's own compile appends -ftz=true
    # after the caller's, so the engine compiles itself and appends nothing.
    options = cuda_loader.nvrtc_options("parity", "sm_90")
    assert options[0] == "-arch=sm_90"
    assert options[1:] == cuda_loader.COMPILE_OPTIONS["parity"]
    assert [o for o in options if o.startswith("-ftz")] == ["-ftz=false"]


def test_target_is_the_cards_cubin_or_older_ptx():
    assert cuda_loader.target_for(90, (80, 86, 89, 90, 100)) == "sm_90"
    assert cuda_loader.target_for(91, (80, 90, 100)) == "compute_90"
    from softbody.errors import BackendUnavailableError

    with pytest.raises(BackendUnavailableError, match="compute capability 70"):
        cuda_loader.target_for(70, (75, 80))


TINY = 'extern "C" __global__ void scale(float* a, float b) { a[0] = a[0] * b + b; }'


@pytest.mark.skipif(REASON is not None, reason=f"NVRTC unavailable: {REASON}")
def test_exact_compile_keeps_subnormals_where_cupys_would_flush():
    # The engine's compile of a multiply-add in the exact mode gives IEEE mul/add
    # without .ftz; the same options with CuPy's appended -ftz=true give .ftz: the
    # flush would make CPU and CUDA differ by about 1e-36 m.
    from softbody.backends import nvrtc

    api = nvrtc.BindingsNvrtc()
    options = cuda_loader.nvrtc_options("parity", "compute_90")

    def arithmetic(opts):
        ptx = nvrtc.compile_program(api, TINY, "tiny.cu", opts, ("scale",)).binary.decode()
        return [
            ln.split()[0]
            for ln in ptx.splitlines()
            if ln.split()[:1]
            in (["mul.rn.f32"], ["add.rn.f32"], ["mul.rn.ftz.f32"], ["add.rn.ftz.f32"])
        ]

    assert arithmetic(options) == ["mul.rn.f32", "add.rn.f32"]
    assert arithmetic((*options, "-ftz=true")) == ["mul.rn.ftz.f32", "add.rn.ftz.f32"]


@pytest.mark.skipif(REASON is not None, reason=f"NVRTC unavailable: {REASON}")
def test_compiled_modules_are_cached_by_everything_that_goes_in(tmp_path, monkeypatch):
    from softbody.backends import nvrtc

    monkeypatch.setenv(nvrtc.CACHE_ENV, str(tmp_path))
    api = nvrtc.BindingsNvrtc()
    options = cuda_loader.nvrtc_options("parity", "compute_90")
    path, lowered = nvrtc.cached_module(api, TINY, "tiny.cu", options, ("scale",))
    assert path.parent == tmp_path and lowered == {"scale": "scale"}
    assert b"mul.rn.f32" in path.read_bytes()
    calls = []

    def compile_again(*args):
        calls.append(args)
        raise LookupError("compiled")

    monkeypatch.setattr(nvrtc, "compile_program", compile_again)
    assert nvrtc.cached_module(api, TINY, "tiny.cu", options, ("scale",)) == (path, lowered)
    assert calls == []  # the second load compiled nothing
    fast = cuda_loader.nvrtc_options("fast", "compute_90")
    with pytest.raises(LookupError):  # other options: another key, so it compiles again
        nvrtc.cached_module(api, TINY, "tiny.cu", fast, ("scale",))
    assert len(calls) == 1


@pytest.mark.skipif(REASON is not None, reason=f"NVRTC unavailable: {REASON}")
def test_compile_errors_carry_nvrtcs_log():
    from softbody.backends import nvrtc

    with pytest.raises(nvrtc.CompileError, match="undefined_thing"):
        nvrtc.compile_program(
            nvrtc.BindingsNvrtc(),
            "__global__ void k() { undefined_thing(); }",
            "bad.cu",
            ("-arch=compute_90",),
            ("k",),
        )
