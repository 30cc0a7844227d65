"""The CUDA engine against the CPU engine (bit for bit) and a float64 reference (fast mode).

Everything goes through the Simulation API. GPU tests carry the ``gpu`` mark and skip,
with the reason, where CuPy or a CUDA device is missing; the plan and layout tests at
the end need neither and run everywhere.

The bit-exact engines compared with the CPU in each run: the default (``steps_per_pass
=None``: one launch for all steps on small grids, graphs of the default depth's launches
otherwise) and every explicit ``steps_per_pass`` (graphs of K-step launches; 1 is one
thread per mass).
"""

from __future__ import annotations

import itertools
import re
import time

import numpy as np
import pytest
import softbody
from conftest import assert_diverges_alike
from reference import Reference
from softbody.backends import cuda, cuda_loader, cuda_lru, cuda_plan

REASON = cuda.unavailable_reason()
needs_cuda = pytest.mark.skipif(REASON is not None, reason=f"CUDA backend unavailable: {REASON}")

GRIDS = [(1, 1), (1, 64), (37, 53), (256, 256), (1000, 1000), (2048, 2048)]
SHAPES = cuda_loader.STEPS_PER_PASS


def exact_engines(cfg: softbody.Config) -> dict[str, softbody.Simulation]:
    sims = {"default": softbody.Simulation(cfg, backend="cuda")}
    for k in SHAPES:
        sims[f"steps_per_pass={k}"] = softbody.Simulation(cfg, backend="cuda", steps_per_pass=k)
    return sims


def assert_same_bits(expected: np.ndarray, got: np.ndarray, what: str) -> None:
    assert got.dtype == expected.dtype == np.float32 and got.shape == expected.shape
    diff = np.abs(got.astype(np.float64) - expected.astype(np.float64))
    differ = expected.view(np.uint32) != got.view(np.uint32)
    if differ.any():
        first = np.argwhere(differ)[0]
        raise AssertionError(
            f"{what}: {int(differ.sum())} values differ in their bits, max |diff| "
            f"{np.nanmax(diff) if np.isfinite(diff).any() else 'nan'}, first at {tuple(first)}: "
            f"cpu {expected[tuple(first)]!r} cuda {got[tuple(first)]!r}"
        )
    assert np.nanmax(diff, initial=0.0) == 0.0


def compare(cpu: softbody.Simulation, gpus: dict, when: str) -> None:
    pos, vel, prev = cpu.positions, cpu.velocities, cpu.previous_positions
    for label, sim in gpus.items():
        assert sim.step_count == cpu.step_count
        assert_same_bits(pos, sim.positions, f"positions {label} {when}")
        assert_same_bits(vel, sim.velocities, f"velocities {label} {when}")
        if prev is not None:
            assert_same_bits(prev, sim.previous_positions, f"previous positions {label} {when}")


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("pin", softbody.PIN_MODES)
@pytest.mark.parametrize("rows,cols", GRIDS, ids=[f"{r}x{c}" for r, c in GRIDS])
def test_parity_with_cpu_2000_steps(rows, cols, pin):
    cfg = softbody.Config(rows=rows, cols=cols, pin=pin, external_magnitude=0.002, seed=11)
    cpu = softbody.Simulation(cfg, backend="cpu")
    gpus = exact_engines(cfg)
    if rows * cols <= 256 * 256:
        assert gpus["default"].engine.resident  # the one-launch path is under test
    sims = [cpu, *gpus.values()]
    compare(cpu, gpus, "at the start")

    def run(n: int, when: str) -> None:
        for sim in sims:
            sim.step(n)
        compare(cpu, gpus, when)

    run(300, "after 300 steps (external force, gravity on)")
    for sim in sims:
        sim.gravity_enabled = False
    run(203, "after gravity was switched off")
    r, c = rows // 2, cols // 3
    for sim in sims:
        sim.apply_force(r, c, 0.05, -0.03)
    run(250, "with a user force")
    for sim in sims:
        sim.clear_forces()
    run(247, "after the user force was removed")
    rng = np.random.default_rng(rows * 7919 + cols)
    pos = (cpu.positions + rng.normal(0, 0.01, (rows, cols, 2))).astype(np.float32)
    vel = rng.normal(0, 0.1, (rows, cols, 2)).astype(np.float32)
    for sim in sims:
        sim.set_state(pos, vel)
        sim.gravity_enabled = True
    compare(cpu, gpus, "after set_state")
    run(1, "one step after set_state (velocity mode)")
    run(499, "after set_state and gravity back on")
    all_pinned = cpu.pinned.all()
    for sim in sims:
        sim.pin(rows - 1, cols - 1)
    run(500, "after pinning a corner")
    assert cpu.step_count == 2000
    moved = np.abs(cpu.positions - softbody.Simulation(cfg).positions).max()
    assert moved > 0.0 or all_pinned


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("rows,cols", [(24, 31), (300, 200)])
@pytest.mark.parametrize("pre_steps", [0, 1, 3])
def test_divergence_is_reported_at_the_same_step(rows, cols, pre_steps):
    cfg = softbody.Config(rows=rows, cols=cols, spring_coeff=2000.0, dt=0.1, seed=2)
    sims = {
        "cpu": softbody.Simulation(cfg, backend="cpu"),
        **exact_engines(cfg),
        "fast": softbody.Simulation(cfg, backend="cuda-fast"),
    }
    assert_diverges_alike(sims, pre_steps, compare, inexact=("fast",))


