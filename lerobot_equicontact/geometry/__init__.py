"""SE(3) geometry core: the one place where the project's rotation and pose math lives.

Every function is batched over leading dimensions and accepts numpy arrays or torch tensors
(dispatch on the input type; torch versions are differentiable), float32 or float64.

Conventions: poses are ``(..., 4, 4)`` homogeneous matrices; twists and wrenches are ordered
linear first (``[v; w]``, ``[f; m]``); quaternions are **(x, y, z, w)**; ``rot6d`` is the first
two columns of ``R``. See :mod:`.lie`, :mod:`.rotations`, :mod:`.layouts`, :mod:`.invariants`.
"""

from .alignment import kabsch, principal_frame, rotation_angle, rotation_mean
from .checks import check_pose, check_rotation, checks_disabled, checks_enabled, set_checks
from .invariants import elastic_wrench, gcev
from .layouts import (
    POS_QUAT_DIM,
    POS_ROT6D_DIM,
    POS_ROTVEC_DIM,
    pos_quat_to_pose,
    pos_rot6d_to_pose,
    pos_rotvec_to_pose,
    pose_to_pos_quat,
    pose_to_pos_rot6d,
    pose_to_pos_rotvec,
)
from .lie import (
    act_on_wrench,
    adjoint,
    displace_pose,
    hat,
    make_pose,
    se3_exp,
    se3_inverse,
    se3_log,
    so3_exp,
    so3_log,
    split_pose,
    transform_points,
    vee,
)
from .rotations import (
    euler_xyz_to_matrix,
    matrix_to_euler_xyz,
    matrix_to_quat,
    matrix_to_rot6d,
    matrix_to_rotvec,
    project_to_rotation,
    quat_to_matrix,
    rot6d_to_matrix,
    rot_x,
    rot_y,
    rot_z,
    rotvec_to_matrix,
)

__all__ = [name for name in dir() if not name.startswith("_")]
