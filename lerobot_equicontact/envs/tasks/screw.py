"""``screw``: align a threaded peg to a threaded hole and screw it in (the paper's screwing task).

Scene (on the peg-in-hole platform, the same board, tape and hole frame):

* a **round peg** held rigidly in the hand (its tip is the TCP), whatever ``peg_shape`` says, and a
  **round hole** (``scene.round_hole_geoms``, the env's ``clearance``);
* the hole's smooth bore ends at the **thread start**, ``THREAD_START`` below the surface: a stop
  (geom ``thread_crest``, the first crest of the internal thread) that a peg pushed straight down
  rests on;
* the **thread** is a massless-ish ``thread_follower`` body in the hole with a slide
  (``thread_axial``) and a hinge (``thread_turn``) on the hole axis, coupled by a joint equality
  ``axial = PITCH / (2 pi) * turn`` (a right-handed single-start thread, ``PITCH`` per turn), with
  a Coulomb friction torque ``THREAD_FRICTION_TORQUE`` on the hinge (a prevailing-torque thread);
* **engagement**: when the peg presses the thread start (its lowest point within ``START_REACH`` of
  it, the wrist's axial force >= ``ENGAGE_FORCE``) aligned with the hole axis (tilt <= ``ENGAGE_TILT_DEG``, tip within ``ENGAGE_LATERAL`` of the
  axis), a weld equality (``thread_lock``) between the tool and the follower turns on and the
  crest stops colliding (the peg's thread now runs in the hole's): from then on the peg can only
  move along the helix, its axial advance tied to its rotation. Pressed onto the thread start while
  tilted beyond the tolerance and turned by ``CROSS_THREAD_DEG`` in the screwing direction, the peg **cross-threads**: a
  second weld (``thread_jam``) seizes it where it is, for the rest of the episode.

The engagement rule is evaluated once per env step (30 Hz): the task interface has no per-substep
hook (see ``docs/env.md``, "Screwing").

Reference frame: the **hole frame** (the platform pose, as in ``insert``), not the paper's
end-effector pose at full insertion: the two differ by a fixed transform, and the hole frame keeps
the rotation of the screwing (``-SUCCESS_TURNS/2 .. +SUCCESS_TURNS/2`` turns of yaw plus a small
overturn, see the expert) well inside +-90 deg, where the GCEV's rotational part ``2 sin(theta) n``
is monotonic: beyond it a yaw of ``90 + a`` deg reads as ``90 - a``, and near it ``sin`` is flat, so a
policy fed the GCEV cannot tell how far it has turned (measured: with +-100 deg and with +-80 deg
rotations the small-budget policy overshot the pre-wind past -90 deg and kept turning through a
full circle, docs/env.md "Screwing"). Hence ``SUCCESS_TURNS`` = 0.3, not a half turn.

Success: engaged and turned by ``SUCCESS_TURNS`` since engagement (so inserted to
``SUCCESS_DEPTH``), with the episode's sustained wrist force ``<= FORCE_LIMIT`` and peak twisting torque
(about the tool axis) ``<= TORQUE_LIMIT``, held for the core's success hold. A timed-out episode is
``cross_threaded``, ``over_force``, ``over_torque``, ``not_engaged`` (the thread never locked) or
``timeout`` (locked, not turned far enough), in that order.
"""

from __future__ import annotations

import dataclasses
import math
from typing import ClassVar

import numpy as np

from ... import geometry as geo
from ...reference.platform import HOLE_DEPTH, PEG_SIDE
from ..presets import sample_start_pose
from ..validation import CONTROL_FPS
from .base import Task

#: Thread pitch (m per turn): a Tr24x5-like trapezoidal thread (ISO 2904) on the 25 mm peg.
PITCH = 0.005
#: Depth of the thread start (the first crest) below the board surface, m.
THREAD_START = 0.012
THREAD_LENGTH = HOLE_DEPTH - THREAD_START - 0.002  # the follower's axial travel, m
#: Success: this many turns since the thread locked (right-handed: positive about the hole's z).
SUCCESS_TURNS = 0.3
SUCCESS_DEPTH = THREAD_START + SUCCESS_TURNS * PITCH  # the tip's depth at success, m
#: Engagement: pressed onto the thread start with this crest force (N), aligned within these.
ENGAGE_FORCE = 2.0
ENGAGE_TILT_DEG = 3.0
ENGAGE_LATERAL = 0.0006  # m, tip to hole axis (the bore's play is clearance / 2 = 0.5 mm)
START_REACH = 0.0003  # m: the peg's lowest point this close to the thread start counts as on it
CROSS_THREAD_DEG = 30.0  # turned this far while pressed and misaligned: cross-threaded
#: Coulomb friction torque of the thread (N m): a prevailing-torque (nylon-insert) thread.
THREAD_FRICTION_TORQUE = 0.15
#: Limits on the episode's sustained wrist force |f| (N: the smaller of two consecutive 30 Hz samples,
#: so a single-sample impact transient of the arm's stiff contacts does not count, a squeeze does)
#: and on its peak twisting torque |m_z| (N m, tool axis).
FORCE_LIMIT = 50.0
TORQUE_LIMIT = 1.5
#: The thread constraints' solver parameters: the board contacts' time constant, and an impedance
#: close to 1 so that the load-dependent violation of the coupling stays far below the pitch
#: (measured in docs/env.md, "Screwing").
THREAD_SOLREF = (0.005, 1.0)
THREAD_SOLIMP = (0.999, 0.9999, 0.0001, 0.5, 2.0)
#: The follower's axial mass (kg) and rotational inertia (kg m^2), as joint armature: they set the
#: constraints' effective mass (MuJoCo's soft constraints yield in proportion to force / mass).
FOLLOWER_AXIAL_MASS = 0.5
FOLLOWER_INERTIA = 1e-3

