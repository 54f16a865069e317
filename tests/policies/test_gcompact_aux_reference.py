"""G-CompACT's auxiliary localization loss (``--policy.aux_reference_weight``, issue #13).

The target step writes the recorded reference in the EE frame on training batches only; the aux
path trains, saves, reloads and acts without any privileged input; the head never changes the
actions; a batch without the target trains with one log line; ``lerobot-train`` runs it end to end.
"""

import logging
import os
import subprocess
import sys
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.lerobot_types import TransitionKey

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.datasets import schema
from lerobot_equicontact.policies.gcompact.configuration_gcompact import GCompactConfig
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy
from lerobot_equicontact.policies.gcompact.processor_gcompact import make_gcompact_pre_post_processors
from lerobot_equicontact.processors.steps import AUX_REFERENCE_TARGET, AuxReferenceTargetStep
from lerobot_equicontact.errors import UserError

torch.set_num_threads(1)

IMG = (3, 32, 32)
CHUNK = 5
CAMS = [schema.image_key(c) for c in schema.WRIST_CAMERAS]


def tiny_config(ee_pose=True, **overrides):
    inputs = {schema.STATE: PolicyFeature(FeatureType.STATE, (12,))}
    if ee_pose:
        inputs[schema.EE_POSE_IN_REF] = PolicyFeature(FeatureType.STATE, (9,))
    inputs.update({k: PolicyFeature(FeatureType.VISUAL, IMG) for k in CAMS})
    kwargs = dict(
        input_features=inputs, output_features={schema.ACTION: PolicyFeature(FeatureType.ACTION, (12,))},
        device="cpu", pretrained_backbone_weights=None, text_encoder=None, dim_model=32, n_heads=2,
        dim_feedforward=64, n_encoder_layers=1, n_vae_encoder_layers=1, latent_dim=4, chunk_size=CHUNK,
    )
    kwargs.update(overrides)
    return GCompactConfig(**kwargs)


def stats():
    out = {schema.STATE: {"mean": torch.zeros(12), "std": torch.full((12,), 2.0)},
           schema.ACTION: {"mean": torch.zeros(12), "std": torch.ones(12)}}
    for k in CAMS:
        out[k] = {"mean": torch.full((3, 1, 1), 0.5), "std": torch.full((3, 1, 1), 0.25)}
    return out


def random_ee_pose_in_ref(n, seed):
    rng = np.random.default_rng(seed)
    g = geo.make_pose(geo.rotvec_to_matrix(rng.normal(scale=0.1, size=(n, 3))), rng.normal(scale=0.02, size=(n, 3)))
    return torch.as_tensor(geo.pose_to_pos_rot6d(g), dtype=torch.float32)


def observation(batch_size=2, seed=0, ee_pose=True):
    g = torch.Generator().manual_seed(seed)
    obs = {schema.STATE: torch.randn(batch_size, 12, generator=g)}
    if ee_pose:
        obs[schema.EE_POSE_IN_REF] = random_ee_pose_in_ref(batch_size, seed)
    for k in CAMS:
        obs[k] = torch.rand(batch_size, *IMG, generator=g)
    return obs


def training_batch(batch_size=2, seed=0, ee_pose=True):
    batch = observation(batch_size, seed, ee_pose)
    g = torch.Generator().manual_seed(seed + 1)
    batch[schema.ACTION] = torch.randn(batch_size, CHUNK, 12, generator=g)
    batch["action_is_pad"] = torch.zeros(batch_size, CHUNK, dtype=torch.bool)
    batch["task"] = [f"task {i}" for i in range(batch_size)]
    return batch


def fit(policy, batch, steps, loss_key, first_grads=()):
    """``steps`` Adam steps on one batch; the named parameters must get a gradient at the first step.
    Returns the logged ``loss_key`` per step and the last step's log."""
    opt = torch.optim.Adam(policy.parameters(), lr=1e-3)
    policy.train()
    losses = []
    for i in range(steps):
        loss, info = policy.forward(batch)
        opt.zero_grad()
        loss.backward()
        if i == 0:
            params = dict(policy.named_parameters())
            for name in first_grads:
                assert params[name].grad is not None and params[name].grad.abs().sum() > 0, name
        opt.step()
        losses.append(info[loss_key])
    return losses, info


