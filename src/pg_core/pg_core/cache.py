"""The on-disk caches: the project's folder (geodesic tables, culling grids, the physics check's boxes) and
numba's compiled kernels.

The kernels go to a folder named after the sources they are compiled from. numba checks a cached function
against the time stamp of its own file only, while a kernel carries the code of every jitted function it
calls: ``pg_traj.crs2.advance`` holds the energy kernel, which holds the triangle-grid walk of another file.
After an edit, a pull or an upgrade that changes only a callee's file, the caller's cache would load the old
code. Keying one folder by the hash of every project file that uses numba makes any such change start from an
empty folder instead.
"""

from __future__ import annotations

import hashlib
import importlib.util
import os
import re
from pathlib import Path

import numpy as np

PACKAGES = ("pg_traj", "pg_topopt")  # the packages whose modules are compiled by numba with cache=True
_IMPORTS_NUMBA = re.compile(rb"^\s*(import|from) numba\b", re.MULTILINE)
_configured: Path | None = None


def cache_dir() -> Path:
    """Folder of the on-disk cache: ``$PG_CACHE_DIR`` or ``~/.cache/passive-gripper``."""
    return Path(os.environ.get("PG_CACHE_DIR", Path.home() / ".cache" / "passive-gripper"))


def load_cached(name: str) -> dict[str, np.ndarray] | None:
    """Arrays stored under ``name`` (a file name without ``.npz``, may hold folders) in the cache, or None."""
    path = cache_dir() / f"{name}.npz"
    if not path.is_file():
        return None
    try:
        with np.load(path) as data:
            return {key: data[key] for key in data.files}
    except (OSError, ValueError):  # a truncated or foreign file: rebuild it
        return None


def store_cached(name: str, **arrays: np.ndarray) -> None:
    """Write arrays atomically under ``name`` (a crash never leaves a half-written entry that a later run
    would trust)."""
    path = cache_dir() / f"{name}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp.npz")
    np.savez(tmp, **arrays)
    os.replace(tmp, path)


def sources_key(packages: tuple[str, ...] = PACKAGES) -> str:
    """Hash of the package modules that import numba (their names and contents)."""
    digest = hashlib.sha256()
    for name in packages:
        spec = importlib.util.find_spec(name)
        if spec is None or not spec.submodule_search_locations:
            continue
        for folder in spec.submodule_search_locations:
            for path in sorted(Path(folder).glob("*.py")):
                text = path.read_bytes()
                if _IMPORTS_NUMBA.search(text):
                    digest.update(f"{name}/{path.name}\0".encode())
                    digest.update(text)
    return digest.hexdigest()[:16]


def configure_numba() -> Path:
    """Point numba's cache at ``<$NUMBA_CACHE_DIR or cache_dir()/numba>/<sources_key()>``; call it before
    the modules with cached kernels are imported (the packages' ``__init__`` do). Idempotent."""
    global _configured
    if _configured is None:
        import numba

        base = os.environ.get("NUMBA_CACHE_DIR") or cache_dir() / "numba"
        _configured = Path(base) / sources_key()
        numba.config.CACHE_DIR = str(_configured)
    return _configured
