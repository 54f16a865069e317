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
        broadcast_to=np.broadcast_to,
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
        fmax=lambda x: float(np.finfo(x.dtype).max),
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
        broadcast_to=torch.broadcast_to,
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
        fmax=lambda x: float(torch.finfo(x.dtype).max),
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


def numel(x: Any) -> int:
    """Number of elements of a numpy array or torch tensor."""
    n = getattr(x, "numel", None)
    return int(n()) if callable(n) else int(x.size)


def _bad_type(name: str, what: str) -> ValueError:
    return ValueError(f"{name} must be a real-valued numeric array (numpy, torch or a nested list of numbers), got {what}.")


def as_array(x: Any, name: str = "input") -> Any:
    """Turn one argument into a float array of its own backend.

    Tensors stay tensors (integer/bool ones become float64), numpy float arrays pass through,
    lists, scalars and integer/bool arrays become float64 numpy arrays. Complex, string and object
    inputs raise ``ValueError`` naming ``name``.
    """
    if type(x) is np.ndarray and x.dtype.kind == "f":  # the common case, kept cheap
        return x
    if is_torch(x):
        if x.is_floating_point():
            return x
        if x.is_complex():
            raise _bad_type(name, f"a complex tensor ({x.dtype})")
        return x.double()
    try:
        a = np.asarray(x)
    except (ValueError, TypeError) as err:  # ragged nested lists
        raise _bad_type(name, f"{type(x).__name__} ({err})") from None
    kind = a.dtype.kind
    if kind == "f":
        return a
    if kind in "biu":
        return a.astype(np.float64)
    raise _bad_type(name, f"dtype {a.dtype}" if kind != "O" else f"{type(x).__name__}")


def as_arrays(fn: str, **named: Any) -> tuple[Any, ...]:
    """Convert several arguments of function ``fn`` to one backend, dtype and device.

    The rule (stated in the package docstring): if any argument is a torch tensor, every argument
    becomes a torch tensor on that tensor's device, with the floating dtype of the torch
    arguments (promoted, float32 + float64 -> float64); numpy arrays and lists are converted to
    it. Without tensors, the floating numpy arguments decide (promoted the same way). Lists,
    scalars and integer arrays always take that dtype (float64 when there is none). Tensors on
    two devices raise ``ValueError`` naming both arguments.
    """
    xs = list(named.values())
    if all(type(x) is np.ndarray for x in xs):  # numpy-only fast path
        dts = {x.dtype for x in xs}
        if len(dts) == 1 and xs[0].dtype.kind == "f":
            return tuple(xs)
    names = list(named)
    floats = [(k, x) for k, x in named.items() if (is_torch(x) and x.is_floating_point())]
    tensors = [(k, x) for k, x in named.items() if is_torch(x)]
    if tensors:
        import torch

        k0, t0 = tensors[0]
        for k, t in tensors[1:]:
            if t.device != t0.device:
                raise ValueError(
                    f"{fn}: {k} is on {t.device} but {k0} is on {t0.device}; move all tensor inputs to one device."
                )
        dt = None
        for _, t in floats:
            dt = t.dtype if dt is None else torch.promote_types(dt, t.dtype)
        dt = dt or torch.float64
        out = []
        for k, x in zip(names, xs):
            if is_torch(x):
                if x.is_complex():
                    raise _bad_type(f"{fn}: {k}", f"a complex tensor ({x.dtype})")
                out.append(x if x.dtype == dt else x.to(dt))
            else:
                out.append(torch.as_tensor(as_array(x, f"{fn}: {k}"), dtype=dt, device=t0.device))
        return tuple(out)
    arrs = [as_array(x, f"{fn}: {k}") for k, x in zip(names, xs)]
    float_dts = [x.dtype for x in xs if isinstance(x, np.ndarray) and x.dtype.kind == "f"]
    dt = np.result_type(*float_dts) if float_dts else np.dtype(np.float64)
    return tuple(a if a.dtype == dt else a.astype(dt) for a in arrs)
