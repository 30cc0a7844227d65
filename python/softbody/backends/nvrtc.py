"""NVRTC called directly: the kernel source compiled with exactly the options the
loader gives, into a cubin that CuPy then loads (``cupy.RawModule(path=...)``).

Not through ``cupy.RawModule(code=...)``: CuPy appends ``-ftz=true`` to every NVRTC
compile (``_compile_with_cache_cuda`` in cupy/cuda/compiler.py, CuPy issue #9576) and
NVRTC keeps the last value, so the exact mode's ``-ftz=false`` was overridden and
subnormal results were flushed to zero (CPU and GPU then differed by about 1e-36 m).

The same calls through two bindings: CuPy's own (``cupy_backends.cuda.libs.nvrtc``, what
the engine uses) and NVIDIA's ``cuda-bindings`` (``cuda.bindings.nvrtc``, what CI's
compile check uses without a GPU). Compiled modules are kept on disk, keyed by a hash
of everything that goes into them, so a second process loads them at once.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

from ..errors import SoftbodyError

#: Environment variable naming the folder for compiled modules (default: the user's
#: cache folder, ~/.cache/softbody/cuda).
CACHE_ENV = "SOFTBODY_CUDA_CACHE"


class CompileError(SoftbodyError, RuntimeError):
    """NVRTC refused the kernel source; the message holds its log."""


@dataclass(frozen=True)
class Program:
    """What NVRTC made of the source: a cubin (``sm_XX``) or PTX (``compute_XX``), the
    lowered (mangled) name of each name expression, and the compiler's log."""

    binary: bytes
    lowered: dict[str, str]
    log: str


class CupyNvrtc:
    """NVRTC through CuPy's binding (raises its NVRTCError on failure)."""

    def __init__(self) -> None:
        from cupy_backends.cuda.libs import nvrtc

        self._n = nvrtc

    def version(self) -> tuple[int, int]:
        major, minor = self._n.getVersion()
        return int(major), int(minor)

    def supported_archs(self) -> tuple[int, ...]:
        return tuple(int(a) for a in self._n.getSupportedArchs())

    def create(self, source: str, name: str) -> int:
        return self._n.createProgram(source, name, (), ())

    def add_name(self, prog: int, name: str) -> None:
        self._n.addNameExpression(prog, name)

    def compile(self, prog: int, options: tuple[str, ...]) -> bool:
        try:
            self._n.compileProgram(prog, list(options))
        except self._n.NVRTCError:
            return False
        return True

    def log(self, prog: int) -> str:
        return self._n.getProgramLog(prog)

    def lowered(self, prog: int, name: str) -> str:
        return self._n.getLoweredName(prog, name)

    def binary(self, prog: int, cubin: bool) -> bytes:
        return self._n.getCUBIN(prog) if cubin else self._n.getPTX(prog)

    def destroy(self, prog: int) -> None:
        self._n.destroyProgram(prog)


