"""Skeleton figures and videos with matplotlib (Agg, no display needed).

World z up, metres (:mod:`egoego_lib.conventions`). Bones follow :data:`~egoego_lib.conventions.PARENTS`.

* :func:`plot_skeleton` draws one pose on a 3D axis and returns its artists, which
  :func:`update_skeleton` moves (so a video redraws lines instead of rebuilding them).
* :func:`animate_clips` writes an ``.mp4`` (H.264, ffmpeg from ``imageio-ffmpeg``) or a ``.gif``
  (Pillow) of one or more clips overlaid, e.g. ground truth against a prediction.
* :func:`plot_trajectories` is the top-down (xy) view of head or root paths.

Speed: the defaults (``figsize=(4, 4)``, ``dpi=80``: 320 x 320 px, axes hidden, floor grid drawn as
lines) write a 300-frame, two-clip video in about 6 s (mp4) / 9 s (gif) on 2 CPU cores; the time
is matplotlib's 3D redraw, roughly proportional to pixels, and ``show_axes=True`` roughly triples
it. Use ``stride`` to skip frames for long clips (playback stays real time).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import imageio_ffmpeg
import matplotlib
import numpy as np
from jaxtyping import Float
from matplotlib.animation import FFMpegWriter, FuncAnimation, PillowWriter
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from mpl_toolkits.mplot3d.art3d import Line3D, Line3DCollection
from mpl_toolkits.mplot3d.axes3d import Axes3D

from egoego_lib.conventions import HEAD, NUM_JOINTS, PELVIS, assert_shape
from egoego_lib.progress import tqdm
from egoego_lib.viz._clips import BONES, ClipLike, frame_of, resolve_clips, resolve_colors

FLOOR_GRID_SPACING = 0.5
"""Metres between floor grid lines in :func:`animate_clips` (the only scale shown when axes are hidden)."""

_FLOOR_COLOR = "#b0b0b0"


@dataclass
class SkeletonArtists:
    """What :func:`plot_skeleton` drew: move it with :func:`update_skeleton`."""

    bones: Line3DCollection
    joints: Line3D


def _bone_segments(joints: Float[np.ndarray, "22 3"]) -> Float[np.ndarray, "21 2 3"]:
    parents, children = zip(*BONES, strict=True)
    return np.stack([joints[list(parents)], joints[list(children)]], axis=1)


def plot_skeleton(
    ax: Axes3D,
    joints: Float[np.ndarray, "22 3"],
    color: str = "C0",
    *,
    label: str | None = None,
    linewidth: float = 2.0,
    markersize: float = 3.0,
    set_limits: bool = True,
) -> SkeletonArtists:
    """Draw one pose (bones as lines, joints as dots) on a 3D axis.

    ``set_limits`` gives the axis equal-aspect bounds around this pose and the floor (z = 0);
    turn it off when the caller sets bounds for several poses or frames.
    """
    joints = np.asarray(joints, dtype=np.float64)
    assert_shape("joints", joints, (NUM_JOINTS, 3))
    if not isinstance(ax, Axes3D):
        raise TypeError("plot_skeleton needs a 3D axis: fig.add_subplot(projection='3d')")
    bones = Line3DCollection(_bone_segments(joints), colors=color, linewidths=linewidth, label=label)
    ax.add_collection3d(bones, autolim=False)
    (dots,) = ax.plot(*joints.T, linestyle="none", marker="o", markersize=markersize, color=color)
    if set_limits:
        set_equal_bounds(ax, *motion_bounds([joints[None]]))
    return SkeletonArtists(bones=bones, joints=dots)


def update_skeleton(artists: SkeletonArtists, joints: Float[np.ndarray, "22 3"]) -> None:
    """Move the artists of :func:`plot_skeleton` to a new pose."""
    artists.bones.set_segments(_bone_segments(joints))
    artists.joints.set_data_3d(joints[:, 0], joints[:, 1], joints[:, 2])


def motion_bounds(
    arrays: Sequence[np.ndarray], margin: float = 0.15
) -> tuple[Float[np.ndarray, " 3"], Float[np.ndarray, " 3"]]:
    """Axis-aligned box (lo, hi) around every joint of every frame, padded, always containing the floor."""
    points = np.concatenate([a.reshape(-1, 3) for a in arrays])
    lo, hi = points.min(0) - margin, points.max(0) + margin
    lo[2] = min(lo[2], 0.0)
    return lo, hi


def set_equal_bounds(ax: Axes3D, lo: np.ndarray, hi: np.ndarray, zoom: float = 1.0) -> None:
    """Limits ``lo..hi`` with one metre the same length on every axis (box aspect = extents)."""
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.set_zlim(lo[2], hi[2])
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)), zoom=zoom)


def floor_grid_segments(lo: np.ndarray, hi: np.ndarray, spacing: float) -> list:
    """Floor (z = 0) grid lines on multiples of ``spacing``, ending exactly at the box edges."""
    xs = np.arange(np.ceil(lo[0] / spacing), np.floor(hi[0] / spacing) + 1) * spacing
    ys = np.arange(np.ceil(lo[1] / spacing), np.floor(hi[1] / spacing) + 1) * spacing
    return [((x, lo[1], 0.0), (x, hi[1], 0.0)) for x in xs] + [((lo[0], y, 0.0), (hi[0], y, 0.0)) for y in ys]


def _writer(out_path: Path, fps: float, bitrate: int | None) -> FFMpegWriter | PillowWriter:
    suffix = out_path.suffix.lower()
    if suffix == ".mp4":
        # yuv420p: the pixel format every player decodes (needs even width and height).
        return FFMpegWriter(fps=fps, codec="libx264", bitrate=bitrate, extra_args=["-pix_fmt", "yuv420p"])
    if suffix == ".gif":
        return PillowWriter(fps=fps)
    raise ValueError(f"out_path {out_path}: unknown video suffix {out_path.suffix!r}; use .mp4 or .gif")


def animate_clips(
    clips: Sequence[ClipLike],
    labels: Sequence[str] | None,
    out_path: str | Path,
    *,
    fps: float | None = None,
    stride: int = 1,
    title: str | None = None,
    trail_joint: int | None = HEAD,
    colors: Sequence[str] | None = None,
    view: Literal["fixed", "follow"] = "fixed",
    follow_size: float = 2.5,
    figsize: tuple[float, float] = (4.0, 4.0),
    dpi: int = 80,
    elev: float = 20.0,
    azim: float = -60.0,
    show_axes: bool = False,
    bitrate: int | None = None,
    progress: bool = True,
) -> Path:
    """Write an animation of the clips, overlaid, to ``out_path`` (``.mp4`` or ``.gif``) and return it.

    Args:
        clips: :class:`~egoego_lib.motion.clip.MotionClip` s or (T, 22, 3) world joint arrays; a
            shorter clip holds its last frame.
        labels: legend entries, one per clip (None: clip names, or "clip k").
        fps: frame rate of the clips (None: the clips' own rate, 30 for bare arrays). The video
            plays at ``fps / stride`` so it stays real time.
        stride: draw every ``stride``-th frame.
        title: text above the axes; the time in seconds is appended.
        trail_joint: draw this joint's path so far (default the head, 15); None for no trail.
        colors: one matplotlib colour per clip (None: the blue/red/... palette).
        view: "fixed" frames every joint of every frame; "follow" keeps a ``follow_size``-metre
            box centred on the clips' mean pelvis (better for long walks).
        figsize, dpi: figure size in inches and resolution; pixels = figsize * dpi (keep even for mp4).
        elev, azim: camera elevation and azimuth in degrees (matplotlib's ``view_init``).
        show_axes: draw ticks and panes (slower); otherwise the floor grid, one line every
            :data:`FLOOR_GRID_SPACING` m, gives the scale.
        bitrate: mp4 bitrate in kbit/s (None: ffmpeg's default quality).
        progress: show a tqdm bar while frames are written.
    """
    arrays, names, fps = resolve_clips(clips, labels, fps)
    palette = resolve_colors(colors, len(arrays))
    if stride < 1:
        raise ValueError(f"stride must be >= 1, got {stride}")
    if trail_joint is not None and not 0 <= trail_joint < NUM_JOINTS:
        raise ValueError(f"trail_joint must be a joint index in [0, {NUM_JOINTS}) or None, got {trail_joint}")
    if view not in ("fixed", "follow"):
        raise ValueError(f"view must be 'fixed' or 'follow', got {view!r}")
    out_path = Path(out_path)
    writer = _writer(out_path, fps / stride, bitrate)
    out_path.parent.mkdir(parents=True, exist_ok=True)

    num_frames = max(a.shape[0] for a in arrays)
    frames = list(range(0, num_frames, stride))
    lo, hi = motion_bounds(arrays)

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)  # draw with Agg, never through pyplot or a display
    ax = fig.add_subplot(projection="3d")
    fig.subplots_adjust(left=0, right=1, bottom=0, top=0.92 if title else 1)
    ax.view_init(elev=elev, azim=azim)
    if not show_axes:
        ax.set_axis_off()
    grid = Line3DCollection([], colors=_FLOOR_COLOR, linewidths=0.6)
    ax.add_collection3d(grid, autolim=False)
    # Without ticks and labels the box can fill more of the figure.
    set_view = _view_setter(ax, grid, arrays, lo, hi, view, follow_size, 1.0 if show_axes else 1.3)

    skeletons = [
        plot_skeleton(ax, frame_of(a, 0), color, label=name, set_limits=False)
        for a, name, color in zip(arrays, names, palette, strict=True)
    ]
    trails = []
    if trail_joint is not None:
        for color in palette:
            (trail,) = ax.plot([], [], [], color=color, linewidth=1.0, alpha=0.6, axlim_clip=True)
            trails.append(trail)
    if len(arrays) > 1 or labels is not None:
        ax.legend(loc="upper left", fontsize=7, frameon=False)
    heading = (
        fig.suptitle("", fontsize=8)
        if title
        else ax.text2D(0.98, 0.02, "", transform=ax.transAxes, ha="right", fontsize=7)
    )

    def draw(i: int) -> None:
        for a, skeleton in zip(arrays, skeletons, strict=True):
            update_skeleton(skeleton, frame_of(a, i))
        for a, trail in zip(arrays, trails, strict=False):  # no trails when trail_joint is None
            path = a[: min(i, a.shape[0] - 1) + 1, trail_joint]
            trail.set_data_3d(path[:, 0], path[:, 1], path[:, 2])
        set_view(i)
        heading.set_text(f"{title}   t = {i / fps:.2f} s" if title else f"t = {i / fps:.2f} s")

    animation = FuncAnimation(fig, draw, frames=frames, init_func=lambda: None, cache_frame_data=False)
    # Written under a temporary name (same suffix: ffmpeg picks the container from it) and renamed, so an
    # interrupted run never leaves a truncated video under the final name.
    partial = out_path.with_name(f".{out_path.stem}.partial{out_path.suffix}")
    try:
        with (
            matplotlib.rc_context({"animation.ffmpeg_path": imageio_ffmpeg.get_ffmpeg_exe()}),
            tqdm(
                total=len(frames), desc=f"writing {out_path.name}", unit="frame", disable=not progress
            ) as bar,
        ):
            animation.save(partial, writer=writer, dpi=dpi, progress_callback=lambda _i, _n: bar.update(1))
        os.replace(partial, out_path)
    finally:
        partial.unlink(missing_ok=True)
    return out_path


def _view_setter(
    ax: Axes3D,
    grid: Line3DCollection,
    arrays: Sequence[np.ndarray],
    lo: np.ndarray,
    hi: np.ndarray,
    view: str,
    size: float,
    zoom: float,
) -> Callable[[int], None]:
    """A per-frame callback that sets the axis bounds of the chosen view and the floor grid inside them."""

    def show(box_lo: np.ndarray, box_hi: np.ndarray) -> None:
        set_equal_bounds(ax, box_lo, box_hi, zoom)
        grid.set_segments(floor_grid_segments(box_lo, box_hi, FLOOR_GRID_SPACING))

    if view == "fixed":
        show(lo, hi)
        return lambda _i: None
    half = size / 2
    top = max(hi[2], size * 0.8)

    def follow(i: int) -> None:
        centre = np.mean([frame_of(a, i)[PELVIS] for a in arrays], axis=0)
        show(
            np.array([centre[0] - half, centre[1] - half, lo[2]]),
            np.array([centre[0] + half, centre[1] + half, top]),
        )

    follow(0)
    return follow


def plot_trajectories(
    ax: Axes | None,
    trajectories: Mapping[str, Float[np.ndarray, "T 3"]],
    *,
    colors: Sequence[str] | None = None,
    title: str | None = None,
    figsize: tuple[float, float] = (5.0, 5.0),
) -> Figure:
    """Top-down (xy) view of paths, e.g. head trajectories of ground truth and estimates.

    One line per trajectory (in ``ax.lines``, in order), a dot at its start, equal aspect,
    metres. With ``ax=None`` a new Agg figure is made; the figure is returned either way.
    """
    if not trajectories:
        raise ValueError("trajectories: need at least one {label: (T, 3) array}")
    if ax is None:
        fig = Figure(figsize=figsize)
        FigureCanvasAgg(fig)
        ax = fig.add_subplot()
    fig = ax.get_figure()
    assert isinstance(fig, Figure)
    palette = resolve_colors(colors, len(trajectories))
    for (label, path), color in zip(trajectories.items(), palette, strict=True):
        path = np.asarray(path, dtype=np.float64)
        assert_shape(f"trajectories[{label!r}]", path, (None, 3))
        ax.plot(path[:, 0], path[:, 1], color=color, linewidth=1.5, label=label)
        ax.scatter(path[:1, 0], path[:1, 1], color=color, s=16, zorder=3)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, linewidth=0.4, alpha=0.5)
    ax.legend(fontsize=8)
    if title:
        ax.set_title(title)
    return fig
