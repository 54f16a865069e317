"""The wrist localizer and G-CompACT's reference refiner (issue #13).

Rendered frames carry the true reference in the EE frame; the localizer trains, saves and reloads
to the same outputs; the refiner step replaces the GCEV by the cameras' estimate at deployment only,
keeps the given frame outside its gate, survives the pre-processor's save/load; `attach-localizer`
adds and removes it from a checkpoint (one-line errors for bad input); `train-localizer` runs.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest
import torch
from lerobot.lerobot_types import TransitionKey
from lerobot.processor import PolicyProcessorPipeline

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.datasets import schema
from lerobot_equicontact.errors import UserError
from lerobot_equicontact.policies.gcompact.localizer import (
    LocalizerConfig,
    WristLocalizer,
    load_localizer,
    save_localizer,
    train_localizer,
)
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy
from lerobot_equicontact.policies.gcompact.processor_gcompact import make_gcompact_pre_post_processors
from lerobot_equicontact.policies.gcompact.refiner import WristReferenceRefinerStep
from lerobot_equicontact.processors import frames

from test_gcompact_aux_reference import IMG, observation, stats, tiny_config  # noqa: E402

torch.set_num_threads(1)
SIZE = IMG[-1]


@pytest.fixture(scope="module")
def rendered():
    from lerobot_equicontact.envs.wrist_frames import render_wrist_frames

    return render_wrist_frames(24, image_size=SIZE, seed=3)


@pytest.fixture(scope="module")
def localizer_dir(tmp_path_factory, rendered):
    model = train_localizer(rendered.images, rendered.labels, LocalizerConfig(image_size=SIZE, channels=(8, 8, 8, 8), hidden=16),
                            steps=3, batch_size=4, log=lambda s: None)
    return save_localizer(model, tmp_path_factory.mktemp("loc") / "localizer")


def test_frames_are_labelled_with_the_reference_in_the_ee_frame(rendered):
    assert rendered.images.shape == (24, 2, SIZE, SIZE, 3) and rendered.images.dtype == np.uint8
    # g = g_ref @ view  =>  g^-1 g_ref = view^-1, whatever the platform pose
    expected = geo.pose_to_pos_rot6d(geo.se3_inverse(rendered.views))
    np.testing.assert_allclose(rendered.labels, expected, atol=2e-5)
    assert rendered.images.std() > 10  # the cameras see something
    heights = -rendered.views[:, 2, 3]
    assert (heights < 0).any() and (heights > 0.005).any()  # in-hole and above-the-hole views


def test_localizer_learns_and_round_trips(tmp_path, rendered):
    config = LocalizerConfig(image_size=SIZE, channels=(8, 8, 8, 8), hidden=32)
    x = torch.from_numpy(rendered.images).permute(0, 1, 4, 2, 3).float() / 255
    y = torch.from_numpy(rendered.labels)
    untrained = WristLocalizer(config).eval()
    with torch.no_grad():
        before = (untrained.raw(x) - untrained.scaled_target(y)).abs().mean()
    model = train_localizer(rendered.images, rendered.labels, config, steps=60, batch_size=8, lr=3e-3,
                            val_fraction=0.1, log=lambda s: None)
    with torch.no_grad():
        after = (model.raw(x) - model.scaled_target(y)).abs().mean()
    assert after < 0.7 * before  # it fits its frames
    assert {"rmse_x_mm", "rmse_angle_deg", "val_frames"} <= set(model.config.metrics)
    loaded = load_localizer(save_localizer(model, tmp_path / "loc"))
    with torch.no_grad():
        torch.testing.assert_close(loaded(x[:4]), model(x[:4]))
    assert loaded.config.metrics == json.loads(json.dumps(model.config.metrics))


def test_load_localizer_missing_folder_is_one_user_error(tmp_path):
    with pytest.raises(UserError, match="train-localizer"):
        load_localizer(tmp_path / "nothing", "--policy.wrist_localizer")


def _deploy_obs(seed=0, batch=2):
    obs = observation(batch, seed)
    obs[schema.STATE] = torch.cat([frames.gcev_from_ee_pose_in_ref(obs[schema.EE_POSE_IN_REF]).float(),
                                   torch.randn(batch, 6)], -1)
    return obs


def _prediction(step, obs):
    images = torch.stack([obs[k] for k in step.image_keys], 1)
    with torch.no_grad():
        return step.model(images).double()


def test_refiner_replaces_the_gcev_by_the_cameras_estimate(localizer_dir):
    step = WristReferenceRefinerStep.from_localizer(load_localizer(localizer_dir))
    obs = _deploy_obs()
    pred = _prediction(step, obs)  # g^-1 g_ref as the cameras see it
    h = geo.pos_rot6d_to_pose(pred)
    # a given reference 8 mm / 5 deg away from the cameras' one: inside the gate
    delta = geo.make_pose(geo.rotvec_to_matrix(np.deg2rad([0.0, 5.0, 0.0])), np.array([0.008, 0.0, 0.0]))
    given = geo.se3_inverse(h.numpy() @ geo.se3_inverse(delta))  # g_ref_given^-1 g with g_ref_given = g_ref_cam delta^-1
    obs[schema.EE_POSE_IN_REF] = torch.as_tensor(geo.pose_to_pos_rot6d(given), dtype=torch.float32)
    obs[schema.STATE][:, :6] = frames.gcev_from_ee_pose_in_ref(obs[schema.EE_POSE_IN_REF]).float()
    out = step({TransitionKey.OBSERVATION: obs})[TransitionKey.OBSERVATION]
    expected_in_ref = geo.pose_to_pos_rot6d(geo.se3_inverse(h.numpy()))
    np.testing.assert_allclose(out[schema.EE_POSE_IN_REF].numpy(), expected_in_ref, atol=1e-5)
    expected_gcev = frames.gcev_from_ee_pose_in_ref(torch.as_tensor(expected_in_ref, dtype=torch.float32))
    torch.testing.assert_close(out[schema.STATE][:, :6], expected_gcev, atol=1e-5, rtol=0)
    torch.testing.assert_close(out[schema.STATE][:, 6:], obs[schema.STATE][:, 6:])  # the wrench is untouched
    assert not torch.allclose(out[schema.STATE][:, :6], obs[schema.STATE][:, :6], atol=1e-3)
    assert step.stats == {"refined": 2, "kept": 0}


def test_refiner_keeps_the_given_frame_outside_its_gate_and_ignores_training_batches(localizer_dir):
    step = WristReferenceRefinerStep.from_localizer(load_localizer(localizer_dir), max_position_correction=0.01)
    obs = _deploy_obs(seed=1)
    h = geo.pos_rot6d_to_pose(_prediction(step, obs)).numpy()
    far = geo.make_pose(np.eye(3), np.array([0.0, 0.03, 0.0]))  # 3 cm away from the cameras' frame
    near = geo.make_pose(np.eye(3), np.array([0.004, 0.0, 0.0]))
    given = np.stack([geo.se3_inverse(h[0] @ far), geo.se3_inverse(h[1] @ near)])
    obs[schema.EE_POSE_IN_REF] = torch.as_tensor(geo.pose_to_pos_rot6d(given), dtype=torch.float32)
    out = step({TransitionKey.OBSERVATION: dict(obs)})[TransitionKey.OBSERVATION]
    torch.testing.assert_close(out[schema.STATE][0], obs[schema.STATE][0])  # kept
    assert not torch.allclose(out[schema.STATE][1, :6], obs[schema.STATE][1, :6], atol=1e-3)  # refined
    assert step.stats == {"refined": 1, "kept": 1}
    batch = {TransitionKey.OBSERVATION: dict(obs), TransitionKey.ACTION: torch.zeros(2, 5, 12)}
    assert step(batch)[TransitionKey.OBSERVATION][schema.STATE] is obs[schema.STATE]


def test_policy_option_puts_the_step_in_the_saved_preprocessor(tmp_path, localizer_dir):
    config = tiny_config(wrist_localizer=str(localizer_dir))
    pre, post = make_gcompact_pre_post_processors(config, stats())
    assert any(isinstance(s, WristReferenceRefinerStep) for s in pre.steps)
    pre.save_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    # the checkpoint no longer needs the localizer folder
    reloaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="policy_preprocessor.json")
    step = next(s for s in reloaded.steps if isinstance(s, WristReferenceRefinerStep))
    original = next(s for s in pre.steps if isinstance(s, WristReferenceRefinerStep))
    obs = _deploy_obs(seed=2)
    torch.testing.assert_close(_prediction(step, obs), _prediction(original, obs))
    policy = GCompactPolicy(config).eval()
    action = policy.select_action(reloaded(obs))
    assert action.shape == (2, 12) and torch.isfinite(action).all()


def test_policy_option_checks_task_and_cameras(localizer_dir):
    with pytest.raises(UserError, match="task"):
        make_gcompact_pre_post_processors(tiny_config(wrist_localizer=str(localizer_dir), task="wipe"), stats())


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "lerobot_equicontact.cli.main", *args], capture_output=True, text=True,
                          env={**os.environ, "HF_HUB_OFFLINE": "1"})


def test_attach_localizer_cli_adds_and_removes_the_step(tmp_path, localizer_dir):
    config = tiny_config()
    policy = GCompactPolicy(config)
    ckpt = tmp_path / "pretrained_model"
    policy.save_pretrained(ckpt)
    pre, post = make_gcompact_pre_post_processors(config, stats())
    pre.save_pretrained(ckpt)
    post.save_pretrained(ckpt)
    r = _cli("attach-localizer", "--policy", str(ckpt), "--localizer", str(localizer_dir), "--output-dir", str(tmp_path / "with"))
    assert r.returncode == 0, r.stderr
    names = [s["registry_name"] for s in json.loads((tmp_path / "with" / "policy_preprocessor.json").read_text())["steps"]]
    assert names.index("equicontact_wrist_reference_refiner") == names.index("equicontact/policy_input_check") + 1
    assert json.loads((tmp_path / "with" / "config.json").read_text())["wrist_localizer"] == str(Path(localizer_dir).resolve())
    assert (tmp_path / "with" / "model.safetensors").read_bytes() == (ckpt / "model.safetensors").read_bytes()
    loaded = GCompactPolicy.from_pretrained(tmp_path / "with")
    assert loaded.config.wrist_localizer == str(Path(localizer_dir).resolve())
    r = _cli("attach-localizer", "--policy", str(tmp_path / "with"), "--detach", "--output-dir", str(tmp_path / "without"))
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "without" / "policy_preprocessor.json").read_text()
    assert "wrist_reference_refiner" not in text
    # user errors: one line, exit 2, nothing written
    for args, needle in ((("--policy", str(tmp_path / "nope"), "--localizer", str(localizer_dir), "--output-dir", str(tmp_path / "x")), "not a policy checkpoint"),
                         (("--policy", str(ckpt), "--localizer", str(localizer_dir), "--output-dir", str(tmp_path / "with")), "exists"),
                         (("--policy", str(ckpt), "--localizer", str(tmp_path / "nope"), "--output-dir", str(tmp_path / "y")), "train-localizer")):
        r = _cli("attach-localizer", *args)
        assert r.returncode == 2 and needle in r.stderr and "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


def test_train_localizer_cli(tmp_path):
    out = tmp_path / "loc"
    r = _cli("train-localizer", "--output-dir", str(out), "--frames", "12", "--steps", "2", "--batch-size", "4",
             "--image-size", "32", "--threads", "1")
    assert r.returncode == 0, r.stderr[-2000:]
    assert "held-out" in r.stdout
    model = load_localizer(out)
    assert model.config.image_size == 32 and model.config.metrics["frames"] == 12


def test_refiner_averages_the_correction_over_the_episode_and_restarts_with_the_policy(localizer_dir):
    from lerobot_equicontact.policies.gcompact.refiner import new_episode

    step = WristReferenceRefinerStep.from_localizer(load_localizer(localizer_dir), min_view_distance=-1.0)  # every frame counts
    obs = _deploy_obs(seed=4, batch=1)
    h = geo.pos_rot6d_to_pose(_prediction(step, obs)).numpy()[0]
    deltas = [geo.make_pose(np.eye(3), np.array([x, 0.0, 0.0])) for x in (0.004, 0.008)]
    outs = []
    new_episode()
    for d in deltas:  # the same images, given frames 4 mm and 8 mm off the cameras' frame: corrections 4 mm, 8 mm
        o = dict(obs)
        o[schema.EE_POSE_IN_REF] = torch.as_tensor(geo.pose_to_pos_rot6d(geo.se3_inverse(h @ d))[None], dtype=torch.float32)
        outs.append(step({TransitionKey.OBSERVATION: o})[TransitionKey.OBSERVATION])
    # given frame = g_ref_cam @ d, so each frame's correction is d^-1. First frame: its own correction,
    # i.e. exactly the cameras' frame; second: the mean correction x(-6 mm) applied to the 8 mm-off frame,
    # i.e. g_ref' = g_ref_cam @ x(+2 mm), in the EE frame g^-1 g_ref' = h @ x(+2 mm)
    first = geo.pos_rot6d_to_pose(outs[0][schema.EE_POSE_IN_REF].double().numpy()[0])  # g_ref'^-1 g
    np.testing.assert_allclose(first, geo.se3_inverse(h), atol=1e-5)
    second = geo.pos_rot6d_to_pose(outs[1][schema.EE_POSE_IN_REF].double().numpy()[0])
    np.testing.assert_allclose(geo.se3_inverse(second), h @ geo.make_pose(np.eye(3), np.array([0.002, 0.0, 0.0])), atol=1e-5)
    new_episode()  # the policy's reset: the average restarts, the 8 mm frame alone is corrected exactly
    o = dict(obs)
    o[schema.EE_POSE_IN_REF] = torch.as_tensor(geo.pose_to_pos_rot6d(geo.se3_inverse(h @ deltas[1]))[None], dtype=torch.float32)
    again = step({TransitionKey.OBSERVATION: o})[TransitionKey.OBSERVATION]
    np.testing.assert_allclose(geo.pos_rot6d_to_pose(again[schema.EE_POSE_IN_REF].double().numpy()[0]), geo.se3_inverse(h), atol=1e-5)


def test_policy_reset_starts_a_new_refiner_episode():
    from lerobot_equicontact.policies.gcompact import refiner

    policy = GCompactPolicy(tiny_config())
    before = refiner._EPISODE[0]
    policy.reset()
    assert refiner._EPISODE[0] == before + 1
