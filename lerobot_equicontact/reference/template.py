"""The platform-with-hole template: surface samples in the reference (hole) frame, and synthetic scenes.

Reference frame convention (shared with the simulator): the origin is the centre of the square hole
opening on the platform's top surface, **z points into the hole** (into the board), x/y run along
the hole's edges. The board occupies ``|x|, |y| <= board_size/2``, ``0 <= z <= thickness``; the hole
is ``|x|, |y| < hole_size/2``, ``0 <= z <= hole_depth``. A blue tape square surrounds the hole on
the top face.

:func:`sample_template` gives points, **outward** surface normals (pointing out of the solid, i.e.
toward a camera that can see the face) and colours. :func:`synthetic_scene` poses the template,
keeps the faces visible from a few cameras, adds depth noise and occlusion, like the simulator's
external depth cameras would, so providers can be tested before/without the MuJoCo env.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.reference import platform as _board  # the simulator's peg and board

BOARD_GRAY = (0.78, 0.78, 0.78)
TAPE_BLUE = (0.10, 0.30, 0.85)
WALL_GRAY = (0.55, 0.55, 0.55)


@dataclass(frozen=True)
class PlatformGeometry:
    """Dimensions in metres; defaults are the simulator's board (:mod:`lerobot_equicontact.reference.platform`:
    180x180x40 mm, a 26 mm square hole 30 mm deep, for the default 1 mm clearance; the 2 mm chamfer
    is ignored). The EquiContact/robosuite hole would be ``PlatformGeometry(0.15, 0.03, 0.03, 0.03)``.
    """

    board_size: float = 2 * _board.BOARD_HALF
    thickness: float = _board.BOARD_THICKNESS
    hole_size: float = _board.PEG_SIDE + 0.001
    hole_depth: float = _board.HOLE_DEPTH
    tape_gap: float = _board.TAPE_INNER_HALF - (_board.PEG_SIDE + 0.001) / 2  # hole edge -> inner tape edge
    tape_width: float = _board.TAPE_WIDTH

    def __post_init__(self) -> None:
        if not 0 < self.hole_size < self.board_size:
            raise ValueError(f"PlatformGeometry: need 0 < hole_size < board_size, got {self.hole_size}, {self.board_size}.")
        if not 0 < self.hole_depth <= self.thickness:
            raise ValueError(f"PlatformGeometry: need 0 < hole_depth <= thickness, got {self.hole_depth}, {self.thickness}.")


def _faces(geom: PlatformGeometry, include_underside: bool) -> list[tuple[str, float, callable]]:
    """(name, area, sampler(n, rng) -> (points, normals)) for each face of the board."""
    L, T, h, d = geom.board_size / 2, geom.thickness, geom.hole_size / 2, geom.hole_depth

    def top(n, rng):
        # rejection-sample the square annulus |x|,|y| <= L minus |x|,|y| < h
        out = np.zeros((0, 2))
        while len(out) < n:
            xy = rng.uniform(-L, L, size=(2 * n + 16, 2))
            out = np.concatenate([out, xy[np.max(np.abs(xy), 1) >= h]])
        xy = out[:n]
        return np.c_[xy, np.zeros(n)], np.tile([0.0, 0.0, -1.0], (n, 1))

    def side(axis, sign):
        def f(n, rng):
            u = rng.uniform(-L, L, n)
            z = rng.uniform(0, T, n)
            p = np.zeros((n, 3))
            p[:, axis], p[:, 1 - axis], p[:, 2] = sign * L, u, z
            nrm = np.zeros((n, 3))
            nrm[:, axis] = sign
            return p, nrm
        return f

    def wall(axis, sign):
        def f(n, rng):
            u = rng.uniform(-h, h, n)
            z = rng.uniform(0, d, n)
            p = np.zeros((n, 3))
            p[:, axis], p[:, 1 - axis], p[:, 2] = sign * h, u, z
            nrm = np.zeros((n, 3))
            nrm[:, axis] = -sign  # the wall at +h faces the hole centre
            return p, nrm
        return f

    def underside(n, rng):
        xy = rng.uniform(-L, L, size=(n, 2))
        return np.c_[xy, np.full(n, T)], np.tile([0.0, 0.0, 1.0], (n, 1))

    def bottom(n, rng):
        xy = rng.uniform(-h, h, size=(n, 2))
        return np.c_[xy, np.full(n, d)], np.tile([0.0, 0.0, -1.0], (n, 1))

    faces = [("top", 4 * (L * L - h * h), top)]
    faces += [(f"side{a}{s:+d}", 2 * L * T, side(a, s)) for a in (0, 1) for s in (1, -1)]
    faces += [(f"wall{a}{s:+d}", 2 * h * d, wall(a, s)) for a in (0, 1) for s in (1, -1)]
    if d < T:
        faces.append(("hole_bottom", 4 * h * h, bottom))
    if include_underside:
        faces.append(("underside", 4 * L * L, underside))
    return faces


def _colors(points: np.ndarray, geom: PlatformGeometry) -> np.ndarray:
    c = np.empty_like(points)
    c[:] = WALL_GRAY
    on_top = np.abs(points[:, 2]) < 1e-9
    r = np.max(np.abs(points[:, :2]), 1)
    inner = geom.hole_size / 2 + geom.tape_gap
    tape = on_top & (r >= inner) & (r <= inner + geom.tape_width)
    c[on_top] = BOARD_GRAY
    c[tape] = TAPE_BLUE
    return c


def sample_template(
    n_points: int = 4000, geom: PlatformGeometry | None = None, seed: int = 0, include_underside: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Area-uniform samples of the board's surfaces: top face, sides, hole walls and bottom, and
    (``include_underside``) the face opposite the top, visible when the board is held up (``x90``).

    Returns ``(points (n,3), outward normals (n,3), colours (n,3))`` in the reference frame.
    """
    geom = geom or PlatformGeometry()
    rng = np.random.default_rng(seed)
    faces = _faces(geom, include_underside)
    areas = np.array([a for _, a, _ in faces])
    counts = rng.multinomial(n_points, areas / areas.sum())
    pts, nrm = [], []
    for (_, _, sampler), k in zip(faces, counts):
        if k:
            p, n = sampler(int(k), rng)
            pts.append(p)
            nrm.append(n)
    points, normals = np.concatenate(pts), np.concatenate(nrm)
    return points, normals, _colors(points, geom)


