"""``DiffEDFReference``: the Diff-EDF reference provider (sampling + EquiContact's post-processing).

``estimate(scene)``:

1. validate and subsample the cloud (seeded random indices: coordinate-free, hence equivariant);
2. encode it into the descriptor field;
3. draw ``num_samples`` (20, as the paper) initial poses around the cloud's principal frame ``F``
   (centroid; z = the smallest-variance axis, the board's normal, or with ``init_axis="long"`` the
   largest, a peg's axis; oriented by the third moment or by the nominal pose's z axis when one is
   given; moved by ``init_offset`` in that frame): ``T_k = F Rz(u_k) exp([n_p; n_r])`` with a uniform
   yaw ``u_k`` and Gaussian offsets; all randomness is seeded and body-frame, so the initial set
   moves with the scene;
4. denoise them with the score model (:mod:`.sampler`) and rank them by the energy;
5. post-process as EquiContact did (:func:`~lerobot_equicontact.reference.postprocess.postprocess_candidates`):
   (paper) drop the 2 lowest/highest energies, average the tip positions and the orientations, resolve the
   4-fold yaw symmetry with the nominal pose. Unlike the paper's model, ours ranks samples well by
   energy (measured: the lowest-energy samples are the accurate ones), so by default
   (``trim=0, keep_best=6``) the 6 lowest-energy samples are averaged instead;
   ``DiffEDFConfig(trim=2, keep_best=None)`` gives the paper's rule exactly.
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import torch

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.geometry.alignment import principal_frame

from ..base import ReferenceEstimate, ReferenceProvider, SceneObservation
from ..postprocess import postprocess_candidates
from ..registration import validate_points
from .config import DiffEDFConfig
from .model import DiffEDFModel
from .sampler import denoise_poses, twist_scale


class DiffEDFReference(ReferenceProvider):
    """Reference provider backed by a :class:`DiffEDFModel` (trained or not)."""

    needs_point_cloud = True

    def __init__(self, model: DiffEDFModel | None = None, config: DiffEDFConfig | None = None,
                 num_samples: int | None = None, num_steps: int | None = None,
                 postprocess: dict | None = None):
        """``postprocess`` overrides the config's post-processing keywords
        (``trim``, ``keep_best``, ``require_down``, ``tip_offset``), e.g. ``{"trim": 2, "keep_best": None}``
        for the paper's rule."""
        if model is None:
            warnings.warn(
                "DiffEDFReference() without a model builds an UNTRAINED network whose estimates are "
                "meaningless; load one with DiffEDFReference.from_pretrained(dir_or_repo_id) "
                "(train it with `lerobot-equicontact train-edf`).",
                stacklevel=2,
            )
            model = DiffEDFModel(config or DiffEDFConfig())
        elif config is not None:
            raise ValueError("DiffEDFReference: pass a model or a config, not both (the model carries its config).")
        self.model = model.eval()
        self.num_samples = num_samples or model.config.num_samples
        self.num_steps = num_steps or model.config.num_steps
        self._seed = model.config.seed
        allowed = {"trim", "keep_best", "require_down", "tip_offset"}
        unknown = set(postprocess or {}) - allowed
        if unknown:
            raise ValueError(f"postprocess: unknown keys {sorted(unknown)}; allowed {sorted(allowed)}.")
        self.postprocess = dict(postprocess or {})

    @property
    def config(self) -> DiffEDFConfig:
        return self.model.config

    @classmethod
    def from_pretrained(cls, pretrained_model_name_or_path: str, *, field: str = "checkpoint",
                        **kwargs) -> DiffEDFReference:
        """Load a checkpoint folder or Hub repo id (``huggingface_hub`` download, honours ``HF_HUB_OFFLINE``).

        Something that exists or looks like a path (``/``, ``.``, ``~``, more than one ``/``) is a
        folder, a ``user/name`` that is not a folder a Hub repo id
        (:func:`lerobot_equicontact.reference.checkpoints.checkpoint_source`). A missing folder, an
        uncached repo offline, an unknown repo or a folder without ``model.safetensors`` raise
        :class:`~lerobot_equicontact.errors.UserError` naming ``field`` (the caller's argument or
        flag, e.g. ``"reference (--env.reference)"``). Keyword arguments ``num_samples`` /
        ``num_steps`` / ``postprocess`` go to the provider, the rest to
        :meth:`DiffEDFModel.from_pretrained` (``revision``, ``cache_dir``, ``force_download``...).
        """
        from lerobot_equicontact.reference.checkpoints import CheckpointNotFoundError, checkpoint_source
        from lerobot_equicontact.errors import UserError

        provider_kw = {k: kwargs.pop(k) for k in ("num_samples", "num_steps", "postprocess") if k in kwargs}
        kind, source = checkpoint_source(str(pretrained_model_name_or_path), field)
        if kind == "path":
            missing = [f for f in ("config.json", "model.safetensors") if not os.path.isfile(os.path.join(source, f))]
            if missing:
                raise CheckpointNotFoundError(
                    f"{field}: {source} is not a Diff-EDF checkpoint (no {' or '.join(missing)}); give the folder "
                    "written by `lerobot-equicontact train-edf --output-dir DIR` or `DiffEDFReference.save_pretrained`."
                )
            return cls(DiffEDFModel.from_pretrained(source, **kwargs), **provider_kw)
        from huggingface_hub import constants as hub_constants
        from huggingface_hub.errors import (EntryNotFoundError, LocalEntryNotFoundError, RepositoryNotFoundError,
                                            RevisionNotFoundError)

        try:
            model = DiffEDFModel.from_pretrained(source, **kwargs)
        except LocalEntryNotFoundError:
            why = ("HF_HUB_OFFLINE is set (unset it, or download it first: `hf download " + source + "`)"
                   if hub_constants.HF_HUB_OFFLINE else "the Hub could not be reached (check the connection)")
            raise CheckpointNotFoundError(
                f"{field}: {source!r} is not a local directory and the Hub repo {source} is not in the local cache, "
                f"and {why}; to load a local checkpoint give its path (e.g. ./{source})."
            ) from None
        except RevisionNotFoundError:
            raise CheckpointNotFoundError(f"{field}: the Hub repo {source} has no revision "
                                          f"{kwargs.get('revision')!r}.") from None
        except RepositoryNotFoundError:
            raise CheckpointNotFoundError(
                f"{field}: {source!r} is neither a local directory nor a Hub repo (or it is private: log in with "
                "`hf auth login`); a Hub repo id looks like user/name."
            ) from None
        except EntryNotFoundError:
            raise UserError(f"{field}: the Hub repo {source} has no model.safetensors; it is not a Diff-EDF "
                            "checkpoint (push one with DiffEDFReference.save_pretrained(..., push_to_hub=True)).") from None
        return cls(model, **provider_kw)

    def save_pretrained(self, save_directory, **kwargs):
        return self.model.save_pretrained(save_directory, **kwargs)

    def reset(self, seed: int | None = None) -> None:
        self._seed = self.config.seed if seed is None else int(seed)

    # -- steps ----------------------------------------------------------------------------------
    def _dtype(self) -> torch.dtype:
        return next(self.model.parameters()).dtype

    def _prepare(self, scene: SceneObservation, rng: np.random.Generator):
        pts = validate_points(scene.points, "SceneObservation.points")
        cols = None
        if scene.colors is not None:
            cols = np.asarray(scene.colors, float)
            if cols.shape != pts.shape:
                raise ValueError(f"SceneObservation.colors: expected shape {pts.shape} (one RGB in [0, 1] per point), got {cols.shape}.")
            if not np.isfinite(cols).all():
                raise ValueError("SceneObservation.colors: contains NaN/inf.")
            if cols.max() > 1.0 + 1e-6:
                raise ValueError("SceneObservation.colors: values above 1; pass RGB in [0, 1] (divide uint8 colours by 255).")
        if len(pts) > self.config.max_input_points:
            idx = np.sort(rng.choice(len(pts), self.config.max_input_points, replace=False))
            pts, cols = pts[idx], None if cols is None else cols[idx]
        return pts, cols

    def initial_poses(self, points: np.ndarray, nominal: np.ndarray | None, generator: torch.Generator) -> torch.Tensor:
        """``(K, 4, 4)`` initial poses around the principal frame (see the module docstring)."""
        cfg, dt = self.config, self._dtype()
        F = principal_frame(points)
        if cfg.init_axis == "long":  # z along the largest-variance axis: columns (e2, e3, e1), a proper rotation
            F = F @ geo.make_pose(np.array([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]), np.zeros(3))
        if nominal is not None and np.asarray(nominal)[:3, 2] @ F[:3, 2] < 0:
            F = F @ geo.make_pose(geo.rot_x(np.pi), np.zeros(3))
        F = F @ geo.make_pose(np.eye(3), np.asarray(cfg.init_offset, float))
        K = self.num_samples
        yaw = torch.rand(K, generator=generator, dtype=torch.float64) * (2 * np.pi)
        noise = torch.randn(K, 6, generator=generator, dtype=torch.float64)
        tw = torch.cat([noise[:, :3] * cfg.sigma_trans * cfg.sigma_max,
                        torch.cat([noise[:, 3:5] * cfg.init_tilt, torch.zeros(K, 1, dtype=torch.float64)], 1)], 1)
        with geo.checks_disabled():
            spin = geo.make_pose(geo.rot_z(yaw), torch.zeros(K, 3, dtype=torch.float64))
            T = torch.as_tensor(F) @ spin @ geo.se3_exp(tw)
        return T.to(dt)

    @torch.no_grad()
    def sample(self, scene: SceneObservation) -> tuple[np.ndarray, np.ndarray]:
        """Denoised candidates ``(K, 4, 4)`` sorted by energy, and their energies ``(K,)``."""
        rng = np.random.default_rng(self._seed)
        gen = torch.Generator().manual_seed(self._seed)
        pts, cols = self._prepare(scene, rng)
        dt = self._dtype()
        P = torch.as_tensor(pts, dtype=dt)
        C = None if cols is None else torch.as_tensor(cols, dtype=dt)
        encoded = self.model.encode(P, C)
        T0 = self.initial_poses(pts, scene.nominal_pose, gen)
        T = denoise_poses(self.model, encoded, T0, generator=gen, num_steps=self.num_steps)
        E = self.model.energy(encoded, T)
        order = torch.argsort(E, stable=True)
        cands = T[order].double().numpy()
        cands = geo.make_pose(geo.project_to_rotation(cands[:, :3, :3]), cands[:, :3, 3])
        return cands, E[order].double().numpy()

    def estimate(self, scene: SceneObservation) -> ReferenceEstimate:
        cands, energies = self.sample(scene)
        cfg = self.config
        kw = dict(trim=cfg.trim, keep_best=cfg.keep_best, require_down=cfg.require_down, tip_offset=cfg.tip_offset)
        kw.update(self.postprocess)
        pose = postprocess_candidates(cands, energies, mode="place", nominal=scene.nominal_pose,
                                      symmetry_order=cfg.symmetry_order, **kw)
        return ReferenceEstimate(pose=pose, candidates=cands, energies=energies)
