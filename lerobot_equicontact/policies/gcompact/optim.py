"""``adamw_fused``: LeRobot's ``AdamWConfig`` built with PyTorch's fused AdamW kernel.

The update is AdamW's, unchanged (same hyper-parameters, same ``grad_clip_norm``); only the
implementation differs: one fused kernel over all parameters instead of PyTorch's default
per-tensor loop, which on a CPU is the slow path (``foreach`` is CUDA-only by default). Measured on
the 2-core development CPU (``perf/train_profile.py``): 198 ms -> 18 ms per optimizer step for the
CPU budget's 13 M parameters (two threads), 451 ms -> 89 ms for the paper-size 52 M (one thread).

Devices without a fused kernel fall back to the ``foreach`` implementation (same math).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from lerobot.optim.optimizers import AdamWConfig, OptimizerConfig


def fused_supported(device_type: str) -> bool:
    """Whether PyTorch has a fused AdamW kernel for ``device_type`` ("cpu", "cuda", ...)."""
    from torch.utils._foreach_utils import _get_fused_kernels_supported_devices

    return device_type in _get_fused_kernels_supported_devices()


@OptimizerConfig.register_subclass("adamw_fused")
@dataclass
class FusedAdamWConfig(AdamWConfig):
    """AdamW (LeRobot's fields) whose ``build`` asks PyTorch for the fused kernel."""

    def build(self, params):
        import torch

        kwargs = asdict(self)
        kwargs.pop("grad_clip_norm")
        tensors = [p for group in params for p in group["params"]] if params and isinstance(params[0], dict) \
            else list(params)
        devices = {p.device.type for p in tensors}
        if devices and all(fused_supported(d) for d in devices) and all(p.is_floating_point() for p in tensors):
            return torch.optim.AdamW(params, fused=True, **kwargs)
        return torch.optim.AdamW(params, foreach=True, **kwargs)
