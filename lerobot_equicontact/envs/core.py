"""``EquiContactEnv``: the simulation core shared by every contact task.

Control stack (the paper's architecture, at its rates):

* env / policy step at 30 Hz: the action is a world-frame desired pose ``g_d``, 6 gains and the
  task's own columns (:mod:`.actions`);
* outer loop at 200 Hz: geometric admittance control (:mod:`lerobot_equicontact.control`) on the
  admittance state ``(g_a, V_a)`` driven by the measured wrist wrench (``controller="gac"``), or
  ``g_d`` itself (``controller="stiff"``, with a contact-force safety stop);
* inner loop at the physics rate (600 Hz): operational-space torque control tracking
  ``(g_a, V_a)`` (:mod:`.inner_control`) on the embodiment's joints (:mod:`.embodiments`).

What differs between tasks (scene parts, reset sampling, reference frame, success and failure,
extra observations and action columns, expert, prompts) is a :class:`~.tasks.base.Task` object,
``env.task_impl``, chosen by name (``task="insert"``, ``"pick"``, :mod:`.tasks`). The core holds no
branch on a task's name. See ``docs/env.md`` for frames, layouts, success and failure definitions.
"""

from __future__ import annotations

import math
import os
import warnings
from typing import Any

import gymnasium as gym
import numpy as np

from .. import geometry as geo
from ..control import GACParams, GainMode, GeometricAdmittanceController, gains_for
from ..errors import UserError
from ..reference.base import ReferenceProvider, SceneObservation
from ..reference.evaluation import reference_error
from . import scene as sc
from . import validation as v
from .actions import WORKSPACE_HIGH, WORKSPACE_LOW, ActionLayout, check_gains
from .presets import PRESETS, sample_platform_pose
from .tasks import DEFAULT_TASK, check_task_name, get_task_class

CONTROL_FPS = v.CONTROL_FPS  # datasets.schema.FPS, 30 Hz
GAC_RATE_HZ = 200
SUBSTEPS = round(1.0 / (CONTROL_FPS * sc.PHYSICS_DT))  # 20 physics steps per env step
GAC_EVERY = round(1.0 / (GAC_RATE_HZ * sc.PHYSICS_DT))  # GAC update every 3 physics steps

#: Virtual inertia of the admittance law in MuJoCo (8 kg, 1 kg m^2) and damping factor 6 (so
#: that ``K_d = 6 sqrt(K)`` gives a linear damping ratio ~1.06); lighter inertias chatter in
#: contact against MuJoCo's stiff contacts (shared notes: 2 kg chattered, >= 5 kg was stable).
SIM_GAC_PARAMS = GACParams(mass=np.array([8.0, 8.0, 8.0, 1.0, 1.0, 1.0]), damping_factor=6.0, dt=1.0 / GAC_RATE_HZ, max_twist=1.0)

GAIN_LOW = 10.0
GAIN_HIGH_LINEAR = 1.0e4
#: Success: the task's condition held this long (consecutive env steps).
SUCCESS_HOLD_S = 0.2
START_PENETRATION_TOL = 2e-4  # m; a reset whose robot/tool penetrates the board deeper than this raises
#: the stream of the background generator (``randomize_background``), next to the episode's seed
BACKGROUND_STREAM = 0xB6
BASE_RESET_OPTIONS = frozenset({"preset", "platform_pose", "start_pose"})


def max_stable_gain(mass: float, damping_factor: float, dt: float, margin: float = 0.9) -> float:
    """Largest stiffness ``K`` for which the discrete GAC law (semi-implicit Euler) is stable.

    Per axis, with ``a = dt K_d / M`` (``K_d = f sqrt(K)``) and ``b = dt^2 K / M``, the Jury
    conditions of ``V+ = V + dt/M (-K e - K_d V), e+ = e + dt V+`` are ``0 < a < 2`` and
    ``2a + b < 4``; we keep ``margin`` of that boundary.
    """
    lo, hi = 1.0, 1.0e7
    for _ in range(80):
        K = math.sqrt(lo * hi)
        a, b = dt * damping_factor * math.sqrt(K) / mass, dt * dt * K / mass
        if a < 2 * margin and 2 * a + b < 4 * margin:
            lo = K
        else:
            hi = K
    return lo


