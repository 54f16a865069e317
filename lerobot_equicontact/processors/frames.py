"""World frame <-> end-effector frame conversion of observations and actions (pure, batched).

Every function accepts numpy arrays or torch tensors (batched over leading dimensions) and only
calls :mod:`lerobot_equicontact.geometry`. Layouts are those of :mod:`..datasets.schema`:

* world pose ``x = [p (3), rot6d (6)]`` (9) -> ``g = pos_rot6d_to_pose(x)``;
* world action ``[p_d, rot6d_d, K (6 linear gains)]`` (15);
* EE state ``[GCEV(g, g_ref) (6), F_e (6)]`` (12) — or GCEV alone (6) when no wrench is given;
* EE action ``[pose_to_pos_rotvec(g^-1 g_d) (6), log10 K (6)]`` (12);
* ``ee_pose_in_ref = pose_to_pos_rot6d(g_ref^-1 g)`` (9).

All outputs are **left-invariant**: replacing every world pose ``g_*`` by ``g_l g_*`` for one
``g_l`` in SE(3) leaves them unchanged, since ``(g_l g)^-1 (g_l g_d) = g^-1 g_d`` and the GCEV is
left-invariant (paper, Lemma 1). The wrench is already measured in the end-effector frame and is
passed through.

Action conventions (:class:`ActionConvention`):

* ``PER_STEP`` (default): ``a(t) = g(t)^-1 g_d(t)`` — each action is relative to the pose
  measured when it is executed. Works with per-frame offline conversion, LeRobot's per-step
  ``select_action`` queue and its temporal ensembler.
* ``CHUNK_RELATIVE`` (the authors' code): ``a_k = g(j)^-1 g_d(j+k)`` for a chunk predicted at
  step ``j`` — every element is relative to the chunk's *first* pose. Only correct when a whole
  chunk is built from one anchor pose and executed against that same anchor; the functions and
  steps that cannot know the anchor refuse it with :class:`ActionConventionError`.
"""

from __future__ import annotations

from enum import Enum
from typing import Any

import numpy as np

from .. import geometry as geo
from ..control.gains import decode_gains, encode_gains
from ..datasets import schema
from ..geometry import as_array, backend, is_torch

#: Authors' reference-frame noise of the final placing model (shared notes, §1): ±20 mm, ±8°
#: (:data:`lerobot_equicontact.geometry.PAPER_REFERENCE_NOISE`).
DEFAULT_POSITION_NOISE = geo.PAPER_REFERENCE_NOISE.position
DEFAULT_ROTATION_NOISE_DEG = geo.PAPER_REFERENCE_NOISE.rotation_deg

#: Tolerance on ``|rot6d - GramSchmidt(rot6d)|`` accepted as an orthonormal 6D rotation.
ROT6D_ATOL = 1e-4


class ActionConvention(str, Enum):
    """How relative actions are anchored (see the module docstring)."""

    PER_STEP = "per_step"
    CHUNK_RELATIVE = "chunk_relative"


class ActionConventionError(ValueError):
    """Raised where the requested :class:`ActionConvention` would give wrong numbers."""


def _check_dim(x: Any, dim: int, name: str) -> None:
    if x.ndim < 1 or x.shape[-1] != dim:
        raise ValueError(f"{name}: expected a last dimension of {dim}, got shape {tuple(x.shape)}.")


def _check_finite(x: Any, name: str) -> None:
    xp = backend(x)
    if not bool(xp.all(xp.isfinite(x))):
        raise ValueError(f"{name}: contains NaN or Inf values; world poses, wrenches and gains must be finite.")


def world_pose_to_matrix(x: Any, name: str = "pose") -> Any:
    """``[p, rot6d]`` ``(..., 9)`` -> ``(..., 4, 4)``, validating the vector.

    Raises a ``ValueError`` naming ``name`` if the last dimension is not 9, a value is NaN/Inf,
    or the rot6d columns are not orthonormal within :data:`ROT6D_ATOL` (Gram-Schmidt would
    otherwise silently turn a corrupted rotation into a different valid one). Validation follows
    :func:`geometry.checks_disabled`.
    """
    x = as_array(x)
    _check_dim(x, schema.WORLD_POSE_DIM, name)
    if not geo.checks_enabled():
        return geo.pos_rot6d_to_pose(x)
    _check_finite(x, name)
    try:
        g = geo.pos_rot6d_to_pose(x)
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None
    xp = backend(x)
    err = xp.abs(geo.matrix_to_rot6d(g[..., :3, :3]) - x[..., 3:])
    worst = xp.to_float(err.max()) if _numel(err) else 0.0
    if worst > ROT6D_ATOL:
        raise ValueError(
            f"{name}: rot6d part is not orthonormal (max deviation from its Gram-Schmidt rotation "
            f"{worst:.3g} > {ROT6D_ATOL:g}); expected the first two columns [R[:,0], R[:,1]] of a "
            "rotation matrix."
        )
    return g


