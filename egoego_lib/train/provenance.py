"""What a run records about where it came from: git hash, dirty flag and diff, package versions, command."""

from __future__ import annotations

import platform
import subprocess
import sys
import time
from importlib import metadata
from typing import Any

import numpy as np
import torch

from egoego_lib.paths import REPO_ROOT


def _git(*args: str) -> str | None:
    try:
        res = subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return res.stdout if res.returncode == 0 else None


def git_state() -> dict[str, Any]:
    """``{"git": hash or "unknown", "dirty": bool | None}``."""
    head = _git("rev-parse", "HEAD")
    status = _git("status", "--porcelain")
    return {
        "git": head.strip() if head else "unknown",
        "dirty": None if status is None else bool(status.strip()),
    }


def git_diff() -> str:
    """``git diff HEAD`` of the working tree ("" outside a repository)."""
    return _git("diff", "HEAD") or ""


def provenance(seed: int, world_size: int = 1) -> dict[str, Any]:
    def version(pkg: str) -> str:
        try:
            return metadata.version(pkg)
        except metadata.PackageNotFoundError:
            return "unknown"

    return {
        **git_state(),
        "seed": seed,
        "world_size": world_size,
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
        "argv": list(sys.argv),
        "versions": {
            "python": platform.python_version(),
            "torch": str(torch.__version__),
            "numpy": np.__version__,
            "egoego_lib": version("egoego_lib"),
        },
        "torch_threads": torch.get_num_threads(),
    }
