"""Where motion data lives and how a folder of native clips is listed, split and loaded."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Literal

from egoego_lib.motion.clip import MotionClip
from egoego_lib.paths import DATA_TINY, resolve

__all__ = ["DATA_TINY", "clip_paths", "load_clips"]
Split = Literal["train", "test", "all"]


def clip_paths(folder: str | Path, split: Split = "all") -> list[Path]:
    """Native clips in ``folder`` (sorted), restricted to a split when ``folder/split.json`` defines one."""
    folder = resolve(folder)
    clips_dir = folder / "clips" if (folder / "clips").is_dir() else folder
    paths = sorted(p for p in clips_dir.glob("*.npz") if not p.name.startswith("."))
    if not paths:
        raise FileNotFoundError(
            f"{folder}: no native clips (*.npz); import some with `egoego import SRC --out {folder}`"
        )
    if split == "all":
        return paths
    split_file = folder / "split.json"
    if not split_file.exists():
        raise FileNotFoundError(f"{split_file}: no split file, so split={split!r} is undefined (use 'all')")
    names = set(json.loads(split_file.read_text())[split])
    chosen = [p for p in paths if p.stem in names]
    missing = names - {p.stem for p in chosen}
    if missing:
        raise FileNotFoundError(f"{split_file}: {split} clips missing from {clips_dir}: {sorted(missing)}")
    return chosen


def load_clips(folder: str | Path, split: Split = "all") -> list[MotionClip]:
    return [MotionClip.load(p) for p in clip_paths(folder, split)]
