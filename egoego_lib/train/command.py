"""``egoego train``: the CLI entry of the training loop, and the config-keyed run cache notebooks use."""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path
from typing import Annotated, Literal

import tyro

from egoego_lib.atomic import dumps_strict, file_lock
from egoego_lib.errors import UserError, check_writable_dir
from egoego_lib.models import ModelKind, model_preset
from egoego_lib.models.configs import stage2_velocity_weight
from egoego_lib.models.diffusion import diffusion_with_prior
from egoego_lib.models.headnet import headnet_with_encoder
from egoego_lib.paths import OUTPUTS, resolve
from egoego_lib.train.checkpoint import LAST, read_checkpoint
from egoego_lib.train.config import (
    DataConfig,
    GravityDataConfig,
    HeadDataConfig,
    Profile,
    TrainConfig,
    default_config,
    with_overrides,
)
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
    representation: Literal["official", "head_relative"] | None = None,
    headnet_loss: Literal["paper", "release"] | None = None,
    pool: int | None = None,
    encoder: Literal["features", "cnn", "cnn+features"] | None = None,
    prior: Literal["none", "head_only"] | None = None,
) -> TrainConfig:
    """The profile's config with the given overrides (``None`` = keep the profile's value).

    ``data``: clip folders (stage 2, GravityNet) or ARES dataset folders (HeadNet: they replace the
    profile's datasets); ``holdout``: clip names (stage 2, GravityNet) or sequence ids (HeadNet);
    ``stride``: frames between training windows (stage 2) or frame pairs (HeadNet); ``headnet_loss``:
    HeadNet's loss (the paper's L1 terms or the release's squared L2 + quaternion); ``pool``: GravityNet's
    precomputed simulated-SLAM tracks (the full profile's 65,536 take about 1.5 minutes to make on 2 cores);
    ``encoder``: HeadNet's per-pair encoder (hand-made features or a CNN over the dense flow field);
    ``prior``: the head-relative diffusion model's head-only prior (``DiffusionConfig.prior``)."""
    cfg = default_config(model, profile)
    if encoder is not None:
        if model != "headnet":
            raise ValueError(f"--encoder applies to HeadNet, not {model}")
        cfg = replace(cfg, model=headnet_with_encoder(cfg.model, encoder))  # type: ignore[arg-type]
    d = cfg.data
    if headnet_loss is not None:
        if model != "headnet":
            raise ValueError(f"headnet_loss applies to HeadNet, not {model}")
        cfg = replace(cfg, model=replace(cfg.model, loss=headnet_loss))
    if representation is not None and not isinstance(d, DataConfig):
        raise ValueError(f"--representation applies to stage-2 models, not {model}")
    if pool is not None:
        if not isinstance(d, GravityDataConfig):
            raise ValueError(f"--pool applies to GravityNet, not {model}")
        if pool < 1:
            raise ValueError(f"--pool must be >= 1, got {pool}")
        d = replace(d, pool=pool)
    if isinstance(d, HeadDataConfig):
        if data:
            d = replace(d, datasets=(), folders=tuple(str(p) for p in data))
        if holdout:
            d = replace(d, exclude=tuple(holdout))
        if stride is not None:
            d = replace(d, stride=stride)
    elif isinstance(d, GravityDataConfig):
        if data:  # the user's clips replace the profile's data, its real-SLAM datasets included
            d = replace(d, sources=tuple(str(p) for p in data), slam_datasets=())
        if holdout:
            d = replace(d, exclude=tuple(holdout))
        if stride is not None:
            raise ValueError("--stride does not apply to GravityNet (it trains on random crops)")
    else:
        if data:
            d = replace(d, sources=tuple(str(p) for p in data))
        if holdout:
            d = replace(d, exclude=tuple(holdout))
        if stride is not None:
            d = replace(d, windows=replace(d.windows, stride=stride))
        if representation is not None and representation != d.representation:
            d = replace(d, representation=representation)
            v = stage2_velocity_weight(cfg.model) if representation != "official" else 0.0
            cfg = replace(cfg, data=d, model=model_preset(model, _preset(profile), representation, v))
    if prior is not None:
        if model != "diffusion":
            raise ValueError(f"--prior applies to the diffusion model, not {model}")
        cfg = replace(cfg, model=diffusion_with_prior(cfg.model, prior))  # type: ignore[arg-type]
    return with_overrides(
        cfg, data=d, steps=steps, batch_size=batch_size, lr=lr, checkpoint_every=checkpoint_every, seed=seed
    )


def _preset(profile: Profile) -> Literal["paper", "tiny"]:
    return "paper" if profile == "full" else "tiny"


