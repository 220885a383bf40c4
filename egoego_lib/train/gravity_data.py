"""GravityNet's training data (official ``egoego/data/amass_headpose_dataset.py`` and
``trainer_amass_head_gravity_normal_estimation.py``; ``reference/EGOEGO_OFFICIAL.md`` section 6).

A **pool** of tracks is made once (seeded, identical in every DDP process and on resume): random crops of
``min_poses .. window + 1`` frames from the training clips (never from ``exclude_windows``), the camera
at the eyes (``T_world_cam = T_world_head @ T_head_cam``), half of them from the mirrored clip and half played
backwards (both keep the up direction; not in the release), run through simulated SLAM for SLAM-like drift
and jitter (:func:`egoego_lib.slam.simulate_poses`, gauge off), stored as head rotations
``R_cam @ R_HEAD_CAM^T`` and camera positions (GravityNet's input convention, see
:mod:`egoego_lib.models.gravitynet`). With ``slam_datasets`` (not in the release), ``slam_share`` of the pool
is cropped instead from real pycolmap SLAM of ARES sequences (:func:`slam_tracks`): the tracks GravityNet
meets at test time, with SLAM's own errors. Measured on ARES-tiny (half of the pool from its 16 longest
training sequences, the tiny profile's setting): on the 4 test sequences' real SLAM the median error went
from 17.4 to 10.6 degrees and the mean from 54.2 to 33.5 (level-first-frame prior: 18.2 / 31.8).

Each **batch** draws pool entries by the loop's seeded order and augments them as the release: a uniform
random rotation ``A`` of rotations and frame-0-relative positions, and a random scale of the positions
(uniform in [0.1, 10], official). Target: ``A @ [0, 0, 1]``, the world up in the augmented frame. The
augmentation is drawn for the global batch from (seed, step) and sliced per process, so DDP and resume
see the same batches.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from egoego_lib.conventions import R_HEAD_CAM
from egoego_lib.geometry.rotations import orthonormalize
from egoego_lib.geometry.torch_rotations import quat_to_matrix
from egoego_lib.models import StepRandom
from egoego_lib.motion.clip import MotionClip
from egoego_lib.motion.windows import mirrored
from egoego_lib.render.camera import camera_poses
from egoego_lib.slam.simulated import simulate_poses
from egoego_lib.train.config import DataConfig, GravityDataConfig
from egoego_lib.train.data import batch_indices, source_paths
from egoego_lib.train.task import Batch


def gravity_clips(config: GravityDataConfig) -> list[MotionClip]:
    """The training clips (sources minus ``exclude``)."""
    paths = source_paths(DataConfig(sources=config.sources, exclude=config.exclude))
    return [MotionClip.load(p) for p in paths]


def allowed_runs(clip: MotionClip, windows, min_len: int) -> list[tuple[int, int]]:
    """Maximal runs of frames of ``clip`` outside the excluded ``windows`` that are at least ``min_len`` long."""
    ok = np.ones(clip.num_frames, dtype=bool)
    for name, a, b in windows:
        if name == clip.name:
            ok[max(0, a) : max(0, b)] = False
    runs, start = [], None
    for i, v in enumerate([*ok.tolist(), False]):
        if v and start is None:
            start = i
        elif not v and start is not None:
            if i - start >= min_len:
                runs.append((start, i))
            start = None
    return runs


def slam_tracks(config: GravityDataConfig, progress: bool = False) -> list[tuple[np.ndarray, np.ndarray]]:
    """Head rotations (n, 3, 3) and camera positions (n, 3) of the ``slam_datasets`` sequences through real
    pycolmap SLAM (the shared cache; run where missing), each turned to the world's orientation by the best
    constant rotation onto the true camera orientations and put in metres by the Sim(3) scale: SLAM's own
    rotation and position errors stay, its gauge goes (the batch augmentation draws a new one). Sequences whose SLAM fails are skipped."""
    if not config.slam_datasets:
        return []
    from egoego_lib.progress import tqdm
    from egoego_lib.synth.cache import sequence_slam
    from egoego_lib.train.config import HeadDataConfig
    from egoego_lib.train.head_data import training_rows

    rows = training_rows(
        HeadDataConfig(datasets=config.slam_datasets, exclude_windows=config.exclude_windows)
    )
    rows.sort(key=lambda fr: (-int(fr[1]["frames"]), fr[1]["id"]))
    rows = rows[: config.slam_sequences or None]
    R_cam_head = np.asarray(R_HEAD_CAM, dtype=np.float64).T
    out = []
    for folder, row in tqdm(
        rows, desc="real SLAM tracks", unit="sequence", disable=not progress, leave=False
    ):
        run = sequence_slam(folder, row)
        if run.evaluation is None:
            continue
        res = run.result
        T = res.T_slam_cam[res.segment == res.main_segment.index]
        if len(T) < config.min_poses:
            continue
        # one rotation for both, from the orientations (the positional fit is loose about a straight path)
        fit = run.evaluation.orientation_alignment
        out.append((fit.apply_rotation(T[:, :3, :3]) @ R_cam_head, fit.apply(T[:, :3, 3])))
    return out


def make_pool(
    config: GravityDataConfig,
    window: int,
    seed: int,
    clips: list[MotionClip] | None = None,
    tracks: list[tuple[np.ndarray, np.ndarray]] | None = None,
) -> dict[str, np.ndarray]:
    """``R`` (P, L, 3, 3) head rotations, ``p`` (P, L, 3) camera positions, ``valid`` (P, L), L = window + 1,
    from seeded random crops through simulated SLAM (world frame, no gauge), and ``slam_share`` of them from
    the real SLAM ``tracks`` (:func:`slam_tracks`) when there are any. ``source`` (P,): 0 simulated, 1 real."""
    clips = gravity_clips(config) if clips is None else clips
    tracks = slam_tracks(config) if tracks is None else tracks
    mirrors = [mirrored(c) for c in clips] if config.mirror else clips
    L = window + 1
    lo = min(config.min_poses, L)
    runs = [(k, a, b) for k, c in enumerate(clips) for a, b in allowed_runs(c, config.exclude_windows, lo)]
    if not runs:
        raise ValueError(
            f"no clip has {lo} consecutive frames outside the excluded windows (sources {list(config.sources)})"
        )
    weights = np.array([b - a - lo + 1 for _, a, b in runs], dtype=np.float64)
    rng = np.random.default_rng([seed, 0x6A7])
    R = np.zeros((config.pool, L, 3, 3), np.float32)
    R[:] = np.eye(3, dtype=np.float32)
    p = np.zeros((config.pool, L, 3), np.float32)
    valid = np.zeros((config.pool, L), bool)
    R_cam_head = np.asarray(R_HEAD_CAM, dtype=np.float64).T
    source = np.zeros(config.pool, np.int8)
    n_real = round(config.pool * config.slam_share) if tracks else 0
    real_weights = np.array([max(len(pt) - lo + 1, 1) for _, pt in tracks], dtype=np.float64)
    for k in range(config.pool - n_real, config.pool):  # real SLAM crops (after the simulated ones)
        Rt, pt = tracks[rng.choice(len(tracks), p=real_weights / real_weights.sum())]
        n = int(rng.integers(min(lo, len(pt)), min(L, len(pt)) + 1))
        s = int(rng.integers(0, len(pt) - n + 1))
        Rk, pk = Rt[s : s + n], pt[s : s + n]
        if config.reverse and rng.random() < 0.5:
            Rk, pk = Rk[::-1], pk[::-1]
        R[k, :n] = orthonormalize(Rk)
        p[k, :n] = pk - pk[0]
        valid[k, :n] = True
        source[k] = 1
    for k in range(config.pool - n_real):
        c, a, b = runs[rng.choice(len(runs), p=weights / weights.sum())]
        n = int(rng.integers(lo, min(L, b - a) + 1))
        s = int(rng.integers(a, b - n + 1))
        clip = mirrors[c] if config.mirror and rng.random() < 0.5 else clips[c]
        T = camera_poses(clip.joints[s : s + n], clip.rotations[s : s + n])
        if config.reverse and rng.random() < 0.5:
            T = T[::-1].copy()
        T[:, :3, :3] = orthonormalize(T[:, :3, :3])
        T_slam, _ = simulate_poses(T, config.slam, rng)
        R[k, :n] = T_slam[:, :3, :3] @ R_cam_head
        p[k, :n] = T_slam[:, :3, 3] - T_slam[0, :3, 3]
        valid[k, :n] = True
    return {"R": R, "p": p, "valid": valid, "source": source}


def augment(
    R: Tensor, p: Tensor, config: GravityDataConfig, rng: StepRandom
) -> tuple[Tensor, Tensor, Tensor]:
    """Random rotation + scale (drawn for the global batch, sliced to ``rng.rows``); returns R, p, up target."""
    b = len(R)
    q = rng.randn(4)
    A = quat_to_matrix(q) if config.rotation_augment else torch.eye(3).expand(b, 3, 3)
    u = torch.rand((rng.global_batch,), generator=rng.generator)[rng.rows]
    lo, hi = config.scale_range
    if config.scale_sampling == "uniform":
        scale = lo + (hi - lo) * u
    else:
        scale = torch.exp(np.log(lo) + (np.log(hi) - np.log(lo)) * u)
    R2 = A[:, None] @ R
    p2 = scale[:, None, None] * torch.einsum("bij,btj->bti", A, p)
    up = A[:, :, 2]
    return R2, p2, up


def augmented_examples(
    config: GravityDataConfig, window: int, seed: int, count: int = 3, max_pool: int = 2048
) -> tuple[dict[str, np.ndarray], list[tuple[np.ndarray, np.ndarray]]]:
    """The first ``max_pool`` tracks of the pool (the full profile's 65,536 take 1.5 minutes to make) and
    ``count`` augmented training tracks as GravityNet sees them: (camera positions (n, 3), up vector (3,))
    each, from the batch of step 0 (for figures)."""
    pool = make_pool(replace(config, pool=min(config.pool, max_pool)), window, seed)
    rows = torch.arange(count)
    _, p, up = augment(
        torch.from_numpy(pool["R"][:count]),
        torch.from_numpy(pool["p"][:count]),
        config,
        StepRandom(seed, 0, count, rows),
    )
    n = pool["valid"][:count].sum(1)
    return pool, [(p[k, : n[k]].numpy(), up[k].numpy()) for k in range(count)]


class GravityTask:
    """The :class:`~egoego_lib.train.task.Task` of GravityNet (module docstring)."""

    def __init__(
        self, config: GravityDataConfig, batch_size: int, seed: int, window: int = 120, progress: bool = False
    ) -> None:
        self.config, self.batch_size, self.seed = config, batch_size, seed
        clips = gravity_clips(config)
        self.clip_names = [c.name for c in clips]
        tracks = slam_tracks(config, progress=progress)
        pool = make_pool(config, window, seed, clips, tracks)
        self.R = torch.from_numpy(pool["R"])
        self.p = torch.from_numpy(pool["p"])
        self.valid = torch.from_numpy(pool["valid"])
        self.real_tracks = len(tracks)
        self.real_share = float(pool["source"].mean())

    def __len__(self) -> int:
        return len(self.R)

    def batch(self, step: int, rows: Tensor) -> Batch:
        idx = batch_indices(len(self), self.batch_size, step, self.seed)[rows]
        rng = StepRandom(self.seed + 0x61A7, step, self.batch_size, rows)
        R, p, up = augment(self.R[idx], self.p[idx], self.config, rng)
        return Batch({"R": R, "p": p, "valid": self.valid[idx], "target": up}, float(self.batch_size * 3))

    def loss(self, model: nn.Module, tensors: dict[str, Tensor], rng: StepRandom) -> tuple[Tensor, Tensor]:
        return model.loss_terms(tensors, rng)  # type: ignore[operator]

    def init_model(self, model: nn.Module) -> None:
        return None

    def state(self) -> dict[str, Any]:
        return {}

    def summary(self) -> dict[str, Any]:
        frames = self.valid.sum(1)
        return {
            "clips": self.clip_names,
            "tracks": len(self),
            "frames": int(frames.sum()),
            "excluded_windows": [list(w) for w in self.config.exclude_windows],
            "real_slam_tracks": self.real_tracks,
            "real_slam_share": round(self.real_share, 4),
        }
