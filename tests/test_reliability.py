"""Reliability: bad input, faults, threads, Ctrl-C and memory, one test (or more) each.

Fault injection runs in child processes where it changes process-wide state (resource
limits, mount namespaces), so the test process itself is never limited.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import threading
import time
import zipfile
from pathlib import Path

import numpy as np
import pytest
import softbody
from conftest import bits, snapshot
from softbody import ConfigError, SoftbodyError, StateError

DATA = Path(__file__).parent / "data"


def same_state(a: softbody.Simulation, b: softbody.Simulation) -> bool:
    return (
        a.step_count == b.step_count
        and np.array_equal(bits(a.positions), bits(b.positions))
        and np.array_equal(bits(a.velocities), bits(b.velocities))
    )


def run_child(
    code: str, timeout: float = 120, cwd: Path | None = None
) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd,
    )


# --- 1. numbers too large for a float -------------------------------------------------
@pytest.mark.parametrize(
    "field", ["spacing", "spring_coeff", "rest_length", "damping_coeff", "mass", "gravity", "dt"]
)
@pytest.mark.parametrize("value", [10**400, -(10**400)], ids=["huge", "minus_huge"])
def test_overflowing_config_values_are_config_errors(field, value):
    with pytest.raises(ConfigError) as info:
        softbody.Config(**{field: value})
    assert info.value.field == field and "expected" in str(info.value)


def test_overflowing_arguments_are_config_errors_naming_the_field():
    sim = softbody.Simulation(softbody.Config(rows=2, cols=2))
    before = snapshot(sim)
    with pytest.raises(ConfigError) as info:
        sim.apply_force(0, 0, 10**400, 0)
    assert info.value.field == "fx"
    with pytest.raises(ConfigError) as info:
        sim.apply_force(0, 0, 0.0, -(10**400))
    assert info.value.field == "fy"
    with pytest.raises(ConfigError) as info:
        sim.external_magnitude = 10**400
    assert info.value.field == "external_magnitude" and "[0, 1e+09]" in str(info.value)
    with pytest.raises(ConfigError) as info:
        sim.step(10**400)
    assert info.value.field == "n"
    with pytest.raises(ConfigError) as info:
        softbody.Config(seed=10**400)
    assert info.value.field == "seed"
    assert snapshot(sim) == before
    assert len(str(info.value)) < 400  # a 400-digit value is shortened in the message


# --- 2. fixed-width integers ---------------------------------------------------------
@pytest.mark.parametrize(
    ("rows", "cols"),
    [
        (np.int32(65536), np.int32(65536)),  # 2^32 wraps to 0 in int32
        (np.int32(46341), np.int32(46341)),  # wraps negative in int32
        (np.uint16(65535), np.uint16(65535)),
        (np.int64(65536), np.int64(16385)),
    ],
)
def test_fixed_width_integers_do_not_wrap_in_rows_times_cols(rows, cols):
    with pytest.raises(ConfigError) as info:
        softbody.Config(rows=rows, cols=cols)
    assert info.value.field == "rows*cols"
    assert str(int(rows) * int(cols)) in str(info.value)


def test_fixed_width_integers_become_python_ints():
    cfg = softbody.Config(rows=np.int16(200), cols=np.uint8(200), seed=np.uint64(2**64 - 1))
    assert cfg.points == 40_000
    assert type(cfg.rows) is int and type(cfg.cols) is int and type(cfg.seed) is int
    assert cfg.seed == 2**64 - 1


# --- 3. flags ------------------------------------------------------------------------
@pytest.mark.parametrize("flag", ["False", "", 0, 1, 1.0, None, [True], np.array([True])])
def test_flags_accept_only_bools(flag):
    sim = softbody.Simulation(softbody.Config(rows=3, cols=3))
    before = snapshot(sim)
    with pytest.raises(ConfigError) as info:
        sim.pin(1, 1, flag)
    assert info.value.field == "pinned" and "True or False" in str(info.value)
    with pytest.raises(ConfigError) as info:
        sim.gravity_enabled = flag
    assert info.value.field == "gravity_enabled"
    with pytest.raises(ConfigError) as info:
        softbody.Config(gravity_enabled=flag)
    assert info.value.field == "gravity_enabled"
    assert snapshot(sim) == before


def test_numpy_bools_are_flags():
    sim = softbody.Simulation(softbody.Config(rows=3, cols=3, gravity_enabled=np.bool_(False)))
    assert sim.gravity_enabled is False
    sim.pin(1, 1, np.bool_(True))
    assert sim.pinned[1, 1]
    sim.gravity_enabled = np.True_
    assert sim.gravity_enabled is True


# --- 4. load: malformed content, broken files, sizes checked before allocating -----------
def _saved(tmp_path: Path) -> tuple[Path, dict]:
    """A good save and its members, to tamper with."""
    sim = softbody.Simulation(softbody.Config(rows=3, cols=4, external_magnitude=0.01))
    sim.apply_force(1, 2, 0.5, -0.25)
    sim.step(7)
    path = tmp_path / "good.npz"
    sim.save(path)
    with np.load(path) as data:
        members = {k: data[k] for k in data.files}
    return path, members


def _write(path: Path, members: dict) -> Path:
    with open(path, "wb") as f:
        np.savez(f, **members)
    return path


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("gravity_enabled", np.array("False"), "gravity_enabled"),
        ("gravity_enabled", np.int64(1), "gravity_enabled"),
        ("step_count", np.float64(7.0), "step_count"),
        ("step_count", np.int64(-1), "step_count"),
        ("step_count", np.array([7]), "step_count"),
        ("format", np.float64(1.9), "format"),
        ("format", np.int64(99), "format"),
        ("format", np.bool_(True), "format"),
        ("external_magnitude", np.float64(np.inf), "external_magnitude"),
        ("external_magnitude", np.array("0.5"), "external_magnitude"),
        ("forces", "too large", "forces"),
        ("forces", "nan", "forces"),
        ("positions", "nan", "positions"),
        ("positions", "float64", "positions"),
        ("velocities", "shape", "velocities"),
        ("pinned", "uint8", "pinned"),
        ("pinned", "not 0/1", "pinned"),
        ("config", np.array("{not json"), "config"),
        ("config", np.array("[1, 2]"), "config"),
        ("config", "gravity_enabled string", "gravity_enabled"),
        ("config", "rows float", "rows"),
        ("config", np.array(1.5), "config"),
    ],
)
def test_load_rejects_malformed_content(tmp_path, key, value, match):
    path, members = _saved(tmp_path)
    m = dict(members)
    if key == "forces" and value == "too large":
        m["forces"] = m["forces"].copy()
        m["forces"][0, 0, 0] = np.float32(2e30)  # apply_force's bound is 1e30 N
    elif value == "nan":
        m[key] = m[key].copy()
        m[key][1, 1, 1] = np.nan
    elif value == "float64":
        m[key] = m[key].astype(np.float64)
    elif value == "shape":
        m[key] = m[key][:, :3].copy()
    elif value == "uint8":
        m[key] = m[key].astype(np.uint8)
    elif value == "not 0/1":
        raw = m[key].copy().view(np.uint8)
        raw[0, 1] = 7
        m[key] = raw.view(np.bool_)
    elif key == "config" and isinstance(value, str):
        fields = json.loads(str(members["config"]))
        if value == "gravity_enabled string":
            fields["gravity_enabled"] = "False"
        else:
            fields["rows"] = 3.0
        m["config"] = np.array(json.dumps(fields))
    else:
        m[key] = value
    bad = _write(tmp_path / "bad.npz", m)
    with pytest.raises((StateError, ConfigError), match=match):
        softbody.Simulation.load(bad)


def test_load_rejects_missing_and_extra_members(tmp_path):
    path, members = _saved(tmp_path)
    for m in (
        {k: v for k, v in members.items() if k != "forces"},
        {**members, "extra": np.zeros(3)},
    ):
        with pytest.raises(StateError, match="not a softbody save"):
            softbody.Simulation.load(_write(tmp_path / "bad.npz", m))


def _broken_files(tmp_path: Path, good: Path) -> dict[str, Path]:
    raw = good.read_bytes()
    files = {}

    def put(name: str, data: bytes) -> None:
        files[name] = tmp_path / name
        files[name].write_bytes(data)

    put("empty", b"")
    put("truncated", raw[: len(raw) // 2])
    put("tail_only", raw[len(raw) // 2 :])
    put("text", b"hello, this is not a save\n" * 10)
    put("zeros", bytes(4096))
    with zipfile.ZipFile(good) as z:
        info = z.getinfo("positions.npy")
    flipped = bytearray(raw)
    flipped[info.header_offset + 30 + len(info.filename) + 200] ^= 0x40  # a position's bits
    put("flipped", bytes(flipped))  # the CRC no longer matches
    npy = tmp_path / "array.npy"
    np.save(npy, np.zeros((3, 4, 2), np.float32))
    files["npy"] = npy
    pickled = tmp_path / "pickled.npy"
    np.save(pickled, np.array([{"a": 1}], dtype=object), allow_pickle=True)
    files["pickle"] = pickled
    obj = tmp_path / "object_member.npz"
    with open(obj, "wb") as f:
        np.savez(f, positions=np.array([None], dtype=object))
    files["object_member"] = obj
    return files


def test_load_of_a_broken_file_raises_only_state_error(tmp_path):
    good, _ = _saved(tmp_path)
    for name, path in _broken_files(tmp_path, good).items():
        with pytest.raises(StateError) as info:
            softbody.Simulation.load(path)
        assert str(path) in str(info.value), name


def test_load_io_errors_are_os_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        softbody.Simulation.load(tmp_path / "missing.npz")
    with pytest.raises(IsADirectoryError):
        softbody.Simulation.load(tmp_path)


def _claims_huge_grid(path: Path) -> None:
    """A 4 KB file whose config and array headers claim a 65536 x 16384 grid."""
    fields = softbody.Config(rows=2, cols=2).to_dict()
    fields.update(rows=65536, cols=16384)
    shape = (65536, 16384, 2)
    with zipfile.ZipFile(path, "w") as z:
        small = {
            "format": np.int64(1),
            "config": np.array(json.dumps(fields)),
            "step_count": np.int64(0),
            "gravity_enabled": np.bool_(True),
            "external_magnitude": np.float64(0.0),
        }
        for key, value in small.items():
            with z.open(f"{key}.npy", "w") as f:
                np.lib.format.write_array(f, np.asarray(value))
        for key, dtype, shp in (
            ("positions", "<f4", shape),
            ("velocities", "<f4", shape),
            ("forces", "<f4", shape),
            ("pinned", "|b1", shape[:2]),
        ):
            with z.open(f"{key}.npy", "w") as f:
                header = {"descr": dtype, "fortran_order": False, "shape": shp}
                np.lib.format.write_array_header_1_0(f, header)
                f.write(bytes(64))  # a few bytes of "data"


def test_load_checks_sizes_before_allocating_anything_large(tmp_path):
    path = tmp_path / "huge.npz"
    _claims_huge_grid(path)
    assert path.stat().st_size < 4096
    # Under a 1.5 GiB address-space budget above what the interpreter uses, any attempt
    # to allocate the claimed grid (8 GiB of positions alone) is a MemoryError.
    child = run_child(
        f"""
        import resource, softbody
        vm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmSize"))
        limit = vm * 1024 + (3 << 29)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        try:
            softbody.Simulation.load({str(path)!r})
        except softbody.StateError as exc:
            print("StateError:", exc)
        """
    )
    assert child.returncode == 0, child.stderr
    assert child.stdout.startswith("StateError:") and "its header says 8589934592" in child.stdout


def test_format_1_files_keep_loading():
    sim = softbody.Simulation.load(DATA / "save_format1.npz")
    assert sim.config == softbody.Config(rows=3, cols=4, external_magnitude=0.01, seed=7)
    assert sim.step_count == 37 and not sim.gravity_enabled
    with np.load(DATA / "save_format1.npz") as data:
        assert np.array_equal(bits(sim.positions), bits(data["positions"]))
        assert np.array_equal(sim.pinned, data["pinned"])
        assert np.array_equal(sim.forces, data["forces"])
    sim.step(5)


# --- 5. save is atomic -----------------------------------------------------------------
_SAVE_UNDER_LIMIT = """
    import os, resource, sys, softbody
    target, mode = sys.argv[1], sys.argv[2]
    good = softbody.Simulation(softbody.Config(rows=3, cols=3))
    good.step(5)
    good.save(target)
    if mode == "fsize":
        limit = os.path.getsize(target) * 4
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    big = softbody.Simulation(softbody.Config(rows=64, cols=64))
    try:
        big.save(target)
    except OSError as exc:
        print("OSError", exc.errno, exc)
    back = softbody.Simulation.load(target)
    print("loaded", back.step_count, back.shape)
    print("files", sorted(os.listdir(os.path.dirname(target))))
