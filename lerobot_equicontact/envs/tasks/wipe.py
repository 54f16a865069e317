"""``wipe``: erase a black marker line from a whiteboard with a held eraser (the paper's surface
wiping task).

Scene (the peg-in-hole platform's structure: the same mocap body ``platform``, board size and
presets, the frame at the centre of the top surface, ``z`` into the board):

* the board is a **whiteboard** without hole or tape (its geoms replace the base's);
* a **marker line** on it: a polyline of two strokes (``MARKER_STROKES``), ``SEGMENTS_PER_STROKE``
  black visual boxes each (``marker0`` ...), drawn again at every reset inside
  ``|x|, |y| <= LINE_EXTENT`` (the episode's RNG, board frame: it moves with the platform);
* an **eraser** held rigidly in the hand instead of the peg: a yellow handle between the fingers and
  a ``PAD_HALF`` pad whose bottom face centre is the TCP (geom ``eraser_pad``).

Erasing (evaluated once per env step, 30 Hz; the task interface has no per-substep hook): a
segment whose centre lies under the pad (pad frame ``|x|, |y|`` inside the pad, the pad face within
``PAD_REACH`` of the board) is erased while the pad's normal force on the board lies inside
``[ERASE_FORCE_MIN, ERASE_FORCE_MAX]``: too light leaves the ink, too hard makes the felt stick and
skip (and risks the board). Its colour then turns transparent (``model.geom_rgba``), which the
wrist cameras see.

Reference frame: the **board centre** (the platform pose). Success: at least ``SUCCESS_FRACTION``
of the segments erased and the episode's peak pad normal force ``<= FORCE_LIMIT``, held for the
core's success hold. Extra observation ``erased_fraction`` (1); the reward is the erased fraction
(so ``lerobot-eval``'s ``max_reward`` of an episode is its final erased fraction). A timed-out episode is
``over_force`` (the peak exceeded the limit), ``incomplete`` (some ink erased) or ``timeout``.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from ... import geometry as geo
from ...reference.platform import BOARD_HALF, BOARD_THICKNESS, PEG_TOP, TOOL_TCP_OFFSET
from ..presets import sample_start_pose
from .base import Task

#: The marker line: two strokes, each this many segments, this long (m), bent by this angle (deg).
MARKER_STROKES = 2
SEGMENTS_PER_STROKE = 12
STROKE_LENGTH_RANGE = (0.04, 0.06)
BEND_DEG_RANGE = (20.0, 80.0)
LINE_EXTENT = 0.05  # every vertex within |x|, |y| <= this (board frame), m
LINE_HALF_WIDTH = 0.0015  # m (a 3 mm marker)
INK_HALF_THICKNESS = 0.0001  # m; the ink lies just above the surface (z < 0)
INK_RGBA = (0.02, 0.02, 0.02, 1.0)
#: The eraser: pad half-sizes (m; long side along the tool's y) and the handle's half-side.
PAD_HALF = (0.0125, 0.03, 0.0125)
HANDLE_HALF = 0.0125
ERASER_FRICTION = (0.3, 0.005, 0.0001)
#: The felt pad's contact: softer than the board's rigid contacts (time constant 0.05 s instead of
#: 0.005 s), so the pad conforms to a small tilt instead of rocking onto an edge.
PAD_SOLREF = (0.05, 1.0)
PAD_SOLIMP = (0.9, 0.95, 0.002, 0.5, 2.0)
#: Erasing: the pad face within this of the board (m) and the normal force inside the band (N).
PAD_REACH = 0.002
ERASE_FORCE_MIN = 2.0
ERASE_FORCE_MAX = 20.0
#: Success: this fraction erased, the episode's peak normal force at most FORCE_LIMIT (N).
SUCCESS_FRACTION = 0.9
FORCE_LIMIT = 30.0
WHITEBOARD_RGBA = (0.96, 0.96, 0.96, 1.0)
N_SEGMENTS = MARKER_STROKES * SEGMENTS_PER_STROKE


def add_wipe_parts(spec, scene) -> None:
    """The whiteboard (the platform's geoms replaced), the marker segments and the held eraser."""
    import mujoco

    from .insert import add_held_peg

    box = mujoco.mjtGeom.mjGEOM_BOX
    platform = spec.body("platform")
    for g in list(platform.geoms):
        spec.delete(g)
    board = platform.add_geom(spec.find_default("board"), name="whiteboard", type=box,
                              pos=[0, 0, BOARD_THICKNESS / 2], size=[BOARD_HALF, BOARD_HALF, BOARD_THICKNESS / 2])
    board.rgba = list(WHITEBOARD_RGBA)
    visual = spec.find_default("visual")
    for i in range(N_SEGMENTS):  # placed at reset (WipeTask.place)
        g = platform.add_geom(visual, name=f"marker{i}", type=box, pos=[0, 0, -INK_HALF_THICKNESS],
                              size=[0.002, LINE_HALF_WIDTH, INK_HALF_THICKNESS])
        g.rgba = list(INK_RGBA)
    add_held_peg(spec, scene)  # the fingers (and the peg, replaced by the eraser below)
    spec.delete(spec.geom("peg"))
    tool = spec.body("tool")
    pad_top = TOOL_TCP_OFFSET - 2 * PAD_HALF[2]
    peg_class = spec.find_default("peg")
    handle = tool.add_geom(peg_class, name="eraser_handle", type=box, pos=[0, 0, (PEG_TOP + pad_top) / 2],
                           size=[HANDLE_HALF, HANDLE_HALF, (pad_top - PEG_TOP) / 2], mass=0.05)
    pad = tool.add_geom(peg_class, name="eraser_pad", type=box, pos=[0, 0, TOOL_TCP_OFFSET - PAD_HALF[2]],
                        size=list(PAD_HALF), mass=0.05)
    pad.friction = list(ERASER_FRICTION)
    pad.solref, pad.solimp = list(PAD_SOLREF), list(PAD_SOLIMP)
    pad.priority = 1  # its friction and solver parameters, not the board's, make the pad-board contact
    handle.rgba = pad.rgba = [0.95, 0.8, 0.1, 1]


def sample_marker_line(rng: np.random.Generator) -> np.ndarray:
    """The line's ``MARKER_STROKES + 1`` vertices ``(n, 2)`` in the board frame (rejection-sampled)."""
    for _ in range(1000):
        p = [rng.uniform(-LINE_EXTENT, LINE_EXTENT, 2)]
        heading = rng.uniform(0, 2 * math.pi)
        for k in range(MARKER_STROKES):
            if k:
                heading += math.radians(rng.uniform(*BEND_DEG_RANGE)) * rng.choice([-1.0, 1.0])
            p.append(p[-1] + rng.uniform(*STROKE_LENGTH_RANGE) * np.array([math.cos(heading), math.sin(heading)]))
        pts = np.array(p)
        if np.all(np.abs(pts) <= LINE_EXTENT):
            return pts
    raise RuntimeError("sample_marker_line: no line fits the board")  # pragma: no cover


def segment_centres(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(centres (N, 2), headings (N,), half-lengths (N,))`` of the segments of a line."""
    c, h, L = [], [], []
    for a, b in zip(vertices[:-1], vertices[1:]):
        d = b - a
        for j in range(SEGMENTS_PER_STROKE):
            c.append(a + d * (j + 0.5) / SEGMENTS_PER_STROKE)
            h.append(math.atan2(d[1], d[0]))
            L.append(np.linalg.norm(d) / SEGMENTS_PER_STROKE / 2)
    return np.array(c), np.array(h), np.array(L)


class WipeTask(Task):
    """Erase at least ``SUCCESS_FRACTION`` of the marker line (module docstring)."""

    name: ClassVar[str] = "wipe"
    prompt_set = "wipe"
    observation_dims = {"erased_fraction": 1}
    #: the line's vertices ``(x0, y0, x1, y1, x2, y2)`` in the board frame (the reference frame), m
    label_dims = {"marker_line": 2 * (MARKER_STROKES + 1)}
    reset_options = frozenset({"marker_line"})
    reference_objects = ()  # the point-cloud providers estimate a holed board, not a whiteboard
    expert = "lerobot_equicontact.envs.wipe_expert:ScriptedWipeExpert"

    def __init__(self, env):
        super().__init__(env)
        m = env.model
        #: the marker segments' geom ids (their rgba alpha turns 0 when erased)
        self.segment_geoms = np.array([m.geom(f"marker{i}").id for i in range(N_SEGMENTS)])
        self._pad = int(m.geom("eraser_pad").id)
        self._platform = int(m.body("platform").id)
        self._f6 = np.zeros(6)
        self.vertices = np.zeros((MARKER_STROKES + 1, 2))
        self.centres = np.zeros((N_SEGMENTS, 2))
        self.erased = np.zeros(N_SEGMENTS, dtype=bool)
        self.peak_force = 0.0
        self.normal_force = 0.0

    @staticmethod
    def add_to_scene(spec, scene) -> None:
        add_wipe_parts(spec, scene)

    # ------------------------------------------------------------------ reset
    def sample_start(self, rng: np.random.Generator) -> np.ndarray:
        return sample_start_pose(rng)

    def sample(self, options: dict, rng: np.random.Generator) -> None:
        if "marker_line" in options:
            v = np.asarray(options["marker_line"], dtype=np.float64)
            if v.shape != (MARKER_STROKES + 1, 2) or not np.all(np.isfinite(v)) or np.any(np.abs(v) > BOARD_HALF):
                from ...errors import UserError

                raise UserError(f"options['marker_line']: expected {MARKER_STROKES + 1} finite (x, y) vertices in the "
                                f"board frame within +-{BOARD_HALF} m, got {options['marker_line']!r}.")
            self.vertices = v
        else:
            self.vertices = sample_marker_line(rng)

    def reachability_poses(self, platform: np.ndarray) -> list[np.ndarray]:
        return [platform @ geo.make_pose(np.eye(3), np.array([s * LINE_EXTENT, s * LINE_EXTENT, 0.0])) for s in (-1.0, 1.0)]

    def place(self) -> None:
        m = self.env.model
        self.centres, headings, halves = segment_centres(self.vertices)
        for k, g in enumerate(self.segment_geoms):
            m.geom_pos[g] = [self.centres[k, 0], self.centres[k, 1], -INK_HALF_THICKNESS]
            m.geom_quat[g] = geo.matrix_to_quat_wxyz(geo.rot_z(headings[k]))
            m.geom_size[g] = [halves[k] + 0.0005, LINE_HALF_WIDTH, INK_HALF_THICKNESS]  # overlap: no gaps
            m.geom_rgba[g] = INK_RGBA
        self.erased[:] = False
        self.peak_force = 0.0
        self.normal_force = 0.0

    # ------------------------------------------------------------------ state
    def pad_force(self) -> float:
        """Normal force of the board on the eraser pad (N)."""
        import mujoco

        m, d = self.env.model, self.env.data
        total = 0.0
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if self._pad in (g1, g2) and m.geom_bodyid[g2 if g1 == self._pad else g1] == self._platform:
                mujoco.mj_contactForce(m, d, i, self._f6)
                total += float(self._f6[0])
        return total

    def segments_under_pad(self) -> np.ndarray:
        """``(N,)`` bool: the segments whose centre lies under the pad's face (pad frame ``|x|, |y|``
        inside the pad, the face within ``PAD_REACH`` of the board), whatever the force."""
        with geo.checks_disabled():
            board_in_pad = geo.se3_inverse(self.env.ee_pose_in_platform())
        pts = np.c_[self.centres, np.zeros(len(self.centres))]
        local = pts @ board_in_pad[:3, :3].T + board_in_pad[:3, 3]
        return (np.abs(local[:, 0]) <= PAD_HALF[0]) & (np.abs(local[:, 1]) <= PAD_HALF[1]) & (np.abs(local[:, 2]) <= PAD_REACH)

    def erased_fraction(self) -> float:
        return float(self.erased.mean())

    def update(self) -> None:
        """Erase the segments under the pad if the normal force is inside the band; once per env step
        (the core calls :meth:`success_condition` once per step)."""
        f = self.pad_force()
        self.normal_force = f
        self.peak_force = max(self.peak_force, f)
        if not (ERASE_FORCE_MIN <= f <= ERASE_FORCE_MAX):
            return
        new = self.segments_under_pad() & ~self.erased
        if new.any():
            self.erased |= new
            self.env.model.geom_rgba[self.segment_geoms[new], 3] = 0.0

    # ------------------------------------------------------------------ outcome
    def success_condition(self) -> bool:
        self.update()
        return self.erased_fraction() >= SUCCESS_FRACTION and self.peak_force <= FORCE_LIMIT

    def failure(self) -> str | None:
        # success needs the episode's peak force <= FORCE_LIMIT, and the peak never decreases
        return "over_force" if self.peak_force > FORCE_LIMIT else None

    def reward(self, success: bool) -> float:
        """The erased fraction so far (dense and non-decreasing): ``lerobot-eval``'s per-episode
        ``max_reward`` is the episode's final erased fraction."""
        return self.erased_fraction()

    def truncation_reason(self) -> str:
        return self.failure() or ("incomplete" if self.erased.any() else "timeout")

    def observation(self) -> dict[str, np.ndarray]:
        return {"erased_fraction": np.array([self.erased_fraction()], dtype=np.float32)}

    def labels(self) -> dict[str, np.ndarray]:
        return {"marker_line": self.vertices.reshape(-1).astype(np.float32)}

    def info(self) -> dict:
        return {
            "erased_fraction": self.erased_fraction(),
            "pad_normal_force": float(self.normal_force),  # N, this step
            "peak_normal_force": float(self.peak_force),  # N, episode peak of the 30 Hz samples
            "marker_line": self.vertices.copy(),  # board frame, m
        }