def test_target_is_the_clean_reference_in_the_ee_frame_on_training_batches_only():
    h9 = random_ee_pose_in_ref(4, 1)
    step = AuxReferenceTargetStep()
    train = step({TransitionKey.OBSERVATION: {schema.EE_POSE_IN_REF: h9}, TransitionKey.ACTION: torch.zeros(4, 12)})
    target = train[TransitionKey.OBSERVATION][AUX_REFERENCE_TARGET]
    expected = geo.pose_to_pos_rot6d(geo.se3_inverse(geo.pos_rot6d_to_pose(h9.double().numpy())))
    np.testing.assert_allclose(target.numpy(), expected, atol=1e-5)
    deploy = step({TransitionKey.OBSERVATION: {schema.EE_POSE_IN_REF: h9}})
    assert AUX_REFERENCE_TARGET not in deploy[TransitionKey.OBSERVATION]

    # in the G-CompACT pre-processor, the reference noise perturbs the GCEV but not the target
    config = tiny_config(aux_reference_weight=1.0)
    pre, _ = make_gcompact_pre_post_processors(config, stats())
    batch = training_batch(4, 3)
    out = pre(batch)
    ref = geo.pose_to_pos_rot6d(geo.se3_inverse(geo.pos_rot6d_to_pose(batch[schema.EE_POSE_IN_REF].double().numpy())))
    np.testing.assert_allclose(out[AUX_REFERENCE_TARGET].numpy(), ref, atol=1e-5)
    clean_gcev = geo.gcev(geo.pos_rot6d_to_pose(batch[schema.EE_POSE_IN_REF].double().numpy()), np.eye(4))
    assert not np.allclose(out[schema.STATE][:, :6].numpy() * 2.0, clean_gcev, atol=1e-3)  # noisy input (std 2)
    assert AUX_REFERENCE_TARGET not in pre(observation(2, 4))


def test_aux_path_trains_saves_reloads_and_acts_without_privileged_data(tmp_path):
    torch.manual_seed(0)
    config = tiny_config(aux_reference_weight=1.0)
    policy = GCompactPolicy(config)
    pre, post = make_gcompact_pre_post_processors(config, stats())
    # the aux loss reaches the head and, through the projection, the trunk
    losses, info = fit(policy, pre(training_batch(4, 5)), 15, "aux_reference_loss",
                       ("model.aux_reference_head.mlp.0.weight", "model.encoder_img_feat_input_proj.weight"))
    assert {"l1_loss", "aux_reference_loss", "aux_position_err_mm"} <= info.keys()
    assert losses[-1] < 0.5 * losses[0]

    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path), post.save_pretrained(tmp_path)
    loaded = GCompactPolicy.from_pretrained(tmp_path)
    assert loaded.config.aux_reference_weight == 1.0
    state, saved = loaded.state_dict(), policy.state_dict()
    assert any(k.startswith("model.aux_reference_head.") for k in state) and state.keys() == saved.keys()
    for k in saved:
        assert torch.equal(state[k], saved[k]), k

    from lerobot.policies.factory import make_pre_post_processors

    pre2, post2 = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path),
                                           preprocessor_overrides={"device_processor": {"device": "cpu"}})
    obs = {k: v[0] for k, v in observation(1, 6, ee_pose=False).items()}  # no ee_pose_in_ref, no target
    loaded.reset()
    action = post2(loaded.select_action(pre2(obs)))
    assert action.shape == (1, 12) and torch.isfinite(action).all()

    # the head never runs at deployment: the same weights without it give the same actions
    plain = GCompactPolicy(tiny_config(aux_reference_weight=0.0))
    plain.load_state_dict({k: v for k, v in saved.items() if not k.startswith("model.aux_reference_head.")})
    plain.eval(), loaded.eval()
    b = pre2({k: v for k, v in observation(2, 7, ee_pose=False).items()})
    torch.testing.assert_close(plain.predict_action_chunk(b), loaded.predict_action_chunk(b))


