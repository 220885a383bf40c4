"""Running the workbook: every notebook in order with papermill, one parameter file per notebook and
profile, executed copies and a summary under ``outputs/``, and the HTML report (:mod:`.report`).

A notebook records its key numbers with :func:`record_figures` into ``<out_dir>/figures.json`` and shows
its figures with :class:`Figures` (:mod:`.figures`); the runner gives each notebook its own ``out_dir``,
collects those numbers into the summary, and fails a notebook whose executed copy lacks a declared figure.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import yaml

from egoego_lib.atomic import write_json_atomic
from egoego_lib.paths import OUTPUTS, REPO_ROOT, resolve
from egoego_lib.workbook.figures import (
    Figures,
    check_executed,
    kernel_environment,
    notebook_images,
    read_figures,
    record_figures,
    stream_outputs,
)

__all__ = ["Figures", "notebook_list", "read_figures", "record_figures", "run_notebooks"]

NOTEBOOKS = REPO_ROOT / "notebooks"
CONFIGS = REPO_ROOT / "configs"
Profile = Literal["tiny", "full", "rehearsal"]
"""``rehearsal``: configs/rehearsal/, the full profile's paths at a few steps (:mod:`.rehearsal`)."""


def notebook_list(notebook_dir: Path = NOTEBOOKS) -> list[Path]:
    """The workbook's notebooks in reading order (``NN_name.ipynb``)."""
    return sorted(p for p in notebook_dir.glob("[0-9][0-9]_*.ipynb"))


def notebook_parameters(notebook: Path, profile: Profile, outputs: Path = OUTPUTS) -> dict[str, Any]:
    """``configs/<profile>/<stem>.yaml`` (may be absent for tiny: the notebook defaults are the tiny
    profile), plus the runner's ``profile`` and ``out_dir`` (``<outputs>/<profile>/<stem>``)."""
    cfg = CONFIGS / profile / f"{notebook.stem}.yaml"
    params = (yaml.safe_load(cfg.read_text()) or {}) if cfg.exists() else {}
    if profile != "tiny" and not cfg.exists():
        raise FileNotFoundError(f"{cfg}: the {profile} profile needs a parameter file for {notebook.name}")
    params.setdefault("profile", profile)
    params.setdefault("out_dir", str(outputs / profile / notebook.stem))
    return params


@dataclass(frozen=True)
class NotebookRun:
    notebook: str
    status: Literal["ok", "failed"]
    seconds: float
    output: str
    figures: dict[str, Any]
    error: str = ""
    images: int = 0
    """Image outputs in the executed copy."""
    streams: int = 0
    """Stream outputs (stdout/stderr chunks) in the executed copy: a handful, not one per bar redraw."""
    out_dir: str = ""
    """The notebook's out_dir (its figures, figures.json and viewers)."""


def _provenance() -> dict[str, Any]:
    from egoego_lib.train.provenance import provenance

    # seeds are per notebook (in its parameters); the run as a whole has none
    return {k: v for k, v in provenance(seed=0).items() if k not in ("seed", "world_size")}


def _key_figures(figures: dict[str, Any], limit: int = 6) -> str:
    """The first few scalar figures of a notebook, ``name=value``, for the summary table."""
    items = [
        (k, v) for k, v in figures.items() if isinstance(v, (int, float, str, bool)) and len(str(v)) < 40
    ]
    return ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in items[:limit])


def summary_markdown(summary: dict[str, Any]) -> str:
    """The reproduction summary as a Markdown page: per notebook status, minutes, images, key figures."""
    from egoego_lib.eval.report import markdown_table

    table = markdown_table(
        ("notebook", "status", "minutes", "images", "key figures"),
        [
            (
                r["notebook"],
                r["status"],
                f"{r['seconds'] / 60:.1f}",
                r.get("images", 0),
                r["error"] or _key_figures(r["figures"]),
            )
            for r in summary["notebooks"]
        ],
    )
    total = sum(r["seconds"] for r in summary["notebooks"]) / 60
    p = summary["provenance"]
    return (
        f"# Reproduction summary ({summary['profile']} profile)\n\n"
        f"git {p.get('git')} (dirty: {p.get('dirty')}), {total:.1f} minutes in all; "
        f"executed notebooks in {summary['executed']}, tables in outputs/tables/, per-notebook figures in "
        "each notebook's out_dir (figures/ and figures.json); browse it all in outputs/report/index.html.\n\n"
        + table
        + "\n"
    )


