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
from .checks import check_finite, check_pose, check_rotvec, check_shape
from .lie import _make_pose, _so3_exp, _so3_log
from .rotations import _matrix_to_quat, _matrix_to_rot6d, _quat_to_matrix, _rot6d_to_matrix

POS_ROT6D_DIM = 9
POS_ROTVEC_DIM = 6
POS_QUAT_DIM = 7


def pose_to_pos_rot6d(g: Any) -> Any:
    """``(..., 4, 4)`` -> ``(..., 9)`` = ``[p, R[:, 0], R[:, 1]]``."""
    g = as_array(g, "pose_to_pos_rot6d: g")
    check_pose(g, "pose_to_pos_rot6d: g")
    return backend(g).cat([g[..., :3, 3], _matrix_to_rot6d(g[..., :3, :3])], -1)


def pos_rot6d_to_pose(v: Any) -> Any:
    """``(..., 9)`` -> ``(..., 4, 4)``; the rotation is re-orthonormalised by Gram-Schmidt."""
    v = _checked_vector(v, POS_ROT6D_DIM, "pos_rot6d_to_pose: v [position(3), rot6d(6)]")
    return _make_pose(_rot6d_to_matrix(v[..., 3:], "pos_rot6d_to_pose: v[..., 3:9] (rot6d)"), v[..., :3])


def pose_to_pos_rotvec(g: Any) -> Any:
    """``(..., 4, 4)`` -> ``(..., 6)`` = ``[p, rotvec]``."""
    g = as_array(g, "pose_to_pos_rotvec: g")
    check_pose(g, "pose_to_pos_rotvec: g")
    return backend(g).cat([g[..., :3, 3], _so3_log(g[..., :3, :3])], -1)


def pos_rotvec_to_pose(v: Any) -> Any:
    """``(..., 6)`` -> ``(..., 4, 4)``."""
    v = _checked_vector(v, POS_ROTVEC_DIM, "pos_rotvec_to_pose: v [position(3), rotvec(3)]")
    check_rotvec(v[..., 3:], "pos_rotvec_to_pose: v[..., 3:6] (rotvec)")
    return _make_pose(_so3_exp(v[..., 3:]), v[..., :3])


def pose_to_pos_quat(g: Any) -> Any:
    """``(..., 4, 4)`` -> ``(..., 7)`` = ``[p, qx, qy, qz, qw]``."""
    g = as_array(g, "pose_to_pos_quat: g")
    check_pose(g, "pose_to_pos_quat: g")
    return backend(g).cat([g[..., :3, 3], _matrix_to_quat(g[..., :3, :3])], -1)


def pos_quat_to_pose(v: Any) -> Any:
    """``(..., 7)`` with quaternion in (x, y, z, w) order -> ``(..., 4, 4)``."""
    v = _checked_vector(v, POS_QUAT_DIM, "pos_quat_to_pose: v [position(3), quat xyzw(4)]")
    return _make_pose(_quat_to_matrix(v[..., 3:], "pos_quat_to_pose: v[..., 3:7] (quat xyzw)"), v[..., :3])


def _checked_vector(v: Any, dim: int, name: str) -> Any:
    v = as_array(v, name)
    check_shape(v, (dim,), name)
    check_finite(v, name)
    return v
