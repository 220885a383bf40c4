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


def _rodrigues(a: Array, b: Array) -> Array:
    """``R = I + [v]x + [v]x² / (1 + c)`` with ``v = a × b``, ``c = a · b``; well conditioned for c ≥ 0."""
    v = np.cross(a, b)
    c = np.sum(a * b, axis=-1)
    vx = np.zeros((*v.shape[:-1], 3, 3))
    vx[..., 0, 1], vx[..., 0, 2] = -v[..., 2], v[..., 1]
    vx[..., 1, 0], vx[..., 1, 2] = v[..., 2], -v[..., 0]
    vx[..., 2, 0], vx[..., 2, 1] = -v[..., 1], v[..., 0]
    return np.eye(3) + vx + vx @ vx / (1.0 + c)[..., None, None]


def rotation_between(a: Float[Array, "... 3"], b: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """The smallest rotation ``R`` with ``R @ â = b̂`` (Rodrigues).

    For antiparallel vectors the axis is any unit vector perpendicular to ``a`` (a rotation by π).
    """
    a = _unit(np.asarray(a, dtype=np.float64))
    b = _unit(np.asarray(b, dtype=np.float64))
    a, b = np.broadcast_arrays(a, b)
    # Rodrigues divides by 1 + a·b, which loses all precision near antiparallel vectors. For obtuse pairs
    # use R = R(-a -> b) · P, with P the π rotation about k = unit(a × b) made exactly perpendicular to a
    # (P a = -a). Both factors turn about the same axis, so the product is still the smallest rotation.
    obtuse = np.sum(a * b, axis=-1) < 0.0
    R = _rodrigues(np.where(obtuse[..., None], -a, a), b)
    if np.any(obtuse):
        aa, bb = a[obtuse], b[obtuse]
        k = np.cross(aa, bb)
        k -= np.sum(k * aa, axis=-1, keepdims=True) * aa
        # (anti)parallel within rounding: any axis perpendicular to a will do
        helper = np.where(np.abs(aa[:, :1]) < 0.9, np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]))
        degenerate = np.linalg.norm(k, axis=-1) < 1e-12
        k = np.where(degenerate[:, None], np.cross(aa, helper), k)
        k /= np.linalg.norm(k, axis=-1, keepdims=True)
        P = 2.0 * k[:, :, None] * k[:, None, :] - np.eye(3)
        R[obtuse] = R[obtuse] @ P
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
