"""Finding a run: the shipped default weights, a profile's cached run (trained on first use), or a user's
run folder. Every command that takes a run calls :func:`resolve_run`; none reaches into the training
package for it.

``default`` is the stage-2 diffusion model committed under ``weights/stage2_diffusion/`` (trained on the
real captures that may ship; ``weights/stage2_diffusion/PROVENANCE.md`` says which, how and by which
command). ``tiny`` (or no run given) is the tiny profile's run of that model kind from the run cache
``outputs/runs``, trained on first use (minutes). Anything else is a run folder or checkpoint file.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from egoego_lib.paths import REPO_ROOT, resolve
from egoego_lib.train.checkpoint import LAST, CheckpointError, atomic_save, read_checkpoint

WEIGHTS = REPO_ROOT / "weights"
DEFAULT_RUNS: dict[str, Path] = {"diffusion": WEIGHTS / "stage2_diffusion"}
"""Shipped weights by model kind (``--run default``)."""
DEFAULT = "default"
TINY = "tiny"


def resolve_run(spec: str | Path | None, kind: str, progress: bool = True) -> tuple[Path, bool]:
    """``(run folder, trained now)`` for ``spec``: ``"default"`` (shipped weights of ``kind``), ``"tiny"``
    or None (the tiny profile's cached run, trained on first use), else a run folder / checkpoint path."""
    if spec is not None and str(spec) == DEFAULT:
        path = DEFAULT_RUNS.get(kind)
        if path is None:
            raise CheckpointError(
                f"no shipped default weights for {kind!r} (there are for: {', '.join(DEFAULT_RUNS)}); "
                f"pass a run folder or '{TINY}'"
            )
        if not (path / LAST).exists():
            raise CheckpointError(f"{path}: the default {kind} weights are missing from this checkout")
        return path, False
    if spec is None or str(spec) == TINY:
        from egoego_lib.train.command import cached_run, cached_run_dir
        from egoego_lib.train.config import default_config

        cfg = default_config(kind, "tiny")  # type: ignore[arg-type]
        _, complete = cached_run_dir(cfg)
        return cached_run(cfg, progress=progress), not complete
    path = resolve(spec)
    if not path.exists():
        raise CheckpointError(
            f"{path}: no such run (give a run folder from `egoego train`, '{DEFAULT}' or '{TINY}')"
        )
    return path, False


def slim_checkpoint(run: str | Path, out_dir: str | Path, note: dict | None = None) -> Path:
    """Write a run's EMA weights, config, task state and provenance (no optimiser, no raw weights) as
    ``out_dir/last.pt`` loadable by :func:`~egoego_lib.train.checkpoint.load_run`; returns its path."""
    ckpt = read_checkpoint(run)
    if not ckpt.get("complete"):
        raise CheckpointError(f"{ckpt['path']}: the run has not finished; ship only completed runs")
    keep = ("format", "step", "config", "task_state", "provenance", "history", "complete", "data")
    slim = {k: ckpt[k] for k in keep if k in ckpt}
    slim["ema"] = {k: v.detach().clone().contiguous() for k, v in ckpt["ema"].items()}
    slim["model"] = slim["ema"]
    slim["shipped"] = note or {}
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    atomic_save(slim, out / LAST)
    (out / "config.json").write_text(
        json.dumps({"config": ckpt["config"], **ckpt["task_state"], "shipped": note or {}}, indent=1) + "\n"
    )
    torch.load(out / LAST, map_location="cpu", weights_only=True)  # readable with the safe loader
    return out / LAST
