"""The three metrics JSONs behind the paper's tables, read from the notebook that made them or computed.

The workbook runs in order, so notebook 60 normally reads what notebooks 40 (stage 1: Tables 2 and 4) and
50 (stage 2: Table 3) wrote and runs the end-to-end evaluation (Tables 1 and 5) itself; run alone, it builds
what is missing from the tiny profile's cached runs (trained on first use), as every notebook does. The
``full`` profile never trains here: give it the JSON files of your runs.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from egoego_lib.paths import OUTPUTS, resolve


@dataclass(frozen=True)
class Results:
    """A metrics JSON and where it came from."""

    metrics: dict[str, Any]
    origin: str
    """``read <path>`` or ``computed (...)``."""


def _read(path: Path) -> Results:
    return Results(json.loads(path.read_text()), f"read {path}")


def _given_or_upstream(path: str | Path | None, upstream: Path | None = None) -> Path | None:
    """``path`` (which must exist), else ``upstream`` if it exists, else None."""
    if path:
        p = resolve(path)
        if not p.is_file():
            raise FileNotFoundError(f"{p}: no such metrics JSON")
        return p
    return upstream if upstream is not None and upstream.is_file() else None


def _need_tiny(profile: str, what: str) -> None:
    if profile != "tiny":
        raise FileNotFoundError(f"the {profile} profile does not train here: give the {what} metrics JSON")


def stage1_results(profile: str = "tiny", path: str | Path | None = None, progress: bool = True) -> Results:
    """Tables 2 and 4: ``path``, else notebook 40's ``stage1_metrics.json``, else ``evaluate_stage1`` on
    ARES-tiny's test split with the tiny runs."""
    found = _given_or_upstream(path, OUTPUTS / profile / "40_headnet" / "stage1_metrics.json")
    if found:
        return _read(found)
    _need_tiny(profile, "stage-1")
    from egoego_lib.eval.stage1 import evaluate_stage1
    from egoego_lib.pipeline.stage1 import default_models
    from egoego_lib.train.config import STAGE1_EVAL

    metrics, _ = evaluate_stage1(STAGE1_EVAL.ensure(progress=progress), default_models(), progress=progress)
    return Results(metrics, "computed (evaluate_stage1, ARES-tiny test, tiny runs)")


def stage2_results(
    profile: str = "tiny", path: str | Path | None = None, samples: int = 8, progress: bool = True
) -> Results:
    """Table 3: ``path``, else notebook 50's ``metrics.json``, else ``evaluate_stage2`` on data_tiny's test
    clips with the tiny runs (``samples`` draws: best-of-N as the oracle row)."""
    found = _given_or_upstream(path, OUTPUTS / profile / "50_diffusion" / "metrics.json")
    if found:
        return _read(found)
    _need_tiny(profile, "stage-2")
    from egoego_lib.eval.stage2 import Stage2EvalConfig, evaluate_stage2
    from egoego_lib.paths import DATA_TINY
    from egoego_lib.train.command import cached_run
    from egoego_lib.train.config import default_config

    runs = [cached_run(default_config(k, "tiny")) for k in ("diffusion", "avatarposer", "kinpoly_head")]
    metrics = evaluate_stage2(DATA_TINY, runs, Stage2EvalConfig(samples=samples), split="test")
    return Results(metrics, f"computed (evaluate_stage2, data_tiny test, tiny runs, {samples} samples)")


def pipeline_results(
    profile: str = "tiny",
    path: str | Path | None = None,
    dataset: str | Path | None = None,
    samples: int = 1,
    progress: bool = True,
) -> Results:
    """Tables 1 and 5: ``path``, else ``evaluate_pipeline`` on ``dataset`` (default ARES-tiny) with the tiny
    runs (seconds once SLAM and the runs are cached)."""
    found = _given_or_upstream(path)
    if found:
        return _read(found)
    _need_tiny(profile, "end-to-end (egoego evaluate pipeline)")
    from egoego_lib.eval.pipeline import PipelineEvalConfig, evaluate_pipeline
    from egoego_lib.train.config import STAGE1_EVAL

    folder = resolve(dataset) if dataset else STAGE1_EVAL.ensure(progress=progress)
    metrics = evaluate_pipeline(folder, config=PipelineEvalConfig(samples=samples), progress=progress)
    return Results(metrics, f"computed (evaluate_pipeline, {folder.name}, tiny runs, {samples} sample(s))")


__all__ = ["Results", "pipeline_results", "stage1_results", "stage2_results"]
