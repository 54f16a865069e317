"""The arm's operational-space law (``envs/inner_control.py``) against its docstring's formulas
written out densely (``mj_fullM``, explicit inverses and projector), in states with contacts: the
fast implementation (sparse ``mj_solveM``, LAPACK ``gesv``, matrix-free null-space projection)
must give the same torques."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

mujoco = pytest.importorskip("mujoco")

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.control import GainMode, gains_for  # noqa: E402
from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402


def dense_torques(osc, m, d, g_t, twist):
    J = np.zeros((6, m.nv))
    Jdot = np.zeros((6, m.nv))
    mujoco.mj_jacSite(m, d, J[:3], J[3:], osc.site_id)
    mujoco.mj_jacDot(m, d, Jdot[:3], Jdot[3:], d.site_xpos[osc.site_id], osc._body_id)
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, M, d.qM) if hasattr(d, "qM") else mujoco.mj_fullM(m, d, M)
    R = d.site_xmat[osc.site_id].reshape(3, 3)
    e = np.r_[g_t[:3, 3] - d.site_xpos[osc.site_id], geo.so3_log(g_t[:3, :3] @ R.T)]
    Minv = np.linalg.inv(M)
    Lam = np.linalg.inv(J @ Minv @ J.T)
    F = Lam @ (osc._kp * e + osc._kd * (twist - J @ d.qvel) - Jdot @ d.qvel)
    if osc.task_inertia_inv is not None:
        F_ext = Lam @ J @ Minv @ d.qfrc_constraint
        A = np.zeros((6, 6))
        A[:3, :3] = A[3:, 3:] = R
        F = F + (Lam @ A @ osc.task_inertia_inv @ A.T - np.eye(6)) @ F_ext
    NT = np.eye(m.nv) - J.T @ Lam @ J @ Minv
    a_null = osc.gains.kp_null * (osc.q0 - d.qpos) - osc._kd_null * d.qvel
    return J.T @ F + d.qfrc_bias - d.qfrc_passive + NT @ M @ a_null


@pytest.mark.parametrize("shaping", ["arm", "anisotropic", "none"])
def test_osc_torques_match_the_dense_formulas(shaping):
    env = EquiContactEnv(embodiment="arm", cameras=(), render_mode=None)
    rng = np.random.default_rng(3)
    try:
        env.reset(seed=1)
        # press the peg onto the board 8 mm beside the hole: free motion, then contact
        press = geo.pose_to_pos_rot6d(env.platform_pose @ geo.make_pose(np.eye(3), np.array([0.008, 0.0, 0.004])))
        action = np.concatenate([press, gains_for(GainMode.CONTACT)]).astype(np.float32)
        osc, m, d = env.osc, env.model, env.data
        if shaping == "anisotropic":
            osc.task_inertia_inv = np.diag([0.1, 0.2, 0.3, 4.0, 5.0, 6.0])
            osc.task_inertia_inv[0, 4] = osc.task_inertia_inv[4, 0] = 0.05
        elif shaping == "none":
            osc.task_inertia_inv = None
        checked = contacts = 0
        for step in range(150):
            _, _, term, trunc, _ = env.step(action)
            if term or trunc:
                break
            if step % 10:
                continue
            mujoco.mj_forward(m, d)
            for _ in range(3):
                g_t = env.ee_pose() @ geo.se3_exp(np.r_[rng.normal(0, 0.01, 3), rng.normal(0, 0.2, 3)])
                twist = rng.normal(0, 0.05, 6)
                ref = dense_torques(osc, m, d, g_t, twist)
                np.testing.assert_allclose(osc.torques(d, g_t, twist), ref, rtol=1e-9, atol=1e-9 * np.abs(ref).max())
                checked += 1
            contacts += bool(np.abs(d.qfrc_constraint).max() > 1e-6)
        assert checked >= 18 and contacts >= 1  # some states with contact forces (the shaping term is active)
    finally:
        env.close()
