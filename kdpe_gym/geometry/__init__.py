"""Rotation conversions and SO(3) maps for numpy arrays and torch tensors (same names for both).

See :mod:`kdpe_gym.geometry.rotations` for the conventions (rot6d rows, quaternion order).
"""

from kdpe_gym.geometry.rotations import (
    QuaternionOrder,
    axis_angle_to_matrix,
    axis_angle_to_quaternion,
    canonicalize_quaternion,
    geodesic_angle,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rotation_6d,
    quaternion_to_axis_angle,
    quaternion_to_matrix,
    rotation_6d_to_matrix,
    so3_exp,
    so3_log,
)

__all__ = [
    "QuaternionOrder",
    "axis_angle_to_matrix",
    "axis_angle_to_quaternion",
    "canonicalize_quaternion",
    "geodesic_angle",
    "matrix_to_axis_angle",
    "matrix_to_quaternion",
    "matrix_to_rotation_6d",
    "quaternion_to_axis_angle",
    "quaternion_to_matrix",
    "rotation_6d_to_matrix",
    "so3_exp",
    "so3_log",
]
