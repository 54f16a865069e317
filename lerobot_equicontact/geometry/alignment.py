"""Rigid alignment and averaging on SE(3)/SO(3): Kabsch, chordal rotation mean, principal frames.

These are the building blocks of the point-cloud reference providers
(:mod:`lerobot_equicontact.reference`). Every function accepts numpy arrays or torch tensors and is
**left-equivariant** by construction: transforming the inputs by ``g = (R_g, p_g)`` transforms the
result by ``g`` (see each docstring for the exact statement).
"""

from __future__ import annotations

from typing import Any

from ._backend import as_array, as_arrays, backend, numel
from .checks import check_batch, check_finite, check_rotation, check_shape
from .lie import _make_pose
from .rotations import _project_to_rotation


def _with_weights(fn: str, name: str, x: Any, weights: Any) -> tuple[Any, Any]:
    """Convert ``x`` and its optional ``weights`` together (one backend/dtype/device)."""
    if weights is None:
        return as_array(x, f"{fn}: {name}"), None
    return as_arrays(fn, **{name: x, "weights": weights})


def _weights(fn: str, w: Any, like: Any) -> Any:
    """Weights ``(..., N)`` normalised to sum 1 (uniform when ``w`` is None)."""
    xp = backend(like)
    if w is None:
        w = xp.ones_like(like[..., 0])
    else:
        if tuple(w.shape) != tuple(like.shape[:-1]):
            raise ValueError(f"{fn}: weights must have shape {tuple(like.shape[:-1])}, got {tuple(w.shape)}.")
        check_finite(w, f"{fn}: weights")
        if _min(w, xp) < 0:
            raise ValueError(f"{fn}: weights must be non-negative.")
    s = xp.sum(w, -1, keepdims=True)
    if _min(s, xp) <= 0:
        raise ValueError(f"{fn}: weights sum to zero; give at least one positive weight.")
    return w / s


def _min(x: Any, xp: Any) -> float:
    return xp.to_float(x.min()) if numel(x) else 0.0


def kabsch(P: Any, Q: Any, weights: Any = None) -> Any:
    """Rigid transform ``g`` (``(..., 4, 4)``) minimising ``sum_i w_i |g P_i - Q_i|^2``.

    ``P`` and ``Q`` are corresponding points ``(..., N, 3)``. Solution (Kabsch/Umeyama without
    scale): with weighted centroids ``p̄, q̄`` and ``H = sum_i w_i (P_i - p̄)(Q_i - q̄)^T``,
    ``R = proj_SO3(H^T)`` and ``p = q̄ - R p̄``. Left-equivariant in ``Q``:
    ``kabsch(P, g Q) = g kabsch(P, Q)``.
    """
    if weights is None:
        P, Q = as_arrays("kabsch", P=P, Q=Q)
    else:
        P, Q, weights = as_arrays("kabsch", P=P, Q=Q, weights=weights)
    check_shape(P, (3,), "kabsch: P")
    check_shape(Q, (3,), "kabsch: Q")
    if tuple(P.shape) != tuple(Q.shape):
        raise ValueError(f"kabsch: P {tuple(P.shape)} and Q {tuple(Q.shape)} must have the same shape.")
    if P.ndim < 2 or P.shape[-2] < 3:
        raise ValueError(f"kabsch: need at least 3 point pairs (..., N >= 3, 3), got shape {tuple(P.shape)}.")
    check_finite(P, "kabsch: P")
    check_finite(Q, "kabsch: Q")
    xp = backend(P)
    w = _weights("kabsch", weights, P)
    pc = xp.einsum("...n,...ni->...i", w, P)
    qc = xp.einsum("...n,...ni->...i", w, Q)
    H = xp.einsum("...n,...ni,...nj->...ij", w, P - pc[..., None, :], Q - qc[..., None, :])
    R = _project_to_rotation(xp.swap(H))
    return _make_pose(R, qc - xp.einsum("...ij,...j->...i", R, pc))


def rotation_mean(R: Any, weights: Any = None) -> Any:
    """Chordal L2 mean of rotations ``(..., K, 3, 3)`` -> ``(..., 3, 3)``.

    ``argmin_M sum_k w_k |M - R_k|_F^2 = proj_SO3(sum_k w_k R_k)``, the rotation mean scipy's
    ``Rotation.mean`` returns (up to its quaternion formulation). Equivariant on both sides:
    ``mean(A R_k B) = A mean(R_k) B``.
    """
    R, weights = _with_weights("rotation_mean", "R", R, weights)
    check_shape(R, (3, 3), "rotation_mean: R")
    if R.ndim < 3 or R.shape[-3] == 0:
        raise ValueError(
            f"rotation_mean: R must be a non-empty stack of rotations (..., K >= 1, 3, 3), got shape {tuple(R.shape)}."
        )
    check_rotation(R, "rotation_mean: R")
    xp = backend(R)
    w = _weights("rotation_mean", weights, R[..., 0])  # (..., K)
    M = xp.einsum("...k,...kij->...ij", w, R)
    return _project_to_rotation(M)


def rotation_angle(R1: Any, R2: Any) -> Any:
    """Geodesic angle (rad, in [0, pi]) between rotations: ``arccos((tr(R1^T R2) - 1) / 2)``."""
    R1, R2 = as_arrays("rotation_angle", R1=R1, R2=R2)
    check_rotation(R1, "rotation_angle: R1")
    check_rotation(R2, "rotation_angle: R2")
    check_batch("rotation_angle", R1=tuple(R1.shape[:-2]), R2=tuple(R2.shape[:-2]))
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
    X, weights = _with_weights("principal_frame", "points", points, weights)
    check_shape(X, (3,), "principal_frame: points")
    if X.ndim < 2 or X.shape[-2] < 3:
        raise ValueError(f"principal_frame: need at least 3 points (..., N >= 3, 3), got shape {tuple(X.shape)}.")
    check_finite(X, "principal_frame: points")
    xp = backend(X)
    w = _weights("principal_frame", weights, X)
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
    return _make_pose(R, c)


__all__ = ["kabsch", "rotation_mean", "rotation_angle", "principal_frame"]
