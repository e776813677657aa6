"""Geometry helpers: rotation conversions, Kabsch, BPS encoding, signed distance to object meshes."""

from .kabsch import kabsch, rigid_fit
from .rotations import (
    axis_angle_to_matrix,
    axis_angle_to_quaternion,
    axis_angle_to_rot6d,
    identity_rot6d,
    matrix_to_axis_angle,
    matrix_to_quaternion,
    matrix_to_rot6d,
    quaternion_to_axis_angle,
    quaternion_to_matrix,
    rot6d_to_axis_angle,
    rot6d_to_matrix,
    rotation_about_y,
    slerp_quaternion,
)

__all__ = [n for n in dir() if not n.startswith("_")]
