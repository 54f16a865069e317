"""Deployment in LeRobot's robot loops: the named-dict processors (``equicontact/robot_*``) against the
tensor path and ``frames``, left invariance, exact round trips, bad input, save/load, the simulated
robot driven through them, and ``lerobot-equicontact rollout`` (LeRobot's rollout) end to end."""

import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.control import GainMode, gains_for  # noqa: E402
from lerobot_equicontact.datasets import schema  # noqa: E402
from lerobot_equicontact.datasets.convert import EE_ACTION_NAMES, GCEV_NAMES, WRENCH_NAMES  # noqa: E402
from lerobot_equicontact.processors import frames  # noqa: E402
from lerobot_equicontact.processors.frames import ActionConventionError  # noqa: E402
from lerobot_equicontact.processors.robot_processors import (  # noqa: E402
    RobotEEToWorldActionStep,
    RobotWorldToEEActionStep,
    RobotWorldToEEObservationStep,
    make_equicontact_robot_processors,
)
from lerobot_equicontact.processors.steps import EEToWorldActionStep, WorldToEEObservationStep  # noqa: E402
from lerobot_equicontact.teleop.action_keys import (  # noqa: E402
    ACTION_KEYS,
    GRIPPER_KEY,
    POSE_KEYS,
    REFERENCE_KEYS,
    WRENCH_KEYS,
    pack,
)

torch.set_num_threads(1)
LEROBOT_EQUICONTACT = Path(sys.executable).with_name("lerobot-equicontact")


def random_pose(rng, scale=1.0):
    return geo.make_pose(geo.rotvec_to_matrix(rng.normal(size=3) * 2.0), rng.normal(size=3) * scale)


def small_offset(rng, trans=0.01, rot=0.1):
    return geo.make_pose(geo.rotvec_to_matrix(rng.normal(size=3) * rot), rng.normal(size=3) * trans)


def robot_observation(g, g_ref, wrench, image=True):
    obs = pack(POSE_KEYS, geo.pose_to_pos_rot6d(g))
    obs.update(pack(WRENCH_KEYS, wrench))
    obs.update(pack(REFERENCE_KEYS, geo.pose_to_pos_rot6d(g_ref)))
    if image:
        obs["wrist_left"] = np.zeros((4, 4, 3), dtype=np.uint8)
    return obs


def world_action(g_d, gains):
    return pack(ACTION_KEYS, np.concatenate([geo.pose_to_pos_rot6d(g_d), gains]))


def scene(rng, g_left=None):
    g, g_ref = random_pose(rng), random_pose(rng)
    g_d = g @ small_offset(rng)
    gains, wrench = rng.uniform(300.0, 1500.0, size=6), rng.normal(size=6)
    if g_left is not None:
        g, g_ref, g_d = g_left @ g, g_left @ g_ref, g_left @ g_d
    return robot_observation(g, g_ref, wrench), world_action(g_d, gains)


@pytest.fixture(scope="module")
def pipelines():
    return make_equicontact_robot_processors()


# -- (a) agreement with the tensor path, left invariance ---------------------------------------


def test_named_steps_agree_with_the_tensor_steps_and_frames(rng, pipelines):
    teleop, robot_action, robot_obs = pipelines
    tensor_obs, tensor_act = WorldToEEObservationStep(), EEToWorldActionStep()
    for _ in range(20):
        obs, act = scene(rng)
        state = robot_obs(obs)
        assert list(k for k in state if k != "wrist_left") == GCEV_NAMES + WRENCH_NAMES
        assert state["wrist_left"] is obs["wrist_left"]  # cameras pass through untouched
        world9 = torch.tensor([[obs[k] for k in POSE_KEYS]], dtype=torch.float64)
        t = tensor_obs({"observation": {
            schema.STATE: world9,
            schema.REFERENCE_POSE: torch.tensor([[obs[k] for k in REFERENCE_KEYS]], dtype=torch.float64),
            schema.WRENCH: torch.tensor([[obs[k] for k in WRENCH_KEYS]], dtype=torch.float64)}})
        np.testing.assert_allclose([state[k] for k in GCEV_NAMES + WRENCH_NAMES],
                                   t["observation"][schema.STATE][0].numpy(), atol=1e-12)

        ee = teleop((act, obs))
        assert list(ee) == EE_ACTION_NAMES
        expected = frames.world_to_ee_action(world9[0].numpy(), np.array([act[k] for k in ACTION_KEYS]))
        np.testing.assert_allclose([ee[k] for k in EE_ACTION_NAMES], expected, atol=1e-12)

        back = robot_action((ee, obs))
        a12 = torch.tensor([[ee[k] for k in EE_ACTION_NAMES]], dtype=torch.float64)
        t_back = tensor_act({"action": a12, "observation": {schema.STATE: world9}})["action"][0].numpy()
        np.testing.assert_allclose([back[k] for k in ACTION_KEYS], t_back, atol=1e-12)


