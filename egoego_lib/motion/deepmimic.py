"""DeepMimic motion JSON (``humanoid3d_*.txt``, as shipped in ``pybullet_data/data/motions``).

Layout and skeleton from ``reference/MOCAP_FORMATS.md`` section 2: Y up, facing +X, right = +Z,
quaternions w, x, y, z, knees and elbows 1-DoF about local z. SMPL joints without a DeepMimic
counterpart are virtual: spine1/spine2 (1/3 and 2/3 of root->chest), the collars (midpoint
chest-shoulder) and the toes (a point on the foot box ahead of the ankle).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from egoego_lib.conventions import JOINT_INDEX, NUM_JOINTS, R_WORLD_REST
from egoego_lib.geometry.rotations import quat_multiply, quat_to_matrix
from egoego_lib.motion.clip import ClipError
from egoego_lib.motion.retarget import SourceTrack

FRAME_SIZE = 44
# (name, parent, offset in the parent's frame, dof); left = right with z negated.
_RIGHT = (
    ("right_hip", "root", (0.0, 0.0, 0.084887), 4),
    ("right_knee", "right_hip", (0.0, -0.421546, 0.0), 1),
    ("right_ankle", "right_knee", (0.0, -0.40987, 0.0), 4),
    ("right_shoulder", "chest", (-0.02405, 0.2435, 0.18311), 4),
    ("right_elbow", "right_shoulder", (0.0, -0.274788, 0.0), 1),
)
_LEFT = tuple(
    (n.replace("right", "left"), p.replace("right", "left"), (o[0], o[1], -o[2]), d) for n, p, o, d in _RIGHT
)
# Order of joints in a frame after dt, root position and root rotation.
_FRAME_JOINTS = (
    ("chest", "root", (0.0, 0.236151, 0.0), 4),
    ("neck", "chest", (0.0, 0.223894, 0.0), 4),
    *_RIGHT,
    *_LEFT,
)


def _quat_spans() -> tuple[tuple[int, int], ...]:
    spans, col = [(4, 8)], 8
    for *_, dof in _FRAME_JOINTS:
        if dof == 4:
            spans.append((col, col + 4))
        col += dof
    return tuple(spans)


QUAT_SPANS = _quat_spans()
"""(start, stop) columns of every quaternion in a frame, the root's first."""
WRIST_OFFSET = (0.0, -0.258947, 0.0)
HEAD_OFFSET = (0.0, 0.175, 0.0)
"""Head-sphere centre in the neck frame: the SMPL head joint."""
TOE_OFFSET = (0.1335, -0.05, 0.0)
"""Toe tip in the ankle frame (front of the foot box)."""
# DeepMimic axes (y up, +x forward, +z right) -> SMPL model axes (+x left, +y up, +z forward).
C_MODEL_DM = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])


def read_deepmimic(path: str | Path) -> tuple[np.ndarray, float, str]:
    """Frames (T, 44), fps and the loop mode of a DeepMimic motion file."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ClipError(f"{path}: unreadable ({e})") from e
    except json.JSONDecodeError as e:
        raise ClipError(f"{path}: not valid JSON (line {e.lineno}: {e.msg})") from e
    if not isinstance(data, dict) or "Frames" not in data:
        raise ClipError(f"{path}: not a DeepMimic motion (no 'Frames' list)")
    try:
        frames = np.array(data["Frames"], dtype=np.float64)
    except (ValueError, TypeError) as e:
        raise ClipError(f"{path}: 'Frames' must be a list of equal-length number lists ({e})") from e
    if frames.ndim != 2 or frames.shape[1] != FRAME_SIZE:
        raise ClipError(f"{path}: each frame must have {FRAME_SIZE} numbers, got shape {frames.shape}")
    if len(frames) == 0:
        raise ClipError(f"{path}: zero-length clip")
    if not np.isfinite(frames).all():
        raise ClipError(f"{path}: NaN or Inf in frame {int(np.argwhere(~np.isfinite(frames))[0, 0])}")
    norms = np.stack([np.linalg.norm(frames[:, a:b], axis=1) for a, b in QUAT_SPANS], 1)
    if (norms < 1e-6).any():
        raise ClipError(f"{path}: zero-length quaternion in frame {int(np.argwhere(norms < 1e-6)[0, 0])}")
    dts = frames[:-1, 0] if len(frames) > 1 else frames[:, 0]
    dt = float(np.median(dts))
    if not dt > 0:
        raise ClipError(f"{path}: frame durations must be positive, got median {dt}")
    return frames, 1.0 / dt, str(data.get("Loop", "none"))


def _heading_y(R: np.ndarray) -> np.ndarray:
    """Heading about DeepMimic's up axis (y) of rotations (..., 3, 3): the angle of the rotated +x axis."""
    f = R[..., :, 0]
    return np.arctan2(-f[..., 2], f[..., 0])


