"""Post-processing of candidate reference poses, as EquiContact ran Diff-EDF.

The paper (appendix "Diff-EDF Implementation Details") found the lowest-energy candidate less
reliable than averaging: the candidates' *tip* positions vary little, so

* energies are sorted and the ``trim`` lowest and highest candidates dropped (the authors'
  ``[:, 2:-2]``); optionally only the ``keep_best`` lowest of the rest are kept; candidates
  whose z axis points up (``R[2, 2] >= 0``) are rejected when ``require_down`` is set (the
  authors kept only ``R33 < 0``);
* the tip of each candidate, ``p_k + R_k t`` with ``t`` the tip offset in the candidate frame, is
  averaged;
* the orientation is the chordal mean of the rotations (``place``), or a fixed known orientation
  (``pick`` with the upright-peg assumption);
* the pose is rebuilt from the mean tip: ``p = tip_mean - R t``;
* the square hole's 4-fold symmetry is resolved by taking, among ``R Rz(k 90 deg)``, the rotation
  nearest the nominal one (trace distance ``tr(I - R_nom^T R)``).

All steps are left-equivariant when the nominal/fixed rotations are transformed with the scene.
"""

from __future__ import annotations

import numpy as np

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.geometry.alignment import rotation_mean


def resolve_yaw_symmetry(pose: np.ndarray, nominal: np.ndarray | None, order: int = 4) -> np.ndarray:
    """Among ``pose * Rz(2 pi k / order)``, return the one whose rotation is nearest ``nominal``.

    ``nominal`` is a ``(4, 4)`` pose or ``(3, 3)`` rotation; ``None`` returns ``pose`` unchanged.
    The rotation about the frame's own z axis (the hole axis) keeps the origin fixed.
    """
    pose = np.asarray(pose, float)
    geo.check_pose(pose, "pose")
    if nominal is None or order <= 1:
        return pose.copy()
    nominal = np.asarray(nominal, float)
    R_nom = nominal[:3, :3] if nominal.shape == (4, 4) else nominal
    geo.check_rotation(R_nom, "nominal")
    spins = geo.rot_z(2 * np.pi * np.arange(order) / order)  # (order, 3, 3)
    Rs = pose[:3, :3] @ spins
    k = int(np.argmax(np.einsum("ij,kij->k", R_nom, Rs)))  # max tr(R_nom^T R) = min trace distance
    out = pose.copy()
    out[:3, :3] = Rs[k]
    return out


def postprocess_candidates(
    candidates: np.ndarray,
    energies: np.ndarray | None = None,
    mode: str = "place",
    tip_offset: np.ndarray | tuple[float, float, float] = (0.0, 0.0, 0.0),
    nominal: np.ndarray | None = None,
    fixed_rotation: np.ndarray | None = None,
    trim: int = 2,
    require_down: bool = False,
    symmetry_order: int = 4,
    keep_best: int | None = None,
) -> np.ndarray:
    """Candidates ``(K, 4, 4)`` (+ energies ``(K,)``) -> one pose ``(4, 4)``; see the module doc.

    ``mode="place"``: rotation = chordal mean of the kept candidates, then the yaw symmetry is
    resolved with ``nominal``. ``mode="pick"``: rotation = ``fixed_rotation`` (the upright-peg
    assumption; default the nominal's rotation). Trimming is skipped when it would leave fewer
    than 3 candidates; with ``require_down`` and no candidate pointing down, all are kept.
    ``keep_best`` (not in the paper; ``None`` = off) then keeps only that many lowest-energy
    candidates, for models whose energy ranks candidates well.
    Candidates are first brought to the symmetric copy nearest the first kept one so that the
    4-fold ambiguity does not corrupt the rotation mean.
    """
    C = np.asarray(candidates, float)
    if C.ndim != 3 or C.shape[1:] != (4, 4) or len(C) == 0:
        raise ValueError(f"candidates: expected a non-empty (K, 4, 4) array, got shape {C.shape}.")
    geo.check_pose(C, "candidates")
    if mode not in ("place", "pick"):
        raise ValueError(f"mode: must be 'place' or 'pick', got {mode!r}.")
    t = np.asarray(tip_offset, float).reshape(3)
    if energies is not None:
        E = np.asarray(energies, float).reshape(-1)
        if len(E) != len(C):
            raise ValueError(f"energies: expected {len(C)} values (one per candidate), got {len(E)}.")
        C = C[np.argsort(E, kind="stable")]
        if trim > 0 and len(C) - 2 * trim >= 3:
            C = C[trim:-trim]
        if keep_best is not None:
            if keep_best < 1:
                raise ValueError(f"keep_best: must be >= 1 or None, got {keep_best}.")
            C = C[:keep_best]
    if require_down:
        down = C[:, 2, 2] < 0
        if down.any():
            C = C[down]
    if mode == "pick":
        R_fixed = fixed_rotation if fixed_rotation is not None else nominal
        if R_fixed is None:
            raise ValueError("pick mode needs fixed_rotation (or nominal) for the upright-peg assumption.")
        R_fixed = np.asarray(R_fixed, float)
        R = R_fixed[:3, :3] if R_fixed.shape == (4, 4) else R_fixed
        geo.check_rotation(R, "fixed_rotation")
        Rs = C[:, :3, :3]
    else:
        Rs = np.stack([resolve_yaw_symmetry(c, C[0], symmetry_order)[:3, :3] for c in C])
        R = rotation_mean(Rs)
        R = resolve_yaw_symmetry(geo.make_pose(R, np.zeros(3)), nominal, symmetry_order)[:3, :3]
    tip_mean = (C[:, :3, 3] + Rs @ t).mean(0)
    return geo.make_pose(R, tip_mean - R @ t)
