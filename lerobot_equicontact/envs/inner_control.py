"""Inner pose tracking at the physics rate: operational-space control (OSC) from MuJoCo's own
Jacobian (``mj_jacSite``) and joint-space inertia (``mj_fullM``), plus the wrist F/T read-out.

OSC law (world frame, at the TCP site; ``J = [J_p; J_r]`` is ``6 x nv``)::

    e      = [p_t - p ; log(R_t R^T)]                  pose error (world axes)
    Lambda = (J M^-1 J^T)^-1                           task-space inertia
    F      = Lambda (kp * e + kd * (V_ff - J qdot) - Jdot qdot)     kd = 2 * zeta * sqrt(kp)
    F     += (Lambda Lambda_d^-1 - I) F_ext,  F_ext = Lambda J M^-1 tau_ext    (arm only)
    tau    = J^T F + qfrc_bias - qfrc_passive + N^T M (kp_n (q_0 - q) - kd_n qdot)

with ``N^T = I - J^T Lambda J M^-1`` the dynamically consistent null-space projector (posture
task, arm only) and ``qfrc_bias`` the gravity + Coriolis forces (gravity compensation). The law is
equivariant: moving the target and the robot by one rigid transform moves the wrench with it. On
the arm, ``Lambda(q)`` depends on the joint configuration, so an external (contact) wrench would
accelerate the TCP differently at each platform pose; the inertia-shaping term (``tau_ext``: the
external joint torques of the previous physics step, ``qfrc_constraint``, a joint-torque-sensor
estimate) replaces that by a constant apparent inertia ``Lambda_d`` in the TCP frame
(docs/env.md, "Arm equivariance").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg.lapack import dgesv as _gesv

from .. import geometry as geo

_FULLM_NEEDS_QM: bool | None = None
_EYE6 = np.eye(6)


def full_inertia(mujoco, model, data, out: np.ndarray) -> np.ndarray:
    """Dense ``M(q)`` into ``out`` for both MuJoCo 3.x (``mj_fullM(m, dst, d.qM)``) and 4.x
    (``mj_fullM(m, d, dst)``); the signature is chosen once, not per call."""
    global _FULLM_NEEDS_QM
    if _FULLM_NEEDS_QM is None:
        _FULLM_NEEDS_QM = hasattr(mujoco.MjData, "qM")
    if _FULLM_NEEDS_QM:
        mujoco.mj_fullM(model, out, data.qM)
    else:
        mujoco.mj_fullM(model, data, out)
    return out


@dataclass
class OSCGains:
    kp_pos: float = 2500.0  # s^-2 (acceleration-level; stiffness = Lambda * kp)
    kp_rot: float = 2500.0
    damping_ratio: float = 1.0
    kp_null: float = 10.0
    damping_ratio_null: float = 1.0


class OperationalSpaceController:
    """Torques (``nv``) that make the TCP site track a world pose and twist."""

    def __init__(self, mujoco, model, site: str, gains: OSCGains | None = None, posture: bool = True,
                 dofs=None, qpos_index=None):
        """``dofs`` / ``qpos_index``: the robot's own dof and qpos indices when the model has other
        degrees of freedom (actuated fingers, a free object, as in the pick task); the torques are
        then ``len(dofs)`` long and computed from the robot's block of ``M`` only. ``None``: all."""
        self.mj = mujoco
        self.model = model
        self.site_id = model.site(site).id
        self.gains = gains or OSCGains()
        self.posture = posture
        nv = model.nv
        self._jac = np.zeros((6, nv))
        self._jacdot = np.zeros((6, nv))
        self._body_id = int(model.site_bodyid[self.site_id])
        self._M = np.zeros((nv, nv))
        self._MinvJ = np.zeros((6, nv))
        self._e = np.zeros(6)
        self._shaping_isotropic: tuple | None = None
        self.q0 = np.zeros(model.nq)
        g = self.gains
        self._kp = np.array([g.kp_pos] * 3 + [g.kp_rot] * 3)
        self._kd = 2.0 * g.damping_ratio * np.sqrt(self._kp)
        self._kd_null = 2.0 * g.damping_ratio_null * np.sqrt(g.kp_null)
        self.dofs = None if dofs is None else np.asarray(dofs, dtype=np.int64)
        self.qpos_index = None if qpos_index is None else np.asarray(qpos_index, dtype=np.int64)
        if self.dofs is not None:
            self.q0 = np.zeros(len(self.qpos_index) if self.qpos_index is not None else model.nq)
        #: desired task-space inverse inertia ``Lambda_d^-1`` (6 x 6, TCP frame) for inertia shaping (set
        #: by the arm, see ``ArmEmbodiment.TASK_INERTIA_INV``), or ``None`` (the floating tool): with it an
        #: external wrench accelerates the TCP by ``Lambda_d^-1 F_ext`` in every configuration instead of
        #: the configuration-dependent ``Lambda(q)^-1 F_ext``
        self.task_inertia_inv: np.ndarray | None = None

    def site_pose(self, data) -> np.ndarray:
        g = np.eye(4)
        g[:3, :3] = data.site_xmat[self.site_id].reshape(3, 3)
        g[:3, 3] = data.site_xpos[self.site_id]
        return g

    def site_twist_world(self, data) -> np.ndarray:
        """``[v; w]`` of the site in world axes (``J qdot``); needs a fresh ``mj_jacSite``."""
        self.mj.mj_jacSite(self.model, data, self._jac[:3], self._jac[3:], self.site_id)
        return self._jac @ data.qvel

    def torques(self, data, g_target: np.ndarray, twist_ff_world: np.ndarray | None = None) -> np.ndarray:
        """Joint torques tracking ``g_target`` (with the feed-forward world twist, if given).

        Called after ``mj_step1`` or ``mj_forward`` (the Jacobians, ``qfrc_bias`` and the factorization of
        ``M(q)`` must be those of ``data.qpos``). With ``dofs`` set (e.g. a gripper or a free peg share the
        model) the same law runs on the robot's block of the Jacobian and mass matrix, and the other dofs
        get no torque from here.
        """
        mj, m = self.mj, self.model
        jac, jacdot = self._jac, self._jacdot
        mj.mj_jacSite(m, data, jac[:3], jac[3:], self.site_id)
        mj.mj_jacDot(m, data, jacdot[:3], jacdot[3:], data.site_xpos[self.site_id], self._body_id)
        if self.dofs is None:
            J, Jdot, qvel = jac, jacdot, data.qvel
            bias, passive, q = data.qfrc_bias, data.qfrc_passive, data.qpos
            tau_ext = data.qfrc_constraint
            # (M^-1 J^T)^T from the sparse factorization of M(q) that mj_step1 / mj_forward computed
            mj.mj_solveM(m, data, self._MinvJ, J)
            MinvJt = self._MinvJ.T
            M = None  # products with M(q): mj_mulM
        else:
            full_inertia(mj, m, data, self._M)
            idx = self.dofs
            J, M, Jdot, qvel = jac[:, idx], self._M[np.ix_(idx, idx)], jacdot[:, idx], data.qvel[idx]
            bias, passive = data.qfrc_bias[idx], data.qfrc_passive[idx]
            q = data.qpos[self.qpos_index]
            tau_ext = data.qfrc_constraint[idx]
            MinvJt = np.linalg.solve(M, J.T)
        R = data.site_xmat[self.site_id].reshape(3, 3)
        e = self._e
        e[:3] = g_target[:3, 3] - data.site_xpos[self.site_id]
        with geo.checks_disabled():
            e[3:] = geo.so3_log(g_target[:3, :3] @ R.T)
        v = J @ qvel
        v_err = -v if twist_ff_world is None else twist_ff_world - v
        Lam_inv = J @ MinvJt
        # np.linalg.inv's LAPACK call (gesv against the identity, the same result) without numpy's wrapper
        Lam, info = _gesv(Lam_inv, _EYE6)[2:]
        if info != 0 or not np.isfinite(Lam).all() or np.abs(Lam).max() > 1e6:
            # (near) singular arm: damp the task-space inertia
            Lam = np.linalg.pinv(Lam_inv, rcond=1e-4)
        # task-space bias: subtract Jdot qdot so the commanded acceleration is the task's own
        a = self._kp * e + self._kd * v_err - Jdot @ qvel
        if self.task_inertia_inv is not None:
            # inertia shaping: the external joint torques of the last physics step (contacts, joint
            # limits; what the Panda's joint-torque sensors give as tau_ext, one 600 Hz sample old) as
            # a dynamically consistent task-space wrench F_ext = Lambda J M^-1 tau_ext; adding
            # (Lambda Lambda_d^-1 - I) F_ext makes the closed loop x'' = a_cmd + Lambda_d^-1 F_ext in
            # every configuration (Lambda_d rotates with the TCP: equivariant)
            F_ext = Lam @ (tau_ext @ MinvJt)
            Ld_inv = self._shaping_world(R)
            F = Lam @ (a + Ld_inv @ F_ext) - F_ext
        else:
            F = Lam @ a
        # cancel gravity/Coriolis and the joints' passive damping, so that the task-space dynamics
        # do not depend on the arm's configuration (equivariance up to null-space/torque limits)
        tau = J.T @ F + bias - passive
        if self.posture:
            a_null = self.gains.kp_null * (self.q0 - q) - self._kd_null * qvel
            if M is None:
                w = np.empty(m.nv)
                mj.mj_mulM(m, data, w, a_null)
            else:
                w = M @ a_null
            # N^T w = w - J^T Lambda (M^-1 J^T)^T w
            tau = tau + w - J.T @ (Lam @ (w @ MinvJt))
        return tau

    def _shaping_world(self, R: np.ndarray) -> np.ndarray:
        """``A Lambda_d^-1 A^T`` with ``A = diag(R, R)``: the desired inverse inertia in world axes (itself
        when each 3 x 3 block is a multiple of the identity, as the arm's)."""
        Ld = self.task_inertia_inv
        if self._shaping_isotropic is None or self._shaping_isotropic[0] is not Ld:
            iso = all(np.allclose(Ld[i:i + 3, j:j + 3], Ld[i, j] * np.eye(3) if i == j else 0.0, rtol=0, atol=0)
                      for i in (0, 3) for j in (0, 3))
            self._shaping_isotropic = (Ld, iso)
        if self._shaping_isotropic[1]:
            return Ld
        A = np.zeros((6, 6))
        A[:3, :3] = A[3:, 3:] = R
        return A @ Ld @ A.T


