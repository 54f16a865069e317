"""SO(3) and SE(3) Lie-group maps: hat/vee, exp/log, inverse, adjoint.

Conventions (the paper's, and pinocchio's ``exp6``/``log6``):

* A pose ``g`` is a ``(..., 4, 4)`` homogeneous matrix ``[[R, p], [0, 1]]`` mapping points of
  its own frame into the parent frame (``g = g_world_ee`` for an end-effector pose).
* Twists and wrenches are 6-vectors ordered **linear first**: ``xi = [v; w]``, ``F = [f; m]``.
* ``se3_exp(xi) = expm(hat(xi))``; a body twist ``V`` applied over ``dt`` moves ``g`` to
  ``g @ se3_exp(V * dt)``.
* ``adjoint(g) = [[R, hat(p) R], [0, R]]`` (the paper's appendix), so that
  ``hat(Ad_g xi) = g hat(xi) g^-1``.

All functions are batched over leading dimensions and accept numpy arrays or torch tensors
(differentiable), float32 or float64. Each public function validates its arguments once, under
its own name, by the rules of the package docstring; the ``_``-prefixed cores it calls do not.
"""

from __future__ import annotations

from typing import Any

import math

import numpy as np

from ._backend import as_array, as_arrays, backend
from .checks import check_batch, check_finite, check_pose, check_rotation, check_rotvec, check_shape

# Below this angle (rad) the closed forms are replaced by their Taylor series.
_SMALL = 1e-3
# Above pi - this, so3_log takes the rotation axis from the symmetric part of R.
_NEAR_PI = 1e-2


# ---------------------------------------------------------------------------------------------
# Unbatched float64 numpy fast paths. A simulator calls these for one pose at the physics rate,
# where the generic batched code's per-call overhead (~100 us) would dominate; same formulas.


def _is_single_np(x: Any, trailing: tuple[int, ...]) -> bool:
    return isinstance(x, np.ndarray) and x.shape == trailing and x.dtype == np.float64


def _so3_exp_single(w: np.ndarray) -> np.ndarray:
    t2 = float(w @ w)
    if t2 < _SMALL**2:
        A, B = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0
    elif not t2 < math.inf:  # NaN or overflowing angle (checks off): NaN, like the batched path
        return np.full((3, 3), np.nan)
    else:
        t = math.sqrt(t2)
        A, B = math.sin(t) / t, (1.0 - math.cos(t)) / t2
    x, y, z = w
    W = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    return np.eye(3) + A * W + B * (W @ W)


def _se3_exp_single(xi: np.ndarray) -> np.ndarray:
    v, w = xi[:3], xi[3:]
    t2 = float(w @ w)
    if t2 < _SMALL**2:
        A, B, C = 1.0 - t2 / 6.0, 0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0
    elif not t2 < math.inf:  # NaN or overflowing angle (checks off): NaN, like the batched path
        return np.full((4, 4), np.nan)
    else:
        t = math.sqrt(t2)
        A, B, C = math.sin(t) / t, (1.0 - math.cos(t)) / t2, (t - math.sin(t)) / (t2 * t)
    x, y, z = w
    W = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    W2 = W @ W
    g = np.eye(4)
    g[:3, :3] = np.eye(3) + A * W + B * W2
    g[:3, 3] = (np.eye(3) + B * W + C * W2) @ v
    return g


def _act_on_wrench_single(g: np.ndarray, F: np.ndarray) -> np.ndarray:
    # Ad_{g^-1}^T [f; m] = [R f; p x (R f) + R m]
    R, p = g[:3, :3], g[:3, 3]
    f = R @ F[:3]
    out = np.empty(6)
    out[:3] = f
    (px, py, pz), (fx, fy, fz) = p.tolist(), f.tolist()
    out[3:] = R @ F[3:]
    out[3] += py * fz - pz * fy
    out[4] += pz * fx - px * fz
    out[5] += px * fy - py * fx
    return out


