"""Equivariant descriptor field (EDF) over a point cloud, built on e3nn (pure PyTorch).

A scene cloud is summarised by ``M`` nodes (farthest-point sampling) carrying features in the
irreps ``hidden_irreps`` (scalars, vectors, rank-2 tensors). Each layer is an equivariant point
convolution (Thomas et al. 2018, as in Diffusion-EDFs' Equiformer-style layers, simplified):

    h'_i = Gate( sum_{j in kNN(i)} TP_w(|r_ij|)(h_j, Y(r_ij / |r_ij|)) / sqrt(k) ) + Linear(h_i),

with ``r_ij = x_j - x_i``, ``Y`` the real spherical harmonics up to l=2 and the tensor-product
weights given by an MLP of a smooth radial basis that vanishes at the layer's radius. The
descriptor field at any query point ``q`` is one more (ungated) convolution from the nodes to ``q``:

    f(q) = sum_{j in kNN(q)} TP_w(|x_j - q|)(h_j, Y((x_j - q)/|x_j - q|)) / sqrt(k).

Equivariance (by construction, tested numerically): for ``g = (R, p)``,
``f(g q; g O) = D(R) f(q; O)`` with ``D`` the block-diagonal Wigner matrices of ``field_irreps``.
Neighbour search is dense (``torch.cdist`` + ``topk``); no compiled graph libraries.
"""

from __future__ import annotations

from dataclasses import dataclass

import torch
from e3nn import o3
from e3nn.math import soft_one_hot_linspace
from e3nn.nn import FullyConnectedNet, Gate
from torch import nn


def farthest_point_sample(points: torch.Tensor, m: int) -> torch.Tensor:
    """Indices ``(m,)`` of ``m`` farthest-point samples of ``points (N, 3)``.

    Starts at the point farthest from the centroid, so the choice depends only on distances and
    is invariant to rigid transforms of the cloud (up to exact ties). Returns all indices if
    ``N <= m``.
    """
    n = points.shape[0]
    if n <= m:
        return torch.arange(n, device=points.device)
    with torch.no_grad():
        first = torch.argmax(((points - points.mean(0)) ** 2).sum(-1))
        idx = torch.empty(m, dtype=torch.long, device=points.device)
        idx[0] = first
        dist = ((points - points[first]) ** 2).sum(-1)
        for i in range(1, m):
            nxt = torch.argmax(dist)
            idx[i] = nxt
            dist = torch.minimum(dist, ((points - points[nxt]) ** 2).sum(-1))
    return idx


def knn(query: torch.Tensor, points: torch.Tensor, k: int) -> torch.Tensor:
    """Indices ``(..., P, k)`` of the ``k`` nearest ``points (M, 3)`` to each ``query (..., P, 3)``."""
    k = min(k, points.shape[0])
    d = torch.cdist(query.reshape(-1, 3), points)
    return d.topk(k, dim=-1, largest=False).indices.reshape(*query.shape[:-1], k)


class PointConv(nn.Module):
    """One equivariant convolution from source points/features to destination points."""

    def __init__(self, irreps_in, irreps_out, radius: float, num_radial: int, radial_hidden: int,
                 gate: bool, lmax: int = 2):
        super().__init__()
        self.irreps_in, self.irreps_out = o3.Irreps(irreps_in), o3.Irreps(irreps_out)
        self.irreps_sh = o3.Irreps.spherical_harmonics(lmax)
        self.radius, self.num_radial = float(radius), int(num_radial)
        if gate:
            scalars = o3.Irreps([(mul, ir) for mul, ir in self.irreps_out if ir.l == 0])
            gated = o3.Irreps([(mul, ir) for mul, ir in self.irreps_out if ir.l > 0])
            gates = o3.Irreps(f"{gated.num_irreps}x0e") if gated.num_irreps else o3.Irreps("")
            self.gate = Gate(scalars, [torch.nn.functional.silu] * len(scalars),
                             gates, [torch.sigmoid] * len(gates), gated)
            tp_out = self.gate.irreps_in
        else:
            self.gate = None
            tp_out = self.irreps_out
        self.tp = o3.FullyConnectedTensorProduct(self.irreps_in, self.irreps_sh, tp_out,
                                                 shared_weights=False, internal_weights=False)
        self.radial = FullyConnectedNet([num_radial, radial_hidden, self.tp.weight_numel], torch.nn.functional.silu)

    def forward(self, src_feat, src_pos, dst_pos, nbr):
        """``src_feat (M, in)``, ``src_pos (M, 3)``, ``dst_pos (..., P, 3)``, ``nbr (..., P, k)`` -> ``(..., P, out)``."""
        rel = src_pos[nbr] - dst_pos.unsqueeze(-2)  # (..., P, k, 3)
        r = rel.norm(dim=-1)
        unit = rel / r.clamp_min(1e-9).unsqueeze(-1)  # zero vector -> only the l=0 harmonic survives
        sh = o3.spherical_harmonics(self.irreps_sh, unit, normalize=False, normalization="component")
        emb = soft_one_hot_linspace(r, 0.0, self.radius, self.num_radial, basis="smooth_finite", cutoff=True)
        w = self.radial(emb * self.num_radial**0.5)
        msg = self.tp(src_feat[nbr], sh, w)
        out = msg.sum(-2) / nbr.shape[-1] ** 0.5
        return self.gate(out) if self.gate is not None else out


