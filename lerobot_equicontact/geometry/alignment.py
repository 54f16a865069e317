"""Rigid alignment and averaging on SE(3)/SO(3): Kabsch, chordal rotation mean, principal frames.

These are the building blocks of the point-cloud reference providers
(:mod:`lerobot_equicontact.reference`). Every function accepts numpy arrays or torch tensors and is
**left-equivariant** by construction: transforming the inputs by ``g = (R_g, p_g)`` transforms the
result by ``g`` (see each docstring for the exact statement).
"""

from __future__ import annotations

from typing import Any

from ._backend import as_array, backend
from .checks import check_finite, check_shape
from .lie import make_pose
from .rotations import project_to_rotation


def _weights(w: Any, like: Any, n_axis: int) -> Any:
    """Weights ``(..., N)`` normalised to sum 1 (uniform when ``w`` is None)."""
    xp = backend(like)
    if w is None:
        w = xp.ones_like(like[..., 0])
    else:
        w = as_array(w)
        if xp.name == "torch":
            import torch

            w = torch.as_tensor(w, dtype=like.dtype, device=like.device)
        else:
            w = w.astype(like.dtype)
        if w.shape != like.shape[:-1]:
            raise ValueError(f"weights: expected shape {tuple(like.shape[:-1])}, got {tuple(w.shape)}.")
        if checks_min(w, xp) < 0:
            raise ValueError("weights: must be non-negative.")
    s = xp.sum(w, -1, keepdims=True)
    if checks_min(s, xp) <= 0:
        raise ValueError("weights: sum to zero; give at least one positive weight.")
    return w / s


def checks_min(x: Any, xp: Any) -> float:
    return xp.to_float(x.min()) if _numel(x) else 0.0


def _numel(x: Any) -> int:
    n = getattr(x, "numel", None)
    return int(n()) if callable(n) else int(x.size)


def kabsch(P: Any, Q: Any, weights: Any = None) -> Any:
    """Rigid transform ``g`` (``(..., 4, 4)``) minimising ``sum_i w_i |g P_i - Q_i|^2``.

    ``P`` and ``Q`` are corresponding points ``(..., N, 3)``. Solution (Kabsch/Umeyama without
    scale): with weighted centroids ``p̄, q̄`` and ``H = sum_i w_i (P_i - p̄)(Q_i - q̄)^T``,
    ``R = proj_SO3(H^T)`` and ``p = q̄ - R p̄``. Left-equivariant in ``Q``:
    ``kabsch(P, g Q) = g kabsch(P, Q)``.
    """
    P, Q = as_array(P), as_array(Q)
    check_shape(P, (3,), "P")
    check_shape(Q, (3,), "Q")
    check_finite(P, "P")
    check_finite(Q, "Q")
    if tuple(P.shape) != tuple(Q.shape):
        raise ValueError(f"kabsch: P {tuple(P.shape)} and Q {tuple(Q.shape)} must have the same shape.")
    if P.shape[-2] < 3:
        raise ValueError(f"kabsch: need at least 3 point pairs, got {P.shape[-2]}.")
    xp = backend(P)
    w = _weights(weights, P, -2)
    pc = xp.einsum("...n,...ni->...i", w, P)
    qc = xp.einsum("...n,...ni->...i", w, Q)
    H = xp.einsum("...n,...ni,...nj->...ij", w, P - pc[..., None, :], Q - qc[..., None, :])
    R = project_to_rotation(xp.swap(H))
    return make_pose(R, qc - xp.einsum("...ij,...j->...i", R, pc))


