"""Atomic file writes: write under a temporary name in the same folder, then rename.

A crash (or SIGKILL) never leaves a half-written file under the final name, so a reader either
sees the previous version or the complete new one. Files get the usual mode (``0666 & ~umask``),
not ``mkstemp``'s 0600. :func:`file_lock` serializes processes that would make the same artifact.
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import math
import os
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import IO, Any

_UMASK = os.umask(0)
os.umask(_UMASK)
FILE_MODE = 0o666 & ~_UMASK


@contextlib.contextmanager
def atomic_write(path: str | Path, mode: str = "w") -> Iterator[IO[Any]]:
    """``with atomic_write(p, "wb") as f: ...`` writes ``p`` atomically (parents are created)."""
    if mode not in ("w", "wb"):
        raise ValueError(f"atomic_write mode must be 'w' or 'wb', got {mode!r}")
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_json_atomic(path: str | Path, data: Any, indent: int | None = 1, sort_keys: bool = False) -> Path:
    """Strict JSON (what ``JSON.parse`` and every other reader accept): NaN and +-Inf are written as
    ``null`` ("unknown"), never as the bare ``NaN`` Python's json module writes by default."""
    text = dumps_strict(data, indent=indent, sort_keys=sort_keys)
    with atomic_write(path) as f:
        f.write(text + "\n")
    return Path(path)


def dumps_strict(
    data: Any,
    indent: int | None = None,
    sort_keys: bool = False,
    fallback: Callable[[Any], Any] | None = None,
) -> str:
    """``json.dumps`` for our records: numpy values and paths converted, non-finite floats as ``null``,
    ``allow_nan=False`` so nothing non-standard can slip through. ``fallback`` converts other objects
    (e.g. ``str`` for a printed summary); without it they raise ``TypeError``."""
    return json.dumps(json_safe(data, fallback), indent=indent, sort_keys=sort_keys, allow_nan=False)


def json_safe(value: Any, fallback: Callable[[Any], Any] | None = None) -> Any:
    """``value`` with numpy scalars / arrays as lists, paths as strings, NaN and +-Inf as None."""
    if isinstance(value, dict):
        return {k if isinstance(k, str) else str(k): json_safe(v, fallback) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v, fallback) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, (str, int)):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    try:
        return json_safe(_json_default(value), fallback)
    except TypeError:
        if fallback is None:
            raise
        return fallback(value)


def write_text_atomic(path: str | Path, text: str) -> Path:
    with atomic_write(path) as f:
        f.write(text)
    return Path(path)


@contextlib.contextmanager
def file_lock(path: str | Path) -> Iterator[None]:
    """An exclusive advisory lock on ``path`` (created if missing) for the ``with`` block: a second process
    that asks for it waits until the first leaves, then finds what the first made."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("a") as f:
        fcntl.flock(f, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def write_jsonl_atomic(path: str | Path, rows: Iterable[dict[str, Any]]) -> Path:
    with atomic_write(path) as f:
        for row in rows:
            f.write(dumps_strict(row, sort_keys=True) + "\n")
    return Path(path)


def _json_default(value: Any) -> Any:
    """numpy scalars and arrays, paths: the values our records carry."""
    if hasattr(value, "tolist"):
        return value.tolist()
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"not JSON-serialisable: {type(value).__name__}")