def _numel(x: Any) -> int:
    n = getattr(x, "numel", None)
    return int(n()) if callable(n) else int(x.size)


def _gains_to_log(gains: Any, name: str) -> Any:
    try:
        return encode_gains(gains)
    except ValueError as err:
        raise ValueError(f"{name}: {err}") from None


# --------------------------------------------------------------------------------------------
# Observations
# --------------------------------------------------------------------------------------------


def world_to_ee_observation(state9: Any, reference9: Any, wrench6: Any | None = None) -> tuple[Any, Any]:
    """World observation -> ``(state, ee_pose_in_ref9)``.

    ``state = [gcev(g, g_ref), wrench]`` (12), or ``gcev(g, g_ref)`` (6) when ``wrench6`` is
    ``None`` (pick variant); ``ee_pose_in_ref9 = pose_to_pos_rot6d(g_ref^-1 g)`` (9), from which
    :func:`perturb_reference` recomputes the GCEV against a noisy reference at training time.
    """
    g = world_pose_to_matrix(state9, "observation.state (world end-effector pose [p, rot6d])")
    g_ref = world_pose_to_matrix(reference9, "observation.reference_pose ([p, rot6d])")
    with geo.checks_disabled():
        e = geo.gcev(g, g_ref)
        h = geo.se3_inverse(g_ref) @ g
        ee_in_ref = geo.pose_to_pos_rot6d(h)
    if wrench6 is None:
        return e, ee_in_ref
    wrench6 = as_array(wrench6)
    _check_dim(wrench6, schema.WRENCH_DIM, "observation.wrench")
    if geo.checks_enabled():
        _check_finite(wrench6, "observation.wrench")
    if tuple(wrench6.shape) != tuple(e.shape):
        raise ValueError(
            f"observation.wrench: expected the batch shape of observation.state, {tuple(e.shape)}, "
            f"got {tuple(wrench6.shape)}."
        )
    return backend(e).cat([e, _like(wrench6, e)], -1), ee_in_ref


def _like(x: Any, ref: Any) -> Any:
    """``x`` in the backend and dtype of ``ref``."""
    if is_torch(ref):
        import torch

        return torch.as_tensor(x, dtype=ref.dtype, device=ref.device)
    return np.asarray(x, dtype=ref.dtype)


def gcev_from_ee_pose_in_ref(ee_pose_in_ref9: Any) -> Any:
    """``gcev(g, g_ref)`` from ``g_ref^-1 g`` alone (left invariance: ``= gcev(h, I)``)."""
    h = world_pose_to_matrix(ee_pose_in_ref9, "observation.ee_pose_in_ref ([p, rot6d])")
    with geo.checks_disabled():
        return geo.gcev(h, backend(h).eye_like(h[..., 0], 4))


def reference_in_ee(ee_pose_in_ref9: Any) -> Any:
    """The reference pose in the end-effector frame, ``pose_to_pos_rot6d(g^-1 g_ref)`` (9), from
    ``ee_pose_in_ref = g_ref^-1 g`` alone: G-CompACT's auxiliary localization target (the *clean*,
    recorded reference; the training noise only changes the GCEV of ``observation.state``)."""
    h = world_pose_to_matrix(ee_pose_in_ref9, "observation.ee_pose_in_ref ([p, rot6d])")
    with geo.checks_disabled():
        return geo.pose_to_pos_rot6d(geo.se3_inverse(h))


def reference_points_in_ee(ee_pose_in_ref9: Any, points: Any) -> Any:
    """Points ``(..., n, 3)`` given in the reference frame, in the end-effector frame
    (``g^-1 g_ref p``), from ``ee_pose_in_ref = g_ref^-1 g`` (``(..., 9)``): the target of G-CompACT's
    auxiliary line head (wiping's marker line, recorded in the board frame)."""
    h = world_pose_to_matrix(ee_pose_in_ref9, "observation.ee_pose_in_ref ([p, rot6d])")
    with geo.checks_disabled():
        return geo.transform_points(geo.se3_inverse(h), points)


