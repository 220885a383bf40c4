"""The head-relative stage-2 representation (this workbook's default; the release's is ``official``,
:mod:`egoego_lib.body.representation`).

Why. The release writes a window as global joint positions in the frame of its first head pose
(yaw removed, head x, y at 0) and min-max normalizes them to [-1, 1]. Positions then grow with how far the
body travels in a window, the clamp to [-1, 1] cuts anything faster than the training windows (a run that
covers 13 m in 4 s ends metres away), and the head the model is given is just another 9 of 198 numbers
it may or may not reproduce. Here every frame of the body is written **relative to the head at that
frame**:

- one yaw per window, the heading of the head's left axis at the window's first frame (as the release),
  removes which way the motion faces;
- joint positions are ``Rz(-yaw) (p_j - p_head)``, so they live in a ball of about a metre around the head
  whatever the speed, the window length or where the motion happens: no clamp, no drift;
- joint rotations are ``Rz(-yaw) R_j``;
- the condition is compact and also translation-free (15 dims per frame): the head's displacement since
  the window's first frame (x, y) and its height above the floor (z); its velocity (m/s); its rotation
  (6D); its angular velocity in its own frame (rad/s). The displacement is what lets a model keep a
  planted foot still while the head moves on.

Decoding puts the body back on the given head, ``p_j = p_head + Rz(yaw) x_j``, and the head joint's
position and rotation are the given ones **by construction** (T_head = 0, O_head = 0 from a ground-truth
head). Normalization is a per-dimension z-score (no clamp); constant dims (the head joint's zero offset)
keep a unit scale.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import FPS, HEAD, NUM_JOINTS, POS_DIMS, POSE_DIMS
from egoego_lib.geometry.gravity import yaw_of_direction, yaw_rotation
from egoego_lib.geometry.rotations import matrix_to_axis_angle, matrix_to_rot6d, rot6d_to_matrix

Array = np.ndarray
COND_DIMS = 15
"""Per-frame condition: displacement x, y and height (3), velocity (3), 6D rotation (6), angular velocity (3)."""
COND_NAMES: tuple[str, ...] = (
    "dx",
    "dy",
    "height",
    "vx",
    "vy",
    "vz",
    *(f"rot6d_{i}" for i in range(6)),
    "wx",
    "wy",
    "wz",
)


@dataclass(frozen=True)
class HeadWindowFrame:
    """A window's canonical frame: the yaw of the head's left axis at its first frame and that frame's
    head x, y (the origin of the displacement)."""

    yaw: float
    origin_xy: np.ndarray

    @classmethod
    def of(cls, head_position: Float[Array, "3"], head_rotation: Float[Array, "3 3"]) -> HeadWindowFrame:
        yaw = float(yaw_of_direction(np.asarray(head_rotation) @ np.array([1.0, 0.0, 0.0])))
        return cls(yaw, np.asarray(head_position, dtype=np.float64)[:2].copy())

    @property
    def R(self) -> Array:
        """``Rz(-yaw)``: world -> window axes."""
        return yaw_rotation(-self.yaw)


def head_condition(
    head_positions: Float[Array, "T 3"],
    head_rotations: Float[Array, "T 3 3"],
    frame: HeadWindowFrame,
    fps: float = FPS,
) -> Float[Array, "T 15"]:
    """The 15-d condition of a window (module docstring), un-normalized."""
    p = np.asarray(head_positions, dtype=np.float64)
    R = np.asarray(head_rotations, dtype=np.float64)
    T = len(p)
    assert p.shape == (T, 3) and R.shape == (T, 3, 3)
    Rw = frame.R
    disp = (p - np.array([*frame.origin_xy, 0.0])) @ Rw.T
    disp[:, 2] = p[:, 2]
    if T >= 2:
        vel = np.gradient(p, axis=0) * fps
        rel = np.swapaxes(R[:-1], -1, -2) @ R[1:]
        omega = matrix_to_axis_angle(rel) * fps
        omega = np.concatenate([omega, omega[-1:]], 0)
    else:
        vel, omega = np.zeros((T, 3)), np.zeros((T, 3))
    out = np.concatenate([disp, vel @ Rw.T, matrix_to_rot6d(Rw @ R), omega], -1)
    assert out.shape == (T, COND_DIMS)
    return out


def encode_body(
    joints: Float[Array, "T 22 3"],
    rotations: Float[Array, "T 22 3 3"],
    head_positions: Float[Array, "T 3"],
    frame: HeadWindowFrame,
) -> Float[Array, "T 198"]:
    """Body relative to the given head, in the window's axes: ``[Rz(-yaw)(p_j - p_head) | 6D(Rz(-yaw) R_j)]``."""
    j = np.asarray(joints, dtype=np.float64)
    T = len(j)
    Rw = frame.R
    rel = (j - np.asarray(head_positions, dtype=np.float64)[:, None]) @ Rw.T
    rot = np.einsum("ij,tkjl->tkil", Rw, np.asarray(rotations, dtype=np.float64))
    out = np.concatenate([rel.reshape(T, POS_DIMS), matrix_to_rot6d(rot).reshape(T, 6 * NUM_JOINTS)], -1)
    assert out.shape == (T, POSE_DIMS)
    return out