def _so3_log_single(R: np.ndarray) -> np.ndarray:
    # Python floats: cheaper than numpy element access for one 3x3 (the OSC calls this at 600 Hz)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    sx, sy, sz = 0.5 * (r21 - r12), 0.5 * (r02 - r20), 0.5 * (r10 - r01)
    s = math.sqrt(sx * sx + sy * sy + sz * sz)
    c = min(1.0, max(-1.0, 0.5 * (r00 + r11 + r22 - 1.0)))
    theta = math.atan2(s, c)
    if theta < _SMALL:
        f = 1.0 + theta * theta / 6.0
        return np.array([f * sx, f * sy, f * sz])
    if theta <= math.pi - _NEAR_PI:
        f = theta / s
        return np.array([f * sx, f * sy, f * sz])
    skew = np.array([sx, sy, sz])
    nnT = (0.5 * (R + R.T) - c * np.eye(3)) / (1.0 - c)
    k = int(np.argmax(np.diag(nnT)))
    n = nnT[k] / math.sqrt(max(nnT[k, k], 1e-12))
    sign = 1.0 if float(n @ skew) >= 0 else -1.0
    return sign * theta * n


# ---------------------------------------------------------------------------------------------
# Unchecked cores. The public functions below validate their arguments once, under their own
# name, and call these; the other geometry modules call them on inputs they validated.


def _hat(x: Any) -> Any:
    xp = backend(x)
    if x.shape[-1] == 3:
        z = xp.zeros_like(x[..., 0])
        a, b, c = x[..., 0], x[..., 1], x[..., 2]
        rows = [xp.stack([z, -c, b], -1), xp.stack([c, z, -a], -1), xp.stack([-b, a, z], -1)]
        return xp.stack(rows, -2)
    W = _hat(x[..., 3:])
    top = xp.cat([W, x[..., :3, None]], -1)
    bottom = xp.zeros_like(top[..., :1, :])
    return xp.cat([top, bottom], -2)


def _vee(X: Any) -> Any:
    xp = backend(X)
    if X.shape[-1] == 3:
        return xp.stack([X[..., 2, 1], X[..., 0, 2], X[..., 1, 0]], -1)
    return xp.cat([X[..., :3, 3], _vee(X[..., :3, :3])], -1)


def _series(theta: Any, xp: Any) -> tuple[Any, Any, Any]:
    """Return A = sin t / t, B = (1 - cos t) / t^2, C = (t - sin t) / t^3, safe at t = 0."""
    small = theta < _SMALL
    t = xp.where(small, xp.ones_like(theta), theta)
    t2s = theta * theta
    A = xp.where(small, 1.0 - t2s / 6.0 + t2s * t2s / 120.0, xp.sin(t) / t)
    B = xp.where(small, 0.5 - t2s / 24.0 + t2s * t2s / 720.0, (1.0 - xp.cos(t)) / (t * t))
    C = xp.where(small, 1.0 / 6.0 - t2s / 120.0 + t2s * t2s / 5040.0, (t - xp.sin(t)) / (t * t * t))
    return A, B, C


def _so3_exp(w: Any) -> Any:
    if _is_single_np(w, (3,)):
        return _so3_exp_single(w)
    xp = backend(w)
    theta = xp.norm(w, -1)
    A, B, _ = _series(theta, xp)
    W = _hat(w)
    eye = xp.eye_like(w, 3)
    return eye + A[..., None, None] * W + B[..., None, None] * xp.matmul(W, W)


