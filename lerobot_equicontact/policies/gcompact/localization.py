"""G-CompACT's training-only auxiliary localization head (``--policy.aux_reference_weight > 0``).

The head reads the wrist cameras' feature maps *as the transformer sees them* (after FiLM and
ACT's 1x1 projection to ``dim_model``), average-pools each to ``pool x pool``, and regresses the
reference pose in the end-effector frame, ``[p, rot6d](g^-1 g_ref)`` (9), scaled to unit-sized
numbers. Its target comes from the pre-processor step ``equicontact/aux_reference_target``
(:mod:`lerobot_equicontact.processors.steps`), i.e. the recorded, noise-free reference of a
simulated dataset. The loss is L1, like ACT's action loss, and is added to ACT's loss with
``aux_reference_weight``. Only ``forward`` (training/validation) runs it: deployment never does.

The same head, with its own weights, regresses wiping's marker line in the end-effector frame
(``--policy.aux_line_weight > 0``; target from ``equicontact/aux_line_target``): the line's vertices,
whose order the images cannot tell, so the loss takes the better of the two orders.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

#: pooled size of each camera's feature map (64x64 images through ResNet-18: the map is 2x2 already)
AUX_POOL = 2
AUX_HIDDEN = 256
AUX_TARGET_DIM = 9  # [p (3), rot6d (6)]


class AuxReferenceHead(nn.Module):
    """``[(B, D, h, w)] * n_cameras -> (B, 9)``: the reference pose in the EE frame, scaled."""

    def __init__(self, dim_model: int, n_cameras: int, out_dim: int = AUX_TARGET_DIM):
        super().__init__()
        self.pool = nn.AdaptiveAvgPool2d(AUX_POOL)
        self.mlp = nn.Sequential(
            nn.Linear(n_cameras * dim_model * AUX_POOL * AUX_POOL, AUX_HIDDEN),
            nn.ReLU(),
            nn.Linear(AUX_HIDDEN, out_dim),
        )

    def forward(self, feature_maps: list[Tensor]) -> Tensor:
        return self.mlp(torch.cat([self.pool(f).flatten(1) for f in feature_maps], dim=1))


def target_scale(position_scale: float, rotation_scale_deg: float, like: Tensor) -> Tensor:
    """``(9,)`` divisors of ``[p, rot6d]``: metres per unit, then radians per unit (a rot6d entry
    moves by about the rotation angle in radians)."""
    rot = math.radians(rotation_scale_deg)
    return torch.tensor([position_scale] * 3 + [rot] * 6, dtype=like.dtype, device=like.device)


def aux_reference_loss(pred: Tensor, target: Tensor, position_scale: float, rotation_scale_deg: float) -> tuple[Tensor, dict]:
    """L1 loss on the scaled target, and the position error in mm for the log."""
    scale = target_scale(position_scale, rotation_scale_deg, target)
    t = target / scale
    loss = (pred - t).abs().mean()
    with torch.no_grad():
        pos_err_mm = ((pred[:, :3] - t[:, :3]) * scale[:3]).norm(dim=1).mean() * 1000.0
    return loss, {"aux_reference_loss": loss.item(), "aux_position_err_mm": pos_err_mm.item()}


def aux_line_loss(pred: Tensor, target: Tensor, scale: float) -> tuple[Tensor, dict]:
    """L1 loss on the line's vertices ``(B, 3 n)`` in units of ``scale`` metres, per sample the better
    of the given and the reversed vertex order; the mean vertex error in mm for the log."""
    t = (target / scale).reshape(target.shape[0], -1, 3)
    p = pred.reshape_as(t)
    per_order = torch.stack([(p - t).abs().mean(dim=(1, 2)), (p - t.flip(1)).abs().mean(dim=(1, 2))])
    best, order = per_order.min(dim=0)
    loss = best.mean()
    with torch.no_grad():
        chosen = torch.where(order[:, None, None].bool(), t.flip(1), t)
        err_mm = ((p - chosen).norm(dim=-1).mean() * scale * 1000.0)
    return loss, {"aux_line_loss": loss.item(), "aux_line_err_mm": err_mm.item()}