def test_without_the_target_training_goes_on_with_one_log_line(caplog):
    config = tiny_config(ee_pose=False, reference_noise=False, aux_reference_weight=1.0)
    policy = GCompactPolicy(config)
    pre, _ = make_gcompact_pre_post_processors(config, stats())
    policy.train()
    with caplog.at_level(logging.WARNING):
        for seed in range(3):
            loss, info = policy.forward(pre(training_batch(2, seed, ee_pose=False)))
            loss.backward()
    assert "aux_reference_loss" not in info and torch.isfinite(loss)
    lines = [r.getMessage() for r in caplog.records if "auxiliary reference loss" in r.getMessage()]
    assert len(lines) == 1 and "WITHOUT" in lines[0]
    # off by default: no head, no step, the checkpoints of before
    default = GCompactPolicy(tiny_config())
    assert default.model.aux_reference_head is None
    assert not any(k.startswith("model.aux_reference_head.") for k in default.state_dict())


@pytest.mark.parametrize("field, value", [("aux_reference_weight", -1.0), ("aux_reference_position_scale", 0.0),
                                          ("aux_reference_rotation_scale_deg", float("nan"))])
def test_bad_aux_values_name_the_flag(field, value):
    with pytest.raises(UserError, match=f"--policy.{field}"):
        tiny_config(**{field: value})


def make_ee_dataset(root: Path, episodes=2, frames=8):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    image = {"dtype": "image", "shape": (32, 32, 3), "names": ["height", "width", "channels"]}
    features = {
        schema.STATE: {"dtype": "float32", "shape": (schema.EE_STATE_DIM,), "names": None},
        schema.EE_POSE_IN_REF: {"dtype": "float32", "shape": (schema.WORLD_POSE_DIM,), "names": None},
        **{k: dict(image) for k in CAMS},
        schema.ACTION: {"dtype": "float32", "shape": (schema.EE_ACTION_DIM,), "names": None},
    }
    ds = LeRobotDataset.create("local/gcompact_aux_tiny", fps=schema.FPS, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for ep in range(episodes):
        h = random_ee_pose_in_ref(frames, ep).numpy()
        for i in range(frames):
            ds.add_frame({
                schema.STATE: rng.normal(size=12).astype(np.float32), schema.EE_POSE_IN_REF: h[i],
                **{k: rng.integers(0, 255, (32, 32, 3), dtype=np.uint8) for k in CAMS},
                schema.ACTION: rng.normal(size=12).astype(np.float32), "task": "insert the peg",
            })
        ds.save_episode()
    ds.finalize()
    return root


@pytest.mark.slow
def test_lerobot_train_with_the_aux_loss_logs_it_and_reloads(tmp_path):
    root = make_ee_dataset(tmp_path / "ds")
    out = tmp_path / "out"
    cmd = [str(Path(sys.executable).with_name("lerobot-train")), "--policy.type=gcompact",
           "--dataset.repo_id=local/gcompact_aux_tiny", f"--dataset.root={root}", f"--output_dir={out}",
           "--steps=2", "--batch_size=2", "--num_workers=0", "--save_freq=2", "--log_freq=1",
           "--policy.device=cpu", "--policy.push_to_hub=false", "--wandb.enable=false",
           "--policy.pretrained_backbone_weights=null", "--policy.text_encoder=null", "--policy.dim_model=32",
           "--policy.n_heads=2", "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1",
           "--policy.n_vae_encoder_layers=1", "--policy.latent_dim=4", "--policy.chunk_size=5",
           "--policy.aux_reference_weight=0.5"]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1"}
    run = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "aux_reference_loss" in run.stderr + run.stdout
    ckpt = out / "checkpoints" / "last" / "pretrained_model"
    policy = GCompactPolicy.from_pretrained(ckpt)
    assert policy.config.aux_reference_weight == 0.5 and policy.model.aux_reference_head is not None
    assert "equicontact/aux_reference_target" in (ckpt / "policy_preprocessor.json").read_text()
