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

# Query keypoints of the peg model, in the peg's grasp frame (origin at the centre of the tip face,
# ``z`` along the peg towards the tip, so the peg occupies ``-PEG_LENGTH <= z <= 0``): the tip
# centre, points on the axis and on the side faces' centre lines along the peg.
PEG_QUERY_POINTS: tuple[tuple[float, float, float], ...] = (
    (0.0, 0.0, 0.0), (0.0, 0.0, -0.03), (0.0, 0.0, -0.06),
    (0.0125, 0.0, -0.015), (0.0, 0.0125, -0.015), (-0.0125, 0.0, -0.015), (0.0, -0.0125, -0.015),
    (0.0125, 0.0, -0.05), (0.0, 0.0125, -0.05), (-0.0125, 0.0, -0.05), (0.0, -0.0125, -0.05),
)
#: metres from the centroid of the peg's visible points to its tip face (measured in the pick_place
#: scene, perf/scripted_grasps.py: 55 mm standing on the board, 36 mm held between the fingers; the sampler's 30 mm initial
#: spread covers the difference)
PEG_TIP_FROM_CENTROID = 0.045
#: the objects a Diff-EDF model can be trained for (``train-edf --object``)
OBJECTS = ("platform", "peg")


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
    # the initial frame's z axis: the cloud's smallest-variance axis ("normal", a board) or its
    # largest ("long", a peg), and the reference origin's offset from the centroid in that frame
    init_axis: str = "normal"
    init_offset: tuple = (0.0, 0.0, 0.0)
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
        self.init_offset = tuple(float(c) for c in self.init_offset)
        if self.init_axis not in ("normal", "long"):
            raise ValueError(f"DiffEDFConfig.init_axis: expected 'normal' or 'long', got {self.init_axis!r}.")
        if len(self.init_offset) != 3:
            raise ValueError("DiffEDFConfig.init_offset: expected (x, y, z) in metres.")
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


def object_config(obj: str, **overrides) -> DiffEDFConfig:
    """The config of a fresh model for ``obj`` (:data:`OBJECTS`): the platform's defaults, or the
    peg's query points with the initial frame along the peg's long axis, its origin
    ``PEG_TIP_FROM_CENTROID`` towards the tip from the visible cloud's centroid."""
    if obj == "platform":
        return DiffEDFConfig(**overrides)
    if obj == "peg":
        kw = dict(query_points=PEG_QUERY_POINTS, init_axis="long", init_offset=(0.0, 0.0, PEG_TIP_FROM_CENTROID))
        return DiffEDFConfig(**{**kw, **overrides})
    raise ValueError(f"object: expected one of {', '.join(OBJECTS)}, got {obj!r}.")

