"""Bad inputs to the peg-in-hole env and its LeRobot config: each raises one ``UserError`` naming
the field (``--env.<field>`` for the config, the keyword / reset option for the env) and what
is accepted, instead of running with silently wrong values."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402
from lerobot_equicontact.envs.configs import EquiContactEnvConfig  # noqa: E402
from lerobot_equicontact.errors import UserError  # noqa: E402

TINY_EDF = dict(hidden_irreps="4x0e+2x1o+1x2e", field_irreps="4x0e+2x1o+1x2e", num_nodes=48, k_neighbors=8,
                k_query=8, radial_hidden=16, score_hidden=32, num_samples=6, num_steps=4, trim=1)


@pytest.fixture(scope="module")
def env():
    e = EquiContactEnv(embodiment="floating", cameras=(), render_size=64)
    yield e
    e.close()


# ----------------------------------------------------------------------------- EnvConfig (--env.*)
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"image_size": 0}, r"--env\.image_size: expected an integer 16\.\.640"),
        ({"image_size": 32.5}, r"--env\.image_size: expected an integer"),
        ({"fps": 20}, r"--env\.fps: the env steps at a fixed 30 Hz"),
        ({"fps": 0}, r"--env\.fps: expected an integer >= 1"),
        ({"episode_length": -1}, r"--env\.episode_length: expected an integer >= 1"),
        ({"episode_length": 0}, r"--env\.episode_length"),
        ({"max_parallel_tasks": 0}, r"--env\.max_parallel_tasks"),
        ({"preset": "moon"}, r"--env\.preset: unknown 'moon'; choose one of 'flat_in_dist', 'flat_ood'"),
        ({"task": "place"}, r"--env\.task: unknown 'place'; choose one of 'insert', 'pick'"),
        ({"embodiment": "humanoid"}, r"--env\.embodiment: unknown 'humanoid'; choose one of 'arm', 'floating'"),
        ({"controller": "pid"}, r"--env\.controller: unknown 'pid'; choose one of 'gac', 'stiff'"),
        ({"action_type": "joints"}, r"--env\.action_type: unknown 'joints'"),
        ({"policy_frame": "base"}, r"--env\.policy_frame: unknown 'base'"),
        ({"policy_frame": "ee", "action_type": "pose"}, r"--env\.policy_frame=ee needs --env\.action_type=pose_gains"),
        ({"task": "pick", "policy_frame": "world_wrench"}, r"--env\.policy_frame=world_wrench with --env\.task=pick"),
        ({"peg_shape": "star"}, r"--env\.peg_shape: unknown 'star'; choose one of 'square', 'round'"),
        ({"cameras": ["top"]}, r"--env\.cameras: unknown camera 'top'; choose from 'wrist_left'"),
        ({"cameras": ["wrist_left", "wrist_left"]}, r"--env\.cameras: camera 'wrist_left' is listed twice"),
        ({"reference": "foo"}, r"--env\.reference: unknown reference 'foo'; choose one of 'ground_truth', 'noisy', "
                               r"'registration', 'diffedf:"),
        ({"reference": "diffedf:"}, r"--env\.reference: 'diffedf:' names no checkpoint.*user/name"),
        ({"reference": "diffedf"}, r"--env\.reference: 'diffedf' names no checkpoint"),
        ({"task": "pick", "reference": "registration"}, r"--env\.peg_reference: task='pick' estimates the free peg"),
        ({"task": "wipe", "reference": "registration"}, r"--env\.reference: task='wipe' needs a provider"),
        ({"task": "pick", "reference": "registration", "peg_reference": "noisy"},
         r"--env\.peg_reference: only a Diff-EDF model estimates the free peg"),
        ({"reference_position_noise": float("nan")}, r"--env\.reference_position_noise: expected a finite number >= 0"),
        ({"reference_position_noise": -0.01}, r"--env\.reference_position_noise"),
        ({"reference_rotation_noise_deg": 270.0}, r"--env\.reference_rotation_noise_deg: .*<= 180"),
        ({"clearance": 0.0}, r"--env\.clearance: expected a finite number > 0 and <= 0\.01"),
        ({"clearance": float("inf")}, r"--env\.clearance"),
        ({"wrench_noise_std": -1.0}, r"--env\.wrench_noise_std: expected a finite number >= 0"),
        ({"wrench_noise_std": float("nan")}, r"--env\.wrench_noise_std"),
        ({"render_mode": "human"}, r"--env\.render_mode: unknown 'human'; choose one of 'rgb_array'"),
        ({"distractors": "no"}, r"--env\.distractors: expected true or false, got 'no'"),
        ({"clip_actions": 1}, r"--env\.clip_actions: expected true or false"),
    ],
)
def test_envconfig_bad_field_raises_naming_the_flag(kwargs, match):
    with pytest.raises(UserError, match=match):
        EquiContactEnvConfig(**kwargs)


def test_envconfig_valid_fields_still_build():
    cfg = EquiContactEnvConfig(image_size=32.0, cameras=["wrist_right"], reference="diffedf:user/name")
    assert cfg.image_size == 32 and isinstance(cfg.image_size, int)
    assert cfg.features["pixels/wrist_right"].shape == (32, 32, 3)
    assert EquiContactEnvConfig(task=None).task == "insert"  # LeRobot's default / legacy value


def test_envconfig_bad_field_fails_when_draccus_parses_the_flags():
    """What ``lerobot-eval --env.image_size=0`` does: draccus builds the config, ``__post_init__``
    raises, and the ``UserError`` naming the flag is the cause of draccus's ParsingError."""
    import draccus

    with pytest.raises(Exception) as exc:
        draccus.parse(EquiContactEnvConfig, args=["--image_size=0"])
    cause = exc.value if isinstance(exc.value, UserError) else exc.value.__cause__
    assert isinstance(cause, UserError) and "--env.image_size" in str(cause)


