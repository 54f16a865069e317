"""Array-backend dispatch: every geometry function accepts numpy arrays or torch tensors.

The functions in :mod:`lerobot_equicontact.geometry` are written once against the small
namespace returned by :func:`backend`, which maps to numpy for ``np.ndarray`` inputs and to
torch (differentiable, any device) for ``torch.Tensor`` inputs. torch is imported lazily so
that numpy-only callers (the simulator) never pay for it.
"""

from __future__ import annotations

import sys
from types import SimpleNamespace
from typing import Any

import numpy as np


def is_torch(x: Any) -> bool:
    torch = sys.modules.get("torch")
    return torch is not None and isinstance(x, torch.Tensor)


def _np_backend() -> SimpleNamespace:
    return SimpleNamespace(
        name="numpy",
        stack=lambda xs, axis: np.stack(xs, axis=axis),
        cat=lambda xs, axis: np.concatenate(xs, axis=axis),
        norm=lambda x, axis, keepdims=False: np.linalg.norm(x, axis=axis, keepdims=keepdims),
        sum=lambda x, axis, keepdims=False: np.sum(x, axis=axis, keepdims=keepdims),
        where=np.where,
        sqrt=np.sqrt,
        sin=np.sin,
        cos=np.cos,
        arccos=np.arccos,
        atan2=np.arctan2,
        clip=np.clip,
        abs=np.abs,
        zeros_like=np.zeros_like,
        ones_like=np.ones_like,
        eye_like=lambda x, n: np.broadcast_to(np.eye(n, dtype=x.dtype), (*x.shape[:-1], n, n)).copy(),
        swap=lambda x: np.swapaxes(x, -1, -2),
        matmul=np.matmul,
        einsum=np.einsum,
        argmax=lambda x, axis: np.argmax(x, axis=axis),
        take_along=lambda x, idx, axis: np.take_along_axis(x, idx, axis=axis),
        expand_dims=lambda x, axis: np.expand_dims(x, axis),
        isfinite=np.isfinite,
        all=np.all,
        maximum=np.maximum,
        sign=np.sign,
        log10=np.log10,
        pow10=lambda x: np.power(10.0, x),
        diag_embed=lambda x: x[..., :, None] * np.eye(x.shape[-1], dtype=x.dtype),
        diagonal=lambda x: np.diagonal(x, axis1=-2, axis2=-1),
        trace=lambda x: np.trace(x, axis1=-2, axis2=-1),
        eps=lambda x: np.finfo(x.dtype).eps,
        to_float=lambda x: float(x),
    )


def _torch_backend() -> SimpleNamespace:
    import torch

    return SimpleNamespace(
        name="torch",
        stack=lambda xs, axis: torch.stack(xs, dim=axis),
        cat=lambda xs, axis: torch.cat(xs, dim=axis),
        norm=lambda x, axis, keepdims=False: torch.linalg.norm(x, dim=axis, keepdim=keepdims),
        sum=lambda x, axis, keepdims=False: torch.sum(x, dim=axis, keepdim=keepdims),
        where=torch.where,
        sqrt=torch.sqrt,
        sin=torch.sin,
        cos=torch.cos,
        arccos=torch.arccos,
        atan2=torch.atan2,
        clip=torch.clamp,
        abs=torch.abs,
        zeros_like=torch.zeros_like,
        ones_like=torch.ones_like,
        eye_like=lambda x, n: torch.eye(n, dtype=x.dtype, device=x.device).expand(*x.shape[:-1], n, n).clone(),
        swap=lambda x: x.transpose(-1, -2),
        matmul=torch.matmul,
        einsum=torch.einsum,
        argmax=lambda x, axis: torch.argmax(x, dim=axis),
        take_along=lambda x, idx, axis: torch.take_along_dim(x, idx, dim=axis),
        expand_dims=lambda x, axis: x.unsqueeze(axis),
        isfinite=torch.isfinite,
        all=torch.all,
        maximum=torch.maximum,
        sign=torch.sign,
        log10=torch.log10,
        pow10=lambda x: torch.pow(10.0, x),
        diag_embed=torch.diag_embed,
        diagonal=lambda x: torch.diagonal(x, dim1=-2, dim2=-1),
        trace=lambda x: torch.diagonal(x, dim1=-2, dim2=-1).sum(-1),
        eps=lambda x: torch.finfo(x.dtype).eps,
        to_float=lambda x: float(x.detach().cpu()),
    )


_NP = _np_backend()
_TORCH: SimpleNamespace | None = None


def backend(x: Any) -> SimpleNamespace:
    """Return the array namespace matching ``x`` (torch for tensors, numpy otherwise)."""
    global _TORCH
    if is_torch(x):
        if _TORCH is None:
            _TORCH = _torch_backend()
        return _TORCH
    return _NP


def as_array(x: Any) -> Any:
    """Pass tensors through; turn anything else (lists, scalars, ints) into a float numpy array."""
    if is_torch(x):
        return x if x.is_floating_point() else x.double()
    x = np.asarray(x)
    if not np.issubdtype(x.dtype, np.floating):
        x = x.astype(np.float64)
    return x