"""


def _check_save_failed_cleanly(child: subprocess.CompletedProcess, code: int) -> None:
    assert child.returncode == 0, child.stderr
    lines = child.stdout.splitlines()
    assert lines[0].startswith(f"OSError {code} "), child.stdout
    assert "untouched" in lines[0]
    assert lines[1] == "loaded 5 (3, 3)"  # the previous save, intact
    assert lines[2] == "files ['run.npz']"  # no temporary file left behind


def test_save_under_a_file_size_limit_keeps_the_previous_file(tmp_path):
    target = tmp_path / "run.npz"
    child = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(_SAVE_UNDER_LIMIT), str(target), "fsize"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    _check_save_failed_cleanly(child, errno.EFBIG)


def test_save_on_a_full_disk_keeps_the_previous_file(tmp_path):
    """A 64 KiB tmpfs in a private mount namespace: the big save cannot fit."""
    disk = tmp_path / "disk"
    disk.mkdir()
    target = disk / "run.npz"
    script = tmp_path / "save.py"
    script.write_text(textwrap.dedent(_SAVE_UNDER_LIMIT))
    if shutil.which("unshare") is None:
        pytest.skip("unshare(1) is not installed: cannot mount a private tmpfs")
    inner = f"mount -t tmpfs -o size=64k softbody-full {disk} && exec {sys.executable} {script} {target} full"
    child = None
    for flags in (["--mount"], ["--user", "--map-root-user", "--mount"]):
        child = subprocess.run(
            ["unshare", *flags, "sh", "-c", inner], capture_output=True, text=True, timeout=120
        )
        if "mount" not in child.stderr and "unshare" not in child.stderr:
            break
    else:
        pytest.skip(f"cannot mount a tmpfs here (not root, no user namespaces): {child.stderr}")
    _check_save_failed_cleanly(child, errno.ENOSPC)


def test_save_whose_fsync_fails_keeps_the_previous_file(tmp_path, monkeypatch):
    """A full disk as network file systems report it: at fsync, after every write."""
    target = tmp_path / "run.npz"
    sim = softbody.Simulation(softbody.Config(rows=3, cols=3))
    sim.save(target)
    before = target.read_bytes()
    sim.step(3)

    def full(fd):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", full)
    with pytest.raises(OSError, match="untouched") as info:
        sim.save(target)
    assert info.value.errno == errno.ENOSPC
    monkeypatch.undo()
    assert target.read_bytes() == before
    assert os.listdir(tmp_path) == ["run.npz"]


def test_save_keeps_the_permissions_of_the_file_it_replaces(tmp_path):
    target = tmp_path / "run.npz"
    sim = softbody.Simulation(softbody.Config(rows=2, cols=2))
    sim.save(target)
    target.chmod(0o640)
    sim.save(target)
    assert target.stat().st_mode & 0o777 == 0o640


def test_save_while_another_thread_steps(tmp_path):
    cfg = softbody.Config(rows=24, cols=24, external_magnitude=0.01, seed=3)
    sim = softbody.Simulation(cfg)
    errors: list[BaseException] = []
    stop = threading.Event()
    calls = [0]

    def stepper():
        # Steps until the saver has what it needs (the engine is fast enough to finish a
        # fixed number of steps before the first save).
        try:
            while not stop.is_set() and calls[0] < 100_000:
                sim.step(500)
                calls[0] += 1
        except BaseException as exc:  # pragma: no cover - reported below
            errors.append(exc)

    worker = threading.Thread(target=stepper)
    worker.start()
    snapshots: dict[int, softbody.Simulation] = {}
    deadline = time.monotonic() + 30
    while worker.is_alive() and len(snapshots) < 4 and time.monotonic() < deadline:
        sim.save(tmp_path / "run.npz")
        loaded = softbody.Simulation.load(tmp_path / "run.npz")
        assert loaded.step_count % 500 == 0  # a save sees the state between two calls
        snapshots.setdefault(loaded.step_count, loaded)
    stop.set()
    worker.join()
    assert not errors, errors
    assert len(snapshots) > 1
    # A snapshot taken mid-run is bit for bit the state of a run that stopped there.
    k = sorted(snapshots)[len(snapshots) // 2]
    ref = softbody.Simulation(cfg)
    ref.step(k)
    assert same_state(snapshots[k], ref)
    sim.save(tmp_path / "run.npz")
    assert softbody.Simulation.load(tmp_path / "run.npz").step_count == calls[0] * 500


# --- 6. threads: wait, never corrupt; a failed call changes nothing ---------------------
def test_calls_from_other_threads_wait_for_the_running_step():
    cfg = softbody.Config(rows=32, cols=32, external_magnitude=0.01, seed=1)
    sim = softbody.Simulation(cfg)
    errors: list[BaseException] = []
    stop = threading.Event()

    def poke():
        try:
            while not stop.is_set():
                assert sim.positions.shape == (32, 32, 2)
                sim.apply_force(5, 5, 0.001, 0.0)
                sim.clear_forces()
                sim.pin(3, 3, True)
                sim.pin(3, 3, False)
                sim.set_pin_mode("corners")
                _ = sim.velocities, sim.pinned, sim.forces, sim.step_count
        except BaseException as exc:
            errors.append(exc)

    pokers = [threading.Thread(target=poke) for _ in range(2)]
    for t in pokers:
        t.start()
    for _ in range(40):
        sim.step(250)
    stop.set()
    for t in pokers:
        t.join()
    assert not errors, errors
    assert sim.step_count == 40 * 250
    # The engine and the Python-side copy agree: a twin built from the copy matches.
    twin = sim.to_backend("cpu")
    sim.step(50)
    twin.step(50)
    assert same_state(sim, twin)


def test_a_reader_waits_for_the_running_step_not_for_every_later_one():
    """A thread that calls step() back to back must not starve a reader on another."""
    sim = softbody.Simulation(softbody.Config(rows=128, cols=128), threads=1)
    calls = [0]
    stop = threading.Event()

    def stepper():
        while not stop.is_set():
            sim.step(10)
            calls[0] += 1

    worker = threading.Thread(target=stepper)
    worker.start()
    try:
        while calls[0] < 3:  # the stepper is looping
            time.sleep(0.001)
        waited = []
        for _ in range(30):
            before = calls[0]
            _ = sim.positions
            waited.append(calls[0] - before)
            time.sleep(0.002)
    finally:
        stop.set()
        worker.join()
    # The call running when the read began, then the read; at most one call more
    # where the counter lags. An unfair lock lets dozens of calls go first.
    assert max(waited) <= 2, waited


def test_ctrl_c_while_waiting_for_a_stepping_thread_leaves_the_simulation_usable(
    sigint_raises,
):
    sim = softbody.Simulation(softbody.Config(rows=64, cols=64), threads=1)
    worker = threading.Thread(target=sim.step, args=(100_000,))  # about a second here
    worker.start()
    while sim.step_count == 0:
        time.sleep(0.001)
    sent = _interrupt_after(0.05)
    with pytest.raises(KeyboardInterrupt):
        _ = sim.positions  # waits for the worker's step; Ctrl-C ends the wait
    latency = time.perf_counter() - sent[0]
    assert worker.is_alive(), "the step ended before Ctrl-C: the test proved nothing"
    assert latency < 0.2, f"Ctrl-C answered after {latency:.3f} s"
    worker.join()
    assert sim.step_count == 100_000
    sim.step(5)  # nobody holds the lock or waits in its queue now
    assert sim.step_count == 100_005 and sim.positions.shape == (64, 64, 2)


def test_a_signal_landing_anywhere_in_a_locked_call_never_leaves_the_lock_held():
    """20,000 one-shot timers of 1-30 us, each landing somewhere in or after taking and
    giving back the simulation's lock, whose handler raises as Ctrl-C's does. A lock
    written in Python was left held by nobody in the first storm (the next acquire
    hung); threading.RLock never is. In a child, so that a held lock fails, not hangs."""
    code = """
        import signal, threading
        import numpy as np, softbody

        class Tick(BaseException):
            pass

        def tick(signum, frame):
            raise Tick

        lock = softbody.Simulation(softbody.Config(rows=2, cols=2))._lock
        signal.signal(signal.SIGALRM, tick)
        entered = 0
        for delay in np.random.default_rng(1).uniform(1e-6, 3e-5, 20_000):
            try:
                signal.setitimer(signal.ITIMER_REAL, delay)
                with lock:
                    entered += 1
                while True:  # until the timer fires, inside the try
                    pass
            except Tick:
                pass
        other = threading.Thread(target=lambda: (lock.acquire(), lock.release()), daemon=True)
        other.start()
        other.join(5.0)
        print("entered", entered, "held" if other.is_alive() else "free")
    """
    try:
        child = run_child(code, timeout=90)
    except subprocess.TimeoutExpired:
        pytest.fail("a signal left the lock held: the storm's next acquire hung")
    assert child.returncode == 0, child.stderr
    _, entered, state = child.stdout.split()
    assert 0 < int(entered) < 20_000, "the timers all missed the lock: widen the delays"
    assert state == "free", "a signal left the lock held: another thread hangs on it"


def test_the_lock_is_reentrant_and_refuses_a_release_it_does_not_hold():
    lock = softbody.Simulation(softbody.Config(rows=2, cols=2))._lock
    with pytest.raises(StateError, match="does not hold"):
        lock.release()
    got: list[object] = []

    def release_elsewhere():
        try:
            lock.release()
        except StateError as exc:
            got.append(exc)

    with lock, lock:
        other = threading.Thread(target=release_elsewhere)
        other.start()
        other.join()
        assert len(got) == 1 and "does not hold" in str(got[0])  # and it changed nothing
    got.clear()
    other = threading.Thread(target=lambda: (lock.acquire(), got.append(True), lock.release()))
    other.start()
    other.join(2.0)
    assert got == [True]  # both levels were given back


def test_the_native_engine_is_busy_not_corrupted_when_shared():
    """softbody._core.Engine used from two threads directly: a documented StateError."""
    import softbody._core as core

    engine = core.Engine(softbody.Config(rows=256, cols=256), 1)
    outcomes: list[object] = []

    def long_step():
        outcomes.append(engine.step(400, 0, True, 0.0))

    t = threading.Thread(target=long_step)
    t.start()
    busy = 0
    while t.is_alive():
        try:
            engine.positions()
        except StateError as exc:
            assert "busy" in str(exc)
            busy += 1
        time.sleep(0.001)
    t.join()
    assert outcomes == [400]
    assert busy > 0
    assert engine.positions().shape == (256, 256, 2)


@pytest.mark.parametrize(
    "call", ["apply_force", "clear_forces", "pin", "set_pin_mode", "set_pinned"]
)
def test_a_call_the_engine_refuses_changes_nothing(call, monkeypatch):
    cfg = softbody.Config(rows=4, cols=5)
    sim = softbody.Simulation(cfg)
    sim.apply_force(2, 2, 0.5, 0.0)
    before = snapshot(sim)

    def refuse(*args):
        raise StateError("the engine refused (injected fault)")

    monkeypatch.setattr(sim.engine, "set_forces", refuse)
    monkeypatch.setattr(sim.engine, "set_pinned", refuse)
    with pytest.raises(StateError, match="injected"):
        {
            "apply_force": lambda: sim.apply_force(1, 1, 1.0, 2.0),
            "clear_forces": lambda: sim.clear_forces(),
            "pin": lambda: sim.pin(1, 1),
            "set_pin_mode": lambda: sim.set_pin_mode("top"),
            "set_pinned": lambda: sim.set_pinned(np.ones((4, 5), bool)),
        }[call]()
    assert snapshot(sim) == before
    monkeypatch.undo()
    # The engine and the Python-side copy still agree: a twin built from the copy matches.
    twin = sim.to_backend("cpu")
    sim.step(50)
    twin.step(50)
    assert same_state(sim, twin)


# --- 7. Ctrl-C -----------------------------------------------------------------------
def _interrupt_after(seconds: float) -> list[float]:
    """Sends SIGINT to this process after `seconds`; returns [time it was sent]."""
    sent: list[float] = []

    def fire():
        sent.append(time.perf_counter())
        os.kill(os.getpid(), signal.SIGINT)

    threading.Timer(seconds, fire).start()
    return sent


@pytest.mark.parametrize(("rows", "cols", "n"), [(8, 8, 10**7), (8, 8, 2**40), (192, 192, 10**6)])
def test_ctrl_c_interrupts_a_long_step_at_a_committed_step(rows, cols, n, sigint_raises):
    cfg = softbody.Config(rows=rows, cols=cols, external_magnitude=0.01, seed=9)
    sim = softbody.Simulation(cfg)
    handler = signal.getsignal(signal.SIGINT)
    sent = _interrupt_after(0.4)
    with pytest.raises(KeyboardInterrupt):
        sim.step(n)
    latency = time.perf_counter() - sent[0]
    assert latency < 0.2, f"Ctrl-C answered after {latency:.3f} s"
    assert signal.getsignal(signal.SIGINT) is handler  # the handler is restored
    k = sim.step_count
    assert 0 < k < n
    # The state is exactly the one after k steps, and continuing is an uninterrupted run.
    ref = softbody.Simulation(cfg)
    ref.step(k)
    assert same_state(sim, ref)
    sim.step(100)
    ref = softbody.Simulation(cfg)
    ref.step(k + 100)
    assert same_state(sim, ref)


def test_ctrl_c_during_many_short_steps_keeps_the_count_with_the_state(sigint_raises):
    """The viewer's pattern: a Ctrl-C that lands while a short step(7) runs must not
    leave the state 7 steps ahead of step_count (it would repeat the random forces)."""
    cfg = softbody.Config(rows=8, cols=8, external_magnitude=0.01, seed=2)
    for _ in range(3):
        sim = softbody.Simulation(cfg)
        _interrupt_after(0.2)
        with pytest.raises(KeyboardInterrupt):
            while True:
                sim.step(7)
        ref = softbody.Simulation(cfg)
        ref.step(sim.step_count)
        assert same_state(sim, ref)


def test_ctrl_c_with_a_handler_that_does_not_raise_lets_the_step_finish():
    sim = softbody.Simulation(softbody.Config(rows=8, cols=8))
    calls: list[int] = []
    previous = signal.signal(signal.SIGINT, lambda signum, frame: calls.append(signum))
    try:
        sent = _interrupt_after(0.1)
        sim.step(2_000_000)
        while not calls:  # should the step have been quicker than the timer
            time.sleep(0.01)
    finally:
        signal.signal(signal.SIGINT, previous)
    assert sent and calls == [signal.SIGINT] and sim.step_count == 2_000_000


def test_steps_from_another_thread_run_to_the_end():
    sim = softbody.Simulation(softbody.Config(rows=8, cols=8))
    t = threading.Thread(target=sim.step, args=(50_000,))
    t.start()
    t.join()
    assert sim.step_count == 50_000


# --- 8. allocation failure -------------------------------------------------------------
def test_allocation_failure_is_a_memory_error_with_the_size():
    child = run_child(
        """
        import resource, softbody, softbody._core as core
        vm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmSize"))
        limit = vm * 1024 + (3 << 28)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))
        for make in (
            lambda: core.Engine(softbody.Config(rows=8192, cols=8192), 1),
            lambda: softbody.Simulation(softbody.Config(rows=8192, cols=8192), threads=1),
        ):
            try:
                make()
            except MemoryError as exc:
                print(type(exc).__name__, isinstance(exc, softbody.SoftbodyError), exc)
        """
    )
    assert child.returncode == 0, f"exit {child.returncode}: {child.stderr[-2000:]}"
    lines = child.stdout.splitlines()
    assert len(lines) == 2, child.stdout
    for line in lines:
        assert line.startswith("OutOfMemoryError True "), line
    assert "536870912 bytes" in lines[0]  # one 8192 x 8192 float32x2 buffer
    assert "bytes" in lines[1]


def test_memory_error_is_a_softbody_error():
    assert issubclass(softbody.OutOfMemoryError, MemoryError)
    assert issubclass(softbody.OutOfMemoryError, SoftbodyError)
