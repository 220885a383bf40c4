"""Rotations, rigid/similarity transforms, Umeyama alignment and gravity alignment (numpy; torch twins
of the model-facing conversions live in :mod:`egoego_lib.geometry.torch_rotations`)."""

from egoego_lib.geometry.gravity import gravity_alignment, rotation_between, yaw_of_direction, yaw_rotation
from egoego_lib.geometry.rotations import (
    axis_angle_to_matrix,
    axis_angle_to_quat,
    euler_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quat,
    matrix_to_rot6d,
    orthonormalize,
    quat_conjugate,
    quat_multiply,
    quat_slerp,
    quat_to_axis_angle,
    quat_to_matrix,
    random_rotations,
    relative_angle,
    rot6d_to_matrix,
    wxyz_to_xyzw,
    xyzw_to_wxyz,
)
from egoego_lib.geometry.transforms import Sim3, apply_transform, invert_transform, make_transform, umeyama

__all__ = [
    "Sim3",
    "apply_transform",
    "axis_angle_to_matrix",
    "axis_angle_to_quat",
    "euler_to_matrix",
    "gravity_alignment",
    "invert_transform",
    "make_transform",
    "matrix_to_axis_angle",
    "matrix_to_quat",
    "matrix_to_rot6d",
    "orthonormalize",
    "quat_conjugate",
    "quat_multiply",
    "quat_slerp",
    "quat_to_axis_angle",
    "quat_to_matrix",
    "random_rotations",
    "relative_angle",
    "rot6d_to_matrix",
    "rotation_between",
    "umeyama",
    "wxyz_to_xyzw",
    "xyzw_to_wxyz",
    "yaw_of_direction",
    "yaw_rotation",
]
