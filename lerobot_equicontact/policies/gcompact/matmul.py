"""oneDNN matrix multiplies for G-CompACT's training step on CPU (option ``onednn_matmuls``).

PyTorch runs a float32 ``nn.Linear`` on CPU through MKL's SGEMM. On the AMD EPYC VMs this project
is measured on, MKL reached 101.8 GFLOP/s on one core; oneDNN, which PyTorch ships and already uses
for its convolutions, reached 220.2 GFLOP/s on the same products (``perf/train_flops.py`` times
torch, numpy's OpenBLAS and oneDNN side by side). Most of
a training step's work at the paper's sizes is ACT's linear layers: the FFNs and the attention
projections of the CVAE encoder, the encoder and the decoder (``perf/train_flops.py``).

:func:`use_onednn_matmuls` re-types a module's ``nn.Linear`` and ``nn.MultiheadAttention``
submodules in place. Their parameters, names and initialisation stay as they are, so checkpoints
are unchanged. In training mode, and for float32 CPU tensors outside autocast, their forward runs its
products through oneDNN (``torch.ops.mkldnn._linear_pointwise``, forward and backward). In eval mode
(inference, ONNX export) and everywhere else they run PyTorch's own forward, unchanged.

:class:`OneDNNMultiheadAttention` computes what ``torch.nn.functional.multi_head_attention_forward``
computes on its ``need_weights`` path: the same in-projection split, the same scaled ``baddbmm``,
softmax and dropout on the attention weights, drawn in the same order and shape, so a seeded
training step draws the same dropout masks. It covers ACT's use (sequence-first, packed
in-projection, an optional key padding mask). Any other call (an attention mask, ``batch_first``,
``bias_k``, a causal hint) goes to PyTorch's forward.

The products equal PyTorch's up to float rounding (``tests/policies/test_gcompact_matmul.py``).
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn
from torch.nn import functional as F


def available() -> bool:
    """Whether this PyTorch build has oneDNN's fused linear operator."""
    return torch.backends.mkldnn.is_available() and hasattr(torch.ops.mkldnn, "_linear_pointwise")


def _onednn_mm(x: Tensor, w: Tensor, b: Tensor | None) -> Tensor:
    """``x @ w.T + b`` for 2-D ``x`` (rows, in) and ``w`` (out, in), through oneDNN (strided views accepted)."""
    return torch.ops.mkldnn._linear_pointwise(x, w, b, "none", [], "")


class _OneDNNLinear(torch.autograd.Function):
    @staticmethod
    def forward(ctx, x: Tensor, w: Tensor, b: Tensor | None) -> Tensor:
        x2 = x.reshape(-1, x.shape[-1])
        ctx.save_for_backward(x2, w)
        ctx.x_shape, ctx.has_bias = x.shape, b is not None
        return _onednn_mm(x2, w, b).view(*x.shape[:-1], w.shape[0])

    @staticmethod
    def backward(ctx, grad: Tensor):
        x2, w = ctx.saved_tensors
        g2 = grad.reshape(-1, grad.shape[-1])
        grad_x = grad_w = grad_b = None
        if ctx.needs_input_grad[0]:
            grad_x = _onednn_mm(g2, w.t(), None).view(ctx.x_shape)  # g @ w
        if ctx.needs_input_grad[1]:
            grad_w = _onednn_mm(g2.t(), x2.t(), None)  # g.T @ x
        if ctx.has_bias and ctx.needs_input_grad[2]:
            grad_b = g2.sum(0)
        return grad_x, grad_w, grad_b


def _applies(x: Tensor, w: Tensor) -> bool:
    return (
        x.device.type == "cpu" and x.dtype == torch.float32 and w.dtype == torch.float32 and x.dim() >= 2
        and x.numel() > 0 and not torch.is_autocast_enabled("cpu") and available()
    )


def linear(x: Tensor, w: Tensor, b: Tensor | None = None) -> Tensor:
    """``F.linear``, through oneDNN for float32 CPU tensors outside autocast."""
    if _applies(x, w):
        return _OneDNNLinear.apply(x, w, b)
    return F.linear(x, w, b)


