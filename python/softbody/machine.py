"""What the host is, for readouts and reports (no dependencies beyond the stdlib)."""

from __future__ import annotations

import os
import platform

# Threads beyond this many per core only add waiting (the spec's experiments stop at 4x).
THREADS_PER_CORE_WARNING = 4


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity where the OS says, else all)."""
    affinity = getattr(os, "sched_getaffinity", None)  # Linux; elsewhere every CPU
    return len(affinity(0)) if affinity else os.cpu_count() or 1


def threads_warning(threads: int | None) -> str | None:
    """A sentence when the CPU engine is given far more threads than the machine has cores."""
    cores = available_cpus()
    if threads is None or threads <= THREADS_PER_CORE_WARNING * cores:
        return None
    return (
        f"threads={threads} on {cores} core{'s' if cores > 1 else ''}: every step waits for all "
        f"{threads} threads, so this runs slower than threads={cores}, not faster (the spec's "
        f"experiments use 1 to {THREADS_PER_CORE_WARNING} threads per core)"
    )


def cpu_model() -> str:
    """The CPU's model name, from /proc/cpuinfo where there is one."""
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"
