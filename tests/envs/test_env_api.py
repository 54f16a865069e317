"""EquiContactEnv API: Gymnasium contract, reset options, action validation, LeRobot EnvConfig."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.envs import PRESETS, EquiContactEnv  # noqa: E402
from lerobot_equicontact.envs import scene as sc  # noqa: E402


@pytest.fixture(scope="module")
def env():
    e = EquiContactEnv(embodiment="floating", cameras=(), render_size=64)
    yield e
    e.close()


def _hold_action(env, obs, gains=None):
    gains = env.fixed_gains if gains is None else gains
    return np.concatenate([obs["agent_pos"], gains]).astype(np.float32)


def test_check_env_passes():
    from gymnasium.utils.env_checker import check_env

    e = EquiContactEnv(embodiment="floating", cameras=("wrist_left",), image_size=32, render_size=48, max_episode_steps=5)
    try:
        # check_env's first step samples the action space unseeded, and about 1 % of uniform rot6d
        # samples are (near) degenerate, which the env rejects: seed it so the test is deterministic
        e.action_space.seed(0)
        check_env(e, skip_render_check=False)
        obs, _ = e.reset(seed=3)
        assert obs["pixels"]["wrist_left"].shape == (32, 32, 3) and obs["pixels"]["wrist_left"].dtype == np.uint8
        assert obs["pixels"]["wrist_left"].std() > 1.0  # not a blank frame
        frame = e.render()
        assert frame.shape == (48, 48, 3) and frame.dtype == np.uint8
        assert e.metadata["render_fps"] == 30
    finally:
        e.close()


def test_reset_with_platform_and_start_pose(env):
    P = PRESETS["x90"].platform_pose
    start = geo.make_pose(geo.rot_z(0.1), np.array([0.003, -0.002, -0.05]))
    obs, info = env.reset(seed=0, options={"platform_pose": P, "start_pose": start})
    np.testing.assert_allclose(info["platform_pose"], P)
    np.testing.assert_allclose(env.ee_pose_in_hole(), start, atol=1e-9)
    np.testing.assert_allclose(obs["agent_pos"], geo.pose_to_pos_rot6d(P @ start), atol=1e-6)
    np.testing.assert_allclose(obs["reference_pose"], geo.pose_to_pos_rot6d(P), atol=1e-6)  # ground truth
    np.testing.assert_allclose(obs["wrench"], 0.0, atol=1e-3)  # at rest, gravity-compensated
    assert info["tip_depth"] == pytest.approx(-0.05)


def test_reset_preset_option_and_seeded_start(env):
    _, info1 = env.reset(seed=5, options={"preset": "tilted_30"})
    np.testing.assert_allclose(info1["platform_pose"], PRESETS["tilted_30"].platform_pose)
    s = info1["start_pose"]
    assert -0.06 - 1e-9 <= s[2, 3] <= -0.03 + 1e-9 and np.all(np.abs(s[:2, 3]) <= 0.015 + 1e-9)
    _, info2 = env.reset(seed=5, options={"preset": "tilted_30"})
    np.testing.assert_allclose(info1["start_pose"], info2["start_pose"])
    _, info3 = env.reset(seed=6, options={"preset": "tilted_30"})
    assert not np.allclose(info1["start_pose"], info3["start_pose"])


@pytest.mark.parametrize(
    "options, match",
    [
        ({"preset": "nowhere"}, "preset"),
        ({"platfrom_pose": np.eye(4)}, "unknown keys"),
        ({"platform_pose": np.ones((4, 4))}, "platform_pose"),
        ({"platform_pose": geo.make_pose(np.eye(3), np.array([3.0, 0.0, 0.0]))}, "workspace"),
    ],
)
def test_reset_bad_options_raise(env, options, match):
    with pytest.raises(ValueError, match=match):
        env.reset(seed=0, options=options)


def test_bad_actions_raise_clear_errors(env):
    obs, _ = env.reset(seed=0)
    good = _hold_action(env, obs)
    env.step(good)  # a valid action works
    cases = {
        "NaN": (np.where(np.arange(15) == 4, np.nan, good), "NaN"),
        "short": (good[:14], r"shape \(15,\)"),
        "absurd gain": (np.concatenate([good[:9], [1e7, 300, 300, 300, 300, 300]]), "gain 0"),
        "zero gain": (np.concatenate([good[:9], [300, 300, 300, 0.0, 300, 300]]), "gain 3"),
        "log10 gains": (np.concatenate([good[:9], np.log10(env.fixed_gains)]), "log10"),
        "zero column": (np.concatenate([good[:3], [0, 0, 0], good[6:]]), "rot6d"),
        "parallel columns": (np.concatenate([good[:3], good[3:6], 2 * good[3:6], good[9:]]), "rot6d"),
        "far position": (np.concatenate([[5.0, 0, 0], good[3:]]), "workspace"),
    }
    for name, (a, match) in cases.items():
        with pytest.raises(ValueError, match=match):
            env.step(a)


def test_non_orthonormal_rot6d_is_gram_schmidt_projected(env):
    obs, _ = env.reset(seed=0)
    a = _hold_action(env, obs).astype(np.float64)
    a[3:9] = a[3:9] * 1.7 + 0.05  # scaled, slightly skewed columns: still a valid rotation
    g_d, _ = env.parse_action(a)
    geo.check_rotation(g_d[:3, :3])
    np.testing.assert_allclose(g_d[:3, :3], geo.rot6d_to_matrix(a[3:9]))


def test_pose_action_type_uses_fixed_gains():
    e = EquiContactEnv(embodiment="floating", cameras=(), action_type="pose", fixed_gains=[500.0] * 6)
    obs, _ = e.reset(seed=0)
    assert e.action_space.shape == (9,)
    _, gains = e.parse_action(obs["agent_pos"])
    np.testing.assert_allclose(gains, 500.0)
    with pytest.raises(ValueError, match=r"shape \(9,\)"):
        e.step(np.concatenate([obs["agent_pos"], gains]))
    with pytest.raises(ValueError, match="fixed_gains"):
        EquiContactEnv(embodiment="floating", cameras=(), fixed_gains=[1e9] * 6)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"embodiment": "humanoid"}, "embodiment"),
        ({"controller": "pid"}, "controller"),
        ({"cameras": ("top",)}, "cameras"),
        ({"preset": "moon"}, "preset"),
        ({"reference": "oracle"}, "reference"),
        ({"peg_shape": "star"}, "peg_shape"),
        ({"clearance": -0.001}, "clearance"),
    ],
)
def test_bad_constructor_arguments_raise(kwargs, match):
    with pytest.raises(ValueError, match=match):
        EquiContactEnv(**{"embodiment": "floating", "cameras": (), **kwargs})


def test_unreachable_platform_raises_for_arm():
    e = EquiContactEnv(embodiment="arm", cameras=())
    far = geo.make_pose(geo.rot_x(np.pi), np.array([1.05, 0.0, 0.04]))  # beyond the Panda's reach
    with pytest.raises(ValueError, match="unreachable"):
        e.reset(seed=0, options={"platform_pose": far})
    obs, info = e.reset(seed=0, options={"preset": "x135"})  # the extreme preset is reachable
    np.testing.assert_allclose(e.ee_pose_in_hole(), info["start_pose"], atol=2e-4)


def test_noisy_reference_within_bounds():
    e = EquiContactEnv(embodiment="floating", cameras=(), reference="noisy")
    devs = []
    for seed in range(4):
        obs, info = e.reset(seed=seed)
        ref = geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64))
        P = info["platform_pose"]
        dp = ref[:3, 3] - P[:3, 3]  # world-frame position noise
        assert np.all(np.abs(dp) <= 0.02 + 1e-5)
        ang = np.linalg.norm(geo.so3_log(P[:3, :3].T @ ref[:3, :3]))  # right-multiplied rotation noise
        assert ang <= np.deg2rad(8.0) * np.sqrt(3) + 1e-4
        devs.append(np.linalg.norm(dp))
        obs2, _ = e.reset(seed=seed)  # drawn once per episode, reproducible from the seed
        np.testing.assert_allclose(obs["reference_pose"], obs2["reference_pose"])
    assert max(devs) > 1e-3


def test_point_cloud_segments_the_platform():
    e = EquiContactEnv(embodiment="floating", cameras=())
    _, info = e.reset(seed=0, options={"preset": "tilted_30"})
    pts, cols = e.point_cloud(segment=True, size=64)
    assert pts.shape[0] > 200 and pts.shape == cols.shape
    assert cols.min() >= 0.0 and cols.max() <= 1.0
    local = geo.transform_points(geo.se3_inverse(info["platform_pose"]), pts)
    # every segmented point lies on the board (hole frame: |x|,|y| <= half size, 0 <= z <= thickness)
    assert np.all(np.abs(local[:, :2]) <= sc.BOARD_HALF + 1e-3)
    assert np.all(local[:, 2] >= -2e-3) and np.all(local[:, 2] <= sc.BOARD_THICKNESS + 1e-3)
    assert np.mean(np.abs(local[:, 2]) < 1e-3) > 0.5  # mostly the top surface (sub-mm depth accuracy)
    all_pts, _ = e.point_cloud(segment=False, size=64)
    assert all_pts.shape[0] > pts.shape[0]
    e.close()


def test_task_description_is_settable(env):
    from lerobot_equicontact.prompts import PIH_PLACE_PROMPTS

    assert env.task_description in PIH_PLACE_PROMPTS
    env.task_description = "insert the peg"
    assert env.task_description == "insert the peg"


def test_gym_make_and_envconfig():
    import lerobot_equicontact  # noqa: F401  (registers equicontact_pih and the gym id)
    from lerobot.envs.configs import EnvConfig
    from lerobot.envs.utils import env_to_policy_features

    from lerobot_equicontact.envs.configs import GYM_ID, EquiContactEnvConfig

    assert EnvConfig.get_choice_class("equicontact_pih") is EquiContactEnvConfig
    cfg = EquiContactEnvConfig(embodiment="floating", cameras=["wrist_right"], image_size=32, episode_length=3)
    assert cfg.gym_id == GYM_ID and GYM_ID in gym.registry
    feats = env_to_policy_features(cfg)
    assert feats["observation.state"].shape == (9,) and feats["observation.wrench"].shape == (6,)
    assert feats["observation.reference_pose"].shape == (9,)
    assert feats["observation.images.wrist_right"].shape == (3, 32, 32) and feats["action"].shape == (15,)
    vec = cfg.create_envs(n_envs=1)["equicontact_pih"][0]
    obs, _ = vec.reset(seed=0)
    assert obs["pixels"]["wrist_right"].shape == (1, 32, 32, 3)
    assert vec.call("_max_episode_steps")[0] == 3
    a = np.concatenate([obs["agent_pos"][0], [1000.0] * 6])[None]
    for _ in range(3):
        obs, r, term, trunc, info = vec.step(a)
    assert trunc[0]  # truncated at episode_length
    vec.close()
    pre, post = cfg.get_env_processors()
    assert pre is not None and post is not None
    ee = EquiContactEnvConfig(embodiment="floating", policy_frame="ee")
    try:
        ee.get_env_processors()
    except NotImplementedError as e:
        assert "env_processors" in str(e)
    with pytest.raises(ValueError, match="policy_frame"):
        EquiContactEnvConfig(policy_frame="base")


def test_random_preset_is_reachable_on_the_arm():
    e = EquiContactEnv(embodiment="arm", cameras=())
    poses = []
    for seed in range(2):
        _, info = e.reset(seed=seed, options={"preset": "random"})
        geo.check_pose(info["platform_pose"])
        # the arm was placed at the requested start (IK succeeded within 0.2 mm)
        np.testing.assert_allclose(e.ee_pose_in_hole()[:3, 3], info["start_pose"][:3, 3], atol=2e-4)
        poses.append(info["platform_pose"])
    assert not np.allclose(poses[0], poses[1])


def test_clip_actions_and_wrench_bias_options():
    bias = np.array([1.0, -2.0, 0.5, 0.01, 0.0, -0.02])
    e = EquiContactEnv(embodiment="floating", cameras=(), clip_actions=True, wrench_bias=bias)
    obs, _ = e.reset(seed=0)
    np.testing.assert_allclose(obs["wrench"], bias, atol=1e-3)  # at rest: the bias alone
    a = np.concatenate([obs["agent_pos"], [5.0, 300, 300, 300, 300, 1e6]]).astype(np.float64)
    a_before = a.copy()
    _, gains = e.parse_action(a)
    np.testing.assert_allclose(gains, [10.0, 300, 300, 300, 300, e.gain_high[5]])
    np.testing.assert_array_equal(a, a_before)  # the caller's array is not modified
    far = a.copy()
    far[:3] = [-0.4, -1.5, 0.8]
    g_d, _ = e.parse_action(far)
    np.testing.assert_allclose(g_d[:3, 3], [-0.4, -1.0, 0.8])  # clipped into the workspace box
    with pytest.raises(ValueError, match="NaN"):
        e.parse_action(np.where(np.arange(15) == 10, np.nan, a))
    with pytest.raises(ValueError, match="wrench_bias"):
        EquiContactEnv(embodiment="floating", cameras=(), wrench_bias=[1.0, 2.0])


def test_distractors_are_placed_around_the_platform():
    e = EquiContactEnv(embodiment="floating", cameras=("wrist_left",), image_size=32, distractors=True)
    _, info = e.reset(seed=0, options={"preset": "x90"})
    P_inv = geo.se3_inverse(info["platform_pose"])
    for i in range(6):
        mid = int(e.model.body(f"distractor{i}").mocapid[0])
        local = P_inv @ geo.make_pose(np.eye(3), e.data.mocap_pos[mid].copy())
        assert 0.12 < np.linalg.norm(local[:2, 3]) < 0.26  # beside the board, in its plane
    e.close()


@pytest.mark.slow
def test_lerobot_eval_runs_on_the_env(tmp_path):
    """`lerobot-eval --env.type=equicontact_pih` end to end with a tiny random ACT checkpoint
    (clip_actions: a random policy's outputs are not valid poses/gains)."""
    import json
    import subprocess
    import sys

    import torch
    from lerobot.configs import FeatureType
    from lerobot.envs.utils import env_to_policy_features
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_equicontact.envs.configs import EquiContactEnvConfig

    torch.manual_seed(0)
    feats = env_to_policy_features(EquiContactEnvConfig(embodiment="floating", image_size=32))
    cfg = ACTConfig(
        input_features={k: v for k, v in feats.items() if v.type is not FeatureType.ACTION},
        output_features={"action": feats["action"]}, pretrained_backbone_weights=None, dim_model=32,
        dim_feedforward=64, n_encoder_layers=1, n_vae_encoder_layers=1, chunk_size=5, n_action_steps=5,
        device="cpu", push_to_hub=False,
    )
    ckpt = tmp_path / "ckpt"
    ACTPolicy(cfg).save_pretrained(ckpt)
    for pipeline in make_pre_post_processors(cfg, dataset_stats=None):
        pipeline.save_pretrained(ckpt)
    out = tmp_path / "eval"
    cmd = [
        sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={ckpt}", "--policy.device=cpu",
        "--env.type=equicontact_pih", "--env.embodiment=floating", "--env.image_size=32", "--env.episode_length=4",
        "--env.clip_actions=true", "--eval.n_episodes=1", "--eval.batch_size=1", f"--output_dir={out}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1"}
    res = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=240)
    assert res.returncode == 0, res.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1
    assert list(out.glob("videos/equicontact_pih_0/*.mp4"))


