"""The speed paths of G-CompACT change nothing but the speed: the batched camera trunk, the fused
AdamW preset and the ONNX Runtime inference backend against the plain PyTorch policy."""

from __future__ import annotations

import json

import pytest
import torch
from lerobot.optim.optimizers import AdamWConfig

from lerobot_equicontact.errors import UserError
from lerobot_equicontact.policies.gcompact.configuration_gcompact import GCompactConfig
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy
from lerobot_equicontact.policies.gcompact.optim import FusedAdamWConfig

from test_gcompact import make_policy, observation, tiny_config, training_batch  # noqa: E402


def _grads(policy) -> dict[str, torch.Tensor]:
    return {n: p.grad.clone() for n, p in policy.named_parameters() if p.grad is not None}


def test_batched_camera_trunk_is_acts_per_camera_loop():
    policy = make_policy()
    policy.train()
    batch = training_batch(batch_size=3)
    results = {}
    for batched in (True, False):
        policy.model.batch_cameras = batched
        policy.zero_grad()
        torch.manual_seed(7)  # the CVAE's reparameterisation noise
        loss, _ = policy.forward(batch)
        loss.backward()
        policy.eval()
        results[batched] = (loss.detach(), _grads(policy), policy.predict_action_chunk(observation(3)))
        policy.train()
    (l1, g1, a1), (l2, g2, a2) = results[True], results[False]
    assert torch.allclose(l1, l2, rtol=1e-5, atol=1e-6)
    assert g1.keys() == g2.keys() and any(k.startswith("model.backbone.trunk") for k in g1)
    for k in g1:
        assert torch.allclose(g1[k], g2[k], rtol=1e-3, atol=1e-5), k
    assert torch.allclose(a1, a2, atol=1e-5)


def test_fused_adamw_preset_is_adamw_and_resumes_from_its_config():
    config = tiny_config()
    preset = config.get_optimizer_preset()
    assert isinstance(preset, FusedAdamWConfig) and preset.type == "adamw_fused"
    assert type(tiny_config(optimizer_fused=False).get_optimizer_preset()) is AdamWConfig
    # same update as torch's AdamW, one kernel (CPU has a fused kernel)
    torch.manual_seed(0)
    a, b = torch.nn.Linear(4, 3), torch.nn.Linear(4, 3)
    b.load_state_dict(a.state_dict())
    fused = preset.build([{"params": list(a.parameters())}])
    plain = AdamWConfig(**vars(preset)).build([{"params": list(b.parameters())}])
    assert fused.defaults.get("fused") is True
    for _ in range(3):
        for m, opt in ((a, fused), (b, plain)):
            opt.zero_grad()
            m(torch.ones(2, 4)).square().sum().backward()
            opt.step()
    for p, q in zip(a.parameters(), b.parameters()):
        assert torch.allclose(p, q, atol=1e-6)
    # a saved train config names the type; parsing it back finds our registration
    from lerobot.optim.optimizers import OptimizerConfig

    assert OptimizerConfig.get_choice_class("adamw_fused") is FusedAdamWConfig
    assert json.loads(json.dumps({"type": preset.type}))["type"] in OptimizerConfig.get_known_choices()


def _onnx_policy():
    """An eval-mode policy switched to the onnxruntime backend (no session yet), an observation and
    the PyTorch chunk for it."""
    pytest.importorskip("onnxruntime")
    policy = make_policy()
    policy.eval()
    obs = observation(batch_size=1)
    expected = policy.predict_action_chunk(obs)
    policy.config.inference_backend = "onnxruntime"
    return policy, obs, expected


def test_onnxruntime_backend_gives_the_torch_actions_and_follows_the_weights(tmp_path):
    policy, obs, expected = _onnx_policy()
    got = policy.predict_action_chunk(obs)
    assert policy._onnx is not None and got.shape == expected.shape
    assert torch.allclose(got, expected, atol=1e-4)
    # a different batch size reuses the same graph (dynamic batch)
    obs3 = observation(batch_size=3, seed=4)
    policy.config.inference_backend = "torch"
    expected3 = policy.predict_action_chunk(obs3)
    policy.config.inference_backend = "onnxruntime"
    assert torch.allclose(policy.predict_action_chunk(obs3), expected3, atol=1e-4)
    # select_action (temporal ensembling) through the backend
    policy.reset()
    action = policy.select_action(obs)
    assert action.shape == (1, expected.shape[-1]) and torch.isfinite(action).all()
    # new weights: training mode drops the session, the next prediction follows the new network
    policy.train()
    assert policy._onnx is None
    with torch.no_grad():
        policy.model.action_head.bias.add_(1.0)
    policy.eval()
    assert torch.allclose(policy.predict_action_chunk(obs), expected + 1.0, atol=1e-4)
    # the option is saved with the checkpoint and overridable on load
    policy.config.inference_backend = "onnxruntime"
    policy.save_pretrained(tmp_path)
    assert json.loads((tmp_path / "config.json").read_text())["inference_backend"] == "onnxruntime"
    reloaded = GCompactPolicy.from_pretrained(tmp_path)
    assert reloaded.config.inference_backend == "onnxruntime"
    assert torch.allclose(reloaded.predict_action_chunk(obs), expected + 1.0, atol=1e-4)