def sample_reference_noise(
    batch_shape: tuple[int, ...],
    position_noise: float = DEFAULT_POSITION_NOISE,
    rotation_noise_deg: float = DEFAULT_ROTATION_NOISE_DEG,
    rng: Any = None,
    like: Any = None,
) -> Any:
    """Random reference perturbations ``delta = (R(d_theta), d_p)`` of shape ``batch_shape + (4, 4)``:
    :meth:`lerobot_equicontact.geometry.ReferenceNoise.sample` (uniform per axis, extrinsic xyz
    Euler angles as scipy ``"xyz"`` in the authors' code). ``like`` (a torch tensor) selects torch
    output on its device/dtype with ``rng`` a ``torch.Generator`` (or ``None``); otherwise numpy
    with ``rng`` a ``np.random.Generator``, a seed, or ``None``.
    """
    if position_noise < 0 or rotation_noise_deg < 0:
        raise ValueError(
            f"reference noise magnitudes must be >= 0 (got position_noise={position_noise}, "
            f"rotation_noise_deg={rotation_noise_deg})."
        )
    return geo.ReferenceNoise(float(position_noise), float(rotation_noise_deg)).sample(batch_shape, rng, like)


def perturb_reference(
    ee_pose_in_ref9: Any,
    position_noise: float = DEFAULT_POSITION_NOISE,
    rotation_noise_deg: float = DEFAULT_ROTATION_NOISE_DEG,
    rng: Any = None,
) -> Any:
    """GCEV against a freshly drawn noisy reference, ``(..., 9) -> (..., 6)``, one draw per sample.

    The noisy reference is ``g_ref' = g_ref delta`` with ``delta = (R(d_theta), d_p)`` from
    :func:`sample_reference_noise`: rotation right-multiplied, ``R_ref' = R_ref R(d_theta)``
    (authors' code), position ``p_ref' = p_ref + R_ref d_p``, i.e. the offset is drawn along the
    *reference frame's* axes. By left invariance
    ``gcev(g, g_ref delta) = gcev(g_ref^-1 g, delta)``, so only ``ee_pose_in_ref = g_ref^-1 g`` is
    needed — a converted dataset has no world pose, and a world-axis offset could not be drawn
    without one. For the axis-aligned training platform (``R_ref`` a signed permutation, e.g.
    z pointing down) a box in the reference axes *is* the authors' world-axis box; for other
    platform poses the left-invariant draw is the one that keeps the augmented data invariant.

    Torch input -> torch output on the same device (``rng``: ``torch.Generator`` or ``None``);
    numpy input -> numpy (``rng``: ``np.random.Generator``, seed or ``None``). Not differentiable
    w.r.t. the noise, batched ``(B, 9) -> (B, 6)``.
    """
    h = world_pose_to_matrix(ee_pose_in_ref9, "observation.ee_pose_in_ref ([p, rot6d])")
    delta = sample_reference_noise(tuple(h.shape[:-2]), position_noise, rotation_noise_deg, rng, like=h)
    with geo.checks_disabled():
        return geo.gcev(h, delta)


def perturb_ee_state(
    state: Any,
    ee_pose_in_ref9: Any,
    position_noise: float = DEFAULT_POSITION_NOISE,
    rotation_noise_deg: float = DEFAULT_ROTATION_NOISE_DEG,
    rng: Any = None,
) -> Any:
    """``state`` (``(..., 12)`` or ``(..., 6)``) with its GCEV part replaced by :func:`perturb_reference`."""
    state = as_array(state)
    if state.shape[-1] not in (schema.REL_POSE_DIM, schema.EE_STATE_DIM):
        raise ValueError(
            f"observation.state: expected the EE-frame state [GCEV(6), wrench(6)] (12) or GCEV (6), "
            f"got shape {tuple(state.shape)}."
        )
    e = perturb_reference(ee_pose_in_ref9, position_noise, rotation_noise_deg, rng)
    return backend(state).cat([_like(e, state), state[..., 6:]], -1)


# --------------------------------------------------------------------------------------------
# Actions
# --------------------------------------------------------------------------------------------


def _split_world_action(action15: Any) -> tuple[Any, Any]:
    action15 = as_array(action15)
    _check_dim(action15, schema.WORLD_ACTION_DIM, "action (world [p_d, rot6d_d, 6 gains])")
    g_d = world_pose_to_matrix(action15[..., :9], "action[:9] (desired world pose [p, rot6d])")
    return g_d, _gains_to_log(action15[..., 9:], "action[9:] (admittance gains)")


def world_to_ee_action(state9: Any, action15: Any) -> Any:
    """Per-step convention: ``a(t) = [pos_rotvec(g(t)^-1 g_d(t)), log10 K(t)]`` (12).

    ``state9`` and ``action15`` share their leading dimensions (one measured pose per action).
    """
    g = world_pose_to_matrix(state9, "observation.state (world end-effector pose [p, rot6d])")
    g_d, log_k = _split_world_action(action15)
    if tuple(g.shape) != tuple(g_d.shape):
        raise ValueError(
            f"per-step action conversion needs one measured pose per action: observation.state has "
            f"batch shape {tuple(g.shape[:-2])}, action {tuple(g_d.shape[:-2])}. For a chunk "
            "(..., K, 15) anchored on one pose use world_to_ee_action_chunk (CHUNK_RELATIVE)."
        )
    with geo.checks_disabled():
        rel = geo.pose_to_pos_rotvec(geo.se3_inverse(g) @ g_d)
    return backend(rel).cat([rel, _like(log_k, rel)], -1)


