"""HeadNet's training data: ARES sequences as per-pair flow features and ground-truth targets
(official ``trainer_head_estimation.py``; ``reference/EGOEGO_OFFICIAL.md`` section 6).

Per sequence (T frames, T - 1 pairs), from its folder:

* ``features`` (T - 1, D): :func:`egoego_lib.models.flow_features` of the video with its intrinsics, cached
  per (dataset, sequence, feature config) under ``outputs/cache/flow/`` (:func:`sequence_features`);
* ``omega`` (T - 1, 3): the head's local angular velocity, rad/s, ``log(R_t^T R_{t+1}) * fps`` with
  ``R_t`` = global rotation of joint 15 (``motion.npz``);
* ``step`` (T - 1,): the camera's (eye point's) displacement per frame, metres (``camera_trajectory.npz``);
* ``q`` (T, 4): head rotations (wxyz), for the loss on integrated rotations.

Training windows of ``window`` pairs start every ``stride`` pairs (the last one flush with the end;
shorter sequences give one padded window); each carries the ground-truth rotation at its first frame
(``q0``), from which the loss integrates the predicted angular velocity, as the release.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from egoego_lib.atomic import atomic_write
from egoego_lib.conventions import HEAD
from egoego_lib.geometry.rotations import matrix_to_axis_angle, matrix_to_quat, orthonormalize
from egoego_lib.models import FlowFeatureConfig, HeadNetConfig, StepRandom, flow_features
from egoego_lib.paths import resolve
from egoego_lib.progress import tqdm
from egoego_lib.synth.cache import overlaps, sequence_cache_dir
from egoego_lib.synth.dataset import load_manifest
from egoego_lib.synth.sequence import load_sequence
from egoego_lib.train.config import HeadDataConfig
from egoego_lib.train.data import batch_indices
from egoego_lib.train.task import Batch

Array = np.ndarray


def feature_key(config: FlowFeatureConfig) -> str:
    return hashlib.sha256(json.dumps(config.cache_dict(), sort_keys=True).encode()).hexdigest()[:12]


def sequence_features(
    dataset_dir: str | Path, sequence_id: str, config: FlowFeatureConfig, cache: bool = True
) -> Array:
    """(T - 1, D) flow features of one sequence of a dataset, computed once and cached."""
    folder = resolve(dataset_dir)
    path = sequence_cache_dir(folder, sequence_id, "flow") / f"features_{feature_key(config)}.npz"
    if cache and path.is_file():
        with np.load(path, allow_pickle=False) as d:
            return d["features"]
    seq = load_sequence(folder / "sequences" / sequence_id)
    frames, K = seq.pinhole_frames()  # undistorted with camera.json's lens, as SLAM's input
    feats = flow_features(frames, K, config)
    if cache:
        with atomic_write(path, "wb") as f:
            np.savez(f, features=feats)
    return feats


@dataclass(frozen=True, eq=False)
class HeadSequence:
    """One training (or evaluation) sequence: features and ground-truth head motion."""

    id: str
    features: Array
    """(N, D) per-pair features, N = T - 1."""
    omega: Array
    """(N, 3) local head angular velocity, rad/s."""
    step: Array
    """(N,) camera step length, metres per frame."""
    q: Array
    """(T, 4) head rotations, wxyz."""
    head_height0: float
    """Head joint height at frame 0, metres."""


def head_targets(rotations_head: Array, p_cam: Array, fps: float) -> tuple[Array, Array, Array]:
    """(omega (N, 3) rad/s local, step (N,) metres, q (T, 4)) from head rotations and camera positions."""
    R = orthonormalize(np.asarray(rotations_head, dtype=np.float64))
    omega = matrix_to_axis_angle(np.einsum("tji,tjk->tik", R[:-1], R[1:])) * fps
    step = np.linalg.norm(np.diff(np.asarray(p_cam, dtype=np.float64), axis=0), axis=1)
    return omega, step, matrix_to_quat(R)


def load_head_sequence(dataset_dir: Path, row: dict[str, Any], features: FlowFeatureConfig) -> HeadSequence:
    seq = load_sequence(dataset_dir / row["path"])
    omega, step, q = head_targets(seq.motion.rotations[:, HEAD], seq.T_world_cam[:, :3, 3], seq.motion.fps)
    feats = sequence_features(dataset_dir, row["id"], features)
    if len(feats) != len(omega):
        raise ValueError(
            f"{dataset_dir / row['path']}: {len(feats)} feature rows for {len(omega)} frame pairs"
        )
    return HeadSequence(row["id"], feats, omega, step, q, float(seq.motion.joints[0, HEAD, 2]))


def training_rows(config: HeadDataConfig, progress: bool = False) -> list[tuple[Path, dict[str, Any]]]:
    """(dataset folder, manifest row) of every training sequence, datasets built first if needed."""
    sets: list[tuple[Path, str]] = [(spec.ensure(progress=progress), spec.split) for spec in config.datasets]
    sets += [(resolve(f), config.split) for f in config.folders]
    if not sets:
        raise ValueError("no HeadNet training data: give ARES datasets (CLI: --data DATASET_DIR)")
    out = []
    for folder, split in sets:
        for row in load_manifest(folder):
            if split != "all" and row["split"] != split:
                continue
            if row["id"] in config.exclude:
                continue
            clip = Path(row["source_clip"]).stem
            a, b = row["source_frames"]
            if overlaps(config.exclude_windows, clip, int(a), int(b)):
                continue
            out.append((folder, row))
    if not out:
        raise ValueError("no HeadNet training sequence left after the exclusions")
    return out


def window_starts(num_pairs: int, window: int, stride: int) -> list[int]:
    """Starts of training windows: every ``stride`` pairs, the last flush with the end."""
    if num_pairs <= window:
        return [0]
    return sorted({*range(0, num_pairs - window + 1, stride), num_pairs - window})


class HeadTask:
    """The :class:`~egoego_lib.train.task.Task` of HeadNet (module docstring)."""

    def __init__(
        self, config: HeadDataConfig, model: HeadNetConfig, batch_size: int, seed: int, progress: bool = False
    ) -> None:
        self.config, self.model_config, self.batch_size, self.seed = config, model, batch_size, seed
        rows = training_rows(config, progress)
        bar = tqdm(rows, desc="HeadNet data (flow features)", disable=not progress, leave=False)
        self.sequences = [load_head_sequence(folder, row, model.features) for folder, row in bar]
        W, D = model.window, model.features.dim
        items = [
            (k, s)
            for k, sq in enumerate(self.sequences)
            for s in window_starts(len(sq.omega), W, config.stride)
        ]
        M = len(items)
        self.features = torch.zeros(M, W, D)
        self.valid = torch.zeros(M, W, dtype=torch.bool)
        self.omega = torch.zeros(M, W, 3)
        self.step = torch.zeros(M, W)
        self.q0 = torch.zeros(M, 4)
        self.q = torch.zeros(M, W, 4)
        self.q[..., 0] = 1.0
        for m, (k, s) in enumerate(items):
            sq = self.sequences[k]
            n = min(W, len(sq.omega) - s)
            self.features[m, :n] = torch.from_numpy(sq.features[s : s + n])
            self.valid[m, :n] = True
            self.omega[m, :n] = torch.from_numpy(sq.omega[s : s + n])
            self.step[m, :n] = torch.from_numpy(sq.step[s : s + n])
            self.q0[m] = torch.from_numpy(sq.q[s])
            self.q[m, :n] = torch.from_numpy(sq.q[s + 1 : s + 1 + n])

    def __len__(self) -> int:
        return len(self.features)

    @property
    def height_prior(self) -> float:
        """Median first-frame head height of the training sequences (the GT-free initial height)."""
        return float(np.median([s.head_height0 for s in self.sequences]))

    def batch(self, step: int, rows: Tensor) -> Batch:
        idx = batch_indices(len(self), self.batch_size, step, self.seed)
        mine = idx[rows]
        tensors = {
            "features": self.features[mine],
            "valid": self.valid[mine],
            "omega": self.omega[mine],
            "step": self.step[mine],
            "q0": self.q0[mine],
            "q": self.q[mine],
        }
        return Batch(tensors, float(self.valid[idx].sum()))

    def loss(self, model: nn.Module, tensors: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        return model.loss_terms(tensors, rng)  # type: ignore[operator]

    def init_model(self, model: nn.Module) -> None:
        feats = np.concatenate([s.features for s in self.sequences])
        model.set_statistics(feats, self.height_prior)  # type: ignore[operator]

    def state(self) -> dict[str, Any]:
        return {"height_prior": self.height_prior}

    def summary(self) -> dict[str, Any]:
        return {
            "sequences": [s.id for s in self.sequences],
            "windows": len(self),
            "frames": int(sum(len(s.q) for s in self.sequences)),
            "excluded_windows": [list(w) for w in self.config.exclude_windows],
        }
