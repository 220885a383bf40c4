"""One training loop for every model: stage 2 (diffusion, AvatarPoser-head, Kinpoly-Head) and stage 1
(GravityNet, HeadNet). What differs between models is their :class:`~egoego_lib.train.task.Task` (data
and loss); everything else (optimiser, EMA, checkpoints, resume, DDP, logging) is this loop.

* Deterministic: the batch of step s depends only on (seed, s) (:func:`~egoego_lib.train.data.batch_indices`)
  and so does the per-step randomness (:class:`~egoego_lib.models.StepRandom`: diffusion noise,
  augmentation); weights, EMA, optimiser, loss curve and RNG states are checkpointed, so a run killed
  (even with SIGKILL) and restarted with the same command resumes from its last checkpoint and ends where
  an uninterrupted run ends.
* Scale-out: under ``torchrun --nproc_per_node N`` every process takes 1/N of each global batch and
  DDP averages the gradients; the loss is normalised by the global batch's count (``Batch.global_count``),
  so N processes compute the gradient of the same global loss as one process would.
* Outputs in the run folder: ``last.pt`` (atomic), ``config.json``, ``git.diff``, ``loss.jsonl``.
"""

from __future__ import annotations

import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import torch
from torch import nn
from torch.nn.parallel import DistributedDataParallel

from egoego_lib.atomic import dumps_strict
from egoego_lib.models import StepRandom, build_model, num_parameters
from egoego_lib.paths import resolve
from egoego_lib.progress import tqdm
from egoego_lib.train.checkpoint import (
    FORMAT,
    LAST,
    CheckpointError,
    atomic_save,
    atomic_write_text,
    load_state_strict,
    read_checkpoint,
    rng_state,
    set_rng_state,
    write_run_json,
)
from egoego_lib.train.config import LR_DECAY_FLOOR, TrainConfig
from egoego_lib.train.distributed import Dist, all_reduce_sum, barrier, device_for, init_distributed
from egoego_lib.train.ema import EMA
from egoego_lib.train.provenance import git_diff, provenance
from egoego_lib.train.task import Task, make_task


@dataclass(frozen=True)
class TrainResult:
    run_dir: Path
    step: int
    """Optimiser steps done (== config.steps when finished)."""
    history: list[dict[str, float]]
    """Loss curve: ``{"step", "loss", "seconds"}`` per ``log_every`` steps."""
    resumed_from: int
    """Step the run resumed from (0 = fresh start)."""
    seconds: float
    """Wall time of this invocation."""

    @property
    def final_loss(self) -> float:
        return self.history[-1]["loss"] if self.history else math.nan


def _same_run(saved: dict, config: TrainConfig) -> list[str]:
    """Top-level config fields that differ (``steps`` may grow: that extends a run). The saved config is
    read through ``TrainConfig`` first, so fields added since it was written compare at their defaults."""
    try:
        saved = TrainConfig.from_dict(saved).to_dict()
    except ValueError as e:
        raise CheckpointError(f"the checkpoint's config cannot be read: {e}") from e
    now = config.to_dict()
    return sorted(k for k in set(saved) | set(now) if k != "steps" and saved.get(k) != now.get(k))


CHECKPOINT_SECONDS = 60.0
"""Also checkpoint when this much wall time has passed since the last checkpoint (a kill in the first
minutes of a tiny run, whose step interval is 250, then loses at most a minute). Resuming is exact, so
when checkpoints happen does not change the result; that is why this is not part of the run's config."""