def test_left_invariance_of_the_named_state_and_covariance_of_the_world_command(rng, pipelines):
    teleop, robot_action, robot_obs = pipelines
    for _ in range(10):
        g_left = random_pose(rng, scale=3.0)
        seed = int(rng.integers(1 << 30))
        obs_a, act_a = scene(np.random.default_rng(seed))
        obs_b, act_b = scene(np.random.default_rng(seed), g_left=g_left)
        assert abs(obs_a["x"] - obs_b["x"]) > 1e-6  # the world really moved
        sa, sb = robot_obs(obs_a), robot_obs(obs_b)
        np.testing.assert_allclose([sa[k] for k in GCEV_NAMES + WRENCH_NAMES],
                                   [sb[k] for k in GCEV_NAMES + WRENCH_NAMES], atol=1e-9)
        ea, eb = teleop((act_a, obs_a)), teleop((act_b, obs_b))
        np.testing.assert_allclose([ea[k] for k in EE_ACTION_NAMES], [eb[k] for k in EE_ACTION_NAMES], atol=1e-9)
        # one EE action executed in both worlds: the world commands differ exactly by g_left
        wa, wb = robot_action((dict(ea), obs_a)), robot_action((dict(ea), obs_b))
        ga = geo.pos_rot6d_to_pose(np.array([wa[k] for k in POSE_KEYS]))
        gb = geo.pos_rot6d_to_pose(np.array([wb[k] for k in POSE_KEYS]))
        np.testing.assert_allclose(gb, g_left @ ga, atol=1e-9)
        np.testing.assert_allclose([wa[k] for k in ACTION_KEYS[9:]], [wb[k] for k in ACTION_KEYS[9:]], rtol=1e-12)


# -- (b) round trips ------------------------------------------------------------------------------


def test_world_to_ee_to_world_round_trip_is_exact_and_keeps_extra_keys(rng, pipelines):
    teleop, robot_action, _ = pipelines
    for _ in range(20):
        obs, act = scene(rng)
        act[GRIPPER_KEY] = 1.0
        ee = teleop((dict(act), obs))
        assert list(ee) == EE_ACTION_NAMES + [GRIPPER_KEY] and ee[GRIPPER_KEY] == 1.0  # extras after, as convert
        back = robot_action((ee, obs))
        assert list(back) == list(ACTION_KEYS) + [GRIPPER_KEY]
        np.testing.assert_allclose([back[k] for k in ACTION_KEYS], [act[k] for k in ACTION_KEYS], rtol=1e-10, atol=1e-12)
        again = teleop((back, obs))
        np.testing.assert_allclose([again[k] for k in EE_ACTION_NAMES], [ee[k] for k in EE_ACTION_NAMES], atol=1e-10)


def test_pipelines_save_and_reload_by_registered_name(tmp_path, rng, pipelines):
    from lerobot.processor import RobotProcessorPipeline
    from lerobot.processor.converters import (
        observation_to_transition,
        robot_action_observation_to_transition,
        transition_to_observation,
        transition_to_robot_action,
    )

    obs, act = scene(rng)
    teleop, robot_action, robot_obs = pipelines
    gcev_only = make_equicontact_robot_processors(wrench=False)[2]
    for pipe, arg, conv in (
        (teleop, (act, obs), (robot_action_observation_to_transition, transition_to_robot_action)),
        (robot_action, (teleop((act, obs)), obs), (robot_action_observation_to_transition, transition_to_robot_action)),
        (robot_obs, obs, (observation_to_transition, transition_to_observation)),
        (gcev_only, obs, (observation_to_transition, transition_to_observation)),
    ):
        d = tmp_path / pipe.name / str(id(pipe))
        pipe.save_pretrained(d)
        assert "equicontact/robot_" in next(d.glob("*.json")).read_text()
        loaded = RobotProcessorPipeline.from_pretrained(d, config_filename=f"{pipe.name}.json",
                                                         to_transition=conv[0], to_output=conv[1])
        a, b = pipe(arg), loaded(arg)
        assert a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)
    assert set(gcev_only(obs)) == set(GCEV_NAMES) | {"wrist_left"}  # pick variant: GCEV only