class ToolContactForce:
    """Net contact force the rest of the scene exerts on the tool subtree (world axes, N).

    What a robot's collision reflex estimates (external force from joint torques minus the model),
    without the tool's own inertial load that the wrist F/T also measures when the arm accelerates.
    Contacts inside the tool subtree, and with ``ignore_bodies`` (a grasped free peg), do not count.
    """

    def __init__(self, mujoco, model, tool_body: str = "tool", ignore_bodies: tuple[int, ...] = ()):
        self.mj, self.model = mujoco, model
        tool = model.body(tool_body).id
        in_tool = np.zeros(model.nbody, dtype=bool)
        for b in range(model.nbody):
            a = b
            while a > 0 and a != tool:
                a = int(model.body_parentid[a])
            in_tool[b] = a == tool
        self._tool_geom = in_tool[model.geom_bodyid]
        self._ignored_geom = np.isin(model.geom_bodyid, np.asarray(ignore_bodies, dtype=np.int64))
        self._f6 = np.zeros(6)

    def __call__(self, data) -> np.ndarray:
        total = np.zeros(3)
        for i in range(data.ncon):
            c = data.contact[i]
            on1, on2 = self._tool_geom[c.geom1], self._tool_geom[c.geom2]
            if on1 == on2 or self._ignored_geom[c.geom2 if on1 else c.geom1]:
                continue
            self.mj.mj_contactForce(self.model, data, i, self._f6)
            f = c.frame.reshape(3, 3).T @ self._f6[:3]  # force of geom1 on geom2, world axes
            total += f if on2 else -f
        return total