def train(
    config: TrainConfig,
    out: str | Path,
    progress: bool = True,
    stop_after: int | None = None,
    checkpoint_seconds: float | None = CHECKPOINT_SECONDS,
) -> TrainResult:
    """Train (or resume) the run in folder ``out``.

    Args:
        config: the run's resolved config.
        out: run folder; if it holds a ``last.pt`` of the same config, training resumes from it.
        progress: show a tqdm bar (main process only).
        stop_after: stop after this many steps of this invocation (simulates an interruption in tests).
        checkpoint_seconds: also checkpoint after this much wall time since the last one (None: by steps
            only, every ``config.checkpoint_every``).
    """
    t_start = time.perf_counter()
    d = init_distributed()
    run_dir = resolve(out)
    if config.batch_size % d.world_size:
        raise ValueError(f"batch_size {config.batch_size} is not divisible by the {d.world_size} processes")
    torch.manual_seed(config.seed)  # identical initial weights in every process

    ckpt = None
    if (run_dir / LAST).exists():
        ckpt = read_checkpoint(run_dir / LAST)
        diff = _same_run(ckpt["config"], config)
        if diff:
            raise CheckpointError(
                f"{run_dir / LAST}: belongs to a run with a different config (fields {diff}); "
                "use another --out folder or delete the old run"
            )

    task = make_task(config, ckpt["task_state"] if ckpt else None, progress=progress and d.is_main)
    device = device_for(d, config.device)
    model = build_model(config.model)
    if ckpt is None:
        task.init_model(model)  # data-dependent buffers (feature statistics); a resume loads them
    model = model.to(device)
    ema = EMA(model, config.ema_beta, config.ema_update_every, config.ema_update_after)
    opt = torch.optim.Adam(model.parameters(), lr=config.lr)
    history: list[dict[str, float]] = []
    start = 0
    if ckpt is not None:
        load_state_strict(model, ckpt["model"], f"{ckpt['path']} [model]")  # copies onto model's device
        load_state_strict(ema.model, ckpt["ema"], f"{ckpt['path']} [ema]")
        opt.load_state_dict(ckpt["optimizer"])
        history = list(ckpt["history"])
        start = int(ckpt["step"])
        set_rng_state(ckpt["rng"])
        if d.is_main:
            print(f"Resumed from step {start} of {config.steps} ({ckpt['path']})", file=sys.stderr)
    torch.manual_seed(config.seed * 7919 + d.rank + start)  # dropout streams differ per process / segment
    prov = ckpt["provenance"] if ckpt else provenance(config.seed, d.world_size)
    if d.is_main:
        run_dir.mkdir(parents=True, exist_ok=True)
        if ckpt is None:
            write_run_json(run_dir, config, task.state(), prov)
            atomic_write_text(run_dir / "git.diff", git_diff())
        atomic_write_text(run_dir / "loss.jsonl", "".join(dumps_strict(h) + "\n" for h in history))

    net: nn.Module = _LossTerms(model, task)
    if d.enabled:
        net = DistributedDataParallel(net, device_ids=[device.index] if device.type == "cuda" else None)
    end = config.steps if stop_after is None else min(config.steps, start + stop_after)
    bar = tqdm(
        total=config.steps,
        initial=start,
        disable=not (progress and d.is_main),
        desc=f"train {config.kind} ({num_parameters(model) / 1e6:.2f} M params)",
        dynamic_ncols=True,
    )
    # (loss sum, element count) since the last loss-curve point; checkpointed so a resume logs the same curve
    interval_sum = torch.zeros(2, dtype=torch.float64)
    if ckpt is not None and d.is_main:  # the checkpoint holds the interval summed over processes
        interval_sum += torch.tensor(ckpt["log_interval"], dtype=torch.float64)
    elapsed = history[-1]["seconds"] if history else 0.0
    t_seg = time.perf_counter()
    t_saved = t_seg
    model.train()
    for step in range(start, end):
        loss_sum = _train_step(net, opt, task, config, d, step)
        ema.update(model, step)
        interval_sum += loss_sum
        done = step + 1
        if done % config.log_every == 0 or done == config.steps:
            total = all_reduce_sum(interval_sum, d)
            point = {
                "step": done,
                "loss": float(total[0] / max(total[1], 1.0)),
                "seconds": round(elapsed + time.perf_counter() - t_seg, 3),
            }
            history.append(point)
            interval_sum = torch.zeros(2, dtype=torch.float64)
            bar.set_postfix(loss=f"{point['loss']:.4f}")
            if d.is_main:
                with (run_dir / "loss.jsonl").open("a") as f:
                    f.write(dumps_strict(point) + "\n")
        bar.update(1)
        if (
            done % config.checkpoint_every == 0
            or done == end
            or _time_to_save(t_saved, checkpoint_seconds, d)
        ):
            t_saved = time.perf_counter()
            pending = all_reduce_sum(interval_sum, d)  # collective: every process takes part
            if d.is_main:
                _save(run_dir, model, ema, opt, done, config, task, prov, history, pending)
    bar.close()
    barrier(d)
    return TrainResult(run_dir, end, history, start, time.perf_counter() - t_start)


