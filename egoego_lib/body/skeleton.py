"""The canonical SMPL-22 skeleton: one body (the SMPL neutral mean shape) for everybody.

The official release computes rest offsets once from SMPL-H male with betas = 0 and uses that
single body for every subject. The licensed model file is not available here, so the canonical
body is the SMPL **neutral** mean-shape T-pose, whose 22 rest joints are public (they agree to four
decimals with the MIT-licensed ``humanoid_smpl_neutral_mesh_vis.xml`` of the official release;
see ``reference/MOCAP_FORMATS.md``). Using neutral instead of male changes bone lengths by a few
millimetres to 4 cm; it is one of the documented deviations.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from jaxtyping import Float

from egoego_lib.conventions import (
    HEAD,
    JOINT_NAMES,
    LEFT_LEG,
    LEFT_TOE,
    NUM_JOINTS,
    PARENTS,
    R_WORLD_REST,
    RIGHT_LEG,
    RIGHT_TOE,
)

# SMPL neutral mean-shape T-pose joints, metres, model frame (+x left, +y up, +z forward).
_NEUTRAL_REST_JOINTS = (
    (-0.001795, -0.223333, +0.028219),
    (+0.067725, -0.314740, +0.021404),
    (-0.069466, -0.313855, +0.023899),
    (-0.004328, -0.114370, +0.001523),
    (+0.102001, -0.689938, +0.016908),
    (-0.107756, -0.696424, +0.015049),
    (+0.001159, +0.020810, +0.002615),
    (+0.088406, -1.087899, -0.026785),
    (-0.091982, -1.094839, -0.027263),
    (+0.002616, +0.073732, +0.028040),
    (+0.114764, -1.143690, +0.092503),
    (-0.117354, -1.142983, +0.096085),
    (-0.000162, +0.287603, -0.014817),
    (+0.081461, +0.195482, -0.006050),
    (-0.079143, +0.192565, -0.010575),
    (+0.004990, +0.352572, +0.036532),
    (+0.172438, +0.225951, -0.014918),
    (-0.175155, +0.225116, -0.019719),
    (+0.432050, +0.213179, -0.042374),
    (-0.428897, +0.211787, -0.041119),
    (+0.681284, +0.222165, -0.043545),
    (-0.684196, +0.219560, -0.046679),
)


@dataclass(frozen=True, eq=False)
class Skeleton:
    """A 22-joint SMPL-ordered skeleton given by its rest joints in the model frame."""

    rest_joints: np.ndarray
    """(22, 3) rest (T-pose) joint positions in the model frame, metres."""
    names: tuple[str, ...] = JOINT_NAMES
    parents: tuple[int, ...] = PARENTS

    def __post_init__(self) -> None:
        rest = np.asarray(self.rest_joints, dtype=np.float64)
        if rest.shape != (NUM_JOINTS, 3):
            raise ValueError(f"rest_joints must be (22, 3), got {rest.shape}")
        rest.setflags(write=False)
        object.__setattr__(self, "rest_joints", rest)

    @cached_property
    def offsets(self) -> Float[np.ndarray, "22 3"]:
        """Child minus parent rest position; the root's entry is its rest position."""
        off = self.rest_joints.copy()
        for j, p in enumerate(self.parents):
            if p >= 0:
                off[j] -= self.rest_joints[p]
        off.setflags(write=False)
        return off

    @cached_property
    def bone_lengths(self) -> Float[np.ndarray, "22"]:
        """Length of the bone from each joint's parent to it (0 for the root)."""
        lengths = np.linalg.norm(self.offsets, axis=-1)
        lengths[0] = 0.0
        return lengths

    @cached_property
    def children(self) -> tuple[tuple[int, ...], ...]:
        return tuple(tuple(c for c, p in enumerate(self.parents) if p == j) for j in range(NUM_JOINTS))

    @property
    def leg_length(self) -> float:
        """Mean of left and right hip->knee->ankle chain lengths (metres): the retargeting scale."""
        left = sum(self.bone_lengths[j] for j in LEFT_LEG[1:])
        right = sum(self.bone_lengths[j] for j in RIGHT_LEG[1:])
        return float((left + right) / 2)

    @property
    def head_height(self) -> float:
        """Height of the head joint above the lower toe joint in the rest pose (metres)."""
        y = self.rest_joints[:, 1]
        return float(y[HEAD] - min(y[LEFT_TOE], y[RIGHT_TOE]))

    def rest_pose_world(self) -> tuple[Float[np.ndarray, "22 3"], Float[np.ndarray, "22 3 3"]]:
        """Rest joints standing in the z-up world (toes on z = 0) and their global rotations."""
        joints = self.rest_joints @ R_WORLD_REST.T
        joints[:, 2] -= min(joints[LEFT_TOE, 2], joints[RIGHT_TOE, 2])
        return joints, np.broadcast_to(R_WORLD_REST, (NUM_JOINTS, 3, 3)).copy()


def canonical_skeleton() -> Skeleton:
    """The canonical body every clip is retargeted to (SMPL neutral mean shape)."""
    return _CANONICAL


_CANONICAL = Skeleton(np.array(_NEUTRAL_REST_JOINTS))
