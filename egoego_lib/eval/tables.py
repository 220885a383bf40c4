"""The paper's five tables with our numbers beside the paper's, in the paper's layout, and the paper's
relations checked (Markdown, CSV, LaTeX booktabs).

Our numbers come from three metrics JSONs (DESIGN.md format, one per evaluation command):

* ``pipeline`` (``egoego evaluate pipeline``): Tables 1 and 5, keys ``"<protocol>/<method>"`` and
  ``"gt_head/EgoEgo"``;
* ``stage1`` (``egoego evaluate stage1``): Tables 2 and 4, keys ``"<protocol>/<row>"`` (rows ``slam``,
  ``slam+S``, ``slam+S+G``, ``full``);
* ``stage2`` (``egoego evaluate stage2``): Table 3, keys ``"<method>"`` (single sample) and
  ``"diffusion best-of-N (oracle)"``.

Each table is rendered once per protocol (``official``: the release's test-time use of the ground-truth
first head pose and yaw; ``gt_free``: no ground truth; ``gt_free+yaw``: gt_free after an oracle heading;
Table 3: single sample and best of N). The paper's numbers are its ARES column (AMASS for Table 3).

A *relation* is one of the paper's claims, "A < B on metric m" (every metric here is lower-is-better). Each
is checked on the paper's own numbers (so a claim the paper does not make is visible as such) and on ours.
"""

from __future__ import annotations

import csv
import fnmatch
import io
import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from egoego_lib.atomic import write_json_atomic, write_text_atomic
from egoego_lib.eval.paper_numbers import PAPER, PAPER_NOTES
from egoego_lib.eval.report import markdown_table

Format = Literal["markdown", "csv", "latex"]
Source = Literal["pipeline", "stage1", "stage2"]
METRICS5: tuple[str, ...] = ("O_head", "T_head", "MPJPE", "Accel", "FS")
UNITS: dict[str, str] = {"O_head": "", "T_head": "mm", "MPJPE": "mm", "Accel": "mm/frame²", "FS": "mm"}
DIGITS: dict[str, int] = {"O_head": 2, "T_head": 1, "MPJPE": 1, "Accel": 1, "FS": 1}
LATEX_METRIC: dict[str, str] = {
    "O_head": r"$\mathbf{O}_{head}$",
    "T_head": r"$\mathbf{T}_{head}$",
    "MPJPE": "MPJPE",
    "Accel": "Accel",
    "FS": "FS",
}


@dataclass(frozen=True)
class Row:
    """One method of a table: its label, its key in :data:`PAPER`, and where our number is."""

    label: str
    paper: str
    ours: str
    """Key in our metrics JSON; ``{protocol}`` is replaced by the protocol, ``*`` matches anything."""


@dataclass(frozen=True)
class Relation:
    """The paper's claim ``better < worse`` on ``metric`` (lower is better for every metric here)."""

    better: str
    worse: str
    metric: str

    @property
    def name(self) -> str:
        return f"{self.metric}: {self.better} < {self.worse}"


@dataclass(frozen=True)
class TableSpec:
    """A paper table: rows, metrics, where our numbers come from, the paper's relations."""

    key: str
    title: str
    source: Source
    rows: tuple[Row, ...]
    metrics: tuple[str, ...]
    protocols: tuple[str, ...]
    relations: tuple[Relation, ...]
    dataset: str | None = "ARES"
    """Paper column compared with (``None``: the paper's numbers are keyed by metric, Table 3)."""
    transpose: bool = False
    """Metrics as rows, methods as columns (the paper's Table 5 layout)."""

    def row(self, label: str) -> Row:
        for r in self.rows:
            if r.label == label:
                return r
        raise KeyError(f"{self.key}: no row {label!r}; rows are {[r.label for r in self.rows]}")

    def paper_value(self, row: Row, metric: str) -> float | None:
        numbers = PAPER[self.key][row.paper]
        return numbers.get(metric if self.dataset is None else f"{self.dataset}/{metric}")


def _vs(better: str, worses: tuple[str, ...], metrics: tuple[str, ...]) -> tuple[Relation, ...]:
    return tuple(Relation(better, w, m) for m in metrics for w in worses)


PROTOCOL_LABELS: dict[str, str] = {
    "diffusion": "single sample",
    "diffusion best-of-* (oracle)": "best of N (oracle)",
}
"""Display names of the protocols that are not self-explanatory (Table 3's two readings)."""


def protocol_label(protocol: str) -> str:
    return PROTOCOL_LABELS.get(protocol, protocol)


