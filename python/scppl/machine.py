"""The machine a run was trained or evaluated on, written beside its results.

A run is bit-identical on one machine, not across CPU types: torch picks its kernels by
instruction set (AVX-512 here, AVX2 there), they round differently in the last bit, and
the physics turns that bit into another episode. The expert (no torch) drives the same
episodes everywhere. So every ``summary.json`` and ``eval.json`` names its CPU.
"""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path
from typing import Any

CPUINFO = Path("/proc/cpuinfo")


def cpu_model(cpuinfo: str | None = None) -> str:
    """The first ``model name`` of ``/proc/cpuinfo`` (or of the text given); elsewhere the
    platform's processor string, else the architecture."""
    if cpuinfo is None:
        try:
            cpuinfo = CPUINFO.read_text()
        except OSError:
            cpuinfo = ""
    for line in cpuinfo.splitlines():
        key, sep, value = line.partition(":")
        if sep and key.strip() == "model name" and value.strip():
            return value.strip()
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    """CPU model, core count, OS and Python; torch's version and kernel instruction set
    when torch is loaded (it is never imported here)."""
    info: dict[str, Any] = {
        "cpu": cpu_model(),
        "cores": os.cpu_count(),
        "platform": platform.platform(),
        "python": platform.python_version(),
    }
    torch = sys.modules.get("torch")
    if torch is not None:
        info["torch"] = torch.__version__
        info["torch_cpu_capability"] = torch.backends.cpu.get_cpu_capability()
    return info