def test_features_declare_the_ee_names_even_for_rollouts_filtered_input(pipelines):
    from lerobot.datasets import aggregate_pipeline_dataset_features, create_initial_features

    teleop, _, robot_obs = pipelines
    robot_feats = {**dict.fromkeys(POSE_KEYS + WRENCH_KEYS + REFERENCE_KEYS, float), "wrist_left": (32, 32, 3)}
    for obs_in, act_in in ((robot_feats, dict.fromkeys(ACTION_KEYS, float)),  # lerobot-record: the robot's features
                           ({"wrist_left": (32, 32, 3)}, {})):  # build_rollout_context: only cameras / '.pos'
        feats = {**aggregate_pipeline_dataset_features(teleop, create_initial_features(action=act_in)),
                 **aggregate_pipeline_dataset_features(robot_obs, create_initial_features(observation=obs_in))}
        assert feats["action"]["names"] == EE_ACTION_NAMES
        assert feats["observation.state"]["names"] == GCEV_NAMES + WRENCH_NAMES
        assert feats["observation.images.wrist_left"]["shape"] == (32, 32, 3)
    # a robot with a gripper column: recorded as the 13th EE action column (convert's order)
    feats = aggregate_pipeline_dataset_features(
        teleop, create_initial_features(action=dict.fromkeys((*ACTION_KEYS, GRIPPER_KEY), float)))
    assert feats["action"]["names"] == EE_ACTION_NAMES + [GRIPPER_KEY]


def test_gripper_pipelines_declare_and_require_the_gripper_column(rng):
    """``extra_action_keys=("gripper.cmd",)`` (pick variant): declared even when rollout's filtered robot
    features omit it (it does not end in ``.pos``), passed through both ways, and required."""
    from lerobot.datasets import aggregate_pipeline_dataset_features, create_initial_features

    teleop, robot_action, _ = make_equicontact_robot_processors(extra_action_keys=(GRIPPER_KEY,))
    for act_in in ({}, dict.fromkeys((*ACTION_KEYS, GRIPPER_KEY), float)):
        feats = aggregate_pipeline_dataset_features(teleop, create_initial_features(action=act_in))
        assert feats["action"]["names"] == EE_ACTION_NAMES + [GRIPPER_KEY]
    obs, act = scene(rng)
    ee = teleop(({**act, GRIPPER_KEY: 0.75}, obs))
    assert list(ee) == EE_ACTION_NAMES + [GRIPPER_KEY] and ee[GRIPPER_KEY] == 0.75
    back = robot_action((ee, obs))
    assert list(back) == list(ACTION_KEYS) + [GRIPPER_KEY] and back[GRIPPER_KEY] == 0.75
    ee.pop(GRIPPER_KEY)
    with pytest.raises(KeyError, match=r"lacks the key\(s\) \['gripper.cmd'\]"):
        robot_action((ee, obs))
    with pytest.raises(ValueError, match="extra_keys.*converted columns"):
        RobotEEToWorldActionStep(extra_keys=["x"])


# -- (c) bad input --------------------------------------------------------------------------------


