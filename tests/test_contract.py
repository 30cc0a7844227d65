"""The engine contract has one owner, rust/contract.rs: the generated CUDA header is
current, the Python side's limits and ranges are the native module's, the two
validations agree field by field, and no contract constant is restated elsewhere."""

from __future__ import annotations

import dataclasses
import math
import sys
import types
from pathlib import Path

import numpy as np
import pytest
import softbody
from softbody import _core, config, contract
from softbody.backends import cpu, cuda_loader

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "scripts"))
import check_single_owner  # noqa: E402


def test_the_generated_header_is_current():
    header = (REPO / "cuda" / "contract.h").read_text(encoding="utf-8")
    assert header == _core.cuda_contract_header(), (
        "cuda/contract.h is stale: SOFTBODY_WRITE_HEADER=1 cargo test contract"
    )
    # The kernels compile the header as _core writes it, in place of the #include.
    source = cuda_loader.read_source()
    assert _core.cuda_contract_header() in source
    assert f'#include "{cuda_loader.HEADER_NAME}"' not in source


def test_python_limits_are_the_native_modules():
    native = _core.contract()["constants"]
    for name in ("MAX_POINTS", "MAX_SIDE", "MAX_CIRCLES", "MAX_STEPS_PER_PASS", "MAX_FORCE"):
        assert getattr(contract, name) == native[name], name
    assert config.MAX_CIRCLES is contract.MAX_CIRCLES
    assert cpu.STEPS_PER_PASS == tuple(range(1, native["MAX_STEPS_PER_PASS"] + 1))
    assert max(cuda_loader.STEPS_PER_PASS) <= native["MAX_STEPS_PER_PASS"]
    with pytest.raises(softbody.ConfigError, match=str(native["MAX_STEPS_PER_PASS"])):
        _core.Engine(softbody.Config(rows=4, cols=4), 1, native["MAX_STEPS_PER_PASS"] + 1)
    too_many = tuple((float(i), 0.0, 0.5) for i in range(native["MAX_CIRCLES"] + 1))
    with pytest.raises(softbody.ConfigError) as info:
        softbody.Config(circles=too_many)
    assert info.value.field == "circles"


def test_struct_layouts_are_the_native_modules():
    for name, spec in _core.contract()["structs"].items():
        dtype = contract.struct_dtype(name)
        assert dtype.itemsize == spec["size"]
        assert [(f, dtype.fields[f][1]) for f in dtype.names] == [
            (f, offset) for f, _, _, offset in spec["fields"]
        ]
    cfg = softbody.Config(rows=3, cols=5, seed=7, dt=0.004)
    phys = np.frombuffer(_core.phys_struct(cfg), dtype=contract.struct_dtype("Phys"))[0]
    step = dict(_core.step_constants(cfg, True, 0.0))
    assert (phys["seed"], phys["rows"], phys["cols"]) == (7, 3, 5)
    for field in ("dt", "gain", "spring_gain", "rest_length", "neg_damp_gain"):
        assert phys[field] == np.float32(step[field]), field


SPEC_FIELDS = ("spring_coeff", "rest_length", "damping_coeff", "mass", "gravity", "dt")


@pytest.mark.parametrize("field", SPEC_FIELDS)
@pytest.mark.parametrize("side", ["low", "high"])
def test_python_and_rust_validate_with_one_set_of_ranges(field, side):
    low, high = contract.RANGES[field]
    ok = low if side == "low" else high
    bad = np.nextafter(low, -math.inf) if side == "low" else np.nextafter(high, math.inf)
    base = softbody.Config(rows=3, cols=3)
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base) if f.init}
    # At the edge: both accept (an object with Config's fields reaches Rust unchecked).
    softbody.Config(**{**fields, field: ok})
    _core.step_constants(types.SimpleNamespace(**{**fields, field: ok}), True, 0.0)
    # One step past it: both refuse, naming the field and the same range.
    with pytest.raises(softbody.ConfigError) as py:
        softbody.Config(**{**fields, field: float(bad)})
    with pytest.raises(softbody.ConfigError) as rust:
        _core.step_constants(types.SimpleNamespace(**{**fields, field: float(bad)}), True, 0.0)
    assert py.value.field == rust.value.field == field
    assert py.value.allowed == rust.value.allowed


@pytest.mark.parametrize(
    "field,value",
    [("tear_strain", 1e-7), ("tear_strain", 2e6), ("wind_drag", -1.0), ("friction", 1.5)],
)
def test_the_extras_are_refused_alike(field, value):
    base = softbody.Config(rows=3, cols=3)
    fields = {f.name: getattr(base, f.name) for f in dataclasses.fields(base) if f.init}
    with pytest.raises(softbody.ConfigError) as py:
        softbody.Config(**{**fields, field: value})
    with pytest.raises(softbody.ConfigError) as rust:
        _core.extra_constants(types.SimpleNamespace(**{**fields, field: value}), True)
    assert py.value.field == rust.value.field == field


def test_no_contract_constant_is_restated():
    assert check_single_owner.violations(REPO) == []


def test_the_single_owner_check_finds_a_restated_constant(tmp_path):
    (tmp_path / "rust").mkdir()
    (tmp_path / "python").mkdir()
    (tmp_path / "rust" / "contract.rs").write_text("pub const MAX_CIRCLES: usize = 16;\n")
    (tmp_path / "rust" / "copy.rs").write_text("const MAX_CIRCLES: usize = 16;\n")
    (tmp_path / "python" / "copy.py").write_text("MAGIC = 0x5F3759DF\n")
    found = check_single_owner.violations(tmp_path)
    assert any("copy.rs: defines MAX_CIRCLES" in line for line in found), found
    assert any("copy.py: spells RSQRT_MAGIC" in line for line in found), found
