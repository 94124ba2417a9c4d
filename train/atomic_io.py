"""Crash-safe file outputs: write beside the target, fsync, then ``os.replace``.

A reader of the destination sees either the previous complete file or the new
complete file, never a truncated one, whatever interrupts the write (an
exception, a full disk, SIGKILL). ``os.replace`` is atomic on POSIX and Windows
when source and destination are on one file system, which writing the
temporary file in the destination's own directory guarantees.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike[str], mode: str = "w") -> Iterator[IO[Any]]:
    """Open a temporary file next to ``path``; on a clean exit it replaces ``path``.

    Parameters
    ----------
    path
        The destination. Its directory must exist.
    mode
        ``"w"`` (text, UTF-8) or ``"wb"``.

    On an exception the temporary file is removed and ``path`` is untouched.

    Examples
    --------
    >>> with atomic_open(tmp_path / "out.txt") as f:  # doctest: +SKIP
    ...     f.write("done\\n")
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_open mode must be 'w' or 'wb', got {mode!r}")
    dest = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{dest.name}.", suffix=".tmp", dir=dest.parent)
    try:
        os.fchmod(fd, _default_file_mode())  # mkstemp's 0600 would make outputs private
        with os.fdopen(fd, mode, **({"encoding": "utf-8"} if mode == "w" else {})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


def _default_file_mode() -> int:
    """What ``open(path, "w")`` would give a new file: 0o666 less the umask."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_text(path: str | os.PathLike[str], text: str) -> None:
    """Replace ``path`` with ``text`` atomically."""
    with atomic_open(path, "w") as f:
        f.write(text)


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> None:
    """Replace ``path`` with ``data`` atomically."""
    with atomic_open(path, "wb") as f:
        f.write(data)


def atomic_write_json(path: str | os.PathLike[str], obj: Any, **dumps_kwargs: Any) -> None:
    """Serialise ``obj`` first (so a serialisation error writes nothing), then replace ``path``."""
    atomic_write_text(path, json.dumps(obj, **dumps_kwargs) + "\n")


def atomic_write_with(path: str | os.PathLike[str], writer: Callable[[IO[bytes]], Any]) -> None:
    """Let ``writer`` fill a binary file object, then replace ``path`` (e.g. ``fig.savefig``,
    ``torch.save``); the file's format must not depend on its name."""
    with atomic_open(path, "wb") as f:
        writer(f)