def rotation_mean(R: Any, weights: Any = None) -> Any:
    """Chordal L2 mean of rotations ``(..., K, 3, 3)`` -> ``(..., 3, 3)``.

    ``argmin_M sum_k w_k |M - R_k|_F^2 = proj_SO3(sum_k w_k R_k)``, the rotation mean scipy's
    ``Rotation.mean`` returns (up to its quaternion formulation). Equivariant on both sides:
    ``mean(A R_k B) = A mean(R_k) B``.
    """
    R = as_array(R)
    check_shape(R, (3, 3), "R")
    if R.ndim < 3 or R.shape[-3] == 0:
        raise ValueError("rotation_mean: expected a non-empty stack of rotations (..., K, 3, 3).")
    xp = backend(R)
    w = _weights(weights, R[..., 0], -1)  # (..., K)
    M = xp.einsum("...k,...kij->...ij", w, R)
    return project_to_rotation(M)


def rotation_angle(R1: Any, R2: Any) -> Any:
    """Geodesic angle (rad, in [0, pi]) between rotations: ``arccos((tr(R1^T R2) - 1) / 2)``."""
    R1, R2 = as_array(R1), as_array(R2)
    check_shape(R1, (3, 3), "R1")
    check_shape(R2, (3, 3), "R2")
    xp = backend(R1)
    c = (xp.einsum("...ij,...ij->...", R1, R2) - 1.0) / 2.0
    return xp.arccos(xp.clip(c, -1.0, 1.0))


def principal_frame(points: Any, weights: Any = None, eps: float = 1e-12) -> Any:
    """Equivariant frame of a point cloud ``(..., N, 3)`` -> pose ``(..., 4, 4)``.

    Origin: the (weighted) centroid ``c``. Axes: eigenvectors of the covariance, ordered by
    **decreasing** variance (so the third axis is the normal of a plate-like cloud). Each axis
    sign is fixed so that the third central moment along it, ``sum_i w_i ((x_i - c) . e)^3``, is
    non-negative; the third axis is then re-derived as ``e1 x e2`` to get a proper rotation, and
    its sign is flipped together with ``e1`` if its own third moment is negative.

    For clouds whose covariance eigenvalues are distinct and whose third moments are non-zero the
    frame is unique, hence ``principal_frame(g X) = g principal_frame(X)``. For symmetric clouds
    (a square board has two equal in-plane variances) the in-plane axes are arbitrary but still
    deterministic; callers must treat the frame as an initial guess only.
    """
    X = as_array(points)
    check_shape(X, (3,), "points")
    check_finite(X, "points")
    if X.shape[-2] < 3:
        raise ValueError(f"principal_frame: need at least 3 points, got {X.shape[-2]}.")
    xp = backend(X)
    w = _weights(weights, X, -2)
    c = xp.einsum("...n,...ni->...i", w, X)
    D = X - c[..., None, :]
    C = xp.einsum("...n,...ni,...nj->...ij", w, D, D)
    if xp.name == "torch":
        import torch

        _, V = torch.linalg.eigh(C)
        V = torch.flip(V, dims=(-1,))
    else:
        import numpy as np

        _, V = np.linalg.eigh(C)
        V = V[..., ::-1]
    s = xp.einsum("...ni,...ij->...nj", D, V)  # coordinates along each axis
    m3 = xp.einsum("...n,...nj->...j", w, s * s * s)
    sign = xp.where(m3 < 0, -xp.ones_like(m3), xp.ones_like(m3))
    e1 = V[..., :, 0] * sign[..., 0:1]
    e2 = V[..., :, 1] * sign[..., 1:2]
    e3 = xp.stack(
        [e1[..., 1] * e2[..., 2] - e1[..., 2] * e2[..., 1],
         e1[..., 2] * e2[..., 0] - e1[..., 0] * e2[..., 2],
         e1[..., 0] * e2[..., 1] - e1[..., 1] * e2[..., 0]],
        -1,
    )
    m3_e3 = xp.einsum("...n,...n->...", w, xp.einsum("...ni,...i->...n", D, e3) ** 3)
    flip = xp.where(m3_e3 < 0, -xp.ones_like(m3_e3), xp.ones_like(m3_e3))[..., None]
    R = xp.stack([e1 * flip, e2, e3 * flip], -1)
    return make_pose(R, c)


__all__ = ["kabsch", "rotation_mean", "rotation_angle", "principal_frame"]
