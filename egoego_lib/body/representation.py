"""The official stage-2 representation: the 198-d pose vector, head-frame canonicalization and
min-max normalization, each with its inverse.

Pose vector per frame: ``[joint positions (22 x 3) | global 6D rotations (22 x 6)]``
(``reference/EGOEGO_OFFICIAL.md`` section 2).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import HEAD, HEAD_POS_SLICE, HEAD_ROT6D_SLICE, NUM_JOINTS, POS_DIMS, POSE_DIMS
from egoego_lib.geometry.gravity import yaw_of_direction, yaw_rotation
from egoego_lib.geometry.rotations import matrix_to_rot6d, rot6d_to_matrix

Array = np.ndarray


# --- 198-d vector ------------------------------------------------------------------------------
def to_pose_vector(
    joints: Float[Array, "*B 22 3"], rotations: Float[Array, "*B 22 3 3"]
) -> Float[Array, "*B 198"]:
    joints = np.asarray(joints)
    rotations = np.asarray(rotations)
    lead = joints.shape[:-2]
    if joints.shape[-2:] != (NUM_JOINTS, 3) or rotations.shape != (*lead, NUM_JOINTS, 3, 3):
        raise ValueError(
            f"expected joints (*, 22, 3) and rotations (*, 22, 3, 3), got {joints.shape} and {rotations.shape}"
        )
    out = np.concatenate(
        [joints.reshape(*lead, POS_DIMS), matrix_to_rot6d(rotations).reshape(*lead, 6 * NUM_JOINTS)], -1
    )
    assert out.shape == (*lead, POSE_DIMS)
    return out


def from_pose_vector(x: Float[Array, "*B 198"]) -> tuple[Float[Array, "*B 22 3"], Float[Array, "*B 22 3 3"]]:
    """Joint positions and (Gram-Schmidt re-orthonormalised) global rotations."""
    x = np.asarray(x)
    if x.shape[-1] != POSE_DIMS:
        raise ValueError(f"pose vector must have {POSE_DIMS} dims, got {x.shape}")
    lead = x.shape[:-1]
    joints = x[..., :POS_DIMS].reshape(*lead, NUM_JOINTS, 3)
    rotations = rot6d_to_matrix(x[..., POS_DIMS:].reshape(*lead, NUM_JOINTS, 6))
    return joints, rotations


def head_condition_mask() -> Float[Array, "198"]:
    """1 on the 9 head-condition dims (head position + head 6D rotation), 0 elsewhere."""
    m = np.zeros(POSE_DIMS)
    m[HEAD_POS_SLICE] = 1.0
    m[HEAD_ROT6D_SLICE] = 1.0
    return m


# --- canonicalization --------------------------------------------------------------------------
@dataclass(frozen=True)
class CanonicalFrame:
    """The yaw and horizontal shift that canonicalized a window: ``p_cano = Rz(-yaw) p - offset``."""

    yaw: float
    """Radians; heading of the head's left (+x rest) axis at frame 0."""
    offset: np.ndarray
    """(3,) subtracted after the rotation; its z is 0, so heights (the floor) are kept."""

    def apply(self, joints: Float[Array, "*B 22 3"], rotations: Float[Array, "*B 22 3 3"]):
        R = yaw_rotation(-self.yaw)
        return joints @ R.T - self.offset, np.einsum("ij,...jk->...ik", R, rotations)

    def invert(self, joints: Float[Array, "*B 22 3"], rotations: Float[Array, "*B 22 3 3"]):
        R = yaw_rotation(self.yaw)
        return (joints + self.offset) @ R.T, np.einsum("ij,...jk->...ik", R, rotations)

    def apply_points(self, p: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
        return p @ yaw_rotation(-self.yaw).T - self.offset

    def apply_rotations(self, R: Float[Array, "... 3 3"]) -> Float[Array, "... 3 3"]:
        return np.einsum("ij,...jk->...ik", yaw_rotation(-self.yaw), R)


def canonical_frame(head_position: Float[Array, "3"], head_rotation: Float[Array, "3 3"]) -> CanonicalFrame:
    """Official canonicalization from the frame-0 head pose: undo the yaw of the head's +x (body-left)
    axis so that it points along world +x, then move the head's x, y to the origin."""
    yaw = float(yaw_of_direction(np.asarray(head_rotation) @ np.array([1.0, 0.0, 0.0])))
    p = yaw_rotation(-yaw) @ np.asarray(head_position, dtype=np.float64)
    return CanonicalFrame(yaw=yaw, offset=np.array([p[0], p[1], 0.0]))


def canonicalize(
    joints: Float[Array, "T 22 3"], rotations: Float[Array, "T 22 3 3"]
) -> tuple[Float[Array, "T 22 3"], Float[Array, "T 22 3 3"], CanonicalFrame]:
    """Canonicalize a window by its frame-0 head pose; returns the frame for :meth:`CanonicalFrame.invert`."""
    frame = canonical_frame(joints[0, HEAD], rotations[0, HEAD])
    cj, cr = frame.apply(np.asarray(joints, dtype=np.float64), np.asarray(rotations, dtype=np.float64))
    return cj, cr, frame


# --- normalization -----------------------------------------------------------------------------
@dataclass(frozen=True)
class MinMaxNormalizer:
    """Per-dimension min-max to [-1, 1] on the 66 position dims; 6D rotations are left raw (official)."""

    pos_min: np.ndarray
    """(66,)"""
    pos_max: np.ndarray
    """(66,)"""

    EPS = 1e-6

    @classmethod
    def fit(cls, x: Float[Array, "... 198"]) -> MinMaxNormalizer:
        pos = np.asarray(x)[..., :POS_DIMS].reshape(-1, POS_DIMS)
        if len(pos) == 0:
            raise ValueError("cannot fit a normalizer on zero frames")
        if not np.isfinite(pos).all():
            raise ValueError("cannot fit a normalizer on non-finite data")
        return cls(pos.min(0), pos.max(0))

    @property
    def _range(self) -> Array:
        return np.maximum(self.pos_max - self.pos_min, self.EPS)

    def normalize(self, x: Float[Array, "... 198"]) -> Float[Array, "... 198"]:
        x = np.array(x, dtype=np.float64)
        x[..., :POS_DIMS] = 2.0 * (x[..., :POS_DIMS] - self.pos_min) / self._range - 1.0
        return x

    def denormalize(self, x: Float[Array, "... 198"]) -> Float[Array, "... 198"]:
        x = np.array(x, dtype=np.float64)
        x[..., :POS_DIMS] = (x[..., :POS_DIMS] + 1.0) / 2.0 * self._range + self.pos_min
        return x

    def to_json(self, path: str | Path) -> None:
        Path(path).write_text(
            json.dumps({"pos_min": self.pos_min.tolist(), "pos_max": self.pos_max.tolist()})
        )

    @classmethod
    def from_json(cls, path: str | Path) -> MinMaxNormalizer:
        d = json.loads(Path(path).read_text())
        lo, hi = np.asarray(d["pos_min"], dtype=np.float64), np.asarray(d["pos_max"], dtype=np.float64)
        if lo.shape != (POS_DIMS,) or hi.shape != (POS_DIMS,):
            raise ValueError(f"{path}: pos_min/pos_max must have {POS_DIMS} entries")
        return cls(lo, hi)