@pytest.mark.gpu
@needs_cuda
def test_a_velocity_overflow_is_a_divergence_at_the_same_step():
    # One free point pushed by a force: its positions stay finite while its velocity
    # (p - p_prev) / dt overflows float32 (3.4e38 m/s) at dt = 1e-6 s, in step 6.
    cfg = softbody.Config(
        rows=1, cols=1, pin="none", mass=1e-20, dt=1e-6, gravity=0.0, damping_coeff=0.0
    )
    sims = {"cpu": softbody.Simulation(cfg), **exact_engines(cfg)}
    for sim in sims.values():
        sim.apply_force(0, 0, 1e24, 0.0)
        with pytest.raises(softbody.SimulationDiverged) as info:
            sim.step(100)
        assert info.value.step == 6
        assert np.isfinite(sim.velocities).all() and np.abs(sim.positions).max() < 1e34
    cpu = sims.pop("cpu")
    compare(cpu, sims, "after a velocity overflow")


@pytest.mark.gpu
@needs_cuda
def test_divergence_in_velocity_mode():
    cfg = softbody.Config(rows=8, cols=9)
    sims = {"cpu": softbody.Simulation(cfg, backend="cpu"), **exact_engines(cfg)}
    vel = np.full((8, 9, 2), 3e38, dtype=np.float32)
    for sim in sims.values():
        sim.step(3)
        # Springs 1e20 times as long overflow in the first (velocity-mode) step; the
        # velocity alone would not (v dt stays finite: the next step would fail).
        sim.set_state(sim.positions * np.float32(1e20), vel)
        with pytest.raises(softbody.SimulationDiverged) as info:
            sim.step(10)
        assert info.value.step == 3
    cpu = sims.pop("cpu")
    compare(cpu, sims, "after a failed velocity-mode step")


#: Fast mode against the float64 reference: the largest position error allowed after
#: 500 steps on a 64x64 grid of 1 m springs (a hanging cloth ~50 m tall) with a random
#: force, a user force and gravity switched off mid-run. Float32 itself (the exact
#: engines) lands near 6e-4 m. The bound is half of what the random force alone
#: changes (3.0e-3 m, checked below), so a missing or wrong term still fails.
FAST_TOLERANCE_M = 1.5e-3