def test_grasp_points_lie_on_the_tool_in_the_tcp_frame(env):
    pts = env.grasp_points(256)
    assert pts.shape == (256, 3)
    np.testing.assert_allclose(pts.max(0)[2], 0.0, atol=1e-9)  # the peg tip face is at the TCP
    assert pts.min(0)[2] >= -sc.TOOL_TCP_OFFSET - 1e-9  # nothing behind the flange
    peg = pts[:, 2] > -0.045  # the 50 mm protruding beyond the fingers: only the square peg
    assert np.all(np.abs(pts[peg, :2]) <= sc.PEG_SIDE / 2 + 1e-9)
    np.testing.assert_array_equal(pts, env.grasp_points(256))  # deterministic


def test_expert_is_reproducible_from_the_env_seed():
    from lerobot_equicontact.envs import ScriptedExpert

    e = EquiContactEnv(embodiment="floating", cameras=())
    expert = ScriptedExpert(e)
    runs = []
    for _ in range(2):
        obs, _ = e.reset(seed=42)
        expert.reset()
        runs.append(np.stack([expert.act(obs) for _ in range(3)]))
    np.testing.assert_array_equal(runs[0], runs[1])


def test_ee_frame_policy_loop_through_env_processors():
    """policy_frame="ee": LeRobot's rollout order (preprocess_observation -> env preprocessor ->
    policy -> env postprocessor -> env.step) with the expert's actions re-expressed in the EE frame
    as a stand-in policy; the episode must succeed exactly as in the world frame."""
    pytest.importorskip("lerobot_equicontact.processors.env_processors")
    import torch
    from lerobot.envs.utils import preprocess_observation

    from lerobot_equicontact.envs import ScriptedExpert
    from lerobot_equicontact.envs.configs import EquiContactEnvConfig

    cfg = EquiContactEnvConfig(embodiment="floating", cameras=[], policy_frame="ee", episode_length=200)
    vec = cfg.create_envs(1)["equicontact_pih"][0]
    pre, post = cfg.get_env_processors()
    obs, _ = vec.reset(seed=0)
    env = vec.envs[0].unwrapped
    expert = ScriptedExpert(env, seed=0)
    success = False
    for _ in range(200):
        o = pre(preprocess_observation(obs))
        assert o["observation.state"].shape == (1, 12)  # [GCEV, wrench]
        a = expert.act().astype(np.float64)
        rel = geo.pose_to_pos_rotvec(geo.se3_inverse(env.ee_pose()) @ geo.pos_rot6d_to_pose(a[:9]))
        world = post({"action": torch.tensor(np.concatenate([rel, np.log10(a[9:])])[None], dtype=torch.float32)})["action"]
        np.testing.assert_allclose(world.numpy()[0][:3], a[:3], atol=1e-5)
        obs, _, term, trunc, info = vec.step(world.numpy())
        if term[0] or trunc[0]:
            success = bool(np.asarray(info["final_info"]["is_success"])[0])
            break
    vec.close()
    assert success
