"""G-CompACT input validation: config values, unbatched training samples, the feature check of
lerobot-train (dataset features) vs lerobot-eval (env features), and observations that do not fit
the checkpoint (image size, cameras, state width, NaN) at the first call."""

import os
import subprocess
import sys
from types import SimpleNamespace

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import pytest  # noqa: E402
import torch  # noqa: E402
from lerobot.configs import FeatureType, PolicyFeature  # noqa: E402

from lerobot_equicontact.datasets import schema  # noqa: E402
from lerobot_equicontact.errors import UserError  # noqa: E402
from lerobot_equicontact.policies.gcompact.configuration_gcompact import GCompactConfig  # noqa: E402
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy  # noqa: E402
from lerobot_equicontact.policies.gcompact.processor_gcompact import make_gcompact_pre_post_processors  # noqa: E402

from test_gcompact import CAMS, IMG, make_policy, observation, tiny_config, training_batch  # noqa: E402

torch.set_num_threads(1)

LEROBOT_EVAL = os.path.join(os.path.dirname(sys.executable), "lerobot-eval")


def stats(action_dim=12):
    out = {schema.STATE: {"mean": torch.zeros(12), "std": torch.full((12,), 2.0)},
           schema.ACTION: {"mean": torch.zeros(action_dim), "std": torch.ones(action_dim)}}
    for k in CAMS:
        out[k] = {"mean": torch.full((3, 1, 1), 0.5), "std": torch.full((3, 1, 1), 0.25)}
    return out


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A tiny saved G-CompACT (32x32 cameras, state 12, action 12) with its pre/post-processors."""
    path = tmp_path_factory.mktemp("gcompact_ckpt")
    policy = make_policy()
    policy.train()
    policy.forward(training_batch())  # stores the prompt embedding
    policy.save_pretrained(path)
    pre, post = make_gcompact_pre_post_processors(policy.config, stats())
    pre.save_pretrained(path), post.save_pretrained(path)
    return path


def load_checkpoint(path):
    from lerobot.policies.factory import make_pre_post_processors

    policy = GCompactPolicy.from_pretrained(path)
    pre, post = make_pre_post_processors(
        policy.config, pretrained_path=str(path), preprocessor_overrides={"device_processor": {"device": "cpu"}}
    )
    return policy, pre, post


# -- item 3: config values that used to fail late or silently ---------------------------------------


@pytest.mark.parametrize(
    "overrides, match",
    [
        (dict(chunk_size=0, n_action_steps=0, temporal_ensemble_coeff=None), r"--policy\.chunk_size must be an integer >= 1"),
        (dict(chunk_size=-3, n_action_steps=-5, temporal_ensemble_coeff=None), r"--policy\.chunk_size"),
        (dict(n_action_steps=0, temporal_ensemble_coeff=None), r"--policy\.n_action_steps must be an integer >= 1"),
        (dict(dim_model=32, n_heads=3), r"--policy\.dim_model \(32\) must be a multiple of --policy\.n_heads"),
        (dict(dim_model=30, n_heads=3), r"--policy\.dim_model \(30\) must be a multiple of 4"),
        (dict(dim_feedforward=0), r"--policy\.dim_feedforward"),
        (dict(n_encoder_layers=0), r"--policy\.n_encoder_layers"),
        (dict(n_decoder_layers=0), r"--policy\.n_decoder_layers"),
        (dict(n_vae_encoder_layers=0), r"--policy\.n_vae_encoder_layers.*use_vae=false"),
        (dict(latent_dim=0), r"--policy\.latent_dim"),
        (dict(feedforward_activation="tanh"), r"--policy\.feedforward_activation"),
        (dict(dropout=1.0), r"--policy\.dropout must be a finite number >= 0.0 and < 1.0"),
        (dict(dropout=-0.1), r"--policy\.dropout"),
        (dict(kl_weight=-1.0), r"--policy\.kl_weight"),
        (dict(optimizer_lr=0.0), r"--policy\.optimizer_lr must be a finite number > 0"),
        (dict(optimizer_lr_backbone=-1e-5), r"--policy\.optimizer_lr_backbone"),
        (dict(reference_noise_position=float("inf")), r"--policy\.reference_noise_position"),
        (dict(reference_noise_rotation_deg=-1.0), r"--policy\.reference_noise_rotation_deg"),
        (dict(normalized_noise_std=float("nan")), r"--policy\.normalized_noise_std"),
        (dict(temporal_ensemble_coeff=float("nan")), r"--policy\.temporal_ensemble_coeff"),
        (dict(fixed_gains=[float("inf")] * 6), r"--policy\.fixed_gains must be 6 finite positive"),
        (dict(text_embedding_dim=0), r"--policy\.text_embedding_dim"),
    ],
)
def test_config_rejects_values_that_would_fail_late_or_silently(overrides, match):
    with pytest.raises(UserError, match=match):
        tiny_config(**overrides)


def test_lerobot_train_parser_reports_a_non_positive_chunk_size():
    """``lerobot-train --policy.type=gcompact --policy.chunk_size=0``: refused while parsing the
    command line (it used to reach the data loader and fail with an IndexError)."""
    import draccus
    from lerobot.configs.train import TrainPipelineConfig

    args = ["--policy.type=gcompact", "--policy.chunk_size=0", "--policy.n_action_steps=0",
            "--policy.temporal_ensemble_coeff=null", "--policy.device=cpu", "--dataset.repo_id=local/x"]
    with pytest.raises(Exception) as err:
        draccus.parse(TrainPipelineConfig, args=args)
    chain, e = [], err.value
    while e is not None:
        chain.append(str(e))
        e = e.__cause__ or e.__context__
    assert any("--policy.chunk_size must be an integer >= 1" in m for m in chain), chain


def test_camera_features_must_be_rgb_channels_first():
    inputs = {schema.STATE: PolicyFeature(FeatureType.STATE, (12,)),
              schema.EE_POSE_IN_REF: PolicyFeature(FeatureType.STATE, (9,)),
              CAMS[0]: PolicyFeature(FeatureType.VISUAL, (1, 32, 32)),
              CAMS[1]: PolicyFeature(FeatureType.VISUAL, (1, 32, 32))}
    cfg = tiny_config()
    cfg.input_features = inputs
    with pytest.raises(UserError, match=r"observation\.images\.wrist_left.*\(3, H, W\).*\(1, 32, 32\)"):
        cfg.validate_features()


# -- item 4: unbatched samples through the training-time steps ----------------------------------------


def _single_sample():
    batch = training_batch(batch_size=1)
    return {k: v[0] for k, v in batch.items()}  # what dataset[i] gives: no batch dimension


def test_reference_noise_handles_a_single_unbatched_sample(checkpoint):
    """``preprocessor(dataset[0])`` on a checkpoint's pre-processor: LeRobot's batching step batches
    ``observation.state`` but not ``observation.ee_pose_in_ref`` (it used to fail in torch.cat)."""
    _, pre, _ = load_checkpoint(checkpoint)
    assert "ReferenceNoiseStep" in [type(s).__name__ for s in pre.steps]
    sample = _single_sample()
    torch.manual_seed(0)
    out = pre(dict(sample))
    assert out[schema.STATE].shape == (1, 12)
    clean = sample[schema.STATE] / 2.0  # the normalizer's std
    assert not torch.allclose(out[schema.STATE][0, :6], clean[:6])  # the GCEV is re-drawn
    assert torch.allclose(out[schema.STATE][0, 6:], clean[6:])  # the wrench is not


def test_reference_and_normalized_noise_handle_a_single_unbatched_sample():
    cfg = tiny_config(normalized_noise_std=0.02)
    pre, _ = make_gcompact_pre_post_processors(cfg, stats())
    assert [type(s).__name__ for s in pre.steps][-1] == "NormalizedNoiseStep"
    sample = _single_sample()
    out = pre(dict(sample))
    assert out[schema.STATE].shape == (1, 12) and torch.isfinite(out[schema.STATE]).all()
    assert out[schema.ACTION].shape == sample[schema.ACTION].shape
    assert not torch.allclose(out[schema.ACTION], sample[schema.ACTION])


def test_reference_noise_names_a_pose_that_does_not_match_the_state():
    from lerobot_equicontact.processors.steps import ReferenceNoiseStep
    from lerobot.lerobot_types import TransitionKey

    step = ReferenceNoiseStep(seed=0)
    obs = {schema.STATE: torch.zeros(4, 12), schema.EE_POSE_IN_REF: torch.zeros(3, 9)}
    with pytest.raises(ValueError, match=r"observation\.ee_pose_in_ref.*\(3, 9\).*\(4, 9\)"):
        step({TransitionKey.OBSERVATION: obs, TransitionKey.ACTION: torch.zeros(4, 12)})


# -- item 7: which fix the action-shape message names -------------------------------------------------


def _dataset_meta(action_dim):
    """The parts of a LeRobotDatasetMetadata that make_policy reads."""
    img = {"dtype": "video", "shape": (32, 32, 3), "names": ["height", "width", "channels"]}
    features = {
        schema.STATE: {"dtype": "float32", "shape": (12,), "names": None},
        schema.EE_POSE_IN_REF: {"dtype": "float32", "shape": (9,), "names": None},
        schema.ACTION: {"dtype": "float32", "shape": (action_dim,), "names": None},
        **{k: dict(img) for k in CAMS},
    }
    return SimpleNamespace(features=features, stats=stats(action_dim))


def _train_config():
    cfg = tiny_config()
    cfg.input_features, cfg.output_features = {}, {}
    return cfg


def test_training_on_a_world_frame_action_names_the_conversion():
    """lerobot-train: make_policy takes input and output features from the dataset."""
    from lerobot.policies.factory import make_policy

    with pytest.raises(UserError) as err:
        make_policy(_train_config(), ds_meta=_dataset_meta(15))
    msg = str(err.value)
    assert "the dataset's action is (15,)" in msg and "lerobot-equicontact convert" in msg
    assert "policy_frame" not in msg


def test_evaluating_in_the_world_frame_names_the_env_flag(checkpoint):
    """lerobot-eval: make_policy keeps the checkpoint's input features but takes the output
    features from the env, whose world-frame action is 15 wide without --env.policy_frame=ee."""
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_policy

    from lerobot_equicontact.envs.configs import EquiContactEnvConfig

    cfg = PreTrainedConfig.from_pretrained(checkpoint)
    cfg.pretrained_path = checkpoint
    with pytest.raises(UserError) as err:
        make_policy(cfg, env_cfg=EquiContactEnvConfig(image_size=32))
    msg = str(err.value)
    assert "the env's action is (15,)" in msg and "--env.policy_frame=ee" in msg
    assert "convert" not in msg

    cfg = PreTrainedConfig.from_pretrained(checkpoint)
    cfg.pretrained_path = checkpoint
    with pytest.raises(UserError, match=r"env's action is \(13,\).*--env\.task=insert"):
        make_policy(cfg, env_cfg=EquiContactEnvConfig(image_size=32, policy_frame="ee", task="pick"))


def test_action_message_without_a_known_source_names_both_fixes():
    with pytest.raises(UserError) as err:
        tiny_config(action_dim=15).validate_features()
    assert "lerobot-equicontact convert" in str(err.value) and "--env.policy_frame=ee" in str(err.value)


@pytest.mark.skipif(not os.path.exists(LEROBOT_EVAL), reason="lerobot-eval not installed")
@pytest.mark.parametrize(
    "flags, expected",
    [
        ((), "the env's action is (15,). The env runs in the world frame: evaluate an end-effector-frame "
             "G-CompACT with `--env.policy_frame=ee`"),
        (("--env.policy_frame=ee", "--env.image_size=16"),
         "`observation.images.wrist_left` is (3, 16, 16) per sample, the policy was trained on (3, 32, 32) "
         "(C, H, W): evaluate at the training resolution, `--env.image_size=32`"),
    ],
    ids=["world_frame_env", "smaller_images"],
)
def test_lerobot_eval_names_the_env_flag(checkpoint, tmp_path, flags, expected):
    """The real ``lerobot-eval`` on the tiny checkpoint (32x32 cameras)."""
    env = dict(os.environ, HF_HUB_OFFLINE="1", MUJOCO_GL="egl", OMP_NUM_THREADS="1")
    cmd = [LEROBOT_EVAL, f"--policy.path={checkpoint}", "--policy.device=cpu", "--env.type=equicontact_pih",
           "--env.embodiment=floating", "--env.image_size=32", *flags, "--env.episode_length=4", "--eval.n_episodes=1",
           "--eval.batch_size=1", "--eval.use_async_envs=false", f"--output_dir={tmp_path / 'eval'}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode != 0
    assert expected in proc.stderr, proc.stderr[-3000:]


@pytest.mark.skipif(not os.path.exists(LEROBOT_EVAL), reason="lerobot-eval not installed")
def test_lerobot_eval_runs_two_in_process_envs_on_onnxruntime(checkpoint, tmp_path):
    """The CPU budgets' evaluation: two envs in one process (``--eval.batch_size=2
    --eval.use_async_envs=false``) on the onnxruntime backend, two batches of two episodes."""
    import json

    env = dict(os.environ, HF_HUB_OFFLINE="1", MUJOCO_GL="egl", OMP_NUM_THREADS="1")
    cmd = [LEROBOT_EVAL, f"--policy.path={checkpoint}", "--policy.device=cpu", "--policy.inference_backend=onnxruntime",
           "--env.type=equicontact_pih", "--env.embodiment=floating", "--env.image_size=32", "--env.policy_frame=ee",
           "--env.clip_actions=true", "--env.episode_length=4", "--eval.n_episodes=4", "--eval.batch_size=2", "--eval.use_async_envs=false",
           "--seed=1000", f"--output_dir={tmp_path / 'eval'}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    metrics = info["per_task"][0]["metrics"]
    assert len(metrics["successes"]) == len(metrics["sum_rewards"]) == 4
    assert info["overall"]["n_episodes"] == 4


# -- item 9: observations that do not fit the checkpoint ---------------------------------------------


def _bad(obs, **changes):
    return {**{k: v for k, v in obs.items() if k not in changes}, **{k: v for k, v in changes.items() if v is not None}}


CASES = {
    "image_size": (lambda o: _bad(o, **{k: torch.rand(2, 3, 16, 16) for k in CAMS}),
                   r"observation\.images\.wrist_left` is \(3, 16, 16\) per sample, the policy was trained on "
                   r"\(3, 32, 32\).*--env\.image_size=32"),
    "one_camera_size": (lambda o: _bad(o, **{CAMS[1]: torch.rand(2, 3, 24, 24)}),
                        r"observation\.images\.wrist_right` is \(3, 24, 24\).*\(3, 32, 32\).*--env\.image_size=32"),
    "grayscale": (lambda o: _bad(o, **{k: torch.rand(2, 1, 32, 32) for k in CAMS}), r"wrist_left.*\(1, 32, 32\).*3-channel RGB"),
    "channels_last": (lambda o: _bad(o, **{k: torch.rand(2, 32, 32, 3) for k in CAMS}), r"wrist_left.*\(32, 32, 3\).*channels-first"),
    "missing_camera": (lambda o: _bad(o, **{CAMS[1]: None}), r"no `observation\.images\.wrist_right`.*--env\.cameras.*--rename_map"),
    "missing_state": (lambda o: _bad(o, **{schema.STATE: None}), r"no `observation\.state`.*--env\.policy_frame=ee"),
    "world_state": (lambda o: _bad(o, **{schema.STATE: torch.zeros(2, 9)}),
                    r"observation\.state` is \(9,\) per sample \(9 entries, a world-frame pose\).*\(12,\).*--env\.policy_frame=ee"),
    "nan_state": (lambda o: _bad(o, **{schema.STATE: torch.cat([torch.zeros(1, 12), torch.full((1, 12), float("nan"))])}),
                  r"observation\.state` holds NaN/inf \(sample\(s\) \[1\]"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_checkpoint_pipeline_refuses_observations_that_do_not_fit(checkpoint, case):
    """preprocessor -> select_action, as lerobot-eval runs a checkpoint: a clear error at the first call
    (a wrong image size or channel count used to run silently, a wrong state width failed inside
    the normalizer, NaN came out as NaN actions)."""
    policy, pre, _ = load_checkpoint(checkpoint)
    make, match = CASES[case]
    obs = make(observation())
    policy.reset()
    with pytest.raises(UserError, match=match):
        policy.select_action(pre(obs))


@pytest.mark.parametrize("case", ["image_size", "one_camera_size", "nan_state", "missing_camera"])
def test_policy_checks_its_inputs_without_the_check_step(case):
    """The policy checks too: pre-processors saved before the check step, or a hand-made batch."""
    policy = make_policy()
    make, match = CASES[case]
    policy.reset()
    with pytest.raises(UserError, match=match):
        policy.select_action(make(observation()))
    with pytest.raises(UserError, match=match):
        policy.predict_action_chunk(make(observation()))


def test_policy_asks_for_a_batch():
    policy = make_policy()
    with pytest.raises(UserError, match=r"observation\.state` has shape \(12,\), expected a batch.*pre-processor"):
        policy.select_action({k: v[0] for k, v in observation().items()})


def test_fitting_observations_still_run(checkpoint):
    policy, pre, post = load_checkpoint(checkpoint)
    policy.reset()
    action = post(policy.select_action(pre(observation())))
    assert action.shape == (2, 12) and torch.isfinite(action).all()
