"""Forward and inverse kinematics on a 22-joint skeleton.

FK: local joint rotations (each relative to its parent, in the rest frame) and the root (pelvis)
position in the world -> global joint rotations ``R_world_joint`` and joint positions.
IK: global rotations -> local rotations (the inverse chain). Root rotation local = global.
"""

from __future__ import annotations

import numpy as np
from jaxtyping import Float

from egoego_lib.body.skeleton import Skeleton, canonical_skeleton
from egoego_lib.conventions import NUM_JOINTS, assert_shape

Array = np.ndarray


def local_to_global(
    local_rot: Float[Array, "*B 22 3 3"], skeleton: Skeleton | None = None
) -> Float[Array, "*B 22 3 3"]:
    skel = skeleton or canonical_skeleton()
    local_rot = np.asarray(local_rot, dtype=np.float64)
    assert_shape("local_rot", local_rot[(0,) * (local_rot.ndim - 3)], (NUM_JOINTS, 3, 3))
    glob = np.empty_like(local_rot)
    for j, p in enumerate(skel.parents):
        glob[..., j, :, :] = (
            local_rot[..., j, :, :] if p < 0 else glob[..., p, :, :] @ local_rot[..., j, :, :]
        )
    return glob


def global_to_local(
    global_rot: Float[Array, "*B 22 3 3"], skeleton: Skeleton | None = None
) -> Float[Array, "*B 22 3 3"]:
    skel = skeleton or canonical_skeleton()
    global_rot = np.asarray(global_rot, dtype=np.float64)
    assert_shape("global_rot", global_rot[(0,) * (global_rot.ndim - 3)], (NUM_JOINTS, 3, 3))
    local = np.empty_like(global_rot)
    for j, p in enumerate(skel.parents):
        local[..., j, :, :] = (
            global_rot[..., j, :, :]
            if p < 0
            else np.swapaxes(global_rot[..., p, :, :], -1, -2) @ global_rot[..., j, :, :]
        )
    return local


def joints_from_global(
    global_rot: Float[Array, "*B 22 3 3"], root_world: Float[Array, "*B 3"], skeleton: Skeleton | None = None
) -> Float[Array, "*B 22 3"]:
    """Joint positions from global rotations and the pelvis position (rest offsets rotated by the parent)."""
    skel = skeleton or canonical_skeleton()
    global_rot = np.asarray(global_rot, dtype=np.float64)
    root_world = np.asarray(root_world, dtype=np.float64)
    if root_world.shape != (*global_rot.shape[:-3], 3):
        raise ValueError(f"root_world must be {(*global_rot.shape[:-3], 3)}, got {root_world.shape}")
    joints = np.empty(global_rot.shape[:-1])
    joints[..., 0, :] = root_world
    for j, p in enumerate(skel.parents):
        if p >= 0:
            joints[..., j, :] = joints[..., p, :] + global_rot[..., p, :, :] @ skel.offsets[j]
    return joints


def forward_kinematics(
    local_rot: Float[Array, "*B 22 3 3"], root_world: Float[Array, "*B 3"], skeleton: Skeleton | None = None
) -> tuple[Float[Array, "*B 22 3"], Float[Array, "*B 22 3 3"]]:
    """Returns ``(joints_world, R_world_joint)``."""
    glob = local_to_global(local_rot, skeleton)
    return joints_from_global(glob, root_world, skeleton), glob
