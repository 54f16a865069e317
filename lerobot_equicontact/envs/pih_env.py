"""``PegInHoleEnv``: the simulated counterpart of the paper's peg-in-hole setup.

Control stack (the paper's architecture, at its rates):

* env / policy step at 30 Hz: the action is a world-frame desired pose ``g_d`` and 6 gains;
* outer loop at 200 Hz: geometric admittance control (:mod:`lerobot_equicontact.control`) on the
  admittance state ``(g_a, V_a)`` driven by the measured wrist wrench (``controller="gac"``), or
  ``g_d`` itself (``controller="stiff"``, with a contact-force safety stop);
* inner loop at the physics rate (600 Hz): operational-space torque control tracking
  ``(g_a, V_a)`` (:mod:`.inner_control`).

See ``docs/env.md`` for frames, observation/action layouts, success and failure definitions.
"""

from __future__ import annotations

import math
import os
from typing import Any

import gymnasium as gym
import numpy as np

from .. import geometry as geo
from ..control import GACParams, GainMode, GeometricAdmittanceController, gains_for
from ..prompts import PIH_PICK_PROMPTS, PIH_PLACE_PROMPTS
from ..errors import UserError
from ..reference.base import ReferenceProvider, SceneObservation
from . import scene as sc
from . import validation as v
from .presets import PRESETS, sample_platform_pose, sample_start_pose

CONTROL_FPS = v.CONTROL_FPS  # datasets.schema.FPS, 30 Hz
GAC_RATE_HZ = 200
SUBSTEPS = round(1.0 / (CONTROL_FPS * sc.PHYSICS_DT))  # 20 physics steps per env step
GAC_EVERY = round(1.0 / (GAC_RATE_HZ * sc.PHYSICS_DT))  # GAC update every 3 physics steps

#: Virtual inertia of the admittance law in MuJoCo (8 kg, 1 kg m^2) and damping factor 6 (so
#: that ``K_d = 6 sqrt(K)`` gives a linear damping ratio ~1.06); lighter inertias chatter in
#: contact against MuJoCo's stiff contacts (shared notes: 2 kg chattered, >= 5 kg was stable).
SIM_GAC_PARAMS = GACParams(mass=np.array([8.0, 8.0, 8.0, 1.0, 1.0, 1.0]), damping_factor=6.0, dt=1.0 / GAC_RATE_HZ, max_twist=1.0)

#: World workspace accepted for commanded positions (metres); the Panda base is at the origin.
WORKSPACE_LOW = np.array([-1.0, -1.0, -0.3])
WORKSPACE_HIGH = np.array([1.2, 1.0, 1.4])
GAIN_LOW = 10.0
GAIN_HIGH_LINEAR = 1.0e4
SUCCESS_DEPTH_FRACTION = 0.8
SUCCESS_HOLD_S = 0.2
ENTERED_DEPTH = 0.002  # the tip counts as "in the hole" below this depth (jam vs timeout)
START_PENETRATION_TOL = 2e-4  # m; a reset whose robot/tool penetrates the board deeper than this raises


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