def train_command(
    model: Annotated[
        Literal["diffusion", "avatarposer", "kinpoly_head", "gravitynet", "headnet", "posereg", "kinpoly_of"],
        tyro.conf.Positional,
    ],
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
    representation: Literal["official", "head_relative"] | None = None,
    pool: int | None = None,
    encoder: Literal["features", "cnn", "cnn+features"] | None = None,
    prior: Literal["none", "head_only"] | None = None,
    progress: bool = True,
) -> int:
    """Train a model with the one training loop: a stage-2 model (EgoEgo diffusion or a baseline, head to
    full body) or a stage-1 model (GravityNet: gravity from SLAM poses; HeadNet: head rotation and step
    length from optical flow); resumes if OUT holds a checkpoint of the same config. Runs under
    `torchrun --nproc_per_node N` as DDP.

    Args:
        model: diffusion (EgoEgo), avatarposer (AvatarPoser, head only), kinpoly_head (Kinpoly-Head),
            gravitynet (GravityNet), headnet (HeadNet), or a video baseline (body from optical flow): posereg
            (PoseReg) or kinpoly_of (Kinpoly-OF).
        profile: tiny (small model, minutes on 2 CPU cores, data_tiny) or full (paper sizes and schedule).
        out: Run folder (checkpoint last.pt, config.json, loss.jsonl, git.diff).
        data: Stage 2 and gravitynet: folders of native clips (for gravitynet they replace the profile's real-SLAM
            tracks of ARES-tiny too), DIR:train or DIR:test picks a split of
            DIR/split.json (tiny default: data_tiny:train; full: required). headnet, posereg, kinpoly_of: ARES
            dataset folders (egoego synth output; their train split; tiny default: ARES-tiny's train rooms plus
            8 more rooms).
        holdout: Clip names (headnet, posereg, kinpoly_of: sequence ids) to leave out of training.
        steps: Optimiser steps (profile default if omitted).
        batch_size: Global batch (split over DDP processes).
        lr: Adam learning rate.
        checkpoint_every: Steps between checkpoints.
        stride: Frames (headnet: frame pairs) between training-window starts (stage-2 official 60).
        seed: Seed of initial weights, data order and diffusion noise.
        representation: Stage-2 models: head_relative (every profile's default) or official (the release's
            windows, min-max, no frame-difference loss).
        pool: GravityNet: simulated-SLAM tracks made before training (profile default: tiny 2048, full 65536).
        encoder: HeadNet: per-pair encoder, features (hand-made flow features, the default), cnn (a CNN
            trained end to end over the dense flow field, the paper's learned encoder in small) or
            cnn+features (both).
        prior: diffusion (head-relative): none (the paper's model) or head_only (the same network also
            answers from the head alone, trained as a regressor, and the diffusion draws the residual
            around that answer; not in the paper).
        progress: Show a progress bar.
    """
    try:
        cfg = resolve_config(
            model,
            profile,
            data,
            holdout,
            steps,
            batch_size,
            lr,
            checkpoint_every,
            stride,
            seed,
            representation,
            pool=pool,
            encoder=encoder,
            prior=prior,
        )
    except ValueError as e:  # the options themselves (e.g. --steps 0, --stride for GravityNet)
        raise UserError(f"options: {e}", "fix the option (see egoego train --help)") from None
    check_writable_dir(out)
    result = train(cfg, out, progress=progress)
    d = init_distributed()
    if d.is_main:
        print(
            dumps_strict({"run": str(result.run_dir), "step": result.step, "final_loss": result.final_loss})
        )
    shutdown(d)
    return 0


def run_data_fingerprint(data: DataConfig | GravityDataConfig | HeadDataConfig) -> list:
    """What identifies a run's training data beyond its config: clip files (names, sizes) or the ARES
    datasets' fingerprints; a cached run is retrained when it changes."""
    if isinstance(data, HeadDataConfig):
        from egoego_lib.synth.cache import dataset_key

        return [s.fingerprint() for s in data.datasets] + [dataset_key(resolve(f)) for f in data.folders]
    if isinstance(data, GravityDataConfig):
        return data_fingerprint(DataConfig(sources=data.sources, exclude=data.exclude))
    return data_fingerprint(data)


def cached_run_dir(config: TrainConfig, root: str | Path = RUNS) -> tuple[Path, bool]:
    """Where :func:`cached_run` keeps ``config``'s run (``<model>-<hash of config and data>``) and whether
    a completed run is already there (nothing is trained)."""
    import hashlib

    key = json.dumps({"config": config.key_dict(), "data": run_data_fingerprint(config.data)}, sort_keys=True)
    run_dir = resolve(root) / f"{config.kind}-{hashlib.sha256(key.encode()).hexdigest()[:12]}"
    complete = (run_dir / LAST).exists() and bool(read_checkpoint(run_dir / LAST).get("complete"))
    return run_dir, complete


def cached_run(config: TrainConfig, root: str | Path = RUNS, progress: bool = True) -> Path:
    """The run folder of ``config`` under ``root`` (``<model>-<hash of config and data>``), trained (or
    finished) first if it is missing or incomplete; a completed run is reused as is. Two processes that ask
    for the same run (two notebooks, parallel test workers) train it once: the second waits for the first."""
    run_dir, complete = cached_run_dir(config, root)
    if complete:
        return run_dir
    with file_lock(run_dir.parent / f".{run_dir.name}.lock"):
        run_dir, complete = cached_run_dir(config, root)
        if complete:
            return run_dir
        result: TrainResult = train(config, run_dir, progress=progress)
    return result.run_dir


if __name__ == "__main__":
    raise SystemExit(tyro.cli(train_command))
