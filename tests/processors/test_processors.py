"""World <-> end-effector conversion: invariance, exact round trips, conventions, processor steps."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.control.gains import GAIN_MODES  # noqa: E402
from lerobot_equicontact.processors import frames  # noqa: E402
from lerobot_equicontact.processors.frames import ActionConvention, ActionConventionError  # noqa: E402

torch.set_num_threads(1)


def random_poses(rng, n, scale=1.0):
    R = geo.rotvec_to_matrix(rng.normal(size=(n, 3)) * 2.0)
    return geo.make_pose(R, rng.normal(size=(n, 3)) * scale)


def small_offsets(rng, n, trans=0.01, rot=0.1):
    return geo.make_pose(geo.rotvec_to_matrix(rng.normal(size=(n, 3)) * rot), rng.normal(size=(n, 3)) * trans)


def world_batch(rng, n=16, g_left=None):
    g = random_poses(rng, n)
    g_ref = random_poses(rng, n)
    g_d = g @ small_offsets(rng, n)
    gains = rng.uniform(300.0, 1500.0, size=(n, 6))
    wrench = rng.normal(size=(n, 6))
    if g_left is not None:
        g, g_ref, g_d = g_left @ g, g_left @ g_ref, g_left @ g_d
    return {
        "state": geo.pose_to_pos_rot6d(g),
        "reference": geo.pose_to_pos_rot6d(g_ref),
        "wrench": wrench,
        "action": np.concatenate([geo.pose_to_pos_rot6d(g_d), gains], -1),
    }


def test_observation_and_action_are_left_invariant(rng):
    g_left = random_poses(rng, 1, scale=3.0)[0]
    seed = int(rng.integers(1 << 30))
    a = world_batch(np.random.default_rng(seed))
    b = world_batch(np.random.default_rng(seed), g_left=g_left)
    assert not np.allclose(a["state"], b["state"])  # the world data really moved
    sa, ha = frames.world_to_ee_observation(a["state"], a["reference"], a["wrench"])
    sb, hb = frames.world_to_ee_observation(b["state"], b["reference"], b["wrench"])
    np.testing.assert_allclose(sa, sb, atol=1e-10)
    np.testing.assert_allclose(ha, hb, atol=1e-10)
    np.testing.assert_allclose(
        frames.world_to_ee_action(a["state"], a["action"]), frames.world_to_ee_action(b["state"], b["action"]), atol=1e-10
    )


def test_observation_matches_gcev_and_wrench_passes_through(rng):
    w = world_batch(rng)
    state, h = frames.world_to_ee_observation(w["state"], w["reference"], w["wrench"])
    g, g_ref = geo.pos_rot6d_to_pose(w["state"]), geo.pos_rot6d_to_pose(w["reference"])
    np.testing.assert_allclose(state[:, :6], geo.gcev(g, g_ref), atol=1e-12)
    np.testing.assert_allclose(state[:, 6:], w["wrench"])
    np.testing.assert_allclose(geo.pos_rot6d_to_pose(h), geo.se3_inverse(g_ref) @ g, atol=1e-12)
    np.testing.assert_allclose(frames.gcev_from_ee_pose_in_ref(h), state[:, :6], atol=1e-12)
    gcev_only, _ = frames.world_to_ee_observation(w["state"], w["reference"])
    assert gcev_only.shape == (16, 6)


def test_world_ee_world_round_trip_is_exact(rng):
    w = world_batch(rng, n=64)
    a12 = frames.world_to_ee_action(w["state"], w["action"])
    back = frames.ee_to_world_action(w["state"], a12)
    np.testing.assert_allclose(back[:, :9], w["action"][:, :9], atol=1e-12)
    np.testing.assert_allclose(back[:, 9:], w["action"][:, 9:], rtol=1e-12)
    np.testing.assert_allclose(a12[:, 6:], np.log10(w["action"][:, 9:]), atol=1e-14)


@pytest.mark.parametrize("angle", [np.pi, np.pi - 1e-7, np.pi - 1e-3])
def test_round_trip_near_180_degrees(rng, angle):
    """The usual EE orientation is a half turn about x (z down); relative actions can be near pi too."""
    n = 8
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=-1, keepdims=True)
    g = geo.make_pose(geo.rot_x(np.full(n, np.pi)), rng.normal(size=(n, 3)))  # z-down end effector
    g_d = g @ geo.make_pose(geo.rotvec_to_matrix(axes * angle), rng.normal(size=(n, 3)) * 0.01)
    gains = np.tile(GAIN_MODES["contact"], (n, 1))
    a15 = np.concatenate([geo.pose_to_pos_rot6d(g_d), gains], -1)
    s9 = geo.pose_to_pos_rot6d(g)
    back = frames.ee_to_world_action(s9, frames.world_to_ee_action(s9, a15))
    np.testing.assert_allclose(geo.pos_rot6d_to_pose(back[:, :9]), g_d, atol=1e-9)
    np.testing.assert_allclose(back[:, 9:], gains, rtol=1e-12)


def test_quaternion_sign_flip_gives_identical_conversion(rng):
    n = 10
    q = rng.normal(size=(n, 4))
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    p = rng.normal(size=(n, 3))
    ref = geo.pose_to_pos_rot6d(random_poses(rng, n))
    s_pos = geo.pose_to_pos_rot6d(geo.pos_quat_to_pose(np.concatenate([p, q], -1)))
    s_neg = geo.pose_to_pos_rot6d(geo.pos_quat_to_pose(np.concatenate([p, -q], -1)))
    np.testing.assert_allclose(s_pos, s_neg, atol=1e-12)
    a = frames.world_to_ee_observation(s_pos, ref)[0]
    b = frames.world_to_ee_observation(s_neg, ref)[0]
    np.testing.assert_allclose(a, b, atol=1e-12)


def test_torch_matches_numpy_and_keeps_dtype(rng):
    w = world_batch(rng)
    ref = frames.world_to_ee_action(w["state"], w["action"])
    t = frames.world_to_ee_action(torch.tensor(w["state"]), torch.tensor(w["action"]))
    assert isinstance(t, torch.Tensor) and t.dtype == torch.float64
    np.testing.assert_allclose(t.numpy(), ref, atol=1e-12)
    t32 = frames.ee_to_world_action(torch.tensor(w["state"], dtype=torch.float32), torch.tensor(ref, dtype=torch.float32))
    assert t32.dtype == torch.float32
    np.testing.assert_allclose(t32[:, :9].numpy(), w["action"][:, :9], atol=2e-5)


def test_chunk_relative_convention_round_trip_and_definition(rng):
    B, K = 3, 5
    g = random_poses(rng, B)
    g_d = g[:, None] @ small_offsets(rng, B * K).reshape(B, K, 4, 4)
    gains = rng.uniform(300, 1500, size=(B, K, 6))
    a15 = np.concatenate([geo.pose_to_pos_rot6d(g_d), gains], -1)
    s9 = geo.pose_to_pos_rot6d(g)
    rel = frames.world_to_ee_action_chunk(s9, a15)
    assert rel.shape == (B, K, 12)
    np.testing.assert_allclose(geo.pos_rotvec_to_pose(rel[1, 3, :6]), geo.se3_inverse(g[1]) @ g_d[1, 3], atol=1e-12)
    np.testing.assert_allclose(frames.ee_to_world_action_chunk(s9, rel)[..., :9], a15[..., :9], atol=1e-12)
    with pytest.raises(ValueError, match="one measured pose per action"):
        frames.world_to_ee_action(s9, a15)
    with pytest.raises(ActionConventionError, match="per-step"):
        frames.require_per_step(ActionConvention.CHUNK_RELATIVE, "temporal ensembling")


def test_perturb_reference_statistics_and_zero_noise(rng):
    w = world_batch(rng, n=4)
    state, h = frames.world_to_ee_observation(w["state"], w["reference"], w["wrench"])
    np.testing.assert_allclose(frames.perturb_reference(h, 0.0, 0.0, rng=0), state[:, :6], atol=1e-12)
    # Many draws for one sample: noisy reference g_ref' = g_ref delta, delta uniform per axis.
    n = 4000
    hh = np.repeat(geo.pos_rot6d_to_pose(h[:1]), n, 0)
    delta = frames.sample_reference_noise((n,), 0.02, 8.0, rng=np.random.default_rng(1))
    dp = delta[:, :3, 3]
    assert np.abs(dp).max() <= 0.02 and np.abs(dp).max() > 0.019
    np.testing.assert_allclose(dp.std(0), 0.02 / np.sqrt(3), rtol=0.06)
    ang = np.degrees(np.linalg.norm(geo.matrix_to_rotvec(delta[:, :3, :3]), axis=-1))
    assert ang.max() <= 8.0 * np.sqrt(3) + 1e-9 and ang.mean() > 3.0
    noisy = frames.perturb_reference(geo.pose_to_pos_rot6d(hh), 0.02, 8.0, rng=np.random.default_rng(1))
    np.testing.assert_allclose(noisy, geo.gcev(hh, delta), atol=1e-12)  # same draws -> same GCEV
    assert noisy.std(0).min() > 1e-3  # resampled per sample


def test_perturb_reference_is_left_invariant_and_torch_batched(rng):
    g_left = random_poses(rng, 1, scale=2.0)[0]
    seed = int(rng.integers(1 << 30))
    a = world_batch(np.random.default_rng(seed))
    b = world_batch(np.random.default_rng(seed), g_left=g_left)
    ha = frames.world_to_ee_observation(a["state"], a["reference"])[1]
    hb = frames.world_to_ee_observation(b["state"], b["reference"])[1]
    na = frames.perturb_reference(torch.tensor(ha), rng=torch.Generator().manual_seed(3))
    nb = frames.perturb_reference(torch.tensor(hb), rng=torch.Generator().manual_seed(3))
    assert na.shape == (16, 6)
    torch.testing.assert_close(na, nb, atol=1e-9, rtol=0)


@pytest.mark.parametrize(
    "corrupt, match",
    [
        (lambda w: w["state"].__setitem__((2, 0), np.nan), "observation.state.*NaN"),
        (lambda w: w["state"].__setitem__((1, 4), w["state"][1, 4] + 0.2), "observation.state.*not orthonormal"),
        (lambda w: w["action"].__setitem__((0, 5), w["action"][0, 5] * 1.5 + 0.3), r"action\[:9\].*not orthonormal"),
        (lambda w: w["action"].__setitem__((0, 11), -5.0), r"gains"),
    ],
)
def test_bad_input_raises_naming_the_field(rng, corrupt, match):
    w = world_batch(rng, n=4)
    corrupt(w)
    with pytest.raises(ValueError, match=match):
        frames.world_to_ee_observation(w["state"], w["reference"], w["wrench"])
        frames.world_to_ee_action(w["state"], w["action"])


def test_wrong_shapes_are_refused(rng):
    w = world_batch(rng, n=4)
    with pytest.raises(ValueError, match="observation.reference_pose.*last dimension of 9"):
        frames.world_to_ee_observation(w["state"], w["reference"][:, :7])
    with pytest.raises(ValueError, match=r"action .*last dimension of 15"):
        frames.world_to_ee_action(w["state"], w["action"][:, :12])


# ---------------------------------------------------------------------------------------------
# Processor steps
# ---------------------------------------------------------------------------------------------


def _torch_batch(rng, n=4):
    w = world_batch(rng, n)
    return {
        "observation.state": torch.tensor(w["state"], dtype=torch.float32),
        "observation.reference_pose": torch.tensor(w["reference"], dtype=torch.float32),
        "observation.wrench": torch.tensor(w["wrench"], dtype=torch.float32),
        "action": torch.tensor(w["action"], dtype=torch.float32),
    }, w


def test_steps_registered_and_pipeline_save_load_round_trip(rng, tmp_path):
    from lerobot.processor import PolicyProcessorPipeline
    from lerobot.processor.pipeline import ProcessorStepRegistry

    from lerobot_equicontact.processors import steps

    for name in ("world_to_ee_observation", "world_to_ee_action", "ee_to_world_action", "reference_noise"):
        assert f"equicontact/{name}" in ProcessorStepRegistry.list()
    pre = PolicyProcessorPipeline(
        steps=[
            steps.WorldToEEObservationStep(),
            steps.WorldToEEActionStep(),
            steps.ReferenceNoiseStep(position_noise=0.01, rotation_noise_deg=4.0, seed=7),
        ],
        name="equicontact_pre",
    )
    batch, w = _torch_batch(rng)
    out = pre(dict(batch))
    assert out["observation.state"].shape == (4, 12) and out["action"].shape == (4, 12)
    assert "observation.reference_pose" not in out and "observation.wrench" not in out
    pre.save_pretrained(tmp_path)
    loaded = PolicyProcessorPipeline.from_pretrained(tmp_path, config_filename="equicontact_pre.json")
    assert loaded.steps[2].position_noise == 0.01 and loaded.steps[2].seed == 7
    again = loaded(dict(batch))
    torch.testing.assert_close(again["observation.state"], out["observation.state"])  # same seed, same draws
    clean = frames.world_to_ee_observation(w["state"], w["reference"], w["wrench"])[0]
    assert not np.allclose(out["observation.state"][:, :6].numpy(), clean[:, :6], atol=1e-3)  # noise applied
    np.testing.assert_allclose(out["observation.state"][:, 6:].numpy(), clean[:, 6:], atol=1e-6)
    np.testing.assert_allclose(out["action"].numpy(), frames.world_to_ee_action(w["state"], w["action"]), atol=1e-4)


def test_reference_noise_only_acts_on_training_batches(rng):
    from lerobot.processor import PolicyProcessorPipeline

    from lerobot_equicontact.processors import steps

    batch, w = _torch_batch(rng)
    pre = PolicyProcessorPipeline(steps=[steps.WorldToEEObservationStep(), steps.ReferenceNoiseStep(seed=0)])
    inference = dict(batch)
    inference.pop("action")
    out = pre(inference)
    clean = frames.world_to_ee_observation(w["state"], w["reference"], w["wrench"])[0]
    np.testing.assert_allclose(out["observation.state"].numpy(), clean, atol=1e-5)


def test_transform_features_describe_the_ee_layout():
    from lerobot.configs import FeatureType, PipelineFeatureType, PolicyFeature

    from lerobot_equicontact.processors import steps

    feats = {
        PipelineFeatureType.OBSERVATION: {
            "observation.state": PolicyFeature(FeatureType.STATE, (9,)),
            "observation.reference_pose": PolicyFeature(FeatureType.STATE, (9,)),
            "observation.wrench": PolicyFeature(FeatureType.STATE, (6,)),
        },
        PipelineFeatureType.ACTION: {"action": PolicyFeature(FeatureType.ACTION, (15,))},
    }
    f = steps.WorldToEEActionStep().transform_features(steps.WorldToEEObservationStep().transform_features(feats))
    obs = f[PipelineFeatureType.OBSERVATION]
    assert set(obs) == {"observation.state", "observation.ee_pose_in_ref"}
    assert obs["observation.state"].shape == (12,) and f[PipelineFeatureType.ACTION]["action"].shape == (12,)
    back = steps.EEToWorldActionStep().transform_features(f)
    assert back[PipelineFeatureType.ACTION]["action"].shape == (15,)


def test_action_only_postprocessor_uses_the_paired_observation_step(rng):
    """lerobot-eval's env post-processor sees only {action}: the pose comes from the pre-processor."""
    from lerobot.processor import PolicyProcessorPipeline

    from lerobot_equicontact.processors import steps

    batch, w = _torch_batch(rng)
    obs_step = steps.WorldToEEObservationStep()
    pre = PolicyProcessorPipeline(steps=[obs_step])
    post = PolicyProcessorPipeline(steps=[steps.EEToWorldActionStep(observation_step=obs_step)])
    with pytest.raises(RuntimeError, match="no measured world pose"):
        post({"action": torch.zeros(4, 12)})
    obs = dict(batch)
    obs.pop("action")
    pre(obs)
    a12 = torch.tensor(frames.world_to_ee_action(w["state"], w["action"]), dtype=torch.float32)
    out = post({"action": a12})["action"]
    np.testing.assert_allclose(out[:, :9].numpy(), w["action"][:, :9], atol=1e-5)
    np.testing.assert_allclose(out[:, 9:].numpy(), w["action"][:, 9:], rtol=1e-5)


