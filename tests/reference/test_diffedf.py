"""Diff-EDF: equivariance by construction (field, score, energy, sampler, provider), checkpoints, training."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import pytest
import torch

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.reference import SceneObservation
from lerobot_equicontact.reference.diffedf import DiffEDFConfig, DiffEDFModel, DiffEDFReference
from lerobot_equicontact.reference.diffedf.field import farthest_point_sample, knn
from lerobot_equicontact.reference.diffedf.sampler import denoise_poses
from lerobot_equicontact.reference.diffedf.training import TrainingScene, train_diffedf
from lerobot_equicontact.reference.template import random_platform_pose, synthetic_scene

torch.set_num_threads(1)

TINY = dict(hidden_irreps="4x0e+2x1o+1x2e", field_irreps="4x0e+2x1o+1x2e", num_nodes=48, k_neighbors=8,
            k_query=8, radial_hidden=16, score_hidden=32, num_samples=6, num_steps=4, trim=1)


def _tiny_model(dtype=torch.float64, seed=0, **kw):
    torch.manual_seed(seed)
    return DiffEDFModel(DiffEDFConfig(**{**TINY, **kw})).to(dtype).eval()


def _scene(seed=0, kind="tilted", n=600):
    rng = np.random.default_rng(seed)
    g = random_platform_pose(rng, kind)
    pts, col = synthetic_scene(g, n_points=n, seed=seed, occlusion=0.1)
    return pts, col, g


def _rand_g(seed):
    rng = np.random.default_rng(seed)
    return geo.se3_exp(np.r_[rng.normal(scale=0.5, size=3), rng.normal(size=3)])


def test_fps_is_invariant_and_knn_matches_brute_force():
    pts = torch.as_tensor(_scene(1)[0])
    g = torch.as_tensor(_rand_g(1))
    idx = farthest_point_sample(pts, 40)
    assert len(set(idx.tolist())) == 40
    assert torch.equal(idx, farthest_point_sample(geo.transform_points(g, pts), 40))
    q = pts[:7] + 0.01
    nn_idx = knn(q, pts, 5)
    brute = torch.argsort(((q[:, None] - pts[None]) ** 2).sum(-1), dim=1)[:, :5]
    assert torch.equal(torch.sort(nn_idx, 1).values, torch.sort(brute, 1).values)


def test_descriptor_field_is_equivariant_untrained():
    model = _tiny_model()
    pts, col, _ = _scene(2)
    P, C = torch.as_tensor(pts), torch.as_tensor(col)
    g = torch.as_tensor(_rand_g(2))
    q = P[::50] + 0.01 * torch.randn(len(P[::50]), 3, dtype=P.dtype)
    with torch.no_grad():
        f = model.field.query(model.encode(P, C), q)
        f_g = model.field.query(model.encode(geo.transform_points(g, P), C), geo.transform_points(g, q))
    D = model.field.irreps_field.D_from_matrix(g[:3, :3])
    assert f.abs().max() > 1e-3  # the field is not trivially zero
    # e3nn builds Wigner matrices at float32 precision, hence the tolerance (a broken layer is off by O(|f|))
    torch.testing.assert_close(f_g, f @ D.T, atol=1e-5 * float(f.abs().max()), rtol=1e-4)
    # and it is not invariant (it carries vectors / rank-2 parts that rotate)
    assert (f_g - f).abs().max() > 1e-4


def test_score_and_energy_are_left_invariant_untrained():
    model = _tiny_model()
    pts, col, g_true = _scene(3)
    P, C = torch.as_tensor(pts), torch.as_tensor(col)
    T = torch.as_tensor(g_true) @ geo.se3_exp(0.1 * torch.randn(5, 6, dtype=torch.float64))
    g = torch.as_tensor(_rand_g(3))
    s, s_g = (model.encode(P, C), model.encode(geo.transform_points(g, P), C))
    sigma = torch.tensor([0.3], dtype=torch.float64)
    torch.testing.assert_close(model.score(s_g, g @ T, sigma), model.score(s, T, sigma), atol=1e-7, rtol=1e-6)
    torch.testing.assert_close(model.energy(s_g, g @ T), model.energy(s, T), atol=1e-7, rtol=1e-6)


def test_sampler_is_left_equivariant_with_fixed_seed():
    model = _tiny_model(num_steps=6)
    pts, col, g_true = _scene(4)
    P, C = torch.as_tensor(pts), torch.as_tensor(col)
    T0 = torch.as_tensor(g_true) @ geo.se3_exp(0.3 * torch.randn(4, 6, dtype=torch.float64))
    g = torch.as_tensor(_rand_g(4))
    out = denoise_poses(model, model.encode(P, C), T0, generator=torch.Generator().manual_seed(0))
    out_g = denoise_poses(model, model.encode(geo.transform_points(g, P), C), g @ T0,
                          generator=torch.Generator().manual_seed(0))
    assert (out - T0).abs().max() > 1e-3  # the sampler moved the poses
    torch.testing.assert_close(out_g, g @ out, atol=1e-6, rtol=1e-6)


@pytest.mark.parametrize("dtype,atol,init", [(torch.float64, 1e-6, {}), (torch.float32, 2e-3, {}),
                                             (torch.float64, 1e-6, {"init_axis": "long", "init_offset": (0.0, 0.01, 0.04)})])
def test_provider_estimate_is_left_equivariant_untrained(dtype, atol, init):
    provider = DiffEDFReference(_tiny_model(dtype, **init))
    pts, col, g_true = _scene(5)
    g = _rand_g(5)
    provider.reset(7)
    est = provider.estimate(SceneObservation(points=pts, colors=col, nominal_pose=g_true))
    provider.reset(7)
    est_g = provider.estimate(SceneObservation(points=geo.transform_points(g, pts), colors=col, nominal_pose=g @ g_true))
    assert est.candidates.shape == (6, 4, 4) and est.energies.shape == (6,)
    np.testing.assert_allclose(est_g.candidates, g @ est.candidates, atol=atol)
    np.testing.assert_allclose(est_g.energies, est.energies, rtol=atol, atol=atol)
    np.testing.assert_allclose(est_g.pose, g @ est.pose, atol=atol)
    geo.check_pose(est.pose, "pose")


def test_save_pretrained_round_trip(tmp_path):
    provider = DiffEDFReference(_tiny_model(torch.float32, seed=3))
    provider.save_pretrained(tmp_path / "edf")
    assert (tmp_path / "edf" / "config.json").exists() and (tmp_path / "edf" / "model.safetensors").exists()
    loaded = DiffEDFReference.from_pretrained(str(tmp_path / "edf"), num_steps=3)
    assert loaded.config == provider.config and loaded.num_steps == 3
    for a, b in zip(provider.model.state_dict().values(), loaded.model.state_dict().values()):
        torch.testing.assert_close(a, b)
    pts, col, g_true = _scene(6)
    scene = SceneObservation(points=pts, colors=col, nominal_pose=g_true)
    loaded = DiffEDFReference.from_pretrained(str(tmp_path / "edf"))
    np.testing.assert_allclose(loaded.estimate(scene).pose, provider.estimate(scene).pose, atol=1e-6)


def test_training_reduces_the_denoising_loss():
    model = _tiny_model(torch.float32)
    scenes = [TrainingScene(*_scene(s, kind)[:3]) for s, kind in [(10, "flat"), (11, "tilted")]]
    hist = train_diffedf(model, scenes, steps=60, lr=1e-2, batch_poses=16, progress=False)
    first = np.mean([h["score"] for h in hist[:10]])
    last = np.mean([h["score"] for h in hist[-10:]])
    assert last < 0.9 * first, (first, last)
    assert np.isfinite([h["nce"] for h in hist]).all()


@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(points=None), "no point cloud"),
        (dict(points=np.zeros((5, 3))), "only 5 points"),
        (dict(points=np.full((100, 3), np.nan)), "NaN"),
        (dict(points=np.random.default_rng(0).normal(size=(100, 3)), colors=np.zeros((100, 4))), "colors"),
        (dict(points=np.random.default_rng(0).normal(size=(100, 3)), colors=np.full((100, 3), 255.0)), "255"),
    ],
)
def test_provider_bad_inputs_raise_clear_errors(kw, match):
    with pytest.raises(ValueError, match=match):
        DiffEDFReference(_tiny_model(torch.float32)).estimate(SceneObservation(**kw))


def test_config_validation_and_training_input_errors():
    with pytest.raises(ValueError, match="sigma_min"):
        DiffEDFConfig(sigma_min=2.0)
    with pytest.raises(ValueError, match="query_points"):
        DiffEDFConfig(query_points=((0.0, 0.0),))
    with pytest.raises(ValueError, match="no training scenes"):
        train_diffedf(_tiny_model(torch.float32), [], steps=1, progress=False)


def test_provider_postprocess_overrides_are_checked():
    with pytest.raises(ValueError, match="postprocess: unknown keys"):
        DiffEDFReference(_tiny_model(torch.float32), postprocess={"trimm": 2})
    provider = DiffEDFReference(_tiny_model(torch.float32), postprocess={"trim": 2, "keep_best": None})
    assert provider.postprocess == {"trim": 2, "keep_best": None}


def test_from_pretrained_with_a_hub_repo_id_goes_through_the_hub_client(monkeypatch, tmp_path):
    """A repo id (not a folder) is resolved by huggingface_hub; offline and uncached it fails loudly."""
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    monkeypatch.setenv("HF_HUB_CACHE", str(tmp_path / "empty_cache"))
    import huggingface_hub.constants as hub_constants

    monkeypatch.setattr(hub_constants, "HF_HUB_OFFLINE", True)
    monkeypatch.setattr(hub_constants, "HF_HUB_CACHE", str(tmp_path / "empty_cache"))
    with pytest.raises(FileNotFoundError):
        DiffEDFReference.from_pretrained("lerobot-equicontact/diffedf-does-not-exist")


def test_provider_without_a_model_warns_that_it_is_untrained():
    with pytest.warns(UserWarning, match="UNTRAINED"):
        DiffEDFReference(config=DiffEDFConfig(**TINY))


def test_peg_config_starts_the_samples_along_the_long_axis_at_the_tip():
    """``object_config("peg")``: the initial frames' z runs along a peg-like cloud's long axis, signed by
    the nominal pose, their origins ``init_offset`` from the centroid towards the tip."""
    from lerobot_equicontact.reference.diffedf.config import PEG_TIP_FROM_CENTROID, object_config

    rng = np.random.default_rng(0)
    g = _rand_g(9)
    local = np.c_[rng.uniform(-0.0125, 0.0125, (800, 2)), rng.uniform(-0.09, 0.0, 800)]  # peg frame: tip at z=0
    cfg = object_config("peg", **{k: v for k, v in TINY.items() if k != "trim"}, init_tilt=0.0, sigma_trans=1e-6)
    provider = DiffEDFReference(DiffEDFModel(cfg).double().eval())
    T = provider.initial_poses(geo.transform_points(g, local), g, torch.Generator().manual_seed(0)).numpy()
    np.testing.assert_allclose(T[:, :3, 2], np.tile(g[:3, 2], (len(T), 1)), atol=0.02)  # z along the peg (sampled cloud: ~1 deg), signed like the nominal
    tip = geo.transform_points(g, np.array([[0.0, 0.0, local[:, 2].mean() + PEG_TIP_FROM_CENTROID]]))[0]
    np.testing.assert_allclose(T[:, :3, 3], np.tile(tip, (len(T), 1)), atol=2e-3)
    with pytest.raises(ValueError, match="init_axis"):
        DiffEDFConfig(init_axis="short")
