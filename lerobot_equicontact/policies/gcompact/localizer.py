"""The wrist localizer: a small CNN that reads both wrist cameras and regresses the reference frame
in the end-effector frame, ``[p, rot6d](g^-1 g_ref)`` (9), trained on simulator frames.

Issue #13: the imitation loss alone does not make G-CompACT's cameras localize the hole at CPU
budgets (docs/results.md), while a small network trained from scratch on labelled wrist frames does,
to about a millimetre. ``lerobot-equicontact train-localizer`` renders frames
(:func:`lerobot_equicontact.envs.wrist_frames.render_wrist_frames`), fits this network and saves
it (``config.json`` + ``model.safetensors``); :mod:`.refiner` runs it in G-CompACT's pre-processor
to replace the coarse reference frame by the cameras' estimate.

Architecture: each camera's image through one shared 4-layer strided CNN (no pooling: the feature
map's layout is the position information), the flattened maps of all cameras concatenated, a
two-layer MLP. Outputs are scaled like the auxiliary head's target
(:func:`.localization.target_scale`): position in units of ``position_scale`` metres, the rot6d
entries as an offset from the identity's in units of ``rotation_scale_deg``.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from torch import Tensor, nn

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.errors import UserError

from .localization import target_scale

CONFIG_NAME = "config.json"
WEIGHTS_NAME = "model.safetensors"
IDENTITY_ROT6D = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0)


@dataclass
class LocalizerConfig:
    task: str = "insert"  # whose reference frame it estimates (the frames render that task)
    cameras: tuple[str, ...] = ("wrist_left", "wrist_right")
    image_size: int = 64
    channels: tuple[int, ...] = (32, 64, 64, 64)
    hidden: int = 256
    position_scale: float = 0.005  # m per output unit
    rotation_scale_deg: float = 5.0  # deg per output unit (rot6d entries)
    #: what training measured on held-out frames, written by :func:`train_localizer`
    metrics: dict = field(default_factory=dict)

    @classmethod
    def from_dict(cls, d: dict) -> LocalizerConfig:
        known = {k: v for k, v in d.items() if k in cls.__dataclass_fields__}
        for k in ("cameras", "channels"):
            if k in known:
                known[k] = tuple(known[k])
        return cls(**known)


class WristLocalizer(nn.Module):
    """``(B, n_cameras, 3, H, W)`` images in [0, 1] -> ``(B, 9)`` ``[p, rot6d](g^-1 g_ref)``."""

    def __init__(self, config: LocalizerConfig):
        super().__init__()
        self.config = config
        layers, c_in = [], 3
        for i, c in enumerate(config.channels):
            k = 5 if i == 0 else 3
            layers += [nn.Conv2d(c_in, c, k, stride=2, padding=k // 2), nn.BatchNorm2d(c), nn.ReLU()]
            c_in = c
        self.trunk = nn.Sequential(*layers)
        side = config.image_size
        for _ in config.channels:
            side = (side + 1) // 2
        self.head = nn.Sequential(
            nn.Linear(len(config.cameras) * c_in * side * side, config.hidden), nn.ReLU(), nn.Linear(config.hidden, 9))
        self.register_buffer("scale", target_scale(config.position_scale, config.rotation_scale_deg, torch.zeros(1)))
        self.register_buffer("offset", torch.tensor((0.0, 0.0, 0.0) + IDENTITY_ROT6D))

    def raw(self, images: Tensor) -> Tensor:
        """The network's scaled output ``(B, 9)`` (what the loss compares)."""
        b, n = images.shape[:2]
        x = (images.flatten(0, 1) - 0.5) / 0.25
        f = self.trunk(x).reshape(b, -1)
        return self.head(f)

    def forward(self, images: Tensor) -> Tensor:
        """``[p (m), rot6d]`` of the reference in the end-effector frame (rot6d not yet orthonormal)."""
        return self.raw(images) * self.scale + self.offset

    def scaled_target(self, labels: Tensor) -> Tensor:
        return (labels - self.offset) / self.scale


def save_localizer(model: WristLocalizer, directory: str | Path) -> Path:
    from safetensors.torch import save_file

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    (d / CONFIG_NAME).write_text(json.dumps(asdict(model.config), indent=2) + "\n")
    save_file({k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()}, str(d / WEIGHTS_NAME))
    return d


