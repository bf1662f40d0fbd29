"""What machine a run ran on: the CPU and the instruction sets its results can depend on.

The same protocol and seed give the same results on the same kind of machine. Across CPUs they may
not: numerical libraries pick code paths by instruction set at run time (numpy's SIMD dispatch,
Embree's ray kernels, oneDNN's convolutions), and a GQ-CNN policy's default inference dtype is bf16
only where the CPU runs it natively (AVX512-BF16 / AMX), fp32 elsewhere. ``run.json`` records this
beside the library versions (``machine``), and each policy's resolved params (``plugins.<label>.config``,
``dtype`` included), so two runs that differ can be told apart.
"""

from __future__ import annotations

import os
import platform
from pathlib import Path

# instruction-set flags (Linux /proc/cpuinfo names) that change which kernels the libraries run
ISA_FLAGS = ("sse4_2", "avx", "avx2", "fma", "avx512f", "avx512_vnni", "avx512_bf16", "amx_bf16", "amx_tile")


def cpu_description(cpuinfo: str) -> tuple[str | None, list[str]]:
    """The CPU's model name and its ISA_FLAGS (in that order) from /proc/cpuinfo text."""
    model, flags = None, set()
    for line in cpuinfo.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and model is None:
            model = value.strip()
        elif key == "flags" and not flags:
            flags = set(value.split())
    return model, [f for f in ISA_FLAGS if f in flags]


def machine_info(cpuinfo_path: Path = Path("/proc/cpuinfo")) -> dict:
    """{"cpu", "arch", "cores", "isa"}: ``isa`` None where the CPU's flags cannot be read (not Linux)."""
    try:
        model, isa = cpu_description(cpuinfo_path.read_text())
    except OSError:
        model, isa = None, None
    return {
        "cpu": model or platform.processor() or None,
        "arch": platform.machine(),
        "cores": os.cpu_count(),
        "isa": isa,
    }
