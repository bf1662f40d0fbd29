"""``dtype: auto``: which inference variant a GQ-CNN policy runs on this machine, by a fixed rule.

From what the CPU and the model offer, never from a timing (so the same machine, torch and model
always pick the same variant):

1. the CPU runs bf16 natively (AMX, or AVX512-BF16, as oneDNN reports it): **bf16**, compiled
   (``torch.compile``, inductor, which needs a C++ compiler on the PATH; without one, eager, and
   the reason says so);
2. else, where the model's int8 calibration (``int8_calibration.py``, ``<card stem>.int8.json``)
   exists and met its accuracy bound: **int8**, eager;
3. else **fp32**, eager.

Why only bf16 compiles (docs/findings/plan-time.md, 25 December 2026, torch 2.13.0, 2 cores): bf16
+ compile planned in 294 ms against 386 eager. Compiled fp32 and compiled int8 aborted the
process on the AVX-512 machine ("malloc(): unaligned tcache chunk detected", in
``bench/perf/bench_cem.py``, each variant in a process of its own). On AVX2 code, int8 compiled
planned no faster than eager (922 against 933-1,050 ms) and fp32 5 % faster.
"""

from __future__ import annotations

import shutil
from dataclasses import dataclass
from pathlib import Path

from benchbin.errors import InputError


@dataclass(frozen=True)
class AutoChoice:
    dtype: str  # fp32, bf16 or int8
    compile: bool
    reason: str


def native_bf16() -> bool:
    from benchbin.learn.infer import check_bf16_supported

    try:
        check_bf16_supported()
    except InputError:
        return False
    return True


def cxx_compiler() -> str | None:
    """The C++ compiler inductor would use (its ``CXX``, else c++ / g++ / clang++), or None."""
    import os

    for name in (os.environ.get("CXX"), "c++", "g++", "clang++"):
        if name and shutil.which(name):
            return name
    return None


def auto_dtype(card_path: str | Path) -> AutoChoice:
    """The rule of the module docstring for the model card ``card_path``. ModelError when the card's
    int8 calibration exists but is unreadable or made for other weights (no silent fallback)."""
    from benchbin.learn.int8 import check_int8_supported
    from benchbin.learn.int8_calibration import calibration_path, read_calibration

    if native_bf16():
        dtype, why = "bf16", "the CPU runs bf16 natively"
    else:
        dtype, why = "fp32", "no native bf16"
        path = calibration_path(card_path)
        if not path.is_file():
            why += f", no int8 calibration ({path.name})"
        else:
            cal = read_calibration(card_path)
            try:
                check_int8_supported()
            except InputError:
                why += ", torch has no oneDNN int8 kernels"
            else:
                if cal.meets_bounds:
                    dtype, why = "int8", f"no native bf16; int8 calibration {path.name} meets its AP bound"
                else:
                    why += f", int8 calibration {path.name} misses its AP bound ({cal.accuracy.ap_delta:+.4f})"
    if dtype != "bf16":
        return AutoChoice(dtype, False, f"{why}; eager")
    cxx = cxx_compiler()
    if cxx is None:
        return AutoChoice(dtype, False, f"{why}; eager: no C++ compiler for torch.compile")
    return AutoChoice(dtype, True, f"{why}; compiled ({cxx})")
