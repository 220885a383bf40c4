"""Rotation representations: matrices, 6D, quaternions (wxyz) and axis-angle, batched over
leading dimensions.

numpy functions take and return float64 arrays of shape ``(..., 3, 3)``, ``(..., 6)``, ``(..., 4)``
or ``(..., 3)``. Conversions to and from quaternions and axis-angle go through scipy's
``Rotation`` (the well-tested library), with the scalar-first order of :mod:`egoego_lib.conventions`.
The 6D form is PyTorch3D's (first two rows of the matrix) and has torch twins in
:mod:`egoego_lib.geometry.torch_rotations`.
"""

from __future__ import annotations

import warnings

import numpy as np
from jaxtyping import Float
from scipy.spatial.transform import Rotation

Array = np.ndarray


def _batched(fn, x: Array, in_tail: int, out_tail: tuple[int, ...]) -> Array:
    """Apply a scipy function over the flattened leading dims of ``x``."""
    lead = x.shape[: x.ndim - in_tail]
    flat = x.reshape((-1, *x.shape[x.ndim - in_tail :]))
    out = fn(flat) if len(flat) else np.zeros((0, *out_tail))
    return out.reshape((*lead, *out_tail))


# --- 6D ----------------------------------------------------------------------------------------
def matrix_to_rot6d(R: Float[Array, "... 3 3"]) -> Float[Array, "... 6"]:
    """First two rows of ``R``, flattened (PyTorch3D ``matrix_to_rotation_6d``)."""
    R = np.asarray(R)
    return R[..., :2, :].reshape((*R.shape[:-2], 6)).copy()


def rot6d_to_matrix(d6: Float[Array, "... 6"]) -> Float[Array, "... 3 3"]:
    """Gram-Schmidt the two rows back into a rotation (PyTorch3D ``rotation_6d_to_matrix``)."""
    d6 = np.asarray(d6, dtype=np.float64)
    a1, a2 = d6[..., :3], d6[..., 3:]
    b1 = a1 / np.linalg.norm(a1, axis=-1, keepdims=True)
    a2 = a2 - np.sum(b1 * a2, axis=-1, keepdims=True) * b1
    b2 = a2 / np.linalg.norm(a2, axis=-1, keepdims=True)
    b3 = np.cross(b1, b2)
    return np.stack([b1, b2, b3], axis=-2)


