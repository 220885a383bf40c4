"""Frames, units, axes, rates and orders: the one place they are defined.

Everything in ``egoego_lib`` follows these conventions; any module that needs one of these facts
imports it from here rather than restating it.

World frame
    Right-handed, **z up**, gravity along ``[0, 0, -1]``, the floor is the plane z = 0.
    Metres, seconds, radians. Motion is stored at :data:`FPS` = 30 frames per second after import.

Body-model (rest) frame
    The SMPL rest frame: +x = the subject's left, +y = up, +z = forward, T-pose.
    A joint's *global rotation* ``R_world_joint`` maps vectors of that joint's rest frame into the
    world (as AMASS ``root_orient`` and the official EgoEgo release do). A subject standing in the
    rest pose in a z-up world therefore has every global rotation equal to :data:`R_WORLD_REST`,
    which maps model y (up) to world z and model z (forward) to world -y.

Rotations
    Matrices act on column vectors: ``v_world = R_world_joint @ v_joint``.
    Quaternions are **wxyz** (scalar first) everywhere in this package. scipy and pycolmap use
    xyzw; convert at their boundary with :mod:`egoego_lib.geometry.rotations`.
    The 6D rotation form is the official release's (PyTorch3D ``matrix_to_rotation_6d``): the
    first two **rows** of the matrix, flattened ``[R00, R01, R02, R10, R11, R12]``.

Names say their frames: ``T_world_head`` maps head coordinates to world coordinates,
``R_world_cam``, ``joints_world``, ``p_head_world``.

Cameras
    Camera frames are OpenCV's (x right, y down, z forward, looking down +z) unless a name says
    ``_gl`` (OpenGL: x right, y up, looking down -z). The head camera sits at the eyes: a fixed
    offset from the head joint given in the head's rest frame, looking along the head's +z.

Skeleton
    The first 22 SMPL joints in SMPL order, head = joint 15. One canonical body (mean shape) for
    everybody, as the official release.

Pose vector
    198 dims per frame = 22 x 3 global joint positions followed by 22 x 6D global rotations.
    The head condition is the head position (dims 45:48) and head 6D rotation (dims 156:162).
"""

from __future__ import annotations

from typing import Final

import numpy as np


def _frozen(a: list) -> np.ndarray:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


# --- world -----------------------------------------------------------------------------------
UP: Final = _frozen([0.0, 0.0, 1.0])
GRAVITY_DIR: Final = _frozen([0.0, 0.0, -1.0])
"""Unit gravity direction in the world frame."""
FPS: Final[int] = 30
"""Frame rate of every imported clip and of every model input."""

QUAT_ORDER: Final[str] = "wxyz"

# Rest (model, y-up) frame -> z-up world: (x, y, z) -> (x, -z, y). Right-handed, det = +1.
R_WORLD_REST: Final = _frozen(
    [
        [1.0, 0.0, 0.0],
        [0.0, 0.0, -1.0],
        [0.0, 1.0, 0.0],
    ]
)
"""Global rotation of every joint of a subject standing in the rest pose (faces world -y)."""

# --- skeleton --------------------------------------------------------------------------------
JOINT_NAMES: Final[tuple[str, ...]] = (
    "pelvis",
    "left_hip",
    "right_hip",
    "spine1",
    "left_knee",
    "right_knee",
    "spine2",
    "left_ankle",
    "right_ankle",
    "spine3",
    "left_foot",
    "right_foot",
    "neck",
    "left_collar",
    "right_collar",
    "head",
    "left_shoulder",
    "right_shoulder",
    "left_elbow",
    "right_elbow",
    "left_wrist",
    "right_wrist",
)
NUM_JOINTS: Final[int] = 22
PARENTS: Final[tuple[int, ...]] = (-1, 0, 0, 0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 9, 9, 12, 13, 14, 16, 17, 18, 19)
JOINT_INDEX: Final[dict[str, int]] = {name: i for i, name in enumerate(JOINT_NAMES)}

PELVIS: Final[int] = 0
HEAD: Final[int] = 15
LEFT_ANKLE, RIGHT_ANKLE, LEFT_TOE, RIGHT_TOE = 7, 8, 10, 11
FOOT_JOINTS: Final[tuple[int, ...]] = (LEFT_ANKLE, LEFT_TOE, RIGHT_ANKLE, RIGHT_TOE)
"""Joints used by foot contact and foot skating, in the official order 7, 10, 8, 11."""
ANKLE_HEIGHT_THRESHOLD: Final[float] = 0.08
"""Metres; an ankle below this is near the floor (official contact / FS threshold)."""
TOE_HEIGHT_THRESHOLD: Final[float] = 0.04
"""Metres; a toe below this is near the floor (official contact / FS threshold)."""
LEFT_LEG: Final[tuple[int, ...]] = (1, 4, 7)
RIGHT_LEG: Final[tuple[int, ...]] = (2, 5, 8)

# --- head camera -----------------------------------------------------------------------------
EYE_OFFSET_HEAD: Final = _frozen([0.0, 0.08, 0.09])
"""Metres, head rest frame: the eyes sit 8 cm above and 9 cm in front of SMPL joint 15.
(The official ARES renderer puts the camera at SMPL-H vertex 232 on the head surface.)"""
R_HEAD_CAM: Final = _frozen([[-1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, 1.0]])
"""OpenCV camera axes in the head frame: x right (= -head x), y down (= -head y), z forward (= head z)."""
R_CV_GL: Final = _frozen([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
"""``R_cv_gl``: an OpenGL camera frame (y up, looking down -z) expressed in the OpenCV camera frame."""

# --- pose vector -----------------------------------------------------------------------------
POS_DIMS: Final[int] = NUM_JOINTS * 3
ROT6D_DIMS: Final[int] = NUM_JOINTS * 6
POSE_DIMS: Final[int] = POS_DIMS + ROT6D_DIMS  # 198
HEAD_POS_SLICE: Final = slice(3 * HEAD, 3 * HEAD + 3)  # 45:48
HEAD_ROT6D_SLICE: Final = slice(POS_DIMS + 6 * HEAD, POS_DIMS + 6 * HEAD + 6)  # 156:162
WINDOW: Final[int] = 120
"""Frames per stage-2 window, as the official release."""
WINDOW_STRIDE: Final[int] = 60
MIN_WINDOW: Final[int] = 30


def assert_shape(name: str, array: np.ndarray, shape: tuple[int | None, ...]) -> None:
    """Raise ``ValueError`` naming ``name`` unless ``array.shape`` matches ``shape`` (None = any)."""
    ok = array.ndim == len(shape) and all(
        s is None or s == a for s, a in zip(shape, array.shape, strict=True)
    )
    if not ok:
        want = "(" + ", ".join("*" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{name}: expected shape {want}, got {tuple(array.shape)}")