def test_envconfig_diffedf_missing_directory_names_the_flag_and_the_directory(tmp_path):
    missing = tmp_path / "no_such_edf"
    with pytest.raises(UserError) as exc:
        EquiContactEnvConfig(reference=f"diffedf:{missing}")
    msg = str(exc.value)
    assert msg.startswith("--env.reference:") and str(missing) in msg and "does not exist" in msg
    assert "user/name" in msg and "Repo id" not in msg
    assert isinstance(exc.value, FileNotFoundError)  # also what huggingface_hub raises for a missing checkpoint


# ----------------------------------------------------------------------------- env keyword arguments
@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"render_size": 0}, r"render_size: expected an integer 16\.\.4096 pixels, got 0"),
        ({"render_size": -64}, r"render_size"),
        ({"image_size": 0}, r"image_size: expected an integer 16\.\.640"),
        ({"safety_force_limit": float("nan")}, r"safety_force_limit: expected a finite number > 0 N"),
        ({"safety_force_limit": float("inf")}, r"safety_force_limit"),
        ({"safety_force_limit": 0.0}, r"safety_force_limit"),
        ({"safety_force_limit": -30.0}, r"safety_force_limit"),
        ({"max_episode_steps": -5}, r"max_episode_steps: expected an integer >= 1"),
        ({"max_episode_steps": 2.5}, r"max_episode_steps"),
        ({"clearance": float("nan")}, r"clearance: expected a finite number > 0"),
        ({"wrench_noise_std": "loud"}, r"wrench_noise_std: expected a finite number"),
        ({"reference_noise": (0.01,)}, r"reference_noise: expected \(position noise in m, rotation noise in deg\)"),
        ({"reference_noise": (-0.01, 8.0)}, r"reference_noise\[0\] \(position noise\)"),
        ({"reference_noise": (0.01, float("nan"))}, r"reference_noise\[1\] \(rotation noise\)"),
        ({"preset": "moon"}, r"preset: unknown 'moon'; choose one of 'flat_in_dist'"),
        ({"embodiment": "humanoid"}, r"embodiment: unknown 'humanoid'; choose one of 'arm', 'floating'"),
        ({"task": "place"}, r"task: unknown 'place'; choose one of 'insert', 'pick'"),
        ({"peg_shape": "star"}, r"peg_shape: unknown 'star'; choose one of 'square', 'round'"),
        ({"cameras": ("wrist_left", "wrist_left")}, r"cameras: camera 'wrist_left' is listed twice"),
        ({"render_mode": "human"}, r"render_mode: unknown 'human'"),
        ({"reference": "foo"}, r"reference: unknown reference 'foo'; choose one of 'ground_truth'"),
        ({"reference": "diffedf:"}, r"reference: 'diffedf:' names no checkpoint"),
        ({"task": "pick", "reference": "diffedf:user/name"}, r"peg_reference: task='pick' estimates the free peg"),
        ({"task": "screw", "reference": "diffedf:user/name"}, r"reference: task='screw' needs a provider"),
    ],
)
def test_env_bad_constructor_argument_raises_user_error(kwargs, match):
    with pytest.raises(UserError, match=match):
        EquiContactEnv(**{"embodiment": "floating", "cameras": (), **kwargs})


def test_env_diffedf_missing_directory(tmp_path):
    missing = tmp_path / "edf_ckpt"
    with pytest.raises(UserError, match=r"reference \(--env\.reference\): the checkpoint directory .* does not exist") as exc:
        EquiContactEnv(embodiment="floating", cameras=(), reference=f"diffedf:{missing}")
    assert str(missing) in str(exc.value) and "user/name" in str(exc.value)