@dataclass
class EncodedScene:
    """Nodes of one scene: positions ``(M, 3)`` and equivariant features ``(M, dim hidden_irreps)``."""

    pos: torch.Tensor
    feat: torch.Tensor


class EquivariantDescriptorField(nn.Module):
    """Scene encoder + queryable descriptor field (see the module docstring)."""

    def __init__(self, hidden_irreps: str, field_irreps: str, num_layers: int, k_neighbors: int,
                 conv_radius: float, k_query: int, query_radius: float, num_radial: int,
                 radial_hidden: int, num_nodes: int, use_colors: bool):
        super().__init__()
        self.num_nodes, self.k_neighbors, self.k_query = num_nodes, k_neighbors, k_query
        self.use_colors = use_colors
        self.irreps_input = o3.Irreps("4x0e" if use_colors else "1x0e")
        self.irreps_hidden, self.irreps_field = o3.Irreps(hidden_irreps), o3.Irreps(field_irreps)
        layers = [PointConv(self.irreps_input, hidden_irreps, conv_radius, num_radial, radial_hidden, gate=True)]
        layers += [PointConv(hidden_irreps, hidden_irreps, conv_radius, num_radial, radial_hidden, gate=True)
                   for _ in range(num_layers - 1)]
        self.layers = nn.ModuleList(layers)
        self.self_interactions = nn.ModuleList(o3.Linear(hidden_irreps, hidden_irreps) for _ in range(num_layers - 1))
        self.query_conv = PointConv(hidden_irreps, field_irreps, query_radius, num_radial, radial_hidden, gate=False)

    def input_features(self, points: torch.Tensor, colors: torch.Tensor | None) -> torch.Tensor:
        ones = torch.ones_like(points[:, :1])
        if not self.use_colors:
            return ones
        if colors is None:
            colors = torch.zeros_like(points)
        return torch.cat([ones, colors.to(points) - 0.5], -1)

    def encode(self, points: torch.Tensor, colors: torch.Tensor | None = None,
               node_index: torch.Tensor | None = None) -> EncodedScene:
        """Encode a cloud ``(N, 3)`` (+ colours in [0, 1]) into ``num_nodes`` featured nodes."""
        x0 = self.input_features(points, colors)
        if node_index is None:
            node_index = farthest_point_sample(points, self.num_nodes)
        pos = points[node_index]
        feat = self.layers[0](x0, points, pos, knn(pos, points, self.k_neighbors))
        nbr = knn(pos, pos, self.k_neighbors)
        for layer, lin in zip(self.layers[1:], self.self_interactions):
            feat = layer(feat, pos, pos, nbr) + lin(feat)
        return EncodedScene(pos=pos, feat=feat)

    def query(self, scene: EncodedScene, q: torch.Tensor) -> torch.Tensor:
        """Descriptors ``(..., dim field_irreps)`` at query points ``q (..., 3)`` (world frame)."""
        return self.query_conv(scene.feat, scene.pos, q, knn(q, scene.pos, self.k_query))