def test_eval_switches_every_submodule_and_skips_only_when_all_are_in_eval_mode():
    """eval() is called at every select_action: a no-op when nothing is in training mode, the full
    nn.Module switch otherwise (a submodule put back in training mode, e.g. by a user's loop)."""
    policy = make_policy()
    policy.train()
    assert all(m.training for m in policy.modules())
    assert policy.eval() is policy and not any(m.training for m in policy.modules())
    policy.eval()  # nothing to switch
    assert not any(m.training for m in policy.modules())
    policy.model.backbone.train()  # one submodule only
    dropout = next(m for m in policy.modules() if isinstance(m, torch.nn.Dropout))
    dropout.train()
    policy.eval()
    assert not any(m.training for m in policy.modules())
    # and an eval-mode policy predicts deterministically (dropout off) through select_action
    obs = observation(batch_size=2, seed=3)
    assert torch.equal(policy.predict_action_chunk(obs), policy.predict_action_chunk(obs))


def test_onnxruntime_backend_first_called_under_bf16_autocast_gives_the_fp32_actions():
    """``lerobot-eval`` runs a ``--policy.use_amp=true`` checkpoint under ``torch.autocast`` (bf16 on a
    CPU): the graph is exported in fp32 all the same (traced there, ONNX Runtime rejected its bf16 casts)."""
    policy, obs, expected = _onnx_policy()
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16):
        got = policy.predict_action_chunk(obs)
    assert got.dtype == torch.float32 and torch.allclose(got, expected, atol=1e-4)


def test_a_training_step_under_bf16_autocast_is_the_fp32_step_to_bf16_precision():
    """``lerobot-train --policy.use_amp=true`` on a CPU: the forward under bf16 autocast (Accelerate's
    ``mixed_precision="bf16"``). The loss and the gradients match fp32 to bf16's precision; the weights
    and their gradients stay fp32, and every parameter that trains in fp32 gets a gradient."""
    batch = training_batch(batch_size=3)
    results = {}
    for amp in (False, True):
        policy = make_policy()
        policy.train()
        torch.manual_seed(7)  # the CVAE's reparameterisation noise
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=amp):
            loss, _ = policy.forward(batch)
        loss.backward()
        results[amp] = (loss.detach().float(), _grads(policy))
    (l32, g32), (l16, g16) = results[False], results[True]
    assert torch.isfinite(l16) and torch.allclose(l16, l32, rtol=0.05)
    assert g16.keys() == g32.keys() and any(k.startswith("model.backbone.trunk") for k in g16)
    for k in g16:
        assert g16[k].dtype == torch.float32 and torch.isfinite(g16[k]).all(), k
    flat32 = torch.cat([g.flatten() for g in g32.values()])
    flat16 = torch.cat([g16[k].flatten() for k in g32])
    assert torch.nn.functional.cosine_similarity(flat32, flat16, dim=0) > 0.99


def test_bad_inference_backend_is_one_line():
    with pytest.raises(UserError, match="inference_backend must be one of"):
        tiny_config(inference_backend="tensorrt")
    assert "onnxruntime" in GCompactConfig.__doc__


def test_onnxruntime_int8_backend_quantizes_the_matmuls_and_stays_near_the_torch_actions():
    pytest.importorskip("onnxruntime")
    onnx = pytest.importorskip("onnx")
    from lerobot_equicontact.policies.gcompact.onnx_runtime import InferenceGraph, export_onnx, quantize_int8

    policy = make_policy()
    policy.eval()
    obs = observation(batch_size=2, seed=3)
    expected = policy.predict_action_chunk(obs)
    policy.config.inference_backend = "onnxruntime"
    fp32 = policy.predict_action_chunk(obs)
    policy.config.inference_backend = "onnxruntime_int8"  # the session is rebuilt for the new backend
    got = policy.predict_action_chunk(obs)
    assert got.shape == expected.shape and torch.isfinite(got).all()
    # quantized: not the fp32 graph's actions, but near them (normalised units)
    assert (got - fp32).abs().max() > 1e-6
    assert (got - expected).abs().max() < 0.1
    # the graph that runs has integer matrix products in place of the float ones
    images = [obs[k] for k in policy.config.image_features]
    text = policy.inference_text_embedding()
    blob = export_onnx(InferenceGraph(policy.model, text).eval(), obs["observation.state"], images)
    ops = {n.op_type for n in onnx.load_from_string(quantize_int8(blob)).graph.node}
    plain = {n.op_type for n in onnx.load_from_string(blob).graph.node}
    assert "MatMul" in plain and "MatMulInteger" in ops and "DynamicQuantizeLinear" in ops
    # the option round-trips through the config like the fp32 backend
    assert tiny_config(inference_backend="onnxruntime_int8").inference_backend == "onnxruntime_int8"
