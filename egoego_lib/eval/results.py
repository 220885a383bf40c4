"""The three metrics JSONs behind the paper's tables, read from the notebook that made them or computed.

The workbook runs in order, so notebook 60 normally reads what notebooks 40 (stage 1: Tables 2 and 4), 50
(stage 2: Table 3) and 55 (the end-to-end evaluation: Tables 1 and 5) wrote; run alone, it builds what is
missing from the tiny profile's cached runs (trained on first use), as every notebook does. The ``full``
profile never trains here: give it the JSON files of your runs.

Notebook 55's ``pipeline_metrics.json`` is read only when it answers the request: the stage 2 asked for
(``stage2="release"`` wants the release's stage 2 end to end, which ``_meta.stage2`` names; the workbook's
JSON is not it), the same number of samples and, when a dataset is given, the same dataset. Otherwise it is
left unread and the evaluation runs (tiny profile), and the origin says why.

A JSON that is read is checked against its ``_meta["fingerprint"]`` (:mod:`egoego_lib.eval.fingerprint`):
when the code, the config (the runs the current tiny config trains) or the data differ from what produced
it, reading raises :class:`StaleMetricsError` naming what changed and the command that rebuilds it, or,
with ``on_stale="mark"``, returns it with :attr:`Results.stale` filled and ``_meta["stale"]`` set, which
the tables print in their header and ``relations.json`` carries.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from egoego_lib.eval.fingerprint import stale_reasons
from egoego_lib.paths import OUTPUTS, resolve

OnStale = Literal["error", "mark"]
REBUILD = {
    "stage1": "egoego reproduce --only 40  (notebook 40 rewrites stage1_metrics.json)",
    "stage2": "egoego reproduce --only 50  (notebook 50 rewrites metrics.json)",
    "pipeline": "egoego reproduce --only 55  (notebook 55 rewrites pipeline_metrics.json; or egoego evaluate "
    "pipeline ... --json <this file>)",
}
"""The command that rebuilds each metrics JSON."""


class StaleMetricsError(RuntimeError):
    """A metrics JSON that the current code, config or data would not produce."""


STAGE2_KINDS = ("diffusion", "avatarposer", "kinpoly_head")
PIPELINE_JSON = "pipeline_metrics.json"
"""The end-to-end metrics JSON notebook 55 writes into its out_dir (``outputs/<profile>/55_pipeline/``)."""


@dataclass(frozen=True)
class Results:
    """A metrics JSON and where it came from."""

    metrics: dict[str, Any]
    origin: str
    """``read <path>`` or ``computed (...)``."""
    stale: tuple[str, ...] = ()
    """Why the JSON may not match the current code, config and data (``on_stale="mark"``); () if it does."""


def _expected_runs(kinds: tuple[str, ...]) -> list[str]:
    """The run folder names the tiny profile's current configs of ``kinds`` use (nothing is trained)."""
    from egoego_lib.train.command import cached_run_dir
    from egoego_lib.train.config import default_config

    return [cached_run_dir(default_config(k, "tiny"))[0].name for k in kinds]  # type: ignore[arg-type]


def _read(
    path: Path,
    what: str,
    on_stale: OnStale,
    expected_runs: list[str] | None,
    metrics: dict[str, Any] | None = None,
) -> Results:
    """``path``'s metrics (or ``metrics``, already read from it), checked against its fingerprint."""
    metrics = json.loads(path.read_text()) if metrics is None else metrics
    reasons = stale_reasons(metrics, expected_runs)
    if reasons and on_stale == "error":
        raise StaleMetricsError(
            f"{path}: this {what} metrics JSON is stale: "
            + "; ".join(reasons)
            + f". Rebuild it: {REBUILD[what]} (or pass on_stale='mark' to show it marked as stale)"
        )
    if reasons:
        metrics.setdefault("_meta", {})["stale"] = reasons
    return Results(metrics, f"read {path}" + (" (STALE)" if reasons else ""), tuple(reasons))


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