def load_localizer(directory: str | Path, field_name: str = "localizer") -> WristLocalizer:
    """The localizer saved in ``directory`` (eval mode); a missing or incomplete one is a :class:`UserError`."""
    from safetensors.torch import load_file

    d = Path(directory).expanduser()
    missing = [n for n in (CONFIG_NAME, WEIGHTS_NAME) if not (d / n).is_file()]
    if missing:
        raise UserError(f"{field_name}: {d} has no {' / '.join(missing)}; give the directory written by "
                        "`lerobot-equicontact train-localizer --output-dir DIR`.")
    config = LocalizerConfig.from_dict(json.loads((d / CONFIG_NAME).read_text()))
    model = WristLocalizer(config)
    model.load_state_dict(load_file(str(d / WEIGHTS_NAME)))
    return model.eval()


def pose_errors(pred: Tensor, labels: Tensor) -> dict:
    """RMSE of the position per axis (mm) and of the rotation angle (deg) of predicted vs true poses."""
    with geo.checks_disabled():
        g_pred = geo.pos_rot6d_to_pose(pred.double())
        g_true = geo.pos_rot6d_to_pose(labels.double())
        ang = geo.rotation_angle(g_pred[..., :3, :3], g_true[..., :3, :3])
    dp = (g_pred[..., :3, 3] - g_true[..., :3, 3]) * 1000.0
    rmse = dp.pow(2).mean(0).sqrt()
    return {"rmse_x_mm": float(rmse[0]), "rmse_y_mm": float(rmse[1]), "rmse_z_mm": float(rmse[2]),
            "rmse_angle_deg": float(torch.rad2deg(ang).pow(2).mean().sqrt()),
            "label_spread_mm": float((g_true[..., :3, 3] * 1000.0).std(0).norm())}


def _augment(x: Tensor, gen: torch.Generator) -> Tensor:
    """Brightness and contrast jitter per image (lighting differs with the platform's orientation)."""
    b = x.shape[0]
    gain = 0.8 + 0.4 * torch.rand(b, 1, 1, 1, 1, generator=gen)
    bias = -0.05 + 0.1 * torch.rand(b, 1, 1, 1, 1, generator=gen)
    return (x * gain + bias).clamp(0.0, 1.0)


def train_localizer(images: np.ndarray, labels: np.ndarray, config: LocalizerConfig, *, steps: int = 2000,
                    batch_size: int = 64, lr: float = 1e-3, seed: int = 0, val_fraction: float = 0.1,
                    log_every: int = 250, log=print) -> WristLocalizer:
    """Fit a :class:`WristLocalizer` (Adam, cosine schedule, L1 on the scaled targets) on
    ``images`` ``(N, n_cameras, H, W, 3)`` uint8 and ``labels`` ``(N, 9)``; held-out metrics go to
    ``config.metrics``."""
    n = len(images)
    if n != len(labels) or n < 10:
        raise UserError(f"train_localizer: expected at least 10 frames with one label each, got {n} and {len(labels)}.")
    torch.manual_seed(seed)
    gen = torch.Generator().manual_seed(seed)
    x_all = torch.from_numpy(np.ascontiguousarray(images)).permute(0, 1, 4, 2, 3)  # uint8 (N, C, 3, H, W)
    y_all = torch.from_numpy(np.asarray(labels, np.float32))
    perm = torch.randperm(n, generator=gen)
    n_val = max(1, int(round(val_fraction * n)))
    val, tr = perm[:n_val], perm[n_val:]
    model = WristLocalizer(config)
    opt = torch.optim.AdamW(model.parameters(), lr=lr, weight_decay=1e-4)
    sched = torch.optim.lr_scheduler.OneCycleLR(opt, max_lr=lr, total_steps=steps, pct_start=0.1)
    t0 = time.perf_counter()
    for step in range(1, steps + 1):
        model.train()
        idx = tr[torch.randint(len(tr), (batch_size,), generator=gen)]
        x = _augment(x_all[idx].float() / 255.0, gen)
        loss = (model.raw(x) - model.scaled_target(y_all[idx])).abs().mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
        sched.step()
        if step % log_every == 0 or step == steps:
            log(f"localizer step {step}/{steps}: loss {loss.item():.4f} ({time.perf_counter() - t0:.0f} s)")
    model.eval()
    with torch.no_grad():
        pred = torch.cat([model(x_all[val[i:i + 256]].float() / 255.0) for i in range(0, n_val, 256)])
    metrics = pose_errors(pred, y_all[val])
    metrics.update({"frames": n, "val_frames": n_val, "steps": steps, "batch_size": batch_size,
                    "train_seconds": round(time.perf_counter() - t0, 1)})
    model.config.metrics = metrics
    log("localizer held-out: " + ", ".join(f"{k} {v:.3g}" if isinstance(v, float) else f"{k} {v}" for k, v in metrics.items()))
    return model
