"""The numba cache is keyed on the radar's source, so an edited callee is never run stale."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numba

import radar
from radar import compile_cache

CALLER = """
from numba import njit
from kpkg.callee import value

@njit(cache=True)
def caller():
    return value() + 0
"""

RUN = """
import sys
sys.path.insert(0, {root!r})
if {keyed}:
    from pathlib import Path
    from radar.compile_cache import use_source_keyed_cache
    use_source_keyed_cache(Path({root!r}) / "kpkg")
from kpkg.caller import caller
print(caller())
"""


def _run(root: Path, keyed: bool) -> int:
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env["PYTHONPATH"] = str(Path(radar.__file__).resolve().parents[1])
    code = RUN.format(root=str(root), keyed=keyed)
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                         text=True, check=True)
    return int(out.stdout.strip())


def _package(root: Path, value: int) -> None:
    pkg = root / "kpkg"
    pkg.mkdir(exist_ok=True)
    if not (pkg / "caller.py").exists():  # written once: its timestamp must not change
        (pkg / "__init__.py").write_text("")
        (pkg / "caller.py").write_text(textwrap.dedent(CALLER))
    (pkg / "callee.py").write_text(
        f"from numba import njit\n\n@njit(cache=True)\ndef value():\n    return {value}\n"
    )


def test_plain_numba_cache_runs_a_stale_callee_and_the_keyed_cache_does_not(tmp_path):
    plain, keyed = tmp_path / "plain", tmp_path / "keyed"
    for root, use_key in ((plain, False), (keyed, True)):
        root.mkdir()
        _package(root, 1)
        assert _run(root, use_key) == 1
        _package(root, 2)  # only the callee changes; the caller's file keeps its timestamp
    assert _run(plain, False) == 1  # numba's own cache: the caller's stale code (the hazard)
    assert _run(keyed, True) == 2


def test_importing_radar_points_numba_at_this_source_version():
    if os.environ.get("NUMBA_CACHE_DIR"):
        assert compile_cache.CACHE_DIR is None
        return
    assert compile_cache.CACHE_DIR is not None
    assert compile_cache.CACHE_DIR.name == compile_cache.source_digest()
    assert numba.config.CACHE_DIR == str(compile_cache.CACHE_DIR)


def test_source_digest_follows_every_file_and_old_versions_are_pruned(tmp_path):
    pkg = tmp_path / "p"
    pkg.mkdir()
    (pkg / "a.py").write_text("x = 1\n")
    first = compile_cache.source_digest(pkg)
    (pkg / "b.py").write_text("")
    second = compile_cache.source_digest(pkg)
    (pkg / "a.py").write_text("x = 2\n")
    assert len({first, second, compile_cache.source_digest(pkg)}) == 3
    root = pkg / "__pycache__" / "numba"
    for i in range(compile_cache.KEEP + 3):
        (root / f"old{i}").mkdir(parents=True)
        os.utime(root / f"old{i}", (i, i))
    saved = numba.config.CACHE_DIR
    try:
        current = compile_cache.use_source_keyed_cache(pkg)
    finally:
        numba.config.CACHE_DIR = saved
    if current is None:  # the user's NUMBA_CACHE_DIR wins
        return
    kept = sorted(p.name for p in root.iterdir())
    newest = [f"old{i}" for i in range(4, compile_cache.KEEP + 3)]
    assert kept == sorted([current.name, *newest[-(compile_cache.KEEP - 1):]])