CREST_HALF_THICKNESS = 0.001
#: Seating after engagement (s): the weld's target moves from where the peg locked (up to
#: ENGAGE_TILT_DEG / ENGAGE_LATERAL off) onto the axis, instead of snapping there (on the arm a snap
#: spiked the wrist force to 75-95 N).
SEAT_S = 0.2


def add_screw_parts(spec, scene) -> None:
    """The round peg in the hand, the round threaded hole, the thread follower and its equalities."""
    import mujoco

    from .. import scene as sc
    from .insert import add_held_peg

    add_held_peg(spec, dataclasses.replace(scene, peg_shape="round"))
    platform = spec.body("platform")
    for g in list(platform.geoms):  # the base's hole (square or round): replaced by the round one
        if not g.name.startswith("tape"):
            spec.delete(g)
    sc.round_hole_geoms(spec, platform, scene.clearance)
    r = (PEG_SIDE + scene.clearance) / 2
    crest = platform.add_geom(spec.find_default("board"), name="thread_crest", type=mujoco.mjtGeom.mjGEOM_BOX,
                              pos=[0, 0, THREAD_START + CREST_HALF_THICKNESS], size=[r, r, CREST_HALF_THICKNESS])
    crest.rgba = [0.55, 0.55, 0.58, 1]
    f = platform.add_body(name="thread_follower", pos=[0, 0, THREAD_START])
    f.explicitinertial = True
    f.mass, f.ipos, f.inertia = 0.01, [0, 0, 0], [1e-5, 1e-5, 1e-5]
    f.add_joint(name="thread_axial", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[-0.002, THREAD_LENGTH],
                armature=FOLLOWER_AXIAL_MASS)
    f.add_joint(name="thread_turn", type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0, 0, 1], armature=FOLLOWER_INERTIA,
                frictionloss=THREAD_FRICTION_TORQUE)
    f.add_site(name="thread_site", pos=[0, 0, 0], size=[0.002, 0.002, 0.002], rgba=[1, 0, 1, 1], group=4)
    coupling = spec.add_equality(name="thread_coupling", type=mujoco.mjtEq.mjEQ_JOINT, objtype=mujoco.mjtObj.mjOBJ_JOINT,
                                 name1="thread_axial", name2="thread_turn", solref=list(THREAD_SOLREF),
                                 solimp=list(THREAD_SOLIMP))
    coupling.data = [0.0, PITCH / (2 * math.pi), 0.0, 0.0, 0.0, *([0.0] * (len(coupling.data) - 5))]
    for name, other in (("thread_lock", "thread_follower"), ("thread_jam", "platform")):
        spec.add_equality(name=name, type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY, name1=other,
                          name2="tool", active=False, solref=list(THREAD_SOLREF), solimp=list(THREAD_SOLIMP))


