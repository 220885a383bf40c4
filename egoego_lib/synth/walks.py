"""Procedural walking motions on the canonical skeleton, for tests and demos without mocap.

Sinusoidal hip, knee and arm swings, a heading that turns at a constant rate, a head that looks
along the heading with a little nodding and scanning, and a pelvis lowered every frame so the
lowest foot joint stays on the floor (z = 0, like the rest pose). Not mocap: a stand-in whose
geometry is right (joints from FK, native :class:`MotionClip`).
"""

from __future__ import annotations

import numpy as np

from egoego_lib.body.kinematics import forward_kinematics
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import FOOT_JOINTS, FPS, HEAD, NUM_JOINTS, PELVIS, R_WORLD_REST
from egoego_lib.geometry.gravity import yaw_rotation
from egoego_lib.motion.clip import MotionClip


def _rx(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*np.shape(a), 3, 3))
    R[..., 0, 0] = 1
    R[..., 1, 1], R[..., 1, 2] = c, -s
    R[..., 2, 1], R[..., 2, 2] = s, c
    return R


def _ry(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*np.shape(a), 3, 3))
    R[..., 1, 1] = 1
    R[..., 0, 0], R[..., 0, 2] = c, s
    R[..., 2, 0], R[..., 2, 2] = -s, c
    return R


def _rz(a: np.ndarray) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    R = np.zeros((*np.shape(a), 3, 3))
    R[..., 2, 2] = 1
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    return R


def procedural_walk(
    num_frames: int = 300,
    speed: float = 1.1,
    turn_rate_deg: float = 10.0,
    heading_deg: float = 0.0,
    head_scan_deg: float = 15.0,
    seed: int = 0,
    fps: float = FPS,
    name: str = "walk",
    heading_rad: np.ndarray | None = None,
) -> MotionClip:
    """A walk starting at the origin, heading ``heading_deg`` (from world +x towards +y).

    Args:
        num_frames: length of the clip.
        speed: forward speed, m/s (0 walks in place).
        turn_rate_deg: heading change per second (the path is an arc).
        head_scan_deg: amplitude of the slow left-right head scan.
        seed: random phases of the head and arm motion.
        heading_rad: (num_frames,) heading per frame, radians (replaces ``heading_deg`` and
            ``turn_rate_deg``; e.g. :func:`figure_eight_heading`).
    """
    if num_frames < 1:
        raise ValueError(f"num_frames must be positive, got {num_frames}")
    if heading_rad is not None and np.shape(heading_rad) != (num_frames,):
        raise ValueError(f"heading_rad must have shape ({num_frames},), got {np.shape(heading_rad)}")
    rng = np.random.default_rng(seed)
    skel = canonical_skeleton()
    t = np.arange(num_frames) / fps
    cadence = 0.9 + 0.2 * rng.random()  # gait cycles per second
    phase = 2 * np.pi * cadence * t + rng.uniform(0, 2 * np.pi)
    if heading_rad is None:
        heading = np.radians(heading_deg) + np.radians(turn_rate_deg) * t
    else:
        heading = np.asarray(heading_rad, dtype=np.float64)

    local = np.broadcast_to(np.eye(3), (num_frames, NUM_JOINTS, 3, 3)).copy()
    # The rest pose faces world -y; a body facing +x has yaw +90 degrees.
    local[:, PELVIS] = yaw_rotation(heading + np.pi / 2) @ R_WORLD_REST
    swing = np.radians(25.0) * min(1.0, speed / 1.2 + 0.2)
    for hip, knee, sign in ((1, 4, 1.0), (2, 5, -1.0)):
        s = np.sin(phase) * sign
        local[:, hip] = _rx(-swing * s)  # negative angle about +x (left) swings the leg forward
        local[:, knee] = _rx(np.radians(5.0) + np.radians(30.0) * np.maximum(0.0, np.sin(phase * sign + 1.2)))
    for shoulder, collar_sign, sign in ((16, -1.0, -1.0), (17, 1.0, 1.0)):
        arms_down = _rz(collar_sign * np.radians(72.0) * np.ones(num_frames))
        local[:, shoulder] = arms_down @ _rx(swing * 0.8 * np.sin(phase) * sign)
    local[:, 18] = _ry(np.full(num_frames, -np.radians(15.0)))  # elbows bend forward
    local[:, 19] = _ry(np.full(num_frames, np.radians(15.0)))
    scan = np.radians(head_scan_deg) * np.sin(2 * np.pi * 0.2 * t + rng.uniform(0, 2 * np.pi))
    nod = np.radians(8.0) + np.radians(4.0) * np.sin(2 * np.pi * 0.35 * t + rng.uniform(0, 2 * np.pi))
    local[:, HEAD] = _ry(scan) @ _rx(nod)

    step = speed / fps * np.stack([np.cos(heading), np.sin(heading)], axis=1)
    xy = np.concatenate([np.zeros((1, 2)), np.cumsum(step[:-1], axis=0)])
    root = np.concatenate([xy, np.zeros((num_frames, 1))], axis=1)
    joints, glob = forward_kinematics(local, root, skel)
    joints[..., 2] -= joints[:, list(FOOT_JOINTS), 2].min(axis=1, keepdims=True)
    return MotionClip(
        joints=joints, rotations=glob, fps=fps, name=name, source="procedural_walk", licence="CC0-1.0"
    )


def figure_eight_heading(num_frames: int, speed: float, radius: float, fps: float = FPS) -> np.ndarray:
    """(num_frames,) heading of a walk along a figure eight: two circles of ``radius`` metres that touch,
    one lap counter-clockwise then one clockwise, repeated. The heading is continuous (the circles share
    their tangent where they touch) and the path stays inside a 4r x 2r box, so a walk of any length
    fits a room of fixed size."""
    if radius <= 0 or speed <= 0:
        raise ValueError(f"radius and speed must be positive, got {radius}, {speed}")
    rate = speed / radius / fps  # radians per frame on a circle
    lap = 2 * np.pi / rate  # frames per lap
    k = np.arange(num_frames, dtype=np.float64)
    laps = np.floor(k / lap)
    within = k - laps * lap
    sign = np.where(laps % 2 == 0, 1.0, -1.0)
    return sign * rate * within  # each lap starts (and ends) heading along +x
