"""Which machine a benchmark ran on, for its JSON: figures differ between CPUs (the
benchmark machines are shared and change between sessions, Intel and AMD alike)."""

from __future__ import annotations

import os
import platform
import sys
from pathlib import Path


def cpu() -> str:
    """The CPU as ``/proc/cpuinfo`` names it, with what tells generations apart.

    Returns
    -------
    str
        E.g. ``"AMD EPYC (family 26, model 2, AVX-512)"``; the model name alone can be
        the same for several generations. ``platform.processor()`` where there is no
        ``/proc/cpuinfo``.
    """
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return platform.processor() or platform.machine()
    info: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            break  # the first processor is enough
        key, _, value = line.partition(":")
        info.setdefault(key.strip(), value.strip())
    name = info.get("model name", platform.machine())
    extra = [f"family {info['cpu family']}"] if "cpu family" in info else []
    extra += [f"model {info['model']}"] if "model" in info else []
    flags = info.get("flags", "").split()
    extra.append("AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else "no AVX2")
    return f"{name} ({', '.join(extra)})"


def describe() -> dict:
    """``{"cpu", "cpus", "python", "platform"}`` of this machine, for a result file."""
    return {
        "cpu": cpu(),
        "cpus": os.cpu_count(),
        "python": sys.version.split()[0],
        "platform": platform.platform(),
    }
