"""The processors' geometry in full precision, whatever mixed precision the caller runs under.

``lerobot-eval`` runs a ``--policy.use_amp=true`` policy's whole rollout, the env and policy
processors included, under ``torch.autocast`` (bf16 on a CPU); ``lerobot-train`` keeps its
processors outside it. Under autocast every ``torch.matmul`` of the SE(3) math would run in bf16
(3 significant digits: a rotation 4e-3 off orthonormal, a 0.5 m position 2 mm off), and a bf16
action would drag the measured world pose down to bf16 with it. So each ``equicontact/*``
processor step runs with autocast off (:func:`full_precision`) and reads its tensors in at least
float32 (:func:`at_least_float32`); the network's own precision is the caller's choice.
"""

from __future__ import annotations

import contextlib
import functools

import torch

#: The device types whose autocast a step switches off (those torch has an autocast for here).
AUTOCAST_DEVICES = ("cpu", "cuda", "xpu", "mps")


def full_precision(call):
    """Decorate a step's ``__call__``: run it with every enabled autocast switched off."""

    @functools.wraps(call)
    def wrapped(*args, **kwargs):
        with contextlib.ExitStack() as stack:
            for device in AUTOCAST_DEVICES:
                try:
                    enabled = torch.is_autocast_enabled(device)
                except RuntimeError:  # a device type this build of torch has no autocast for
                    continue
                if enabled:
                    stack.enter_context(torch.autocast(device_type=device, enabled=False))
            return call(*args, **kwargs)

    return wrapped


def at_least_float32(x: torch.Tensor) -> torch.Tensor:
    """``x`` as float32 if it is a float of fewer bits (bf16, fp16); otherwise ``x`` unchanged."""
    if x.is_floating_point() and torch.finfo(x.dtype).bits < 32:
        return x.float()
    return x