def _reference_run(cfg: softbody.Config, pinned: np.ndarray, sim=None) -> np.ndarray:
    ref = Reference(cfg, pinned=pinned)
    for n, action in [(100, None), (150, "force"), (50, "gravity off"), (200, "clear")]:
        ref.step(n)
        if sim is not None:
            sim.step(n)
        if action == "force":
            ref.forces[40, 30] = [0.05, 0.02]
            if sim is not None:
                sim.apply_force(40, 30, 0.05, 0.02)
        elif action == "gravity off":
            ref.gravity_enabled = False
            if sim is not None:
                sim.gravity_enabled = False
        elif action == "clear":
            ref.forces[:] = 0
            if sim is not None:
                sim.clear_forces()
    return ref.p


FAST_CFG = softbody.Config(rows=64, cols=64, external_magnitude=0.002, seed=7)


@pytest.fixture(scope="module")
def fast_reference():
    pinned = softbody.grid.pin_mask(FAST_CFG.rows, FAST_CFG.cols, FAST_CFG.pin)
    with_force = _reference_run(FAST_CFG, pinned)
    without = _reference_run(FAST_CFG.replace(external_magnitude=0.0), pinned)
    assert np.abs(with_force - without).max() > 1.5 * FAST_TOLERANCE_M  # the test has teeth
    return with_force


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize(
    "backend,steps_per_pass",
    [("cuda", None), ("cuda-fast", None)] + [("cuda-fast", k) for k in SHAPES],
)
def test_within_tolerance_of_float64(backend, steps_per_pass, fast_reference):
    sim = softbody.Simulation(FAST_CFG, backend=backend, steps_per_pass=steps_per_pass)
    ref_p = _reference_run(FAST_CFG, sim.pinned, sim)
    np.testing.assert_array_equal(ref_p, fast_reference)
    err = np.abs(sim.positions.astype(np.float64) - ref_p).max()
    print(f"{backend}, steps_per_pass={steps_per_pass}: max |x - x_float64| = {err:.3e} m")
    assert err < FAST_TOLERANCE_M, err


@pytest.mark.gpu
@needs_cuda
def test_device_arrays_without_a_host_copy():
    import cupy

    sim = softbody.Simulation(softbody.Config(rows=5, cols=7), backend="cuda")
    sim.step(10)
    dev = sim.device_positions
    assert isinstance(dev, cupy.ndarray) and dev.shape == (5, 7, 2) and dev.dtype == np.float32
    assert hasattr(dev, "__cuda_array_interface__") and hasattr(dev, "__dlpack__")
    np.testing.assert_array_equal(dev.get(), sim.positions)
    np.testing.assert_array_equal(sim.device_velocities.get(), sim.velocities)
    assert sim.stream is not None
    host = sim.positions
    host[:] = 0  # a copy: the simulation is untouched
    assert np.abs(sim.positions).max() > 0


@pytest.mark.gpu
@needs_cuda
def test_backend_and_options_say_what_runs():
    cfg = softbody.Config(rows=64, cols=64)
    fast = softbody.Simulation(cfg, backend="cuda-fast")
    assert fast.backend == "cuda-fast" and fast.engine.mode == "fast"
    exact = softbody.Simulation(cfg, backend="cuda", steps_per_pass=2)
    assert exact.backend == "cuda" and exact.steps_per_pass == 2 and not exact.engine.resident
    with pytest.raises(softbody.ConfigError, match="steps_per_pass"):
        softbody.Simulation(cfg, backend="cuda", steps_per_pass=3)
    back = fast.to_backend("cpu")
    assert np.array_equal(back.positions.view(np.uint32), fast.positions.view(np.uint32))