def stage1_results(
    profile: str = "tiny", path: str | Path | None = None, progress: bool = True, on_stale: OnStale = "error"
) -> Results:
    """Tables 2 and 4: ``path``, else notebook 40's ``stage1_metrics.json``, else ``evaluate_stage1`` on
    ARES-tiny's test split with the tiny runs. A JSON read is checked (module docstring)."""
    found = _given_or_upstream(path, OUTPUTS / profile / "40_headnet" / "stage1_metrics.json")
    if found:
        runs = _expected_runs(("gravitynet", "headnet")) if profile == "tiny" and not path else None
        return _read(found, "stage1", on_stale, runs)
    _need_tiny(profile, "stage-1")
    from egoego_lib.eval.stage1 import evaluate_stage1
    from egoego_lib.pipeline.stage1 import default_models
    from egoego_lib.train.config import STAGE1_EVAL

    metrics, _ = evaluate_stage1(STAGE1_EVAL.ensure(progress=progress), default_models(), progress=progress)
    return Results(metrics, "computed (evaluate_stage1, ARES-tiny test, tiny runs)")


def stage2_results(
    profile: str = "tiny",
    path: str | Path | None = None,
    samples: int = 8,
    progress: bool = True,
    on_stale: OnStale = "error",
) -> Results:
    """Table 3: ``path``, else notebook 50's ``metrics.json``, else ``evaluate_stage2`` on data_tiny's test
    clips with the tiny runs (``samples`` draws: best-of-N as the oracle row). A JSON read is checked."""
    found = _given_or_upstream(path, OUTPUTS / profile / "50_diffusion" / "metrics.json")
    if found:
        runs = _expected_runs(STAGE2_KINDS) if profile == "tiny" and not path else None
        return _read(found, "stage2", on_stale, runs)
    _need_tiny(profile, "stage-2")
    from egoego_lib.eval.stage2 import Stage2EvalConfig, evaluate_stage2
    from egoego_lib.paths import DATA_TINY
    from egoego_lib.train.command import cached_run
    from egoego_lib.train.config import default_config

    runs = [cached_run(default_config(k, "tiny")) for k in STAGE2_KINDS]
    metrics = evaluate_stage2(DATA_TINY, runs, Stage2EvalConfig(samples=samples), split="test")
    return Results(metrics, f"computed (evaluate_stage2, data_tiny test, tiny runs, {samples} samples)")


def pipeline_upstream(profile: str = "tiny") -> Path:
    """Where notebook 55 writes the end-to-end metrics JSON of ``profile`` (Tables 1 and 5)."""
    return OUTPUTS / profile / "55_pipeline" / PIPELINE_JSON


def is_release_stage2(metrics: dict[str, Any]) -> bool:
    """Whether a pipeline metrics JSON holds the release's stage 2 end to end (its ``_meta.stage2`` line is
    :func:`~egoego_lib.eval.pipeline.stage2_label` of the release's options), not the workbook's."""
    from egoego_lib.eval.pipeline import release_stage2_options, stage2_label

    return (metrics.get("_meta") or {}).get("stage2") == stage2_label(release_stage2_options(), "official")


def pipeline_mismatch(
    metrics: dict[str, Any],
    stage2: Literal["workbook", "release"] = "workbook",
    samples: int | None = None,
    dataset: str | Path | None = None,
) -> list[str]:
    """Why a pipeline metrics JSON does not answer a request ([] when it does): another stage 2 than
    ``stage2``, another number of ``samples`` (None: any), another ``dataset`` (None: any)."""
    meta = metrics.get("_meta") or {}
    out = []
    release = is_release_stage2(metrics)
    if release != (stage2 == "release"):
        out.append(
            f"it holds {'the release' if release else 'the workbook'}'s stage 2 ({meta.get('stage2')}), "
            f"not the {stage2} stage 2 asked for"
        )
    if samples is not None and meta.get("samples") != samples:
        out.append(
            f"it has {meta.get('samples')} stage-2 sample(s) per sequence, not the {samples} asked for"
        )
    if dataset is not None:
        data = str(meta.get("data", "")).rsplit(":", 1)[0]
        if data != str(resolve(dataset)):
            out.append(f"it was computed on {data or 'an unnamed dataset'}, not {resolve(dataset)}")
    return out


