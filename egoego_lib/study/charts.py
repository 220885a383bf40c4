"""The paper's human-study chart, redrawn from its reported percentages, and the same chart from
collected (or simulated) responses: one panel per study, one stacked bar per "EgoEgo vs X" pair."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import imageio_ffmpeg
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from egoego_lib.study.build import RATER_DIR
from egoego_lib.study.design import ATTENTION_SOURCE, SOURCE_LABELS, StudyKey
from egoego_lib.study.paper import PAPER_HUMAN_STUDY

FIRST_COLOR, SECOND_COLOR = "#3b6ea8", "#c9c6bd"


@dataclass(frozen=True)
class ChartRow:
    """One bar: the share of answers preferring ``first`` over ``second``."""

    first: str
    second: str
    rate: float | None
    ci: tuple[float, float] | None = None
    n: int | None = None


def paper_rows(study: int) -> list[ChartRow]:
    return [ChartRow(a, b, v) for a, b, v in PAPER_HUMAN_STUDY[study]["rows"]]


def observed_rows(result: Mapping) -> list[ChartRow]:
    """The paper's pairs, from an :func:`~egoego_lib.study.analysis.analyze` result."""
    rows = []
    for r in result["paper"]["rows"]:
        ci = tuple(r["wilson_ci"]) if r["wilson_ci"][0] is not None else None
        rows.append(ChartRow(r["first"], r["second"], r["ours"], ci, r["n"]))  # type: ignore[arg-type]
    return rows


def preference_panel(
    ax: Axes, rows: Sequence[ChartRow], title: str, labels: Mapping[str, str] = SOURCE_LABELS
) -> None:
    """Stacked horizontal bars (first source's share | second's), percentages written on them."""
    ax.set_title(title, fontsize=10)
    ax.set_xlim(0, 100)
    ax.set_ylim(-0.6, len(rows) - 0.4)
    ax.axvline(50, color="#444", linestyle="--", linewidth=0.8)
    for y, row in enumerate(reversed(rows)):
        name = f"{labels.get(row.first, row.first)} vs {labels.get(row.second, row.second)}"
        ax.text(-2, y, name, ha="right", va="center", fontsize=9)
        if row.rate is None:
            ax.text(50, y, "not asked", ha="center", va="center", fontsize=8, color="#777")
            continue
        p = 100 * row.rate
        ax.barh(y, p, color=FIRST_COLOR, height=0.6)
        ax.barh(y, 100 - p, left=p, color=SECOND_COLOR, height=0.6)
        ax.text(p / 2, y, f"{p:.0f}", ha="center", va="center", color="white", fontsize=9, fontweight="bold")
        ax.text(p + (100 - p) / 2, y, f"{100 - p:.0f}", ha="center", va="center", color="#333", fontsize=9)
        if row.ci is not None:
            lo, hi = 100 * row.ci[0], 100 * row.ci[1]
            ax.errorbar(
                p, y + 0.38, xerr=[[p - lo], [hi - p]], fmt="none", ecolor="#222", capsize=3, linewidth=1
            )
        if row.n:
            ax.text(101, y, f"n={row.n}", ha="left", va="center", fontsize=7, color="#555")
    ax.set_yticks([])
    ax.set_xlabel("% of answers preferring the first")
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)


def human_study_figure(
    panels: Mapping[int, Sequence[ChartRow] | None], title: str, labels: Mapping[str, str] = SOURCE_LABELS
) -> Figure:
    """Study 1 and study 2 side by side (a study without rows says "not collected")."""
    fig = Figure(figsize=(10, 2.8))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2)
    fig.subplots_adjust(left=0.17, right=0.96, wspace=0.62, bottom=0.22, top=0.78)
    for ax, study in zip(axes, (1, 2), strict=True):
        rows = panels.get(study)
        heading = PAPER_HUMAN_STUDY[study]["title"]
        if rows is None:
            ax.set_title(heading, fontsize=10)
            ax.text(0.5, 0.5, "not collected", ha="center", va="center", transform=ax.transAxes, color="#777")
            ax.set_axis_off()
        else:
            preference_panel(ax, rows, heading, labels)
    fig.suptitle(title, fontsize=11)
    return fig


def paper_figure() -> Figure:
    """The paper's chart, from the percentages its text reports."""
    return human_study_figure({1: paper_rows(1), 2: paper_rows(2)}, "Paper (reported)")


def results_figure(results: Mapping[int, Mapping], title: str = "Ours") -> Figure:
    """The same chart from analysis results, keyed by study (Wilson 95 % intervals as error bars)."""
    panels: dict[int, Sequence[ChartRow] | None] = {1: None, 2: None}
    for study, result in results.items():
        panels[int(study)] = observed_rows(result)
    if any(r["_meta"]["simulated"] for r in results.values()):
        title += " (SIMULATED raters)"
    return human_study_figure(panels, title)


def video_frames(path: str | Path, fractions: Sequence[float]) -> list[np.ndarray]:
    """Frames of a video at the given fractions of its length (RGB uint8)."""
    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    w, h = meta["size"]
    frames = [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in reader]
    if not frames:
        raise ValueError(f"{path}: no frames")
    return [frames[min(len(frames) - 1, int(f * len(frames)))] for f in fractions]


def source_stills(
    study_dir: str | Path,
    key: StudyKey,
    example_id: str,
    fractions: Sequence[float] = (0.1, 0.4, 0.7, 0.95),
    labels: Mapping[str, str] = SOURCE_LABELS,
) -> Figure:
    """The researcher's view of one example: a row of stills per source, from the clips raters see
    (same camera and style for every source; the rater never sees these labels)."""
    clips: dict[str, str] = {}
    for q in key.questions:
        if q.example_id == example_id:
            clips.setdefault(q.source_left, q.clip_left)
            clips.setdefault(q.source_right, q.clip_right)
    if not clips:
        raise ValueError(f"example {example_id!r} is not in the key")
    order = [s for s in [*key.source_names, ATTENTION_SOURCE] if s in clips]
    rows = {s: video_frames(Path(study_dir) / RATER_DIR / clips[s], fractions) for s in order}
    h, w = rows[order[0]][0].shape[:2]
    fig = Figure(figsize=(1.6 * len(fractions) * w / h, 1.6 * len(order)))
    FigureCanvasAgg(fig)
    axes = fig.subplots(len(order), len(fractions), squeeze=False)
    for r, s in enumerate(order):
        for c, frame in enumerate(rows[s]):
            ax = axes[r][c]
            ax.imshow(frame)
            ax.set_xticks([])
            ax.set_yticks([])
            if c == 0:
                ax.set_ylabel(labels.get(s, s), fontsize=8)
            if r == 0:
                ax.set_title(f"{int(100 * fractions[c])} %", fontsize=8)
    fig.subplots_adjust(left=0.12, right=0.99, top=0.92, bottom=0.01, wspace=0.03, hspace=0.05)
    return fig
