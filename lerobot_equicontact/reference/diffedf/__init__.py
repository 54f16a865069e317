"""Diff-EDF (Ryu et al., "Diffusion-EDFs: Bi-equivariant Denoising Generative Modeling on SE(3)"), small CPU version.

* :mod:`.field` — equivariant descriptor field over the scene cloud (e3nn, dense kNN);
* :mod:`.model` — :class:`DiffEDFModel`: body-frame score network + energy, Hub-compatible checkpoints;
* :mod:`.sampler` — score-based denoising on SE(3);
* :mod:`.training` — denoising score matching + energy NCE from scenes with known frames;
* :mod:`.provider` — :class:`DiffEDFReference`, the :class:`~lerobot_equicontact.reference.ReferenceProvider`.
"""

from .config import DiffEDFConfig
from .model import DiffEDFModel
from .provider import DiffEDFReference

__all__ = ["DiffEDFConfig", "DiffEDFModel", "DiffEDFReference"]