def pipeline_results(
    profile: str = "tiny",
    path: str | Path | None = None,
    dataset: str | Path | None = None,
    samples: int = 1,
    progress: bool = True,
    on_stale: OnStale = "error",
    stage2: Literal["workbook", "release"] = "workbook",
) -> Results:
    """Tables 1 and 5: ``path``, else notebook 55's ``pipeline_metrics.json`` (:func:`pipeline_upstream`)
    when it answers the request (:func:`pipeline_mismatch`: the same ``stage2``, ``samples`` and, if given,
    ``dataset``), else ``evaluate_pipeline`` on ``dataset`` (default ARES-tiny) with the tiny runs (seconds
    once SLAM and the runs are cached). A JSON read is checked (code, config and data). ``stage2``: the
    workbook's stage 2 or the release's end to end (DDPM-1000, its stitching, the official representation;
    :func:`~egoego_lib.eval.pipeline.release_stage2_options`), named in ``_meta.stage2``; a given ``path``
    holding the other one is refused (ValueError)."""
    if path:
        found = resolve(path)
        if not found.is_file():
            raise FileNotFoundError(f"{found}: no such metrics JSON")
        res = _read(found, "pipeline", on_stale, None)
        wrong = pipeline_mismatch(res.metrics, stage2)
        if wrong:
            raise ValueError(f"{found}: {wrong[0]}; give a JSON made with --stage2 {stage2}")
        return res
    skipped = ""
    upstream = pipeline_upstream(profile)
    if upstream.is_file():
        metrics = json.loads(upstream.read_text())
        wrong = pipeline_mismatch(metrics, stage2, samples, dataset)
        if not wrong:
            runs = _expected_pipeline_runs(stage2) if profile == "tiny" else None
            return _read(upstream, "pipeline", on_stale, runs, metrics)
        skipped = f"; {upstream} not used: {'; '.join(wrong)}"
    _need_tiny(profile, "end-to-end (egoego evaluate pipeline)" + skipped)
    from egoego_lib.eval.pipeline import (
        PipelineEvalConfig,
        PipelineModels,
        evaluate_pipeline,
        release_stage2_options,
    )
    from egoego_lib.train.config import STAGE1_EVAL

    folder = resolve(dataset) if dataset else STAGE1_EVAL.ensure(progress=progress)
    release = stage2 == "release"
    models = PipelineModels.load(representation="official" if release else None)
    config = PipelineEvalConfig(samples=samples, **({"stage2": release_stage2_options()} if release else {}))
    metrics = evaluate_pipeline(folder, models, config, progress=progress)
    return Results(
        metrics,
        f"computed (evaluate_pipeline, {folder.name}, tiny runs, {samples} sample(s), {stage2} stage 2)"
        + skipped,
    )


def _expected_pipeline_runs(stage2: Literal["workbook", "release"]) -> list[str]:
    """The run folder names the tiny profile's end-to-end evaluation of ``stage2`` uses now."""
    from egoego_lib.train.command import cached_run_dir
    from egoego_lib.train.config import video_stage2_config

    diffusion = video_stage2_config("tiny", "official" if stage2 == "release" else None)
    return [
        *_expected_runs(("gravitynet", "headnet", "posereg", "kinpoly_of")),
        cached_run_dir(diffusion)[0].name,
    ]


__all__ = [
    "PIPELINE_JSON",
    "Results",
    "StaleMetricsError",
    "is_release_stage2",
    "pipeline_mismatch",
    "pipeline_results",
    "pipeline_upstream",
    "stage1_results",
    "stage2_results",
]
