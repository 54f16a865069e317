"""G-CompACT policy: config validation, training step, save/load, inference modes, text cache,
reference noise, and left-invariance of the actions under a global SE(3) move of the world."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import pytest
import torch
from lerobot.configs import FeatureType, PolicyFeature

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.datasets import schema
from lerobot_equicontact.policies.gcompact.configuration_gcompact import GCompactConfig
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy
from lerobot_equicontact.policies.gcompact.processor_gcompact import make_gcompact_pre_post_processors
from lerobot_equicontact.policies.gcompact.text import TaskTextEmbedder, hashed_text_embedding
from lerobot_equicontact.prompts import PIH_PLACE_PROMPTS

torch.set_num_threads(1)

IMG = (3, 32, 32)
CHUNK = 5
CAMS = [schema.image_key(c) for c in schema.WRIST_CAMERAS]


def features(state_dim=12, action_dim=12, cameras=CAMS, ee_pose=True):
    inputs = {schema.STATE: PolicyFeature(FeatureType.STATE, (state_dim,))}
    if ee_pose:
        inputs[schema.EE_POSE_IN_REF] = PolicyFeature(FeatureType.STATE, (9,))
    inputs.update({k: PolicyFeature(FeatureType.VISUAL, IMG) for k in cameras})
    return inputs, {schema.ACTION: PolicyFeature(FeatureType.ACTION, (action_dim,))}


def tiny_config(**overrides):
    inputs, outputs = features(
        overrides.pop("state_dim", 12), overrides.pop("action_dim", 12), overrides.pop("cameras", CAMS),
        overrides.pop("ee_pose", True),
    )
    kwargs = dict(
        input_features=inputs, output_features=outputs, device="cpu", pretrained_backbone_weights=None,
        text_encoder=None, dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1,
        n_vae_encoder_layers=1, latent_dim=4, chunk_size=CHUNK,
    )
    kwargs.update(overrides)
    return GCompactConfig(**kwargs)


def make_policy(**overrides):
    torch.manual_seed(0)
    policy = GCompactPolicy(tiny_config(**overrides))
    # FiLM starts as the identity; give it weights so that the task text actually changes features.
    with torch.no_grad():
        for p in policy.model.film.parameters() if policy.model.film is not None else []:
            p.normal_(0.0, 0.5)
    return policy


def observation(batch_size=2, seed=0, state_dim=12):
    g = torch.Generator().manual_seed(seed)
    obs = {schema.STATE: torch.randn(batch_size, state_dim, generator=g)}
    obs[schema.EE_POSE_IN_REF] = torch.tensor([[0.01, 0.0, 0.05, 1, 0, 0, 0, 1, 0]] * batch_size)
    for k in CAMS:
        obs[k] = torch.rand(batch_size, *IMG, generator=g)
    return obs


def training_batch(batch_size=2, seed=0, tasks=None, action_dim=12):
    batch = observation(batch_size, seed)
    g = torch.Generator().manual_seed(seed + 1)
    batch[schema.ACTION] = torch.randn(batch_size, CHUNK, action_dim, generator=g)
    batch["action_is_pad"] = torch.zeros(batch_size, CHUNK, dtype=torch.bool)
    batch["task"] = tasks or [f"task {i}" for i in range(batch_size)]
    return batch


# -- configuration ------------------------------------------------------------------------------


def test_config_defaults_follow_the_paper():
    cfg = GCompactConfig(device="cpu")
    assert cfg.type == "gcompact"
    assert cfg.chunk_size == 60 and cfg.n_action_steps == 1 and cfg.temporal_ensemble_coeff == 0.01
    assert cfg.optimizer_lr == cfg.optimizer_lr_backbone == 1e-5
    assert cfg.cameras == ["wrist_left", "wrist_right"] and cfg.task == "insert"
    assert (cfg.reference_noise_position, cfg.reference_noise_rotation_deg) == (0.02, 8.0)
    assert cfg.prompts == PIH_PLACE_PROMPTS
    assert cfg.action_delta_indices == list(range(60))


@pytest.mark.parametrize(
    "overrides, match",
    [
        (dict(cameras=[CAMS[0]]), "wrist_right"),
        (dict(state_dim=9), r"observation.state.*\(12,\).*convert"),
        (dict(action_dim=15), r"action.*\(12,\)"),
        (dict(ee_pose=False), "reference_noise"),
        (dict(task="pick"), r"action.*\(13,\).*task=insert"),
        (dict(task="pick", state_dim=6, action_dim=13), r"observation.state.*\(12,\).*GCEV-only"),
        (dict(action_dim=13), r"action.*\(12,\).*task=pick"),
    ],
)
def test_feature_validation_names_the_problem(overrides, match):
    with pytest.raises(ValueError, match=match):
        tiny_config(**overrides).validate_features()


def test_the_old_variant_name_still_selects_the_task():
    with pytest.warns(DeprecationWarning, match="--policy.task"):
        old = tiny_config(variant="place")
    assert old.task == "insert" and old.variant is None and old.prompt_set == "pih_place"
    with pytest.warns(DeprecationWarning):
        assert tiny_config(variant="pick", action_dim=13).task == "pick"


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match="vision_backbone"):
        tiny_config(vision_backbone="vit")
    with pytest.raises(ValueError, match="task"):
        tiny_config(task="peel")
    with pytest.raises(NotImplementedError, match="n_action_steps"):
        tiny_config(n_action_steps=3)
    with pytest.raises(ValueError, match="prompt_set"):
        tiny_config(prompt_set="nope")
    with pytest.raises(ValueError, match="last_stage_stride"):
        tiny_config(last_stage_stride=4)
    # torchvision's BasicBlock has no dilation: one line naming the flag and the fix, not its traceback
    with pytest.raises(ValueError, match="replace_final_stride_with_dilation.*last_stage_stride=1"):
        tiny_config(replace_final_stride_with_dilation=True)


def test_last_stage_stride_one_doubles_the_feature_map_with_the_same_weights():
    policies = {s: make_policy(last_stage_stride=s) for s in (2, 1)}
    policies[1].load_state_dict(policies[2].state_dict())  # the same parameters, nothing added or renamed
    x = torch.rand(2, *IMG)
    for s, policy in policies.items():
        fmap = policy.model.backbone.trunk(x)
        assert fmap.shape[-2:] == (IMG[1] // (16 * s), IMG[2] // (16 * s))
    policy = policies[1]
    policy.train()
    loss, _ = policy.forward(training_batch())
    assert torch.isfinite(loss)


def test_pick_variant_and_extra_cameras():
    cfg = tiny_config(task="pick", action_dim=13, reference_noise=False,
                      cameras=CAMS + [schema.image_key("external_left")])
    cfg.cameras = list(schema.WRIST_CAMERAS)
    cfg.validate_features()
    assert list(cfg.image_features) == CAMS  # the external camera is never read
    assert cfg.prompt_set == "pih_pick" and tiny_config().prompt_set == "pih_place"
    policy = GCompactPolicy(cfg)
    assert policy.model.encoder_robot_state_input_proj.in_features == 6  # the state token is the GCEV alone
    obs = observation()
    obs[schema.image_key("external_left")] = torch.rand(2, *IMG)
    policy.reset()
    a = policy.select_action(obs)
    assert a.shape == (2, 13)
    # the wrench (state[6:]) is not an input of the pick variant; the GCEV is
    wrench_changed = dict(obs, **{schema.STATE: torch.cat([obs[schema.STATE][:, :6], 50 * torch.randn(2, 6)], -1)})
    policy.reset()
    assert torch.equal(policy.select_action(wrench_changed), a)
    gcev_changed = dict(obs, **{schema.STATE: obs[schema.STATE] + torch.cat([torch.ones(2, 6), torch.zeros(2, 6)], -1)})
    policy.reset()
    assert not torch.allclose(policy.select_action(gcev_changed), a)
    with pytest.raises(ValueError, match=r"observation.state.*9 entries.*policy_frame=ee"):
        policy.select_action(dict(obs, **{schema.STATE: torch.zeros(2, 9)}))


# -- training / optimisation -----------------------------------------------------------------------


def test_forward_backward_reaches_backbone_film_and_head():
    policy = make_policy()
    policy.train()
    loss, info = policy.forward(training_batch())
    assert torch.isfinite(loss) and {"l1_loss", "kld_loss"} <= set(info)
    loss.backward()
    for name in ("model.backbone.trunk.body.conv1.weight", "model.film.beta.weight", "model.action_head.weight"):
        grad = dict(policy.named_parameters())[name].grad
        assert grad is not None and grad.abs().sum() > 0, name


def test_learning_rate_groups_and_frozen_backbone():
    policy = make_policy(optimizer_lr=1e-5, optimizer_lr_backbone=1e-6)
    groups = policy.get_optim_params()
    backbone = {id(p) for p in policy.model.backbone.parameters()}
    assert groups[1]["lr"] == 1e-6 and {id(p) for p in groups[1]["params"]} == backbone
    assert not backbone & {id(p) for p in groups[0]["params"]}
    film = {id(p) for p in policy.model.film.parameters()}
    assert film <= {id(p) for p in groups[0]["params"]}

    frozen = make_policy(freeze_backbone=True)
    groups = frozen.get_optim_params()
    assert len(groups) == 1 and not backbone & {id(p) for p in groups[0]["params"]}
    assert not any(p.requires_grad for p in frozen.model.backbone.parameters())


def test_film_makes_the_task_text_matter():
    policy = make_policy(use_vae=False)
    policy.eval()
    batch = training_batch(tasks=["peg a", "peg a"])
    batch["observation.images"] = [batch[k] for k in CAMS]
    outputs = []
    with torch.no_grad():
        for task in ("peg a", "peg b"):
            batch["task"] = [task, task]
            with policy.model.conditioned_on(policy.task_text_embedding(batch)):
                outputs.append(policy.model(batch)[0])
        with pytest.raises(RuntimeError, match="conditioned_on"):
            policy.model(batch)
    assert not torch.allclose(*outputs)


# -- text embeddings -------------------------------------------------------------------------------


def test_text_embeddings_are_cached_per_distinct_string():
    policy = make_policy()
    seen = []
    original = policy.text_embedder._encode
    policy.text_embedder._encode = lambda texts: (seen.extend(texts), original(texts))[1]
    policy.train()
    for tasks in (["a", "b"], ["b", "a"], ["c", "a"]):
        policy.forward(training_batch(tasks=tasks))
    policy.reset()
    for _ in range(3):
        policy.select_action(observation())
    assert sorted(seen) == sorted(set(PIH_PLACE_PROMPTS) | {"a", "b", "c"})  # each string encoded once


def test_hashed_embeddings_are_deterministic_and_distinct():
    e = TaskTextEmbedder(None, 16)
    a, b = e.embed(["peg", "hole"])
    assert torch.equal(a, hashed_text_embedding("peg", 16)) and not torch.allclose(a, b)
    assert torch.allclose(e.mean_embedding(["peg", "hole"]), (a + b) / 2)
    with pytest.raises(TypeError, match="single str"):
        e.embed("peg")


def test_inference_uses_the_prompt_set_mean():
    policy = make_policy(inference_prompts=["p1", "p2", "p3"])
    expected = torch.stack([hashed_text_embedding(p, 512) for p in ("p1", "p2", "p3")]).mean(0)
    policy.select_action(observation())
    assert torch.allclose(policy.prompt_embedding, expected) and bool(policy.prompt_embedding_ready)


# -- inference modes -------------------------------------------------------------------------------


def _count_predictions(policy):
    calls = []
    model_forward = policy.model.forward

    def spy(batch):
        out = model_forward(batch)
        calls.append(out[0].clone())
        return out

    policy.model.forward = spy
    return calls


def test_select_action_chunked_execution():
    policy = make_policy(temporal_ensemble_coeff=None, n_action_steps=3)
    calls = _count_predictions(policy)
    policy.reset()
    obs = observation()
    actions = [policy.select_action(obs) for _ in range(4)]
    assert len(calls) == 2  # one chunk for steps 0-2, a new one at step 3
    for k in range(3):
        assert torch.equal(actions[k], calls[0][:, k])
    assert torch.equal(actions[3], calls[1][:, 0])


def test_select_action_with_temporal_ensembling():
    coeff = 0.01
    policy = make_policy(temporal_ensemble_coeff=coeff, n_action_steps=1)
    calls = _count_predictions(policy)
    policy.reset()
    a0 = policy.select_action(observation(seed=0))
    a1 = policy.select_action(observation(seed=1))
    assert len(calls) == 2  # a prediction every step
    assert torch.allclose(a0, calls[0][:, 0])
    w = torch.exp(-coeff * torch.arange(2.0))  # w0 for the oldest prediction
    expected = (w[0] * calls[0][:, 1] + w[1] * calls[1][:, 0]) / w.sum()
    assert torch.allclose(a1, expected, atol=1e-6)


# -- save / load ------------------------------------------------------------------------------------


def test_save_load_round_trip_is_param_exact(tmp_path):
    policy = make_policy()
    policy.train()
    policy.forward(training_batch())  # fills the stored prompt embedding
    policy.save_pretrained(tmp_path)
    loaded = GCompactPolicy.from_pretrained(tmp_path)
    assert isinstance(loaded.config, GCompactConfig) and loaded.config.chunk_size == CHUNK
    sd, sd2 = policy.state_dict(), loaded.state_dict()
    assert sd.keys() == sd2.keys()
    for k in sd:
        assert torch.equal(sd[k], sd2[k]), k
    policy.eval()
    obs = observation()
    policy.reset(), loaded.reset()
    assert torch.equal(policy.select_action(obs), loaded.select_action(obs))


def test_processor_save_load_and_default_step_names(tmp_path):
    from lerobot.policies.factory import make_pre_post_processors

    cfg = tiny_config()
    stats = {
        schema.STATE: {"mean": torch.zeros(12), "std": torch.full((12,), 2.0)},
        schema.ACTION: {"mean": torch.ones(12), "std": torch.full((12,), 3.0)},
    }
    pre, post = make_gcompact_pre_post_processors(cfg, stats)
    names = [type(s).__name__ for s in pre.steps]
    assert names == ["RenameObservationsProcessorStep", "AddBatchDimensionProcessorStep", "PolicyInputCheckStep",
                     "ReferenceNoiseStep", "DeviceProcessorStep", "NormalizerProcessorStep"]
    pre.save_pretrained(tmp_path), post.save_pretrained(tmp_path)
    pre2, post2 = make_pre_post_processors(
        cfg, pretrained_path=str(tmp_path),
        preprocessor_overrides={"device_processor": {"device": "cpu"}, "rename_observations_processor": {"rename_map": {}}},
    )
    obs = observation()
    out, out2 = pre(dict(obs)), pre2(dict(obs))
    assert torch.allclose(out[schema.STATE], obs[schema.STATE] / 2.0)
    assert torch.equal(out[schema.STATE], out2[schema.STATE])
    action = torch.randn(2, 12)
    assert torch.allclose(post2(action), action * 3.0 + 1.0)


def test_reference_noise_changes_gcev_in_training_batches_only():
    cfg = tiny_config()
    stats = {schema.STATE: {"mean": torch.zeros(12), "std": torch.ones(12)},
             schema.ACTION: {"mean": torch.zeros(12), "std": torch.ones(12)}}
    pre, _ = make_gcompact_pre_post_processors(cfg, stats)
    clean_pre, _ = make_gcompact_pre_post_processors(tiny_config(reference_noise=False), stats)
    batch = training_batch(batch_size=4)
    noisy, clean = pre(dict(batch)), clean_pre(dict(batch))
    assert not torch.allclose(noisy[schema.STATE][:, :6], clean[schema.STATE][:, :6])
    assert torch.equal(noisy[schema.STATE][:, 6:], clean[schema.STATE][:, 6:])  # wrench untouched
    # the noisy GCEV is the GCEV against a reference within +-20 mm / +-8 deg of the true one
    h = geo.pos_rot6d_to_pose(batch[schema.EE_POSE_IN_REF].double())
    clean_gcev = geo.gcev(h, torch.eye(4, dtype=torch.float64).expand(4, 4, 4))
    assert (noisy[schema.STATE][:, :3].double() - clean_gcev[:, :3]).abs().max() < 0.02 * 3**0.5 + 0.01
    inference = pre({k: v for k, v in batch.items() if k.startswith("observation.")})
    assert torch.equal(inference[schema.STATE], clean_pre(observation(batch_size=4))[schema.STATE])


def test_normalized_noise_perturbs_normalised_state_and_action_of_training_batches_only():
    """``normalized_noise_std`` (authors' code: 0.02): Gaussian noise of that std on the normalised
    state and action, after the normalizer; deployment observations untouched; off by default."""
    stats = {schema.STATE: {"mean": torch.zeros(12), "std": torch.full((12,), 2.0)},
             schema.ACTION: {"mean": torch.zeros(12), "std": torch.full((12,), 3.0)}}
    with pytest.raises(ValueError, match="normalized_noise_std"):
        tiny_config(normalized_noise_std=-0.1)
    assert tiny_config().normalized_noise_std == 0.0
    clean_pre, _ = make_gcompact_pre_post_processors(tiny_config(reference_noise=False), stats)
    pre, _ = make_gcompact_pre_post_processors(tiny_config(reference_noise=False, normalized_noise_std=0.02), stats)
    assert [type(s).__name__ for s in pre.steps][-2:] == ["NormalizerProcessorStep", "NormalizedNoiseStep"]
    assert "NormalizedNoiseStep" not in [type(s).__name__ for s in clean_pre.steps]
    batch = training_batch(batch_size=64)
    torch.manual_seed(0)
    noisy, clean = pre(dict(batch)), clean_pre(dict(batch))
    for key in (schema.STATE, schema.ACTION):
        d = (noisy[key] - clean[key]).flatten()
        assert abs(d.std().item() - 0.02) < 0.003 and abs(d.mean().item()) < 0.002, (key, d.std(), d.mean())
    for k in batch:
        if k.startswith("observation.images"):
            assert torch.equal(noisy[k], clean[k])
    inference = {k: v for k, v in batch.items() if k.startswith("observation.")}
    assert torch.equal(pre(dict(inference))[schema.STATE], clean_pre(dict(inference))[schema.STATE])


# -- invariance ---------------------------------------------------------------------------------------


def _random_pose(rng, scale=0.3):
    R = geo.rotvec_to_matrix(rng.normal(size=3))
    return geo.make_pose(R, rng.normal(size=3) * scale)


def test_actions_are_invariant_to_a_global_move_of_the_world():
    rng = np.random.default_rng(7)
    policy = make_policy()
    stats = {schema.STATE: {"mean": torch.zeros(12), "std": torch.full((12,), 0.1)},
             schema.ACTION: {"mean": torch.zeros(12), "std": torch.ones(12)}}
    pre, post = make_gcompact_pre_post_processors(policy.config, stats)
    g_ref = _random_pose(rng)
    g = g_ref @ geo.make_pose(geo.rotvec_to_matrix(rng.normal(size=3) * 0.1), rng.normal(size=3) * 0.02)
    wrench = rng.normal(size=6)
    images = {k: torch.rand(*IMG) for k in CAMS}

    def act(g_world, g_ref_world):
        state = np.concatenate([geo.gcev(g_world, g_ref_world), wrench])
        obs = {schema.STATE: torch.tensor(state, dtype=torch.float32), **images}
        policy.reset()
        return post(policy.select_action(pre(obs)))

    base = act(g, g_ref)
    for _ in range(3):
        g_l = _random_pose(rng, scale=2.0)
        moved = act(g_l @ g, g_l @ g_ref)
        assert torch.allclose(base, moved, atol=1e-5), (base - moved).abs().max()
    # control: moving the EE relative to the reference does change the action
    other = act(g @ geo.make_pose(np.eye(3), [0.01, 0.0, 0.0]), g_ref)
    assert not torch.allclose(base, other, atol=1e-4)


def test_optimize_for_inference_keeps_the_actions(tmp_path):
    policy = make_policy()
    for m in policy.model.backbone.modules():  # non-trivial frozen batch-norm statistics
        if type(m).__name__ == "FrozenBatchNorm2d":
            m.running_mean.uniform_(-0.5, 0.5), m.running_var.uniform_(0.5, 2.0), m.weight.uniform_(0.5, 1.5)
    policy.eval()
    obs = observation()
    expected = policy.predict_action_chunk(obs)
    policy.optimize_for_inference()
    assert not any(type(m).__name__ == "FrozenBatchNorm2d" for m in policy.model.backbone.modules())
    assert torch.allclose(policy.predict_action_chunk(obs), expected, atol=1e-4)
    with pytest.raises(RuntimeError, match="optimize_for_inference"):
        policy.save_pretrained(tmp_path)
    policy.train()
    with pytest.raises(RuntimeError, match="reload"):
        policy.forward(training_batch())
