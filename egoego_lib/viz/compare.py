"""Video methods beside the truth, as notebook 55 shows them: a strip of egocentric frames, per-frame errors
(what a table's mean is the mean of), and skeleton filmstrips with a row per method (the paper's Fig. 5).

World z up, metres (:mod:`egoego_lib.conventions`). The per-frame errors use the metrics' own
preprocessing (:func:`egoego_lib.eval.metrics.zero_initial_head_xy`: prediction and truth each moved so
that their frame-0 head x, y is the origin), so their means over frames are the ``T_head``, ``MPJPE`` and
``O_head`` of :func:`~egoego_lib.eval.metrics.evaluate_motion` on the same frames.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from jaxtyping import Float, UInt8
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3DCollection

from egoego_lib.conventions import FPS, HEAD, NUM_JOINTS, PELVIS, assert_shape
from egoego_lib.eval.metrics import M_TO_MM, zero_initial_head_xy
from egoego_lib.viz._clips import resolve_colors
from egoego_lib.viz.skeleton import floor_grid_segments, plot_skeleton, set_equal_bounds

Array = np.ndarray
REFERENCE_COLOR = "#b8b8b8"
"""The ground truth drawn behind each method's body in :func:`skeleton_filmstrip`."""


def per_frame_errors(
    pred_joints: Float[Array, "*N T 22 3"],
    gt_joints: Float[Array, "T 22 3"],
    pred_head_R: Float[Array, "*N T 3 3"] | None = None,
    gt_head_R: Float[Array, "T 3 3"] | None = None,
) -> dict[str, Float[Array, " T"]]:
    """``T_head`` and ``MPJPE`` per frame (mm) and, with the head rotations, ``O_head`` per frame
    (``‖I − R_pred R_gtᵀ‖_F``, unitless), after the metrics' preprocessing (module docstring). With a
    leading sample axis (N body samples of one head track), each frame's error is the mean over samples, as
    the evaluations report single-sample numbers."""
    jp = np.asarray(pred_joints, np.float64)
    if jp.ndim == 4:
        Rs = [None] * len(jp) if pred_head_R is None else list(np.asarray(pred_head_R, np.float64))
        each = [per_frame_errors(j, gt_joints, R, gt_head_R) for j, R in zip(jp, Rs, strict=True)]
        return {k: np.mean([e[k] for e in each], axis=0) for k in each[0]}
    jp = zero_initial_head_xy(jp)
    jg = zero_initial_head_xy(np.asarray(gt_joints, np.float64))
    assert_shape("gt_joints", jg, jp.shape)
    rel_p, rel_g = jp - jp[:, PELVIS : PELVIS + 1], jg - jg[:, PELVIS : PELVIS + 1]
    out = {
        "T_head": np.linalg.norm(jp[:, HEAD] - jg[:, HEAD], axis=-1) * M_TO_MM,
        "MPJPE": np.linalg.norm(rel_p - rel_g, axis=-1).mean(axis=-1) * M_TO_MM,
    }
    if pred_head_R is not None and gt_head_R is not None:
        Rp, Rg = np.asarray(pred_head_R, np.float64), np.asarray(gt_head_R, np.float64)
        assert_shape("pred_head_R", Rp, (len(jp), 3, 3))
        assert_shape("gt_head_R", Rg, (len(jp), 3, 3))
        out["O_head"] = np.linalg.norm(np.eye(3) - Rp @ np.swapaxes(Rg, -1, -2), axis=(-2, -1))
    return out


