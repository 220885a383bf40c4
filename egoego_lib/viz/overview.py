"""The EgoEgo pipeline as boxes and arrows (the paper's Fig. 2), each box tagged with the workbook notebook
that builds or studies it. Drawn with matplotlib only (data coordinates: x 0-13, y 0-5.8)."""

from __future__ import annotations

from dataclasses import dataclass

from matplotlib.figure import Figure
from matplotlib.patches import FancyArrowPatch, FancyBboxPatch, Rectangle

STAGE1 = "#dbe9f6"
STAGE2 = "#fde2c8"
DATA = "#e4f2df"
EVAL = "#eeeeee"


@dataclass(frozen=True)
class Box:
    """One box: its text, the notebook that builds it (``None``: an input or output), centre and size."""

    key: str
    text: str
    notebook: str | None
    x: float
    y: float
    color: str = STAGE1
    w: float = 1.9
    h: float = 0.95


@dataclass(frozen=True)
class Arrow:
    """An arrow from box ``src`` to box ``dst``, with a label and a bend (``rad``, 0 = straight)."""

    src: str
    dst: str
    label: str = ""
    rad: float = 0.0
    style: str = "-|>"
    at: tuple[float, float] | None = None
    """Where the label goes (default: just above the arrow's midpoint)."""


PIPELINE_BOXES: tuple[Box, ...] = (
    Box("ares", "ARES: mocap in rooms,\nrendered from the head", "10", 1.0, 0.75, DATA),
    Box("video", "egocentric video\n(head camera)", None, 1.0, 3.1, "white"),
    Box("slam", "monocular SLAM\ncamera track, Sim(3) gauge", "20", 3.4, 4.3),
    Box("flow", "optical flow\n(DIS; paper: RAFT)", "20", 3.4, 1.9),
    Box("gravity", "GravityNet\nup vector", "30", 5.8, 4.3),
    Box("headnet", "HeadNet\nangular velocity, steps", "40", 5.8, 1.9),
    Box("hybrid", "hybrid head pose\nscale s, gravity, rotations", "40", 8.2, 3.1),
    Box("diffusion", "conditional diffusion\nbody from head", "50", 10.4, 3.1, STAGE2, w=1.8),
    Box("body", "full-body\nmotion", None, 12.3, 3.1, "white", w=1.2),
    Box("e2e", "end to end: video -> body,\nvs the video baselines", "55", 4.6, 0.75, EVAL, w=2.4),
    Box("tables", "Tables 1-5\nvs the paper", "60", 7.9, 0.75, EVAL, w=1.7),
    Box("study", "human study\n(pairwise preferences)", "70", 10.6, 0.75, EVAL, w=2.0),
)
"""Fig. 2's boxes, left to right, plus the synthetic data (10) and the evaluation notebooks (55, 60, 70)."""

PIPELINE_ARROWS: tuple[Arrow, ...] = (
    Arrow("ares", "video", "renders"),
    Arrow("video", "slam"),
    Arrow("video", "flow"),
    Arrow("slam", "gravity", "head poses"),
    Arrow("flow", "headnet", "flow features"),
    Arrow("slam", "hybrid", "translation", rad=-0.42, at=(7.75, 4.95)),
    Arrow("gravity", "hybrid", "up", at=(7.25, 3.95)),
    Arrow("headnet", "hybrid", "steps, omega", at=(7.45, 2.15)),
    Arrow("hybrid", "diffusion", "head pose"),
    Arrow("diffusion", "body"),
)


def _anchor(box: Box, towards: Box) -> tuple[float, float]:
    """Where an arrow leaves / enters ``box``: the middle of a side facing ``towards`` (left or right when
    the boxes do not overlap horizontally, else top or bottom)."""
    dx, dy = towards.x - box.x, towards.y - box.y
    if abs(dx) > (box.w + towards.w) / 2:
        return box.x + (box.w / 2 if dx > 0 else -box.w / 2), box.y
    return box.x, box.y + (box.h / 2 if dy > 0 else -box.h / 2)


def pipeline_figure(
    boxes: tuple[Box, ...] = PIPELINE_BOXES,
    arrows: tuple[Arrow, ...] = PIPELINE_ARROWS,
    figsize: tuple[float, float] = (13, 5.6),
) -> Figure:
    """The pipeline figure: stage 1 (blue band) and stage 2 (orange band) above, data and evaluation below;
    each box carries its notebook number in a black tag at its top-left corner."""
    fig = Figure(figsize=figsize)
    ax = fig.add_axes((0, 0, 1, 1))
    ax.set_xlim(0, 13)
    ax.set_ylim(0, 5.8)
    ax.axis("off")
    for x0, x1, color, title in (
        (2.2, 9.3, STAGE1, "stage 1: head pose from video (trained on video + head poses)"),
        (9.4, 12.95, STAGE2, "stage 2: body from head (trained on mocap only)"),
    ):
        ax.add_patch(Rectangle((x0, 1.3), x1 - x0, 4.4, color=color, alpha=0.35, lw=0))
        ax.text((x0 + x1) / 2, 5.66, title, ha="center", va="top", fontsize=9, style="italic")
    by_key = {b.key: b for b in boxes}
    for a in arrows:
        src, dst = by_key[a.src], by_key[a.dst]
        start, end = _anchor(src, dst), _anchor(dst, src)
        if a.rad:  # a bent arrow leaves from the top and lands on the top
            start, end = (src.x, src.y + src.h / 2), (dst.x, dst.y + dst.h / 2)
        ax.add_patch(
            FancyArrowPatch(
                start,
                end,
                arrowstyle=a.style,
                mutation_scale=12,
                lw=1.2,
                color="0.25",
                connectionstyle=f"arc3,rad={a.rad}",
                shrinkA=2,
                shrinkB=2,
            )
        )
        if a.label:
            mx, my = a.at or ((start[0] + end[0]) / 2, (start[1] + end[1]) / 2 + 0.08)
            ax.text(mx, my, a.label, ha="center", va="bottom", fontsize=7, color="0.2")
    for b in boxes:
        ax.add_patch(
            FancyBboxPatch(
                (b.x - b.w / 2, b.y - b.h / 2),
                b.w,
                b.h,
                boxstyle="round,pad=0.02,rounding_size=0.08",
                fc=b.color if b.color != STAGE1 else "white",
                ec="0.2",
                lw=1.0,
            )
        )
        ax.text(b.x, b.y, b.text, ha="center", va="center", fontsize=8)
        if b.notebook is not None:
            ax.text(
                b.x - b.w / 2 + 0.02,
                b.y + b.h / 2 - 0.02,
                b.notebook,
                ha="center",
                va="center",
                fontsize=8,
                fontweight="bold",
                color="white",
                bbox={"boxstyle": "round,pad=0.2", "fc": "black", "ec": "black"},
            )
    return fig


__all__ = ["PIPELINE_ARROWS", "PIPELINE_BOXES", "Arrow", "Box", "pipeline_figure"]
