"""The package's sources and their digest: what the numba cache and the kernels built ahead of
time are keyed by (a kernel's code includes its callees', wherever they live)."""

from __future__ import annotations

import hashlib
import importlib.util
from pathlib import Path


def source_dirs() -> list[Path]:
    """The package's source directories: itself, and the simulator's and drivers' (their own
    folders in a source checkout, inside the package in a wheel)."""
    dirs = {Path(__file__).resolve().parents[1]}
    for sub in ("sim", "drivers"):
        spec = importlib.util.find_spec(f"daisy_runtime.{sub}")
        for location in (spec.submodule_search_locations or []) if spec else []:
            dirs.add(Path(location).resolve())
    return sorted(dirs)


_digest: str | None = None


def source_digest() -> str:
    """SHA-1 (hex) of every Python source of the package, the simulator and the drivers."""
    global _digest
    if _digest is None:
        digest = hashlib.sha1()
        for root in source_dirs():
            for path in sorted(root.rglob("*.py")):
                digest.update(f"{root.name}/{path.relative_to(root)}".encode())
                digest.update(path.read_bytes())
        _digest = digest.hexdigest()
    return _digest


def cpu_digest() -> str:
    """SHA-1 (hex) of this machine's CPU model and instruction-set flags (Linux's /proc/cpuinfo;
    elsewhere the platform's machine name): kernels built for the host CPU run only on one
    like it."""
    import platform

    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        lines = []
    wanted = ("model name", "flags", "Features", "CPU part")
    seen = {
        ln.split(":", 1)[0].strip(): ln for ln in lines if ln.split(":", 1)[0].strip() in wanted
    }
    text = "\n".join(seen[k] for k in sorted(seen)) or platform.machine()
    return hashlib.sha1(text.encode()).hexdigest()
