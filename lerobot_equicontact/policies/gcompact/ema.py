"""Exponential moving average of a policy's trainable weights (``--policy.ema_decay``).

The averaging is PyTorch's own ``torch.optim.swa_utils.AveragedModel`` (its first update copies the
weights, every later one calls the averaging function); this module only adds the decay warm-up,
the classic ``min(decay, (1 + n) / (10 + n))`` after ``n`` updates (TensorFlow's
``ExponentialMovingAverage(num_updates=n)``): the first updates follow the raw weights closely and
after ``n`` steps the average spans roughly the last ``n / 9`` of them. The averaged weights are
what a checkpoint deploys; the optimizer keeps training the raw ones. LeRobot's training loop calls
the policy's ``update()`` after every optimizer step; that call updates the average.
"""

from __future__ import annotations

from torch import Tensor, nn

#: the warm-up's constant: decay_n = min(decay, (1 + n) / (WARMUP + n))
WARMUP = 10


class WeightAverage:
    """The running average of ``module``'s parameters, built at the first :meth:`update` (so a policy
    loaded only to act never copies its network). Not an ``nn.Module``: a policy holding it does not
    save or optimise the copy as a submodule."""

    def __init__(self, decay: float, prefix: str = ""):
        if not 0.0 < decay < 1.0:
            raise ValueError(f"WeightAverage: decay must lie in (0, 1), got {decay!r}")
        self.decay = decay
        self.prefix = prefix  # the averaged module's name in its owner's state dict ("model." in a policy)
        self.averaged = None  # torch.optim.swa_utils.AveragedModel of the module, from the first update
        self._trainable: set[str] = set()  # the module's parameters that require gradients

    def decay_at(self, n: int) -> float:
        """The decay of the update that follows ``n`` earlier ones (the first update copies the weights)."""
        return min(self.decay, (1.0 + n) / (WARMUP + n))

    def _average(self, averaged: Tensor, current: Tensor, num_averaged: Tensor) -> Tensor:
        d = self.decay_at(int(num_averaged))
        return averaged * d + current * (1.0 - d)

    @property
    def updates(self) -> int:
        return 0 if self.averaged is None else int(self.averaged.n_averaged)

    @property
    def shadow(self) -> dict[str, Tensor]:
        """``{prefix + parameter name: averaged value}`` of the trainable parameters; empty before the
        first update (frozen ones never change, so their average is themselves)."""
        if self.averaged is None:
            return {}
        return {self.prefix + n: p for n, p in self.averaged.module.named_parameters() if n in self._trainable}

    def update(self, module: nn.Module) -> None:
        """Fold the module's current weights into the average (the first call copies them)."""
        if self.averaged is None:
            from torch.optim.swa_utils import AveragedModel

            self._trainable = {n for n, p in module.named_parameters() if p.requires_grad}
            self.averaged = AveragedModel(module, avg_fn=self._average)
            for p in self.averaged.parameters():
                p.requires_grad_(False)
        self.averaged.update_parameters(module)

    def state_dict_of(self, owner: nn.Module) -> dict[str, Tensor]:
        """``owner.state_dict()`` (the averaged module's owner, or the module itself with no prefix)
        with the averaged weights in place of the trained ones."""
        state = owner.state_dict()
        for name, avg in self.shadow.items():
            state[name] = avg.detach().clone()
        return state