def test_steps_under_bf16_autocast_keep_the_geometry_in_float32(rng):
    """``lerobot-eval`` runs a ``use_amp`` policy's processors under bf16 autocast and the policy's action
    comes out in bf16: the frame conversions still run in float32 (in bf16 the GCEV's rotation would be
    ~4e-3 off and a 1 m world position ~4 mm off), on the bf16 action's values."""
    from lerobot.processor import PolicyProcessorPipeline

    from lerobot_equicontact.processors import steps

    batch, w = _torch_batch(rng)
    obs = {k: v for k, v in batch.items() if k != "action"}
    a12 = torch.tensor(frames.world_to_ee_action(w["state"], w["action"]), dtype=torch.float32)
    a16 = a12.to(torch.bfloat16)
    results = {}
    for amp in (False, True):
        obs_step = steps.WorldToEEObservationStep()
        pre = PolicyProcessorPipeline(steps=[obs_step])
        post = PolicyProcessorPipeline(steps=[steps.EEToWorldActionStep(observation_step=obs_step)])
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp):
            state = pre(dict(obs))["observation.state"]
            action = post({"action": a16 if amp else a16.float()})["action"]
        results[amp] = state, action
    (s32, act32), (s16, act16) = results[False], results[True]
    assert s16.dtype == act16.dtype == torch.float32
    torch.testing.assert_close(s16, s32, rtol=0, atol=1e-6)
    torch.testing.assert_close(act16, act32, rtol=0, atol=1e-6)
    np.testing.assert_allclose(act16[:, :3].numpy(), w["action"][:, :3], atol=2e-2)  # the bf16 action's rounding only