def default_cameras(pose: np.ndarray) -> np.ndarray:
    """Two camera centres above and in front of the platform origin (world frame), like the env's."""
    p = np.asarray(pose)[:3, 3]
    return p + np.array([[0.45, 0.35, 0.55], [0.45, -0.35, 0.55]])


def synthetic_scene(
    pose: np.ndarray,
    n_points: int = 2000,
    seed: int = 0,
    geom: PlatformGeometry | None = None,
    cameras: np.ndarray | None = None,
    noise_std: float = 0.0005,
    occlusion: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """A segmented platform cloud as external depth cameras would see it.

    The template is posed at ``pose`` (the world pose of the reference frame); points on faces
    whose outward normal faces none of the ``cameras`` (world positions ``(C, 3)``, default
    :func:`default_cameras`) are dropped; Gaussian noise of ``noise_std`` metres is added along
    the viewing ray; with ``occlusion > 0`` the points beyond a random plane cutting off that
    fraction of the board's extent are removed. Returns ``(points (n,3), colors (n,3))``.
    """
    geo.check_pose(np.asarray(pose, float), "pose")
    pose = np.asarray(pose, float)
    rng = np.random.default_rng(seed)
    pts, nrm, col = sample_template(4 * n_points, geom, seed=int(rng.integers(2**31)))
    R = pose[:3, :3]
    world = geo.transform_points(pose, pts)
    wn = nrm @ R.T
    cams = default_cameras(pose) if cameras is None else np.asarray(cameras, float).reshape(-1, 3)
    to_cam = cams[None, :, :] - world[:, None, :]  # (n, C, 3)
    visible = np.einsum("nci,ni->nc", to_cam, wn) > 1e-9
    keep = visible.any(1)
    if occlusion > 0:
        direction = rng.normal(size=3)
        direction -= direction @ R[:, 2] * R[:, 2]  # cut across the board, not through its thickness
        direction /= np.linalg.norm(direction)
        s = (world - pose[:3, 3]) @ direction
        keep &= s < np.quantile(s, 1.0 - occlusion)
    idx = np.flatnonzero(keep)
    if len(idx) > n_points:
        idx = rng.choice(idx, n_points, replace=False)
    world, col = world[idx], col[idx]
    ray = cams[0] - world
    ray /= np.linalg.norm(ray, axis=1, keepdims=True)
    world = world + rng.normal(scale=noise_std, size=(len(world), 1)) * ray
    return world, col


def random_platform_pose(rng: np.random.Generator, kind: str = "flat", tilt_deg: float = 30.0) -> np.ndarray:
    """A random world pose of the reference frame for synthetic scenes.

    ``"flat"``: board on a table (z into the hole = world -z), random yaw, position in a
    20x20 cm box around (0.5, 0, 0.03); ``"tilted"``: additionally tilted by ``tilt_deg`` about a
    random horizontal axis; ``"any"``: uniformly random rotation.
    """
    yaw = rng.uniform(-np.pi, np.pi)
    R = geo.rot_z(yaw) @ geo.rot_x(np.pi)
    if kind == "tilted":
        a = rng.uniform(0, 2 * np.pi)
        axis = np.array([np.cos(a), np.sin(a), 0.0])
        R = geo.so3_exp(axis * np.deg2rad(tilt_deg)) @ R
    elif kind == "any":
        R = geo.quat_to_matrix(rng.normal(size=4))
    elif kind != "flat":
        raise ValueError(f"random_platform_pose: kind must be 'flat', 'tilted' or 'any', got {kind!r}.")
    p = np.array([0.5, 0.0, 0.03]) + np.r_[rng.uniform(-0.1, 0.1, 2), 0.0]
    return geo.make_pose(R, p)