def world_to_ee_action_chunk(anchor_state9: Any, actions15: Any) -> Any:
    """Chunk-relative convention: ``a_k = [pos_rotvec(g(j)^-1 g_d(j+k)), log10 K]``.

    ``anchor_state9`` ``(..., 9)``, ``actions15`` ``(..., K, 15)`` -> ``(..., K, 12)``.
    """
    g = world_pose_to_matrix(anchor_state9, "observation.state (chunk anchor pose [p, rot6d])")
    g_d, log_k = _split_world_action(actions15)
    if g_d.ndim < 3 or tuple(g_d.shape[:-3]) != tuple(g.shape[:-2]):
        raise ValueError(
            f"chunk-relative conversion expects actions (..., K, 15) with the anchor's batch shape "
            f"{tuple(g.shape[:-2])} in front; got action shape {tuple(as_array(actions15).shape)}."
        )
    with geo.checks_disabled():
        rel = geo.pose_to_pos_rotvec(geo.se3_inverse(g)[..., None, :, :] @ g_d)
    return backend(rel).cat([rel, _like(log_k, rel)], -1)


def _split_ee_action(action12: Any) -> tuple[Any, Any]:
    action12 = as_array(action12)
    _check_dim(action12, schema.EE_ACTION_DIM, "action (EE-frame [p, rotvec, log10 gains])")
    if geo.checks_enabled():
        _check_finite(action12, "action (EE-frame [p, rotvec, log10 gains])")
    with geo.checks_disabled():
        rel = geo.pos_rotvec_to_pose(action12[..., :6])
        gains = decode_gains(action12[..., 6:])
    return rel, gains


def ee_to_world_action(state9: Any, action12: Any) -> Any:
    """Inverse of :func:`world_to_ee_action`: ``[pos_rot6d(g(t) a_pose), 10 ** a_gains]`` (15).

    ``g(t)`` is the pose measured when the action is executed (per-step convention).
    """
    g = world_pose_to_matrix(state9, "observation.state (world end-effector pose [p, rot6d])")
    rel, gains = _split_ee_action(action12)
    if tuple(g.shape) != tuple(rel.shape):
        raise ValueError(
            f"per-step execution needs one measured pose per action: observation.state has batch "
            f"shape {tuple(g.shape[:-2])}, action {tuple(rel.shape[:-2])}. A whole chunk (..., K, 12) "
            "anchored on one pose is decoded by ee_to_world_action_chunk (CHUNK_RELATIVE)."
        )
    with geo.checks_disabled():
        world = geo.pose_to_pos_rot6d(g @ _like(rel, g))
    return backend(world).cat([world, _like(gains, world)], -1)


def ee_to_world_action_chunk(anchor_state9: Any, actions12: Any) -> Any:
    """Inverse of :func:`world_to_ee_action_chunk`: ``(..., 9), (..., K, 12) -> (..., K, 15)``."""
    g = world_pose_to_matrix(anchor_state9, "observation.state (chunk anchor pose [p, rot6d])")
    rel, gains = _split_ee_action(actions12)
    if rel.ndim < 3 or tuple(rel.shape[:-3]) != tuple(g.shape[:-2]):
        raise ValueError(
            f"chunk-relative decoding expects actions (..., K, 12) with the anchor's batch shape "
            f"{tuple(g.shape[:-2])} in front; got action shape {tuple(as_array(actions12).shape)}."
        )
    with geo.checks_disabled():
        world = geo.pose_to_pos_rot6d(g[..., None, :, :] @ _like(rel, g))
    return backend(world).cat([world, _like(gains, world)], -1)


def require_per_step(convention: ActionConvention | str, where: str) -> ActionConvention:
    """Return ``convention`` as an enum; raise :class:`ActionConventionError` unless it is PER_STEP."""
    convention = ActionConvention(convention)
    if convention is not ActionConvention.PER_STEP:
        raise ActionConventionError(
            f"{where} only supports the per-step action convention a(t) = g(t)^-1 g_d(t): each frame "
            "is converted or executed against the pose measured at that frame. The chunk-relative "
            "convention a_k = g(j)^-1 g_d(j+k) needs the whole chunk and its anchor pose g(j); use it "
            "only with whole-chunk prediction and execution (n_action_steps == chunk_size, no "
            "temporal ensembling)."
        )
    return convention