class WristForceTorque:
    """External wrench on the tool from the flange F/T sensor, gravity-compensated, at the TCP.

    MuJoCo's ``force``/``torque`` sensors give the wrench ``(f_s, m_s)`` that the flange exerts on
    the tool subtree, in the sensor-site frame. With ``m`` the subtree mass, ``r`` its centre of
    mass in the site frame and ``g`` gravity, the environment's wrench on the tool is (quasi-static)

        f_ext = -R^T m g - f_s,   m_ext = r x (-R^T m g) - m_s     (site frame),

    then moved to the TCP with :func:`geometry.act_on_wrench` (``F_tcp = Ad_{g_site,tcp}^T F_site``).
    Inertial loads during acceleration remain in the signal, as on a real sensor.

    A **payload** (:meth:`set_payload`: a grasped object's mass and centre of mass in the site
    frame, what a real arm is told after a grasp, e.g. the Panda's end-effector load) is
    compensated the same way: its weight is not an external wrench.
    """

    def __init__(self, mujoco, model, tool_body: str = "tool", site: str = "ft_site", tcp_site: str = "tcp"):
        self.model = model
        self.body_id = model.body(tool_body).id
        self.site_id = model.site(site).id
        self.mass = float(model.body_subtreemass[self.body_id])
        fs, ts = model.sensor("ft_force"), model.sensor("ft_torque")
        self._fa, self._ta = int(fs.adr[0]), int(ts.adr[0])
        tcp_in_site = np.eye(4)
        tcp_in_site[:3, 3] = model.site_pos[model.site(tcp_site).id] - model.site_pos[self.site_id]
        with geo.checks_disabled():
            # constant wrench transfer site -> tcp: F_tcp = Ad_{g_tcp_site}^T F_site (act_on_wrench)
            self._site_to_tcp = geo.adjoint(tcp_in_site).T
        self.set_payload(0.0)

    def set_payload(self, mass: float, com_in_site=(0.0, 0.0, 0.0)) -> None:
        """Compensate a held payload of ``mass`` kg whose centre of mass is ``com_in_site`` (m, in
        the sensor-site frame) from now on; ``set_payload(0)`` removes it."""
        self._payload_mass = float(mass)
        self._payload_com = np.asarray(com_in_site, dtype=np.float64).reshape(3)

    def hold_body(self, data, body: int) -> None:
        """Make body ``body`` (e.g. a grasped peg) the payload, as it is held now: its mass and its
        centre of mass in the sensor-site frame (held rigidly from here on)."""
        R = data.site_xmat[self.site_id].reshape(3, 3)
        self.set_payload(float(self.model.body_mass[body]), R.T @ (data.xipos[body] - data.site_xpos[self.site_id]))

    @property
    def payload(self) -> tuple[float, np.ndarray]:
        """``(mass, com_in_site)`` of the compensated payload (mass 0: none)."""
        return self._payload_mass, self._payload_com.copy()

    def raw(self, data) -> np.ndarray:
        return np.concatenate([data.sensordata[self._fa : self._fa + 3], data.sensordata[self._ta : self._ta + 3]])

    def external_wrench_tcp(self, data) -> np.ndarray:
        R = data.site_xmat[self.site_id].reshape(3, 3)
        w_site = -R.T @ (self.mass * self.model.opt.gravity)
        r = R.T @ (data.subtree_com[self.body_id] - data.site_xpos[self.site_id])
        raw = self.raw(data)
        F_site = np.empty(6)
        F_site[:3] = w_site - raw[:3]
        (rx, ry, rz), (wx, wy, wz) = r.tolist(), w_site.tolist()
        F_site[3:] = (ry * wz - rz * wy, rz * wx - rx * wz, rx * wy - ry * wx)  # r x w_site
        F_site[3:] -= raw[3:]
        if self._payload_mass > 0:
            w_pay = -R.T @ (self._payload_mass * self.model.opt.gravity)
            F_site[:3] += w_pay
            F_site[3:] += np.cross(self._payload_com, w_pay)
        return self._site_to_tcp @ F_site