def grabbed_run(steps: int = 60, **options):
    """The viewer's mouse grab: clear and re-apply one point's force before every step."""
    cfg = softbody.Config(rows=40, cols=30)
    cpu, gpu = softbody.Simulation(cfg), softbody.Simulation(cfg, backend="cuda", **options)
    captures = None
    for s in range(steps):
        for sim in (cpu, gpu):
            sim.clear_forces(20, 10)
            sim.apply_force(20, 10, 0.01 * (s % 7), -0.02)
            sim.step(1)
        if s == 5:
            captures = gpu.engine.graph_captures
    return cpu, gpu, captures


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("options", [{}, {"steps_per_pass": 1}, {"steps_per_pass": 8}])
def test_changing_a_force_every_step_stays_bit_exact_even_near_zero(options):
    # Coordinates of about 1e-36 m (x started at 0) take subnormal intermediate values;
    # IEEE division and square root (not in the contract) differed there on the GPU.
    cpu, gpu, captures = grabbed_run(**options)
    assert gpu.engine.graph_captures == captures  # no new graph after the first few steps
    tiny = (np.abs(cpu.positions) < 1e-30) & (cpu.positions != 0)
    print(f"{int(tiny.sum())} coordinates below 1e-30 m")
    compare(cpu, {"cuda": gpu}, "after 60 grabbed steps")


#: Graph lengths an engine may capture: the powers of two up to CHUNK_STEPS.
GRAPH_LENGTHS = cuda.CHUNK_STEPS.bit_length()


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("steps_per_pass", SHAPES)
def test_no_call_pattern_recaptures_graphs(steps_per_pass):
    # However step(n) calls are cut up (the facade's chunks follow the clock), graphs
    # hold powers of two of steps: at most GRAPH_LENGTHS per random-force variant, ever,
    # and the first step after set_state (a fresh engine's first) alone: 2 more.
    sim = softbody.Simulation(
        softbody.Config(rows=512, cols=300), backend="cuda", steps_per_pass=steps_per_pass
    )
    rng = np.random.default_rng(steps_per_pass)
    for i, n in enumerate(rng.integers(1, 5000, 40)):
        if i % 10 == 0:
            sim.gravity_enabled = not sim.gravity_enabled  # in the control block
        sim.external_magnitude = 0.001 if i % 3 == 0 else 0.0
        sim.step(int(n))
    assert sim.engine.graph_captures <= 2 * GRAPH_LENGTHS + 2, sim.engine.graph_captures
    # Both variants of every length now exist: nothing is ever captured again.
    for ext in (0.0, 0.001):
        sim.external_magnitude = ext
        for n in 2 ** np.arange(GRAPH_LENGTHS):
            sim.engine.step(int(n), sim.step_count, True, ext)  # one graph each, uncut
    captured = sim.engine.graph_captures
    for n in rng.integers(1, 5000, 20):
        sim.external_magnitude = float(rng.choice([0.0, 0.001]))
        sim.step(int(n))
    assert sim.engine.graph_captures == captured


def test_graph_lengths_are_powers_of_two():
    for n in (1, 2, 3, 1000, 1023, 1024, 1025, 5000):
        g = cuda.graph_steps(n)
        assert g & (g - 1) == 0 and g <= min(n, cuda.CHUNK_STEPS) < 2 * g


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("backend", ["cuda", "cuda-fast"])
@pytest.mark.parametrize(("rows", "cols", "n"), [(8, 8, 2**40), (512, 512, 10**7)])
def test_ctrl_c_interrupts_a_long_cuda_step_at_a_committed_step(
    backend, rows, cols, n, sigint_raises
):
    from test_reliability import _interrupt_after, same_state

    cfg = softbody.Config(rows=rows, cols=cols, external_magnitude=0.01, seed=9)
    sim = softbody.Simulation(cfg, backend=backend)
    sim.step(10)  # compiled and captured before the clock starts
    sent = _interrupt_after(0.5)
    with pytest.raises(KeyboardInterrupt):
        sim.step(n)
    latency = time.perf_counter() - sent[0]
    assert latency < 0.2, f"Ctrl-C answered after {latency:.3f} s"
    k = sim.step_count
    assert 10 < k < n
    # The state is the one after k steps (bit-exact: the CPU engine's; fast mode: its
    # own uninterrupted run), and it continues as an uninterrupted run would.
    ref = softbody.Simulation(cfg, backend="cpu" if backend == "cuda" else backend)
    ref.step(k)
    assert same_state(sim, ref)
    sim.step(100)
    ref.step(100)
    assert same_state(sim, ref)