def _so3_log(R: Any) -> Any:
    if _is_single_np(R, (3, 3)):
        return _so3_log_single(R)
    xp = backend(R)
    skew = _vee(R - xp.swap(R)) * 0.5  # = sin(theta) * n
    sin_t = xp.norm(skew, -1)
    cos_t = xp.clip((xp.trace(R) - 1.0) * 0.5, -1.0, 1.0)
    theta = xp.atan2(sin_t, cos_t)

    # Generic and small-angle branch: w = theta / sin(theta) * skew.
    small = theta < _SMALL
    s_safe = xp.where(small, xp.ones_like(sin_t), sin_t)
    t2 = theta * theta
    factor = xp.where(small, 1.0 + t2 / 6.0 + 7.0 * t2 * t2 / 360.0, theta / s_safe)
    w_generic = factor[..., None] * skew

    # Near-pi branch: n n^T = (sym(R) - cos I) / (1 - cos).
    near_pi = theta > (math.pi - _NEAR_PI)
    eye = xp.eye_like(R[..., 0], 3)
    one_m_cos = xp.where(near_pi, 1.0 - cos_t, xp.ones_like(cos_t))
    nnT = ((R + xp.swap(R)) * 0.5 - cos_t[..., None, None] * eye) / one_m_cos[..., None, None]
    diag = xp.diagonal(nnT)
    k = xp.argmax(diag, -1)
    # nnT is symmetric: its row k is its column k. Select it with a one-hot (works in both backends).
    onehot = (xp.expand_dims(k, -1) == _arange(3, k, xp)) * xp.ones_like(diag)
    col = xp.einsum("...i,...ij->...j", onehot, nnT)
    dk = xp.sum(onehot * diag, -1)
    n = col / xp.sqrt(xp.clip(dk, 1e-12, None))[..., None]
    # Choose the sign that agrees with the (small but informative) skew part.
    s = xp.sign(xp.sum(n * skew, -1))
    s = xp.where(s == 0, xp.ones_like(s), s)
    w_pi = (theta * s)[..., None] * n
    return xp.where(near_pi[..., None], w_pi, w_generic)


def _arange(n: int, like: Any, xp: Any) -> Any:
    if xp.name == "torch":
        import torch

        return torch.arange(n, device=like.device)
    return np.arange(n)


def _make_pose(R: Any, p: Any) -> Any:
    xp = backend(R)
    if tuple(R.shape[:-2]) != tuple(p.shape[:-1]):
        batch = np.broadcast_shapes(tuple(R.shape[:-2]), tuple(p.shape[:-1]))
        R, p = xp.broadcast_to(R, (*batch, 3, 3)), xp.broadcast_to(p, (*batch, 3))
    top = xp.cat([R, p[..., :, None]], -1)
    bottom = xp.zeros_like(top[..., :1, :])
    bottom[..., 0, 3] = 1.0
    return xp.cat([top, bottom], -2)


def _se3_exp(xi: Any) -> Any:
    if _is_single_np(xi, (6,)):
        return _se3_exp_single(xi)
    xp = backend(xi)
    v, w = xi[..., :3], xi[..., 3:]
    theta = xp.norm(w, -1)
    A, B, C = _series(theta, xp)
    W = _hat(w)
    W2 = xp.matmul(W, W)
    eye = xp.eye_like(w, 3)
    R = eye + A[..., None, None] * W + B[..., None, None] * W2
    V = eye + B[..., None, None] * W + C[..., None, None] * W2
    p = xp.einsum("...ij,...j->...i", V, v)
    return _make_pose(R, p)


def _se3_log(g: Any) -> Any:
    xp = backend(g)
    R, p = g[..., :3, :3], g[..., :3, 3]
    w = _so3_log(R)
    theta = xp.norm(w, -1)
    A, B, _ = _series(theta, xp)
    small = theta < _SMALL
    t = xp.where(small, xp.ones_like(theta), theta)
    t2 = theta * theta
    D = xp.where(small, 1.0 / 12.0 + t2 / 720.0 + t2 * t2 / 30240.0, (1.0 - A / (2.0 * B)) / (t * t))
    W = _hat(w)
    eye = xp.eye_like(w, 3)
    V_inv = eye - 0.5 * W + D[..., None, None] * xp.matmul(W, W)
    v = xp.einsum("...ij,...j->...i", V_inv, p)
    return xp.cat([v, w], -1)


def _se3_inverse(g: Any) -> Any:
    if _is_single_np(g, (4, 4)):
        out = np.eye(4)
        out[:3, :3] = g[:3, :3].T
        out[:3, 3] = -g[:3, :3].T @ g[:3, 3]
        return out
    xp = backend(g)
    R, p = g[..., :3, :3], g[..., :3, 3]
    Rt = xp.swap(R)
    return _make_pose(Rt, -xp.einsum("...ij,...j->...i", Rt, p))


