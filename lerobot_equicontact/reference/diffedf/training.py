"""Training Diff-EDF from scene clouds with known reference frames (denoising score matching + NCE).

Each step takes one scene ``(O, T_0)`` and

* **score loss** (denoising score matching on SE(3)): ``B`` noise levels ``sigma`` log-uniform in
  ``[sigma_min, sigma_max]``, twists ``eps ~ N(0, sigma^2 S^2)``, noisy poses
  ``T = T_0 Rz(k 90deg) exp(eps)`` (a random symmetric copy of the square hole's frame); the target
  is the normalised twist from the **nearest** symmetric copy ``T_*`` of ``T_0``,
  ``log(T_*^-1 T) / (sigma S)``, and the loss its mean squared error;
* **energy loss** (InfoNCE, as Diffusion-EDFs trains its critic): the clean copy must have a lower
  energy than ``N`` perturbed poses, ``-log softmax(-E)[clean]``.

The model is equivariant, so no rigid-motion augmentation is needed; the scene is resubsampled
(random point indices) each time it is drawn.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from lerobot_equicontact import geometry as geo

from .field import farthest_point_sample
from .sampler import twist_scale


@dataclass
class TrainingScene:
    """One demonstration for Diff-EDF: a world cloud ``(N, 3)``, colours ``(N, 3)`` and the true reference pose."""

    points: np.ndarray
    colors: np.ndarray | None
    pose: np.ndarray


def _nearest_copy(T0: torch.Tensor, T: torch.Tensor, order: int) -> torch.Tensor:
    """For each pose in ``T (B,4,4)``, the copy ``T0 Rz(2 pi k / order)`` with the nearest rotation."""
    spins = geo.rot_z(torch.arange(order, dtype=T.dtype) * (2 * math.pi / order))
    copies = T0 @ geo.make_pose(spins, torch.zeros(order, 3, dtype=T.dtype))  # (order, 4, 4)
    score = torch.einsum("kij,bij->bk", copies[:, :3, :3], T[:, :3, :3])
    return copies[score.argmax(-1)]


def training_losses(model, scene_points, scene_colors, T0, generator, batch_poses: int = 24, num_negatives: int = 15):
    """Score-matching and NCE losses for one scene (tensors), see the module docstring."""
    cfg = model.config
    dt = scene_points.dtype
    node_index = farthest_point_sample(scene_points, cfg.num_nodes)
    scene = model.encode(scene_points, scene_colors, node_index)
    S = twist_scale(cfg, scene_points)
    order = max(cfg.symmetry_order, 1)
    # score matching
    u = torch.rand(batch_poses, generator=generator, dtype=dt)
    sigma = cfg.sigma_min * (cfg.sigma_max / cfg.sigma_min) ** u
    k = torch.randint(0, order, (batch_poses,), generator=generator)
    spins = geo.make_pose(geo.rot_z(k.to(dt) * (2 * math.pi / order)), torch.zeros(batch_poses, 3, dtype=dt))
    eps = torch.randn(batch_poses, 6, generator=generator, dtype=dt) * sigma[:, None] * S
    with geo.checks_disabled():
        T = T0 @ spins @ geo.se3_exp(eps)
        T_star = _nearest_copy(T0, T, order)
        target = geo.se3_log(geo.se3_inverse(T_star) @ T) / (sigma[:, None] * S)
    pred = model.score(scene, T, sigma)
    score_loss = ((pred - target) ** 2).mean()
    # energy contrast: clean copy vs perturbed poses
    kc = int(torch.randint(0, order, (1,), generator=generator))
    clean = T0 @ geo.make_pose(geo.rot_z(torch.tensor(kc * 2 * math.pi / order, dtype=dt)), torch.zeros(3, dtype=dt))
    s_neg = 0.1 + 0.9 * torch.rand(num_negatives, generator=generator, dtype=dt)
    eps_neg = torch.randn(num_negatives, 6, generator=generator, dtype=dt) * s_neg[:, None] * S
    with geo.checks_disabled():
        negs = clean @ geo.se3_exp(eps_neg)
    E = model.energy(scene, torch.cat([clean[None], negs]))
    nce_loss = torch.nn.functional.cross_entropy(-E[None], torch.zeros(1, dtype=torch.long))
    return score_loss, nce_loss


def train_diffedf(model, scenes: list[TrainingScene], steps: int = 400, lr: float = 3e-3, batch_poses: int = 24,
                  energy_weight: float = 0.1, seed: int = 0, progress: bool = True) -> list[dict]:
    """Train ``model`` in place on ``scenes``; returns per-step ``{"score": .., "nce": ..}`` losses."""
    if not scenes:
        raise ValueError("train_diffedf: no training scenes given.")
    for i, s in enumerate(scenes):
        if np.asarray(s.points).ndim != 2 or np.asarray(s.points).shape[1] != 3 or len(s.points) < 30:
            raise ValueError(f"scenes[{i}].points: expected an (N>=30, 3) array, got {np.asarray(s.points).shape}.")
        geo.check_pose(np.asarray(s.pose, float), f"scenes[{i}].pose")
    cfg = model.config
    gen = torch.Generator().manual_seed(seed)
    rng = np.random.default_rng(seed)
    opt = torch.optim.Adam(model.parameters(), lr=lr)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=max(steps, 1), pct_start=0.1)
    tensors = [
        (torch.as_tensor(np.asarray(s.points), dtype=torch.float32),
         None if s.colors is None else torch.as_tensor(np.asarray(s.colors), dtype=torch.float32),
         torch.as_tensor(np.asarray(s.pose), dtype=torch.float32))
        for s in scenes
    ]
    history = []
    model.train()
    bar = range(steps)
    if progress:
        from tqdm import tqdm

        bar = tqdm(bar, desc="train-edf", unit="step")
    for _ in bar:
        P, C, T0 = tensors[int(rng.integers(len(tensors)))]
        if len(P) > cfg.max_input_points:
            idx = torch.as_tensor(np.sort(rng.choice(len(P), cfg.max_input_points, replace=False)))
            P, C = P[idx], None if C is None else C[idx]
        score_loss, nce_loss = training_losses(model, P, C, T0, gen, batch_poses)
        loss = score_loss + energy_weight * nce_loss
        opt.zero_grad()
        loss.backward()
        torch.nn.utils.clip_grad_norm_(model.parameters(), 10.0)
        opt.step()
        sched.step()
        history.append({"score": score_loss.item(), "nce": nce_loss.item()})
        if progress:
            bar.set_postfix(score=f"{history[-1]['score']:.3f}", nce=f"{history[-1]['nce']:.3f}")
    model.eval()
    return history
