"""Pose <-> flat vector layouts used in datasets, observations and actions.

* world poses: ``[p (3), rot6d (6)]`` = 9 numbers (``observation.state``, env actions,
  ``observation.reference_pose``). rot6d avoids the rotation-vector sign flip of the usual
  180-degree end-effector orientation (paper, appendix "Details on models").
* relative poses (end-effector frame): ``[p (3), rotvec (3)]`` = 6 numbers (G-CompACT actions,
  as in the authors' code); relative rotations stay small, far from the flip.
* ``[p (3), quat xyzw (4)]`` = 7 numbers, for interoperability.
"""

from __future__ import annotations

from typing import Any

from ._backend import as_array, backend
from .checks import check_shape
from .lie import make_pose
from .rotations import (
    matrix_to_quat,
    matrix_to_rot6d,
    matrix_to_rotvec,
    quat_to_matrix,
    rot6d_to_matrix,
    rotvec_to_matrix,
)

POS_ROT6D_DIM = 9
POS_ROTVEC_DIM = 6
POS_QUAT_DIM = 7


def pose_to_pos_rot6d(g: Any) -> Any:
    """``(..., 4, 4)`` -> ``(..., 9)`` = ``[p, R[:, 0], R[:, 1]]``."""
    g = as_array(g)
    check_shape(g, (4, 4), "g")
    return backend(g).cat([g[..., :3, 3], matrix_to_rot6d(g[..., :3, :3])], -1)


def pos_rot6d_to_pose(v: Any) -> Any:
    """``(..., 9)`` -> ``(..., 4, 4)``; the rotation is re-orthonormalised by Gram-Schmidt."""
    v = as_array(v)
    check_shape(v, (POS_ROT6D_DIM,), "pose vector [position(3), rot6d(6)]")
    return make_pose(rot6d_to_matrix(v[..., 3:]), v[..., :3])


def pose_to_pos_rotvec(g: Any) -> Any:
    """``(..., 4, 4)`` -> ``(..., 6)`` = ``[p, rotvec]``."""
    g = as_array(g)
    check_shape(g, (4, 4), "g")
    return backend(g).cat([g[..., :3, 3], matrix_to_rotvec(g[..., :3, :3])], -1)


def pos_rotvec_to_pose(v: Any) -> Any:
    """``(..., 6)`` -> ``(..., 4, 4)``."""
    v = as_array(v)
    check_shape(v, (POS_ROTVEC_DIM,), "pose vector [position(3), rotvec(3)]")
    return make_pose(rotvec_to_matrix(v[..., 3:]), v[..., :3])


def pose_to_pos_quat(g: Any) -> Any:
    """``(..., 4, 4)`` -> ``(..., 7)`` = ``[p, qx, qy, qz, qw]``."""
    g = as_array(g)
    check_shape(g, (4, 4), "g")
    return backend(g).cat([g[..., :3, 3], matrix_to_quat(g[..., :3, :3])], -1)


def pos_quat_to_pose(v: Any) -> Any:
    """``(..., 7)`` with quaternion in (x, y, z, w) order -> ``(..., 4, 4)``."""
    v = as_array(v)
    check_shape(v, (POS_QUAT_DIM,), "pose vector [position(3), quat xyzw(4)]")
    return make_pose(quat_to_matrix(v[..., 3:]), v[..., :3])
