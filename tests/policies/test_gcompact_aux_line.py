"""G-CompACT's auxiliary marker-line loss for wiping (``--policy.aux_line_weight``, issue #15).

The target step maps the board-frame line into the EE frame on training batches only (checked
against SE(3) composition on random poses, and invariant to a move of the whole scene); the loss
does not care about the vertex order; the head trains the trunk and never changes the actions;
``collect --task wipe --task-labels`` records the line, and a task without labels is refused.
"""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.lerobot_types import TransitionKey

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.datasets import schema
from lerobot_equicontact.errors import UserError
from lerobot_equicontact.policies.gcompact.localization import aux_line_loss
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy
from lerobot_equicontact.policies.gcompact.processor_gcompact import make_gcompact_pre_post_processors
from lerobot_equicontact.processors.steps import AUX_LINE_TARGET, AuxLineTargetStep

from test_gcompact_aux_reference import fit, observation, random_ee_pose_in_ref, stats, tiny_config, training_batch

torch.set_num_threads(1)
LINE = schema.label_key("marker_line")


def line_config(**overrides):
    config = tiny_config(reference_noise=False, aux_line_weight=1.0, **overrides)
    config.input_features[LINE] = PolicyFeature(FeatureType.STATE, (6,))
    return config


def line_batch(batch_size, seed):
    batch = training_batch(batch_size, seed)
    batch[LINE] = torch.as_tensor(np.random.default_rng(seed).uniform(-0.05, 0.05, (batch_size, 6)), dtype=torch.float32)
    return batch


def test_target_is_the_line_in_the_ee_frame_and_invariant_to_a_scene_move():
    rng = np.random.default_rng(0)
    g_ref = geo.make_pose(geo.rotvec_to_matrix(rng.normal(size=3)), rng.normal(scale=0.3, size=3))
    g = g_ref @ geo.pos_rot6d_to_pose(random_ee_pose_in_ref(1, 2)[0].double().numpy())
    line = rng.uniform(-0.05, 0.05, 6)
    step = AuxLineTargetStep()
    targets = []
    for move in (np.eye(4), geo.make_pose(geo.rotvec_to_matrix(rng.normal(size=3)), rng.normal(size=3))):
        G_ref, G = move @ g_ref, move @ g  # the whole scene moved: the line stays in the board frame
        h9 = torch.as_tensor(geo.pose_to_pos_rot6d(geo.se3_inverse(G_ref) @ G), dtype=torch.float32)[None]
        out = step({TransitionKey.OBSERVATION: {schema.EE_POSE_IN_REF: h9, LINE: torch.as_tensor(line, dtype=torch.float32)[None]},
                    TransitionKey.ACTION: torch.zeros(1, 12)})
        target = out[TransitionKey.OBSERVATION][AUX_LINE_TARGET][0].numpy()
        world = (G_ref @ np.c_[line.reshape(3, 2), np.zeros(3), np.ones(3)].T).T  # the vertices in the world
        expected = (geo.se3_inverse(G) @ world.T).T[:, :3].reshape(-1)
        np.testing.assert_allclose(target, expected, atol=1e-5)
        targets.append(target)
    np.testing.assert_allclose(targets[0], targets[1], atol=1e-5)
    deploy = step({TransitionKey.OBSERVATION: {schema.EE_POSE_IN_REF: h9, LINE: torch.zeros(1, 6)}})
    assert AUX_LINE_TARGET not in deploy[TransitionKey.OBSERVATION]


def test_the_loss_ignores_the_vertex_order():
    t = torch.randn(4, 9) * 0.03
    reversed_t = t.reshape(4, 3, 3).flip(1).reshape(4, 9)
    for pred in (t / 0.01, reversed_t / 0.01):
        loss, info = aux_line_loss(pred, t, 0.01)
        assert loss.item() < 1e-6 and info["aux_line_err_mm"] < 1e-3
    loss, info = aux_line_loss(t / 0.01 + 1.0, t, 0.01)  # every coordinate 1 unit (10 mm) off
    assert loss.item() == pytest.approx(1.0, abs=1e-5) and info["aux_line_err_mm"] == pytest.approx(10 * 3 ** 0.5, rel=1e-4)


def test_the_line_head_trains_the_trunk_and_never_changes_the_actions():
    torch.manual_seed(0)
    config = line_config()
    policy = GCompactPolicy(config)
    pre, _ = make_gcompact_pre_post_processors(config, stats())
    losses, info = fit(policy, pre(line_batch(4, 5)), 40, "aux_line_loss",
                       ("model.aux_line_head.mlp.0.weight", "model.backbone.trunk.body.conv1.weight"))
    assert {"l1_loss", "aux_line_loss", "aux_line_err_mm"} <= info.keys()
    assert losses[-1] < 0.5 * losses[0]
    # deployment: no line, no ee_pose_in_ref; the same weights without the head act the same
    saved = policy.state_dict()
    plain = GCompactPolicy(tiny_config(reference_noise=False))
    plain.load_state_dict({k: v for k, v in saved.items() if not k.startswith("model.aux_line_head.")})
    plain.eval(), policy.eval()
    obs = pre({k: v for k, v in observation(2, 7, ee_pose=False).items()})
    torch.testing.assert_close(plain.predict_action_chunk(obs), policy.predict_action_chunk(obs))
    # off by default: no head
    assert GCompactPolicy(tiny_config()).model.aux_line_head is None


def test_collect_records_the_line_when_asked_and_refuses_a_task_without_labels(tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_equicontact.datasets.collect import collect_demonstrations

    with pytest.raises(UserError, match="--task-labels.*'insert'"):
        collect_demonstrations("local/x", tmp_path / "insert", episodes=1, task="insert", task_labels=True)
    assert not (tmp_path / "insert").exists()
    collect_demonstrations("local/w", tmp_path / "wipe", episodes=1, task="wipe", image_size=32, task_labels=True,
                           embodiment="floating", progress=False)
    ds = LeRobotDataset("local/w", root=tmp_path / "wipe")
    lines = np.stack([ds[i][LINE].numpy() for i in (0, len(ds) - 1)])
    assert lines.shape == (2, 6) and np.allclose(lines[0], lines[1])  # one line per episode, in the board frame
    assert np.all(np.abs(lines) <= 0.05 + 1e-6) and np.any(lines != 0)