@pytest.mark.parametrize("make", ["file", "empty_dir"])
def test_env_diffedf_path_that_is_not_a_checkpoint(tmp_path, make):
    p = tmp_path / "edf"
    if make == "file":
        p.write_text("{}")
        match = r"is a file; name the checkpoint directory"
    else:
        p.mkdir()
        match = r"is not a Diff-EDF checkpoint \(no config\.json or model\.safetensors\)"
    with pytest.raises(UserError, match=match):
        EquiContactEnv(embodiment="floating", cameras=(), reference=f"diffedf:{p}")


def test_provider_hub_id_offline_and_uncached_says_so(monkeypatch, tmp_path):
    import huggingface_hub.constants as hub_constants

    from lerobot_equicontact.reference.diffedf import DiffEDFReference

    monkeypatch.chdir(tmp_path)  # 'someone/edf' is not a local folder here
    monkeypatch.setattr(hub_constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(hub_constants, "HF_HUB_CACHE", str(tmp_path / "empty_cache"))
    with pytest.raises(UserError, match=r"--env\.reference.*'someone/edf' is not a local directory and the Hub repo "
                                        r"someone/edf is not in the local cache, and HF_HUB_OFFLINE is set") as exc:
        DiffEDFReference.from_pretrained("someone/edf", field="reference (--env.reference)")
    assert isinstance(exc.value, FileNotFoundError)


def test_relative_user_name_folder_that_exists_is_loaded_as_a_path(monkeypatch, tmp_path):
    import torch

    from lerobot_equicontact.reference.diffedf import DiffEDFConfig, DiffEDFModel, DiffEDFReference

    torch.manual_seed(0)
    DiffEDFReference(DiffEDFModel(DiffEDFConfig(**TINY_EDF)).eval()).save_pretrained(tmp_path / "me" / "edf")
    monkeypatch.chdir(tmp_path)
    env = EquiContactEnv(embodiment="floating", cameras=(), reference="diffedf:me/edf")  # exists: a folder, not a Hub id
    try:
        assert isinstance(env.reference_provider, DiffEDFReference)
    finally:
        env.close()


# ----------------------------------------------------------------------------- reset options
@pytest.mark.parametrize("key", ["platform_pose", "start_pose"])
def test_reset_batched_pose_names_the_expected_shape(env, key):
    batch = np.stack([np.eye(4), np.eye(4)])
    with pytest.raises(UserError, match=rf"options\['{key}'\]: expected one 4x4 homogeneous pose .*got shape \(2, 4, 4\) "
                                        r"\(a batch: pass one pose per reset\)"):
        env.reset(seed=0, options={key: batch})


def test_reset_non_rigid_pose_raises_user_error(env):
    sheared = np.eye(4)
    sheared[0, 1] = 0.5
    with pytest.raises(UserError, match=r"options\['platform_pose'\].*rigid transform"):
        env.reset(seed=0, options={"platform_pose": sheared})


def test_reset_unknown_preset_lists_the_choices(env):
    with pytest.raises(UserError, match=r"options\['preset'\]: unknown 'moon'; choose one of .*'x135', 'random'"):
        env.reset(seed=0, options={"preset": "moon"})


@pytest.mark.parametrize("p, depth_mm", [([0.04, 0.0, 0.0045], 4.5), ([0.04, 0.0, 0.001], 1.0), ([0.0008, 0.0, 0.0045], 0.3)])
def test_reset_start_pose_inside_the_board_raises(env, p, depth_mm):
    """Before: accepted; the first steps pushed the peg out of the board with ~180 N and the
    episode could be reported as a success."""
    start = geo.make_pose(np.eye(3), np.array(p))
    with pytest.raises(UserError, match=rf"options\['start_pose'\]: the tool starts {depth_mm} mm inside the board"):
        env.reset(seed=0, options={"start_pose": start})


@pytest.mark.parametrize("p", [[0.04, 0.0, 0.0], [0.0, 0.0, 0.0045], [0.0, 0.0, -0.03]])
def test_reset_start_pose_on_the_surface_or_in_the_hole_is_accepted(env, p):
    start = geo.make_pose(np.eye(3), np.array(p))
    _, info = env.reset(seed=0, options={"start_pose": start})
    np.testing.assert_allclose(info["start_pose"], start)


def test_reset_pick_peg_inside_the_board_raises():
    e = EquiContactEnv(embodiment="floating", task="pick", cameras=())
    try:
        inside = geo.make_pose(np.eye(3), np.array([0.04, 0.0, 0.01]))
        with pytest.raises(UserError, match=r"options\['peg_pose'\]: the free peg starts 10\.0 mm inside the board"):
            e.reset(seed=0, options={"peg_pose": inside})
        e.reset(seed=0)  # the sampled peg pose stands on the surface
    finally:
        e.close()
