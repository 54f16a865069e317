"""The simulation's scene: a :class:`mujoco.MjSpec` assembled with MjSpec's API.

The static part (compiler, options, rendering settings, the static default classes, the light and
the table) is the asset ``envs/assets/scene_base.xml``; :func:`build_spec` loads it and adds what
is computed from this module's and :mod:`..reference.platform`'s constants. The model is made of

* a **base**: the contact default classes, the cameras, the board (mocap body ``platform``: hole
  walls and tape), the robot (``arm``: the Panda with its motors; ``floating``: a free flange),
  the ``tool`` body with the F/T site, the hand and the ``tcp`` site, the F/T sensors;
* **task parts**, added by the task's ``Task.add_to_scene(spec, scene)`` (``build_spec(scene,
  parts=...)``): the insert task's fingers and peg rigidly in the hand
  (:func:`lerobot_equicontact.envs.tasks.insert.add_held_peg`), the pick task's actuated fingers
  and free peg (:func:`lerobot_equicontact.envs.tasks.pick.add_pick_parts`);
* the wrist cameras with their housings and the visual distractors, added after the task parts so
  that the element order (and so the compiled model) is the one of the former string builder.

MuJoCo is imported by the functions that build (not at import time).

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
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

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

if TYPE_CHECKING:
    import mujoco

PHYSICS_DT = 1.0 / 600.0

# The tool's and the board's dimensions (PEG_SIDE, HOLE_DEPTH, BOARD_HALF, ...) are
# reference.platform's, imported above.

CONTACT_SOLREF = "0.005 1"
CONTACT_SOLIMP = "0.95 0.99 0.001"
CONTACT_FRICTION = "0.5 0.005 0.0001"

RENDER_CAMERA = "overview"  # the cameras of observations: WRIST_CAMERAS, EXTERNAL_CAMERAS (datasets.schema)

#: the static part of the scene (see the module docstring)
BASE_XML = Path(__file__).with_name("assets") / "scene_base.xml"

# Franka Panda joint limits (rad) and torque limits (N m), from Franka's datasheet.
PANDA_Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
PANDA_Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
PANDA_TORQUE_LIMIT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
PANDA_HOME = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 1.9, 0.785398])


@dataclass(frozen=True)
class SceneSpec:
    embodiment: str = "floating"  # "floating" | "arm"
    peg_shape: str = "square"  # "square" | "round"
    clearance: float = 0.001  # total clearance (hole width - peg width), metres
    distractors: bool = False
    n_distractors: int = 6
    offscreen_size: int = 640
    lighting: str = "world"  # "world" | "wrist" (LIGHTINGS)
    platform_surface: bool = False  # a plate around the board that moves with it (platform_surface_body)


#: ``SceneSpec.lighting``: ``"world"``, a world-fixed light above the table plus MuJoCo's headlight
#: (which sits at whichever camera renders); ``"wrist"``, the world light off and the headlight
#: carrying all of it, i.e. for the wrist cameras a light that moves with them (a ring light), so the
#: shading they see no longer depends on how the task is posed in the world (the background past the
#: board still does). Same total light on a surface facing the camera.
LIGHTINGS = ("world", "wrist")
WRIST_HEADLIGHT_AMBIENT = 0.45
WRIST_HEADLIGHT_DIFFUSE = 0.55

#: ``SceneSpec.platform_surface``: a plate around the board, out to this half-size (m), its top face
#: half the board's thickness below the board's top, in this colour; visual only.
PLATFORM_SURFACE_HALF = 0.3
PLATFORM_SURFACE_RGBA = (0.35, 0.37, 0.4, 1.0)

#: a task's scene additions: called by :func:`build_spec` with the spec and the SceneSpec
ScenePart = Callable[["mujoco.MjSpec", SceneSpec], None]


# --- numbers --------------------------------------------------------------------------------------
def _w(*xs: float) -> list[float]:
    """Computed numbers (rotated positions, quaternions, masses) rounded to 6 significant digits,
    the precision the former MJCF string builder wrote them with, so that the compiled model is
    bit-identical to the one of that builder (``scripts/compare_scene_builders.py``)."""
    return [float(format(float(x), ".6g")) for x in xs]


def _nums(text: str) -> list[float]:
    """A constant written as MJCF numbers (``CONTACT_SOLREF = "0.005 1"``) as floats."""
    return [float(x) for x in text.split()]


def _solimp(text: str) -> list[float]:
    """``solimp`` from its first three numbers, as MJCF reads them (width 0.5, power 2 kept)."""
    return [*_nums(text), 0.5, 2.0][:5]


def _wxyz(R: np.ndarray) -> list[float]:
    return _w(*geo.matrix_to_quat_wxyz(np.asarray(R, dtype=np.float64)))


def _gtype(name: str):
    import mujoco

    return {
        "box": mujoco.mjtGeom.mjGEOM_BOX,
        "cylinder": mujoco.mjtGeom.mjGEOM_CYLINDER,
        "sphere": mujoco.mjtGeom.mjGEOM_SPHERE,
        "capsule": mujoco.mjtGeom.mjGEOM_CAPSULE,
    }[name]


def _size3(*xs: float) -> list[float]:
    """A geom size as MJCF reads a shorter ``size`` (the missing entries stay 0)."""
    return [*xs, *([0.0] * (3 - len(xs)))]


def _class(spec: mujoco.MjSpec, name: str) -> mujoco.MjsDefault:
    d = spec.find_default(name)
    if d is None:
        raise KeyError(f"default class {name!r} is not in the scene spec")
    return d


# --- board ----------------------------------------------------------------------------------------
def _box(body: mujoco.MjsBody, name: str, lo, hi, cls: mujoco.MjsDefault) -> mujoco.MjsGeom:
    """An axis-aligned box geom spanning ``lo``..``hi`` (in ``body``'s frame)."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    c, h = (lo + hi) / 2, (hi - lo) / 2
    return body.add_geom(cls, name=name, type=_gtype("box"), pos=_w(*c), size=_w(*h))


def _wedge(body: mujoco.MjsBody, name: str, center, half: float, R: np.ndarray, cls) -> mujoco.MjsGeom:
    """A square-section box of side ``c*sqrt(2)`` rotated 45 deg: its face is the chamfer."""
    s = CHAMFER / math.sqrt(2.0)
    return body.add_geom(cls, name=name, type=_gtype("box"), pos=_w(*center), size=_w(s, half, s), quat=_wxyz(R))


def square_hole_geoms(spec: mujoco.MjSpec, body: mujoco.MjsBody, clearance: float) -> list[mujoco.MjsGeom]:
    """Adds to ``body`` (the hole frame) a board with a square hole of side ``PEG_SIDE + clearance``."""
    board = _class(spec, "board")
    h = (PEG_SIDE + clearance) / 2
    B, D, T, c = BOARD_HALF, HOLE_DEPTH, BOARD_THICKNESS, CHAMFER
    g = [_box(body, "hole_bottom", (-B, -B, D), (B, B, T), board)]
    for k in range(4):  # wall k is the +x wall rotated by k*90 deg about the hole axis
        Rk = geo.rot_z(k * math.pi / 2)

        def rbox(name, lo, hi, Rk=Rk):
            lo, hi = np.asarray(lo, float), np.asarray(hi, float)
            c0, hh = (lo + hi) / 2, (hi - lo) / 2
            return body.add_geom(board, name=name, type=_gtype("box"), pos=_w(*(Rk @ c0)), size=_w(*hh), quat=_wxyz(Rk))

        # even walls span the full board along y; odd walls fill between them
        ylim = B if k % 2 == 0 else h
        g.append(rbox(f"wall{k}_low", (h, -ylim, c), (B, ylim, D)))
        ytop = B if k % 2 == 0 else h + c
        g.append(rbox(f"wall{k}_top", (h + c, -ytop, 0.0), (B, ytop, c)))
        R_w = Rk @ geo.rot_y(math.pi / 4)
        g.append(_wedge(body, f"wall{k}_chamfer", Rk @ np.array([h + c, 0.0, c]), h + c, R_w, board))
    return g


def round_hole_geoms(spec: mujoco.MjSpec, body: mujoco.MjsBody, clearance: float,
                     segments: int = 24) -> list[mujoco.MjsGeom]:
    """Adds to ``body`` a board with a round hole: a ring of ``segments`` wall boxes (inner faces
    at the hole radius)."""
    board = _class(spec, "board")
    r = (PEG_SIDE + clearance) / 2
    B, D, T, c = BOARD_HALF, HOLE_DEPTH, BOARD_THICKNESS, CHAMFER
    w = 0.03  # radial wall thickness (reaches past the square cut-out of the board)
    a = r + 0.012  # half-size of the square cut-out covered by the ring
    g = [_box(body, "hole_bottom", (-B, -B, D), (B, B, T), board)]
    for k, (lo, hi) in enumerate(
        [((a, -B, 0), (B, B, D)), ((-B, -B, 0), (-a, B, D)), ((-a, a, 0), (a, B, D)), ((-a, -B, 0), (a, -a, D))]
    ):
        g.append(_box(body, f"board_{k}", lo, hi, board))
    half_t = (r + w) * math.tan(math.pi / segments) + 1e-4
    box = _gtype("box")
    for i in range(segments):
        th = 2 * math.pi * i / segments
        Ri = geo.rot_z(th)
        g.append(body.add_geom(board, name=f"ring{i}_low", type=box, pos=_w(*(Ri @ np.array([r + w / 2, 0, (c + D) / 2]))),
                               size=_w(w / 2, half_t, (D - c) / 2), quat=_wxyz(Ri)))
        g.append(body.add_geom(board, name=f"ring{i}_top", type=box,
                               pos=_w(*(Ri @ np.array([r + c + (w - c) / 2, 0, c / 2]))),
                               size=_w((w - c) / 2, half_t, c / 2), quat=_wxyz(Ri)))
        g.append(_wedge(body, f"ring{i}_chamfer", Ri @ np.array([r + c, 0.0, c]), r * math.tan(math.pi / segments) + 1e-4,
                        Ri @ geo.rot_y(math.pi / 4), board))
    return g


def tape_geoms(spec: mujoco.MjSpec, body: mujoco.MjsBody) -> list[mujoco.MjsGeom]:
    """Blue tape square around the hole (visual only), just above the board surface (z < 0)."""
    tape = _class(spec, "tape")
    a, w, z = TAPE_INNER_HALF, TAPE_WIDTH, (-0.0006, -0.0001)
    rects = [
        ((a, -a - w), (a + w, a + w)),
        ((-a - w, -a - w), (-a, a + w)),
        ((-a, a), (a, a + w)),
        ((-a, -a - w), (a, -a)),
    ]
    return [_box(body, f"tape{k}", (x0, y0, z[0]), (x1, y1, z[1]), tape) for k, ((x0, y0), (x1, y1)) in enumerate(rects)]


def platform_body(spec: mujoco.MjSpec, scene: SceneSpec) -> mujoco.MjsBody:
    """The board (mocap body ``platform``, the hole frame) with its hole and the tape."""
    body = spec.worldbody.add_body(name="platform", mocap=True, pos=[0.5, 0, 0.04], quat=[0, 1, 0, 0])
    if scene.peg_shape == "square":
        square_hole_geoms(spec, body, scene.clearance)
    else:
        round_hole_geoms(spec, body, scene.clearance)
    tape_geoms(spec, body)
    return body


def platform_surface_body(spec: mujoco.MjSpec, platform: mujoco.MjsBody) -> mujoco.MjsBody:
    """A visual plate around the board, ``BOARD_HALF < max(|x|, |y|) <= PLATFORM_SURFACE_HALF``, on
    the child body ``platform_surface`` of the platform. It moves with the task, like the surface a
    real platform has around its task board (the paper's "flat surface surrounding the hole on the
    platform"), so the wrist cameras see the same thing around the board on every pose. Being its
    own body, it stays out of the board's segmented point cloud."""
    body = platform.add_body(name="platform_surface")
    inner, outer = BOARD_HALF, PLATFORM_SURFACE_HALF
    c, w = (outer + inner) / 2, (outer - inner) / 2
    z, hz = 0.75 * BOARD_THICKNESS, 0.25 * BOARD_THICKNESS
    for x, y, sx, sy in ((c, 0, w, outer), (-c, 0, w, outer), (0, c, inner, w), (0, -c, inner, w)):
        body.add_geom(_class(spec, "visual"), type=_gtype("box"), pos=_w(x, y, z), size=_w(sx, sy, hz),
                      rgba=list(PLATFORM_SURFACE_RGBA))
    return body


# --- peg ------------------------------------------------------------------------------------------
def peg_geom(spec: mujoco.MjSpec, body: mujoco.MjsBody, peg_shape: str, zc: float) -> mujoco.MjsGeom:
    """Adds the peg (square box or cylinder) centred at ``z = zc`` of ``body``, axis along z."""
    s = PEG_SIDE / 2
    if peg_shape not in ("square", "round"):
        raise ValueError(f"peg_shape: expected 'square' or 'round', got {peg_shape!r}.")
    peg_mass = PEG_DENSITY * PEG_LENGTH * (PEG_SIDE**2 if peg_shape == "square" else math.pi * s * s)
    size = _size3(*_w(s, s, PEG_LENGTH / 2)) if peg_shape == "square" else _size3(*_w(s, PEG_LENGTH / 2))
    return body.add_geom(_class(spec, "peg"), name="peg", type=_gtype("box" if peg_shape == "square" else "cylinder"),
                         pos=[0, 0, *_w(zc)], size=size, mass=_w(peg_mass)[0])


# --- helpers for the task modules' scene parts ----------------------------------------------------
sig6 = _w  # numbers rounded as the scene writes them
numbers = _nums
solimp = _solimp
geom_type = _gtype
default_class = _class


# --- robot ----------------------------------------------------------------------------------------
def tool_body(spec: mujoco.MjSpec, parent: mujoco.MjsBody) -> mujoco.MjsBody:
    """Adds the ``tool`` body to the flange: F/T site, hand, TCP site. The task parts add the
    fingers (and the held peg); :func:`wrist_cameras` adds the cameras."""
    tool = parent.add_body(name="tool")
    tool.add_site(name="ft_site", pos=[0, 0, 0], size=[0.005, 0.005, 0.005], rgba=[1, 0, 0, 1], group=4)
    tool.add_geom(_class(spec, "gripper"), name="hand", type=_gtype("box"), pos=[0, 0, 0.03],
                  size=[0.025, 0.09, 0.03], mass=0.6)
    tool.add_site(name="tcp", pos=[0, 0, *_w(TOOL_TCP_OFFSET)], size=[0.003, 0.005, 0.005], rgba=[0, 1, 0, 1], group=4)
    return tool


def wrist_cameras(spec: mujoco.MjSpec, tool: mujoco.MjsBody) -> None:
    """Adds the two wrist cameras (``WRIST_CAMERAS``) and their housings to the tool."""
    visual = _class(spec, "visual")
    beta = math.atan2(0.07, (TOOL_TCP_OFFSET + 0.04) - 0.04)  # look 4 cm past the peg tip
    for name, sx in zip(WRIST_CAMERAS, (-1.0, 1.0)):  # wrist_left, wrist_right
        R = geo.rot_x(math.pi) @ geo.rot_y(sx * beta)  # MuJoCo cameras look along their -z
        tool.add_camera(name=name, pos=_w(0.07 * sx, 0, 0.04), quat=_wxyz(R), fovy=70)
        tool.add_geom(visual, name=f"{name}_housing", type=_gtype("box"), pos=_w(0.07 * sx, 0, 0.035),
                      size=[0.012, 0.015, 0.012], rgba=[0.1, 0.1, 0.1, 1])


# Franka Panda kinematics and inertias (Franka's published parameters, as in MuJoCo Menagerie's
# ``franka_emika_panda``): per link, its pose in the parent, its inertial (mass, centre of mass,
# full inertia xx yy zz xy xz yz), its capsule/cylinder (class, type, size, pos or fromto).
_PANDA_LINKS = (
    ("link0", (0, 0, 0), (1, 0, 0, 0),
     (0.629769, (-0.041018, -0.00014, 0.049974), (0.00315, 0.00388, 0.004285, 8.2904e-07, 0.00015, 8.2299e-06)),
     ("link", "cylinder", (0.06, 0.05), {"pos": (0, 0, 0.05)})),
    ("link1", (0, 0, 0.333), (1, 0, 0, 0),
     (4.970684, (0.003875, 0.002081, -0.04762), (0.70337, 0.70661, 0.0091170, -0.00013900, 0.0067720, 0.019169)),
     ("link", "capsule", (0.06,), {"fromto": (0, 0, -0.2, 0, 0, 0)})),
    ("link2", (0, 0, 0), (1, -1, 0, 0),
     (0.646926, (-0.003141, -0.02872, 0.003495), (0.0079620, 2.8110e-2, 2.5995e-2, -3.925e-3, 1.0254e-2, 7.04e-4)),
     ("link", "capsule", (0.06,), {"fromto": (0, 0, 0, 0, -0.2, 0)})),
    ("link3", (0, -0.316, 0), (1, 1, 0, 0),
     (3.228604, (2.7518e-2, 3.9252e-2, -6.6502e-2), (3.7242e-2, 3.6155e-2, 1.083e-2, -4.761e-3, -1.1396e-2, -1.2805e-2)),
     ("link", "capsule", (0.055,), {"fromto": (0, 0, -0.1, 0.0825, 0, 0)})),
    ("link4", (0.0825, 0, 0), (1, 1, 0, 0),
     (3.587895, (-5.317e-2, 1.04419e-1, 2.7454e-2), (2.5853e-2, 1.9552e-2, 2.8323e-2, 7.796e-3, -1.332e-3, 8.641e-3)),
     ("link", "capsule", (0.055,), {"fromto": (0, 0, 0, -0.0825, 0.1, 0)})),
    ("link5", (-0.0825, 0.384, 0), (1, -1, 0, 0),
     (1.225946, (-1.1953e-2, 4.1065e-2, -3.8437e-2), (3.5549e-2, 2.9474e-2, 8.627e-3, -2.117e-3, -4.037e-3, 2.29e-4)),
     ("link", "capsule", (0.05,), {"fromto": (0, 0, -0.25, 0, 0.08, -0.05)})),
    ("link6", (0, 0, 0), (1, 1, 0, 0),
     (1.666555, (6.0149e-2, -1.4117e-2, -1.0517e-2), (1.964e-3, 4.354e-3, 5.433e-3, 1.09e-4, -1.158e-3, 3.41e-4)),
     ("link_white", "capsule", (0.05,), {"fromto": (0, 0, -0.04, 0.088, 0, 0)})),
    ("link7", (0.088, 0, 0), (1, 1, 0, 0),
     (0.735522, (1.0517e-2, -4.252e-3, 6.1597e-2), (1.2516e-2, 1.0027e-2, 4.815e-3, -4.28e-4, -1.196e-3, -7.41e-4)),
     ("link", "cylinder", (0.045, 0.03), {"pos": (0, 0, 0.08)})),
)
_PANDA_FLANGE = ((0, 0, 0.107), (0.9238795, 0, 0, -0.3826834))  # in link7


def panda_bodies(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Adds the Franka Panda (bodies ``link0``..``link7`` with class ``panda``, hinge joints
    ``joint1``..``joint7`` limited to ``PANDA_Q_MIN``/``PANDA_Q_MAX``) and returns its empty
    ``flange`` body. The capsule links collide with the table and the board (not with each other,
    the tool or the peg: collision bit 2, classes ``link``/``link_white``)."""
    panda = _class(spec, "panda")
    parent = spec.worldbody
    for i, (name, pos, quat, (mass, ipos, fullinertia), (cls, gtype, size, where)) in enumerate(_PANDA_LINKS):
        body = parent.add_body(name=name, pos=list(pos), quat=list(quat))
        if i == 0:
            body.childclass = "panda"
        body.explicitinertial = True
        body.mass, body.ipos, body.fullinertia = mass, list(ipos), list(fullinertia)
        if i > 0:
            body.add_joint(panda, name=f"joint{i}", range=[PANDA_Q_MIN[i - 1], PANDA_Q_MAX[i - 1]])
        body.add_geom(_class(spec, cls), type=_gtype(gtype), size=_size3(*size), **{k: list(v) for k, v in where.items()})
        parent = body
    pos, quat = _PANDA_FLANGE
    return parent.add_body(name="flange", pos=list(pos), quat=list(quat))


def panda_motors(spec: mujoco.MjSpec) -> list[mujoco.MjsActuator]:
    """Adds the torque motors ``motor1``..``motor7`` (limits ``PANDA_TORQUE_LIMIT``)."""
    import mujoco

    out = []
    for i, t in enumerate(PANDA_TORQUE_LIMIT):
        a = spec.add_actuator(name=f"motor{i + 1}", target=f"joint{i + 1}", trntype=mujoco.mjtTrn.mjTRN_JOINT,
                              ctrlrange=[-t, t])
        a.set_to_motor()
        out.append(a)
    return out


def floating_body(spec: mujoco.MjSpec) -> mujoco.MjsBody:
    """Adds a free-floating flange (6-DoF, wrench-actuated by the inner controller) and returns it."""
    flange = spec.worldbody.add_body(name="flange", pos=[0.5, 0, 0.3])
    flange.add_freejoint(name="flange_free")
    flange.explicitinertial = True
    flange.mass, flange.ipos, flange.inertia = 2.5, [0, 0, 0], [0.05, 0.05, 0.05]
    flange.add_geom(_class(spec, "visual"), type=_gtype("cylinder"), size=[0.04, 0.01, 0], pos=[0, 0, -0.01],
                    rgba=[0.9, 0.9, 0.9, 1])
    return flange


def distractor_bodies(spec: mujoco.MjSpec, n: int, seed: int = 7) -> list[mujoco.MjsBody]:
    """Visual-only lab-like objects (bottles, mugs, boxes), positioned at reset as mocap bodies."""
    visual = _class(spec, "visual")
    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        kind = ("box", "cylinder", "sphere", "capsule")[i % 4]
        rgba = _w(*rng.uniform(0.1, 0.9, 3), 1.0)
        if kind == "box":
            size = _w(*rng.uniform(0.015, 0.04, 3))
        elif kind == "sphere":
            size = _w(rng.uniform(0.015, 0.035))
        else:
            size = _w(rng.uniform(0.015, 0.035), rng.uniform(0.02, 0.06))
        body = spec.worldbody.add_body(name=f"distractor{i}", mocap=True, pos=[2 + i, 2, 0])
        body.add_geom(visual, type=_gtype(kind), size=_size3(*size), rgba=rgba)
        out.append(body)
    return out


# --- the scene ------------------------------------------------------------------------------------
def _check(scene: SceneSpec, parts: ScenePart | None) -> None:
    if scene.embodiment not in ("arm", "floating"):
        raise ValueError(f"embodiment: expected 'arm' or 'floating', got {scene.embodiment!r}.")
    if scene.lighting not in LIGHTINGS:
        raise ValueError(f"lighting: expected one of {LIGHTINGS}, got {scene.lighting!r}.")
    if not (0.0 < scene.clearance <= 0.01):
        raise ValueError(f"clearance: expected a total clearance in (0, 0.01] m, got {scene.clearance!r}.")
    if scene.peg_shape not in ("square", "round"):
        raise ValueError(f"peg_shape: expected 'square' or 'round', got {scene.peg_shape!r}.")


def _contact_classes(spec: mujoco.MjSpec) -> None:
    """The default class ``contact`` (stiff contacts, see the module docstring) and its children
    ``board`` (also collides with the Panda's links), ``peg`` and ``gripper``."""
    contact = spec.add_default("contact", spec.default)
    g = contact.geom
    g.contype, g.conaffinity, g.condim = 1, 1, 3
    g.friction, g.solref, g.solimp = _nums(CONTACT_FRICTION), _nums(CONTACT_SOLREF), _solimp(CONTACT_SOLIMP)
    # children copy their parent's values when they are added: the parent is complete by now
    for name, rgba in (("board", [0.78, 0.78, 0.78, 1]), ("peg", [0.95, 0.8, 0.1, 1]), ("gripper", [0.12, 0.12, 0.12, 1])):
        child = spec.add_default(name, contact)
        child.geom.rgba = rgba
        if name == "board":
            child.geom.contype = 3


def _base_spec(scene: SceneSpec) -> mujoco.MjSpec:
    import mujoco

    spec = mujoco.MjSpec.from_file(str(BASE_XML))
    spec.option.timestep = float(format(PHYSICS_DT, ".10g"))  # as the string builder wrote it
    spec.visual.global_.offwidth = spec.visual.global_.offheight = int(scene.offscreen_size)
    _contact_classes(spec)
    if scene.lighting == "wrist":
        spec.light("top").active = False
        spec.visual.headlight.ambient = [WRIST_HEADLIGHT_AMBIENT] * 3
        spec.visual.headlight.diffuse = [WRIST_HEADLIGHT_DIFFUSE] * 3
    target = mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY
    for name, pos in zip((RENDER_CAMERA, *EXTERNAL_CAMERAS), ([1.25, -0.55, 0.75], [0.75, 0.45, 0.55], [0.75, -0.45, 0.55])):
        spec.worldbody.add_camera(name=name, pos=pos, mode=target, targetbody="platform", fovy=45)
    flange = panda_bodies(spec) if scene.embodiment == "arm" else floating_body(spec)
    tool_body(spec, flange)
    platform = platform_body(spec, scene)
    if scene.platform_surface:
        platform_surface_body(spec, platform)
    for name, kind in (("ft_force", mujoco.mjtSensor.mjSENS_FORCE), ("ft_torque", mujoco.mjtSensor.mjSENS_TORQUE)):
        spec.add_sensor(name=name, type=kind, objtype=mujoco.mjtObj.mjOBJ_SITE, objname="ft_site")
    if scene.embodiment == "arm":
        panda_motors(spec)
    return spec


def build_spec(scene: SceneSpec, parts: ScenePart | None = None) -> mujoco.MjSpec:
    """The full scene as a :class:`mujoco.MjSpec` (not compiled).

    ``parts(spec, scene)`` adds the task's parts to the base (``Task.add_to_scene``, see the
    module docstring; ``None``: the bare tool, no fingers and no peg). It finds the ``tool`` body (child of ``flange``) and the default classes ``visual``,
    ``contact``, ``peg``, ``gripper`` in the spec; the wrist cameras and the distractors are added
    after it.
    """
    _check(scene, parts)
    spec = _base_spec(scene)
    if parts is not None:
        parts(spec, scene)
    wrist_cameras(spec, spec.body("tool"))
    if scene.distractors:
        distractor_bodies(spec, scene.n_distractors)
    return spec


def build_model(scene: SceneSpec, parts: ScenePart | None = None) -> mujoco.MjModel:
    """The compiled scene: ``build_spec(scene, parts).compile()``."""
    return build_spec(scene, parts).compile()


def build_mjcf(spec: SceneSpec, parts: ScenePart | None = None) -> str:
    """The full scene as an MJCF string: ``build_spec(spec).to_xml()``, saved as authored
    (compiler ``savecompiled="false"``: full-precision numbers, default classes kept), so that it
    parses back into the same spec and compiles into the model of :func:`build_model`."""
    s = build_spec(spec, parts)
    s.compiler.savecompiled = False
    return s.to_xml()
