"""Left-invariant quantities of the paper: GCEV and the geometric elastic wrench.

Both satisfy ``f(g_l g_1, g_l g_2) = f(g_1, g_2)`` for every ``g_l`` in SE(3) (Lemma 1), which is
what makes a policy fed with them insensitive to where the task sits in the world.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ._backend import as_arrays, backend
from .checks import check_batch, check_finite, check_pose
from .lie import _vee


def gcev(g: Any, g_ref: Any) -> Any:
    """Geometrically consistent error vector, eq. (GCEV) of the paper.

    ``e = [R^T (p - p_ref); (R_ref^T R - R^T R_ref)^vee]`` — ``(..., 6)``, expressed in the
    current end-effector frame ``g``; sign "current minus reference". The rotational part is
    ``2 sin(theta) n`` for the axis-angle ``(n, theta)`` of ``R_ref^T R``.
    """
    g, g_ref = as_arrays("gcev", g=g, g_ref=g_ref)
    check_pose(g, "gcev: g")
    check_pose(g_ref, "gcev: g_ref")
    check_batch("gcev", g=tuple(g.shape[:-2]), g_ref=tuple(g_ref.shape[:-2]))
    xp = backend(g)
    R, p = g[..., :3, :3], g[..., :3, 3]
    Rr, pr = g_ref[..., :3, :3], g_ref[..., :3, 3]
    e_p = xp.einsum("...ji,...j->...i", R, p - pr)
    e_R = _vee(xp.matmul(xp.swap(Rr), R) - xp.matmul(xp.swap(R), Rr))
    return xp.cat([e_p, e_R], -1)


def _gain_matrix(K: Any, like: Any, name: str) -> tuple[Any, tuple[int, ...]]:
    """``K`` as ``(..., 3, 3)`` matrices, and its batch shape. Accepted: a scalar, ``(..., 1)``,
    ``(..., 3)`` diagonal gains, ``(..., 3, 3)`` matrices."""
    check_finite(K, name)
    xp = backend(like)
    shape = tuple(K.shape)
    if shape[-2:] == (3, 3):
        return K, shape[:-2]
    if len(shape) == 0:
        return xp.diag_embed(xp.stack([K, K, K], -1)), ()
    if shape[-1] == 3:
        return xp.diag_embed(K), shape[:-1]
    if shape[-1] == 1:
        return xp.diag_embed(xp.cat([K, K, K], -1)), shape[:-1]
    raise ValueError(
        f"{name} must be a scalar, 3 diagonal gains (..., 3) or full matrices (..., 3, 3), got shape {shape}."
    )


def _elastic_wrench_single(g: np.ndarray, g_d: np.ndarray, kp: np.ndarray, kr: np.ndarray) -> np.ndarray:
    """One pose, diagonal gains, float64 numpy: the formulas of :func:`elastic_wrench` without the
    batched code's per-call overhead (the simulator's 200 Hz GAC loop)."""
    R, p = g[:3, :3], g[:3, 3]
    Rd, pd = g_d[:3, :3], g_d[:3, 3]
    RtRd = R.T @ Rd
    out = np.empty(6)
    out[:3] = RtRd @ (kp * (Rd.T @ (p - pd)))
    D = kr[:, None] * RtRd.T - RtRd * kr  # K_R R_d^T R - R^T R_d K_R
    out[3], out[4], out[5] = D[2, 1], D[0, 2], D[1, 0]
    return out


def elastic_wrench(g: Any, g_d: Any, kp: Any, kr: Any) -> Any:
    """Geometric elastic wrench ``f_G`` of eq. (geometric_elastic), body frame of ``g``.

    ``f_p = R^T R_d K_p R_d^T (p - p_d)``, ``f_R = (K_R R_d^T R - R^T R_d K_R)^vee``.
    ``kp``/``kr`` are diagonal gains ``(..., 3)`` (the axes of the *desired* frame), a scalar (or
    ``(..., 1)``, the same gain on every axis), or full symmetric ``(..., 3, 3)`` matrices; lists
    and numpy gains are converted to the poses' backend, dtype and device. Returns ``(..., 6)`` =
    ``[f_p; f_R]``; all batch dimensions broadcast.
    """
    g, g_d, kp, kr = as_arrays("elastic_wrench", g=g, g_d=g_d, kp=kp, kr=kr)
    check_pose(g, "elastic_wrench: g")
    check_pose(g_d, "elastic_wrench: g_d")
    if all(isinstance(x, np.ndarray) and x.dtype == np.float64 for x in (g, g_d, kp, kr)) \
            and g.shape == g_d.shape == (4, 4) and kp.shape == kr.shape == (3,):
        check_finite(kp, "elastic_wrench: kp")
        check_finite(kr, "elastic_wrench: kr")
        return _elastic_wrench_single(g, g_d, kp, kr)
    xp = backend(g)
    Kp, kp_batch = _gain_matrix(kp, g, "elastic_wrench: kp")
    Kr, kr_batch = _gain_matrix(kr, g, "elastic_wrench: kr")
    check_batch("elastic_wrench", g=tuple(g.shape[:-2]), g_d=tuple(g_d.shape[:-2]), kp=kp_batch, kr=kr_batch)
    R, p = g[..., :3, :3], g[..., :3, 3]
    Rd, pd = g_d[..., :3, :3], g_d[..., :3, 3]
    RtRd = xp.matmul(xp.swap(R), Rd)
    M = xp.matmul(xp.matmul(RtRd, Kp), xp.swap(Rd))
    f_p = xp.einsum("...ij,...j->...i", M, p - pd)
    f_R = _vee(xp.matmul(Kr, xp.matmul(xp.swap(Rd), R)) - xp.matmul(RtRd, Kr))
    return xp.cat([f_p, f_R], -1)
