"""Input handling shared by the matplotlib and meshcat views: clips or joint arrays -> arrays, labels, colours."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from jaxtyping import Float
from matplotlib.colors import to_hex

from egoego_lib.conventions import FPS, NUM_JOINTS, PARENTS, assert_shape
from egoego_lib.motion.clip import MotionClip

ClipLike = MotionClip | Float[np.ndarray, "T 22 3"]
"""A clip to draw: a :class:`MotionClip` or bare world joint positions (T, 22, 3)."""

PALETTE: tuple[str, ...] = (
    "#1f77b4",  # blue   (ground truth, by habit)
    "#d62728",  # red    (prediction)
    "#2ca02c",
    "#ff7f0e",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#17becf",
)
"""Default clip colours, in order: distinct in colour and in lightness."""

BONES: tuple[tuple[int, int], ...] = tuple((p, j) for j, p in enumerate(PARENTS) if p >= 0)
"""The 21 (parent, child) joint pairs of the SMPL-22 tree."""


def resolve_clips(
    clips: Sequence[ClipLike], labels: Sequence[str] | None, fps: float | None
) -> tuple[list[np.ndarray], list[str], float]:
    """Joint arrays (float64, (T_k, 22, 3)), one label per clip and the common frame rate.

    ``fps=None`` takes the clips' own rate (all :class:`MotionClip` inputs must agree), or
    :data:`~egoego_lib.conventions.FPS` for bare arrays.
    """
    if len(clips) == 0:
        raise ValueError("clips: need at least one clip (a MotionClip or a (T, 22, 3) joint array)")
    arrays: list[np.ndarray] = []
    rates: set[float] = set()
    names: list[str] = []
    for k, clip in enumerate(clips):
        if isinstance(clip, MotionClip):
            joints = np.asarray(clip.joints, dtype=np.float64)
            rates.add(float(clip.fps))
            names.append(clip.name or f"clip {k}")
        else:
            joints = np.asarray(clip, dtype=np.float64)
            assert_shape(f"clips[{k}]", joints, (None, NUM_JOINTS, 3))
            names.append(f"clip {k}")
        if joints.shape[0] == 0:
            raise ValueError(f"clips[{k}]: zero frames")
        if not np.isfinite(joints).all():
            raise ValueError(f"clips[{k}]: joints contain NaN or Inf")
        arrays.append(joints)
    if labels is not None:
        if len(labels) != len(arrays):
            raise ValueError(f"labels: got {len(labels)} labels for {len(arrays)} clips")
        names = [str(label) for label in labels]
    if fps is None:
        if len(rates) > 1:
            raise ValueError(f"clips have different fps {sorted(rates)}; resample them or pass fps=")
        fps = rates.pop() if rates else float(FPS)
    if not fps > 0:
        raise ValueError(f"fps must be positive, got {fps}")
    return arrays, names, float(fps)


def resolve_colors(colors: Sequence[str] | None, n: int) -> list[str]:
    """``n`` hex colours: the given ones (any matplotlib colour spec) or the :data:`PALETTE` cycle."""
    if colors is None:
        return [PALETTE[k % len(PALETTE)] for k in range(n)]
    if len(colors) != n:
        raise ValueError(f"colors: got {len(colors)} colours for {n} clips")
    return [to_hex(c) for c in colors]


def frame_of(joints: np.ndarray, i: int) -> np.ndarray:
    """Frame ``i`` of a clip; a clip shorter than the animation holds its last frame."""
    return joints[min(i, joints.shape[0] - 1)]
