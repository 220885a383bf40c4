"""Skeleton filmstrips: rows of 2D stick figures, one row per motion (a method, a diffusion step, ...) and
one column per moment, as the paper's qualitative figures (Fig. 5) lay them out.

Every pose is drawn from the side: projected on the vertical plane that faces one reference pose (by
default the first row's first; its hips' left-right axis is the viewing direction), each centred on its own pelvis so the cells line up,
with the floor (z = 0) as a grey line. Left limbs are drawn in the row's colour, right limbs darker.
This shows poses (a diffusion step, a sample); to compare methods where they are in the world (a drift
walks out of its cell), use :func:`egoego_lib.viz.compare.skeleton_filmstrip`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from jaxtyping import Float
from matplotlib.figure import Figure

from egoego_lib.conventions import JOINT_INDEX, NUM_JOINTS, PELVIS, assert_shape
from egoego_lib.viz._clips import BONES

Array = np.ndarray
_RIGHT = {j for name, j in JOINT_INDEX.items() if name.startswith("right")}


def plot_bones_2d(
    ax, x: Float[Array, " 22"], y: Float[Array, " 22"], color: str, right_color: str | None = None, **line
) -> None:
    """The skeleton's bones as 2D lines through the joints' ``x``, ``y`` (right limbs in ``right_color``
    when given); ``line`` goes to ``ax.plot`` (``lw``, ``alpha``, ...)."""
    for parent, child in BONES:
        c = right_color if right_color is not None and child in _RIGHT else color
        ax.plot(x[[parent, child]], y[[parent, child]], color=c, **line)


def side_axes(pose: Float[Array, "22 3"]) -> tuple[Float[Array, " 3"], Float[Array, " 3"]]:
    """(forward, up) of the side view of ``pose``: forward is horizontal, perpendicular to its hips."""
    lateral = pose[JOINT_INDEX["left_hip"]] - pose[JOINT_INDEX["right_hip"]]
    lateral[2] = 0.0
    n = np.linalg.norm(lateral)
    lateral = lateral / n if n > 1e-6 else np.array([1.0, 0.0, 0.0])
    up = np.array([0.0, 0.0, 1.0])
    return np.cross(lateral, up), up


def plot_filmstrip(
    rows: Sequence[tuple[str, Float[Array, "N 22 3"]]],
    column_titles: Sequence[str],
    *,
    colors: Sequence[str] | None = None,
    cell: float = 1.3,
    title: str | None = None,
    view_from: Float[Array, "22 3"] | None = None,
) -> Figure:
    """A grid of side-view skeletons: ``rows`` of (label, poses ``(N, 22, 3)``), the same N for every row,
    titled per column. The view faces ``view_from`` (default: the first row's first pose). Returns the
    figure (show it with ``Figures.show``)."""
    if not rows:
        raise ValueError("a filmstrip needs at least one row")
    n = len(column_titles)
    for label, poses in rows:
        assert_shape(f"filmstrip row {label!r}", np.asarray(poses), (n, NUM_JOINTS, 3))
    reference = rows[0][1][0] if view_from is None else view_from
    forward, up = side_axes(np.asarray(reference, dtype=np.float64))
    heights = [np.asarray(p)[..., 2] for _, p in rows]
    top = max(1.9, float(max(h.max() for h in heights)) + 0.1)
    bottom = min(-0.05, float(min(h.min() for h in heights)) - 0.05)
    fig = Figure(
        figsize=(cell * n + 1.2, cell * 1.45 * len(rows) + (0.4 if title else 0)), layout="constrained"
    )
    axes = fig.subplots(len(rows), n, squeeze=False)
    for r, (label, poses) in enumerate(rows):
        color = colors[r] if colors else f"C{r}"
        for c in range(n):
            ax = axes[r, c]
            pose = np.asarray(poses[c], dtype=np.float64)
            x = (pose - pose[PELVIS]) @ forward
            z = pose @ up
            ax.axhline(0.0, color="#b0b0b0", lw=1)
            plot_bones_2d(ax, x, z, color, "#333333", lw=1.6, solid_capstyle="round")
            ax.set(xlim=(-0.8, 0.8), ylim=(bottom, top), aspect="equal", xticks=[], yticks=[])
            for side in ("top", "right", "bottom", "left"):
                ax.spines[side].set_visible(False)
            if r == 0:
                ax.set_title(column_titles[c], fontsize=8)
            if c == 0:
                ax.set_ylabel(label, fontsize=8)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


__all__ = ["plot_bones_2d", "plot_filmstrip", "side_axes"]