# --- quaternions (wxyz) ------------------------------------------------------------------------
def wxyz_to_xyzw(q: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    q = np.asarray(q)
    return np.concatenate([q[..., 1:], q[..., :1]], axis=-1)


def xyzw_to_wxyz(q: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    q = np.asarray(q)
    return np.concatenate([q[..., 3:], q[..., :3]], axis=-1)


def quat_to_matrix(q_wxyz: Float[Array, "... 4"]) -> Float[Array, "... 3 3"]:
    """Unit-normalises ``q`` first; raises on a zero quaternion."""
    q = np.asarray(q_wxyz, dtype=np.float64)
    return _batched(lambda f: Rotation.from_quat(wxyz_to_xyzw(f)).as_matrix(), q, 1, (3, 3))


def matrix_to_quat(R: Float[Array, "... 3 3"]) -> Float[Array, "... 4"]:
    """Quaternion with a non-negative scalar part."""
    R = np.asarray(R, dtype=np.float64)
    q = _batched(lambda f: xyzw_to_wxyz(Rotation.from_matrix(f).as_quat()), R, 2, (4,))
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def quat_multiply(a: Float[Array, "... 4"], b: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    """Hamilton product ``a ⊗ b`` (apply ``b`` first, then ``a``)."""
    aw, ax, ay, az = np.moveaxis(np.asarray(a, dtype=np.float64), -1, 0)
    bw, bx, by, bz = np.moveaxis(np.asarray(b, dtype=np.float64), -1, 0)
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=-1,
    )


def quat_conjugate(q: Float[Array, "... 4"]) -> Float[Array, "... 4"]:
    q = np.asarray(q, dtype=np.float64)
    return q * np.array([1.0, -1.0, -1.0, -1.0])


def quat_slerp(
    a: Float[Array, "... 4"], b: Float[Array, "... 4"], t: Float[Array, "..."]
) -> Float[Array, "... 4"]:
    """Spherical interpolation along the shorter arc; ``t`` broadcasts against the leading dims."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)[..., None]
    dot = np.sum(a * b, axis=-1, keepdims=True)
    b = np.where(dot < 0, -b, b)
    dot = np.abs(dot)
    theta = np.arccos(np.clip(dot, -1.0, 1.0))
    sin = np.sin(theta)
    near = sin < 1e-8
    safe = np.where(near, 1.0, sin)
    wa = np.where(near, 1.0 - t, np.sin((1.0 - t) * theta) / safe)
    wb = np.where(near, t, np.sin(t * theta) / safe)
    out = wa * a + wb * b
    return out / np.linalg.norm(out, axis=-1, keepdims=True)


# --- axis-angle --------------------------------------------------------------------------------
def axis_angle_to_matrix(aa: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    aa = np.asarray(aa, dtype=np.float64)
    return _batched(lambda f: Rotation.from_rotvec(f).as_matrix(), aa, 1, (3, 3))


def matrix_to_axis_angle(R: Float[Array, "... 3 3"]) -> Float[Array, "... 3"]:
    """Rotation vector with angle in [0, π]."""
    R = np.asarray(R, dtype=np.float64)
    return _batched(lambda f: Rotation.from_matrix(f).as_rotvec(), R, 2, (3,))


def axis_angle_to_quat(aa: Float[Array, "... 3"]) -> Float[Array, "... 4"]:
    aa = np.asarray(aa, dtype=np.float64)
    return _batched(lambda f: xyzw_to_wxyz(Rotation.from_rotvec(f).as_quat()), aa, 1, (4,))


def quat_to_axis_angle(q_wxyz: Float[Array, "... 4"]) -> Float[Array, "... 3"]:
    q = np.asarray(q_wxyz, dtype=np.float64)
    return _batched(lambda f: Rotation.from_quat(wxyz_to_xyzw(f)).as_rotvec(), q, 1, (3,))


def euler_to_matrix(order: str, angles_rad: Float[Array, "... 3"]) -> Float[Array, "... 3 3"]:
    """Intrinsic rotations in ``order`` (e.g. ``"ZYX"`` = Rz @ Ry @ Rx, the BVH channel order)."""
    if len(order) != 3 or not order.isupper():
        raise ValueError(f"euler order must be three upper-case axes (intrinsic), got {order!r}")
    angles = np.asarray(angles_rad, dtype=np.float64)
    return _batched(lambda f: Rotation.from_euler(order, f).as_matrix(), angles, 1, (3, 3))


def matrix_to_euler(order: str, R: Float[Array, "... 3 3"]) -> Float[Array, "... 3"]:
    """Intrinsic angles (radians) in ``order`` with ``euler_to_matrix(order, angles) == R``; the inverse
    above. At gimbal lock (middle angle at ±90°) the split between the outer two angles is arbitrary but
    the matrix is still reproduced."""
    if len(order) != 3 or not order.isupper():
        raise ValueError(f"euler order must be three upper-case axes (intrinsic), got {order!r}")
    R = np.asarray(R, dtype=np.float64)
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Gimbal lock detected")
        return _batched(lambda f: Rotation.from_matrix(f).as_euler(order), R, 2, (3,))


# --- matrices ----------------------------------------------------------------------------------
def orthonormalize(R: Float[Array, "... 3 3"]) -> Float[Array, "... 3 3"]:
    """Nearest rotation in the Frobenius sense (SVD, determinant fixed to +1)."""
    U, _, Vt = np.linalg.svd(np.asarray(R, dtype=np.float64))
    d = np.sign(np.linalg.det(U @ Vt))
    U = U.copy()
    U[..., :, -1] *= d[..., None]
    return U @ Vt


def relative_angle(Ra: Float[Array, "... 3 3"], Rb: Float[Array, "... 3 3"]) -> Float[Array, "..."]:
    """Geodesic angle (radians) of ``Ra @ Rb^T``."""
    M = np.asarray(Ra) @ np.swapaxes(np.asarray(Rb), -1, -2)
    cos = (np.trace(M, axis1=-2, axis2=-1) - 1.0) / 2.0
    return np.arccos(np.clip(cos, -1.0, 1.0))


def random_rotations(n: int, rng: np.random.Generator) -> Float[Array, "n 3 3"]:
    """Uniform random rotations (Haar measure) from a seeded generator."""
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return quat_to_matrix(q)