def tile_loop(frames: np.ndarray, cycles: int) -> np.ndarray:
    """Repeat a cyclic ("Loop": "wrap") clip ``cycles`` times, carrying each repetition's root forward.

    The last frame of a cyclic DeepMimic clip repeats the first pose at the displaced root; the
    rigid motion (a yaw about y plus a horizontal translation) from the first to the last root is
    applied to each next repetition, whose first frame then replaces the previous last frame.
    """
    if cycles < 1:
        raise ValueError(f"cycles must be >= 1, got {cycles}")
    if len(frames) < 2 or cycles == 1:
        return frames.copy()
    R = quat_to_matrix(frames[:, 4:8])
    dyaw = float(_heading_y(R[-1]) - _heading_y(R[0]))
    c, s = np.cos(dyaw), np.sin(dyaw)
    Ry = np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])
    shift = frames[-1, 1:4] - Ry @ frames[0, 1:4]
    shift[1] = 0.0
    q_yaw = np.array([np.cos(dyaw / 2), 0.0, np.sin(dyaw / 2), 0.0])
    out = [frames]
    cur = frames
    for _ in range(cycles - 1):
        nxt = cur.copy()
        nxt[:, 1:4] = cur[:, 1:4] @ Ry.T + shift
        nxt[:, 4:8] = quat_multiply(q_yaw, cur[:, 4:8])
        out.append(nxt[1:])
        cur = nxt
    return np.concatenate(out, axis=0)


def _rot_z(theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    R = np.zeros((*theta.shape, 3, 3))
    R[..., 0, 0], R[..., 0, 1], R[..., 1, 0], R[..., 1, 1], R[..., 2, 2] = c, -s, s, c, 1.0
    return R


def _deepmimic_fk(frames: np.ndarray) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Positions (T, 3) and global rotations (T, 3, 3) per DeepMimic joint, DeepMimic axes."""
    T = len(frames)
    pos = {"root": frames[:, 1:4]}
    rot = {"root": quat_to_matrix(frames[:, 4:8])}
    col = 8
    for name, parent, offset, dof in _FRAME_JOINTS:
        if dof == 4:
            local = quat_to_matrix(frames[:, col : col + 4])
        else:
            local = _rot_z(frames[:, col])
        col += dof
        pos[name] = pos[parent] + rot[parent] @ np.asarray(offset)
        rot[name] = rot[parent] @ local
    assert col == FRAME_SIZE and pos["root"].shape == (T, 3)
    for side in ("left", "right"):
        elbow = f"{side}_elbow"
        pos[f"{side}_wrist"] = pos[elbow] + rot[elbow] @ np.asarray(WRIST_OFFSET)
        rot[f"{side}_wrist"] = rot[elbow]
        ankle = f"{side}_ankle"
        pos[f"{side}_toe"] = pos[ankle] + rot[ankle] @ np.asarray(TOE_OFFSET)
    pos["head"] = pos["neck"] + rot["neck"] @ np.asarray(HEAD_OFFSET)
    return pos, rot


# SMPL joint -> (position rule over DeepMimic joints, driving DeepMimic joint, virtual)
def _smpl_map(pos: dict[str, np.ndarray]) -> dict[str, tuple[np.ndarray, str, bool]]:
    root, chest = pos["root"], pos["chest"]
    m: dict[str, tuple[np.ndarray, str, bool]] = {
        "pelvis": (root, "root", False),
        "spine1": (root + (chest - root) / 3, "root", True),
        "spine2": (root + 2 * (chest - root) / 3, "root", True),
        "spine3": (chest, "chest", False),
        "neck": (pos["neck"], "neck", False),
        "head": (pos["head"], "neck", False),
    }
    for side in ("left", "right"):
        m[f"{side}_hip"] = (pos[f"{side}_hip"], f"{side}_hip", False)
        m[f"{side}_knee"] = (pos[f"{side}_knee"], f"{side}_knee", False)
        m[f"{side}_ankle"] = (pos[f"{side}_ankle"], f"{side}_ankle", False)
        m[f"{side}_foot"] = (pos[f"{side}_toe"], f"{side}_ankle", True)
        m[f"{side}_collar"] = ((chest + pos[f"{side}_shoulder"]) / 2, "chest", True)
        m[f"{side}_shoulder"] = (pos[f"{side}_shoulder"], f"{side}_shoulder", False)
        m[f"{side}_elbow"] = (pos[f"{side}_elbow"], f"{side}_elbow", False)
        m[f"{side}_wrist"] = (pos[f"{side}_wrist"], f"{side}_elbow", False)
    assert set(m) == set(JOINT_INDEX)
    return m


def deepmimic_source_track(frames: np.ndarray, fps: float) -> SourceTrack:
    """Map DeepMimic frames onto the 22 SMPL joints in the z-up world."""
    T = len(frames)
    pos, rot = _deepmimic_fk(frames)
    rest = np.zeros((1, FRAME_SIZE))
    rest[0, [a for a, _ in QUAT_SPANS]] = 1.0  # identity quaternions (w first)
    rest_pos, _ = _deepmimic_fk(rest)
    A = R_WORLD_REST @ C_MODEL_DM  # DeepMimic axes -> z-up world
    positions = np.zeros((T, NUM_JOINTS, 3))
    frames_w = np.zeros((T, NUM_JOINTS, 3, 3))
    rest_w = np.zeros((NUM_JOINTS, 3))
    virtual = np.zeros(NUM_JOINTS, dtype=bool)
    smpl = _smpl_map(pos)
    smpl_rest = _smpl_map(rest_pos)
    for name, (p, driver, is_virtual) in smpl.items():
        j = JOINT_INDEX[name]
        positions[:, j] = p @ A.T
        frames_w[:, j] = A @ rot[driver]
        rest_w[j] = smpl_rest[name][0][0] @ A.T
        virtual[j] = is_virtual
    return SourceTrack(
        positions=positions,
        frames=frames_w,
        rest_positions=rest_w,
        rest_frames=np.broadcast_to(A, (NUM_JOINTS, 3, 3)).copy(),
        fps=fps,
        virtual=virtual,
    )
