"""Vector alignment, gravity alignment and yaw (heading about the world z axis)."""

from __future__ import annotations

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import UP

Array = np.ndarray


def _unit(v: Array) -> Array:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    if np.any(n < 1e-12):
        raise ValueError("cannot normalise a zero-length vector")
    return v / n


def rotation_between(a: Float[Array, "... 3"], b: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """The smallest rotation ``R`` with ``R @ â = b̂`` (Rodrigues).

    For antiparallel vectors the axis is any unit vector perpendicular to ``a`` (a rotation by π).
    """
    a = _unit(np.asarray(a, dtype=np.float64))
    b = _unit(np.asarray(b, dtype=np.float64))
    a, b = np.broadcast_arrays(a, b)
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    # Rodrigues with k = v/|v|, sin = |v|, cos = c:  R = I + [v]x + [v]x^2 / (1 + c)
    vx = np.zeros((*v.shape[:-1], 3, 3))
    vx[..., 0, 1], vx[..., 0, 2] = -v[..., 2], v[..., 1]
    vx[..., 1, 0], vx[..., 1, 2] = v[..., 2], -v[..., 0]
    vx[..., 2, 0], vx[..., 2, 1] = -v[..., 1], v[..., 0]
    anti = c < -1.0 + 1e-9
    denom = np.where(anti, 1.0, 1.0 + c)
    R = np.eye(3) + vx + vx @ vx / denom[..., None, None]
    if np.any(anti):
        # π rotation about an axis perpendicular to a: R = 2 k kᵀ - I
        aa = a[anti]
        helper = np.where(np.abs(aa[:, :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        k = _unit(np.cross(aa, helper))
        R[anti] = 2.0 * k[:, :, None] * k[:, None, :] - np.eye(3)
    return R


def gravity_alignment(up_estimate: Float[Array, "3"]) -> Float[Array, "3 3"]:
    """Rotation that takes an estimated up vector (in some frame) onto the world +z."""
    return rotation_between(np.asarray(up_estimate, dtype=np.float64), UP)


def yaw_rotation(yaw: Float[Array, "..."]) -> Float[Array, "... 3 3"]:
    """Rotation by ``yaw`` radians about the world z axis."""
    yaw = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(yaw), np.sin(yaw)
    R = np.zeros((*yaw.shape, 3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    R[..., 2, 2] = 1.0
    return R


def yaw_of_direction(v: Float[Array, "... 3"]) -> Float[Array, "..."]:
    """Heading angle of a vector's xy projection, measured from world +x towards +y."""
    v = np.asarray(v, dtype=np.float64)
    if np.any(np.hypot(v[..., 0], v[..., 1]) < 1e-9):
        raise ValueError("direction is vertical: its heading is undefined")
    return np.arctan2(v[..., 1], v[..., 0])
