"""Classical registration baseline: template matching with a global initialisation and ICP.

:class:`RegistrationReference` estimates the reference (hole) frame from a segmented platform
cloud:

1. **Global initialisation** (equivariant): the cloud's principal frame (covariance axes;
   :func:`~lerobot_equicontact.geometry.alignment.principal_frame`). The smallest-variance axis is
   the board normal; both of its signs are tried (the underside is visible when the board is held
   up), each with ``num_yaw`` in-plane rotations spanning the template's 90-degree symmetry
   period (a square board has no preferred in-plane PCA axis), and the origin placed on the
   hypothesised top face (see :meth:`RegistrationReference._initial_poses`).
2. **ICP refinement**: trimmed point-to-plane ICP against a dense template with exact normals
   (:mod:`.template`), nearest neighbours by :class:`scipy.spatial.cKDTree` on the template; each
   Gauss-Newton step solves the 6x6 normal equations for a twist and updates the pose with
   ``se3_exp``. Every hypothesis is refined for a few iterations; the best few of each normal
   sign are refined to convergence (coarse-to-fine).
3. **Scoring**: truncated quadratic of point-to-point distances,
   ``E = mean_i min(d_i, tau)^2 / tau^2`` (0 = perfect fit, 1 = nothing fits); candidates and
   energies are returned sorted by ``E``.
4. **Symmetry**: among the near-best candidates (``E <= E_min + tie_tolerance``) the one
   nearest the nominal pose is chosen, refined to convergence, and rotated by the multiple of
   90 degrees about its z axis that brings it nearest the nominal pose
   (:func:`.postprocess.resolve_yaw_symmetry`).

Everything is left-equivariant (the cloud subsampling picks indices, not coordinates), so the
estimate on ``g``-transformed clouds is ``g`` times the estimate, given a ``g``-transformed
nominal pose.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.geometry.alignment import principal_frame

from .base import ReferenceEstimate, ReferenceProvider, SceneObservation
from .postprocess import resolve_yaw_symmetry
from .template import PlatformGeometry, sample_template

MIN_POINTS = 30


def validate_points(points: np.ndarray | None, name: str = "points", min_points: int = MIN_POINTS) -> np.ndarray:
    """Check a world-frame cloud: an (N, 3) finite float array with at least ``min_points`` rows."""
    if points is None:
        raise ValueError(
            f"{name}: no point cloud given; this provider needs SceneObservation.points "
            "(the env renders its external depth cameras when provider.needs_point_cloud is True)."
        )
    pts = np.asarray(points)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"{name}: expected an (N, 3) array of world-frame points in metres, got shape {pts.shape}.")
    if not np.issubdtype(pts.dtype, np.number):
        raise ValueError(f"{name}: expected numbers, got dtype {pts.dtype}.")
    pts = pts.astype(np.float64)
    if not np.isfinite(pts).all():
        bad = int((~np.isfinite(pts).all(1)).sum())
        raise ValueError(f"{name}: {bad} of {len(pts)} points are NaN/inf; drop invalid depth pixels before estimating.")
    if len(pts) < min_points:
        raise ValueError(
            f"{name}: only {len(pts)} points, need at least {min_points}; is the platform in the cameras' view "
            "and the segmentation keeping it?"
        )
    extent = np.ptp(pts, axis=0).max()
    if extent < 1e-4:
        raise ValueError(f"{name}: all points lie within {extent:.1e} m of each other; the cloud is degenerate.")
    return pts


@dataclass
class RegistrationConfig:
    geometry: PlatformGeometry = field(default_factory=PlatformGeometry)
    template_points: int = 6000
    max_scene_points: int = 1500
    num_yaw: int = 6  # initial in-plane rotations per normal sign, over the 90-degree period
    coarse_iters: int = 8
    fine_iters: int = 30
    num_refine: int = 2  # hypotheses per normal sign refined to convergence
    trim_distance: float = 0.01  # m: correspondences farther than this are ignored (tau)
    coarse_trim_distance: float = 0.03  # m: wider trimming for the first coarse iterations
    damping: float = 1e-6
    tie_tolerance: float = 0.003  # energies within this of the best are ties, broken by the nominal pose
    symmetry_order: int = 4
    seed: int = 0


class RegistrationReference(ReferenceProvider):
    """Template-matching reference provider (global init + trimmed point-to-plane ICP)."""

    needs_point_cloud = True

    def __init__(self, config: RegistrationConfig | None = None, **overrides):
        self.config = config or RegistrationConfig(**overrides)
        if config is not None and overrides:
            raise ValueError("RegistrationReference: pass either a config or keyword overrides, not both.")
        c = self.config
        self.template, self.template_normals, _ = sample_template(c.template_points, c.geometry, seed=c.seed)
        self._tree = cKDTree(self.template)
        self._seed = c.seed

    def reset(self, seed: int | None = None) -> None:
        self._seed = self.config.seed if seed is None else int(seed)

    # -- ICP ------------------------------------------------------------------------------------
    def _residuals(self, pose: np.ndarray, scene: np.ndarray):
        local = geo.transform_points(geo.se3_inverse(pose), scene)
        d, idx = self._tree.query(local)
        return local, d, idx

    def _energy(self, pose: np.ndarray, scene: np.ndarray) -> float:
        tau = self.config.trim_distance
        _, d, _ = self._residuals(pose, scene)
        return float(np.mean(np.minimum(d, tau) ** 2) / tau**2)

    def _icp(self, pose: np.ndarray, scene: np.ndarray, iters: int, trim: float | None = None) -> np.ndarray:
        c = self.config
        trim = c.trim_distance if trim is None else trim
        with geo.checks_disabled():
            for _ in range(iters):
                local, d, idx = self._residuals(pose, scene)
                inl = d < trim
                if inl.sum() < 6:
                    break
                s, q, m = local[inl], self.template[idx[inl]], self.template_normals[idx[inl]]
                # residual r = (s - q).m after s -> exp(delta) s ~ s + w x s + v: J = [m, s x m]
                J = np.concatenate([m, np.cross(s, m)], 1)
                r = np.einsum("ni,ni->n", s - q, m)
                H = J.T @ J + c.damping * len(s) * np.eye(6)
                delta = -np.linalg.solve(H, J.T @ r)
                # local' = exp(delta) local  =>  pose' = pose exp(-delta)
                pose = pose @ geo.se3_exp(-delta)
                if np.linalg.norm(delta) < 1e-7:
                    break
        return geo.make_pose(geo.project_to_rotation(pose[:3, :3]), pose[:3, 3])

    def _initial_poses(self, scene: np.ndarray) -> np.ndarray:
        """Hypotheses: both normal signs x ``num_yaw`` yaws; origin on the hypothesised top face.

        For a normal sign (template z = into the board), the top face is the extreme of the cloud
        on the ``-z`` side: the origin's height is the 2nd percentile of ``x . z``, and its in-plane
        position is the centroid of the points within 5 mm of that height (the visible top face,
        centred on the hole when unoccluded). All of it is computed from the cloud, so equivariant.
        """
        c = self.config
        F = principal_frame(scene)
        yaws = np.arange(c.num_yaw) * (2 * np.pi / c.symmetry_order) / c.num_yaw
        poses = []
        for B in (F[:3, :3], F[:3, :3] @ geo.rot_x(np.pi)):
            z = B[:, 2]
            h = scene @ z
            top = np.percentile(h, 2.0)
            near = scene[h < top + 0.005]
            origin = near.mean(0) + (top - near.mean(0) @ z) * z
            for Rz in geo.rot_z(yaws):
                poses.append(geo.make_pose(B @ Rz, origin))
        return np.stack(poses)

    # -- provider API ---------------------------------------------------------------------------
    def estimate(self, scene: SceneObservation) -> ReferenceEstimate:
        c = self.config
        pts = validate_points(scene.points, "SceneObservation.points")
        rng = np.random.default_rng(self._seed)
        if len(pts) > c.max_scene_points:
            pts = pts[np.sort(rng.choice(len(pts), c.max_scene_points, replace=False))]
        inits = self._initial_poses(pts)
        coarse = [self._icp(self._icp(g, pts, c.coarse_iters, c.coarse_trim_distance), pts, c.coarse_iters // 2)
                  for g in inits]
        coarse_e = np.array([self._energy(g, pts) for g in coarse])
        # refine the best few of each normal sign: coarse energies of the two signs are not comparable yet
        n_fam = len(inits) // 2
        chosen = [f * n_fam + int(i) for f in (0, 1)
                  for i in np.argsort(coarse_e[f * n_fam:(f + 1) * n_fam], kind="stable")[: c.num_refine]]
        rest = [i for i in range(len(inits)) if i not in chosen]
        fine = [self._icp(coarse[i], pts, c.fine_iters) for i in chosen]
        cands = np.stack(fine + [coarse[i] for i in rest])
        energies = np.array([self._energy(g, pts) for g in fine] + list(coarse_e[rest]))
        refined = np.arange(len(cands)) < len(fine)
        srt = np.argsort(energies, kind="stable")
        cands, energies, refined = cands[srt], energies[srt], refined[srt]
        nominal = scene.nominal_pose
        best = 0
        if nominal is not None:
            # near-ties (e.g. a through-hole board seen upside down) are broken by the nominal pose
            R_nom = np.asarray(nominal, float)[:3, :3]
            ties = np.flatnonzero(energies <= energies[0] + c.tie_tolerance)
            fits = [np.trace(R_nom.T @ resolve_yaw_symmetry(cands[i], nominal, c.symmetry_order)[:3, :3]) for i in ties]
            best = int(ties[int(np.argmax(fits))])
            if not refined[best]:
                cands[best] = self._icp(cands[best], pts, c.fine_iters)
                energies[best] = self._energy(cands[best], pts)
        pose = resolve_yaw_symmetry(cands[best], nominal, c.symmetry_order)
        srt = np.argsort(energies, kind="stable")
        return ReferenceEstimate(pose=pose, candidates=cands[srt], energies=energies[srt])