# --- no GPU needed -----------------------------------------------------------------------
def test_cuda_listed_only_when_usable():
    assert ("cuda" in softbody.available_backends()) == (REASON is None)
    assert ("cuda-fast" in softbody.available_backends()) == (REASON is None)
    if REASON is not None:
        with pytest.raises(softbody.BackendUnavailableError, match="cuda"):
            softbody.Simulation(softbody.Config(rows=2, cols=2), backend="cuda")
        with pytest.raises(softbody.BackendUnavailableError, match="cuda-fast"):
            softbody.Simulation(softbody.Config(rows=2, cols=2), backend="cuda-fast")


@pytest.mark.parametrize("k", SHAPES)
@pytest.mark.parametrize("velocity_first", [False, True])
@pytest.mark.parametrize("n", [1, 2, 5, 9, 17])
def test_plan_covers_every_step_once(n, velocity_first, k):
    ops, end = cuda.plan_ops(n, velocity_first, k)
    assert sum(op.steps for op in ops) == n
    assert [op.offset for op in ops] == list(np.cumsum([0] + [op.steps for op in ops])[:-1])
    prev, cur = 0, 1
    for op in ops:
        assert (op.prev, op.cur) == (prev, cur)
        assert op.steps in SHAPES and op.steps <= k or op.kind == "vstep"
        written = {op.out_cur} if op.steps == 1 else {op.out_prev, op.out_cur}
        assert not written & {op.prev, op.cur}  # never written while read
        assert written <= {0, 1, 2, 3}
        assert (op.kind == "vstep") == (velocity_first and op.offset == 0)
        prev, cur = (cur, op.out_cur) if op.steps == 1 else (op.out_prev, op.out_cur)
    assert end == (prev, cur)


def test_first_divergence_reads_the_status_word():
    ops, _ = cuda.plan_ops(11, True, 4)
    status = np.zeros(cuda.STATUS_WORDS, dtype=np.int32)
    assert cuda.first_divergence(ops, status) is None
    status[0] = 2  # op 1: fused steps 1..4
    status[1 + 3] = status[1 + 2] = 1
    assert cuda.first_divergence(ops, status) == (1, 2)


def test_host_structs_match_the_kernel_source():
    source = cuda_loader.read_source()
    structs = (
        ("Phys", cuda.PHYS_DTYPE),
        ("Control", cuda.CONTROL_DTYPE),
        ("Specials", cuda.SPECIALS_DTYPE),
        ("Extended", cuda.EXTENDED_DTYPE),
    )
    for name, dtype in structs:
        size = re.search(rf"static_assert\(sizeof\({name}\) == (\d+)", source)
        assert size is not None and int(size.group(1)) == dtype.itemsize, name
        body = re.search(rf"struct {name} {{(.*?)}};", source, re.S).group(1)
        body = re.sub(r"//[^\n]*", "", body)
        fields = re.findall(r"(\w+)(?:\[\w+\])*(?:, (\w+))?;", body)
        names = [n for pair in fields for n in pair if n]
        assert names == list(dtype.names), (name, names)
        for field in names:
            offset = re.search(rf"offsetof\({name}, {field}\) == (\d+)", source)
            assert offset is not None and int(offset.group(1)) == dtype.fields[field][1], field


