"""One numba cache per version of the radar's source, so an edit never runs stale kernels.

numba's on-disk cache (``cache=True``) checks the timestamp of the file that
defines a kernel, not of the kernels it calls: after an edit of
``radar/ekf.py`` alone, the cached tracker kernels of ``radar/tracking.py``
kept calling the old EKF update (seen when merging a change of
``ekf.update_one``: the filterpy comparison was off by 0.13 m until the
``__pycache__`` was cleared). Keying the cache directory on a digest of every
source file of the package makes any edit start from a fresh cache, and
switching back reuses the old one.

The directory is ``radar/__pycache__/numba/<digest>`` (beside the sources,
ignored by git), or ``~/.cache/radarbrake/numba/<digest>`` where the package
is read-only. The newest ``KEEP`` digests are kept, older ones pruned. A
``NUMBA_CACHE_DIR`` set by the user wins and is left alone. Importing this
module applies it (``radar/__init__`` imports it before any kernel module).
"""

from __future__ import annotations

import hashlib
import os
import shutil
from pathlib import Path

#: Cache directories (source versions) kept beside the current one.
KEEP = 4

_PACKAGE = Path(__file__).resolve().parent


def source_digest(package: Path = _PACKAGE) -> str:
    """A digest of every ``.py`` file of ``package`` (names and contents)."""
    h = hashlib.sha256()
    for path in sorted(package.glob("*.py")):
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()[:16]


def _writable_root(package: Path) -> Path:
    local = package / "__pycache__"
    try:
        local.mkdir(exist_ok=True)
        if os.access(local, os.W_OK):
            return local / "numba"
    except OSError:
        pass
    return Path.home() / ".cache" / "radarbrake" / "numba"


def _prune(root: Path, current: Path) -> None:
    """Remove all but the ``KEEP`` most recently used version directories."""
    try:
        versions = sorted(
            (p for p in root.iterdir() if p.is_dir() and p != current),
            key=lambda p: p.stat().st_mtime,
            reverse=True,
        )
    except OSError:
        return
    for old in versions[KEEP - 1:]:
        shutil.rmtree(old, ignore_errors=True)


def use_source_keyed_cache(package: Path = _PACKAGE) -> Path | None:
    """Point numba's cache at the directory of ``package``'s source version; return it.

    None where the user set ``NUMBA_CACHE_DIR`` or no directory is writable.
    """
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    import numba

    root = _writable_root(package)
    current = root / source_digest(package)
    try:
        current.mkdir(parents=True, exist_ok=True)
        os.utime(current)  # most recently used, for pruning
    except OSError:
        return None  # numba falls back to its own locators
    _prune(root, current)
    numba.config.CACHE_DIR = str(current)
    return current


CACHE_DIR = use_source_keyed_cache()
