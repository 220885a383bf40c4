"""Checkpoints that carry everything needed to resume or to use a run: weights, EMA weights, optimiser,
step, loss curve, the resolved config, the task state (the stage-2 normalizer, ...), provenance and RNG
states. One format for every model of the training loop (stage 2, GravityNet, HeadNet).

Writes are atomic (temporary file in the same folder, fsync, ``os.replace``), so a run killed at any
moment leaves either the previous checkpoint or the new one, never half a file. Loading is strict: a
state dict that does not match the model named by the config raises an error listing the missing and
unexpected keys.
"""

from __future__ import annotations

import json
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from egoego_lib.body.head_relative import ZScoreNormalizer
from egoego_lib.body.representation import MinMaxNormalizer
from egoego_lib.models import build_model
from egoego_lib.paths import resolve
from egoego_lib.train.config import TrainConfig

FORMAT = "egoego_lib.checkpoint/2"
"""Written since the loop trains every model (adds ``task_state``)."""
READ_FORMATS = (FORMAT, "egoego_lib.stage2-checkpoint/1")
"""Formats :func:`read_checkpoint` accepts (version 1: stage-2 runs, with only ``normalizer``)."""
LAST = "last.pt"


class CheckpointError(RuntimeError):
    """A checkpoint is missing, unreadable or does not match its model; the message says which and why."""


def atomic_save(obj: Any, path: Path) -> Path:
    """``torch.save`` to a temporary file next to ``path``, fsync, then rename over ``path``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_text(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def rng_state() -> dict[str, Any]:
    """The global torch generator (dropout); data order and diffusion noise are keyed by (seed, step) and
    need no state. The library never draws from numpy's or Python's global generators."""
    return {"torch": torch.get_rng_state()}


def set_rng_state(state: dict[str, Any]) -> None:
    torch.set_rng_state(state["torch"])


def normalizer_to_dict(n: MinMaxNormalizer | ZScoreNormalizer) -> dict[str, Any]:
    if isinstance(n, ZScoreNormalizer):
        return n.to_dict()
    return {"pos_min": n.pos_min.tolist(), "pos_max": n.pos_max.tolist()}


def normalizer_from_dict(d: dict[str, Any]) -> MinMaxNormalizer | ZScoreNormalizer:
    """The official min-max normalizer (no ``kind``: every run before the head-relative representation)
    or the head-relative z-score one."""
    if d.get("kind") == ZScoreNormalizer.kind:
        return ZScoreNormalizer.from_dict(d)
    return MinMaxNormalizer(
        np.asarray(d["pos_min"], dtype=np.float64), np.asarray(d["pos_max"], dtype=np.float64)
    )


def read_checkpoint(path: str | Path) -> dict[str, Any]:
    path = resolve(path)
    if path.is_dir():
        path = path / LAST
    if not path.exists():
        raise CheckpointError(
            f"{path}: no checkpoint here (train one with `egoego train ... --out {path.parent}`)"
        )
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # a truncated or foreign file: say so, with the path
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        first = first.split(". ", 1)[0][:120]  # torch appends paragraphs of advice on weights_only
        raise CheckpointError(
            f"{path}: unreadable checkpoint ({type(e).__name__}: {first}): the file is damaged or not a "
            "checkpoint; delete it to start the run again, or choose another --out"
        ) from e
    if not isinstance(ckpt, dict) or ckpt.get("format") not in READ_FORMATS:
        raise CheckpointError(f"{path}: not an egoego_lib checkpoint (format {FORMAT!r} expected)")
    ckpt["path"] = str(path)
    if "task_state" not in ckpt:  # version 1: stage 2 only
        ckpt["task_state"] = {"normalizer": ckpt["normalizer"]} if "normalizer" in ckpt else {}
    return ckpt


def load_state_strict(module: nn.Module, state: dict[str, torch.Tensor], where: str) -> None:
    """``load_state_dict(strict=True)`` with an error that names every missing, unexpected or misshapen key."""
    own = module.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    shapes = sorted(k for k in set(own) & set(state) if own[k].shape != state[k].shape)
    if missing or unexpected or shapes:
        parts = []
        if missing:
            parts.append(f"missing keys {missing}")
        if unexpected:
            parts.append(f"unexpected keys {unexpected}")
        if shapes:
            parts.append(
                "shape mismatch "
                + ", ".join(f"{k}: {tuple(state[k].shape)} vs {tuple(own[k].shape)}" for k in shapes)
            )
        raise CheckpointError(
            f"{where}: weights do not match the model of its config: {'; '.join(parts)}. "
            "Was the checkpoint written by another model config or version?"
        )
    module.load_state_dict(state, strict=True)


@dataclass(frozen=True, eq=False)
class LoadedRun:
    """A trained model ready for inference."""

    model: nn.Module
    """In eval mode (EMA weights unless asked otherwise)."""
    config: TrainConfig
    normalizer: MinMaxNormalizer | ZScoreNormalizer | None
    """Stage-2 runs: the normalizer of the training windows (min-max for ``official``, z-score for
    ``head_relative``; None for stage-1 models)."""
    step: int
    path: Path
    provenance: dict[str, Any]
    history: list[dict[str, float]]
    task_state: dict[str, Any] = field(default_factory=dict)
    """What the run's task stored besides the weights (e.g. the normalizer, HeadNet's height prior)."""
    complete: bool = True
    """Whether the run reached its configured steps."""

    @property
    def name(self) -> str:
        return self.config.kind


def load_run(run: str | Path, use_ema: bool = True) -> LoadedRun:
    """Model + normalizer + config of a run folder (its ``last.pt``) or of a checkpoint file."""
    ckpt = read_checkpoint(run)
    where = ckpt["path"]
    try:
        config = TrainConfig.from_dict(ckpt["config"])
    except (KeyError, ValueError) as e:
        raise CheckpointError(f"{where}: its config cannot be read ({e})") from e
    model = build_model(config.model)
    load_state_strict(
        model, ckpt["ema" if use_ema else "model"], f"{where} [{'ema' if use_ema else 'model'}]"
    )
    model.eval()
    state = ckpt["task_state"]
    return LoadedRun(
        model=model,
        config=config,
        normalizer=normalizer_from_dict(state["normalizer"]) if "normalizer" in state else None,
        step=int(ckpt["step"]),
        path=Path(where),
        provenance=ckpt.get("provenance", {}),
        history=list(ckpt.get("history", [])),
        task_state=state,
        complete=bool(ckpt.get("complete", False)),
    )


def write_run_json(run_dir: Path, config: TrainConfig, task_state: dict[str, Any], provenance: dict) -> None:
    """``run_dir/config.json``: the resolved config, the task state (e.g. the normalizer) and provenance."""
    doc = {"config": config.to_dict(), **task_state, "provenance": provenance}
    atomic_write_text(run_dir / "config.json", json.dumps(doc, indent=1) + "\n")
