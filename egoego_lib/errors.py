"""User errors: bad input that a person can fix, as opposed to a bug.

Every ``egoego`` command reports one the same way, ``error: <what>: <fix>`` on one line of stderr and exit
code 2, with no traceback (:func:`egoego_lib.cli.main` does it for every exception type listed there).
Library code raises :class:`UserError` (or one of the modules' own ``...Error`` classes, which the CLI
treats alike) with a message that names the file or option, the problem and what to do.
"""

from __future__ import annotations

import errno
import tempfile
import zipfile
from pathlib import Path

EXIT_USER_ERROR = 2
"""Exit code of every command on a user error (argparse's, for consistency with tyro's usage errors)."""


class UserError(Exception):
    """Bad input: ``what`` names the file / option and the problem, ``fix`` says what to do."""

    def __init__(self, what: str, fix: str = "") -> None:
        super().__init__(f"{what}: {fix}" if fix else what)
        self.what = what
        self.fix = fix


_OS_FIXES = {
    errno.EACCES: "choose a path you can write to (or fix its permissions)",
    errno.EPERM: "choose a path you can write to (or fix its permissions)",
    errno.EROFS: "the file system is read-only; choose another path",
    errno.ENOTDIR: "a part of this path is a file, not a folder; choose another path",
    errno.EISDIR: "this is a folder; give a file name",
    errno.EEXIST: "a file is in the way; remove it or choose another path",
    errno.ENOENT: "check the path",
    errno.ENOSPC: "the disk is full; free some space or choose another path",
}


def describe_os_error(e: OSError) -> str:
    """``<path>: <what went wrong>: <fix>`` for a file-system error."""
    where = e.filename if e.filename is not None else ""
    what = e.strerror or type(e).__name__
    fix = _OS_FIXES.get(e.errno or -1, "check the path and its permissions")
    if e.strerror is None:  # raised with a message of ours (OSError("...")): it says it all
        return str(e)
    return f"{where}: {what}: {fix}" if where else f"{what}: {fix}"


def npz_problem(e: BaseException, path: str | Path | None = None) -> str:
    """What is wrong with a file ``np.load(..., allow_pickle=False)`` refused, in our words: numpy's own
    message advises ``allow_pickle=True``, which would run code from the file."""
    text = str(e)
    if "allow_pickle" in text or "pickled" in text:
        if path is not None and zipfile.is_zipfile(path):
            return "it holds pickled (object) arrays, which are never loaded; save plain numeric arrays"
        return "not a NumPy .npz archive (nor .npy); pickled data is never loaded"
    if isinstance(e, EOFError) or "zip" in text.lower() or "truncated" in text.lower():
        return f"not a complete .npz archive ({text or type(e).__name__})"
    return text or type(e).__name__


def nearest_existing(path: Path) -> Path:
    """``path`` if it exists, else its nearest existing parent: where a folder still to be created will
    live (its permissions, its disk)."""
    while not path.exists() and path != path.parent:
        path = path.parent
    return path


def _probe(path: Path, folder: Path, option: str, fix: str) -> None:
    """Raise :class:`UserError` (naming ``option`` and ``path``) unless a file can be created in ``folder``
    (which may not exist yet): the test file goes into the nearest existing folder above it, and nothing
    is left behind."""
    folder = nearest_existing(folder)
    if not folder.is_dir():
        raise UserError(f"{option} {path}: cannot write here ({folder} is a file, not a folder)", fix)
    try:
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".egoego-write-test-"):
            pass
    except OSError as e:
        raise UserError(f"{option} {path}: cannot write here ({e.strerror or e})", fix) from None


def check_writable_file(path: str | Path, option: str = "--out") -> Path:
    """Fail early (before a long run) when the file ``path`` cannot be written; creates nothing. Raises
    :class:`UserError` naming the option."""
    path = Path(path)
    if path.is_dir():
        raise UserError(f"{option} {path}: is a folder", "give a file name")
    _probe(path, path.parent, option, "choose another path")
    return path


def check_writable_dir(path: str | Path, option: str = "--out") -> Path:
    """Fail early when the folder ``path`` cannot be created or written; creates nothing
    (:class:`UserError`)."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UserError(f"{option} {path}: is a file, not a folder", "choose a folder (or remove the file)")
    _probe(path, path, option, "choose another folder")
    return path


__all__ = [
    "EXIT_USER_ERROR",
    "UserError",
    "check_writable_dir",
    "check_writable_file",
    "describe_os_error",
    "nearest_existing",
    "npz_problem",
]
