"""oneDNN matmuls (``onednn_matmuls``) change nothing but the kernel: the re-typed ``nn.Linear`` and
``nn.MultiheadAttention`` against PyTorch's own modules, forward and backward, with dropout drawn
from the same seed, and a G-CompACT training step with the option on and off."""

from __future__ import annotations

import copy

import pytest
import torch
from torch import nn

from lerobot_equicontact.policies.gcompact import matmul
from lerobot_equicontact.policies.gcompact.matmul import OneDNNLinear, OneDNNMultiheadAttention, use_onednn_matmuls
from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy

from test_gcompact import tiny_config, training_batch  # noqa: E402

pytestmark = pytest.mark.skipif(not matmul.available(), reason="this PyTorch has no oneDNN linear")


def _retyped(module: nn.Module) -> nn.Module:
    fast = copy.deepcopy(module)
    assert use_onednn_matmuls(fast) >= 1
    return fast


def _grads(tensors) -> list[torch.Tensor]:
    return [t.grad.clone() for t in tensors]


@pytest.mark.parametrize("bias", [True, False])
def test_linear_forward_and_backward_match_torch(bias):
    torch.manual_seed(0)
    ref = nn.Linear(48, 80, bias=bias)
    fast = _retyped(ref)
    assert type(fast) is OneDNNLinear and fast.state_dict().keys() == ref.state_dict().keys()
    x = torch.randn(7, 5, 48)
    results = []
    for m in (ref, fast):
        xi = x.clone().requires_grad_(True)
        y = m(xi)
        y.backward(torch.linspace(-1, 1, y.numel()).view_as(y))
        results.append((y.detach(), _grads([xi, *m.parameters()])))
    (y1, g1), (y2, g2) = results
    assert y2.shape == (7, 5, 80)
    assert torch.allclose(y1, y2, atol=1e-5)
    for a, b in zip(g1, g2):
        assert torch.allclose(a, b, atol=1e-4), (a - b).abs().max()


def _attention_inputs(kind: str, length: int = 9, source: int = 11, batch: int = 3, dim: int = 32):
    x = torch.randn(length, batch, dim, requires_grad=True)
    if kind == "self, keys with a position embedding":  # ACT's encoder layers: q is k, v differs
        q = k = x + torch.randn(length, 1, dim)
        return [x], (q, k, x)
    if kind == "packed":  # q is k is v
        return [x], (x, x, x)
    memory = torch.randn(source, batch, dim, requires_grad=True)  # ACT's decoder cross-attention
    if kind == "cross, k is v":
        return [x, memory], (x, memory, memory)
    return [x, memory], (x, memory + torch.randn(source, 1, dim), memory)


@pytest.mark.parametrize("kind", ["self, keys with a position embedding", "packed", "cross, k is v", "cross"])
@pytest.mark.parametrize("padding", [False, True])
def test_attention_matches_torch_in_training_with_the_same_dropout(kind, padding):
    torch.manual_seed(1)
    ref = nn.MultiheadAttention(32, 4, dropout=0.3)
    fast = _retyped(ref)
    assert type(fast) is OneDNNMultiheadAttention
    results = []
    for m in (ref, fast):
        torch.manual_seed(2)
        leaves, (q, k, v) = _attention_inputs(kind)
        mask = None
        if padding:
            mask = torch.zeros(3, k.shape[0], dtype=torch.bool)
            mask[0, -3:] = True
            mask[2, 1] = True
        m.train()
        torch.manual_seed(3)  # the attention dropout's mask
        out, weights = m(q, k, value=v, key_padding_mask=mask)
        out.backward(torch.cos(torch.arange(out.numel(), dtype=torch.float32)).view_as(out))
        results.append((out.detach(), weights.detach(), _grads([*leaves, *m.parameters()])))
    (o1, w1, g1), (o2, w2, g2) = results
    assert torch.allclose(o1, o2, atol=1e-5), (o1 - o2).abs().max()
    assert torch.allclose(w1, w2, atol=1e-6)
    for a, b in zip(g1, g2):
        assert torch.allclose(a, b, atol=1e-4), (a - b).abs().max()


def test_eval_mode_autocast_and_unsupported_calls_run_torchs_own_forward(monkeypatch):
    torch.manual_seed(0)
    ref_lin, ref_att = nn.Linear(16, 8), nn.MultiheadAttention(16, 2)
    fast_lin, fast_att = _retyped(ref_lin), _retyped(ref_att)
    calls = []
    monkeypatch.setattr(matmul, "_onednn_mm", lambda *a: calls.append(1) or torch.ops.mkldnn._linear_pointwise(
        *a, "none", [], ""))
    x = torch.randn(5, 2, 16)
    for m in (ref_lin, fast_lin, ref_att, fast_att):
        m.eval()
    assert torch.equal(fast_lin(x), ref_lin(x))
    assert torch.equal(fast_att(x, x, x)[0], ref_att(x, x, x)[0])
    fast_lin.train()
    fast_att.train()
    with torch.autocast("cpu", dtype=torch.bfloat16):
        assert fast_lin(x).dtype == torch.bfloat16
    causal = nn.Transformer.generate_square_subsequent_mask(5)
    fast_att(x, x, x, attn_mask=causal)  # an attention mask: not ACT's use
    assert calls == []
    fast_lin(x)
    assert calls == [1]


def test_gcompact_training_step_is_the_same_with_and_without_onednn():
    batch = training_batch(batch_size=3)
    batch["action_is_pad"][1, -2:] = True  # the CVAE encoder's key padding mask
    torch.manual_seed(0)
    plain = GCompactPolicy(tiny_config(onednn_matmuls=False, dropout=0.2))
    fast = GCompactPolicy(tiny_config(onednn_matmuls=True, dropout=0.2))
    fast.load_state_dict(plain.state_dict())
    assert fast.state_dict().keys() == plain.state_dict().keys()
    assert any(isinstance(m, OneDNNMultiheadAttention) for m in fast.model.modules())
    assert not any(isinstance(m, (OneDNNLinear, OneDNNMultiheadAttention)) for m in plain.modules())
    results = []
    for policy in (plain, fast):
        policy.train()
        torch.manual_seed(7)  # dropout masks and the CVAE's reparameterisation noise
        loss, _ = policy.forward(batch)
        loss.backward()
        results.append((loss.detach(), {n: p.grad for n, p in policy.named_parameters() if p.grad is not None}))
    (l1, g1), (l2, g2) = results
    assert torch.allclose(l1, l2, rtol=1e-5)
    assert g1.keys() == g2.keys() and any("vae_encoder.layers.0.self_attn.in_proj_weight" in k for k in g1)
    for k in g1:
        assert torch.allclose(g1[k], g2[k], rtol=1e-3, atol=1e-5), k
