"""The video baselines' training data (PoseReg, Kinpoly-OF; :mod:`egoego_lib.models.video_baselines`):
ARES sequences as per-pair flow features and the ground-truth body's pose state.

The sequences are exactly HeadNet's (:func:`egoego_lib.train.head_data.training_rows` of the same
:class:`~egoego_lib.train.config.HeadDataConfig`: same datasets, split and exclusions, so none of ARES-tiny's
test motions), and so are the features (:func:`~egoego_lib.train.head_data.sequence_features`, cached per
sequence and feature config: with HeadNet's feature config they are computed once for both).

Per sequence (T frames, N = T - 1 pairs): ``features`` (N, D); ``body`` (T, 133) and ``vel`` (N, 3) from
``motion.npz`` (:func:`~egoego_lib.models.video_baselines.video_targets`). Training windows of ``window``
pairs start every ``stride`` pairs (the last flush with the end; shorter sequences give one padded window);
each carries the body at its first frame (``body0``: Kinpoly-OF's rollout start) and, per pair t of the
window, ``body`` of frame t + 1 and ``vel`` of pair t.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from egoego_lib.models import KinpolyOFConfig, PoseRegConfig, StepRandom
from egoego_lib.models.video_baselines import BODY_DIMS, VEL_DIMS, video_targets
from egoego_lib.progress import tqdm
from egoego_lib.synth.sequence import load_sequence
from egoego_lib.train.config import HeadDataConfig
from egoego_lib.train.data import batch_indices
from egoego_lib.train.head_data import sequence_features, training_rows, window_starts
from egoego_lib.train.task import Batch

Array = np.ndarray


@dataclass(frozen=True, eq=False)
class VideoSequence:
    """One sequence: flow features and the ground-truth pose state."""

    id: str
    features: Array
    """(N, D) per-pair features."""
    body: Array
    """(T, 133) root height + heading-frame 6D rotations per frame."""
    vel: Array
    """(N, 3) heading-frame root velocity (m/s) and heading rate (rad/s) per pair."""


def load_video_sequence(
    dataset_dir: Path, row: dict[str, Any], model: PoseRegConfig | KinpolyOFConfig
) -> VideoSequence:
    seq = load_sequence(dataset_dir / row["path"])
    body, vel = video_targets(seq.motion.joints, seq.motion.rotations, seq.motion.fps)
    feats = sequence_features(dataset_dir, row["id"], model.features)
    if len(feats) != len(vel):
        raise ValueError(f"{dataset_dir / row['path']}: {len(feats)} feature rows for {len(vel)} frame pairs")
    return VideoSequence(row["id"], feats, body, vel)


class VideoBaselineTask:
    """The :class:`~egoego_lib.train.task.Task` of PoseReg and Kinpoly-OF (module docstring)."""

    def __init__(
        self,
        config: HeadDataConfig,
        model: PoseRegConfig | KinpolyOFConfig,
        batch_size: int,
        seed: int,
        progress: bool = False,
    ) -> None:
        self.config, self.model_config, self.batch_size, self.seed = config, model, batch_size, seed
        rows = training_rows(config, progress)
        bar = tqdm(rows, desc=f"{model.kind} data (flow features)", disable=not progress, leave=False)
        self.sequences = [load_video_sequence(folder, row, model) for folder, row in bar]
        W, D = model.window, model.features.dim
        items = [
            (k, s)
            for k, sq in enumerate(self.sequences)
            for s in window_starts(len(sq.vel), W, config.stride)
        ]
        M = len(items)
        self.features = torch.zeros(M, W, D)
        self.valid = torch.zeros(M, W, dtype=torch.bool)
        self.body0 = torch.zeros(M, BODY_DIMS)
        self.body = torch.zeros(M, W, BODY_DIMS)
        self.vel = torch.zeros(M, W, VEL_DIMS)
        for m, (k, s) in enumerate(items):
            sq = self.sequences[k]
            n = min(W, len(sq.vel) - s)
            self.features[m, :n] = torch.from_numpy(sq.features[s : s + n])
            self.valid[m, :n] = True
            self.body0[m] = torch.from_numpy(sq.body[s])
            self.body[m, :n] = torch.from_numpy(sq.body[s + 1 : s + 1 + n])
            self.body[m, n:] = self.body0[m]  # padding: a valid pose, so FK of masked frames stays finite
            self.vel[m, :n] = torch.from_numpy(sq.vel[s : s + n])

    def __len__(self) -> int:
        return len(self.features)

    def batch(self, step: int, rows: Tensor) -> Batch:
        idx = batch_indices(len(self), self.batch_size, step, self.seed)
        mine = idx[rows]
        tensors = {
            "features": self.features[mine],
            "valid": self.valid[mine],
            "body0": self.body0[mine],
            "body": self.body[mine],
            "vel": self.vel[mine],
        }
        return Batch(tensors, float(self.valid[idx].sum()))

    def loss(self, model: nn.Module, tensors: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        return model.loss_terms(tensors, rng)  # type: ignore[operator]

    def init_model(self, model: nn.Module) -> None:
        model.set_statistics(  # type: ignore[operator]
            np.concatenate([s.features for s in self.sequences]),
            np.concatenate([s.body for s in self.sequences]),
            np.concatenate([s.vel for s in self.sequences]),
        )

    def state(self) -> dict[str, Any]:
        return {}

    def summary(self) -> dict[str, Any]:
        return {
            "sequences": [s.id for s in self.sequences],
            "windows": len(self),
            "frames": int(sum(len(s.body) for s in self.sequences)),
            "excluded_windows": [list(w) for w in self.config.exclude_windows],
        }
