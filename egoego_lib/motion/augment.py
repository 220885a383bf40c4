"""Controlled perturbations of a clip (for teaching the metrics and testing evaluators)."""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from egoego_lib.conventions import HEAD
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.geometry.rotations import axis_angle_to_matrix
from egoego_lib.motion.clip import MotionClip


@dataclass(frozen=True)
class Perturbation:
    """Each knob mainly moves one metric, so their effects can be told apart."""

    jitter_m: float = 0.0
    """Std of i.i.d. Gaussian noise on every joint position, metres (MPJPE, Accel)."""
    drift_m_per_s: float = 0.0
    """Whole-body horizontal drift along +x, metres per second (T_head, foot skating)."""
    yaw_deg: float = 0.0
    """Whole-body rotation about the vertical through the frame-0 pelvis, degrees (T_head, O_head)."""
    head_tilt_deg: float = 0.0
    """Extra rotation of the head joint only, about its own left (+x) axis, degrees (O_head)."""
    seed: int = 0


def perturb(clip: MotionClip, p: Perturbation) -> MotionClip:
    rng = np.random.default_rng(p.seed)
    joints = clip.joints.astype(np.float64)
    rot = clip.rotations.astype(np.float64)
    T = clip.num_frames
    if p.yaw_deg:
        R = yaw_rotation(np.deg2rad(p.yaw_deg))
        pivot = joints[0, 0] * np.array([1.0, 1.0, 0.0])
        joints = (joints - pivot) @ R.T + pivot
        rot = np.einsum("ij,tkjl->tkil", R, rot)
    if p.drift_m_per_s:
        joints = joints + (np.arange(T) / clip.fps * p.drift_m_per_s)[:, None, None] * np.array(
            [1.0, 0.0, 0.0]
        )
    if p.jitter_m:
        joints = joints + rng.normal(scale=p.jitter_m, size=joints.shape)
    if p.head_tilt_deg:
        rot = rot.copy()
        rot[:, HEAD] = rot[:, HEAD] @ axis_angle_to_matrix(np.array([np.deg2rad(p.head_tilt_deg), 0.0, 0.0]))
    return replace(clip, joints=joints, rotations=rot, name=f"{clip.name} (perturbed)")
