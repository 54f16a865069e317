"""Score-based denoising on SE(3): annealed body-frame updates from noisy poses to clean ones.

Noise model (training and sampling): ``T_sigma = T_0 exp(eps)``, ``eps ~ N(0, sigma^2 S^2)`` with
``S = diag(sigma_trans I3, sigma_rot I3)`` acting on body-frame twists ``[v; w]``. The network
predicts ``eps_hat = eps / (sigma S)`` (the normalised twist, i.e. ``-sigma S`` times the score of
the perturbation kernel). One step from level ``sigma`` to ``sigma'`` (a DDIM step with a fraction
``c`` of fresh noise, as in score-based samplers):

    n = c sigma',  sigma_d = sqrt(sigma'^2 - n^2),
    T <- T exp(-(1 - sigma_d / sigma) sigma S eps_hat) exp(n S xi),   xi ~ N(0, I6).

Every update multiplies on the **right** by a body-frame twist computed from invariant features,
and the noise ``xi`` comes from a seeded generator, so ``sample(g O, g T_init) = g sample(O, T_init)``
exactly (up to float rounding) for any rigid motion ``g``.
"""

from __future__ import annotations

import math

import torch

from lerobot_equicontact import geometry as geo

from .field import EncodedScene


def sigma_levels(sigma_max: float, sigma_min: float, num_steps: int) -> list[float]:
    """Geometrically spaced noise levels from ``sigma_max`` down to ``sigma_min`` (``num_steps`` values)."""
    if num_steps == 1:
        return [sigma_min]
    r = (sigma_min / sigma_max) ** (1.0 / (num_steps - 1))
    return [sigma_max * r**i for i in range(num_steps)]


def twist_scale(config, like: torch.Tensor) -> torch.Tensor:
    return torch.tensor([config.sigma_trans] * 3 + [config.sigma_rot] * 3, dtype=like.dtype, device=like.device)


@torch.no_grad()
def denoise_poses(model, scene: EncodedScene, T_init: torch.Tensor, generator: torch.Generator | None = None,
                  num_steps: int | None = None, noise: float | None = None,
                  return_trajectory: bool = False):
    """Run the annealed sampler from ``T_init (K, 4, 4)``; returns the final poses (and the trajectory)."""
    cfg = model.config
    levels = sigma_levels(cfg.sigma_max, cfg.sigma_min, num_steps or cfg.num_steps)
    c = cfg.langevin_noise if noise is None else noise
    S = twist_scale(cfg, T_init)
    T = T_init
    traj = [T]
    with geo.checks_disabled():
        for i, s in enumerate(levels):
            s_next = levels[i + 1] if i + 1 < len(levels) else 0.0
            eps_hat = model.score(scene, T, torch.tensor([s], dtype=T.dtype, device=T.device))
            n = c * s_next
            s_det = math.sqrt(max(s_next**2 - n**2, 0.0))
            T = T @ geo.se3_exp(-(1.0 - s_det / s) * s * S * eps_hat)
            if n > 0:
                xi = torch.randn(T.shape[0], 6, generator=generator, dtype=T.dtype, device=T.device)
                T = T @ geo.se3_exp(n * S * xi)
            R = geo.project_to_rotation(T[:, :3, :3])  # keep rotations exactly orthonormal
            T = geo.make_pose(R, T[:, :3, 3])
            traj.append(T)
    return (T, torch.stack(traj)) if return_trajectory else T