def test_bad_input_gives_errors_that_name_the_keys_and_the_fix(rng, pipelines):
    teleop, robot_action, robot_obs = pipelines
    obs, act = scene(rng)
    ee = teleop((act, obs))

    with pytest.raises(KeyError, match=r"lacks the key\(s\) \['ref_x'.*docs/datasets.md"):
        robot_obs({k: v for k, v in obs.items() if not k.startswith("ref_")})
    with pytest.raises(KeyError, match=r"lacks the key\(s\) \['fz'\]"):
        robot_obs({k: v for k, v in obs.items() if k != "fz"})
    with pytest.raises(ValueError, match=r"measured world EE pose \(x..r32\).*NaN"):
        robot_obs({**obs, "y": float("nan")})
    with pytest.raises(ValueError, match=r"reference pose \(ref_x..ref_r32\).*not orthonormal"):
        robot_obs({**obs, "ref_r11": obs["ref_r11"] + 0.1})
    with pytest.raises(ValueError, match=r"wrench .*NaN"):
        robot_obs({**obs, "mx": float("inf")})

    with pytest.raises(KeyError, match=r"policy action \(EE frame\) lacks the key\(s\) \['log_kr_z'\]"):
        robot_action(({k: v for k, v in ee.items() if k != "log_kr_z"}, obs))
    with pytest.raises(KeyError, match=r"raw robot observation.*lacks the key\(s\) \['x', 'y', 'z'"):
        robot_action((ee, robot_obs(obs)))  # the processed observation has no world pose
    with pytest.raises(ValueError, match=r"policy action \(EE frame\).*NaN"):
        robot_action(({**ee, "rx": float("nan")}, obs))
    with pytest.raises(ValueError, match=r"world action.*strictly positive"):
        teleop(({**act, "kp_x": 0.0}, obs))
    with pytest.raises(ValueError, match=r"must be scalar floats"):
        teleop(({**act, "x": [0.1, 0.2]}, obs))

    for cls in (RobotEEToWorldActionStep, RobotWorldToEEActionStep):
        with pytest.raises(ActionConventionError, match="per-step"):
            cls(convention="chunk_relative")
    with pytest.raises(ActionConventionError, match="per-step"):
        make_equicontact_robot_processors(convention="chunk_relative")
    with pytest.raises(ValueError, match="pose_keys must name 9"):
        RobotWorldToEEObservationStep(pose_keys=["x", "y", "z"])


def test_rollout_cli_refuses_policies_not_trained_on_ee_data():
    from lerobot.configs import FeatureType, PolicyFeature

    from lerobot_equicontact.cli.rollout import _policy_layout

    class Cfg:
        def __init__(self, state, action):
            self.input_features = {schema.STATE: PolicyFeature(FeatureType.STATE, (state,))}
            self.output_features = {schema.ACTION: PolicyFeature(FeatureType.ACTION, (action,))}

    assert _policy_layout(Cfg(12, 12)) == (True, ()) and _policy_layout(Cfg(6, 12)) == (False, ())
    assert _policy_layout(Cfg(12, 13)) == (True, (GRIPPER_KEY,))  # G-CompACT's pick variant
    with pytest.raises(ValueError, match=r"observation.state is \(24,\).*lerobot-equicontact convert"):
        _policy_layout(Cfg(24, 15))
    with pytest.raises(ValueError, match=r"action is \(15,\).*lerobot-equicontact convert"):
        _policy_layout(Cfg(12, 15))


def test_rollout_cli_refuses_a_gripper_policy_on_a_robot_without_gripper():
    from lerobot_equicontact.cli.rollout import _check_robot_takes

    insert_robot = dict.fromkeys(ACTION_KEYS, float)
    with pytest.raises(ValueError, match=r"emits \['gripper.cmd'\].*equicontact_sim.*--robot.task=pick"):
        _check_robot_takes(insert_robot, (GRIPPER_KEY,), "equicontact_sim")
    with pytest.raises(ValueError, match=r"--robot.type=my_arm has no such action") as err:
        _check_robot_takes(insert_robot, (GRIPPER_KEY,), "my_arm")
    assert "--robot.task" not in str(err.value)
    _check_robot_takes({**insert_robot, GRIPPER_KEY: float}, (GRIPPER_KEY,), "equicontact_sim")
    _check_robot_takes(insert_robot, (), "equicontact_sim")


# -- the simulated robot driven through the processors ------------------------------------------------


