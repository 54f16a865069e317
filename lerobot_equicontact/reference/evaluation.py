"""Accuracy of a reference provider on scenes with known frames, in the paper's table format.

The paper (appendix "Errors of Diff-EDF") reports per-axis RMSE: translation ``e_T,x/y/z`` in mm
and rotation ``e_R,x/y/z`` in degrees, "naively calculated from the Euler angles of the error
rotation matrix". Here: ``e_T = p_est - p_true`` in the **world** frame, and the error rotation
``R_true^T R_est`` (in the true hole frame) decomposed as extrinsic x-y-z Euler angles (scipy
``"xyz"``, the inverse of :func:`lerobot_equicontact.geometry.euler_xyz_to_matrix`).

The nominal pose handed to the provider (to resolve the square hole's 4-fold yaw symmetry) is the
true pose turned by ``nominal_yaw_deg`` about its hole axis: a deliberately imperfect yaw prior.
"""

from __future__ import annotations

import time

import numpy as np
from lerobot_equicontact import geometry as geo

from .base import ReferenceProvider, SceneObservation

COLUMNS = ("e_T,x", "e_T,y", "e_T,z", "e_R,x", "e_R,y", "e_R,z")


def pose_errors(est: np.ndarray, true: np.ndarray) -> np.ndarray:
    """``(6,)``: world translation error (mm) and Euler-xyz angles (deg) of ``R_true^T R_est``."""
    e_t = (est[:3, 3] - true[:3, 3]) * 1000.0
    e_r = np.degrees(geo.matrix_to_euler_xyz(true[:3, :3].T @ est[:3, :3]))
    return np.r_[e_t, e_r]


def reference_error(estimate: np.ndarray, true: np.ndarray, symmetry_order: int = 4) -> tuple[float, float]:
    """``(mm, deg)``: translation distance and geodesic rotation angle of an estimated frame from the
    copy of the true frame (turned by a multiple of ``360 / symmetry_order`` deg about its z: the
    square hole's and peg's symmetry) nearest the estimate."""
    from .postprocess import resolve_yaw_symmetry

    estimate, true = np.asarray(estimate, float), np.asarray(true, float)
    with geo.checks_disabled():
        copy = resolve_yaw_symmetry(geo.make_pose(geo.project_to_rotation(true[:3, :3]), true[:3, 3]), estimate,
                                    symmetry_order)
        angle = geo.rotation_angle(copy[:3, :3], estimate[:3, :3])
    return float(np.linalg.norm(estimate[:3, 3] - true[:3, 3]) * 1000.0), float(np.degrees(angle))


def evaluate_provider(provider: ReferenceProvider, scenes, nominal_yaw_deg: float = 20.0, seed: int = 0) -> dict:
    """Run ``provider`` on ``scenes`` (objects with ``points``, ``colors``, ``pose``).

    Returns ``{"errors": (S, 6), "rmse": (6,), "geodesic_deg": (S,), "seconds": (S,)}``.
    """
    yaw = geo.make_pose(geo.rot_z(np.deg2rad(nominal_yaw_deg)), np.zeros(3))
    errs, geod, secs = [], [], []
    for i, s in enumerate(scenes):
        provider.reset(seed + i)
        obs = SceneObservation(points=s.points, colors=s.colors, nominal_pose=np.asarray(s.pose) @ yaw)
        t0 = time.perf_counter()
        est = provider.estimate(obs).pose
        secs.append(time.perf_counter() - t0)
        errs.append(pose_errors(est, np.asarray(s.pose)))
        geod.append(np.rad2deg(geo.rotation_angle(np.asarray(s.pose)[:3, :3], est[:3, :3])))
    errs = np.array(errs)
    return {"errors": errs, "rmse": np.sqrt((errs**2).mean(0)), "geodesic_deg": np.array(geod), "seconds": np.array(secs)}


def format_rmse_row(name: str, rmse: np.ndarray) -> str:
    """A markdown table row ``| name | e_T,x | ... | e_R,z |`` with 2-3 significant decimals."""
    return "| " + name + " | " + " | ".join(f"{v:.2f}" for v in rmse) + " |"