def _adjoint(g: Any) -> Any:
    xp = backend(g)
    R, p = g[..., :3, :3], g[..., :3, 3]
    top = xp.cat([R, xp.matmul(_hat(p), R)], -1)
    bottom = xp.cat([xp.zeros_like(R), R], -1)
    return xp.cat([top, bottom], -2)


# ---------------------------------------------------------------------------------------------
# Public, validated API.


def hat(x: Any) -> Any:
    """Hat map. ``(..., 3) -> (..., 3, 3)`` skew matrix, or ``(..., 6) [v; w] -> (..., 4, 4)`` in se(3)."""
    x = as_array(x, "hat: x")
    if x.ndim == 0 or x.shape[-1] not in (3, 6):
        raise ValueError(f"hat: x must have shape (..., 3) or (..., 6), got {tuple(x.shape)}.")
    check_finite(x, "hat: x")
    return _hat(x)


def vee(X: Any) -> Any:
    """Inverse of :func:`hat`: ``(..., 3, 3) -> (..., 3)`` as ``[X21, X02, X10]``, ``(..., 4, 4) -> (..., 6)``.

    The entries are read as they are (no skew projection), as in the paper's
    ``(R_ref^T R - R^T R_ref)^vee``, whose argument is already skew-symmetric.
    """
    X = as_array(X, "vee: X")
    if tuple(X.shape[-2:]) not in ((3, 3), (4, 4)) or X.ndim < 2:
        raise ValueError(f"vee: X must have shape (..., 3, 3) or (..., 4, 4), got {tuple(X.shape)}.")
    check_finite(X, "vee: X")
    return _vee(X)


def so3_exp(w: Any) -> Any:
    """Rodrigues' formula: rotation vector ``(..., 3)`` -> rotation matrix ``(..., 3, 3)``."""
    w = as_array(w, "so3_exp: w")
    check_rotvec(w, "so3_exp: w")
    return _so3_exp(w)


def so3_log(R: Any) -> Any:
    """Rotation matrix ``(..., 3, 3)`` -> rotation vector ``(..., 3)`` with angle in [0, pi].

    Accurate near the identity (Taylor series) and near pi, where the axis is read from the
    symmetric part of ``R`` (the sign of a 180-degree rotation vector is arbitrary: both
    ``+pi n`` and ``-pi n`` give the same ``R``; the sign is taken from the skew part when
    it is not negligible).
    """
    R = as_array(R, "so3_log: R")
    check_rotation(R, "so3_log: R")
    return _so3_log(R)


def make_pose(R: Any, p: Any) -> Any:
    """Assemble ``(..., 4, 4)`` poses from rotations ``(..., 3, 3)`` and positions ``(..., 3)``.

    The batch dimensions broadcast. ``R`` and ``p`` must be finite; ``R`` is not checked for
    orthonormality here (every function that consumes the pose checks it).
    """
    R, p = as_arrays("make_pose", R=R, p=p)
    check_shape(R, (3, 3), "make_pose: R")
    check_shape(p, (3,), "make_pose: p")
    check_batch("make_pose", R=tuple(R.shape[:-2]), p=tuple(p.shape[:-1]))
    check_finite(R, "make_pose: R")
    check_finite(p, "make_pose: p")
    return _make_pose(R, p)


def split_pose(g: Any) -> tuple[Any, Any]:
    """Return ``(R, p)`` views of a ``(..., 4, 4)`` pose."""
    g = as_array(g, "split_pose: g")
    check_pose(g, "split_pose: g")
    return g[..., :3, :3], g[..., :3, 3]


def se3_exp(xi: Any) -> Any:
    """Exponential map ``[v; w] (..., 6) -> (..., 4, 4)``."""
    xi = as_array(xi, "se3_exp: xi")
    check_shape(xi, (6,), "se3_exp: xi")
    check_finite(xi, "se3_exp: xi")
    check_rotvec(xi[..., 3:], "se3_exp: xi[..., 3:] (rotation part)")
    return _se3_exp(xi)


def se3_log(g: Any) -> Any:
    """Logarithm ``(..., 4, 4) -> [v; w] (..., 6)``, rotation angle in [0, pi]."""
    g = as_array(g, "se3_log: g")
    check_pose(g, "se3_log: g")
    return _se3_log(g)


