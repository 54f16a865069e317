"""Left-invariant quantities of the paper: GCEV and the geometric elastic wrench.

Both satisfy ``f(g_l g_1, g_l g_2) = f(g_1, g_2)`` for every ``g_l`` in SE(3) (Lemma 1), which is
what makes a policy fed with them insensitive to where the task sits in the world.
"""

from __future__ import annotations

from typing import Any

from ._backend import as_array, backend
from .checks import check_finite, check_pose
from .lie import vee


def gcev(g: Any, g_ref: Any) -> Any:
    """Geometrically consistent error vector, eq. (GCEV) of the paper.

    ``e = [R^T (p - p_ref); (R_ref^T R - R^T R_ref)^vee]`` — ``(..., 6)``, expressed in the
    current end-effector frame ``g``; sign "current minus reference". The rotational part is
    ``2 sin(theta) n`` for the axis-angle ``(n, theta)`` of ``R_ref^T R``.
    """
    g, g_ref = as_array(g), as_array(g_ref)
    check_pose(g, "g")
    check_pose(g_ref, "g_ref")
    xp = backend(g)
    R, p = g[..., :3, :3], g[..., :3, 3]
    Rr, pr = g_ref[..., :3, :3], g_ref[..., :3, 3]
    e_p = xp.einsum("...ji,...j->...i", R, p - pr)
    e_R = vee(xp.matmul(xp.swap(Rr), R) - xp.matmul(xp.swap(R), Rr))
    return xp.cat([e_p, e_R], -1)


def _as_gain_matrix(K: Any, like: Any, name: str) -> Any:
    K = as_array(K)
    xp = backend(like)
    if xp.name == "torch" and not hasattr(K, "device"):
        import torch

        K = torch.as_tensor(K, dtype=like.dtype, device=like.device)
    check_finite(K, name)
    if K.shape[-2:] == (3, 3):
        return K
    if K.shape[-1] == 3:
        return xp.diag_embed(K)
    if K.ndim == 0 or K.shape[-1] == 1:
        return xp.diag_embed(xp.ones_like(like[..., :3, 3]) * K)
    raise ValueError(f"{name}: expected 3 diagonal gains (..., 3) or a full (..., 3, 3) matrix, got {tuple(K.shape)}.")


def elastic_wrench(g: Any, g_d: Any, kp: Any, kr: Any) -> Any:
    """Geometric elastic wrench ``f_G`` of eq. (geometric_elastic), body frame of ``g``.

    ``f_p = R^T R_d K_p R_d^T (p - p_d)``, ``f_R = (K_R R_d^T R - R^T R_d K_R)^vee``.
    ``kp``/``kr`` are diagonal gains ``(..., 3)`` (the axes of the *desired* frame), a scalar, or
    full symmetric ``(..., 3, 3)`` matrices. Returns ``(..., 6)`` = ``[f_p; f_R]``.
    """
    g, g_d = as_array(g), as_array(g_d)
    check_pose(g, "g")
    check_pose(g_d, "g_d")
    xp = backend(g)
    Kp = _as_gain_matrix(kp, g, "kp")
    Kr = _as_gain_matrix(kr, g, "kr")
    R, p = g[..., :3, :3], g[..., :3, 3]
    Rd, pd = g_d[..., :3, :3], g_d[..., :3, 3]
    RtRd = xp.matmul(xp.swap(R), Rd)
    M = xp.matmul(xp.matmul(RtRd, Kp), xp.swap(Rd))
    f_p = xp.einsum("...ij,...j->...i", M, p - pd)
    f_R = vee(xp.matmul(Kr, xp.matmul(xp.swap(Rd), R)) - xp.matmul(RtRd, Kr))
    return xp.cat([f_p, f_R], -1)