def _time_to_save(t_saved: float, seconds: float | None, d) -> bool:
    """Whether ``seconds`` of wall time passed since the last checkpoint; under DDP every process takes
    rank 0's answer (the checkpoint's all-reduce is a collective)."""
    if seconds is None:
        return False
    due = time.perf_counter() - t_saved >= seconds
    if not d.enabled:
        return due
    flag = torch.tensor([1.0 if (due and d.is_main) else 0.0], dtype=torch.float64)
    return bool(all_reduce_sum(flag, d)[0] > 0)


def learning_rate(config: TrainConfig, step: int) -> float:
    """The learning rate of optimiser step ``step`` (0-based) under ``config.lr_decay``."""
    if config.lr_decay == "none":
        return config.lr
    progress = step / max(config.steps - 1, 1)
    share = LR_DECAY_FLOOR + (1.0 - LR_DECAY_FLOOR) * 0.5 * (1.0 + math.cos(math.pi * progress))
    return config.lr * share


class _LossTerms(nn.Module):
    """The task's loss of the model as ``forward``: DDP synchronises gradients only for calls through it."""

    def __init__(self, model: nn.Module, task: Task) -> None:
        super().__init__()
        self.model = model
        self.task = task

    def forward(self, tensors: dict[str, torch.Tensor], rng: StepRandom) -> tuple[torch.Tensor, torch.Tensor]:
        return self.task.loss(self.model, tensors, rng)


def _train_step(
    net: nn.Module, opt: torch.optim.Optimizer, task: Task, config: TrainConfig, d: Dist, step: int
):
    """One optimiser step on this process's share of the global batch; returns (loss sum, count) of the
    share, for the loss curve."""
    lr = learning_rate(config, step)
    for group in opt.param_groups:
        group["lr"] = lr
    rows = torch.arange(d.rank, config.batch_size, d.world_size)
    device = next(net.parameters()).device
    batch = task.batch(step, rows)
    tensors = {k: v.to(device) for k, v in batch.tensors.items()}
    rng = StepRandom(config.seed, step, config.batch_size, rows)
    with torch.autocast(device.type, dtype=torch.bfloat16, enabled=config.bf16):
        total, count = net(tensors, rng)  # through DDP's forward, so its backward hooks all-reduce gradients
    # DDP averages gradients over processes: scale so that the average is d(global sum)/d(theta) / count.
    loss = total.float() * d.world_size / batch.global_count
    opt.zero_grad(set_to_none=True)
    loss.backward()
    grads_ok = all(p.grad is None or torch.isfinite(p.grad).all() for p in net.parameters())
    if grads_ok:  # the release skips batches whose loss or gradients are not finite
        if config.grad_clip is not None:
            torch.nn.utils.clip_grad_norm_(net.parameters(), config.grad_clip)
        opt.step()
    return torch.tensor([float(total.detach()), float(count)], dtype=torch.float64)


def _save(
    run_dir: Path,
    model: nn.Module,
    ema: EMA,
    opt: torch.optim.Optimizer,
    step: int,
    config: TrainConfig,
    task: Task,
    prov: dict,
    history: list,
    log_interval: torch.Tensor,
) -> None:
    atomic_save(
        {
            "format": FORMAT,
            "step": step,
            "complete": step >= config.steps,
            "config": config.to_dict(),
            "model": model.state_dict(),
            "ema": ema.state_dict(),
            "optimizer": opt.state_dict(),
            "task_state": task.state(),
            **({"normalizer": task.state()["normalizer"]} if "normalizer" in task.state() else {}),
            "provenance": prov,
            "history": history,
            "log_interval": log_interval.tolist(),
            "rng": rng_state(),
            "data": task.summary(),
        },
        run_dir / LAST,
    )
