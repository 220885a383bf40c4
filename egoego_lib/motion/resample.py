"""Resampling motion in time: positions linearly, rotations by slerp, joints re-derived by FK."""

from __future__ import annotations

import numpy as np
from jaxtyping import Float

from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.geometry.rotations import matrix_to_quat, quat_slerp, quat_to_matrix


def resample_times(num_frames: int, src_fps: float, dst_fps: float) -> np.ndarray:
    """Source-frame coordinates (fractional) of the destination frames covering the clip."""
    if num_frames < 1:
        raise ValueError("cannot resample an empty clip")
    duration = (num_frames - 1) / src_fps
    n = int(np.floor(duration * dst_fps + 1e-6)) + 1
    return np.arange(n) * (src_fps / dst_fps)


def resample_rotations(rot: Float[np.ndarray, "T J 3 3"], u: np.ndarray) -> Float[np.ndarray, "N J 3 3"]:
    """Slerp per joint at fractional frame positions ``u``."""
    i0 = np.clip(np.floor(u).astype(int), 0, len(rot) - 1)
    i1 = np.clip(i0 + 1, 0, len(rot) - 1)
    frac = (u - i0)[:, None]
    q = matrix_to_quat(rot)
    return quat_to_matrix(quat_slerp(q[i0], q[i1], np.broadcast_to(frac, q[i0].shape[:-1])))


def resample_linear(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    i0 = np.clip(np.floor(u).astype(int), 0, len(x) - 1)
    i1 = np.clip(i0 + 1, 0, len(x) - 1)
    frac = (u - i0).reshape((-1,) + (1,) * (x.ndim - 1))
    return (1.0 - frac) * x[i0] + frac * x[i1]


def resample_motion(
    rotations: Float[np.ndarray, "T 22 3 3"], root: Float[np.ndarray, "T 3"], src_fps: float, dst_fps: float
) -> tuple[Float[np.ndarray, "N 22 3"], Float[np.ndarray, "N 22 3 3"]]:
    """Canonical-skeleton motion at ``dst_fps``: returns ``(joints, rotations)``."""
    if abs(src_fps - dst_fps) < 1e-6:
        rot = np.asarray(rotations, dtype=np.float64)
        return joints_from_global(rot, np.asarray(root, dtype=np.float64)), rot
    u = resample_times(len(rotations), src_fps, dst_fps)
    rot = resample_rotations(np.asarray(rotations, dtype=np.float64), u)
    r = resample_linear(np.asarray(root, dtype=np.float64), u)
    return joints_from_global(rot, r), rot
