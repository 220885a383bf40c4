"""What every exporter shares: input checks and the motion in the Y-up file axes most tools expect.

File axes. BVH and glTF files are written **Y up** in the SMPL model frame (+x = the subject's left,
+y = up, +z = forward; what :data:`~egoego_lib.conventions.R_WORLD_REST` maps into our z-up world).
A world point ``p`` (z up) is ``R_WORLD_REST.T @ p`` in the file, i.e. ``(x, y, z) -> (x, z, -y)``;
Blender's default import axes (forward -Z, up Y) map it straight back to our world.

Rotations. The rotation formats (BVH, glTF, AMASS) store *local* joint rotations of the canonical
skeleton, so their joint positions are forward kinematics of the clip's rotations from its pelvis
trajectory. Importers write clips whose joints are exactly that FK; a clip whose stored joints differ
(e.g. stage 2 with ``joints="predicted"``) is exported by its rotations, and CSV keeps the stored joints.
"""

from __future__ import annotations

import warnings

import numpy as np
from jaxtyping import Float

from egoego_lib.body.kinematics import joints_from_global
from egoego_lib.body.skeleton import canonical_skeleton
from egoego_lib.conventions import JOINT_NAMES, NUM_JOINTS, PARENTS, R_WORLD_REST, assert_shape
from egoego_lib.motion.clip import MotionClip

Array = np.ndarray

ORTHONORMAL_TOLERANCE = 1e-3
"""Largest entry of ``|R Rᵀ - I|`` accepted as a rotation matrix (float32 clips are at ~1e-6)."""
FK_WARN_MM = 1.0
"""Warn when a clip's stored joints differ from FK of its rotations by more than this (millimetres)."""


class ExportError(ValueError):
    """The motion cannot be exported as asked; the message names the clip or file and the fix."""


def check_clip(clip: MotionClip) -> None:
    """Raise :class:`ExportError` unless every rotation is a proper rotation matrix.

    Shapes, zero length, NaN/Inf, fps and determinants are already checked when a
    :class:`~egoego_lib.motion.MotionClip` is built; this adds orthonormality (a sheared matrix can have
    determinant 1), which Euler angles, quaternions and axis-angle cannot represent.
    """
    R = clip.rotations.astype(np.float64)
    assert_shape("rotations", R, (clip.num_frames, NUM_JOINTS, 3, 3))
    err = np.abs(R @ np.swapaxes(R, -1, -2) - np.eye(3)).max(axis=(-2, -1))
    if err.max() > ORTHONORMAL_TOLERANCE:
        t, j = np.unravel_index(int(err.argmax()), err.shape)
        raise ExportError(
            f"clip {clip.name or '<unnamed>'}: rotations[{t}, {j}] ({JOINT_NAMES[j]}, frame {t}) is not a "
            f"rotation matrix (|R Rᵀ - I| = {err.max():.3g} > {ORTHONORMAL_TOLERANCE}); orthonormalize the "
            "rotations (egoego_lib.geometry.orthonormalize) before exporting"
        )


def fk_residual_mm(clip: MotionClip) -> float:
    """Stored joints vs FK of the rotations (mm); warns above :data:`FK_WARN_MM`."""
    res = clip.fk_residual() * 1000.0
    if res > FK_WARN_MM:
        warnings.warn(
            f"clip {clip.name or '<unnamed>'}: stored joints differ from FK of its rotations by up to "
            f"{res:.1f} mm; BVH, glTF and AMASS carry the rotations (joints = FK), CSV the stored joints",
            stacklevel=3,
        )
    return res


def fk_joints(clip: MotionClip) -> Float[Array, "T 22 3"]:
    """What the rotation formats carry: FK of the clip's rotations from its pelvis (z-up world, metres)."""
    return joints_from_global(clip.rotations.astype(np.float64), clip.joints[:, 0].astype(np.float64))


def local_rotations_file(clip: MotionClip) -> Float[Array, "T 22 3 3"]:
    """Local joint rotations in the Y-up file axes: the root's is ``R_WORLD_REST.T @ R_world_pelvis``,
    every other joint's is ``R_world_parentᵀ R_world_joint`` (the axis change cancels). All identity =
    the canonical T-pose standing upright."""
    R = clip.rotations.astype(np.float64)
    local = np.empty_like(R)
    local[:, 0] = R_WORLD_REST.T @ R[:, 0]
    for j, p in enumerate(PARENTS):
        if p >= 0:
            local[:, j] = np.swapaxes(R[:, p], -1, -2) @ R[:, j]
    assert local.shape == (clip.num_frames, NUM_JOINTS, 3, 3)
    return local


def to_file_axes(points_world: Float[Array, "*B 3"]) -> Float[Array, "*B 3"]:
    """z-up world -> Y-up file axes: ``(x, y, z) -> (x, z, -y)``."""
    return np.asarray(points_world, dtype=np.float64) @ R_WORLD_REST


def depth_first_order() -> tuple[int, ...]:
    """Joints in hierarchy (depth-first, SMPL children order) order: the BVH channel order."""
    children = canonical_skeleton().children
    out: list[int] = []

    def visit(j: int) -> None:
        out.append(j)
        for c in children[j]:
            visit(c)

    visit(0)
    assert sorted(out) == list(range(NUM_JOINTS))
    return tuple(out)


END_SITES_M: dict[int, tuple[float, float, float]] = {
    15: (0.0, 0.20, 0.0),  # head: joint 15 to the top of the skull (the head capsule's top)
    20: (0.08, 0.0, 0.0),  # left wrist: the hand capsule
    21: (-0.08, 0.0, 0.0),  # right wrist
    10: (0.0, 0.0, 0.05),  # left toe: the tip of the foot
    11: (0.0, 0.0, 0.05),  # right toe
}
"""Rest-frame end points of the leaf bones (metres from the leaf joint), where BVH and Blender need one."""