class BindingsNvrtc:
    """NVRTC through NVIDIA's cuda-bindings (needs no GPU and no CuPy)."""

    def __init__(self) -> None:
        from cuda.bindings import nvrtc

        self._n = nvrtc

    def _ok(self, result, what: str):
        err, *rest = result
        if err != self._n.nvrtcResult.NVRTC_SUCCESS:
            raise CompileError(f"{what}: {err}")
        return rest[0] if len(rest) == 1 else rest

    def version(self) -> tuple[int, int]:
        major, minor = self._ok(self._n.nvrtcVersion(), "nvrtcVersion")
        return int(major), int(minor)

    def supported_archs(self) -> tuple[int, ...]:
        return tuple(int(a) for a in self._ok(self._n.nvrtcGetSupportedArchs(), "archs"))

    def create(self, source: str, name: str):
        return self._ok(
            self._n.nvrtcCreateProgram(source.encode(), name.encode(), 0, [], []),
            "nvrtcCreateProgram",
        )

    def add_name(self, prog, name: str) -> None:
        self._ok(self._n.nvrtcAddNameExpression(prog, name.encode()), f"add {name}")

    def compile(self, prog, options: tuple[str, ...]) -> bool:
        (err,) = self._n.nvrtcCompileProgram(prog, len(options), [o.encode() for o in options])
        return err == self._n.nvrtcResult.NVRTC_SUCCESS

    def log(self, prog) -> str:
        size = self._ok(self._n.nvrtcGetProgramLogSize(prog), "log size")
        buf = b" " * size
        self._n.nvrtcGetProgramLog(prog, buf)
        return buf.decode(errors="replace").rstrip("\x00")

    def lowered(self, prog, name: str) -> str:
        low = self._ok(self._n.nvrtcGetLoweredName(prog, name.encode()), f"lowered {name}")
        return low.decode() if isinstance(low, bytes) else str(low)

    def binary(self, prog, cubin: bool) -> bytes:
        get_size, get = (
            (self._n.nvrtcGetCUBINSize, self._n.nvrtcGetCUBIN)
            if cubin
            else (self._n.nvrtcGetPTXSize, self._n.nvrtcGetPTX)
        )
        buf = b" " * self._ok(get_size(prog), "binary size")
        get(prog, buf)
        return buf.rstrip(b"\x00") if not cubin else buf

    def destroy(self, prog) -> None:
        self._n.nvrtcDestroyProgram(prog)


def compile_program(
    api, source: str, filename: str, options: tuple[str, ...], names: tuple[str, ...]
) -> Program:
    """Compile ``source`` with ``options`` (they name the target: ``-arch=sm_XX`` gives a
    cubin, ``-arch=compute_XX`` PTX) and the kernels ``names``; raises CompileError
    with NVRTC's log if it fails."""
    cubin = not any(o.startswith("-arch=compute_") for o in options)
    prog = api.create(source, filename)
    try:
        for name in names:
            api.add_name(prog, name)
        ok = api.compile(prog, options)
        log = api.log(prog).strip()
        if not ok:
            raise CompileError(f"NVRTC could not compile {filename}:\n{log}")
        lowered = {name: api.lowered(prog, name) for name in names}
        return Program(api.binary(prog, cubin), lowered, log)
    finally:
        api.destroy(prog)


def cache_dir() -> Path:
    """Where compiled modules are kept ($SOFTBODY_CUDA_CACHE, else the user's cache)."""
    override = os.environ.get(CACHE_ENV)
    if override:
        return Path(override)
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "softbody" / "cuda"


def cached_module(
    api, source: str, filename: str, options: tuple[str, ...], names: tuple[str, ...]
) -> tuple[Path, dict[str, str]]:
    """The module file (cubin or PTX) for this source, options and kernels, and the
    lowered name of each kernel: from the cache, or compiled and stored there (in a
    private temporary folder where the cache cannot be written)."""
    key = json.dumps([source, options, names, api.version()]).encode()
    digest = hashlib.sha256(key).hexdigest()[:32]
    for folder in (cache_dir(), None):
        try:
            folder = folder or Path(tempfile.mkdtemp(prefix="softbody-cuda-"))
            module, mapping = folder / f"{digest}.bin", folder / f"{digest}.json"
            if module.is_file() and mapping.is_file():
                lowered = json.loads(mapping.read_text())
                if set(lowered) == set(names):
                    return module, lowered
            program = compile_program(api, source, filename, options, names)
            folder.mkdir(parents=True, exist_ok=True)
            _write_atomically(module, program.binary)
            _write_atomically(mapping, json.dumps(program.lowered).encode())
            return module, program.lowered
        except (OSError, ValueError):
            continue  # an unwritable or broken cache: compile into a temporary folder
    raise CompileError(f"could not store the compiled {filename} in {cache_dir()} or /tmp")


def _write_atomically(path: Path, data: bytes) -> None:
    """Write a file so that a second process never reads half of it."""
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
