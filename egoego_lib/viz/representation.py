"""What stage 2's two representations do to one window (notebook 50, section 1): the 198 numbers per frame
and where the body sits in each representation's axes."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from jaxtyping import Float
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from egoego_lib.body import canonical_frame
from egoego_lib.body.head_relative import COND_DIMS, HeadWindowFrame, encode_body
from egoego_lib.conventions import HEAD, NUM_JOINTS, POS_DIMS, POSE_DIMS, assert_shape
from egoego_lib.viz.filmstrip import plot_bones_2d

Array = np.ndarray


def _layout(ax: Axes) -> None:
    """The 198-d frame vector as a bar: 22 x 3 positions, 22 x 6 rotations, the head's dims marked."""
    head_pos = (3 * HEAD, 3 * HEAD + 3)
    head_rot = (POS_DIMS + 6 * HEAD, POS_DIMS + 6 * HEAD + 6)
    for y, label, pos_text in (
        (1.6, "official", "positions, first head\npose's axes, min-max"),
        (0.4, "head_relative", "positions minus the\nhead's, z-scored"),
    ):
        ax.add_patch(Rectangle((0, y), POS_DIMS, 0.8, fc="#dbe9f6", ec="0.3"))
        ax.add_patch(Rectangle((POS_DIMS, y), POSE_DIMS - POS_DIMS, 0.8, fc="#fde2c8", ec="0.3"))
        for a, b in (head_pos, head_rot):
            ax.add_patch(Rectangle((a, y), b - a, 0.8, fc="#d62728", ec="none"))
        ax.text(-3, y + 0.4, label, ha="right", va="center", fontsize=8)
        ax.text(POS_DIMS / 2, y + 0.86, pos_text, ha="center", va="bottom", fontsize=6.5)
    ax.text(
        (POS_DIMS + POSE_DIMS) / 2,
        2.46,
        "22 rotations as 6D\n(two matrix columns)",
        ha="center",
        va="bottom",
        fontsize=6.5,
    )
    ax.text((POS_DIMS + POSE_DIMS) / 2, 1.26, "the same, yaw removed", ha="center", va="bottom", fontsize=6.5)
    ax.add_patch(Rectangle((POSE_DIMS + 8, 0.4), COND_DIMS, 0.8, fc="#e4f2df", ec="0.3"))
    ax.text(POSE_DIMS + 8 + COND_DIMS / 2, 1.4, f"+ {COND_DIMS}-d\ncondition", ha="center", fontsize=6.5)
    ax.set(xlim=(-60, POSE_DIMS + 30), ylim=(0, 3.2), xticks=[0, POS_DIMS, POSE_DIMS], yticks=[])
    ax.set_xlabel("dimension of the per-frame vector", fontsize=8)
    for side in ("top", "right", "left"):
        ax.spines[side].set_visible(False)
    ax.set_title("one frame = 198 numbers (red: the head's 9)", fontsize=9)


def representation_figure(
    joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"], frames: Sequence[int] | None = None
) -> Figure:
    """The vector layout, then the window's poses at ``frames`` (default: first, middle, last) as the
    world has them (top view), in the release's canonical axes (top view: the first head pose faces the
    same way and stands at x = y = 0 for every window), and head-relative (side view: every frame's body
    hangs under its own head at the origin, however far the window travels)."""
    j = np.asarray(joints, dtype=np.float64)
    R = np.asarray(rotations, dtype=np.float64)
    T = len(j)
    assert_shape("joints", j, (T, NUM_JOINTS, 3))
    assert_shape("rotations", R, (T, NUM_JOINTS, 3, 3))
    frames = list(frames) if frames is not None else [0, T // 2, T - 1]
    cano, _ = canonical_frame(j[0, HEAD], R[0, HEAD]).apply(j, R)
    rel = encode_body(j, R, j[:, HEAD], HeadWindowFrame.of(j[0, HEAD], R[0, HEAD]))[:, :POS_DIMS]
    rel = rel.reshape(T, NUM_JOINTS, 3)
    fig = Figure(figsize=(13, 3.6), layout="constrained")
    axes = fig.subplots(1, 4, width_ratios=[1.6, 1, 1, 1])
    _layout(axes[0])
    shades = np.linspace(0.35, 1.0, len(frames))
    for ax, data, dims, title in (
        (axes[1], j, (0, 1), "world (top view)"),
        (axes[2], cano, (0, 1), "official: first head pose's axes"),
        (axes[3], rel, (1, 2), "head_relative (side view)"),
    ):
        ax.plot(data[:, HEAD, dims[0]], data[:, HEAD, dims[1]], "k-", lw=1, label="head path")
        for f, a in zip(frames, shades, strict=True):
            plot_bones_2d(ax, data[f, :, dims[0]], data[f, :, dims[1]], "C0", lw=1.3, alpha=a)
        ax.plot(*data[frames[0], HEAD, list(dims)], "ro", ms=4, label="head, first frame")
        ax.set_aspect("equal", adjustable="datalim")
        ax.set_title(title, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.set_xlabel("xyz"[dims[0]] + " (m)", fontsize=8)
        ax.set_ylabel("xyz"[dims[1]] + " (m)", fontsize=8)
    axes[1].legend(fontsize=6, loc="best")
    return fig


__all__ = ["representation_figure"]
