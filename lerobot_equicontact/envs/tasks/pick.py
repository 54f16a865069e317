"""``pick``: grasp the free peg and lift it (``EquiContactEnv(task="pick")``), the paper's picking task.

Instead of a peg welded in the hand, the peg is a **free body** standing upright on the board
near the hole, and the hand has two **position-actuated parallel fingers** (slide joints along the
tool's ``y`` axis, one position actuator each, both driven by one gripper command in ``[0, 1]``).

Frames:

* **peg / grasp frame** (body ``peg``): origin at the centre of the peg's *bottom* face (its tip),
  ``z`` along the peg axis from the top face to the tip. A peg standing upright on the board
  therefore has ``z`` pointing into the board, like the hole frame, and a peg held as in the
  insert task has its grasp frame exactly at the TCP: grasping means driving the TCP to the grasp
  frame (``GCEV(g, g_peg) = 0``), so the peg's grasp frame is the pick task's reference frame.
* the peg is placed at reset at a random spot of the board (hole frame), so moving the platform
  moves it.

Contacts: the fingers use the stiff contact parameters of the board with friction 1.0 and
``condim=4`` (torsional friction), and the actuators squeeze the peg with about ``GRIP_FORCE``
per finger (``kp * squeeze``, capped by ``forcerange``): 2 x 1.0 x 12 N of friction against the
0.15 kg peg's 1.5 N weight.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from ... import geometry as geo
from ...reference.platform import HOLE_DEPTH, PEG_LENGTH, PEG_SIDE
from .. import scene as sc
from ..presets import START_LATERAL, START_ROTATION_DEG
from .base import Task

# --- scene parts: two parallel fingers and a free peg --------------------------------------------
#: Finger slide-joint positions (m, per finger, positive = opening): inner faces at
#: ``+-(PEG_SIDE / 2 + q)``; the peg is touched at ``q = 0``.
FINGER_OPEN = 0.02
FINGER_CLOSED = -0.006  # the target when closed: squeezes a held peg (stops at q ~ 0)
FINGER_RANGE = (-0.0115, 0.021)
FINGER_KP = 2000.0  # N/m
GRIP_FORCE = 12.0  # N, actuator force limit per finger
FINGER_DAMPING = 20.0  # N s/m (about critical for the 0.05 kg finger with FINGER_KP)
FINGER_FRICTION = "1 0.005 0.0001"
FINGER_HALF = (0.01, 0.008, 0.025)
FINGER_Z = 0.085  # centre of the finger boxes along the tool z


def finger_default_class(spec: Any) -> Any:
    """Adds the default class ``finger`` (contact geoms of the actuated fingers)."""
    d = spec.add_default("finger", spec.default)
    d.geom.contype, d.geom.conaffinity, d.geom.condim = 1, 1, 4
    d.geom.friction = sc.numbers(FINGER_FRICTION)
    d.geom.solref, d.geom.solimp = sc.numbers(sc.CONTACT_SOLREF), sc.solimp(sc.CONTACT_SOLIMP)
    d.geom.rgba = [0.12, 0.12, 0.12, 1]
    return d


def finger_bodies(spec: Any, tool: Any) -> list[Any]:
    """Adds the two finger bodies with slide joints to ``tool`` (needs :func:`finger_default_class`)."""
    import mujoco

    finger = sc.default_class(spec, "finger")
    fy = PEG_SIDE / 2 + FINGER_HALF[1]
    lo, hi = FINGER_RANGE
    out = []
    for name, sign in (("left", 1.0), ("right", -1.0)):
        b = tool.add_body(name=f"finger_{name}_body", pos=[0, *sc.sig6(sign * fy, FINGER_Z)])
        b.add_joint(name=f"finger_{name}", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, sign, 0], range=sc.sig6(lo, hi),
                    damping=sc.sig6(FINGER_DAMPING)[0], armature=0.01)
        b.add_geom(finger, name=f"finger_{name}", type=sc.geom_type("box"), size=sc.sig6(*FINGER_HALF), mass=0.05)
        out.append(b)
    return out


def free_peg_body(spec: Any, peg_shape: str) -> Any:
    """Adds the free peg; its body frame is the grasp frame (origin at the tip, ``z`` top -> tip)."""
    body = spec.worldbody.add_body(name="peg", pos=[0.6, 0.2, 0.1], quat=[0, 1, 0, 0])
    body.add_freejoint(name="peg_free")
    sc.peg_geom(spec, body, peg_shape, -PEG_LENGTH / 2)
    body.add_site(name="peg_grasp", pos=[0, 0, 0], size=[0.003, 0.005, 0.005], rgba=[0, 0, 1, 1], group=4)
    return body


def gripper_actuators(spec: Any) -> list[Any]:
    """Adds the fingers' position actuators ``finger_{left,right}_act``."""
    import mujoco

    out = []
    for n in ("left", "right"):
        a = spec.add_actuator(name=f"finger_{n}_act", target=f"finger_{n}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              ctrlrange=sc.sig6(FINGER_CLOSED, FINGER_OPEN), forcerange=sc.sig6(-GRIP_FORCE, GRIP_FORCE))
        a.set_to_position(kp=sc.sig6(FINGER_KP)[0])
        out.append(a)
    return out


def add_pick_parts(spec: Any, scene: Any) -> None:
    """``task="pick"``: no peg in the hand; the fingers are position-actuated slide joints (class
    ``finger``, actuators ``finger_{left,right}_act``) and the peg is a free body in the world
    (freejoint ``peg_free``, grasp site ``peg_grasp``)."""
    finger_default_class(spec)
    finger_bodies(spec, spec.body("tool"))
    free_peg_body(spec, scene.peg_shape)
    gripper_actuators(spec)


#: Peg spot on the board (hole frame): distance from the hole centre and yaw.
PEG_RADIUS_RANGE = (0.04, 0.065)
PEG_YAW_DEG = 45.0
PEG_DROP = 0.0003  # placed this far above the surface, it settles onto it

#: Start pose (hole frame): higher than in the insert task, so the open fingers clear the peg top.
PICK_START_HEIGHT_RANGE = (0.10, 0.13)

#: Success: the peg's tip this far above the board surface, held between both fingers.
LIFT_HEIGHT = 0.05
FALLEN_TILT_DEG = 45.0  # a timed-out episode with the peg tilted beyond this: "peg_fallen"


def gripper_target(cmd: float) -> float:
    """Finger joint target for a gripper command (0 open, 1 closed; linear in between)."""
    return FINGER_OPEN + float(cmd) * (FINGER_CLOSED - FINGER_OPEN)


def check_gripper_command(value, name: str = "action gripper command") -> float:
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name}: contains NaN or Inf ({value!r}); send a gripper command in [0, 1] (0 open, 1 closed).")
    if not (0.0 <= v <= 1.0):
        raise ValueError(f"{name}: {v:g} is outside [0, 1] (0 open, 1 closed); clip it or use clip_actions=True.")
    return v


