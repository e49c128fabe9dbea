"""The machine a result was made on, written beside the result.

Which CPU matters for more than speed: numpy picks its float64 ``exp`` (the evolved networks'
sigmoid) and other kernels by the CPU's instruction sets, and their last bits differ with and
without AVX-512 (``X86_V4``), so a training run repeats to the last digit only on a CPU with the
same set (notes/reproduce.md, "Across CPUs"). ``numpy_simd`` records it.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path


def cpu_name() -> str:
    """The CPU's model name (``/proc/cpuinfo``), else what the platform module knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def memory_gib():
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                return round(int(line.split()[1]) / 2**20, 1)
    except OSError:
        pass
    return None


def load_average():
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def numpy_simd() -> list[str]:
    """The instruction-set groups numpy found and dispatches to here (e.g. ``X86_V3``,
    ``X86_V4`` for AVX-512), as ``numpy.show_runtime`` lists them."""
    try:
        from numpy._core._multiarray_umath import __cpu_features__ as features
    except ImportError:  # an older numpy: the feature table alone
        try:
            from numpy.core._multiarray_umath import __cpu_features__ as features
        except ImportError:
            return []
    groups = [name for name in ("X86_V2", "X86_V3", "X86_V4") if features.get(name)]
    return groups or sorted(name for name, found in features.items() if found)[:8]


def machine() -> dict:
    """The machine of a report: CPU, cores, memory, platform, Python, host, load average."""
    return {
        "cpu": cpu_name(),
        "cores": os.cpu_count(),
        "memory_gib": memory_gib(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "host": platform.node(),
        "load_average": load_average(),
    }
