"""Vision trunks of G-CompACT and the FiLM layer that conditions them on the task text.

Trunks map ``(B, 3, H, W)`` images to a feature map ``z_raw`` of shape ``(B, C, H/32, W/32)`` (``H/16`` with
``last_stage_stride=1`` or dilation):

* torchvision ResNets ("resnet18" ...), built exactly as in LeRobot's ACT (``FrozenBatchNorm2d``,
  ``layer4`` output, optional dilation of the last stage), or with ``layer4``'s stride set to 1
  (``last_stage_stride=1``: ``H/16 x W/16``);
* "clip_rn50": the CLIP ResNet-50 image tower from timm (``resnet50_clip``: stem + 4 stages, 2048
  channels). CLIP's attention-pool head is dropped: ACT consumes the spatial feature map as tokens.
  Batch norms are frozen like ACT's. timm is an optional dependency (``lerobot[timm-dep]``).

FiLM (Perez et al. 2018), per channel: ``z = beta(t) * z_raw + gamma(t)`` with ``beta, gamma``
linear maps of the text embedding ``t``; initialised to the identity (``beta = 1, gamma = 0``).
"""

from __future__ import annotations

from pathlib import Path

import torch
from torch import Tensor, nn

from .configuration_gcompact import CLIP_RN50_TIMM_MODEL, GCompactConfig


class TorchvisionResNetTrunk(nn.Module):
    """LeRobot ACT's backbone: a torchvision ResNet up to ``layer4`` with frozen batch norms."""

    def __init__(self, name: str, weights: str | None, dilation: bool, last_stage_stride: int = 2):
        super().__init__()
        import torchvision
        from torchvision.models._utils import IntermediateLayerGetter
        from torchvision.ops.misc import FrozenBatchNorm2d

        model = getattr(torchvision.models, name)(
            replace_stride_with_dilation=[False, False, bool(dilation)], weights=weights, norm_layer=FrozenBatchNorm2d
        )
        if last_stage_stride == 1:  # the first block's strided 3x3 conv and its 1x1 downsample
            for m in model.layer4[0].modules():
                if isinstance(m, nn.Conv2d) and m.stride == (2, 2):
                    m.stride = (1, 1)
        self.out_channels = model.fc.in_features
        self.body = IntermediateLayerGetter(model, return_layers={"layer4": "feature_map"})

    def forward(self, x: Tensor) -> Tensor:
        return self.body(x)["feature_map"]


class ClipRN50Trunk(nn.Module):
    """CLIP ResNet-50 image tower (timm ``resnet50_clip``) without its attention-pool head.

    ``weights``: ``None`` (random init), a timm pretrained tag ("openai"; "DEFAULT" means "openai"),
    or a local state-dict file (``.safetensors``/``.pth``/``.bin``) loaded through timm's own
    ``pretrained_cfg_overlay={"file": ...}`` path (the same code that loads the Hub weights).
    """

    def __init__(self, weights: str | None):
        super().__init__()
        try:
            import timm
            from timm.layers import freeze_batch_norm_2d
        except ImportError as err:
            raise ImportError(
                "`vision_backbone=clip_rn50` needs timm>=1.0: `pip install 'lerobot[timm-dep]'` "
                "(or `pip install 'timm>=1.0'`)."
            ) from err
        kwargs = {}
        name = CLIP_RN50_TIMM_MODEL
        if weights is not None and Path(weights).suffix in (".safetensors", ".pth", ".bin", ".pt"):
            if not Path(weights).is_file():
                raise FileNotFoundError(f"`pretrained_backbone_weights` file {weights} does not exist.")
            kwargs["pretrained_cfg_overlay"] = {"file": str(weights)}
        elif weights is not None:
            name = f"{CLIP_RN50_TIMM_MODEL}.{'openai' if weights == 'DEFAULT' else weights}"
        model = timm.create_model(name, pretrained=weights is not None, **kwargs)
        model.head = nn.Identity()  # attention pool + projection: unused (ACT needs the feature map)
        self.out_channels = model.num_features
        self.body = freeze_batch_norm_2d(model)

    def forward(self, x: Tensor) -> Tensor:
        return self.body.forward_features(x)


def make_vision_trunk(config: GCompactConfig) -> nn.Module:
    """The trunk named by ``config.vision_backbone``; exposes ``out_channels``."""
    if config.vision_backbone == "clip_rn50":
        return ClipRN50Trunk(config.pretrained_backbone_weights)
    return TorchvisionResNetTrunk(
        config.vision_backbone, config.pretrained_backbone_weights, config.replace_final_stride_with_dilation,
        config.last_stage_stride,
    )