def sample_peg_pose(rng: np.random.Generator) -> np.ndarray:
    """A random upright peg grasp frame in the hole frame (on the surface, near the hole)."""
    r = rng.uniform(*PEG_RADIUS_RANGE)
    ang = rng.uniform(0.0, 2.0 * math.pi)
    yaw = math.radians(rng.uniform(-PEG_YAW_DEG, PEG_YAW_DEG))
    return geo.make_pose(geo.rot_z(yaw), np.array([r * math.cos(ang), r * math.sin(ang), -PEG_DROP]))


def sample_pick_start_pose(rng: np.random.Generator) -> np.ndarray:
    """Like :func:`presets.sample_start_pose`, but 10-13 cm above the board."""
    h = rng.uniform(*PICK_START_HEIGHT_RANGE)
    xy = rng.uniform(-START_LATERAL, START_LATERAL, 2)
    ang = np.deg2rad(rng.uniform(-START_ROTATION_DEG, START_ROTATION_DEG, 3))
    return geo.make_pose(geo.euler_xyz_to_matrix(ang), np.array([xy[0], xy[1], -h]))


class PickState:
    """Indices into the MuJoCo model for the pick variant (fingers, actuators, free peg)."""

    def __init__(self, model):
        self.finger_qpos = np.array([model.joint(f"finger_{n}").qposadr[0] for n in ("left", "right")])
        self.finger_act = np.array([model.actuator(f"finger_{n}_act").id for n in ("left", "right")])
        self.peg_body = model.body("peg").id
        j = model.joint("peg_free")
        self.peg_qpos, self.peg_dof = int(j.qposadr[0]), int(j.dofadr[0])
        self.peg_geom = model.geom("peg").id
        self.finger_geoms = (model.geom("finger_left").id, model.geom("finger_right").id)

    def peg_pose(self, data) -> np.ndarray:
        g = np.eye(4)
        g[:3, :3] = data.xmat[self.peg_body].reshape(3, 3)
        g[:3, 3] = data.xpos[self.peg_body]
        return g

    def set_peg_pose(self, data, g: np.ndarray) -> None:
        a = self.peg_qpos
        data.qpos[a : a + 3] = g[:3, 3]
        data.qpos[a + 3 : a + 7] = geo.matrix_to_quat_wxyz(g[:3, :3])
        data.qvel[self.peg_dof : self.peg_dof + 6] = 0.0

    def opening(self, data) -> float:
        """Distance between the inner finger faces (m)."""
        return float(PEG_SIDE + data.qpos[self.finger_qpos].sum())

    def fingers_touch_peg(self, data) -> tuple[bool, bool]:
        """Whether the left / right finger is in contact with the peg."""
        left = right = False
        lid, rid = self.finger_geoms
        for i in range(data.ncon):
            c = data.contact[i]
            pair = {int(c.geom1), int(c.geom2)}
            if self.peg_geom in pair:
                left |= lid in pair
                right |= rid in pair
        return left, right


