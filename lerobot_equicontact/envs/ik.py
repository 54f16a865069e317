"""Reachability for the arm: damped-least-squares inverse kinematics on MuJoCo's Jacobian.

Used at reset only (to place the arm at the start pose and to refuse unreachable tasks), never
in the control loop. Iteration: ``dq = J^T (J J^T + lambda^2 I)^-1 e`` with the world pose error
``e = [p_t - p; log(R_t R^T)]``, joints clipped inside their limits with a margin.
"""

from __future__ import annotations

import numpy as np

from .. import geometry as geo

JOINT_MARGIN = 0.05  # rad kept from every joint limit
MIN_SINGULAR_VALUE = 0.02  # of the 6x7 Jacobian; below this the pose is called singular


def solve_ik(mujoco, model, data, site_id, g_target, seeds, q_min, q_max, iters=150, tol=(5e-5, 5e-4), damping=0.02):
    """Return ``(q, info)``; ``q`` is None when no seed converges to a non-singular solution.

    ``data`` is a scratch ``MjData`` (its state is overwritten). ``info`` has the best residuals.
    The arm's joints are the model's first ``len(q_min)`` qpos/dof entries (other entries, such as
    the pick task's fingers and free peg, keep their values).
    """
    na = len(q_min)
    lo, hi = q_min + JOINT_MARGIN, q_max - JOINT_MARGIN
    jac = np.zeros((6, model.nv))
    best = {"pos_err": np.inf, "rot_err": np.inf, "sigma_min": 0.0}
    for seed in seeds:
        q = np.clip(np.asarray(seed, dtype=np.float64), lo, hi)
        for _ in range(iters):
            data.qpos[:na] = q
            mujoco.mj_kinematics(model, data)
            mujoco.mj_comPos(model, data)
            R = data.site_xmat[site_id].reshape(3, 3)
            with geo.checks_disabled():
                e_r = geo.so3_log(g_target[:3, :3] @ R.T)
            e = np.concatenate([g_target[:3, 3] - data.site_xpos[site_id], e_r])
            mujoco.mj_jacSite(model, data, jac[:3], jac[3:], site_id)
            pe, re = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
            if pe < tol[0] and re < tol[1]:
                break
            Ja = jac[:, :na]
            step = Ja.T @ np.linalg.solve(Ja @ Ja.T + damping**2 * np.eye(6), e)
            n = np.linalg.norm(step)
            if n > 0.3:
                step *= 0.3 / n
            q = np.clip(q + step, lo, hi)
        sigma = float(np.linalg.svd(jac[:, :na], compute_uv=False)[-1])
        if pe < best["pos_err"]:
            best = {"pos_err": pe, "rot_err": re, "sigma_min": sigma}
        if pe < tol[0] * 4 and re < tol[1] * 4 and sigma > MIN_SINGULAR_VALUE:
            return q, {"pos_err": pe, "rot_err": re, "sigma_min": sigma}
    return None, best
