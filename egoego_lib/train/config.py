"""Typed configs of a training run and the two profiles (``tiny``: minutes on 2 CPU cores; ``full``: the
official sizes and schedule, for your own data on a GPU or a cluster)."""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field, replace
from typing import Any, Literal

from egoego_lib.models import ModelConfig, ModelKind, from_dict, model_preset, to_dict
from egoego_lib.motion.windows import WindowConfig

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


@dataclass(frozen=True)
class TrainConfig:
    """One training run: model, data, optimisation, EMA, checkpoints. The same loop trains every model."""

    model: ModelConfig
    """Which model and its sizes (the ``kind`` field names it)."""
    data: DataConfig = field(default_factory=DataConfig)
    """Training clips and windows."""
    steps: int = 1000
    """Optimiser steps."""
    batch_size: int = 32
    """Global batch (windows per step, summed over processes under DDP). Official 32 x 2 accumulation."""
    lr: float = 2e-4
    """Adam learning rate (official argparse default 2e-4); no schedule, as the release."""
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

    @property
    def kind(self) -> ModelKind:
        return self.model.kind

    def to_dict(self) -> dict[str, Any]:
        return to_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TrainConfig:
        return from_dict(cls, data, "train config")

    def fingerprint(self) -> str:
        """12 hex digits of the sha256 of the resolved config (cache key of the run's artifacts)."""
        text = json.dumps(self.to_dict(), sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:12]


def default_config(kind: ModelKind, profile: Profile) -> TrainConfig:
    """The profile's config of a model. ``tiny`` trains on ``data_tiny``'s train split in about a minute
    per model on 2 CPU cores; ``full`` uses the paper sizes and the official optimisation (data to be given).
    """
    if profile == "full":
        return TrainConfig(
            model=model_preset(kind, "paper"),
            data=DataConfig(sources=()),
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
    steps = {"diffusion": 1000, "avatarposer": 400, "kinpoly_head": 400}[kind]
    lr = {"diffusion": 2e-3, "avatarposer": 2e-3, "kinpoly_head": 1e-3}[kind]
    return TrainConfig(
        model=model_preset(kind, "tiny"),
        data=DataConfig(sources=("data_tiny:train",), windows=WindowConfig(stride=30), mirror=True),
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


def with_overrides(config: TrainConfig, **changes: Any) -> TrainConfig:
    """``config`` with the given top-level fields replaced (``None`` values are ignored)."""
    return replace(config, **{k: v for k, v in changes.items() if v is not None})


__all__ = ["DataConfig", "Profile", "TrainConfig", "default_config", "with_overrides"]