class FiLM(nn.Module):
    """``(beta, gamma) = (W_b t + b_b, W_g t + b_g)``, each ``(B, channels)``; identity at init."""

    def __init__(self, text_dim: int, channels: int):
        super().__init__()
        self.beta = nn.Linear(text_dim, channels)
        self.gamma = nn.Linear(text_dim, channels)
        for layer, bias in ((self.beta, 1.0), (self.gamma, 0.0)):
            nn.init.zeros_(layer.weight)
            nn.init.constant_(layer.bias, bias)

    def forward(self, text_embedding: Tensor) -> tuple[Tensor, Tensor]:
        return self.beta(text_embedding), self.gamma(text_embedding)


class FiLMedBackbone(nn.Module):
    """A trunk whose output is modulated by the ``(beta, gamma)`` set for the current forward pass.

    It keeps ACT's backbone interface (``backbone(img)["feature_map"]``) so that ACT's forward is
    reused unchanged; ``GCompact.forward`` sets ``modulation`` before calling it and clears it after.
    With ``modulation`` ``None`` (FiLM disabled) it is the plain trunk.
    """

    def __init__(self, trunk: nn.Module):
        super().__init__()
        self.trunk = trunk
        self.modulation: tuple[Tensor, Tensor] | None = None
        #: set by ``GCompact.forward`` while ACT's camera loop runs on feature maps computed beforehand
        self.passthrough = False

    def forward(self, x: Tensor) -> dict[str, Tensor]:
        if self.passthrough:
            return {"feature_map": x}
        z = self.trunk(x)
        if self.modulation is not None:
            beta, gamma = self.modulation
            if z.shape[0] != beta.shape[0]:  # several cameras stacked along the batch: (n * B, C, h, w)
                repeats = z.shape[0] // beta.shape[0]
                beta, gamma = beta.repeat(repeats, 1), gamma.repeat(repeats, 1)
            z = beta[:, :, None, None] * z + gamma[:, :, None, None]
        return {"feature_map": z}


def _is_frozen_batchnorm(module: nn.Module) -> bool:
    """torchvision's or timm's ``FrozenBatchNorm2d`` (a fixed per-channel affine map)."""
    return type(module).__name__ == "FrozenBatchNorm2d" and hasattr(module, "running_var")


@torch.no_grad()
def _fold_into_conv(conv: nn.Conv2d, bn: nn.Module) -> None:
    """``bn(conv(x)) == conv'(x)``: ``W' = W s``, ``b' = b s + (beta - mu s)``, ``s = gamma / sqrt(var + eps)``."""
    scale = bn.weight * torch.rsqrt(bn.running_var + bn.eps)
    bias = conv.bias if conv.bias is not None else torch.zeros_like(scale)
    conv.weight.mul_(scale.reshape(-1, 1, 1, 1))
    conv.bias = nn.Parameter(bias * scale + bn.bias - bn.running_mean * scale, requires_grad=conv.weight.requires_grad)


def fold_frozen_batchnorms(module: nn.Module) -> int:
    """Fold every frozen batch norm that directly follows a convolution into it (inference only).

    Handles the ResNet layouts of torchvision (``conv{i}``/``bn{i}`` attributes, ``downsample =
    Sequential(conv, bn)``) and timm (``conv``/``bn``); the folded norms become ``nn.Identity``. The
    result equals the original up to float rounding. Returns the number of folded norms.
    """
    folded = 0
    for parent in list(module.modules()):
        for conv_name, bn_name in (("conv1", "bn1"), ("conv2", "bn2"), ("conv3", "bn3"), ("conv", "bn")):
            conv, bn = getattr(parent, conv_name, None), getattr(parent, bn_name, None)
            if isinstance(conv, nn.Conv2d) and bn is not None and _is_frozen_batchnorm(bn):
                _fold_into_conv(conv, bn)
                setattr(parent, bn_name, nn.Identity())
                folded += 1
        if isinstance(parent, nn.Sequential):
            children = list(parent)
            for i in range(len(children) - 1):
                if isinstance(children[i], nn.Conv2d) and _is_frozen_batchnorm(children[i + 1]):
                    _fold_into_conv(children[i], children[i + 1])
                    parent[i + 1] = nn.Identity()
                    folded += 1
    return folded
