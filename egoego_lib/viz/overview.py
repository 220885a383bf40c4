"""The EgoEgo pipeline as boxes and arrows (the paper's Fig. 2), each box tagged with the workbook notebook
that builds or studies it. Drawn with matplotlib only (data coordinates: x 0-13, y 0-5.8)."""

from __future__ import annotations

from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from egoego_lib.viz.diagrams import Arrow, Box, draw_diagram

STAGE1 = "#dbe9f6"
STAGE2 = "#fde2c8"
DATA = "#e4f2df"
EVAL = "#eeeeee"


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
    draw_diagram(ax, boxes, arrows)
    return fig


__all__ = ["PIPELINE_ARROWS", "PIPELINE_BOXES", "Arrow", "Box", "pipeline_figure"]