def test_sim_robot_executes_the_decoded_ee_action(tmp_path, pipelines):
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_equicontact.robots.config_equicontact_sim import EquiContactSimConfig

    _, robot_action, robot_obs = pipelines
    robot = make_robot_from_config(EquiContactSimConfig(embodiment="floating", image_size=32, reset_on_pause_s=None,
                                                        calibration_dir=tmp_path / "calib"))
    robot.connect()
    try:
        obs0 = robot.get_observation()
        g0 = geo.pos_rot6d_to_pose(np.array([obs0[k] for k in POSE_KEYS]))
        log_k = np.log10(gains_for(GainMode.HIGH))
        step = 0.002  # 2 mm along the current EE x axis per tick
        e0 = robot_obs(obs0)
        obs = obs0
        for _ in range(25):
            ee = pack(EE_ACTION_NAMES, [step, 0, 0, 0, 0, 0, *log_k])
            cmd = robot_action((ee, obs))
            g = geo.pos_rot6d_to_pose(np.array([obs[k] for k in POSE_KEYS]))
            g_d = geo.pos_rot6d_to_pose(np.array([cmd[k] for k in POSE_KEYS]))
            np.testing.assert_allclose(g_d, g @ geo.make_pose(np.eye(3), [step, 0, 0]), atol=1e-12)
            robot.send_action(cmd)
            obs = robot.get_observation()
        g1 = geo.pos_rot6d_to_pose(np.array([obs[k] for k in POSE_KEYS]))
        moved = g1[:3, 3] - g0[:3, 3]
        along = moved @ g0[:3, 0]
        assert along > 0.005, f"moved {moved} (only {along:.4f} m along the EE x axis)"
        assert np.linalg.norm(moved - along * g0[:3, 0]) < 0.3 * along  # mostly along that axis
        e1 = robot_obs(obs)
        # the GCEV's position part is the EE-frame offset to the reference: it moved by the same amount along x
        assert abs((e1["e_px"] - e0["e_px"]) - along) < 1e-3, (e0, e1, along)
    finally:
        robot.disconnect()


def test_sim_robot_pick_task_takes_the_gripper_command(tmp_path):
    """``--robot.task=pick``: the 16th action entry ``gripper.cmd`` closes the simulated fingers."""
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_equicontact.robots.config_equicontact_sim import EquiContactSimConfig

    with pytest.raises(ValueError, match=r"--robot\.task: unknown 'grasp'; choose one of 'insert', 'pick'"):
        EquiContactSimConfig(task="grasp", calibration_dir=tmp_path / "calib")
    robot = make_robot_from_config(EquiContactSimConfig(embodiment="floating", task="pick", image_size=32,
                                                        camera_names=[], reset_on_pause_s=None,
                                                        calibration_dir=tmp_path / "calib"))
    assert list(robot.action_features) == list(ACTION_KEYS) + [GRIPPER_KEY]
    # lerobot-record on it writes the action feature of `collect --task pick`
    from lerobot_equicontact.datasets.record import world_features

    assert world_features((), 32, extra_action_names=(GRIPPER_KEY,))["action"]["names"] == list(robot.action_features)
    robot.connect()
    try:
        obs = robot.get_observation()
        hold = {k: obs[k] for k in POSE_KEYS}
        hold.update(pack(schema.GAIN_NAMES, gains_for(GainMode.HIGH)))
        with pytest.raises(KeyError, match="gripper.cmd"):
            robot.send_action(hold)
        opening0 = robot.env.task_impl.gripper_opening()
        for _ in range(20):
            robot.send_action({**hold, GRIPPER_KEY: 1.0})
        closed = robot.env.task_impl.gripper_opening()
        assert closed < opening0 - 0.005, (opening0, closed)  # the fingers moved in by > 5 mm
        for _ in range(20):
            robot.send_action({**hold, GRIPPER_KEY: 0.0})
        assert robot.env.task_impl.gripper_opening() > closed + 0.005
    finally:
        robot.disconnect()


# -- (d) lerobot-equicontact rollout on the simulated robot ---------------------------------------


