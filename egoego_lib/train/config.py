"""Typed configs of a training run and the two profiles (``tiny``: minutes on 2 CPU cores; ``full``: the
official sizes and schedule, for your own data on a GPU or a cluster).

The data config depends on the model: stage-2 models train on clip windows (:class:`DataConfig`),
GravityNet on simulated-SLAM head tracks of clips (:class:`GravityDataConfig`), HeadNet and the video
baselines (PoseReg, Kinpoly-OF) on ARES sequences (:class:`HeadDataConfig`). :meth:`TrainConfig.from_dict` reads the data config that the model kind names.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from egoego_lib.models import ModelConfig, ModelKind, from_dict, model_preset, to_dict
from egoego_lib.models.configs import STAGE2_COND_DIMS, stage2_cond_dims
from egoego_lib.motion.windows import Representation, WindowConfig
from egoego_lib.slam.simulated import SimulatedSlamConfig
from egoego_lib.synth.cache import AresSpec, plan_windows
from egoego_lib.synth.config import SynthConfig

Profile = Literal["tiny", "full"]


@dataclass(frozen=True)
class DataConfig:
    """Which clips a run trains on and how they are cut."""

    sources: tuple[str, ...] = ("data_tiny:train",)
    """Folders of native clips (repo-relative or absolute). ``DIR:train`` / ``DIR:test`` take that split
    of ``DIR/split.json``; a bare ``DIR`` takes every clip."""
    exclude: tuple[str, ...] = ()
    """Clip names (file stems) left out of training: the held-out part. Each must exist in a source."""
    windows: WindowConfig = field(default_factory=WindowConfig)
    """Window length, stride and the shortest tail kept (official 120 / 60 / 30)."""
    mirror: bool = False
    """Also train on every clip mirrored left/right (an augmentation the release does not use)."""
    representation: Representation = "official"
    """How windows are written: ``official`` (the release: first-head-pose canonical frame, min-max to
    [-1, 1], the head as 9 of the 198 dims) or ``head_relative`` (this workbook's default in every
    profile: the body relative to the head at each frame, a separate 15-d head condition, z-scored;
    :mod:`egoego_lib.body.head_relative`). The field's default is ``official`` so that configs written
    before it existed keep their meaning."""
    speeds: tuple[float, ...] = ()
    """Also train on every clip (and mirrored copy) played at these speeds (time resampling, e.g. 0.8 and
    1.25; not in the release)."""
    yaw_augment: bool = False
    """Turn every clip copy by a seeded random yaw before windowing. Both representations remove the yaw
    (each window is written in its first head pose's heading), so this only checks that invariance on
    real data; it costs nothing and is on in the profiles."""


ClipWindow = tuple[str, int, int]
"""(clip name, first frame, one past the last frame): a piece of a clip kept out of training."""


@dataclass(frozen=True)
class GravityDataConfig:
    """GravityNet's training tracks: head trajectories of clips through simulated SLAM, augmented."""

    sources: tuple[str, ...] = ("data_tiny:train",)
    """Folders of native clips, as :class:`DataConfig` (``DIR:train`` takes a split)."""
    exclude: tuple[str, ...] = ()
    """Clip names left out entirely."""
    exclude_windows: tuple[ClipWindow, ...] = ()
    """Frame ranges of clips never cropped from (e.g. the motions of the ARES test sequences)."""
    min_poses: int = 31
    """Shortest random crop (poses); crops are uniform in [min_poses, window + 1] (ARES: 70-140 frames)."""
    pool: int = 2048
    """Simulated-SLAM tracks precomputed (seeded); batches draw from them with a fresh augmentation."""
    slam: SimulatedSlamConfig = field(
        default_factory=lambda: SimulatedSlamConfig(
            scale_range=(1.0, 1.0), random_rotation=False, translation_std=0.0
        )
    )
    """Noise and drift of the simulated SLAM (its own gauge off: the augmentation below is the gauge)."""
    rotation_augment: bool = True
    """Uniform random rotation of every track (official pytorch3d ``random_rotation``)."""
    scale_range: tuple[float, float] = (0.1, 10.0)
    """Random scale of the translations (official uniform in [0.1, 10])."""
    scale_sampling: Literal["uniform", "log_uniform"] = "uniform"
    """How the scale is drawn (official: uniform)."""
    mirror: bool = True
    """Half of the crops come from the left-right mirrored clip (not in the release: up is unchanged)."""
    reverse: bool = True
    """Half of the crops are played backwards (not in the release: kinematics keep the same up)."""
    slam_datasets: tuple[AresSpec, ...] = ()
    """ARES datasets whose sequences go through real SLAM (pycolmap's defaults, the shared SLAM cache):
    their tracks, turned to the world's up by the Sim(3) fit to the ground truth and put in metres, make
    ``slam_share`` of the pool (the tracks GravityNet meets at test time; not in the release). Sequences
    from ``exclude_windows`` are left out."""
    slam_share: float = 0.5
    """Share of the pool cropped from the real SLAM tracks (when ``slam_datasets`` is given)."""
    slam_sequences: int = 0
    """The longest this many sequences of ``slam_datasets`` (0 = all): SLAM on first use costs ~7 s each."""


@dataclass(frozen=True)
class HeadDataConfig:
    """HeadNet's training sequences: ARES datasets (built in the shared cache from their specs, or folders)."""

    datasets: tuple[AresSpec, ...] = ()
    """Datasets by how to make them (motions + SynthConfig + split); built on first use."""
    folders: tuple[str, ...] = ()
    """Existing ARES dataset folders (``egoego synth`` output); their ``split`` sequences are used."""
    split: Literal["train", "test", "all"] = "train"
    """Split of the ``folders`` datasets."""
    exclude: tuple[str, ...] = ()
    """Sequence ids left out."""
    exclude_windows: tuple[ClipWindow, ...] = ()
    """Sequences whose source frames overlap one of these clip ranges are left out (no test motion in
    training, also when a window was rendered in several scenes)."""
    stride: int = 10
    """Frame pairs between training-window starts (windows of the model's ``window`` pairs)."""


DATA_CONFIGS: dict[str, type] = {
    "gravitynet": GravityDataConfig,
    "headnet": HeadDataConfig,
    "posereg": HeadDataConfig,
    "kinpoly_of": HeadDataConfig,
}
"""Data config class by model kind (stage-2 models: :class:`DataConfig`)."""

STAGE1_EVAL = AresSpec("data_tiny/clips", SynthConfig(seed=0, scenes=4, skip_short=True), "test")
"""ARES-tiny, the stage-1 evaluation set: data_tiny in 4 procedural rooms, test = the unseen room
(the same dataset notebooks 10 and 20 make, shared through the cache)."""
STAGE1_TRAIN_EXTRA = AresSpec(
    "data_tiny/clips",
    SynthConfig(seed=1, scenes=8, copies=2, test_fraction=0.0, skip_short=True, depth=False),
    "train",
)
"""More HeadNet training sequences for the tiny profile: every data_tiny window in 2 of 8 other rooms."""


LR_DECAY_FLOOR = 0.05
"""Where ``lr_decay="cosine"`` ends, as a share of ``TrainConfig.lr``."""
KEYED_ONLY_OFF_DEFAULT: dict[str, Any] = {"lr_decay": "none", "model.denoiser.context": 0}
"""Train-config fields (dotted paths into nested configs) that enter a run's cache key only when they
differ from these values."""


@dataclass(frozen=True)
class TrainConfig:
    """One training run: model, data, optimisation, EMA, checkpoints. The same loop trains every model."""

    model: ModelConfig
    """Which model and its sizes (the ``kind`` field names it)."""
    data: DataConfig | GravityDataConfig | HeadDataConfig = field(default_factory=DataConfig)
    """Training data: clip windows (stage 2), simulated-SLAM tracks (GravityNet), ARES sequences (HeadNet)."""
    steps: int = 1000
    """Optimiser steps."""
    batch_size: int = 32
    """Global batch (windows per step, summed over processes under DDP). Official 32 x 2 accumulation."""
    lr: float = 2e-4
    """Adam learning rate (official argparse default 2e-4)."""
    lr_decay: Literal["none", "cosine"] = "none"
    """Learning-rate schedule: constant (the release) or a cosine decay from ``lr`` at step 0 to
    :data:`LR_DECAY_FLOOR` x ``lr`` at the last step (a function of the step, so a resume is exact;
    growing ``steps`` to extend a run stretches the rest of the schedule). Measured with the stage-2
    benchmark's recipe (6000 steps, lr 2e-3, CMU subjects 05/06/08 held out, first 120 frames): it
    lowers the training loss (mean over the last 500 steps: diffusion 0.195 against 0.247,
    AvatarPoser-head 0.267 against 0.313) but not the held-out error (MPJPE: diffusion 133.1 against
    133.9 mm, AvatarPoser-head 126.4 against 121.9), and on the tiny profile it is worse for all three
    (data_tiny test: diffusion 236.9 / AvatarPoser 210.5 / Kinpoly-Head 214.2 against 216.4 / 207.8 /
    202.1 mm): these models are limited by what generalizes from little data, not by optimisation. Off in
    every profile."""
    grad_clip: float | None = None
    """Clip the gradient norm to this (None: no clipping, as the release)."""
    ema_beta: float = 0.995
    """EMA decay (official 0.995, ema-pytorch)."""
    ema_update_every: int = 10
    """Steps between EMA updates (official 10)."""
    ema_update_after: int = 100
    """Before this step the EMA copies the weights (ema-pytorch ``update_after_step``)."""
    checkpoint_every: int = 250
    """Steps between checkpoints (``last.pt``, written atomically); one is always written at the end."""
    log_every: int = 10
    """Steps between loss-curve points (mean training loss over the interval)."""
    seed: int = 0
    """Seeds the data order, the diffusion noise (per step, see ``StepRandom``) and the initial weights."""
    bf16: bool = False
    """bf16 autocast for the forward pass (losses stay fp32). Helps large models on AMX CPUs."""
    device: Literal["auto", "cpu", "cuda"] = "auto"
    """Where to train: ``auto`` = the GPU of this process's local rank if there is one, else the CPU."""
    profile: Literal["tiny", "full", "custom"] = "custom"
    """Which profile the config came from (recorded in metrics JSON)."""

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1 or self.checkpoint_every < 1 or self.log_every < 1:
            raise ValueError(f"steps, batch_size, checkpoint_every and log_every must be >= 1: {self}")
        if self.lr_decay not in ("none", "cosine"):
            raise ValueError(f"lr_decay must be 'none' or 'cosine', got {self.lr_decay!r}")
        if isinstance(self.data, DataConfig):
            want = STAGE2_COND_DIMS[self.data.representation]
            got = stage2_cond_dims(self.model)
            if got is not None and got != want:
                raise ValueError(
                    f"the {self.model.kind} model is built for a {got}-d condition but the data is "
                    f"{self.data.representation!r} ({want}-d): build it with model_preset(..., "
                    f"representation={self.data.representation!r})"
                )

    @property
    def kind(self) -> ModelKind:
        return self.model.kind

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        data = dict(data)
        kind = data.get("model", {}).get("kind") if isinstance(data.get("model"), dict) else None
        if isinstance(data.get("data"), dict):
            data["data"] = from_dict(
                DATA_CONFIGS.get(str(kind), DataConfig), data["data"], "train config.data"
            )
        return from_dict(cls, data, "train config")

    def key_dict(self) -> dict[str, Any]:
        """:meth:`to_dict` without the fields added after runs were cached (:data:`KEYED_ONLY_OFF_DEFAULT`)
        while they hold their defaults, so that adding such a field leaves every cached run's key as it was."""

        def drop(d: dict[str, Any], prefix: str) -> dict[str, Any]:
            out = {}
            for k, v in d.items():
                path = prefix + k
                if path in KEYED_ONLY_OFF_DEFAULT and v == KEYED_ONLY_OFF_DEFAULT[path]:
                    continue
                out[k] = drop(v, path + ".") if isinstance(v, dict) else v
            return out

        return drop(self.to_dict(), "")

    def fingerprint(self) -> str:
        """12 hex digits of the sha256 of the resolved config (cache key of the run's artifacts)."""
        text = json.dumps(self.key_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


STAGE2_AUGMENT: dict[str, Any] = {
    "representation": "head_relative",
    "mirror": True,
    "speeds": (0.8, 1.25),
    "yaw_augment": True,
}
"""The stage-2 data of every profile and every stage-2 model alike: the head-relative representation,
left/right mirroring, speeds 0.8x and 1.25x (so 6 copies of each clip), random yaw."""
STAGE2_VELOCITY_WEIGHT = 1.0
"""Every stage-2 model's weight of the loss on frame-to-frame differences in the profiles (not in the
release, which has 0)."""


def default_config(kind: ModelKind, profile: Profile) -> TrainConfig:
    """The profile's config of a model. ``tiny`` trains on ``data_tiny``'s train split in about a minute
    per model on 2 CPU cores; ``full`` uses the paper sizes and the official optimisation (data to be given).
    """
    if kind in ("posereg", "kinpoly_of"):
        return _video_config(kind, profile)
    if kind in DATA_CONFIGS:
        return _stage1_config(kind, profile)
    if profile == "full":
        return TrainConfig(
            model=model_preset(kind, "paper", STAGE2_AUGMENT["representation"], STAGE2_VELOCITY_WEIGHT),
            data=DataConfig(sources=(), **STAGE2_AUGMENT),
            steps=800_000,
            batch_size=64,
            lr=2e-4,
            ema_beta=0.995,
            ema_update_every=10,
            checkpoint_every=20_000,
            log_every=100,
            profile="full",
        )
    # Tuned for wall time on 2 cores: small batches and many steps beat large batches at equal time.
    steps = 1000  # every stage-2 model alike (a fair comparison: same data, augmentation, steps)
    lr = {"diffusion": 2e-3, "avatarposer": 2e-3, "kinpoly_head": 1e-3}[kind]
    return TrainConfig(
        model=model_preset(kind, "tiny", STAGE2_AUGMENT["representation"], STAGE2_VELOCITY_WEIGHT),
        data=DataConfig(sources=("data_tiny:train",), windows=WindowConfig(stride=30), **STAGE2_AUGMENT),
        steps=steps,
        batch_size=8,
        lr=lr,
        ema_beta=0.99,
        ema_update_every=1,
        ema_update_after=100,
        checkpoint_every=250,
        log_every=10,
        profile="tiny",
    )


def _full_adam_config(
    kind: ModelKind, data: GravityDataConfig | HeadDataConfig, steps: int, batch_size: int
) -> TrainConfig:
    """The full profile of the stage-1 models and the video baselines: paper preset, Adam 1e-4 with
    gradient clipping 1.0, EMA 0.995 every 10 steps."""
    return TrainConfig(
        model=model_preset(kind, "paper"),
        data=data,
        steps=steps,
        batch_size=batch_size,
        lr=1e-4,
        grad_clip=1.0,
        ema_beta=0.995,
        ema_update_every=10,
        checkpoint_every=5_000,
        log_every=100,
        profile="full",
    )


def _stage1_config(kind: ModelKind, profile: Profile) -> TrainConfig:
    """GravityNet / HeadNet. Tiny: the test motions of ARES-tiny never enter training (their clip windows
    are excluded); AdamW-like settings of the release are approximated by Adam with gradient clipping 1.0."""
    if profile == "full":
        data: GravityDataConfig | HeadDataConfig = (
            GravityDataConfig(sources=(), pool=65_536, min_poses=61)
            if kind == "gravitynet"
            else HeadDataConfig()
        )
        big = kind == "gravitynet"
        return _full_adam_config(kind, data, 200_000 if big else 100_000, 64 if big else 8)
    if kind == "gravitynet":
        # half of the pool from real SLAM of ARES-tiny's 16 longest training sequences (issue 19, item 3):
        # on the test sequences' real SLAM the median error went from 17.4 to 10.6 degrees (prior 18.2);
        # on today's realistic renders it is 14.4 (prior 18.6; 8 training-room sequences of test motions:
        # 21.8, prior 16.1). Measured and not kept (same two sets, median of the release's first-window
        # read): 2400 steps 16.4 / 11.3; every training sequence in the real pool 23.5 / 33.0; the
        # benchmark's CMU corpus added to the simulated tracks 16.7 / 14.5, and with 2400 steps 17.6 / 21.0.
        # Four test sequences swing by several degrees between such retrains.
        data = GravityDataConfig(
            exclude_windows=plan_windows(STAGE1_EVAL.motions, STAGE1_EVAL.config, "test"),
            slam_datasets=ares_tiny_train().datasets,
            slam_share=0.5,
            slam_sequences=16,
        )
        steps, batch, lr = 800, 32, 1e-3
    else:
        data = ares_tiny_train()
        steps, batch, lr = 1200, 16, 1e-3
    return TrainConfig(
        model=model_preset(kind, "tiny"),
        data=data,
        steps=steps,
        batch_size=batch,
        lr=lr,
        grad_clip=1.0,
        ema_beta=0.99,
        ema_update_every=1,
        ema_update_after=200,
        checkpoint_every=500,
        log_every=25,
        profile="tiny",
    )


def ares_tiny_train() -> HeadDataConfig:
    """The tiny profile's ARES training sequences (HeadNet's and the video baselines'): ARES-tiny's train
    rooms plus :data:`STAGE1_TRAIN_EXTRA`, minus every sequence showing a motion window of ARES-tiny's
    test rooms."""
    held_out = plan_windows(STAGE1_EVAL.motions, STAGE1_EVAL.config, "test")
    return HeadDataConfig(
        datasets=(replace(STAGE1_EVAL, split="train"), STAGE1_TRAIN_EXTRA), exclude_windows=held_out
    )


def ares_tiny_test_clips() -> tuple[str, ...]:
    """The source clips of ARES-tiny's test sequences: every motion the unseen room shows (by clip name)."""
    return tuple(sorted({w[0] for w in plan_windows(STAGE1_EVAL.motions, STAGE1_EVAL.config, "test")}))


def video_stage2_config(
    profile: Profile = "tiny", representation: Literal["head_relative", "official"] | None = None
) -> TrainConfig:
    """The stage-2 diffusion model behind Tables 1 and 5 (end to end from ARES video): the profile's
    diffusion config with every source clip of ARES-tiny's test sequences held out whole, so stage 2 never
    saw a test motion (HeadNet, PoseReg and Kinpoly-OF hold out the same motions' windows; Table 3's models
    are evaluated on data_tiny's test split, which they never train on). ``full``: the profile's config
    unchanged (give the run that matches your ARES test set). ``representation``: ``official`` for the
    release's end to end (``egoego evaluate pipeline --stage2 release``); None keeps the profile's."""
    from egoego_lib.train.command import resolve_config
    from egoego_lib.train.data import source_paths

    base = resolve_config("diffusion", profile, representation=representation)
    if profile != "tiny":
        return base
    trained = {p.stem for p in source_paths(base.data)}
    held = sorted((set(ares_tiny_test_clips()) & trained) | set(base.data.exclude))
    return replace(base, data=replace(base.data, exclude=tuple(held)))


def _video_config(kind: ModelKind, profile: Profile) -> TrainConfig:
    """PoseReg / Kinpoly-OF: trained on exactly HeadNet's ARES sequences (tiny: :func:`ares_tiny_train`);
    Adam with gradient clipping 1.0 as the stage-1 models."""
    if profile == "full":
        return _full_adam_config(kind, HeadDataConfig(), 100_000, 32)
    steps = {"posereg": 2000, "kinpoly_of": 1200}[kind]
    return TrainConfig(
        model=model_preset(kind, "tiny"),
        data=ares_tiny_train(),
        steps=steps,
        batch_size=16,
        lr=1e-3,
        grad_clip=1.0,
        ema_beta=0.99,
        ema_update_every=1,
        ema_update_after=100,
        checkpoint_every=200,
        log_every=20,
        profile="tiny",
    )


def with_overrides(config: TrainConfig, **changes: Any) -> TrainConfig:
    """``config`` with the given top-level fields replaced (``None`` values are ignored)."""
    return replace(config, **{k: v for k, v in changes.items() if v is not None})


__all__ = [
    "DATA_CONFIGS",
    "STAGE1_EVAL",
    "STAGE1_TRAIN_EXTRA",
    "DataConfig",
    "GravityDataConfig",
    "HeadDataConfig",
    "Profile",
    "TrainConfig",
    "ares_tiny_test_clips",
    "ares_tiny_train",
    "default_config",
    "video_stage2_config",
    "with_overrides",
]