def run_notebooks(
    profile: Profile = "tiny",
    only: list[str] | None = None,
    out_root: Path | None = None,
    outputs: Path = OUTPUTS,
    notebook_dir: Path = NOTEBOOKS,
) -> list[NotebookRun]:
    """Execute notebooks in order; stops at the first failure and names the notebook and the cell. A
    notebook whose executed copy lacks a figure it declares is reported failed (the run goes on: its
    artifacts are there). Writes the summary and the HTML report (``<outputs>/report/index.html``).

    Args:
        out_root: executed notebooks and the summary (default ``<outputs>/notebooks``).
        outputs: root of every notebook's out_dir, the report and the tables read into it.
        notebook_dir: where the notebooks are (tests run a synthetic workbook).
    """
    import papermill  # heavy import, only needed here

    from egoego_lib.workbook.report import write_report

    out_root = resolve(out_root or outputs / "notebooks")
    out_root.mkdir(parents=True, exist_ok=True)
    runs: list[NotebookRun] = []
    selected = [
        nb for nb in notebook_list(notebook_dir) if not only or any(nb.stem.startswith(o) for o in only)
    ]
    if not selected:
        raise FileNotFoundError(f"no notebooks match {only} in {notebook_dir}")
    for nb in selected:
        params = notebook_parameters(nb, profile, outputs)
        out_nb = out_root / f"{nb.stem}.{profile}.ipynb"
        t0 = time.perf_counter()
        print(f"[reproduce] {nb.name} ({profile}) ...", flush=True)
        try:
            with kernel_environment():
                papermill.execute_notebook(
                    str(nb),
                    str(out_nb),
                    parameters=params,
                    kernel_name="python3",
                    cwd=str(REPO_ROOT),
                    progress_bar=False,
                )
        except papermill.PapermillExecutionError as e:
            err = f"{nb.name}: cell {e.exec_count} failed: {e.ename}: {e.evalue}"
            executed = json.loads(out_nb.read_text()) if out_nb.exists() else {}
            runs.append(
                NotebookRun(
                    nb.name,
                    "failed",
                    time.perf_counter() - t0,
                    str(out_nb),
                    {},
                    err,
                    images=len(notebook_images(executed)),
                    streams=stream_outputs(executed),
                    out_dir=params["out_dir"],
                )
            )
            break
        executed = json.loads(out_nb.read_text())
        missing = check_executed(out_nb)
        runs.append(
            NotebookRun(
                nb.name,
                "failed" if missing else "ok",
                time.perf_counter() - t0,
                str(out_nb),
                read_figures(params["out_dir"]),
                "; ".join(missing),
                images=len(notebook_images(executed)),
                streams=stream_outputs(executed),
                out_dir=params["out_dir"],
            )
        )
        r = runs[-1]
        print(
            f"[reproduce] {nb.name}: {r.status} in {r.seconds:.1f} s, {r.images} images {r.error}", flush=True
        )
    summary = {
        "profile": profile,
        "executed": str(out_root),
        "provenance": _provenance(),
        "notebooks": [r.__dict__ for r in runs],
    }
    write_json_atomic(out_root / f"summary.{profile}.json", summary)
    (out_root / f"summary.{profile}.md").write_text(summary_markdown(summary))
    print(f"[reproduce] summary: {out_root / f'summary.{profile}.md'}", flush=True)
    report = write_report(summary, outputs / "report", outputs / "tables")
    print(f"[reproduce] report: {report}", flush=True)
    return runs
