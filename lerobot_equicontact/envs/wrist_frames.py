"""Wrist-camera frames labelled with the true reference frame: training data for the wrist localizer.

:func:`render_wrist_frames` places the insert task's tool at random poses around the hole of a
randomized platform (the Diff-EDF scenes' "flat", "tilted" and "any" kinds,
:func:`lerobot_equicontact.reference.scenes.random_scene_pose`) and renders both wrist cameras.
The label of each frame is the reference frame in the end-effector frame, ``[p, rot6d](g^-1 g_ref)``
(9), which only a simulator knows. No expert runs: a frame costs one reset (about 25 ms at 64x64).

View poses (hole frame, ``z`` into the hole): a share :data:`IN_HOLE_FRACTION` with the peg tip
aligned inside the hole (what the cameras see during insertion), a share
:data:`NEAR_CONTACT_FRACTION` just above the surface within a few millimetres of the opening (where
the insertion needs the estimate most: with those frames uniformly rare, a first localizer was
biased by 1.2 mm there and the peg sat on the rim), the rest above the opening, heights
:data:`VIEW_HEIGHT_RANGE`, lateral offsets up to :data:`VIEW_LATERAL` and tilts up to
:data:`VIEW_ROTATION_DEG` per axis: wider than the env's start randomization (15 mm, 8 deg) so that
the frames also cover a policy that strays on its way down.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import geometry as geo
from ..datasets.schema import WRIST_CAMERAS
from ..errors import UserError
from ..reference.platform import HOLE_DEPTH
from ..reference.scenes import random_scene_pose

VIEW_HEIGHT_RANGE = (0.001, 0.07)  # m above the opening
VIEW_LATERAL = 0.025  # m, uniform per axis
VIEW_ROTATION_DEG = 10.0  # deg, uniform per extrinsic xyz Euler angle
IN_HOLE_FRACTION = 0.2
IN_HOLE_LATERAL = 0.0003  # m: inside the 1 mm clearance
IN_HOLE_ROTATION_DEG = 0.4
IN_HOLE_DEPTH = (0.0, 0.6 * HOLE_DEPTH)
NEAR_CONTACT_FRACTION = 0.3
NEAR_CONTACT_HEIGHT = (0.0003, 0.004)
NEAR_CONTACT_LATERAL = 0.004
NEAR_CONTACT_ROTATION_DEG = 3.0
SCENE_KINDS = ("flat", "tilted", "any")


@dataclass
class WristFrames:
    """``images``: ``(N, n_cameras, H, W, 3)`` uint8; ``labels``: ``(N, 9)`` float32 ``[p, rot6d](g^-1 g_ref)``;
    ``views``: ``(N, 4, 4)`` the tool poses in the reference (hole) frame that were rendered."""

    images: np.ndarray
    labels: np.ndarray
    views: np.ndarray
    cameras: tuple[str, ...]


def sample_view_pose(rng: np.random.Generator) -> np.ndarray:
    """A tool pose in the hole frame (see the module docstring)."""
    u = rng.uniform()
    if u < IN_HOLE_FRACTION:
        xy = rng.uniform(-IN_HOLE_LATERAL, IN_HOLE_LATERAL, 2)
        ang = np.deg2rad(rng.uniform(-IN_HOLE_ROTATION_DEG, IN_HOLE_ROTATION_DEG, 3))
        z = rng.uniform(*IN_HOLE_DEPTH)
    elif u < IN_HOLE_FRACTION + NEAR_CONTACT_FRACTION:
        xy = rng.uniform(-NEAR_CONTACT_LATERAL, NEAR_CONTACT_LATERAL, 2)
        ang = np.deg2rad(rng.uniform(-NEAR_CONTACT_ROTATION_DEG, NEAR_CONTACT_ROTATION_DEG, 3))
        z = -rng.uniform(*NEAR_CONTACT_HEIGHT)
    else:
        xy = rng.uniform(-VIEW_LATERAL, VIEW_LATERAL, 2)
        ang = np.deg2rad(rng.uniform(-VIEW_ROTATION_DEG, VIEW_ROTATION_DEG, 3))
        z = -rng.uniform(*VIEW_HEIGHT_RANGE)
    return geo.make_pose(geo.euler_xyz_to_matrix(ang), np.array([xy[0], xy[1], z]))


def render_wrist_frames(n: int, *, image_size: int = 64, seed: int = 0, kinds: tuple[str, ...] = SCENE_KINDS,
                        cameras: tuple[str, ...] = WRIST_CAMERAS, progress: bool = False,
                        platform_poses: list[np.ndarray] | None = None,
                        view_sampler: Callable[[np.random.Generator], np.ndarray] = sample_view_pose) -> WristFrames:
    """``n`` labelled frames of the floating gripper's wrist cameras (see the module docstring).

    ``platform_poses``: render around these platform poses (cycled) instead of random ``kinds``
    scenes, e.g. the env's presets to measure the localizer where the policy is evaluated.
    ``view_sampler``: draws the tool pose in the hole frame (default :func:`sample_view_pose`)."""
    if n < 1:
        raise UserError(f"frames: expected at least 1 frame, got {n}.")
    from .core import EquiContactEnv

    rng = np.random.default_rng(seed)
    env = EquiContactEnv(embodiment="floating", image_size=image_size, cameras=tuple(cameras), render_mode=None,
                         task="insert")
    images = np.zeros((n, len(cameras), image_size, image_size, 3), np.uint8)
    labels = np.zeros((n, 9), np.float32)
    views = np.zeros((n, 4, 4))
    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=n, desc="wrist frames", unit="frame")
    try:
        i = 0
        while i < n:
            if platform_poses is None:
                platform = random_scene_pose(rng, kinds[i % len(kinds)])
            else:
                platform = np.asarray(platform_poses[i % len(platform_poses)], dtype=np.float64)
            view = view_sampler(rng)
            try:
                obs, _ = env.reset(seed=int(rng.integers(2**31)), options={"platform_pose": platform, "start_pose": view})
            except (UserError, ValueError):
                continue  # unreachable or intersecting the board: draw another
            g = geo.pos_rot6d_to_pose(obs["agent_pos"].astype(np.float64))
            g_ref = env.task_impl.reference_target()
            labels[i] = geo.pose_to_pos_rot6d(geo.se3_inverse(g) @ g_ref)
            views[i] = view
            for k, cam in enumerate(cameras):
                images[i, k] = obs["pixels"][cam]
            i += 1
            if bar is not None:
                bar.update(1)
    finally:
        env.close()
        if bar is not None:
            bar.close()
    return WristFrames(images=images, labels=labels, views=views, cameras=tuple(cameras))
