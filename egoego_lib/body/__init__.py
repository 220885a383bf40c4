"""The canonical SMPL-22 body: skeleton, kinematics and the official 198-d representation."""

from egoego_lib.body.kinematics import (
    forward_kinematics,
    global_to_local,
    joints_from_global,
    local_to_global,
)
from egoego_lib.body.representation import (
    CanonicalFrame,
    MinMaxNormalizer,
    canonical_frame,
    canonicalize,
    from_pose_vector,
    head_condition_mask,
    to_pose_vector,
)
from egoego_lib.body.skeleton import Skeleton, canonical_skeleton

__all__ = [
    "CanonicalFrame",
    "MinMaxNormalizer",
    "Skeleton",
    "canonical_frame",
    "canonical_skeleton",
    "canonicalize",
    "forward_kinematics",
    "from_pose_vector",
    "global_to_local",
    "head_condition_mask",
    "joints_from_global",
    "local_to_global",
    "to_pose_vector",
]
