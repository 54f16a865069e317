"""Small synthetic world-frame datasets (no simulator needed) for tests and benchmarks.

Each episode is a smooth random approach of the end-effector towards a reference frame, with
commanded poses slightly ahead of the measured ones, piecewise-constant gain modes and noise
images. ``g_left`` left-multiplies *every* world pose (states, actions, references), which is how
the left-invariance of the conversion is tested.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .. import geometry as geo
from ..control.gains import GAIN_MODES
from ..prompts import prompt_for_episode
from . import schema
from .record import WorldDatasetWriter


def synthetic_episode(num_frames: int, rng: np.random.Generator, g_left: np.ndarray | None = None) -> dict[str, np.ndarray]:
    """World-frame arrays of one episode: ``state`` (T, 9), ``wrench`` (T, 6), ``reference_pose``
    (T, 9), ``action`` (T, 15)."""
    g_ref = geo.make_pose(geo.rot_x(np.pi) @ geo.rotvec_to_matrix(rng.normal(size=3) * 0.3), rng.normal(size=3) * 0.2)
    start = g_ref @ geo.make_pose(geo.rotvec_to_matrix(rng.normal(size=3) * 0.2), np.array([0, 0, -0.1]) + rng.normal(size=3) * 0.03)
    xi = geo.se3_log(geo.se3_inverse(start) @ g_ref)
    s = np.linspace(0.0, 1.0, num_frames)[:, None]
    g = start @ geo.se3_exp(s * xi)
    g_d = g @ geo.se3_exp(np.concatenate([rng.normal(size=(num_frames, 3)) * 2e-3, rng.normal(size=(num_frames, 3)) * 2e-2], -1))
    modes = list(GAIN_MODES.values())
    gains = np.stack([modes[min(int(3 * t / max(num_frames, 1)), 3)] for t in range(num_frames)])
    if g_left is not None:
        g, g_d, g_ref = g_left @ g, g_left @ g_d, g_left @ g_ref
    g_ref = np.broadcast_to(g_ref, g.shape)
    return {
        "state": geo.pose_to_pos_rot6d(g),
        "wrench": rng.normal(size=(num_frames, 6)),
        "reference_pose": geo.pose_to_pos_rot6d(g_ref),
        "action": np.concatenate([geo.pose_to_pos_rot6d(g_d), gains], -1),
    }


def write_synthetic_world_dataset(
    repo_id: str,
    root: str | Path,
    num_episodes: int = 3,
    num_frames: int = 20,
    image_size: int = 32,
    seed: int = 0,
    g_left: Any = None,
    cameras: tuple[str, ...] = schema.WRIST_CAMERAS,
    use_videos: bool = True,
) -> Path:
    """Write a world-frame dataset of ``num_episodes`` synthetic episodes; return its root."""
    rng = np.random.default_rng(seed)
    img_rng = np.random.default_rng(seed + 1)
    writer = WorldDatasetWriter(repo_id, root, cameras=cameras, image_size=image_size, use_videos=use_videos)
    for ep in range(num_episodes):
        data = synthetic_episode(num_frames, rng, None if g_left is None else np.asarray(g_left))
        task = prompt_for_episode(ep)
        for t in range(num_frames):
            images = {c: img_rng.integers(0, 256, (image_size, image_size, 3), dtype=np.uint8) for c in cameras}
            writer.add_frame(data["state"][t], data["wrench"][t], data["reference_pose"][t], data["action"][t], images, task)
        writer.save_episode()
    writer.finalize()
    return Path(root)