def save_tiny_ee_policy(directory: Path, step_x: float = 0.002, gripper: float | None = None) -> Path:
    """A random tiny G-CompACT with the features of a converted dataset, saved with its processors.

    Its action statistics (mean ``+step_x`` m along EE x, HIGH gains; tiny std) make the
    unnormalised output a small, consistent move, so the robot visibly moves. ``gripper``: the pick
    variant (action 13), whose last column has mean ``gripper``.
    """
    from lerobot.configs import FeatureType, PolicyFeature

    from lerobot_equicontact.policies.gcompact.configuration_gcompact import GCompactConfig
    from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy
    from lerobot_equicontact.policies.gcompact.processor_gcompact import make_gcompact_pre_post_processors

    inputs = {schema.STATE: PolicyFeature(FeatureType.STATE, (12,)),
              schema.EE_POSE_IN_REF: PolicyFeature(FeatureType.STATE, (9,)),
              **{schema.image_key(c): PolicyFeature(FeatureType.VISUAL, (3, 32, 32)) for c in schema.WRIST_CAMERAS}}
    n_action = 12 if gripper is None else 13
    cfg = GCompactConfig(
        input_features=inputs, output_features={schema.ACTION: PolicyFeature(FeatureType.ACTION, (n_action,))},
        task="insert" if gripper is None else "pick",
        device="cpu", pretrained_backbone_weights=None, text_encoder=None, dim_model=32, n_heads=2,
        dim_feedforward=64, n_encoder_layers=1, n_vae_encoder_layers=1, latent_dim=4, chunk_size=5, n_action_steps=1,
    )
    torch.manual_seed(0)
    policy = GCompactPolicy(cfg)
    log_k = np.log10(gains_for(GainMode.HIGH))
    stats = {
        schema.STATE: {"mean": torch.zeros(12), "std": torch.ones(12)},
        schema.EE_POSE_IN_REF: {"mean": torch.zeros(9), "std": torch.ones(9)},
        schema.ACTION: {"mean": torch.tensor([step_x, 0, 0, 0, 0, 0, *log_k], dtype=torch.float32),
                        "std": torch.tensor([1e-4] * 6 + [1e-3] * 6)},
    }
    if gripper is not None:
        a = stats[schema.ACTION]
        a["mean"], a["std"] = torch.cat([a["mean"], torch.tensor([gripper])]), torch.cat([a["std"], torch.tensor([1e-4])])
    pre, post = make_gcompact_pre_post_processors(cfg, stats)
    policy.save_pretrained(directory)
    pre.save_pretrained(directory)
    post.save_pretrained(directory)
    return directory


