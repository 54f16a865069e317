"""Exponential moving average of a policy's trainable weights (``--policy.ema_decay``).

The averaged weights are what a checkpoint deploys; the optimizer keeps training the raw ones.
Diffusion Policy trains its policies this way, with a decay warm-up; here the warm-up is the
classic ``min(decay, (1 + n) / (10 + n))`` after ``n`` updates (TensorFlow's
``ExponentialMovingAverage(num_updates=n)``), so the first updates follow the raw weights closely
and after ``n`` steps the average spans roughly the last ``n / 9`` of them. LeRobot's training loop
calls the policy's ``update()`` after every optimizer step; that call updates the average.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

#: the warm-up's constant: decay_n = min(decay, (1 + n) / (WARMUP + n))
WARMUP = 10


class WeightAverage:
    """The running average of ``module``'s parameters that require gradients."""

    def __init__(self, decay: float):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"WeightAverage: decay must lie in (0, 1), got {decay!r}")
        self.decay = decay
        self.updates = 0
        self.shadow: dict[str, Tensor] = {}

    def decay_at(self, n: int) -> float:
        """The decay of the update that follows ``n`` earlier ones (the first update copies the weights)."""
        return min(self.decay, (1.0 + n) / (WARMUP + n))

    @torch.no_grad()
    def update(self, module: nn.Module) -> None:
        """Fold the module's current weights into the average (the first call copies them)."""
        params = {name: p for name, p in module.named_parameters() if p.requires_grad}
        if not self.shadow:
            self.shadow = {name: p.detach().clone() for name, p in params.items()}
        else:
            d = self.decay_at(self.updates)
            for name, p in params.items():
                self.shadow[name].lerp_(p.detach(), 1.0 - d)
        self.updates += 1

    def state_dict_of(self, module: nn.Module) -> dict[str, Tensor]:
        """``module.state_dict()`` with the averaged weights in place of the trained ones."""
        state = module.state_dict()
        for name, avg in self.shadow.items():
            state[name] = avg.clone()
        return state