class PickTask(Task):
    """Grasp the free peg and lift it ``LIFT_HEIGHT`` above the board, held between both fingers.

    Reference frame: the peg's grasp frame at reset. Extra action column: the gripper command in
    ``[0, 1]``; extra observation: ``gripper``, the finger opening (m). A timed-out episode is
    ``peg_fallen`` if the peg tilted more than ``FALLEN_TILT_DEG``, else ``timeout``.
    """

    name: ClassVar[str] = "pick"
    prompt_set = "pih_pick"
    action_columns = (("gripper.cmd", 0.0, 1.0),)  # teleop.action_keys.GRIPPER_KEY
    observation_dims = {"gripper": 1}
    reset_options = frozenset({"peg_pose"})
    reference_objects = ("peg",)  # the grasp frame: a peg Diff-EDF (peg_reference) estimates it
    expert = "lerobot_equicontact.envs.pick_expert:ScriptedPickExpert"

    def __init__(self, env):
        super().__init__(env)
        self.state = PickState(env.model)
        self.gripper_command = 0.0
        self.peg_start_pose = np.eye(4)
        self.max_peg_height = -np.inf
        self._peg_local = np.eye(4)

    @staticmethod
    def add_to_scene(spec, scene) -> None:
        add_pick_parts(spec, scene)

    def contact_ignore_bodies(self) -> tuple[int, ...]:
        return (self.state.peg_body,)

    def placed_bodies(self) -> tuple[int, ...]:
        return (int(self.state.peg_body),)

    def placement_error(self, depth: float, names: str) -> str:
        return (f"options['peg_pose']: the free peg starts {depth * 1000:.1f} mm inside the board ({names}); "
                "stand it on the surface (upright, z = -0.3 mm in the hole frame, as pick.sample_peg_pose does).")

    # ------------------------------------------------------------------ reset
    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        return sample_pick_start_pose(rng)

    def sample(self, options: dict, rng: np.random.Generator) -> None:
        from ..validation import check_single_pose

        if "peg_pose" in options:
            self._peg_local = check_single_pose(options["peg_pose"], "options['peg_pose']")
        else:
            self._peg_local = sample_peg_pose(rng)

    def reachability_poses(self, platform: np.ndarray) -> list[np.ndarray]:
        # the hole's bottom, where the picked peg goes next (the chained pick-and-place)
        return [platform @ geo.make_pose(np.eye(3), np.array([0.0, 0.0, HOLE_DEPTH]))]

    def place(self) -> None:
        """Open the fingers and stand the free peg at ``board_pose() @ peg_local``."""
        d, pk = self.env.data, self.state
        d.qpos[pk.finger_qpos] = FINGER_OPEN
        d.ctrl[pk.finger_act] = FINGER_OPEN
        self.gripper_command = 0.0
        with geo.checks_disabled():
            self.peg_start_pose = self.board_pose() @ self._peg_local
        pk.set_peg_pose(d, self.peg_start_pose)
        self.max_peg_height = -np.inf

    def reference_target(self) -> np.ndarray:
        return self.peg_start_pose  # the peg's grasp frame

    def object_body(self, obj: str) -> int:
        return int(self.state.peg_body) if obj == "peg" else super().object_body(obj)

    def object_pose(self, obj: str) -> np.ndarray:
        return self.peg_pose() if obj == "peg" else super().object_pose(obj)

    def estimate_reference(self, estimate) -> np.ndarray:
        return estimate("peg")

    # ------------------------------------------------------------------ actions
    def parse_action_columns(self, values: np.ndarray, first_index: int, clip: bool) -> float:
        g = values[0]
        if clip and np.isfinite(g):
            g = float(np.clip(g, 0.0, 1.0))
        return check_gripper_command(g, f"action[{first_index}] (gripper command)")

    def apply_action(self, parsed: float) -> None:
        self.gripper_command = parsed
        self.env.data.ctrl[self.state.finger_act] = gripper_target(parsed)

    # ------------------------------------------------------------------ state
    def board_pose(self) -> np.ndarray:
        """World frame of the board the peg stands on (surface, ``z`` into it): the platform."""
        return self.env.platform_pose

    def peg_pose(self) -> np.ndarray:
        """World pose of the free peg's grasp frame."""
        return self.state.peg_pose(self.env.data)

    def peg_height(self) -> float:
        """Height of the peg's tip above the surface of :meth:`board_pose` (m, along its normal)."""
        with geo.checks_disabled():
            return float(-(geo.se3_inverse(self.board_pose()) @ self.peg_pose())[2, 3])

    def peg_tilt(self) -> float:
        """Angle between the peg axis and the board normal (rad); 0 = upright."""
        c = float(self.peg_pose()[:3, 2] @ self.board_pose()[:3, 2])
        return math.acos(max(-1.0, min(1.0, c)))

    def peg_in_hand(self) -> bool:
        """Both fingers touch the peg."""
        left, right = self.state.fingers_touch_peg(self.env.data)
        return bool(left and right)

    def gripper_opening(self) -> float:
        return self.state.opening(self.env.data)

    # ------------------------------------------------------------------ outcome
    def success_condition(self) -> bool:
        h = self.peg_height()
        self.max_peg_height = max(self.max_peg_height, h)
        return h >= LIFT_HEIGHT and self.peg_in_hand()

    def truncation_reason(self) -> str:
        return "peg_fallen" if self.peg_tilt() > math.radians(FALLEN_TILT_DEG) else "timeout"

    def observation(self) -> dict[str, np.ndarray]:
        return {"gripper": np.array([self.gripper_opening()], dtype=np.float32)}

    def info(self) -> dict:
        return {
            "peg_pose": self.peg_pose(),
            "peg_height": self.peg_height(),  # tip above the board surface, m
            "max_peg_height": float(self.max_peg_height),
            "peg_in_hand": self.peg_in_hand(),
            "gripper_opening": self.gripper_opening(),
            "gripper_command": float(self.gripper_command),
        }