STAGE1_PROTOCOLS = ("official", "gt_free", "gt_free+yaw")
PIPELINE_PROTOCOLS = ("official", "gt_free")

_SPECS: tuple[TableSpec, ...] = (
    TableSpec(
        "table1",
        "Table 1: full-body motion from egocentric video",
        "pipeline",
        (
            Row("PoseReg", "PoseReg", "{protocol}/PoseReg"),
            Row("Kinpoly-OF", "Kinpoly-OF", "{protocol}/Kinpoly-OF"),
            Row("EgoEgo", "EgoEgo", "{protocol}/EgoEgo"),
        ),
        METRICS5,
        PIPELINE_PROTOCOLS,
        _vs("EgoEgo", ("PoseReg", "Kinpoly-OF"), METRICS5),
    ),
    TableSpec(
        "table2",
        "Table 2: head pose, SLAM vs ours",
        "stage1",
        (Row("SLAM", "DROID-SLAM", "{protocol}/slam"), Row("EgoEgo", "EgoEgo", "{protocol}/full")),
        ("O_head", "T_head"),
        STAGE1_PROTOCOLS,
        _vs("EgoEgo", ("SLAM",), ("O_head", "T_head")),
    ),
    TableSpec(
        "table3",
        "Table 3: full body from the ground-truth head (AMASS in the paper)",
        "stage2",
        (
            Row("AvatarPoser", "AvatarPoser", "avatarposer"),
            Row("Kinpoly-Head", "Kinpoly-Head", "kinpoly_head"),
            Row("EgoEgo diffusion", "EgoEgo", "{protocol}"),
        ),
        METRICS5,
        ("diffusion", "diffusion best-of-* (oracle)"),
        (
            *_vs("EgoEgo diffusion", ("AvatarPoser", "Kinpoly-Head"), ("O_head", "MPJPE", "Accel", "FS")),
            Relation("EgoEgo diffusion", "Kinpoly-Head", "T_head"),
        ),
        dataset=None,
    ),
    TableSpec(
        "table4",
        "Table 4: head-pose ablation (S: HeadNet scale, G: GravityNet)",
        "stage1",
        (
            Row("SLAM", "SLAM", "{protocol}/slam"),
            Row("SLAM+S", "SLAM+S", "{protocol}/slam+S"),
            Row("SLAM+S+G", "SLAM+S+G", "{protocol}/slam+S+G"),
            Row("Full model", "Full model", "{protocol}/full"),
        ),
        ("O_head", "T_head"),
        STAGE1_PROTOCOLS,
        (
            Relation("SLAM+S", "SLAM", "T_head"),
            Relation("SLAM+S+G", "SLAM+S", "T_head"),
            Relation("Full model", "SLAM+S", "T_head"),
            Relation("Full model", "SLAM", "O_head"),
        ),
    ),
    TableSpec(
        "table5",
        "Table 5: EgoEgo (EE) vs EgoEgo from the ground-truth head (EE w/ GT)",
        "pipeline",
        (Row("EE", "EgoEgo", "{protocol}/EgoEgo"), Row("EE w/ GT", "EgoEgo w/ GT head", "gt_head/EgoEgo")),
        METRICS5,
        PIPELINE_PROTOCOLS,
        _vs("EE w/ GT", ("EE",), ("O_head", "T_head", "MPJPE")),
        transpose=True,
    ),
)
TABLES: dict[str, TableSpec] = {spec.key: spec for spec in _SPECS}
"""The five tables, by key."""


# --- our numbers -------------------------------------------------------------------------------------------
def _lookup(metrics: Mapping[str, Any], pattern: str) -> Mapping[str, Any] | None:
    if pattern in metrics:
        return metrics[pattern]
    hits = sorted(k for k in metrics if not k.startswith("_") and fnmatch.fnmatchcase(k, pattern))
    if len(hits) > 1:
        raise ValueError(f"{pattern!r} matches several entries of the metrics JSON: {hits}")
    return metrics[hits[0]] if hits else None


def measured(
    spec: TableSpec, metrics: Mapping[str, Any], protocol: str
) -> dict[str, dict[str, float | None]]:
    """Our numbers, ``{row label: {metric: value or None (not measured)}}``."""
    if protocol not in spec.protocols:
        raise ValueError(f"{spec.key}: protocol must be one of {spec.protocols}, got {protocol!r}")
    out: dict[str, dict[str, float | None]] = {}
    for r in spec.rows:
        entry = _lookup(metrics, r.ours.format(protocol=protocol))
        out[r.label] = {
            m: (None if entry is None or entry.get(m) is None else float(entry[m])) for m in spec.metrics
        }
    return out