def decode_body(
    x: Float[Array, "*N T 198"],
    head_positions: Float[Array, "T 3"],
    head_rotations: Float[Array, "T 3 3"],
    frame: HeadWindowFrame,
) -> tuple[Float[Array, "*N T 22 3"], Float[Array, "*N T 22 3 3"]]:
    """World joints and rotations of (un-normalized) vectors; the head joint is the given head exactly."""
    x = np.asarray(x, dtype=np.float64)
    lead = x.shape[:-1]
    Rinv = yaw_rotation(frame.yaw)
    rel = x[..., :POS_DIMS].reshape(*lead, NUM_JOINTS, 3).copy()
    rel[..., HEAD, :] = 0.0
    joints = rel @ Rinv.T + np.asarray(head_positions, dtype=np.float64)[:, None]
    rot = np.einsum("ij,...jk->...ik", Rinv, rot6d_to_matrix(x[..., POS_DIMS:].reshape(*lead, NUM_JOINTS, 6)))
    rot[..., HEAD, :, :] = np.asarray(head_rotations, dtype=np.float64)
    return joints, rot


@dataclass(frozen=True)
class ZScoreNormalizer:
    """Per-dimension (x - mean) / std of the body vector and of the condition; nothing is clamped."""

    x_mean: np.ndarray
    x_std: np.ndarray
    c_mean: np.ndarray
    c_std: np.ndarray

    MIN_STD = 1e-4
    kind = "zscore"

    @classmethod
    def fit(cls, x: Float[Array, "F 198"], cond: Float[Array, "F 15"]) -> ZScoreNormalizer:
        x = np.asarray(x, dtype=np.float64).reshape(-1, POSE_DIMS)
        c = np.asarray(cond, dtype=np.float64).reshape(-1, COND_DIMS)
        if len(x) == 0 or len(c) == 0:
            raise ValueError("cannot fit a normalizer on zero frames")
        if not (np.isfinite(x).all() and np.isfinite(c).all()):
            raise ValueError("cannot fit a normalizer on non-finite data")

        def std(a: Array) -> Array:
            s = a.std(0)
            return np.where(s < cls.MIN_STD, 1.0, s)

        return cls(x.mean(0), std(x), c.mean(0), std(c))

    def normalize(self, x: Float[Array, "... 198"]) -> Float[Array, "... 198"]:
        return (np.asarray(x, dtype=np.float64) - self.x_mean) / self.x_std

    def denormalize(self, x: Float[Array, "... 198"]) -> Float[Array, "... 198"]:
        return np.asarray(x, dtype=np.float64) * self.x_std + self.x_mean

    def normalize_cond(self, c: Float[Array, "... 15"]) -> Float[Array, "... 15"]:
        return (np.asarray(c, dtype=np.float64) - self.c_mean) / self.c_std

    def to_dict(self) -> dict[str, object]:
        return {
            "kind": self.kind,
            "x_mean": self.x_mean.tolist(),
            "x_std": self.x_std.tolist(),
            "c_mean": self.c_mean.tolist(),
            "c_std": self.c_std.tolist(),
        }

    @classmethod
    def from_dict(cls, d: dict, where: str = "normalizer") -> ZScoreNormalizer:
        arrays = {k: np.asarray(d[k], dtype=np.float64) for k in ("x_mean", "x_std", "c_mean", "c_std")}
        for k, n in (
            ("x_mean", POSE_DIMS),
            ("x_std", POSE_DIMS),
            ("c_mean", COND_DIMS),
            ("c_std", COND_DIMS),
        ):
            if arrays[k].shape != (n,):
                raise ValueError(f"{where}: {k} must have {n} entries, got {arrays[k].shape}")
        return cls(**arrays)

    def to_json(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict()))