def frame_strip(
    frames: UInt8[Array, "T H W 3"], indices: Sequence[int], fps: float = FPS, width: float = 13.0
) -> Figure:
    """The video frames at ``indices`` side by side, each titled with its time."""
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise ValueError(f"frames: need (T, H, W, 3) RGB, got {frames.shape}")
    bad = [i for i in indices if not 0 <= i < len(frames)]
    if not indices or bad:
        raise ValueError(f"indices: need frame numbers in 0 .. {len(frames) - 1}, got {list(indices)}")
    h, w = frames.shape[1:3]
    n = len(indices)
    fig = Figure(figsize=(width, width / n * h / w + 0.4))
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, n, squeeze=False)[0]
    for ax, i in zip(axes, indices, strict=True):
        ax.imshow(frames[i])
        ax.set_title(f"frame {i} ({i / fps:.1f} s)", fontsize=9)
        ax.set_axis_off()
    fig.tight_layout(pad=0.3)
    return fig


def _floor(ax, lo: Array, hi: Array, spacing: float = 0.5) -> None:
    ax.add_collection3d(
        Line3DCollection(floor_grid_segments(lo, hi, spacing), colors="#dddddd", linewidths=0.6)
    )


def skeleton_filmstrip(
    bodies: Mapping[str, Float[Array, "T 22 3"]],
    times: Sequence[int],
    reference: str | None = None,
    colors: Sequence[str] | None = None,
    box: float = 2.4,
    cell: float = 1.5,
    fps: float = FPS,
    elev: float = 12.0,
    azim: float = -60.0,
) -> Figure:
    """A row per entry of ``bodies`` (label -> joints), a column per frame of ``times``.

    Every cell of a column shows the same ``box``-metre cube of the world, centred under the ``reference``
    body's pelvis at that frame (default: the first entry, e.g. the ground truth), so a method that drifts
    walks out of its cell; each other row draws the reference in light grey behind the method's body.
    """
    if not bodies:
        raise ValueError("bodies: need at least one {label: (T, 22, 3) joints}")
    arrays = {k: np.asarray(v, np.float64) for k, v in bodies.items()}
    for k, v in arrays.items():
        assert_shape(f"bodies[{k!r}]", v, (None, NUM_JOINTS, 3))
    ref_label = reference or next(iter(arrays))
    if ref_label not in arrays:
        raise ValueError(f"reference {ref_label!r} is not one of {list(arrays)}")
    ref = arrays[ref_label]
    T = min(len(v) for v in arrays.values())
    bad = [t for t in times if not 0 <= t < T]
    if not times or bad:
        raise ValueError(f"times: need frames in 0 .. {T - 1} (every body has them), got {list(times)}")
    palette = resolve_colors(colors, len(arrays))
    rows, cols = len(arrays), len(times)
    fig = Figure(figsize=(cell * cols + 0.8, cell * rows))
    FigureCanvasAgg(fig)
    top = max(2.0, float(max(v[list(times), :, 2].max() for v in arrays.values())) + 0.1)
    for r, ((label, joints), color) in enumerate(zip(arrays.items(), palette, strict=True)):
        for c, t in enumerate(times):
            ax = fig.add_subplot(rows, cols, r * cols + c + 1, projection="3d")
            centre = ref[t, PELVIS, :2]
            lo = np.array([centre[0] - box / 2, centre[1] - box / 2, 0.0])
            hi = np.array([centre[0] + box / 2, centre[1] + box / 2, top])
            _floor(ax, lo, hi)
            if label != ref_label:
                plot_skeleton(ax, ref[t], REFERENCE_COLOR, linewidth=1.5, markersize=1.5, set_limits=False)
            plot_skeleton(ax, joints[t], color, linewidth=1.8, markersize=2.0, set_limits=False)
            set_equal_bounds(ax, lo, hi, zoom=1.25)
            ax.view_init(elev=elev, azim=azim)
            ax.set_axis_off()
            if r == 0:
                ax.set_title(f"{t / fps:.1f} s", fontsize=9)
        fig.text(0.005, 1 - (r + 0.5) / rows, label, rotation=90, va="center", fontsize=10, color=color)
    fig.subplots_adjust(left=0.03, right=1, bottom=0, top=0.95, wspace=0, hspace=0)
    return fig


__all__ = ["REFERENCE_COLOR", "frame_strip", "per_frame_errors", "skeleton_filmstrip"]