@dataclass(frozen=True)
class RelationCheck:
    """A relation on the paper's numbers and on ours."""

    relation: Relation
    paper: tuple[float | None, float | None]
    ours: tuple[float | None, float | None]

    @staticmethod
    def _holds(pair: tuple[float | None, float | None]) -> bool | None:
        a, b = pair
        if a is None or b is None or not (math.isfinite(a) and math.isfinite(b)):
            return None
        return a < b

    @property
    def paper_holds(self) -> bool | None:
        return self._holds(self.paper)

    @property
    def holds(self) -> bool | None:
        """True / False on our numbers; None where one side was not measured."""
        return self._holds(self.ours)

    @property
    def verdict(self) -> str:
        return {True: "holds", False: "does NOT hold", None: "not measured"}[self.holds]

    def to_dict(self) -> dict[str, Any]:
        return {
            "relation": self.relation.name,
            "metric": self.relation.metric,
            "better": self.relation.better,
            "worse": self.relation.worse,
            "paper": list(self.paper),
            "paper_holds": self.paper_holds,
            "ours": list(self.ours),
            "holds": self.holds,
        }


def check_relations(spec: TableSpec, metrics: Mapping[str, Any], protocol: str) -> list[RelationCheck]:
    """Every relation of ``spec`` on the paper's numbers and on ours (for ``protocol``)."""
    ours = measured(spec, metrics, protocol)
    out = []
    for rel in spec.relations:
        b, w = spec.row(rel.better), spec.row(rel.worse)
        out.append(
            RelationCheck(
                rel,
                (spec.paper_value(b, rel.metric), spec.paper_value(w, rel.metric)),
                (ours[rel.better][rel.metric], ours[rel.worse][rel.metric]),
            )
        )
    return out


# --- rendering ------------------------------------------------------------------------------------------------
def _fmt(v: float | None, metric: str) -> str:
    if v is None:
        return "–"
    if not math.isfinite(v):
        return "nan"
    return f"{v:.{DIGITS.get(metric, 2)}f}"


def _row_relations(checks: list[RelationCheck], label: str) -> str:
    mine = [c for c in checks if c.relation.better == label]
    if not mine:
        return ""
    known = [c for c in mine if c.holds is not None]
    failed = [c.relation.metric + " vs " + c.relation.worse for c in known if not c.holds]
    text = f"{sum(bool(c.holds) for c in known)}/{len(mine)} hold"
    notes = [f"not: {'; '.join(failed)}"] if failed else []
    if len(known) < len(mine):
        notes.append(f"{len(mine) - len(known)} not measured")
    return text + (f" ({', '.join(notes)})" if notes else "")


def table_cells(
    spec: TableSpec, metrics: Mapping[str, Any], protocol: str
) -> tuple[list[str], list[list[str]]]:
    """Header and body cells of one table: per metric ``ours`` and ``paper`` columns (the paper's layout:
    methods as rows; Table 5 transposed), and a column of the paper's relations that the row claims."""
    ours = measured(spec, metrics, protocol)
    checks = check_relations(spec, metrics, protocol)
    paper_col = "paper" if spec.dataset is None else f"paper {spec.dataset}"
    if spec.transpose:
        header = ["metric"] + [
            f"{r.label} {side}" for r in spec.rows for side in ("(ours)", f"({paper_col})")
        ]
        body = [
            [m]
            + [
                cell
                for r in spec.rows
                for cell in (_fmt(ours[r.label][m], m), _fmt(spec.paper_value(r, m), m))
            ]
            for m in spec.metrics
        ]
        rel = [c for c in checks]
        body.append(
            ["relations"]
            + [_row_relations(rel, r.label) if i == 0 else "" for r in spec.rows for i in (0, 1)]
        )
        return header, body
    header = ["method"]
    for m in spec.metrics:
        unit = f" [{UNITS[m]}]" if UNITS.get(m) else ""
        header += [f"{m}{unit} (ours)", f"{m} ({paper_col})"]
    header.append("paper's relations (ours)")
    body = []
    for r in spec.rows:
        cells = [r.label]
        for m in spec.metrics:
            cells += [_fmt(ours[r.label][m], m), _fmt(spec.paper_value(r, m), m)]
        cells.append(_row_relations(checks, r.label))
        body.append(cells)
    return header, body