class EquiContactEnv(gym.Env):
    """A contact task with a torque-controlled Panda (``embodiment="arm"``) or a floating tool.

    Observations: ``agent_pos`` (9, world TCP pose ``[p, rot6d]``), ``wrench`` (6, TCP frame,
    gravity-compensated ``[f; m]``), ``reference_pose`` (9, the provider's estimate of the task's
    reference frame), the task's own keys (``pick``: ``gripper``), and ``pixels``
    ``{camera: (H, W, 3) uint8}`` when cameras are enabled.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_FPS}

    def __init__(
        self,
        embodiment: str = "arm",
        controller: str = "gac",
        action_type: str = "pose_gains",
        fixed_gains: Any = None,
        image_size: int = 128,
        cameras: tuple[str, ...] | list[str] = ("wrist_left", "wrist_right"),
        preset: str = "flat_in_dist",
        reference: str | ReferenceProvider = "ground_truth",
        peg_reference: str | ReferenceProvider | None = None,
        peg_shape: str = "square",
        clearance: float = 0.001,
        distractors: bool = False,
        lighting: str = "world",
        randomize_background: bool = False,
        platform_surface: bool = False,
        max_episode_steps: int = 300,
        render_mode: str | None = "rgb_array",
        render_size: int = 256,
        wrench_noise_std: float = 0.0,
        wrench_bias: Any = None,
        clip_actions: bool = False,
        safety_force_limit: float = 30.0,
        gac_params: GACParams | None = None,
        reference_noise: tuple[float, float] = (0.02, 8.0),
        task: str = DEFAULT_TASK,
        variant: str | None = None,
    ):
        if variant is not None:  # the old name of ``embodiment``
            warnings.warn("EquiContactEnv(variant=...) is deprecated; use embodiment=...", DeprecationWarning, stacklevel=2)
            embodiment = variant
        v.check_choice(embodiment, "embodiment", v.EMBODIMENTS)
        v.check_choice(controller, "controller", v.CONTROLLERS)
        v.check_choice(action_type, "action_type", v.ACTION_TYPES)
        check_task_name(task, "task")
        v.check_choice(preset, "preset", PRESETS)
        v.check_choice(peg_shape, "peg_shape", v.PEG_SHAPES)
        v.check_choice(lighting, "lighting", sc.LIGHTINGS)
        cameras = v.check_cameras(cameras, "cameras")
        image_size = v.check_int(image_size, "image_size", *v.IMAGE_SIZE_RANGE, unit="pixels")
        render_size = v.check_int(render_size, "render_size", *v.RENDER_SIZE_RANGE, unit="pixels")
        if render_mode is not None:
            v.check_choice(render_mode, "render_mode", v.RENDER_MODES)
        max_episode_steps = v.check_int(max_episode_steps, "max_episode_steps", 1, unit="steps")
        clearance = v.check_number(clearance, "clearance", low=0.0, low_inclusive=False, high=v.MAX_CLEARANCE,
                                   unit="m (total: hole width - peg width)")
        safety_force_limit = v.check_number(safety_force_limit, "safety_force_limit", low=0.0, low_inclusive=False,
                                            unit="N (contact force that stops the stiff controller)")
        reference_noise = v.check_reference_noise(reference_noise, "reference_noise")
        point_cloud = (reference.needs_point_cloud if isinstance(reference, ReferenceProvider)
                       else v.parse_reference(reference, "reference")[0] in v.POINT_CLOUD_REFERENCES)
        v.check_object_references(point_cloud, peg_reference, get_task_class(task), "reference", "peg_reference")
        os.environ.setdefault("MUJOCO_GL", "egl")
        import mujoco

        from .embodiments import make_embodiment
        from .inner_control import OperationalSpaceController, ToolContactForce, WristForceTorque
        from .sensors import Cameras

        self._mj = mujoco
        self.embodiment, self.controller, self.action_type = embodiment, controller, action_type
        self.cameras, self.image_size, self.render_mode = cameras, image_size, render_mode
        self.render_size = render_size
        self.preset, self.peg_shape, self.clearance = preset, peg_shape, clearance
        self.max_episode_steps = max_episode_steps
        self._max_episode_steps = self.max_episode_steps  # read by lerobot-eval through env.call
        self.wrench_bias = np.zeros(6) if wrench_bias is None else np.asarray(wrench_bias, dtype=np.float64)
        if self.wrench_bias.shape != (6,) or not np.all(np.isfinite(self.wrench_bias)):
            raise UserError(f"wrench_bias: expected 6 finite numbers [f (N); m (N m)], got {wrench_bias!r}.")
        self.wrench_noise_std = v.check_number(wrench_noise_std, "wrench_noise_std", unit="N, N m")
        self.clip_actions = bool(clip_actions)
        if not isinstance(randomize_background, bool):
            raise UserError(f"randomize_background: expected True or False, got {randomize_background!r}.")
        self.randomize_background = randomize_background
        if not isinstance(platform_surface, bool):
            raise UserError(f"platform_surface: expected True or False, got {platform_surface!r}.")
        self._background_rng = np.random.default_rng(BACKGROUND_STREAM)
        self.safety_force_limit = safety_force_limit

        task_cls = get_task_class(task)
        self.task = task  # the task's name; LeRobot reads the prompt from ``task_description``
        self.task_description = task_cls.prompts()[0]
        self.scene = sc.SceneSpec(embodiment=embodiment, peg_shape=peg_shape, clearance=self.clearance,
                                  distractors=bool(distractors), offscreen_size=max(640, self.render_size, self.image_size),
                                  lighting=lighting, platform_surface=platform_surface)
        self.model = sc.build_model(self.scene, parts=task_cls.add_to_scene)
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        self.task_impl = task_cls(self)

        self._tcp_in_flange = geo.make_pose(np.eye(3), np.array([0.0, 0.0, sc.TOOL_TCP_OFFSET]))
        self.robot = make_embodiment(embodiment, mujoco, self.model, self._tcp_in_flange)
        own = len(self.robot.dofs) < self.model.nv  # the task adds joints of its own (fingers, objects)
        self.osc = OperationalSpaceController(mujoco, self.model, "tcp", posture=self.robot.posture,
                                              dofs=self.robot.dofs if own else None,
                                              qpos_index=self.robot.qpos if own else None)
        self.ft = WristForceTorque(mujoco, self.model)
        self.tool_contact = ToolContactForce(mujoco, self.model, ignore_bodies=self.task_impl.contact_ignore_bodies())
        self.gac_params = gac_params or SIM_GAC_PARAMS
        self.gac = GeometricAdmittanceController(self.gac_params, validate=False)
        self._platform_body = int(self.model.body("platform").id)
        self._platform_mocap = int(self.model.body("platform").mocapid[0])
        self._distractor_mocap = [int(self.model.body(f"distractor{i}").mocapid[0])
                                  for i in range(self.scene.n_distractors)] if distractors else []
        self._distractor_half_height = []
        for mid in range(len(self._distractor_mocap)):
            gid = int(self.model.body_geomadr[self.model.body(f"distractor{mid}").id])
            t, size = int(self.model.geom_type[gid]), self.model.geom_size[gid]
            G = mujoco.mjtGeom
            half = {int(G.mjGEOM_BOX): size[2], int(G.mjGEOM_SPHERE): size[0], int(G.mjGEOM_CYLINDER): size[1],
                    int(G.mjGEOM_CAPSULE): size[0] + size[1]}[t]
            self._distractor_half_height.append(float(half))
        self._table_geom = int(self.model.geom("table").id)
        self._cameras = Cameras(mujoco, self.model)
        self._grasp_cache: np.ndarray | None = None

        # gains: bounds from the discrete stability of the admittance law
        M = np.diag(self.gac_params.mass_matrix())
        self.gain_high = np.array([
            min(GAIN_HIGH_LINEAR, max_stable_gain(M[i], self.gac_params.damping_factor, self.gac_params.dt))
            for i in range(6)
        ])
        self.gain_low = np.full(6, GAIN_LOW)
        self.fixed_gains = self._check_gains(gains_for(GainMode.HIGH) if fixed_gains is None else fixed_gains, "fixed_gains")

        self.reference_provider = self._make_reference(reference, reference_noise)
        self._object_providers = self._make_object_providers(task_cls, peg_reference)

        # spaces
        self.action_layout = ActionLayout(action_type, self.gain_low, self.gain_high, self.fixed_gains,
                                          task_cls.action_columns, task, self.clip_actions)
        self.action_space = self.action_layout.space()
        obs = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (9,), np.float32),
            "wrench": gym.spaces.Box(-np.inf, np.inf, (6,), np.float32),
            "reference_pose": gym.spaces.Box(-np.inf, np.inf, (9,), np.float32),
        }
        for key, dim in task_cls.observation_dims.items():
            obs[key] = gym.spaces.Box(-np.inf, np.inf, (dim,), np.float32)
        if cameras:
            obs["pixels"] = gym.spaces.Dict({
                c: gym.spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8) for c in cameras
            })
        self.observation_space = gym.spaces.Dict(obs)

        self.platform_pose = PRESETS[preset].platform_pose
        self.start_pose = np.eye(4)
        self.reference_pose = self.platform_pose.copy()
        self._g_adm = np.eye(4)
        self._V_adm = np.zeros(6)
        self._steps = 0
        self._success_count = 0
        self._instabilities = 0
        self._needs_reset = True
        self._reference_errors: list[tuple[float, float]] = []
        self._object_errors: list[tuple[str, float, float]] = []
        self._reset_stats()

    @property
    def variant(self) -> str:
        """Deprecated name of :attr:`embodiment`."""
        return self.embodiment

    # ------------------------------------------------------------------ configuration helpers
    def _make_reference(self, reference, noise) -> ReferenceProvider:
        from ..reference.ground_truth import GroundTruthReference, NoisyGroundTruthReference

        if isinstance(reference, ReferenceProvider):
            return reference
        kind, checkpoint = v.parse_reference(reference, "reference")
        if kind == "ground_truth":
            return GroundTruthReference()
        if kind == "noisy":
            return NoisyGroundTruthReference(position_noise=noise[0], rotation_noise_deg=noise[1])
        # Point-cloud estimators from the external depth cameras (the paper's Algorithm 1).
        if kind == "registration":
            from ..reference import RegistrationReference

            return RegistrationReference()
        from ..reference import DiffEDFReference

        return DiffEDFReference.from_pretrained(checkpoint, field="reference (--env.reference)")

    def _make_object_providers(self, task_cls, peg_reference) -> dict[str, ReferenceProvider]:
        """The point-cloud provider of each object the task's frame is estimated from
        (:attr:`Task.reference_objects`): ``reference`` for the platform, ``peg_reference`` for the peg."""
        if not self.reference_provider.needs_point_cloud:  # the pairing was checked before loading anything
            return {}
        providers = {"platform": self.reference_provider}
        if "peg" in task_cls.reference_objects:
            providers["peg"] = self._make_peg_reference(peg_reference)
        return providers

    @staticmethod
    def _make_peg_reference(peg_reference) -> ReferenceProvider:
        if isinstance(peg_reference, ReferenceProvider):
            return peg_reference
        checkpoint = v.check_peg_reference(peg_reference, "peg_reference")
        from ..reference import DiffEDFReference

        return DiffEDFReference.from_pretrained(checkpoint, field="peg_reference (--env.peg_reference)")

    def _check_gains(self, gains, name="action gains") -> np.ndarray:
        return check_gains(gains, self.gain_low, self.gain_high, name)

    def parse_action(self, action) -> tuple[np.ndarray, np.ndarray]:
        """Validate an action and return ``(g_d (4x4), gains (6,))``; raises ``ValueError``
        (the task's own columns are validated too; :meth:`parse_full_action` returns them)."""
        return self.parse_full_action(action)[:2]

    def parse_full_action(self, action) -> tuple[np.ndarray, np.ndarray, Any]:
        """``(g_d, gains, the task's parsed columns)`` (``None`` when the task has none)."""
        return self.action_layout.parse(action, self.task_impl.parse_action_columns)

    # ------------------------------------------------------------------ state access
    def ee_pose(self) -> np.ndarray:
        """World pose of the TCP (peg tip) frame."""
        return self.osc.site_pose(self.data)

    def ee_pose_in_platform(self) -> np.ndarray:
        with geo.checks_disabled():
            return geo.se3_inverse(self.platform_pose) @ self.ee_pose()

    ee_pose_in_hole = ee_pose_in_platform  # the platform frame is the hole frame

    def tip_in_platform(self) -> tuple[float, float]:
        """``(depth along the platform's z, lateral distance)`` of the TCP in the platform frame."""
        p = self.ee_pose_in_platform()[:3, 3]
        return float(p[2]), float(np.hypot(p[0], p[1]))

    def external_wrench(self) -> np.ndarray:
        return self.ft.external_wrench_tcp(self.data)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        # keys starting with "lerobot_" are LeRobot's own markers (e.g. "lerobot_new_rollout")
        allowed = BASE_RESET_OPTIONS | self.task_impl.reset_options
        unknown = {k for k in options if not str(k).startswith("lerobot_")} - allowed
        if unknown:
            raise UserError(f"reset options: unknown keys {sorted(unknown)}; use {', '.join(repr(k) for k in sorted(allowed))}.")
        mj, m, d = self._mj, self.model, self.data
        preset = options.get("preset", self.preset)
        random_platform = False
        if "platform_pose" in options:
            platform = v.check_single_pose(options["platform_pose"], "options['platform_pose']")
        elif preset == "random":
            random_platform = True
            platform = sample_platform_pose(self.np_random)
        else:
            v.check_choice(preset, "options['preset']", [*PRESETS, "random"])
            platform = PRESETS[preset].platform_pose
        if "start_pose" in options:
            start = v.check_single_pose(options["start_pose"], "options['start_pose']")
        else:
            start = self.task_impl.sample_start(self.np_random)
        self.task_impl.sample(options, self.np_random)

        mj.mj_resetData(m, d)
        for attempt in range(60 if random_platform else 1):
            try:
                self._place(platform, start)
                break
            except ValueError:
                if not random_platform or attempt == 59:
                    raise
                platform = sample_platform_pose(self.np_random)
        self.task_impl.place()
        mj.mj_forward(m, d)
        self._check_clear_of_platform()
        # start in equilibrium: apply the holding torques before the first sensor reading,
        # otherwise the F/T sees the tool in free fall (a fake wrench along gravity)
        self.robot.apply_torques(d, self.osc.torques(d, self.ee_pose(), np.zeros(6)))
        mj.mj_forward(m, d)
        self._g_adm = self.ee_pose()
        self._V_adm = np.zeros(6)
        self.gac.reset()
        self._instabilities = self._instability_count()
        self._steps = 0
        self._success_count = 0
        self._needs_reset = False
        self._reset_stats()

        self._reference_errors, self._object_errors = [], []
        self._estimate_reference()
        if self.randomize_background:
            self._draw_background(seed)
        return self._get_obs(), self._info(None)

    def _draw_background(self, seed: int | None) -> None:
        """The table's colour (what the wrist cameras see around the board): uniform in RGB [0, 1]^3,
        scaled by a brightness uniform in [0, 1] (so dark tables, like the black beyond an upside-down
        board, are as common as light ones).

        Drawn from a generator of its own, seeded by the episode's seed, so that the episode's task
        instance (start pose, task state, noise) is that of the same seed without the randomization.
        Used for demonstrations (``collect --randomize-background``): a policy trained on one table
        colour keys on it, and off the training pose the cameras see other things there (the dark
        background beyond a vertical or upside-down board; docs/env.md "Background")."""
        if seed is not None:
            self._background_rng = np.random.default_rng([int(seed), BACKGROUND_STREAM])
        rgb = self._background_rng.uniform(0.0, 1.0, 3) * self._background_rng.uniform(0.0, 1.0)
        self.model.geom_rgba[self._table_geom, :3] = rgb

    def _estimate_reference(self) -> None:
        """Ask the provider for the task's reference frame (at reset, and again when a chained
        task's next stage has a new one, :meth:`Task.reference_changed`); a fresh draw each time.

        A privileged provider (ground truth, noisy) gets the true :meth:`Task.reference_target`; with
        point-cloud providers the task composes its frame from its objects' estimates
        (:meth:`Task.estimate_reference`, each by :meth:`estimate_object`)."""
        if self.reference_provider.needs_point_cloud:
            pose = self.task_impl.estimate_reference(self.estimate_object)
        else:
            self.reference_provider.reset(int(self.np_random.integers(2**31)))
            scene = SceneObservation(true_pose=self.task_impl.reference_target().copy(), nominal_pose=self.ee_pose(),
                                     grasp_points=self.grasp_points())
            pose = self.reference_provider.estimate(scene).pose
        self.reference_pose = np.asarray(pose, dtype=np.float64)
        self._reference_errors.append(reference_error(self.reference_pose, self.task_impl.reference_target()))

    def estimate_object(self, obj: str) -> np.ndarray:
        """World pose of the scene object ``obj`` (``"platform"``: the hole frame; ``"peg"``: the free
        peg's grasp frame) estimated by its point-cloud provider from the external depth cameras'
        cloud segmented to the object's body (:meth:`Task.object_body`); a fresh seed each call.

        The prior that resolves the estimators' symmetries (the square hole's and peg's 4-fold yaw,
        a board seen upside down) is what a deployed robot has: its own TCP pose (the task's frames
        are within ~10 deg of it at every start pose)."""
        provider = self._object_providers[obj]
        provider.reset(int(self.np_random.integers(2**31)))
        points, colors = self.point_cloud(body=self.task_impl.object_body(obj))
        scene = SceneObservation(points=points, colors=colors, nominal_pose=self.ee_pose(), grasp_points=self.grasp_points())
        pose = np.asarray(provider.estimate(scene).pose, dtype=np.float64)
        self._object_errors.append((obj, *reference_error(pose, self.task_impl.object_pose(obj))))
        return pose

    def _reset_stats(self) -> None:
        self._max_depth = -np.inf
        self._max_force = 0.0
        self._max_penetration = 0.0

    def _place(self, platform: np.ndarray, start: np.ndarray) -> None:
        """Move the platform (mocap) and put the robot at ``platform @ start``; raise if unreachable."""
        d = self.data
        d.mocap_pos[self._platform_mocap] = platform[:3, 3]
        d.mocap_quat[self._platform_mocap] = geo.matrix_to_quat_wxyz(platform[:3, :3])
        for k, mid in enumerate(self._distractor_mocap):
            ang = self.np_random.uniform(0, 2 * np.pi)
            rad = self.np_random.uniform(0.13, 0.25)
            # standing on the plane of the board's underside (the table for flat presets), upright
            local = geo.make_pose(geo.rot_x(np.pi) @ geo.rot_z(self.np_random.uniform(0, 2 * np.pi)),
                                  np.array([rad * np.cos(ang), rad * np.sin(ang), sc.BOARD_THICKNESS - self._distractor_half_height[k]]))
            gw = platform @ local
            d.mocap_pos[mid] = gw[:3, 3]
            d.mocap_quat[mid] = geo.matrix_to_quat_wxyz(gw[:3, :3])
        g0 = self.task_impl.start_frame(platform) @ start
        if np.any(g0[:3, 3] < WORKSPACE_LOW) or np.any(g0[:3, 3] > WORKSPACE_HIGH):
            raise UserError(f"start pose at {g0[:3, 3].round(3).tolist()} m is outside the workspace box; move the platform.")
        self.robot.place(d, self._scratch, g0, self.task_impl.reachability_poses(platform), self.osc)
        if not self.task_impl.inertia_shaping:
            self.osc.task_inertia_inv = None
        d.qvel[:] = 0.0
        self.platform_pose = platform.copy()
        self.start_pose = start.copy()

    def _check_clear_of_platform(self) -> None:
        """Raise unless the robot/tool (and the task's placed objects) start clear of the board:
        MuJoCo's contacts just after placing, a penetration above ``START_PENETRATION_TOL``
        means the start pose intersects it (the first step would then push it out with hundreds
        of newtons, possibly into the hole)."""
        m, d = self.model, self.data
        platform = self._platform_body
        static = {0} | set(np.flatnonzero(m.body_mocapid >= 0).tolist())  # world, platform, distractors
        placed = set(self.task_impl.placed_bodies())
        worst, pair, task_hit = 0.0, None, False
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if (b1 == platform) == (b2 == platform):
                continue  # not a contact with the board
            other = b2 if b1 == platform else b1
            if other in static or -c.dist <= max(worst, START_PENETRATION_TOL):
                continue
            worst, pair, task_hit = float(-c.dist), (c.geom1, c.geom2), other in placed
        if pair is None:
            return
        names = " / ".join(m.geom(g).name or f"geom {g}" for g in pair)
        if task_hit:
            raise UserError(self.task_impl.placement_error(worst, names))
        p = self.start_pose[:3, 3] * 1000
        raise UserError(
            f"options['start_pose']: the tool starts {worst * 1000:.1f} mm inside the board ({names}; start at "
            f"[{p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}] mm in the hole frame); start above the board (hole frame z < 0, "
            "e.g. the presets' -30..-60 mm) or aligned inside the hole."
        )

    # ------------------------------------------------------------------ step
    def step(self, action):
        if self._needs_reset:
            raise RuntimeError(f"{type(self).__name__}.step called before reset() (or after the episode ended).")
        g_d, gains, extra = self.parse_full_action(action)
        mj, m, d = self._mj, self.model, self.data
        if extra is not None:
            self.task_impl.apply_action(extra)
        safety = False
        twist_w = np.zeros(6)
        g_cmd = g_d
        for k in range(SUBSTEPS):
            if k % GAC_EVERY == 0:
                F = self.ft.external_wrench_tcp(d)
                self._max_force = max(self._max_force, float(np.linalg.norm(F[:3])))
                if d.ncon:
                    self._max_penetration = max(self._max_penetration, float(-d.contact.dist[: d.ncon].min()))
                if self.controller == "gac":
                    with geo.checks_disabled():
                        # wrench measured at the actual TCP, expressed at the admittance frame
                        F_a = geo.act_on_wrench(geo.se3_inverse(self._g_adm) @ self.ee_pose(), F)
                        self._g_adm = self.gac.step(self._g_adm, self._V_adm, F_a, g_d, gains)
                    self._V_adm = self.gac.last_twist
                    R = self._g_adm[:3, :3]
                    twist_w = np.concatenate([R @ self._V_adm[:3], R @ self._V_adm[3:]])
                    g_cmd = self._g_adm
                elif np.linalg.norm(self.tool_contact(d)) > self.safety_force_limit:
                    safety = True
                    break
            # two-phase step: positions/velocities (and qfrc_bias) are fresh when the torques
            # are computed, so gravity compensation does not lag one step behind
            mj.mj_step1(m, d)
            self.robot.apply_torques(d, self.osc.torques(d, g_cmd, twist_w))
            mj.mj_step2(m, d)
        mj.mj_forward(m, d)
        if self.controller == "stiff":
            self._g_adm = g_d  # reported as info["commanded_pose"]
        self._steps += 1
        # MuJoCo silently resets the state when it diverges (bad qpos/qvel/qacc): end the episode
        unstable = self._instability_count() > self._instabilities

        depth, lateral = self.tip_in_platform()
        self._max_depth = max(self._max_depth, depth)
        holds = self.task_impl.success_condition()
        if self.task_impl.reference_changed():
            self._estimate_reference()
        self._success_count = self._success_count + 1 if holds else 0
        success = self._success_count >= math.ceil(SUCCESS_HOLD_S * CONTROL_FPS)
        limit = self.max_episode_steps
        if self.spec is not None and self.spec.max_episode_steps:
            limit = int(self.spec.max_episode_steps)
        if unstable:
            success = False
        failed = None if (success or safety or unstable) else self.task_impl.failure()
        truncated = (not success) and (not safety) and (not unstable) and (failed is None) and self._steps >= limit
        terminated = bool(success or safety or unstable or failed)
        reason = None
        if unstable:
            reason = "unstable"
        elif safety:
            reason = "safety_stop"
        elif failed:
            reason = failed
        elif truncated:
            reason = self.task_impl.truncation_reason()
        if terminated or truncated:
            self._needs_reset = True
        reward = 0.0 if unstable else self.task_impl.reward(success)
        return self._get_obs(), reward, terminated, bool(truncated), self._info(reason, success, depth, lateral)

    def _instability_count(self) -> int:
        W = self._mj.mjtWarning
        return sum(int(self.data.warning[w].number) for w in (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC))

    # ------------------------------------------------------------------ observation
    def _get_obs(self) -> dict:
        with geo.checks_disabled():
            agent_pos = geo.pose_to_pos_rot6d(self.ee_pose())
            ref = geo.pose_to_pos_rot6d(self.reference_pose)
        wrench = self.external_wrench() + self.wrench_bias  # observation only; the GAC loop uses the true signal
        if self.wrench_noise_std > 0:
            wrench = wrench + self.np_random.normal(0.0, self.wrench_noise_std, 6)
        obs = {"agent_pos": agent_pos.astype(np.float32), "wrench": wrench.astype(np.float32),
               "reference_pose": ref.astype(np.float32)}
        obs.update(self.task_impl.observation())
        if self.cameras:
            obs["pixels"] = {c: self._cameras.rgb(self.data, c, self.image_size) for c in self.cameras}
        return obs

    def _info(self, reason, success=False, depth=None, lateral=None) -> dict:
        if depth is None:
            depth, lateral = self.tip_in_platform()
        info = {
            "is_success": bool(success),
            "failure_reason": reason,
            "platform_pose": self.platform_pose.copy(),
            "start_pose": self.start_pose.copy(),
            "ee_pose": self.ee_pose(),
            "tip_depth": depth,
            "tip_lateral_error": lateral,
            "max_force": self._max_force,  # episode peak |f| (200 Hz samples), N
            "max_penetration": self._max_penetration,  # episode peak contact penetration, m
            "commanded_pose": self._g_adm.copy(),
            # (mm, deg) of each reference estimate of the episode against the true frame (up to the 4-fold yaw)
            "reference_errors": [tuple(e) for e in self._reference_errors],
            # (object, mm, deg) of each point-cloud object estimate (Task.estimate_reference's inputs)
            "object_errors": [tuple(e) for e in self._object_errors],
        }
        info.update(self.task_impl.info())
        return info

    # ------------------------------------------------------------------ rendering and perception
    def render(self):
        if self.render_mode is None:
            return None
        return self._cameras.rgb(self.data, sc.RENDER_CAMERA, self.render_size)

    def point_cloud(self, segment: bool = True, size: int = 128, cameras=sc.EXTERNAL_CAMERAS, body: int | None = None):
        """World-frame points ``(N, 3)`` and colours ``(N, 3)`` in [0, 1] from the external depth
        cameras (:meth:`.sensors.Cameras.point_cloud`). ``segment=True`` keeps only the pixels of
        ``body`` (default the platform: board, hole, tape)."""
        keep = (self._platform_body if body is None else int(body)) if segment else None
        return self._cameras.point_cloud(self.data, cameras, size, keep)

    def grasp_points(self, n: int = 512) -> np.ndarray:
        """Points ``(n, 3)`` on the surfaces of the held tool (peg, fingers, hand) in the TCP frame:
        Diff-EDF's ``O^grasp``. Deterministic (area-weighted, fixed seed); cached."""
        from .sensors import body_surface_points

        if self._grasp_cache is None or len(self._grasp_cache) != n:
            flange_pts = body_surface_points(self._mj, self.model, self.model.body("tool").id, n)
            self._grasp_cache = geo.transform_points(geo.se3_inverse(self._tcp_in_flange), flange_pts)
        return self._grasp_cache.copy()

    def close(self):
        self._cameras.close()
