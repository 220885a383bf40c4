"""Training data of a run: clips from the configured sources minus the held-out names, canonical windows,
the min-max normalizer fitted on them, and the seeded order in which batches visit them."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from jaxtyping import Bool, Float, Int
from torch import Tensor

from egoego_lib.body.head_relative import ZScoreNormalizer
from egoego_lib.body.representation import MinMaxNormalizer
from egoego_lib.motion.clip import MotionClip
from egoego_lib.motion.registry import clip_paths
from egoego_lib.motion.windows import WindowSet, make_windows, mirrored, resampled, yawed
from egoego_lib.paths import resolve
from egoego_lib.train.config import DataConfig

SPLITS = ("train", "test", "all")


def parse_source(source: str) -> tuple[Path, str]:
    """``"DIR:train"`` -> (DIR, "train"); ``"DIR"`` -> (DIR, "all")."""
    head, sep, tail = source.rpartition(":")
    if sep and tail in SPLITS and head:
        return resolve(head), tail
    return resolve(source), "all"


def source_paths(config: DataConfig) -> list[Path]:
    """The clip files a run trains on, in source order; errors name unknown held-out clips."""
    if not config.sources:
        raise ValueError("no training data: give at least one source folder (CLI: --data DIR)")
    paths: list[Path] = []
    for src in config.sources:
        folder, split = parse_source(src)
        paths += clip_paths(folder, split)  # type: ignore[arg-type]
    names = [p.stem for p in paths]
    dupes = sorted({n for n in names if names.count(n) > 1})
    if dupes:
        raise ValueError(f"clip names appear in more than one source: {dupes}; names must be unique")
    unknown = sorted(set(config.exclude) - set(names))
    if unknown:
        raise ValueError(f"held-out clip(s) {unknown} are in none of the sources {list(config.sources)}")
    return [p for p in paths if p.stem not in set(config.exclude)]


def data_fingerprint(config: DataConfig) -> list[list]:
    """(name, bytes) of every training clip: enough to notice that a cached run's data changed."""
    return [[p.stem, p.stat().st_size] for p in source_paths(config)]


@dataclass(frozen=True, eq=False)
class TrainingData:
    windows: WindowSet
    normalizer: MinMaxNormalizer | ZScoreNormalizer
    x: Float[Tensor, "N W 198"]
    """Normalized windows (zeros kept on padding)."""
    valid: Bool[Tensor, "N W"]
    cond: Float[Tensor, "N W 15"] | None = None
    """``head_relative``: the normalized head condition (zeros on padding); None for ``official``."""

    def __len__(self) -> int:
        return len(self.x)


def augmented_clips(clips: list[MotionClip], config: DataConfig, seed: int = 0) -> list[MotionClip]:
    """The clips plus their mirrored copies (``mirror``), each of those at every extra speed (``speeds``),
    each copy turned by a seeded random yaw (``yaw_augment``)."""
    out = list(clips)
    if config.mirror:
        out += [mirrored(c) for c in clips]
    out += [resampled(c, s) for s in config.speeds for c in list(out)]
    if config.yaw_augment:
        rng = np.random.default_rng(seed + 7919)
        out = [yawed(c, float(rng.uniform(-np.pi, np.pi))) for c in out]
    return out


def load_training_data(
    config: DataConfig, normalizer: MinMaxNormalizer | ZScoreNormalizer | None = None, seed: int = 0
) -> TrainingData:
    """Windows of every training clip and its augmented copies; the normalizer is fitted on their real
    frames unless given (a resumed run reuses the one in its checkpoint)."""
    clips = augmented_clips([MotionClip.load(p) for p in source_paths(config)], config, seed)
    windows = make_windows(clips, config.windows, config.representation)
    if windows.cond is None:
        norm = normalizer or MinMaxNormalizer.fit(windows.valid_frames().astype(np.float64))
        cond = None
    else:
        norm = normalizer or ZScoreNormalizer.fit(windows.x[windows.valid], windows.cond[windows.valid])
        if not isinstance(norm, ZScoreNormalizer):
            raise ValueError(
                "a head_relative run needs a z-score normalizer (its checkpoint has a min-max one)"
            )
        c = norm.normalize_cond(windows.cond).astype(np.float32)
        c[~windows.valid] = 0.0
        cond = torch.from_numpy(c)
    x = norm.normalize(windows.x).astype(np.float32)
    x[~windows.valid] = 0.0
    return TrainingData(windows, norm, torch.from_numpy(x), torch.from_numpy(windows.valid), cond)


def batch_indices(num_items: int, batch_size: int, step: int, seed: int) -> Int[Tensor, " batch"]:
    """Window indices of the global batch of optimiser step ``step``: consecutive slices of a stream of
    seeded permutations (epoch e is permutation(seed, e)), so the order depends only on (seed, step)."""
    out = []
    pos = step * batch_size
    while len(out) < batch_size:
        epoch, offset = divmod(pos, num_items)
        perm = torch.randperm(num_items, generator=torch.Generator().manual_seed(seed * 100_003 + epoch))
        take = min(batch_size - len(out), num_items - offset)
        out += perm[offset : offset + take].tolist()
        pos += take
    return torch.tensor(out, dtype=torch.long)