class ScrewTask(Task):
    """Screw the held round peg ``SUCCESS_TURNS`` turns into the threaded hole (module docstring).

    No extra observation (a real robot does not sense the thread's state); ``info`` has it.
    """

    name: ClassVar[str] = "screw"
    prompt_set = "screw"
    # the point-cloud providers' template is the square hole, unmeasured on this round threaded one;
    # the paper evaluates screwing with known (ground-truth) reference frames
    reference_objects = ()
    expert = "lerobot_equicontact.envs.screw_expert:ScriptedScrewExpert"
    #: the engaged thread is a weld (a rigid internal constraint): the arm's inertia shaping feeds
    #: its one-step-old constraint torques back and diverges (0/20, 300-600 N over-force); without
    #: it the arm screws 10/10 (perf/task_expert_success.py --task screw --embodiment arm)
    inertia_shaping = False

    def __init__(self, env):
        super().__init__(env)
        m = env.model
        self._axial = m.joint("thread_axial")
        self._turn = m.joint("thread_turn")
        self._lock = int(m.equality("thread_lock").id)
        self._jam = int(m.equality("thread_jam").id)
        self._crest = int(m.geom("thread_crest").id)
        self._crest_contype = int(m.geom_contype[self._crest]), int(m.geom_conaffinity[self._crest])
        self._follower = int(m.body("thread_follower").id)
        self._tool = int(m.body("tool").id)
        self._platform = int(m.body("platform").id)
        self._reset_state()

    @staticmethod
    def add_to_scene(spec, scene) -> None:
        add_screw_parts(spec, scene)

    def _reset_state(self) -> None:
        self.engaged = False
        self.cross_threaded = False
        self.peak_force = 0.0
        self.sustained_force = 0.0
        self._last_force = 0.0
        self.peak_torque = 0.0
        self._misaligned_turn = 0.0
        self._last_yaw: float | None = None
        self._slide0 = self._hinge0 = 0.0
        self._seat_progress = 1.0

    # ------------------------------------------------------------------ reset
    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        return sample_start_pose(rng)

    def reachability_poses(self, platform: np.ndarray) -> list[np.ndarray]:
        # the tip at the success depth, turned to both ends of the expert's rotation
        return [platform @ geo.make_pose(geo.rot_z(s * math.pi * SUCCESS_TURNS), np.array([0.0, 0.0, SUCCESS_DEPTH]))
                for s in (-1.0, 1.0)]

    def place(self) -> None:
        d, m = self.env.data, self.env.model
        d.qpos[self._axial.qposadr[0]] = 0.0
        d.qpos[self._turn.qposadr[0]] = 0.0
        d.qvel[self._axial.dofadr[0]] = d.qvel[self._turn.dofadr[0]] = 0.0
        d.eq_active[self._lock] = d.eq_active[self._jam] = 0
        m.geom_contype[self._crest], m.geom_conaffinity[self._crest] = self._crest_contype
        self._reset_state()

    # ------------------------------------------------------------------ state
    def tip_in_hole(self) -> np.ndarray:
        return self.env.ee_pose_in_platform()

    def tilt(self) -> float:
        """Angle between the peg axis and the hole axis (rad)."""
        c = float(self.tip_in_hole()[2, 2])
        return math.acos(max(-1.0, min(1.0, c)))

    def yaw(self) -> float:
        """The peg's rotation about the hole axis (rad, hole frame, in (-pi, pi])."""
        R = self.tip_in_hole()[:3, :3]
        return math.atan2(R[1, 0], R[0, 0])

    def turns(self) -> float:
        """Turns of the thread since engagement (the follower's hinge / 2 pi)."""
        return (float(self.env.data.qpos[self._turn.qposadr[0]]) - self._hinge0) / (2 * math.pi)

    def advance(self) -> float:
        """Axial travel of the thread since engagement (m)."""
        return float(self.env.data.qpos[self._axial.qposadr[0]]) - self._slide0

    def at_thread_start(self) -> bool:
        """The lowest point of the peg's end face is at the thread start (within ``START_REACH``)."""
        depth, _ = self.env.tip_in_platform()
        return depth + PEG_SIDE / 2 * math.sin(self.tilt()) >= THREAD_START - START_REACH

    def axial_force(self) -> float:
        """The push along the peg axis that the wrist F/T measures (N, > 0 pressing in)."""
        return -float(self.env.external_wrench()[2])

    def _engage(self) -> None:
        """Lock the thread where the peg is: the follower moved to the tip's depth (its hinge set by
        the coupling), the tool welded to it at their current relative pose (no jump), then seated
        onto the axis (centred, aligned, at its yaw) over ``SEAT_S`` by :meth:`_seat`."""
        m, d = self.env.model, self.env.data
        H = self.env.platform_pose
        depth, _ = self.env.tip_in_platform()
        slide = depth - THREAD_START
        self._slide0, self._hinge0 = slide, slide * 2 * math.pi / PITCH
        d.qpos[self._axial.qposadr[0]], d.qpos[self._turn.qposadr[0]] = self._slide0, self._hinge0
        d.qvel[self._axial.dofadr[0]] = d.qvel[self._turn.dofadr[0]] = 0.0
        follower = H @ geo.make_pose(geo.rot_z(self._hinge0), np.array([0.0, 0.0, depth]))
        tip_seated = H @ geo.make_pose(geo.rot_z(self.yaw()), np.array([0.0, 0.0, depth]))
        with geo.checks_disabled():
            tip_to_tool = geo.se3_inverse(self.env.ee_pose()) @ self._tool_pose()
            self._seat_from = geo.se3_inverse(follower) @ self._tool_pose()
            self._seat_to = geo.se3_inverse(follower) @ tip_seated @ tip_to_tool
        self._seat_progress = 0.0
        self._set_weld(self._lock, self._seat_from)
        d.eq_active[self._lock] = 1
        m.geom_contype[self._crest] = m.geom_conaffinity[self._crest] = 0
        self.engaged = True

    def _seat(self) -> None:
        """One env step of the seating: the weld's target moves from the engaged pose to the seated one."""
        if self._seat_progress >= 1.0:
            return
        self._seat_progress = min(1.0, self._seat_progress + 1.0 / max(1, round(SEAT_S * CONTROL_FPS)))
        a, b, t = self._seat_from, self._seat_to, self._seat_progress
        with geo.checks_disabled():
            R = a[:3, :3] @ geo.so3_exp(t * geo.so3_log(a[:3, :3].T @ b[:3, :3]))
        self._set_weld(self._lock, geo.make_pose(R, a[:3, 3] + t * (b[:3, 3] - a[:3, 3])))

    def _seize(self) -> None:
        """Cross-threaded: the tool welded to the platform where it is."""
        d = self.env.data
        with geo.checks_disabled():
            self._set_weld(self._jam, geo.se3_inverse(self.env.platform_pose) @ self._tool_pose())
        d.eq_active[self._jam] = 1
        self.cross_threaded = True

    def _tool_pose(self) -> np.ndarray:
        d, g = self.env.data, np.eye(4)
        g[:3, :3], g[:3, 3] = d.xmat[self._tool].reshape(3, 3), d.xpos[self._tool]
        return g

    def _set_weld(self, eq: int, rel: np.ndarray) -> None:
        """A weld's ``relpose``: the tool's pose in the frame of the equality's first body."""
        data = self.env.model.eq_data[eq]
        data[0:3] = 0.0  # anchor (the other body's origin)
        data[3:6] = rel[:3, 3]
        data[6:10] = geo.matrix_to_quat_wxyz(rel[:3, :3])

    def update(self) -> None:
        """The thread's state machine and the force/torque peaks; once per env step (the core
        calls :meth:`success_condition` once per step)."""
        w = self.env.external_wrench()
        f = float(np.linalg.norm(w[:3]))
        self.peak_force = max(self.peak_force, f)
        self.sustained_force = max(self.sustained_force, min(f, self._last_force))
        self._last_force = f
        self.peak_torque = max(self.peak_torque, abs(float(w[5])))
        if self.engaged:
            self._seat()
            return
        if self.cross_threaded:
            return
        yaw = self.yaw()
        turned = 0.0 if self._last_yaw is None else (yaw - self._last_yaw + math.pi) % (2 * math.pi) - math.pi
        self._last_yaw = yaw
        if not self.at_thread_start():
            self._misaligned_turn = 0.0  # lifted off the thread start: a new try
            return
        if self.axial_force() < ENGAGE_FORCE:
            return
        p = self.tip_in_hole()[:3, 3]
        if self.tilt() <= math.radians(ENGAGE_TILT_DEG) and math.hypot(p[0], p[1]) <= ENGAGE_LATERAL:
            self._engage()
            return
        self._misaligned_turn += turned  # screwing-in direction (right-handed: + about the hole's z)
        if self._misaligned_turn >= math.radians(CROSS_THREAD_DEG):
            self._seize()

    # ------------------------------------------------------------------ outcome
    def within_limits(self) -> bool:
        return self.sustained_force <= FORCE_LIMIT and self.peak_torque <= TORQUE_LIMIT

    def success_condition(self) -> bool:
        self.update()
        return self.engaged and not self.cross_threaded and self.turns() >= SUCCESS_TURNS and self.within_limits()

    def failure(self) -> str | None:
        # the jam weld is permanent and both limits bound episode maxima (never decreasing)
        if self.cross_threaded:
            return "cross_threaded"
        if self.sustained_force > FORCE_LIMIT:
            return "over_force"
        if self.peak_torque > TORQUE_LIMIT:
            return "over_torque"
        return None

    def truncation_reason(self) -> str:
        return self.failure() or ("timeout" if self.engaged else "not_engaged")

    def info(self) -> dict:
        return {
            "thread_engaged": bool(self.engaged),
            "cross_threaded": bool(self.cross_threaded),
            "thread_turns": self.turns(),  # since engagement
            "thread_advance": self.advance(),  # m since engagement
            "peak_wrist_force": float(self.peak_force),  # N, 30 Hz samples
            "peak_sustained_wrist_force": float(self.sustained_force),  # N, what FORCE_LIMIT bounds
            "peak_twist_torque": float(self.peak_torque),  # N m about the tool axis, 30 Hz samples
        }
