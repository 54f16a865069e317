"""MJCF builder for the peg-in-hole scene (pure string generation, no MuJoCo import).

Frames (see ``docs/env.md``):

* **tool / flange frame**: origin at the wrist flange (where the F/T sensor site sits), ``z``
  along the peg axis pointing away from the gripper, the fingers close along ``y``;
* **TCP / end-effector frame** (site ``tcp``): the flange frame translated to the peg tip,
  ``TOOL_TCP_OFFSET`` along ``z`` (same orientation);
* **hole frame** (body ``platform``, a mocap body): centre of the hole opening on the board
  surface, ``z`` pointing *into* the hole, ``x``/``y`` along the hole's edges. The board occupies
  ``0 <= z <= BOARD_THICKNESS``.

Contact settings follow the measured recommendations in the shared notes (stiff contacts so the
peg sinks less than a fraction of the clearance into the walls): ``implicitfast``, elliptic
cones, ``solref="0.005 1"``, ``solimp="0.95 0.99 0.001"``, friction 0.5, ``condim=3``, box-composed
holes with a 45-degree chamfer (MuJoCo collides meshes as their convex hulls, boxes are exact).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from ..datasets.schema import EXTERNAL_CAMERAS, WRIST_CAMERAS
from ..reference.platform import (
    BOARD_HALF,
    BOARD_THICKNESS,
    CHAMFER,
    HOLE_DEPTH,
    PEG_DENSITY,
    PEG_LENGTH,
    PEG_SIDE,
    PEG_TOP,
    TAPE_INNER_HALF,
    TAPE_WIDTH,
    TOOL_TCP_OFFSET,
)

PHYSICS_DT = 1.0 / 600.0

# The tool's and the board's dimensions (PEG_SIDE, HOLE_DEPTH, BOARD_HALF, ...) are
# reference.platform's, imported above.

CONTACT_SOLREF = "0.005 1"
CONTACT_SOLIMP = "0.95 0.99 0.001"
CONTACT_FRICTION = "0.5 0.005 0.0001"

RENDER_CAMERA = "overview"  # the cameras of observations: WRIST_CAMERAS, EXTERNAL_CAMERAS (datasets.schema)

# Franka Panda joint limits (rad) and torque limits (N m), from Franka's datasheet.
PANDA_Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
PANDA_TORQUE_LIMIT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
PANDA_HOME = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785398])


@dataclass(frozen=True)
class SceneSpec:
    variant: str = "floating"  # "floating" | "arm"
    peg_shape: str = "square"  # "square" | "round"
    clearance: float = 0.001  # total clearance (hole width - peg width), metres
    distractors: bool = False
    n_distractors: int = 6
    offscreen_size: int = 640
    task: str = "insert"  # "insert" (peg welded in the hand) | "pick" (free peg, actuated fingers)


def _f(*xs: float) -> str:
    return " ".join(f"{x:.6g}" for x in xs)


def _wxyz(R: np.ndarray) -> str:
    q = geo.matrix_to_quat(np.asarray(R, dtype=np.float64))  # x, y, z, w
    return _f(q[3], q[0], q[1], q[2])


def _box(name: str, lo, hi, cls: str, rgba: str | None = None, R: np.ndarray | None = None) -> str:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    quat = f' quat="{_wxyz(R)}"' if R is not None else ""
    col = f' rgba="{rgba}"' if rgba else ""
    return f'<geom name="{name}" class="{cls}" type="box" pos="{_f(*c)}" size="{_f(*h)}"{quat}{col}/>'


def _wedge(name: str, center, half: float, R: np.ndarray, cls: str) -> str:
    """A square-section box of side ``c*sqrt(2)`` rotated 45 deg: its face is the chamfer."""
    s = CHAMFER / math.sqrt(2.0)
    return (
        f'<geom name="{name}" class="{cls}" type="box" pos="{_f(*center)}" '
        f'size="{_f(s, half, s)}" quat="{_wxyz(R)}"/>'
    )


def square_hole_geoms(clearance: float) -> list[str]:
    """Board with a square hole of side ``PEG_SIDE + clearance``, in the hole frame."""
    h = (PEG_SIDE + clearance) / 2
    B, D, T, c = BOARD_HALF, HOLE_DEPTH, BOARD_THICKNESS, CHAMFER
    g = [_box("hole_bottom", (-B, -B, D), (B, B, T), "board")]
    for k in range(4):  # wall k is the +x wall rotated by k*90 deg about the hole axis
        Rk = geo.rot_z(k * math.pi / 2)

        def rbox(name, lo, hi, Rk=Rk):
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            c0, hh = (lo + hi) / 2, (hi - lo) / 2
            return (
                f'<geom name="{name}" class="board" type="box" pos="{_f(*(Rk @ c0))}" '
                f'size="{_f(*hh)}" quat="{_wxyz(Rk)}"/>'
            )

        # even walls span the full board along y; odd walls fill between them
        ylim = B if k % 2 == 0 else h
        g.append(rbox(f"wall{k}_low", (h, -ylim, c), (B, ylim, D)))
        ytop = B if k % 2 == 0 else h + c
        g.append(rbox(f"wall{k}_top", (h + c, -ytop, 0.0), (B, ytop, c)))
        R_w = Rk @ geo.rot_y(math.pi / 4)
        g.append(_wedge(f"wall{k}_chamfer", Rk @ np.array([h + c, 0.0, c]), h + c, R_w, "board"))
    return g


def round_hole_geoms(clearance: float, segments: int = 24) -> list[str]:
    """Board with a round hole: a ring of ``segments`` wall boxes (inner faces at the hole radius)."""
    r = (PEG_SIDE + clearance) / 2
    B, D, T, c = BOARD_HALF, HOLE_DEPTH, BOARD_THICKNESS, CHAMFER
    w = 0.03  # radial wall thickness (reaches past the square cut-out of the board)
    a = r + 0.012  # half-size of the square cut-out covered by the ring
    g = [_box("hole_bottom", (-B, -B, D), (B, B, T), "board")]
    for k, (lo, hi) in enumerate(
        [((a, -B, 0), (B, B, D)), ((-B, -B, 0), (-a, B, D)), ((-a, a, 0), (a, B, D)), ((-a, -B, 0), (a, -a, D))]
    ):
        g.append(_box(f"board_{k}", lo, hi, "board"))
    half_t = (r + w) * math.tan(math.pi / segments) + 1e-4
    for i in range(segments):
        th = 2 * math.pi * i / segments
        Ri = geo.rot_z(th)
        g.append(
            f'<geom name="ring{i}_low" class="board" type="box" pos="{_f(*(Ri @ np.array([r + w / 2, 0, (c + D) / 2])))}" '
            f'size="{_f(w / 2, half_t, (D - c) / 2)}" quat="{_wxyz(Ri)}"/>'
        )
        g.append(
            f'<geom name="ring{i}_top" class="board" type="box" pos="{_f(*(Ri @ np.array([r + c + (w - c) / 2, 0, c / 2])))}" '
            f'size="{_f((w - c) / 2, half_t, c / 2)}" quat="{_wxyz(Ri)}"/>'
        )
        g.append(_wedge(f"ring{i}_chamfer", Ri @ np.array([r + c, 0.0, c]), r * math.tan(math.pi / segments) + 1e-4,
                        Ri @ geo.rot_y(math.pi / 4), "board"))
    return g


def tape_geoms() -> list[str]:
    """Blue tape square around the hole (visual only), just above the board surface (z < 0)."""
    a, w, z = TAPE_INNER_HALF, TAPE_WIDTH, (-0.0006, -0.0001)
    rects = [
        ((a, -a - w), (a + w, a + w)),
        ((-a - w, -a - w), (-a, a + w)),
        ((-a, a), (a, a + w)),
        ((-a, -a - w), (a, -a)),
    ]
    return [_box(f"tape{k}", (x0, y0, z[0]), (x1, y1, z[1]), "tape") for k, ((x0, y0), (x1, y1)) in enumerate(rects)]


def peg_geom(peg_shape: str, zc: float) -> str:
    """The peg (square box or cylinder) centred at ``z = zc`` of its parent body, axis along z."""
    s = PEG_SIDE / 2
    peg_mass = PEG_DENSITY * PEG_LENGTH * (PEG_SIDE**2 if peg_shape == "square" else math.pi * s * s)
    if peg_shape == "square":
        return f'<geom name="peg" class="peg" type="box" pos="0 0 {zc:.6g}" size="{_f(s, s, PEG_LENGTH / 2)}" mass="{peg_mass:.6g}"/>'
    if peg_shape == "round":
        return f'<geom name="peg" class="peg" type="cylinder" pos="0 0 {zc:.6g}" size="{_f(s, PEG_LENGTH / 2)}" mass="{peg_mass:.6g}"/>'
    raise ValueError(f"peg_shape: expected 'square' or 'round', got {peg_shape!r}.")


# --- pick variant (``task="pick"``, run by envs.pick): two parallel fingers and a free peg ----------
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


def finger_bodies() -> str:
    """Two finger bodies with slide joints (children of the ``tool`` body)."""
    fy = PEG_SIDE / 2 + FINGER_HALF[1]
    lo, hi = FINGER_RANGE
    out = []
    for name, sign in (("left", 1.0), ("right", -1.0)):
        out.append(
            f'<body name="finger_{name}_body" pos="0 {sign * fy:.6g} {FINGER_Z:.6g}">'
            f'<joint name="finger_{name}" type="slide" axis="0 {sign:g} 0" range="{lo:g} {hi:g}" damping="{FINGER_DAMPING:g}" armature="0.01"/>'
            f'<geom name="finger_{name}" class="finger" type="box" size="{_f(*FINGER_HALF)}" mass="0.05"/>'
            "</body>"
        )
    return "\n        ".join(out)


def finger_default_class() -> str:
    return (
        f'<default class="finger"><geom contype="1" conaffinity="1" condim="4" friction="{FINGER_FRICTION}" '
        f'solref="{CONTACT_SOLREF}" solimp="{CONTACT_SOLIMP}" rgba="0.12 0.12 0.12 1"/></default>'
    )


def free_peg_body(peg_shape: str) -> str:
    """The free peg; its body frame is the grasp frame (origin at the tip, ``z`` top -> tip)."""
    return (
        '<body name="peg" pos="0.6 0.2 0.1" quat="0 1 0 0"><freejoint name="peg_free"/>'
        + peg_geom(peg_shape, -PEG_LENGTH / 2)
        + '<site name="peg_grasp" pos="0 0 0" size="0.003" rgba="0 0 1 1" group="4"/></body>'
    )


def gripper_actuators() -> str:
    return "".join(
        f'<position name="finger_{n}_act" joint="finger_{n}" kp="{FINGER_KP:g}" ctrlrange="{FINGER_CLOSED:g} {FINGER_OPEN:g}" '
        f'forcerange="{-GRIP_FORCE:g} {GRIP_FORCE:g}"/>'
        for n in ("left", "right")
    )


def tool_body(peg_shape: str, task: str = "insert") -> str:
    """Gripper + rigidly held peg + wrist cameras + F/T site. Child of the flange (or link 7).

    ``task="pick"``: no peg in the hand; the fingers are position-actuated slide joints
    (:func:`finger_bodies`) and the peg is a free body in the world.
    """
    s = PEG_SIDE / 2
    zc = PEG_TOP + PEG_LENGTH / 2
    peg = peg_geom(peg_shape, zc)
    beta = math.atan2(0.07, (TOOL_TCP_OFFSET + 0.04) - 0.04)  # look 4 cm past the peg tip
    cams = []
    for name, sx in (("wrist_left", -1.0), ("wrist_right", 1.0)):
        R = geo.rot_x(math.pi) @ geo.rot_y(sx * beta)  # MuJoCo cameras look along their -z
        cams.append(f'<camera name="{name}" pos="{_f(0.07 * sx, 0, 0.04)}" quat="{_wxyz(R)}" fovy="70"/>')
        cams.append(
            f'<geom name="{name}_housing" class="visual" type="box" pos="{_f(0.07 * sx, 0, 0.035)}" '
            f'size="0.012 0.015 0.012" rgba="0.1 0.1 0.1 1"/>'
        )
    fy = s + 0.008
    if task == "pick":
        fingers, peg = finger_bodies(), ""
    else:
        fingers = (
            f'<geom name="finger_left" class="gripper" type="box" pos="0 {fy:.6g} 0.085" size="0.01 0.008 0.025" mass="0.05"/>\n'
            f'        <geom name="finger_right" class="gripper" type="box" pos="0 {-fy:.6g} 0.085" size="0.01 0.008 0.025" mass="0.05"/>'
        )
    return f"""
      <body name="tool">
        <site name="ft_site" pos="0 0 0" size="0.005" rgba="1 0 0 1" group="4"/>
        <geom name="hand" class="gripper" type="box" pos="0 0 0.03" size="0.025 0.09 0.03" mass="0.6"/>
        {fingers}
        {peg}
        {"".join(cams)}
        <site name="tcp" pos="0 0 {TOOL_TCP_OFFSET:.6g}" size="0.003" rgba="0 1 0 1" group="4"/>
      </body>"""


def panda_bodies(tool: str) -> str:
    """Franka Panda kinematics and inertias (Franka's published parameters, as in MuJoCo
    Menagerie's ``franka_emika_panda``), with capsule links that collide with the table and the
    board (not with each other, the tool or the peg: collision bit 2, see ``build_mjcf``)."""
    return f"""
    <body name="link0" childclass="panda">
      <inertial mass="0.629769" pos="-0.041018 -0.00014 0.049974" fullinertia="0.00315 0.00388 0.004285 8.2904e-07 0.00015 8.2299e-06"/>
      <geom class="link" type="cylinder" size="0.06 0.05" pos="0 0 0.05"/>
      <body name="link1" pos="0 0 0.333">
        <inertial mass="4.970684" pos="0.003875 0.002081 -0.04762" fullinertia="0.70337 0.70661 0.0091170 -0.00013900 0.0067720 0.019169"/>
        <joint name="joint1" range="-2.8973 2.8973"/>
        <geom class="link" type="capsule" size="0.06" fromto="0 0 -0.2 0 0 0"/>
        <body name="link2" quat="1 -1 0 0">
          <inertial mass="0.646926" pos="-0.003141 -0.02872 0.003495" fullinertia="0.0079620 2.8110e-2 2.5995e-2 -3.925e-3 1.0254e-2 7.04e-4"/>
          <joint name="joint2" range="-1.7628 1.7628"/>
          <geom class="link" type="capsule" size="0.06" fromto="0 0 0 0 -0.2 0"/>
          <body name="link3" pos="0 -0.316 0" quat="1 1 0 0">
            <inertial mass="3.228604" pos="2.7518e-2 3.9252e-2 -6.6502e-2" fullinertia="3.7242e-2 3.6155e-2 1.083e-2 -4.761e-3 -1.1396e-2 -1.2805e-2"/>
            <joint name="joint3" range="-2.8973 2.8973"/>
            <geom class="link" type="capsule" size="0.055" fromto="0 0 -0.1 0.0825 0 0"/>
            <body name="link4" pos="0.0825 0 0" quat="1 1 0 0">
              <inertial mass="3.587895" pos="-5.317e-2 1.04419e-1 2.7454e-2" fullinertia="2.5853e-2 1.9552e-2 2.8323e-2 7.796e-3 -1.332e-3 8.641e-3"/>
              <joint name="joint4" range="-3.0718 -0.0698"/>
              <geom class="link" type="capsule" size="0.055" fromto="0 0 0 -0.0825 0.1 0"/>
              <body name="link5" pos="-0.0825 0.384 0" quat="1 -1 0 0">
                <inertial mass="1.225946" pos="-1.1953e-2 4.1065e-2 -3.8437e-2" fullinertia="3.5549e-2 2.9474e-2 8.627e-3 -2.117e-3 -4.037e-3 2.29e-4"/>
                <joint name="joint5" range="-2.8973 2.8973"/>
                <geom class="link" type="capsule" size="0.05" fromto="0 0 -0.25 0 0.08 -0.05"/>
                <body name="link6" quat="1 1 0 0">
                  <inertial mass="1.666555" pos="6.0149e-2 -1.4117e-2 -1.0517e-2" fullinertia="1.964e-3 4.354e-3 5.433e-3 1.09e-4 -1.158e-3 3.41e-4"/>
                  <joint name="joint6" range="-0.0175 3.7525"/>
                  <geom class="link_white" type="capsule" size="0.05" fromto="0 0 -0.04 0.088 0 0"/>
                  <body name="link7" pos="0.088 0 0" quat="1 1 0 0">
                    <inertial mass="0.735522" pos="1.0517e-2 -4.252e-3 6.1597e-2" fullinertia="1.2516e-2 1.0027e-2 4.815e-3 -4.28e-4 -1.196e-3 -7.41e-4"/>
                    <joint name="joint7" range="-2.8973 2.8973"/>
                    <geom class="link" type="cylinder" size="0.045 0.03" pos="0 0 0.08"/>
                    <body name="flange" pos="0 0 0.107" quat="0.9238795 0 0 -0.3826834">
                      {tool}
                    </body>
                  </body>
                </body>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>"""


def floating_body(tool: str) -> str:
    """A free-floating flange (6-DoF, wrench-actuated by the inner controller) carrying the tool."""
    return f"""
    <body name="flange" pos="0.5 0 0.3">
      <freejoint name="flange_free"/>
      <inertial mass="2.5" pos="0 0 0" diaginertia="0.05 0.05 0.05"/>
      <geom class="visual" type="cylinder" size="0.04 0.01" pos="0 0 -0.01" rgba="0.9 0.9 0.9 1"/>
      {tool}
    </body>"""


def distractor_bodies(n: int, seed: int = 7) -> str:
    """Visual-only lab-like objects (bottles, mugs, boxes), positioned at reset as mocap bodies."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        kind = ("box", "cylinder", "sphere", "capsule")[i % 4]
        rgba = _f(*rng.uniform(0.1, 0.9, 3), 1.0)
        if kind == "box":
            size = _f(*rng.uniform(0.015, 0.04, 3))
        elif kind == "sphere":
            size = _f(rng.uniform(0.015, 0.035))
        else:
            size = _f(rng.uniform(0.015, 0.035), rng.uniform(0.02, 0.06))
        out.append(
            f'<body name="distractor{i}" mocap="true" pos="{2 + i} 2 0"><geom class="visual" type="{kind}" size="{size}" rgba="{rgba}"/></body>'
        )
    return "\n".join(out)


def build_mjcf(spec: SceneSpec) -> str:
    """The full scene as an MJCF string."""
    if spec.variant not in ("arm", "floating"):
        raise ValueError(f"variant: expected 'arm' or 'floating', got {spec.variant!r}.")
    if not (0.0 < spec.clearance <= 0.01):
        raise ValueError(f"clearance: expected a total clearance in (0, 0.01] m, got {spec.clearance!r}.")
    if spec.task not in ("insert", "pick"):
        raise ValueError(f"task: expected 'insert' or 'pick', got {spec.task!r}.")
    tool = tool_body(spec.peg_shape, spec.task)
    robot = panda_bodies(tool) if spec.variant == "arm" else floating_body(tool)
    hole = square_hole_geoms(spec.clearance) if spec.peg_shape == "square" else round_hole_geoms(spec.clearance)
    actuators = ""
    if spec.variant == "arm":
        actuators = "<actuator>" + "".join(
            f'<motor name="motor{i + 1}" joint="joint{i + 1}" ctrlrange="{-t:g} {t:g}"/>'
            for i, t in enumerate(PANDA_TORQUE_LIMIT)
        ) + "</actuator>"
    free_peg = finger_default = ""
    if spec.task == "pick":
        free_peg, finger_default = free_peg_body(spec.peg_shape), finger_default_class()
        actuators = (actuators or "<actuator></actuator>").replace("</actuator>", gripper_actuators() + "</actuator>")
    distractors = distractor_bodies(spec.n_distractors) if spec.distractors else ""
    size = spec.offscreen_size
    return f"""<mujoco model="equicontact_peg_in_hole">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="{PHYSICS_DT:.10g}" integrator="implicitfast" cone="elliptic" impratio="1" tolerance="1e-10"/>
  <visual>
    <quality shadowsize="0" offsamples="0"/>
    <map znear="0.01" zfar="20"/>
    <global offwidth="{size}" offheight="{size}"/>
    <headlight ambient="0.3 0.3 0.3" diffuse="0.4 0.4 0.4" specular="0.05 0.05 0.05"/>
  </visual>
  <default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1"/></default>
    <default class="panda">
      <joint damping="0.5" armature="0.1"/>
      <default class="link"><geom contype="0" conaffinity="2" condim="3" group="1" rgba="0.95 0.95 0.95 1" mass="0"/></default>
      <default class="link_white"><geom contype="0" conaffinity="2" condim="3" group="1" rgba="0.2 0.2 0.2 1" mass="0"/></default>
    </default>
    <default class="contact">
      <geom contype="1" conaffinity="1" condim="3" friction="{CONTACT_FRICTION}" solref="{CONTACT_SOLREF}" solimp="{CONTACT_SOLIMP}"/>
      <default class="board"><geom contype="3" rgba="0.78 0.78 0.78 1"/></default>
      <default class="peg"><geom rgba="0.95 0.8 0.1 1"/></default>
      <default class="gripper"><geom rgba="0.12 0.12 0.12 1"/></default>
    </default>{finger_default}
    <default class="tape"><geom contype="0" conaffinity="0" group="1" rgba="0.1 0.3 0.85 1"/></default>
  </default>
  <worldbody>
    <light name="top" pos="0.4 0 1.5" dir="0 0 -1" diffuse="0.3 0.3 0.3" specular="0.05 0.05 0.05"/>
    <geom name="table" type="box" pos="0.45 0 -0.01" size="0.6 0.6 0.01" rgba="0.55 0.45 0.35 1" contype="2" conaffinity="0" group="1"/>
    <camera name="{RENDER_CAMERA}" pos="1.25 -0.55 0.75" mode="targetbody" target="platform" fovy="45"/>
    <camera name="external_left" pos="0.75 0.45 0.55" mode="targetbody" target="platform" fovy="45"/>
    <camera name="external_right" pos="0.75 -0.45 0.55" mode="targetbody" target="platform" fovy="45"/>
    {robot}
    <body name="platform" mocap="true" pos="0.5 0 0.04" quat="0 1 0 0">
      {"".join(c.replace('class="board"', 'class="board"') for c in hole)}
      {"".join(tape_geoms())}
    </body>
    {free_peg}
    {distractors}
  </worldbody>
  <sensor>
    <force name="ft_force" site="ft_site"/>
    <torque name="ft_torque" site="ft_site"/>
  </sensor>
  {actuators}
</mujoco>
"""
