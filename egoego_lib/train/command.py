"""``egoego train``: the CLI entry of the training loop, and the config-keyed run cache notebooks use."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Literal

import tyro

from egoego_lib.models import ModelKind
from egoego_lib.paths import OUTPUTS, resolve
from egoego_lib.train.checkpoint import LAST, read_checkpoint
from egoego_lib.train.config import Profile, TrainConfig, default_config, with_overrides
from egoego_lib.train.data import data_fingerprint
from egoego_lib.train.distributed import init_distributed, shutdown
from egoego_lib.train.loop import TrainResult, train

RUNS = OUTPUTS / "runs"
"""Default home of cached runs: ``outputs/runs/<model>-<config hash>``."""


def resolve_config(
    model: ModelKind,
    profile: Profile = "tiny",
    data: list[Path] | None = None,
    holdout: list[str] | None = None,
    steps: int | None = None,
    batch_size: int | None = None,
    lr: float | None = None,
    checkpoint_every: int | None = None,
    stride: int | None = None,
    seed: int | None = None,
) -> TrainConfig:
    """The profile's config with the given overrides (``None`` = keep the profile's value)."""
    cfg = default_config(model, profile)
    d = cfg.data
    if data:
        d = replace(d, sources=tuple(str(p) for p in data))
    if holdout:
        d = replace(d, exclude=tuple(holdout))
    if stride is not None:
        d = replace(d, windows=replace(d.windows, stride=stride))
    return with_overrides(
        cfg, data=d, steps=steps, batch_size=batch_size, lr=lr, checkpoint_every=checkpoint_every, seed=seed
    )


def train_command(
    model: Annotated[Literal["diffusion", "avatarposer", "kinpoly_head"], tyro.conf.Positional],
    *,
    profile: Literal["tiny", "full"] = "tiny",
    out: Path,
    data: list[Path] | None = None,
    holdout: list[str] | None = None,
    steps: int | None = None,
    batch_size: int | None = None,
    lr: float | None = None,
    checkpoint_every: int | None = None,
    stride: int | None = None,
    seed: int | None = None,
    progress: bool = True,
) -> int:
    """Train a stage-2 model (EgoEgo diffusion or a baseline) from head to full body; resumes if OUT holds a
    checkpoint of the same config. Runs under `torchrun --nproc_per_node N` as DDP.

    Args:
        model: diffusion (EgoEgo), avatarposer (AvatarPoser, head only) or kinpoly_head (Kinpoly-Head).
        profile: tiny (small model, minutes on 2 CPU cores, data_tiny) or full (paper sizes and schedule).
        out: Run folder (checkpoint last.pt, config.json, loss.jsonl, git.diff).
        data: Folders of native clips; DIR:train or DIR:test picks a split of DIR/split.json (tiny default:
            data_tiny:train; full: required).
        holdout: Clip names to leave out of training (the held-out evaluation part).
        steps: Optimiser steps (profile default if omitted).
        batch_size: Global batch (split over DDP processes).
        lr: Adam learning rate.
        checkpoint_every: Steps between checkpoints.
        stride: Frames between training-window starts (official 60).
        seed: Seed of initial weights, data order and diffusion noise.
        progress: Show a progress bar.
    """
    cfg = resolve_config(model, profile, data, holdout, steps, batch_size, lr, checkpoint_every, stride, seed)
    result = train(cfg, out, progress=progress)
    d = init_distributed()
    if d.is_main:
        print(json.dumps({"run": str(result.run_dir), "step": result.step, "final_loss": result.final_loss}))
    shutdown(d)
    return 0


def cached_run(config: TrainConfig, root: str | Path = RUNS, progress: bool = True) -> Path:
    """The run folder of ``config`` under ``root`` (``<model>-<hash of config and data>``), trained (or
    finished) first if it is missing or incomplete; a completed run is reused as is."""
    import hashlib

    key = json.dumps({"config": config.to_dict(), "data": data_fingerprint(config.data)}, sort_keys=True)
    run_dir = resolve(root) / f"{config.kind}-{hashlib.sha256(key.encode()).hexdigest()[:12]}"
    if (run_dir / LAST).exists() and read_checkpoint(run_dir / LAST).get("complete"):
        return run_dir
    result: TrainResult = train(config, run_dir, progress=progress)
    return result.run_dir


if __name__ == "__main__":
    raise SystemExit(tyro.cli(train_command))