def test_resident_path_takes_grids_that_fit_the_card():
    def first(*args):  # the shape the engine tries first, or None
        shapes = cuda.resident_shapes(*args)
        return shapes[0] if shapes else None

    assert first(64, 64, 132) == cuda_loader.RESIDENT_SHAPES[0]
    assert first(256, 256, 132) is not None
    assert first(1024, 1024, 132) is None
    # Cards with thread-block clusters run the smallest grids in one cluster; a card
    # that refuses non-portable sizes gets a cluster of at most 8 blocks, or tiles.
    cap = cuda_loader.CLUSTER_CAPABILITY
    one = first(64, 64, 132, cap)
    assert isinstance(one, cuda_loader.ClusterShape) and one.fits(64, 64)
    portable = first(64, 64, 132, cap, cuda_loader.PORTABLE_CLUSTER)
    assert isinstance(portable, cuda_loader.ClusterShape)
    assert portable.blocks <= cuda_loader.PORTABLE_CLUSTER
    assert first(128, 128, 132, cap, cuda_loader.PORTABLE_CLUSTER) in (cuda_loader.RESIDENT_SHAPES)
    assert first(256, 256, 132, cap) in cuda_loader.RESIDENT_SHAPES
    # Where a cluster and tiles both fit, the engine times both (resident_shapes gives
    # the two); big grids have neither.
    both = cuda.resident_shapes(64, 64, 132, cap)
    assert [type(s) for s in both] == [cuda_loader.ClusterShape, cuda_loader.ResidentShape]
    assert cuda.resident_shapes(64, 64, 132) == [cuda_loader.RESIDENT_SHAPES[0]]
    assert cuda.resident_shapes(1024, 1024, 132, cap) == []
    for shape in cuda_loader.CLUSTER_SHAPES:  # a band of one row, then too wide or too long
        width = min(shape.max_cols, shape.threads * shape.per_thread)
        assert shape.fits(shape.blocks, width)
        assert not shape.fits(1, shape.max_cols + 1)
        assert not shape.fits(shape.blocks * (shape.threads * shape.per_thread + 1), 1)


def test_the_path_follows_the_config_the_grid_and_the_card():
    card = cuda_plan.Card(0, "a card", 132, cuda_loader.CLUSTER_CAPABILITY)
    small, big = softbody.Config(rows=64, cols=64), softbody.Config(rows=1024, cols=1024)
    path = cuda_plan.choose_path(small, "parity", None, card)
    assert path.kind == "resident" and path.buffers == 6 and path.compile_mode == "parity"
    assert list(path.candidates) == cuda_plan.resident_shapes(64, 64, 132, card.capability)
    # (the depth of its graphs: the first step after set_state, or where it cannot go on)
    assert path.graph_depth == cuda_loader.default_depth(64, 64, "parity")
    explicit = cuda_plan.choose_path(small, "fast", 2, card)
    assert (explicit.kind, explicit.graph_depth, explicit.candidates) == ("graphs", 2, ())
    assert explicit.compile_mode == "fast" and explicit.buffers == 4
    assert cuda_plan.choose_path(big, "parity", None, card).kind == "graphs"
    extended = cuda_plan.choose_path(small.replace(shear_coeff=1.0), "fast", None, card)
    assert extended.kind == "extended" and extended.compile_mode == cuda_loader.EXTENDED_MODE
    assert extended.kernel_names == cuda_loader.extended_kernel_names()
    assert extended.buffers == 3


def test_the_cache_drops_the_least_recently_used_entry():
    cache: cuda_lru.LRU[str, int] = cuda_lru.LRU(2)
    cache.put("a", 1)
    cache.put("b", 2)
    assert cache.get("a") == 1  # "b" is now the oldest
    cache.put("c", 3)
    assert "b" not in cache and len(cache) == 2
    assert cache.get_or_make("d", lambda: 4) == 4 and "a" not in cache
    assert cache.get_or_make("d", lambda: 5) == 4
    cache.clear()
    assert len(cache) == 0 and cache.get("d") is None


def _one_shape(monkeypatch, shape) -> None:
    """Every engine made after this runs small grids with ``shape`` (the kernel tables
    stay, so the compiled module is the same)."""
    monkeypatch.setattr(cuda_plan, "resident_shapes", lambda *args, **kwargs: [shape])


RESIDENT_VARIANTS = [*cuda_loader.CLUSTER_SHAPES, *cuda_loader.RESIDENT_SHAPES]