def _env(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(HF_HUB_OFFLINE="1", MUJOCO_GL="egl", HF_LEROBOT_HOME=str(tmp_path / "home"), OMP_NUM_THREADS="1")
    return env


def rollout_cmd(policy_dir: Path, repo_id: str, root: Path, task: str, episode_time_s: float) -> list[str]:
    """``lerobot-equicontact rollout`` of one episodic, recorded episode on the floating simulator at 32 px."""
    return [
        str(LEROBOT_EQUICONTACT), "rollout", "--robot.type=equicontact_sim", "--robot.embodiment=floating",
        "--robot.image_size=32", f"--policy.path={policy_dir}", "--device=cpu", "--strategy.type=episodic",
        f"--dataset.repo_id={repo_id}", f"--dataset.root={root}", f"--dataset.single_task={task}",
        "--dataset.num_episodes=1", f"--dataset.episode_time_s={episode_time_s:g}", "--dataset.reset_time_s=0",
        "--dataset.push_to_hub=false", "--dataset.streaming_encoding=false", "--display_data=false",
        "--play_sounds=false",
    ]


@pytest.mark.slow
def test_rollout_cli_runs_an_ee_policy_on_the_sim_robot(tmp_path):
    if not LEROBOT_EQUICONTACT.exists():
        pytest.skip("lerobot-equicontact script not installed next to the interpreter")
    policy_dir = save_tiny_ee_policy(tmp_path / "policy")
    root = tmp_path / "rollout"
    cmd = rollout_cmd(policy_dir, "local/rollout_ee_test", root, "insert the peg", episode_time_s=2)
    proc = subprocess.run(cmd, env=_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/rollout_ee_test", root=root)
    assert ds.num_episodes == 1 and 5 <= ds.num_frames <= 61 and ds.meta.robot_type == "equicontact_sim"
    # the recorded layout is the converted (EE) dataset's: what the policy saw and what it emitted
    assert ds.features["observation.state"]["names"] == GCEV_NAMES + WRENCH_NAMES
    assert ds.features["action"]["names"] == EE_ACTION_NAMES
    states = np.stack([ds[i]["observation.state"].numpy() for i in range(ds.num_frames)])
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    assert np.all(np.isfinite(states)) and np.all(np.isfinite(actions))
    # the policy's output (about +2 mm along EE x, HIGH gains) is what was executed
    np.testing.assert_allclose(actions[:, 0], 0.002, atol=1e-3)
    np.testing.assert_allclose(actions[:, 6:], np.log10(gains_for(GainMode.HIGH))[None].repeat(len(actions), 0), atol=0.01)
    # the robot moved: the GCEV (pose relative to the fixed reference) changed by centimetres
    assert np.linalg.norm(states[-1, :3] - states[0, :3]) > 0.005, states[[0, -1], :3]
    assert ds[0]["observation.images.wrist_left"].shape == (3, 32, 32) and ds[0]["task"] == "insert the peg"


@pytest.mark.slow
def test_rollout_cli_runs_a_pick_policy_on_the_sim_pick_robot_and_refuses_the_insert_robot(tmp_path):
    """The pick variant (EE action 13 = ... + ``gripper.cmd``) on ``--robot.task=pick``: the gripper
    command reaches the robot and is recorded as the 13th EE action column; on the insert robot
    (no gripper) the rollout stops before sending any action, naming the fix, and removes the empty
    dataset it had created."""
    if not LEROBOT_EQUICONTACT.exists():
        pytest.skip("lerobot-equicontact script not installed next to the interpreter")
    policy_dir = save_tiny_ee_policy(tmp_path / "policy", gripper=0.8)
    root = tmp_path / "rollout"
    cmd = rollout_cmd(policy_dir, "local/rollout_pick_test", root, "pick up the peg", episode_time_s=1)
    refused = subprocess.run(cmd, env=_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert refused.returncode == 2 and "--robot.task=pick" in refused.stderr, (refused.stdout + refused.stderr)[-3000:]
    assert "Traceback" not in refused.stderr  # a user error: one `error: ...` line
    assert [ln for ln in refused.stderr.splitlines() if ln.startswith("error:")][0].count("--robot.task=pick") == 1
    assert not root.exists()
    proc = subprocess.run([*cmd, "--robot.task=pick"], env=_env(tmp_path), capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/rollout_pick_test", root=root)
    assert ds.features["action"]["names"] == EE_ACTION_NAMES + [GRIPPER_KEY]
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    assert ds.num_frames >= 5 and np.all(np.isfinite(actions))
    np.testing.assert_allclose(actions[:, 12], 0.8, atol=0.01)  # the policy's gripper command, recorded
    np.testing.assert_allclose(actions[:, 6:12], 3.0, atol=1e-4)  # the pick variant's fixed gains (1000)


def test_rollout_cli_hands_its_flags_to_lerobots_rollout_parser(capsys):
    from lerobot_equicontact.cli.main import main

    with pytest.raises(SystemExit) as exc:  # LeRobot's parser prints RolloutConfig's help and exits 0
        main(["rollout", "--robot.type=equicontact_sim", "--help"])
    assert exc.value.code == 0
    out = capsys.readouterr().out
    assert "lerobot-equicontact rollout" in out and "--strategy.type" in out and "--dataset.num_episodes" in out
    with pytest.raises(SystemExit) as exc:  # other subcommands still reject unknown flags
        main(["info", "--robot.type=equicontact_sim"])
    assert exc.value.code == 2


RECORD_WITH_PROCESSORS = """
import sys
from lerobot.configs import parser
from lerobot.scripts.lerobot_record import RecordConfig, record
from lerobot.utils.import_utils import register_third_party_plugins
from lerobot_equicontact.processors.robot_processors import make_equicontact_robot_processors

register_third_party_plugins()
def parse(cfg: RecordConfig):  # LeRobot's own parsing of lerobot-record's flags
    return cfg
record(parser.wrap()(parse)(), *make_equicontact_robot_processors())
"""


@pytest.mark.slow
def test_lerobot_record_with_the_processors_records_ee_actions_from_a_world_teleop(tmp_path):
    from test_sim_robot import _record_cmd, replay_file

    root = tmp_path / "rec"
    flags = _record_cmd(root, replay_file(tmp_path / "r.jsonl"), 1, 2)[1:]
    proc = subprocess.run([sys.executable, "-c", RECORD_WITH_PROCESSORS, *flags], env=_env(tmp_path),
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/teleop_test", root=root)
    assert ds.num_episodes == 1 and ds.features["action"]["names"] == EE_ACTION_NAMES
    assert ds.features["observation.state"]["names"] == GCEV_NAMES + WRENCH_NAMES
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    states = np.stack([ds[i]["observation.state"].numpy() for i in range(ds.num_frames)])
    # the replayed SpaceMouse gains (HIGH, then CONTACT after the button) arrive as log10 gains
    np.testing.assert_allclose(actions[0, 6:], np.log10(gains_for(GainMode.HIGH)), atol=1e-5)
    np.testing.assert_allclose(actions[-1, 6:], np.log10(gains_for(GainMode.CONTACT)), atol=1e-5)
    # the push moved the tool: its offset to the (fixed) reference changed
    assert np.linalg.norm(states[-1, :3] - states[0, :3]) > 0.005
