"""Rigid and similarity transforms as 4x4 matrices, and Umeyama Sim(3) alignment."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import assert_shape

Array = np.ndarray


def make_transform(R: Float[Array, "... 3 3"], t: Float[Array, "... 3"]) -> Float[Array, "... 4 4"]:
    """Homogeneous ``T`` with rotation ``R`` and translation ``t``: ``p' = R p + t``."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    lead = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros((*lead, 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def invert_transform(T: Float[Array, "... 4 4"]) -> Float[Array, "... 4 4"]:
    """Inverse of a rigid transform (uses Rᵀ, so ``T`` must be rigid)."""
    R = np.swapaxes(T[..., :3, :3], -1, -2)
    return make_transform(R, -np.einsum("...ij,...j->...i", R, T[..., :3, 3]))


def apply_transform(T: Float[Array, "... 4 4"], p: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
    return np.einsum("...ij,...j->...i", T[..., :3, :3], p) + T[..., :3, 3]


@dataclass(frozen=True)
class Sim3:
    """``p' = scale * R @ p + t``."""

    scale: float
    R: np.ndarray
    """(3, 3) rotation."""
    t: np.ndarray
    """(3,) translation."""

    @classmethod
    def identity(cls) -> Sim3:
        return cls(1.0, np.eye(3), np.zeros(3))

    def apply(self, p: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
        return self.scale * np.einsum("ij,...j->...i", self.R, p) + self.t

    def apply_rotation(self, R: Float[Array, "... 3 3"]) -> Float[Array, "... 3 3"]:
        return np.einsum("ij,...jk->...ik", self.R, R)

    def inverse(self) -> Sim3:
        Rt = self.R.T
        return Sim3(1.0 / self.scale, Rt, -(Rt @ self.t) / self.scale)


def umeyama(src: Float[Array, "N 3"], dst: Float[Array, "N 3"], with_scale: bool = True) -> Sim3:
    """Least-squares similarity (or rigid, ``with_scale=False``) with ``dst ≈ s R src + t``.

    Umeyama (1991), the routine evo and the official release use. Needs at least 3
    non-collinear points for a unique rotation; with fewer the result is *a* minimiser.
    """
    src = np.asarray(src, dtype=np.float64)
    dst = np.asarray(dst, dtype=np.float64)
    assert_shape("src", src, (None, 3))
    assert_shape("dst", dst, (src.shape[0], 3))
    if len(src) < 2:
        raise ValueError(f"umeyama needs at least 2 point pairs, got {len(src)}")
    mu_s, mu_d = src.mean(0), dst.mean(0)
    xs, xd = src - mu_s, dst - mu_d
    cov = xd.T @ xs / len(src)
    U, D, Vt = np.linalg.svd(cov)
    S = np.eye(3)
    if np.linalg.det(U) * np.linalg.det(Vt) < 0:
        S[2, 2] = -1.0
    R = U @ S @ Vt
    var_s = (xs**2).sum() / len(src)
    scale = float(np.trace(np.diag(D) @ S) / var_s) if with_scale and var_s > 0 else 1.0
    t = mu_d - scale * R @ mu_s
    return Sim3(scale, R, t)