@pytest.mark.gpu
@needs_cuda
@pytest.mark.parametrize("shape", RESIDENT_VARIANTS, ids=str)
def test_every_resident_shape_matches_the_cpu(monkeypatch, shape):
    # Each cluster shape and each tile the engine may pick, on grids with a ragged last
    # band or tile, pins, a user force, gravity off and the random force; then divergence.
    rows, cols = (61, 47) if shape != cuda_loader.CLUSTER_SHAPES[1] else (120, 100)
    if isinstance(shape, cuda_loader.ClusterShape):
        assert shape.fits(rows, cols)
    _one_shape(monkeypatch, shape)
    cfg = softbody.Config(rows=rows, cols=cols, pin="top", external_magnitude=0.003, seed=5)
    cpu = softbody.Simulation(cfg, backend="cpu")
    gpu = softbody.Simulation(cfg, backend="cuda")
    assert gpu.engine.resident and gpu.engine.resident_shape == shape
    for sim in (cpu, gpu):
        sim.step(333)
        sim.apply_force(rows - 2, cols // 2, 0.04, 0.02)
        sim.gravity_enabled = False
        sim.step(201)
    compare(cpu, {"resident": gpu}, f"{shape} after 534 steps")
    bad = cfg.replace(spring_coeff=2000.0, dt=0.1)
    cpu, gpu = (softbody.Simulation(bad, backend=b) for b in ("cpu", "cuda"))
    steps = []
    for sim in (cpu, gpu):
        with pytest.raises(softbody.SimulationDiverged) as info:
            sim.step(1000)
        steps.append(info.value.step)
    assert steps[0] == steps[1] > 2, steps
    compare(cpu, {"resident": gpu}, f"{shape} after divergence")


def test_every_depth_has_a_launch_at_every_size():
    # steps_per_pass=1 is point_kernel; every other depth has a fused_kernel shape for
    # the column count the grid's size picks, and the defaults are allowed depths.
    names = cuda_loader.kernel_names()
    for ext in (False, True):
        for vel in (False, True):
            assert cuda_loader.point_name(ext, vel) in names
    for k in cuda_loader.STEPS_PER_PASS[1:]:
        sizes = ((1, 1), (37, 53), (1024, 1024), (1024, 1025), (4096, 4096))
        for (rows, cols), mode in itertools.product(sizes, cuda_loader.MODES):
            f = cuda_loader.fused_launch(rows, cols, k, mode)
            assert f.k == k and 32 * f.points_per_lane - 2 * k > 0
            assert cuda_loader.fused_name(k, f.points_per_lane, False) in names
            assert f.segment_rows > 0
    for mode in cuda_loader.MODES:
        for n in (64, 1024, 8192, 1 << 16):
            assert cuda_loader.default_depth(n, n, mode) in cuda_loader.STEPS_PER_PASS
    assert cuda_loader.STEPS_PER_PASS[0] == 1


@pytest.mark.gpu
@needs_cuda
def test_engines_name_the_kernel_that_runs():
    cfg = softbody.Config(rows=40, cols=40)
    resident = softbody.Simulation(cfg, backend="cuda").engine
    assert resident.kernel == "resident"
    # Where a cluster and tiles both fit (and the card takes the cluster's size), the
    # engine timed both and took the faster.
    card = resident.card
    candidates = cuda.resident_shapes(40, 40, card.multiprocessors, card.capability)
    assert resident.resident_shape in candidates
    times = resident.resident_times
    assert len(times) in (0, 2) and set(times) <= set(candidates)
    if times:
        assert resident.resident_shape == min(times, key=times.__getitem__)
    cluster = isinstance(resident.resident_shape, cuda_loader.ClusterShape)
    assert ("one cluster of" in repr(resident)) == cluster
    per_mass = softbody.Simulation(cfg, backend="cuda", steps_per_pass=1)
    assert per_mass.engine.kernel == "per-mass" and "one thread per mass" in repr(per_mass.engine)
    assert softbody.Simulation(cfg, backend="cuda", steps_per_pass=4).engine.kernel == "fused"
    extended = softbody.Simulation(cfg.replace(shear_coeff=1.0), backend="cuda")
    assert extended.engine.kernel == "extended"
