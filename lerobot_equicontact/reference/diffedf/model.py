"""The Diff-EDF network: a descriptor field, a body-frame score network and an energy.

For a candidate reference pose ``T = (R, p)`` the field is read at the query keypoints placed by
``T``, ``T x_q``, and rotated back into the candidate's own frame:

    z_q(T) = D(R)^T f(T x_q; O)            (q = 1..Q)

``z(T)`` is **invariant** to a rigid motion ``g`` of the scene applied together with ``T -> g T``
(because ``f(g y; g O) = D(R_g) f(y; O)``), which gives Diffusion-EDFs' bi-equivariance for a static
grasp: everything computed from ``z`` — the body-frame score and the energy — is unchanged, so the
denoised poses move with the scene (left equivariance).

* score: ``s(T, sigma) = MLP([z(T), embed(log sigma)]) in R^6``, the predicted normalised body-frame
  twist ``eps / (sigma [sigma_trans, sigma_rot])`` separating ``T`` from the clean pose
  (``T = T_0 exp(eps)``), linear first ``[v; w]``;
* energy (lower is better, used to rank samples): ``E(T) = mean_q |z_q(T) - phi_q|^2 / dim``
  with learned query descriptors ``phi_q`` (the descriptors a perfectly placed keypoint sees).

Checkpoints are Hub-compatible through ``huggingface_hub.PyTorchModelHubMixin``
(``save_pretrained`` / ``from_pretrained`` with a local folder or a Hub repo id).
"""

from __future__ import annotations

import math

import torch
from huggingface_hub import PyTorchModelHubMixin
from torch import nn

from .config import DiffEDFConfig
from .field import EncodedScene, EquivariantDescriptorField


class DiffEDFModel(nn.Module, PyTorchModelHubMixin, library_name="lerobot_equicontact",
                   tags=["lerobot_equicontact", "diff-edf", "se3-equivariant"]):
    def __init__(self, config: DiffEDFConfig | dict | None = None):
        super().__init__()
        if isinstance(config, dict):  # from config.json (PyTorchModelHubMixin.from_pretrained)
            fields = DiffEDFConfig.__dataclass_fields__
            config = DiffEDFConfig(**{k: v for k, v in config.items() if k in fields})
        self.config = config = config or DiffEDFConfig()
        self.field = EquivariantDescriptorField(
            config.hidden_irreps, config.field_irreps, config.num_layers, config.k_neighbors,
            config.conv_radius, config.k_query, config.query_radius, config.num_radial,
            config.radial_hidden, config.num_nodes, config.use_colors,
        )
        self.register_buffer("query_points", torch.tensor(config.query_points, dtype=torch.float32))
        dim = self.field.irreps_field.dim
        n_q = len(config.query_points)
        self.query_descriptors = nn.Parameter(torch.zeros(n_q, dim))
        self.time_dim = 16
        self.score_net = nn.Sequential(
            nn.Linear(n_q * dim + self.time_dim, config.score_hidden), nn.SiLU(),
            nn.Linear(config.score_hidden, config.score_hidden), nn.SiLU(),
            nn.Linear(config.score_hidden, 6),
        )

    # -- field in the candidate frame -----------------------------------------------------------
    def encode(self, points: torch.Tensor, colors: torch.Tensor | None = None,
               node_index: torch.Tensor | None = None) -> EncodedScene:
        return self.field.encode(points, colors, node_index)

    def body_descriptors(self, scene: EncodedScene, T: torch.Tensor) -> torch.Tensor:
        """``z(T)``: ``(B, Q, dim)`` descriptors at ``T x_q`` expressed in the frame of ``T (B, 4, 4)``."""
        R, p = T[:, :3, :3], T[:, :3, 3]
        q = torch.einsum("bij,qj->bqi", R, self.query_points.to(T)) + p[:, None]
        f = self.field.query(scene, q)  # (B, Q, dim)
        D = self.field.irreps_field.D_from_matrix(R)  # (B, dim, dim)
        return torch.einsum("bji,bqj->bqi", D, f)  # D^T f

    def time_embedding(self, sigma: torch.Tensor) -> torch.Tensor:
        half = self.time_dim // 2
        freqs = torch.exp(torch.arange(half, dtype=sigma.dtype, device=sigma.device) * (math.log(100.0) / half))
        x = torch.log(sigma)[:, None] * freqs
        return torch.cat([torch.sin(x), torch.cos(x)], -1)

    def score(self, scene: EncodedScene, T: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
        """Predicted normalised body-frame twist ``(B, 6)`` from the clean pose to ``T``."""
        z = self.body_descriptors(scene, T)
        return self.score_net(torch.cat([z.flatten(1), self.time_embedding(sigma.expand(T.shape[0]))], -1))

    def energy(self, scene: EncodedScene, T: torch.Tensor) -> torch.Tensor:
        """``(B,)`` energies, lower = better match of the keypoints' descriptors."""
        z = self.body_descriptors(scene, T)
        return ((z - self.query_descriptors) ** 2).mean((-1, -2))
