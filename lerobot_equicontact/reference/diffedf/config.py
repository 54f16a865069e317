"""Configuration of the small Diff-EDF model and its sampler (saved as the checkpoint's config.json)."""

from __future__ import annotations

from dataclasses import dataclass, field

# Query keypoints of the static "grasp" model, in the reference (hole) frame, metres: the hole
# centre, four points around the hole opening on the top face, and four above it (z < 0 is out of
# the board). EquiContact replaced the grasp point cloud by such static keypoints
# (``StaticKeypointModel``), since the peg is always grasped upright and aligned.
DEFAULT_QUERY_POINTS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0),
    (0.03, 0.03, 0.0), (-0.03, 0.03, 0.0), (-0.03, -0.03, 0.0), (0.03, -0.03, 0.0),
    (0.02, 0.0, -0.02), (0.0, 0.02, -0.02), (-0.02, 0.0, -0.02), (0.0, -0.02, -0.02),
)


@dataclass
class DiffEDFConfig:
    """Model, diffusion and sampler settings. Lengths in metres, angles in radians.

    Model: ``num_nodes`` scene nodes chosen by farthest-point sampling, ``num_layers`` equivariant
    point convolutions over ``k_neighbors`` nearest nodes within ``conv_radius``, hidden features
    ``hidden_irreps``; the descriptor field is queried from the ``k_query`` nearest nodes within
    ``query_radius`` and has irreps ``field_irreps``.

    Diffusion: a pose ``T_t = T_0 exp(eps)``, body-frame twist ``eps ~ N(0, diag(s_p^2 I, s_r^2 I))``
    with ``s_p = sigma * sigma_trans``, ``s_r = sigma * sigma_rot`` and ``sigma`` between
    ``sigma_min`` and ``sigma_max`` (=1, the initialisation spread). The score network predicts the
    normalised twist ``eps / (sigma * [sigma_trans, sigma_rot])``; the sampler walks ``num_steps``
    geometrically spaced levels.
    """

    # model
    hidden_irreps: str = "8x0e+4x1o+2x2e"
    field_irreps: str = "8x0e+4x1o+2x2e"
    num_layers: int = 2
    num_nodes: int = 160
    max_input_points: int = 4096
    k_neighbors: int = 12
    conv_radius: float = 0.06
    k_query: int = 12
    query_radius: float = 0.12
    num_radial: int = 8
    radial_hidden: int = 32
    score_hidden: int = 128
    use_colors: bool = True
    query_points: tuple = DEFAULT_QUERY_POINTS
    # diffusion
    sigma_trans: float = 0.03
    sigma_rot: float = 0.6
    sigma_min: float = 0.03
    sigma_max: float = 1.0
    # sampler and post-processing
    num_samples: int = 20
    num_steps: int = 30
    langevin_noise: float = 0.3  # fraction of the DDPM-like fresh noise added per step (0 = DDIM)
    init_tilt: float = 0.15  # rad, tilt noise of the initial poses around the principal frame
    # post-processing: the paper drops the 2 lowest/highest energies and averages the other 16
    # (trim=2, keep_best=None); our energy ranks samples well, so by default the 6 lowest-energy
    # samples are averaged (measured on held-out sim scenes: yaw RMSE 31 -> 10 deg, docs/benchmarks.md)
    trim: int = 0
    keep_best: int | None = 6
    require_down: bool = False
    symmetry_order: int = 4
    tip_offset: tuple = (0.0, 0.0, 0.0)
    seed: int = 0
    extra: dict = field(default_factory=dict)  # free-form notes (training data, steps), saved with the model

    def __post_init__(self) -> None:
        self.query_points = tuple(tuple(float(c) for c in q) for q in self.query_points)
        self.tip_offset = tuple(float(c) for c in self.tip_offset)
        if any(len(q) != 3 for q in self.query_points) or not self.query_points:
            raise ValueError("DiffEDFConfig.query_points: expected a non-empty list of (x, y, z) points in metres.")
        if len(self.tip_offset) != 3:
            raise ValueError("DiffEDFConfig.tip_offset: expected (x, y, z) in metres.")
        for name in ("num_nodes", "k_neighbors", "k_query", "num_samples", "num_steps", "num_layers"):
            if getattr(self, name) < 1:
                raise ValueError(f"DiffEDFConfig.{name}: must be >= 1, got {getattr(self, name)}.")
        if not 0 < self.sigma_min < self.sigma_max:
            raise ValueError(f"DiffEDFConfig: need 0 < sigma_min < sigma_max, got {self.sigma_min}, {self.sigma_max}.")
        if self.num_samples - 2 * self.trim < 1 and self.trim:
            raise ValueError(f"DiffEDFConfig.trim={self.trim} would drop all {self.num_samples} samples.")