class PegInHoleEnv(gym.Env):
    """Peg-in-hole with a torque-controlled Panda (``variant="arm"``) or a floating tool.

    Observations: ``agent_pos`` (9, world TCP pose ``[p, rot6d]``), ``wrench`` (6, TCP frame,
    gravity-compensated ``[f; m]``), ``reference_pose`` (9, provider's hole frame), and
    ``pixels`` ``{camera: (H, W, 3) uint8}`` when cameras are enabled.

    ``task="pick"`` (:mod:`.pick`): a free peg stands on the board, the fingers are actuated, the
    action gets a 16th number (gripper command in [0, 1]), ``reference_pose`` is the peg's grasp
    frame, the observation adds ``gripper`` (1, finger opening in m) and success is lifting the
    held peg 5 cm above the board.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": CONTROL_FPS}

    def __init__(
        self,
        variant: str = "arm",
        controller: str = "gac",
        action_type: str = "pose_gains",
        fixed_gains: Any = None,
        image_size: int = 128,
        cameras: tuple[str, ...] | list[str] = ("wrist_left", "wrist_right"),
        preset: str = "flat_in_dist",
        reference: str | ReferenceProvider = "ground_truth",
        peg_shape: str = "square",
        clearance: float = 0.001,
        distractors: bool = False,
        max_episode_steps: int = 300,
        render_mode: str | None = "rgb_array",
        render_size: int = 256,
        wrench_noise_std: float = 0.0,
        wrench_bias: Any = None,
        clip_actions: bool = False,
        safety_force_limit: float = 30.0,
        gac_params: GACParams | None = None,
        reference_noise: tuple[float, float] = (0.02, 8.0),
        task: str = "insert",
    ):
        v.check_choice(variant, "variant", v.VARIANTS)
        v.check_choice(controller, "controller", v.CONTROLLERS)
        v.check_choice(action_type, "action_type", v.ACTION_TYPES)
        v.check_choice(task, "task", v.TASKS)
        v.check_choice(preset, "preset", PRESETS)
        v.check_choice(peg_shape, "peg_shape", v.PEG_SHAPES)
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
        if not isinstance(reference, ReferenceProvider):
            v.check_reference_for_task(reference, task, "reference")
        os.environ.setdefault("MUJOCO_GL", "egl")
        import mujoco

        self._mj = mujoco
        self.variant, self.controller, self.action_type = variant, controller, action_type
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
        self.safety_force_limit = safety_force_limit
        self.task_description = PIH_PLACE_PROMPTS[0] if task == "insert" else PIH_PICK_PROMPTS[0]
        self.task = "peg_in_hole" if task == "insert" else "peg_pick"
        self.pih_task = task

        self.spec_scene = sc.SceneSpec(variant=variant, peg_shape=peg_shape, clearance=self.clearance,
                                       distractors=bool(distractors), offscreen_size=max(640, self.render_size, self.image_size),
                                       task=task)
        self.model = mujoco.MjModel.from_xml_string(sc.build_mjcf(self.spec_scene))
        self.data = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)

        from .inner_control import OperationalSpaceController, ToolContactForce, WristForceTorque

        self.pick = None
        if task == "pick":
            from .pick import PickState

            self.pick = PickState(self.model)
            self.osc = OperationalSpaceController(mujoco, self.model, "tcp", posture=(variant == "arm"),
                                                  dofs=self.pick.robot_dofs, qpos_index=self.pick.robot_qpos)
        else:
            self.osc = OperationalSpaceController(mujoco, self.model, "tcp", posture=(variant == "arm"))
        self.ft = WristForceTorque(mujoco, self.model)
        self.tool_contact = ToolContactForce(mujoco, self.model, ignore_bodies=(self.pick.peg_body,) if self.pick else ())
        self.gac_params = gac_params or SIM_GAC_PARAMS
        self.gac = GeometricAdmittanceController(self.gac_params, validate=False)
        self._tcp_id = self.model.site("tcp").id
        self._platform_mocap = int(self.model.body("platform").mocapid[0])
        self._distractor_mocap = [int(self.model.body(f"distractor{i}").mocapid[0])
                                  for i in range(self.spec_scene.n_distractors)] if distractors else []
        self._distractor_half_height = []
        for mid in range(len(self._distractor_mocap)):
            gid = int(self.model.body_geomadr[self.model.body(f"distractor{mid}").id])
            t, size = int(self.model.geom_type[gid]), self.model.geom_size[gid]
            G = mujoco.mjtGeom
            half = {int(G.mjGEOM_BOX): size[2], int(G.mjGEOM_SPHERE): size[0], int(G.mjGEOM_CYLINDER): size[1],
                    int(G.mjGEOM_CAPSULE): size[0] + size[1]}[t]
            self._distractor_half_height.append(float(half))
        self._tcp_in_flange = geo.make_pose(np.eye(3), np.array([0.0, 0.0, sc.TOOL_TCP_OFFSET]))

        # gains: bounds from the discrete stability of the admittance law
        M = np.diag(self.gac_params.mass_matrix())
        self.gain_high = np.array([
            min(GAIN_HIGH_LINEAR, max_stable_gain(M[i], self.gac_params.damping_factor, self.gac_params.dt))
            for i in range(6)
        ])
        self.gain_low = np.full(6, GAIN_LOW)
        self.fixed_gains = self._check_gains(gains_for(GainMode.HIGH) if fixed_gains is None else fixed_gains, "fixed_gains")

        self.reference_provider = self._make_reference(reference, reference_noise)
        if self.pick is not None and self.reference_provider.needs_point_cloud:
            raise UserError(f"reference: task='pick' needs a provider of the peg's grasp frame ('ground_truth' or "
                            f"'noisy'); {type(self.reference_provider).__name__} estimates the platform from point clouds.")

        # spaces
        pose_low = np.concatenate([WORKSPACE_LOW, -np.ones(6)]).astype(np.float32)
        pose_high = np.concatenate([WORKSPACE_HIGH, np.ones(6)]).astype(np.float32)
        if action_type == "pose_gains":
            act_low, act_high = np.concatenate([pose_low, self.gain_low]), np.concatenate([pose_high, self.gain_high])
        else:
            act_low, act_high = pose_low, pose_high
        if self.pick is not None:  # + gripper command in [0, 1]
            act_low, act_high = np.append(act_low, 0.0), np.append(act_high, 1.0)
        self.action_space = gym.spaces.Box(act_low.astype(np.float32), act_high.astype(np.float32), dtype=np.float32)
        obs = {
            "agent_pos": gym.spaces.Box(-np.inf, np.inf, (9,), np.float32),
            "wrench": gym.spaces.Box(-np.inf, np.inf, (6,), np.float32),
            "reference_pose": gym.spaces.Box(-np.inf, np.inf, (9,), np.float32),
        }
        if self.pick is not None:
            obs["gripper"] = gym.spaces.Box(-np.inf, np.inf, (1,), np.float32)
        if cameras:
            obs["pixels"] = gym.spaces.Dict({
                c: gym.spaces.Box(0, 255, (self.image_size, self.image_size, 3), np.uint8) for c in cameras
            })
        self.observation_space = gym.spaces.Dict(obs)

        self._renderers: dict[tuple, Any] = {}
        self.platform_pose = PRESETS[preset].platform_pose
        self.start_pose = np.eye(4)
        self.reference_pose = self.platform_pose.copy()
        self._g_adm = np.eye(4)
        self._V_adm = np.zeros(6)
        self._steps = 0
        self._success_count = 0
        self._instabilities = 0
        self._needs_reset = True
        self._gripper_cmd = 0.0
        self.peg_start_pose = np.eye(4)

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

    def _check_gains(self, gains, name="action gains") -> np.ndarray:
        g = np.asarray(gains, dtype=np.float64)
        if g.shape != (6,):
            raise UserError(f"{name}: expected 6 gains (Kp xyz N/m, KR xyz N m/rad), got shape {g.shape}.")
        if not np.all(np.isfinite(g)):
            raise UserError(f"{name}: contains NaN or Inf: {g}.")
        bad = (g < self.gain_low) | (g > self.gain_high)
        if np.any(bad):
            i = int(np.argmax(bad))
            raise UserError(
                f"{name}: gain {i} = {g[i]:g} is outside [{self.gain_low[i]:g}, {self.gain_high[i]:.4g}] "
                "(upper bound: stability of the 200 Hz admittance law with the env's virtual inertia). "
                "Gains are linear stiffnesses; decode log10 gains with control.decode_gains first."
            )
        return g

    def parse_action(self, action) -> tuple[np.ndarray, np.ndarray]:
        """Validate an action and return ``(g_d (4x4), gains (6,))``; raises ``ValueError``.
        (``task="pick"``: the gripper command is validated too; :meth:`parse_pick_action` returns it.)"""
        return self.parse_pick_action(action)[:2]

    def parse_pick_action(self, action) -> tuple[np.ndarray, np.ndarray, float | None]:
        """``(g_d, gains, gripper command)``; the command is ``None`` for ``task="insert"``."""
        a = np.array(action, dtype=np.float64)  # a copy: never modify the caller's array
        n = 15 if self.action_type == "pose_gains" else 9
        grip = None
        if self.pick is not None:
            from .pick import check_gripper_command

            if a.shape != (n + 1,):
                layout = "[p(3), rot6d(6), gains(6), gripper(1)]" if n == 15 else "[p(3), rot6d(6), gripper(1)]"
                raise ValueError(f"action: expected shape ({n + 1},) = {layout} for task='pick', "
                                 f"action_type={self.action_type!r}, got {a.shape}.")
            g = a[-1]
            if self.clip_actions and np.isfinite(g):
                g = float(np.clip(g, 0.0, 1.0))
            grip = check_gripper_command(g, f"action[{n}] (gripper command)")
            a = a[:n]
        if a.shape != (n,):
            layout = "[p(3), rot6d(6), gains(6)]" if n == 15 else "[p(3), rot6d(6)]"
            raise ValueError(f"action: expected shape ({n},) = {layout} for action_type={self.action_type!r}, got {a.shape}.")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action: contains NaN or Inf at indices {np.flatnonzero(~np.isfinite(a)).tolist()}.")
        if self.clip_actions:  # opt-in: tolerate a learned policy's overshoot (NaN/degenerate still raise)
            a[:3] = np.clip(a[:3], WORKSPACE_LOW, WORKSPACE_HIGH)
            if n == 15:
                a[9:] = np.clip(a[9:], self.gain_low, self.gain_high)
        p = a[:3]
        if np.any(p < WORKSPACE_LOW) or np.any(p > WORKSPACE_HIGH):
            raise ValueError(f"action position {p.round(3).tolist()} m is outside the workspace box {WORKSPACE_LOW.tolist()}..{WORKSPACE_HIGH.tolist()} (world frame).")
        c1, c2 = a[3:6], a[6:9]
        n1, n2 = np.linalg.norm(c1), np.linalg.norm(c2)
        if n1 < 1e-3 or n2 < 1e-3 or abs(c1 @ c2) / (n1 * n2) > 0.99:
            raise ValueError("action rot6d: the two columns are (near) zero or (near) parallel, so no rotation is "
                             f"defined (got {a[3:9].round(4).tolist()}); send the first two columns of R.")
        with geo.checks_disabled():
            g_d = geo.make_pose(geo.rot6d_to_matrix(a[3:9]), p)
        gains = self._check_gains(a[9:]) if n == 15 else self.fixed_gains
        return g_d, gains, grip

    # ------------------------------------------------------------------ state access
    def ee_pose(self) -> np.ndarray:
        """World pose of the TCP (peg tip) frame."""
        return self.osc.site_pose(self.data)

    def ee_pose_in_hole(self) -> np.ndarray:
        with geo.checks_disabled():
            return geo.se3_inverse(self.platform_pose) @ self.ee_pose()

    def external_wrench(self) -> np.ndarray:
        return self.ft.external_wrench_tcp(self.data)

    # ------------------------------------------------------------------ reset
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        # keys starting with "lerobot_" are LeRobot's own markers (e.g. "lerobot_new_rollout")
        allowed = {"preset", "platform_pose", "start_pose"} | ({"peg_pose"} if self.pick is not None else set())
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
        elif self.pick is not None:
            from .pick import sample_pick_start_pose

            start = sample_pick_start_pose(self.np_random)
        else:
            start = sample_start_pose(self.np_random)
        if self.pick is not None:
            from .pick import sample_peg_pose

            if "peg_pose" in options:
                peg_local = v.check_single_pose(options["peg_pose"], "options['peg_pose']")
            else:
                peg_local = sample_peg_pose(self.np_random)

        mj.mj_resetData(m, d)
        for attempt in range(60 if random_platform else 1):
            try:
                self._place(platform, start)
                break
            except ValueError:
                if not random_platform or attempt == 59:
                    raise
                platform = sample_platform_pose(self.np_random)
        if self.pick is not None:
            self._place_pick(peg_local)
        mj.mj_forward(m, d)
        self._check_clear_of_platform()
        # start in equilibrium: apply the holding torques before the first sensor reading,
        # otherwise the F/T sees the tool in free fall (a fake wrench along gravity)
        self._apply_torques(self.osc.torques(d, self.ee_pose(), np.zeros(6)))
        mj.mj_forward(m, d)
        self._g_adm = self.ee_pose()
        self._V_adm = np.zeros(6)
        self.gac.reset()
        self._instabilities = self._instability_count()
        self._steps = 0
        self._success_count = 0
        self._needs_reset = False
        self._max_depth = -np.inf
        self._max_force = 0.0
        self._max_penetration = 0.0

        self.reference_provider.reset(int(self.np_random.integers(2**31)))
        target = self.platform_pose if self.pick is None else self.peg_start_pose  # pick: the peg's grasp frame
        scene = SceneObservation(true_pose=target.copy(), nominal_pose=target.copy(),
                                 grasp_points=self.grasp_points())
        if self.reference_provider.needs_point_cloud:
            scene.points, scene.colors = self.point_cloud(segment=True)
        self.reference_pose = np.asarray(self.reference_provider.estimate(scene).pose, dtype=np.float64)
        return self._get_obs(), self._info(None)

    def _place(self, platform: np.ndarray, start: np.ndarray) -> None:
        """Move the platform (mocap) and put the robot at ``platform @ start``; raise if unreachable."""
        mj, m, d = self._mj, self.model, self.data
        q = geo.matrix_to_quat(platform[:3, :3])
        d.mocap_pos[self._platform_mocap] = platform[:3, 3]
        d.mocap_quat[self._platform_mocap] = [q[3], q[0], q[1], q[2]]
        for k, mid in enumerate(self._distractor_mocap):
            ang = self.np_random.uniform(0, 2 * np.pi)
            rad = self.np_random.uniform(0.13, 0.25)
            # standing on the plane of the board's underside (the table for flat presets), upright
            local = geo.make_pose(geo.rot_x(np.pi) @ geo.rot_z(self.np_random.uniform(0, 2 * np.pi)),
                                  np.array([rad * np.cos(ang), rad * np.sin(ang), sc.BOARD_THICKNESS - self._distractor_half_height[k]]))
            gw = platform @ local
            qd = geo.matrix_to_quat(gw[:3, :3])
            d.mocap_pos[mid] = gw[:3, 3]
            d.mocap_quat[mid] = [qd[3], qd[0], qd[1], qd[2]]
        g0 = platform @ start
        if np.any(g0[:3, 3] < WORKSPACE_LOW) or np.any(g0[:3, 3] > WORKSPACE_HIGH):
            raise UserError(f"start pose at {g0[:3, 3].round(3).tolist()} m is outside the workspace box; move the platform.")
        if self.variant == "floating":
            with geo.checks_disabled():
                flange = g0 @ geo.se3_inverse(self._tcp_in_flange)
            qf = geo.matrix_to_quat(flange[:3, :3])
            d.qpos[:3] = flange[:3, 3]
            d.qpos[3:7] = [qf[3], qf[0], qf[1], qf[2]]
        else:
            from .ik import solve_ik

            rng = np.random.default_rng(0)  # fixed seeds: the IK solution must not depend on the episode RNG
            seeds = [sc.PANDA_HOME] + [rng.uniform(sc.PANDA_Q_MIN, sc.PANDA_Q_MAX) for _ in range(10)]
            q_start, info = solve_ik(mj, m, self._scratch, self._tcp_id, g0, seeds, sc.PANDA_Q_MIN, sc.PANDA_Q_MAX)
            if q_start is None:
                raise UserError(
                    f"start pose unreachable by the Panda (best IK residual {info['pos_err'] * 1000:.1f} mm, "
                    f"{np.rad2deg(info['rot_err']):.1f} deg, sigma_min {info['sigma_min']:.3f}); "
                    "choose a platform_pose/start_pose inside the arm's workspace (see PRESETS)."
                )
            inserted = platform @ geo.make_pose(np.eye(3), np.array([0.0, 0.0, sc.HOLE_DEPTH]))
            q_in, info = solve_ik(mj, m, self._scratch, self._tcp_id, inserted, [q_start] + seeds[1:4], sc.PANDA_Q_MIN, sc.PANDA_Q_MAX)
            if q_in is None:
                raise UserError(
                    "the inserted pose (peg at the bottom of the hole) is unreachable by the Panda for this "
                    f"platform_pose (IK residual {info['pos_err'] * 1000:.1f} mm, sigma_min {info['sigma_min']:.3f})."
                )
            d.qpos[:7] = q_start
            self.osc.q0 = q_start.copy()
        d.qvel[:] = 0.0
        self.platform_pose = platform.copy()
        self.start_pose = start.copy()

    def _check_clear_of_platform(self) -> None:
        """Raise unless the robot/tool (and, for ``task="pick"``, the free peg) start clear of the
        board: MuJoCo's contacts just after placing, a penetration above ``START_PENETRATION_TOL``
        means the start pose intersects it (the first step would then push it out with hundreds
        of newtons, possibly into the hole)."""
        m, d = self.model, self.data
        platform = int(m.body("platform").id)
        static = {0} | set(np.flatnonzero(m.body_mocapid >= 0).tolist())  # world, platform, distractors
        peg = int(self.pick.peg_body) if self.pick is not None else -1
        worst, pair, peg_hit = 0.0, None, False
        for i in range(d.ncon):
            c = d.contact[i]
            b1, b2 = int(m.geom_bodyid[c.geom1]), int(m.geom_bodyid[c.geom2])
            if (b1 == platform) == (b2 == platform):
                continue  # not a contact with the board
            other = b2 if b1 == platform else b1
            if other in static or -c.dist <= max(worst, START_PENETRATION_TOL):
                continue
            worst, pair, peg_hit = float(-c.dist), (c.geom1, c.geom2), other == peg
        if pair is None:
            return
        names = " / ".join(m.geom(g).name or f"geom {g}" for g in pair)
        if peg_hit:
            raise UserError(
                f"options['peg_pose']: the free peg starts {worst * 1000:.1f} mm inside the board ({names}); "
                "stand it on the surface (upright, z = -0.3 mm in the hole frame, as pick.sample_peg_pose does)."
            )
        p = self.start_pose[:3, 3] * 1000
        raise UserError(
            f"options['start_pose']: the tool starts {worst * 1000:.1f} mm inside the board ({names}; start at "
            f"[{p[0]:.1f}, {p[1]:.1f}, {p[2]:.1f}] mm in the hole frame); start above the board (hole frame z < 0, "
            "e.g. the presets' -30..-60 mm) or aligned inside the hole."
        )

    def _place_pick(self, peg_local: np.ndarray) -> None:
        """Open the fingers and stand the free peg at ``platform @ peg_local`` (hole frame)."""
        from .pick import FINGER_OPEN

        d, pk = self.data, self.pick
        d.qpos[pk.finger_qpos] = FINGER_OPEN
        d.ctrl[pk.finger_act] = FINGER_OPEN
        self._gripper_cmd = 0.0
        with geo.checks_disabled():
            self.peg_start_pose = self.platform_pose @ peg_local
        pk.set_peg_pose(d, self.peg_start_pose)
        self._max_peg_height = -np.inf

    # ------------------------------------------------------------------ step
    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("PegInHoleEnv.step called before reset() (or after the episode ended).")
        g_d, gains, grip = self.parse_pick_action(action)
        mj, m, d = self._mj, self.model, self.data
        if grip is not None:
            from .pick import gripper_target

            self._gripper_cmd = grip
            d.ctrl[self.pick.finger_act] = gripper_target(grip)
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
            self._apply_torques(self.osc.torques(d, g_cmd, twist_w))
            mj.mj_step2(m, d)
        mj.mj_forward(m, d)
        if self.controller == "stiff":
            self._g_adm = g_d  # reported as info["commanded_pose"]
        self._steps += 1
        # MuJoCo silently resets the state when it diverges (bad qpos/qvel/qacc): end the episode
        unstable = self._instability_count() > self._instabilities

        depth, lateral = self._tip_in_hole()
        self._max_depth = max(self._max_depth, depth)
        if self.pick is None:
            inserted = depth >= SUCCESS_DEPTH_FRACTION * sc.HOLE_DEPTH and lateral <= self.lateral_tolerance
        else:
            inserted = self._peg_lifted()
        self._success_count = self._success_count + 1 if inserted else 0
        success = self._success_count >= math.ceil(SUCCESS_HOLD_S * CONTROL_FPS)
        limit = self.max_episode_steps
        if self.spec is not None and self.spec.max_episode_steps:
            limit = int(self.spec.max_episode_steps)
        if unstable:
            success = False
        truncated = (not success) and (not safety) and (not unstable) and self._steps >= limit
        terminated = bool(success or safety or unstable)
        reason = None
        if unstable:
            reason = "unstable"
        elif safety:
            reason = "safety_stop"
        elif truncated and self.pick is not None:
            reason = "peg_fallen" if self.peg_tilt() > math.radians(45) else "timeout"
        elif truncated:
            reason = "jam" if depth > ENTERED_DEPTH else "timeout"
        if terminated or truncated:
            self._needs_reset = True
        return self._get_obs(), float(success), terminated, bool(truncated), self._info(reason, success, depth, lateral)

    def _instability_count(self) -> int:
        W = self._mj.mjtWarning
        return sum(int(self.data.warning[w].number) for w in (W.mjWARN_BADQPOS, W.mjWARN_BADQVEL, W.mjWARN_BADQACC))

    def _apply_torques(self, tau: np.ndarray) -> None:
        if self.pick is not None:  # only the robot's own dofs (not the fingers or the free peg)
            if self.variant == "arm":
                self.data.ctrl[: len(tau)] = tau
            else:
                self.data.qfrc_applied[self.pick.robot_dofs] = tau
            return
        if self.variant == "arm":
            self.data.ctrl[:] = tau  # motors clip to the Panda's torque limits (ctrlrange)
        else:
            self.data.qfrc_applied[:] = tau

    @property
    def lateral_tolerance(self) -> float:
        """Tip within the hole's lateral play plus 0.5 mm of contact compliance."""
        return self.clearance / 2 + 0.0005

    # ------------------------------------------------------------------ pick task
    def peg_pose(self) -> np.ndarray:
        """World pose of the free peg's grasp frame (``task="pick"``)."""
        if self.pick is None:
            raise AttributeError("peg_pose: only task='pick' has a free peg (in 'insert' the peg is the TCP).")
        return self.pick.peg_pose(self.data)

    def peg_height(self) -> float:
        """Height of the peg's tip above the board surface (m, along the hole axis)."""
        with geo.checks_disabled():
            return float(-(geo.se3_inverse(self.platform_pose) @ self.peg_pose())[2, 3])

    def peg_tilt(self) -> float:
        """Angle between the peg axis and the hole axis (rad); 0 = upright."""
        c = float(self.peg_pose()[:3, 2] @ self.platform_pose[:3, 2])
        return math.acos(max(-1.0, min(1.0, c)))

    def peg_in_hand(self) -> bool:
        """Both fingers touch the peg."""
        left, right = self.pick.fingers_touch_peg(self.data)
        return bool(left and right)

    def gripper_opening(self) -> float:
        return self.pick.opening(self.data)

    def _peg_lifted(self) -> bool:
        from .pick import LIFT_HEIGHT

        h = self.peg_height()
        self._max_peg_height = max(self._max_peg_height, h)
        return h >= LIFT_HEIGHT and self.peg_in_hand()

    def _tip_in_hole(self) -> tuple[float, float]:
        p = self.ee_pose_in_hole()[:3, 3]
        return float(p[2]), float(np.hypot(p[0], p[1]))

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
        if self.pick is not None:
            obs["gripper"] = np.array([self.gripper_opening()], dtype=np.float32)
        if self.cameras:
            obs["pixels"] = {c: self._render_camera(c, self.image_size) for c in self.cameras}
        return obs

    def _info(self, reason, success=False, depth=None, lateral=None) -> dict:
        if depth is None:
            depth, lateral = self._tip_in_hole()
        info = {
            "is_success": bool(success),
            "failure_reason": reason,
            "platform_pose": self.platform_pose.copy(),
            "start_pose": self.start_pose.copy(),
            "ee_pose": self.ee_pose(),
            "tip_depth": depth,
            "tip_lateral_error": lateral,
            "max_force": getattr(self, "_max_force", 0.0),  # episode peak |f| (200 Hz samples), N
            "max_penetration": getattr(self, "_max_penetration", 0.0),  # episode peak contact penetration, m
            "commanded_pose": self._g_adm.copy(),
        }
        if self.pick is not None:
            info.update({
                "peg_pose": self.peg_pose(),
                "peg_height": self.peg_height(),  # tip above the board surface, m
                "max_peg_height": float(getattr(self, "_max_peg_height", -np.inf)),
                "peg_in_hand": self.peg_in_hand(),
                "gripper_opening": self.gripper_opening(),
                "gripper_command": float(self._gripper_cmd),
            })
        return info

    # ------------------------------------------------------------------ rendering
    def _renderer(self, size: int, kind: str = "rgb"):
        key = (size, kind)
        if key not in self._renderers:
            r = self._mj.Renderer(self.model, size, size)
            if kind == "depth":
                r.enable_depth_rendering()
            elif kind == "seg":
                r.enable_segmentation_rendering()
            self._renderers[key] = r
        return self._renderers[key]

    def _render_camera(self, camera: str, size: int) -> np.ndarray:
        r = self._renderer(size)
        r.update_scene(self.data, camera=camera)
        return r.render().copy()

    def render(self):
        if self.render_mode is None:
            return None
        return self._render_camera(sc.RENDER_CAMERA, self.render_size)

    def point_cloud(self, segment: bool = True, size: int = 128, cameras=sc.EXTERNAL_CAMERAS):
        """World-frame points ``(N, 3)`` and colours ``(N, 3)`` in [0, 1] from the external depth
        cameras. ``segment=True`` keeps only the platform (board, hole, tape) pixels.

        Pixel ``(u, v)`` with metric depth ``d`` maps to the camera point
        ``((u + 0.5 - W/2) d / f, -(v + 0.5 - H/2) d / f, -d)``, ``f = H / (2 tan(fovy / 2))``
        (MuJoCo cameras look along their ``-z``), then to the world by the camera pose.
        """
        pts, cols = [], []
        platform_body = self.model.body("platform").id
        for cam in cameras:
            cid = self.model.camera(cam).id
            depth_r, rgb_r = self._renderer(size, "depth"), self._renderer(size)
            depth_r.update_scene(self.data, camera=cam)
            depth = depth_r.render().copy()
            rgb_r.update_scene(self.data, camera=cam)
            rgb = rgb_r.render().astype(np.float32) / 255.0
            f = 0.5 * size / math.tan(math.radians(self.model.cam_fovy[cid]) / 2)
            v, u = np.mgrid[0:size, 0:size]
            mask = depth < 0.99 * self.model.vis.map.zfar * self.model.stat.extent
            if segment:
                seg_r = self._renderer(size, "seg")
                seg_r.update_scene(self.data, camera=cam)
                seg = seg_r.render()
                geom_ids = seg[..., 0]
                is_geom = seg[..., 1] == int(self._mj.mjtObj.mjOBJ_GEOM)
                body = np.where(is_geom & (geom_ids >= 0), self.model.geom_bodyid[np.clip(geom_ids, 0, None)], -1)
                mask &= body == platform_body
            dd = depth[mask]
            p_cam = np.stack([(u[mask] + 0.5 - size / 2) * dd / f, -(v[mask] + 0.5 - size / 2) * dd / f, -dd], -1)
            g_cam = geo.make_pose(self.data.cam_xmat[cid].reshape(3, 3).copy(), self.data.cam_xpos[cid].copy())
            with geo.checks_disabled():
                pts.append(geo.transform_points(g_cam, p_cam))
            cols.append(rgb[mask])
        return np.concatenate(pts, 0), np.concatenate(cols, 0)

    def grasp_points(self, n: int = 512) -> np.ndarray:
        """Points ``(n, 3)`` on the surfaces of the held tool (peg, fingers, hand) in the TCP frame:
        Diff-EDF's ``O^grasp``. Deterministic (area-weighted, fixed seed); cached."""
        if getattr(self, "_grasp_cache", None) is not None and len(self._grasp_cache) == n:
            return self._grasp_cache.copy()
        m, rng = self.model, np.random.default_rng(0)
        tool = m.body("tool").id
        G = self._mj.mjtGeom
        parts = []  # (area, sampler) per geom
        for gid in range(m.ngeom):
            if m.geom_bodyid[gid] != tool or m.geom_contype[gid] == 0:
                continue
            size, t = m.geom_size[gid], int(m.geom_type[gid])
            q = m.geom_quat[gid]
            g_geom = geo.make_pose(geo.quat_to_matrix(np.array([q[1], q[2], q[3], q[0]])), m.geom_pos[gid].copy())
            if t == int(G.mjGEOM_BOX):
                area = 8 * (size[0] * size[1] + size[1] * size[2] + size[0] * size[2])
            elif t == int(G.mjGEOM_CYLINDER):
                area = 2 * np.pi * size[0] * (size[0] + 2 * size[1])
            else:
                continue
            parts.append((area, t, size.copy(), g_geom))
        areas = np.array([a for a, *_ in parts])
        counts = rng.multinomial(n, areas / areas.sum())
        pts = []
        for (area, t, size, g_geom), k in zip(parts, counts):
            if k == 0:
                continue
            if t == int(G.mjGEOM_BOX):
                local = rng.uniform(-1, 1, (k, 3)) * size
                axis = rng.integers(0, 3, k)  # project onto a random face (+-size along that axis)
                local[np.arange(k), axis] = np.sign(rng.uniform(-1, 1, k)) * size[axis]
            else:
                ang = rng.uniform(0, 2 * np.pi, k)
                local = np.stack([size[0] * np.cos(ang), size[0] * np.sin(ang), rng.uniform(-size[1], size[1], k)], -1)
            pts.append(geo.transform_points(g_geom, local))
        flange_pts = np.concatenate(pts, 0)
        self._grasp_cache = geo.transform_points(geo.se3_inverse(self._tcp_in_flange), flange_pts)
        return self._grasp_cache.copy()

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