def se3_inverse(g: Any) -> Any:
    """Inverse of a rigid transform: ``[[R^T, -R^T p], [0, 1]]``."""
    g = as_array(g, "se3_inverse: g")
    check_pose(g, "se3_inverse: g")
    return _se3_inverse(g)


def adjoint(g: Any) -> Any:
    """Adjoint ``Ad_g = [[R, hat(p) R], [0, R]]`` (6x6, linear-first ordering)."""
    g = as_array(g, "adjoint: g")
    check_pose(g, "adjoint: g")
    return _adjoint(g)


def act_on_wrench(g: Any, F: Any) -> Any:
    """Group action on wrenches, ``g o F = Ad_{g^-1}^T F`` (paper appendix, Definition 1).

    ``g`` ``(..., 4, 4)`` and ``F`` ``(..., 6)`` broadcast over their batch dimensions.
    """
    g, F = as_arrays("act_on_wrench", g=g, F=F)
    check_pose(g, "act_on_wrench: g")
    check_shape(F, (6,), "act_on_wrench: F")
    check_batch("act_on_wrench", g=tuple(g.shape[:-2]), F=tuple(F.shape[:-1]))
    check_finite(F, "act_on_wrench: F")
    if _is_single_np(g, (4, 4)) and _is_single_np(F, (6,)):
        return _act_on_wrench_single(g, F)
    xp = backend(F)
    Ad = _adjoint(_se3_inverse(g))
    return xp.einsum("...ji,...j->...i", Ad, F)


def transform_points(g: Any, points: Any) -> Any:
    """Apply poses ``(..., 4, 4)`` to points ``(..., N, 3)`` (``R x + p``); batch dimensions broadcast."""
    g, points = as_arrays("transform_points", g=g, points=points)
    check_pose(g, "transform_points: g")
    check_shape(points, (3,), "transform_points: points")
    if points.ndim < 2:
        raise ValueError(
            f"transform_points: points must have shape (..., N, 3), got {tuple(points.shape)}; "
            "pass a single point as points[None]."
        )
    check_batch("transform_points", g=tuple(g.shape[:-2]), points=tuple(points.shape[:-2]))
    check_finite(points, "transform_points: points")
    xp = backend(points)
    R, p = g[..., :3, :3], g[..., :3, 3]
    return xp.einsum("...ij,...nj->...ni", R, points) + p[..., None, :]


def displace_pose(g: Any, delta: Any, frame: str = "world") -> Any:
    """Move poses ``g`` by ``delta = [dp; dtheta]`` (..., 6), rotating about ``g``'s own origin.

    This is the teleoperation increment (a twist times ``dt``), with translation and rotation
    decoupled so that rotating never swings the tool point around another origin:

    * ``frame="world"``: ``p' = p + dp``, ``R' = so3_exp(dtheta) @ R`` (axes of the world frame);
    * ``frame="body"``: ``p' = p + R @ dp``, ``R' = R @ so3_exp(dtheta)`` (axes of ``g`` itself).

    Unlike ``g @ se3_exp(delta)`` (a screw motion), a pure rotation leaves ``p`` unchanged.
    """
    if frame not in ("world", "body"):
        raise ValueError(f"displace_pose: frame must be 'world' or 'body', got {frame!r}.")
    g, delta = as_arrays("displace_pose", g=g, delta=delta)
    check_pose(g, "displace_pose: g")
    check_shape(delta, (6,), "displace_pose: delta")
    check_batch("displace_pose", g=tuple(g.shape[:-2]), delta=tuple(delta.shape[:-1]))
    check_finite(delta, "displace_pose: delta")
    check_rotvec(delta[..., 3:], "displace_pose: delta[..., 3:] (rotation part)")
    xp = backend(g)
    R, p = g[..., :3, :3], g[..., :3, 3]
    dR = _so3_exp(delta[..., 3:])
    if frame == "world":
        return _make_pose(xp.matmul(dR, R), p + delta[..., :3])
    return _make_pose(xp.matmul(R, dR), p + xp.einsum("...ij,...j->...i", R, delta[..., :3]))