def _latex_escape(text: str) -> str:
    out = text
    for a, b in (("\\", r"\textbackslash{}"), ("&", r"\&"), ("%", r"\%"), ("_", r"\_"), ("#", r"\#")):
        out = out.replace(a, b)
    return out.replace("²", r"$^2$").replace("–", "--")


def _latex(spec: TableSpec, header: list[str], body: list[list[str]], protocol: str) -> str:
    n = len(header)
    lines = [
        r"% " + f"{spec.title} ({protocol_label(protocol)}); generated by egoego_lib.eval.tables",
        r"\begin{tabular}{l" + "c" * (n - 2) + ("l" if not spec.transpose else "c") + "}",
        r"\toprule",
    ]
    if not spec.transpose:
        groups = " & ".join(rf"\multicolumn{{2}}{{c}}{{{LATEX_METRIC.get(m, m)}}}" for m in spec.metrics)
        lines.append(f" & {groups} & \\\\")
        rules = "".join(rf"\cmidrule(lr){{{2 + 2 * i}-{3 + 2 * i}}}" for i in range(len(spec.metrics)))
        lines.append(rules)
        paper = "paper" if spec.dataset is None else f"paper ({spec.dataset})"
        lines.append("Method & " + " & ".join(["ours", paper] * len(spec.metrics)) + r" & relations \\")
    else:
        lines.append(" & ".join(_latex_escape(h) for h in header) + r" \\")
    lines.append(r"\midrule")
    for row in body:
        first = LATEX_METRIC.get(row[0], _latex_escape(row[0]))
        lines.append(" & ".join([first, *(_latex_escape(c) for c in row[1:])]) + r" \\")
    lines += [r"\bottomrule", r"\end{tabular}"]
    return "\n".join(lines) + "\n"


def render_table(
    spec: TableSpec | str, metrics: Mapping[str, Any], protocol: str, fmt: Format = "markdown"
) -> str:
    """One table for one protocol as Markdown, CSV or LaTeX (booktabs)."""
    spec = TABLES[spec] if isinstance(spec, str) else spec
    header, body = table_cells(spec, metrics, protocol)
    if fmt == "markdown":
        return markdown_table(header, body)
    if fmt == "csv":
        buf = io.StringIO()
        writer = csv.writer(buf, lineterminator="\n")
        writer.writerow(header)
        writer.writerows(body)
        return buf.getvalue()
    if fmt == "latex":
        return _latex(spec, header, body, protocol)
    raise ValueError(f"fmt must be markdown, csv or latex, got {fmt!r}")


def relations_markdown(checks: list[RelationCheck]) -> str:
    """Relation, the paper's numbers, ours, and the verdict."""

    def pair(p: tuple[float | None, float | None], metric: str) -> str:
        return f"{_fmt(p[0], metric)} vs {_fmt(p[1], metric)}"

    rows = [
        (
            c.relation.name,
            pair(c.paper, c.relation.metric) + ("" if c.paper_holds in (True, None) else " (paper: not)"),
            pair(c.ours, c.relation.metric),
            c.verdict,
        )
        for c in checks
    ]
    return markdown_table(("relation (paper's claim)", "paper", "ours", "verdict"), rows)


def table_notes(metrics: Mapping[str, Any]) -> str:
    """The lines printed above a table: a STALE warning when its metrics JSON no longer matches the code,
    config or data (``_meta["stale"]``, set by :mod:`egoego_lib.eval.results`), and the sequence set it
    was computed on with every sequence dropped and why (``_meta["sequences"]`` / ``["clips"]`` and
    ``["dropped"]``)."""
    meta = metrics.get("_meta") or {}
    lines = []
    if meta.get("stale"):
        lines.append(
            "**STALE INPUT: these numbers may not be what the current code, config and data give** ("
            + "; ".join(meta["stale"])
            + ")."
        )
    if meta.get("stage2_trained_on_test_motions"):
        lines.append(
            "**LEAK: the stage-2 model trained on the motions of test sequences ("
            + ", ".join(meta["stage2_trained_on_test_motions"])
            + "); the verdicts below are no evidence for or against the paper** (train it without them: "
            "`egoego_lib.train.config.video_stage2_config`)."
        )
    if meta.get("stage2"):
        lines.append(f"Stage 2: {meta['stage2']}.")
    names = meta.get("sequences", meta.get("clips"))
    if names is not None:
        what = "sequences" if "sequences" in meta else "clips"
        line = f"Computed on {len(names)} {what}: {', '.join(names)}."
        dropped = meta.get("dropped") or {
            c: "shorter than the frames the metrics need" for c in meta.get("skipped_short_clips") or []
        }
        if dropped:
            line += (
                f" Dropped for every method ({len(dropped)}): "
                + "; ".join(f"{k} ({v})" for k, v in dropped.items())
                + "."
            )
        else:
            line += " None dropped."
        lines.append(line)
    return "\n\n".join(lines)