def test_steps_refuse_wrong_convention_use(rng):
    from lerobot.processor import PolicyProcessorPipeline

    from lerobot_equicontact.processors import steps

    batch, w = _torch_batch(rng, n=2)
    chunk = dict(batch)
    chunk["action"] = batch["action"][:, None].repeat(1, 5, 1)  # (B, K, 15)
    with pytest.raises(ActionConventionError, match="per-step"):
        PolicyProcessorPipeline(steps=[steps.WorldToEEActionStep()])(dict(chunk))
    out = PolicyProcessorPipeline(steps=[steps.WorldToEEActionStep(convention="chunk_relative")])(dict(chunk))
    assert out["action"].shape == (2, 5, 12)
    post = PolicyProcessorPipeline(steps=[steps.EEToWorldActionStep(convention="chunk_relative")])
    with pytest.raises(ActionConventionError, match="chunk-relative"):
        post({"action": torch.zeros(2, 12), "observation.state": batch["observation.state"]})
    with pytest.raises(KeyError, match="observation.reference_pose"):
        bad = dict(batch)
        bad.pop("observation.reference_pose")
        PolicyProcessorPipeline(steps=[steps.WorldToEEObservationStep()])(bad)


def test_robot_action_processor_decodes_against_the_observed_pose(rng):
    from lerobot_equicontact.processors.env_processors import make_equicontact_robot_action_processor

    batch, w = _torch_batch(rng)
    a12 = torch.tensor(frames.world_to_ee_action(w["state"], w["action"]), dtype=torch.float32)
    out = make_equicontact_robot_action_processor()({"action": a12, "observation.state": batch["observation.state"]})
    np.testing.assert_allclose(out["action"][:, :9].numpy(), w["action"][:, :9], atol=1e-5)
    np.testing.assert_allclose(out["action"][:, 9:].numpy(), w["action"][:, 9:], rtol=1e-5)