class OneDNNLinear(nn.Linear):
    """``nn.Linear`` whose training-mode forward is :func:`linear`."""

    def forward(self, x: Tensor) -> Tensor:
        if self.training:
            return linear(x, self.weight, self.bias)
        return super().forward(x)


class OneDNNMultiheadAttention(nn.MultiheadAttention):
    """``nn.MultiheadAttention`` whose training-mode projections run through :func:`linear`."""

    def forward(self, query: Tensor, key: Tensor, value: Tensor, key_padding_mask: Tensor | None = None,
                need_weights: bool = True, attn_mask: Tensor | None = None, average_attn_weights: bool = True,
                is_causal: bool = False):
        supported = (
            self.training and attn_mask is None and not is_causal and not self.batch_first
            and self._qkv_same_embed_dim and self.bias_k is None and not self.add_zero_attn
            and self.in_proj_bias is not None and query.dim() == 3 and _applies(query, self.in_proj_weight)
        )
        if not supported:
            return super().forward(query, key, value, key_padding_mask=key_padding_mask, need_weights=need_weights,
                                   attn_mask=attn_mask, average_attn_weights=average_attn_weights,
                                   is_causal=is_causal)
        tgt_len, bsz, embed_dim = query.shape
        src_len, heads = key.shape[0], self.num_heads
        head_dim = embed_dim // heads
        # _in_projection_packed: one product when query, key and value are one tensor, else split
        w, b = self.in_proj_weight, self.in_proj_bias
        if query is key and key is value:
            q, k, v = linear(query, w, b).unflatten(-1, (3, embed_dim)).unbind(-2)
        elif key is value:
            w_q, w_kv = w.split([embed_dim, 2 * embed_dim])
            b_q, b_kv = b.split([embed_dim, 2 * embed_dim])
            q = linear(query, w_q, b_q)
            k, v = linear(key, w_kv, b_kv).unflatten(-1, (2, embed_dim)).unbind(-2)
        else:
            (w_q, w_k, w_v), (b_q, b_k, b_v) = w.chunk(3), b.chunk(3)
            q, k, v = linear(query, w_q, b_q), linear(key, w_k, b_k), linear(value, w_v, b_v)
        q = q.reshape(tgt_len, bsz * heads, head_dim).transpose(0, 1)
        k = k.reshape(src_len, bsz * heads, head_dim).transpose(0, 1)
        v = v.reshape(src_len, bsz * heads, head_dim).transpose(0, 1)
        q_scaled = q * math.sqrt(1.0 / float(head_dim))
        if key_padding_mask is not None:
            mask = key_padding_mask
            if mask.dtype == torch.bool:
                mask = torch.zeros_like(mask, dtype=q.dtype).masked_fill_(mask, float("-inf"))
            mask = mask.view(bsz, 1, 1, src_len).expand(-1, heads, -1, -1).reshape(bsz * heads, 1, src_len)
            weights = torch.baddbmm(mask, q_scaled, k.transpose(-2, -1))
        else:
            weights = torch.bmm(q_scaled, k.transpose(-2, -1))
        weights = F.softmax(weights, dim=-1)
        if self.dropout > 0.0:
            weights = F.dropout(weights, p=self.dropout)
        out = torch.bmm(weights, v).transpose(0, 1).contiguous().view(tgt_len * bsz, embed_dim)
        out = linear(out, self.out_proj.weight, self.out_proj.bias).view(tgt_len, bsz, embed_dim)
        if not need_weights:
            return out, None
        weights = weights.view(bsz, heads, tgt_len, src_len)
        return out, weights.mean(dim=1) if average_attn_weights else weights


def use_onednn_matmuls(module: nn.Module) -> int:
    """Re-type ``module``'s ``nn.Linear`` and ``nn.MultiheadAttention`` submodules (exact types, in
    place; parameters untouched) so that their training-mode forward uses oneDNN. Returns how many
    were re-typed; 0 where this PyTorch has no oneDNN linear."""
    if not available():
        return 0
    swaps = {nn.Linear: OneDNNLinear, nn.MultiheadAttention: OneDNNMultiheadAttention}
    n = 0
    for sub in module.modules():
        new = swaps.get(type(sub))
        if new is not None:
            sub.__class__ = new
            n += 1
    return n
