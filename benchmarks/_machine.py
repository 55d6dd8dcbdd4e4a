"""Machine information printed by every benchmark (written into RESULTS.md by _results.write_results)."""

from __future__ import annotations

import os
import platform
import re
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path


def _version(dist: str) -> str:
    try:
        return version(dist)
    except PackageNotFoundError:
        return "?"


def machine_info() -> dict:
    """CPU model, cores, memory, platform, package versions, JAX devices and XLA flags."""
    import jax

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    mem = ""
    try:
        kb = int(re.search(r"MemTotal:\s+(\d+)", Path("/proc/meminfo").read_text()).group(1))
        mem = f"{kb / 2**20:.1f} GiB"
    except (OSError, AttributeError):
        pass
    info = {
        "cpu": cpu,
        "cores": f"{os.cpu_count()} logical ({usable} usable)",
        "memory": mem,
        "platform": platform.platform(),
        "python": platform.python_version(),
    }
    info.update({d: _version(d) for d in ("jax", "jaxlib", "diffrax", "equinox", "numpy", "scipy")})
    info["jax devices"] = ", ".join(str(d) for d in jax.devices())
    info["XLA_FLAGS"] = os.environ.get("XLA_FLAGS", "(unset)")
    info["JAX persistent compilation cache"] = jax.config.jax_compilation_cache_dir or "off"
    return info

