"""Task scenarios: platform (hole-frame) poses in the world and start-pose randomization.

A platform pose is the world pose of the hole frame (``z`` into the hole). The flat board lying
on the table has ``R = rot_x(pi)`` (hole axis pointing down). Every preset is the flat board
rotated by ``R_board`` about the hole centre and placed at ``position``::

    platform_pose = make_pose(R_board @ rot_x(pi), position)

The names follow the paper's scenarios (Fig. "extreme transformations"): ``x90`` is the board
turned 90 deg about the world x axis (hole axis horizontal), ``x135`` beyond vertical (the peg
goes in upward), ``y45`` 45 deg about y, ``tilted_30`` 30 deg about x, ``flat_ood`` translated and
yawed out of the training distribution. Positions are chosen inside the Panda's workspace.

Start poses are expressed in the hole frame (see :func:`sample_start_pose`), so moving the
platform moves the whole task.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import geometry as geo

R_FLAT = geo.rot_x(math.pi)


@dataclass(frozen=True)
class Preset:
    name: str
    position: tuple[float, float, float]
    board_rotation_xyz_deg: tuple[float, float, float]  # extrinsic xyz Euler angles of the board
    description: str

    @property
    def platform_pose(self) -> np.ndarray:
        R_board = geo.euler_xyz_to_matrix(np.deg2rad(np.asarray(self.board_rotation_xyz_deg, dtype=np.float64)))
        return geo.make_pose(R_board @ R_FLAT, np.asarray(self.position, dtype=np.float64))


PRESETS: dict[str, Preset] = {
    p.name: p
    for p in (
        Preset("flat_in_dist", (0.5, 0.0, 0.04), (0.0, 0.0, 0.0), "training pose: flat board on the table"),
        Preset("flat_ood", (0.42, 0.2, 0.04), (0.0, 0.0, 35.0), "flat, translated 8/20 cm and yawed 35 deg"),
        Preset("tilted_30", (0.5, 0.05, 0.12), (30.0, 0.0, 0.0), "board tilted 30 deg about world x"),
        Preset("y45", (0.5, 0.0, 0.25), (0.0, -45.0, 0.0), "board rotated 45 deg about world y (faces the robot)"),
        Preset("x90", (0.45, 0.3, 0.3), (90.0, 0.0, 0.0), "board vertical, hole axis along world +y"),
        Preset("x135", (0.45, 0.3, 0.45), (135.0, 0.0, 0.0), "board upside-down at 135 deg, the peg enters upward"),
    )
}

#: Start randomization, hole frame: height above the opening, lateral offset, tilt per axis.
START_HEIGHT_RANGE = (0.03, 0.06)  # m above the surface (z = -height)
START_LATERAL = 0.015  # m, uniform per axis x, y
START_ROTATION_DEG = 8.0  # deg, uniform per extrinsic xyz Euler angle


def sample_start_pose(rng: np.random.Generator) -> np.ndarray:
    """A random end-effector start pose in the hole frame (aligned = identity rotation)."""
    h = rng.uniform(*START_HEIGHT_RANGE)
    xy = rng.uniform(-START_LATERAL, START_LATERAL, 2)
    ang = np.deg2rad(rng.uniform(-START_ROTATION_DEG, START_ROTATION_DEG, 3))
    return geo.make_pose(geo.euler_xyz_to_matrix(ang), np.array([xy[0], xy[1], -h]))


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniform rotation on SO(3) (normalised Gaussian quaternion)."""
    q = rng.normal(size=4)
    return geo.quat_to_matrix(q / np.linalg.norm(q))


def sample_platform_pose(
    rng: np.random.Generator,
    center: tuple[float, float, float] = (0.5, 0.0, 0.25),
    half_extent: tuple[float, float, float] = (0.1, 0.2, 0.15),
) -> np.ndarray:
    """A random platform pose: uniform rotation, position uniform in a box. Reachability by the
    arm is checked by the env (it re-samples, see ``PegInHoleEnv.reset(options={"preset": "random"})``)."""
    p = np.asarray(center) + rng.uniform(-1, 1, 3) * np.asarray(half_extent)
    return geo.make_pose(random_rotation(rng), p)
