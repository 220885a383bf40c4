"""Repository-relative locations. Every default path in the library and the notebooks resolves here,
so nothing depends on the current working directory (papermill, nbval and the CLI all differ)."""

from __future__ import annotations

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = REPO_ROOT / "outputs"
"""Git-ignored run artifacts, caches and executed notebooks."""
DATA_TINY = REPO_ROOT / "data_tiny"
"""The embedded real-mocap clips (see data_tiny/MANIFEST.md)."""


def resolve(path: str | Path) -> Path:
    """An absolute path: relative paths are taken relative to the repository root."""
    p = Path(path).expanduser()
    return p if p.is_absolute() else REPO_ROOT / p