# --- all tables ------------------------------------------------------------------------------------------------
def available_protocols(spec: TableSpec, metrics: Mapping[str, Any]) -> list[str]:
    """The protocols of ``spec`` that ``metrics`` has at least one row for."""
    return [
        p
        for p in spec.protocols
        if any(
            _lookup(metrics, r.ours.format(protocol=p)) is not None
            for r in spec.rows
            if "{protocol}" in r.ours
        )
        or all("{protocol}" not in r.ours for r in spec.rows)
    ]


def write_tables(out_dir: str | Path, sources: Mapping[str, Mapping[str, Any] | None]) -> dict[str, Any]:
    """Every table that ``sources`` (``{"pipeline"|"stage1"|"stage2": metrics JSON or None}``) can fill,
    for every protocol it has: ``<table>_<protocol>.{md,csv,tex}`` under ``out_dir``, plus
    ``relations.json`` and ``tables.md`` (all tables and relation checks in one page). Returns the
    relations summary written to ``relations.json``."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    for ext in ("md", "csv", "tex"):  # tables of an earlier run that this one may not rewrite
        for old in out.glob(f"table[0-9]_*.{ext}"):
            old.unlink()
    page = ["# The paper's tables, ours beside the paper's\n"]
    summary: dict[str, Any] = {}
    for key, spec in TABLES.items():
        metrics = sources.get(spec.source)
        if not metrics:
            page.append(f"## {spec.title}\n\nnot measured (no `{spec.source}` metrics given)\n")
            continue
        for protocol in available_protocols(spec, metrics):
            tag = (
                protocol_label(protocol)
                .replace("+", "_plus_")
                .replace(" ", "_")
                .replace("(", "")
                .replace(")", "")
            )
            stem = f"{key}_{tag}"
            for fmt, ext in (("markdown", "md"), ("csv", "csv"), ("latex", "tex")):
                text = render_table(spec, metrics, protocol, fmt)  # type: ignore[arg-type]
                if fmt == "markdown" and table_notes(metrics):
                    text = table_notes(metrics) + "\n\n" + text
                write_text_atomic(out / f"{stem}.{ext}", text if text.endswith("\n") else text + "\n")
            checks = check_relations(spec, metrics, protocol)
            meta = metrics.get("_meta") or {}
            summary[f"{key}/{protocol_label(protocol)}"] = {
                "held": sum(bool(c.holds) for c in checks),
                "total": len(checks),
                "checks": [c.to_dict() for c in checks],
                "stale": list(meta.get("stale") or []),
                "sequences": list(meta.get("sequences", meta.get("clips")) or []),
                "dropped": dict(meta.get("dropped") or {}),
                "leak": list(meta.get("stage2_trained_on_test_motions") or []),
            }
            page += [
                f"## {spec.title} — {protocol_label(protocol)}\n",
                table_notes(metrics),
                "",
                PAPER_NOTES.get(key, ""),
                "",
                render_table(spec, metrics, protocol),
                "",
                relations_markdown(checks),
                "",
            ]
    write_json_atomic(out / "relations.json", summary)
    write_text_atomic(out / "tables.md", "\n".join(page) + "\n")
    return summary


def relation_counts(summary: Mapping[str, Any]) -> str:
    """One line per table and protocol: ``table1/official: 7/10 relations hold``, with what makes the
    count no evidence (a leaked stage-2 model, stale inputs)."""

    def caveat(v: Mapping[str, Any]) -> str:
        notes = (["LEAK: no evidence"] if v.get("leak") else []) + (
            ["STALE inputs"] if v.get("stale") else []
        )
        return f" ({'; '.join(notes)})" if notes else ""

    return "\n".join(f"{k}: {v['held']}/{v['total']} relations hold{caveat(v)}" for k, v in summary.items())


__all__ = [
    "METRICS5",
    "TABLES",
    "Relation",
    "RelationCheck",
    "Row",
    "TableSpec",
    "available_protocols",
    "check_relations",
    "measured",
    "protocol_label",
    "relation_counts",
    "relations_markdown",
    "render_table",
    "table_cells",
    "table_notes",
    "write_tables",
]
