"""Scenes with known reference frames for training and benchmarking the point-cloud providers.

:func:`simulated_scenes` renders the MuJoCo peg-in-hole env's two external depth cameras
(:meth:`EquiContactEnv.point_cloud`, segmented platform) for randomized platform poses, like the
paper's Diff-EDF data: "10 samples of the flat platform and 10 samples of the tilted platform, both
translationally and rotationally randomized". :func:`synthetic_scenes` does the same from the
analytic template (:mod:`.template`) without MuJoCo. :func:`simulated_peg_scenes` renders the
``pick_place`` scene's free peg instead (segmented peg, its grasp frame), standing on the pick board
and held between the fingers, for a peg Diff-EDF.
"""

from __future__ import annotations

import numpy as np

from lerobot_equicontact import geometry as geo

from .diffedf.training import TrainingScene
from .template import synthetic_scene

FLAT_CENTER = (0.5, 0.0, 0.04)  # the env's flat_in_dist preset position
TILTED_CENTER = (0.5, 0.05, 0.12)  # the env's tilted_30 preset position
ANY_CENTER = (0.5, 0.1, 0.25)  # held up in front of the cameras (cf. the y45/x90/x135 presets)


def random_scene_pose(rng: np.random.Generator, kind: str, translation: float = 0.08,
                      tilt_deg: tuple[float, float] = (15.0, 35.0)) -> np.ndarray:
    """A randomized platform (hole-frame) pose in the simulator's workspace.

    ``"flat"``: the flat board (``R = Rz(yaw) Rx(pi)``, yaw uniform) moved by up to ``translation``
    in x/y around :data:`FLAT_CENTER`; ``"tilted"``: additionally tilted by an angle in
    ``tilt_deg`` about a random horizontal axis, around :data:`TILTED_CENTER`; ``"any"``: a
    uniformly random rotation around :data:`ANY_CENTER` (the board held up, seen from any side).
    """
    yaw = rng.uniform(-np.pi, np.pi)
    R = geo.rot_z(yaw) @ geo.rot_x(np.pi)
    if kind == "flat":
        center = FLAT_CENTER
    elif kind == "tilted":
        a = rng.uniform(0, 2 * np.pi)
        R = geo.so3_exp(np.array([np.cos(a), np.sin(a), 0.0]) * np.deg2rad(rng.uniform(*tilt_deg))) @ R
        center = TILTED_CENTER
    elif kind == "any":
        R = geo.quat_to_matrix(rng.normal(size=4))
        center = ANY_CENTER
    else:
        raise ValueError(f"kind: expected 'flat', 'tilted' or 'any', got {kind!r}.")
    p = np.asarray(center) + np.r_[rng.uniform(-translation, translation, 2), 0.0]
    return geo.make_pose(R, p)


def scene_kinds(num_scenes: int, num_any: int = 0) -> list[str]:
    """Half flat, half tilted (flat first), as the paper's 10 + 10, then ``num_any`` random-rotation scenes."""
    if num_scenes < 0 or num_any < 0:
        raise ValueError(f"scene counts must be >= 0, got num_scenes={num_scenes}, num_any={num_any}.")
    n_flat = (num_scenes + 1) // 2
    return ["flat"] * n_flat + ["tilted"] * (num_scenes - n_flat) + ["any"] * num_any


def simulated_scenes(num_scenes: int = 20, seed: int = 0, poses: list[np.ndarray] | None = None,
                     progress: bool = False, image_size: int = 128, num_any: int = 0) -> list[TrainingScene]:
    """Render segmented platform clouds from the env's external cameras for random (or given) poses.

    Random poses: :func:`scene_kinds` (``num_scenes`` flat/tilted + ``num_any`` any-rotation).
    """
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from lerobot_equicontact.envs import EquiContactEnv

    rng = np.random.default_rng(seed)
    if poses is None:
        poses = [random_scene_pose(rng, k) for k in scene_kinds(num_scenes, num_any)]
    env = EquiContactEnv(embodiment="floating", cameras=())
    scenes = []
    try:
        it = poses
        if progress:
            from tqdm import tqdm

            it = tqdm(poses, desc="render scenes", unit="scene")
        for i, pose in enumerate(it):
            _, info = env.reset(seed=seed + i, options={"platform_pose": pose})
            pts, col = env.point_cloud(segment=True, size=image_size)
            scenes.append(TrainingScene(points=pts, colors=col, pose=np.asarray(info["platform_pose"])))
    finally:
        env.close()
    return scenes


def synthetic_scenes(num_scenes: int = 20, seed: int = 0, occlusion: float = 0.1, num_any: int = 0) -> list[TrainingScene]:
    """Template-rendered scenes (no MuJoCo) for the same randomized poses."""
    rng = np.random.default_rng(seed)
    out = []
    for i, kind in enumerate(scene_kinds(num_scenes, num_any)):
        pose = random_scene_pose(rng, kind)
        pts, col = synthetic_scene(pose, n_points=2500, seed=seed + i, occlusion=occlusion * (i % 2))
        out.append(TrainingScene(points=pts, colors=col, pose=pose))
    return out


def simulated_peg_scenes(num_scenes: int = 20, seed: int = 0, progress: bool = False,
                         image_size: int = 128) -> list[TrainingScene]:
    """Segmented peg clouds from the ``pick_place`` scene's external cameras, with the peg's grasp
    frame (``PickTask.peg_pose``): the first half standing where the task places it (random
    position and yaw on the pick board), the second half held, lifted by the scripted expert at
    the moment the task switches to placing (the fingers hide its upper part), as the pipeline
    estimates it before picking and after the grasp.
    """
    import os

    os.environ.setdefault("MUJOCO_GL", "egl")
    from lerobot_equicontact.envs import EquiContactEnv

    env = EquiContactEnv(task="pick_place", embodiment="floating", cameras=())
    task = env.task_impl
    scenes = []
    n_standing = (num_scenes + 1) // 2
    it = range(num_scenes)
    if progress:
        from tqdm import tqdm

        it = tqdm(it, desc="render peg scenes", unit="scene")
    try:
        for i in it:
            obs, _ = env.reset(seed=seed + i)
            if i >= n_standing:
                expert = task.make_expert(env, seed=seed + i)
                expert.reset(seed + i)
                for _ in range(env.max_episode_steps):
                    if task.stage != "pick":
                        break
                    obs, *_ = env.step(expert.act(obs))
                else:  # pragma: no cover - the expert picks > 95 % of the time
                    continue
            pts, col = env.point_cloud(body=task.object_body("peg"), size=image_size)
            scenes.append(TrainingScene(points=pts, colors=col, pose=task.peg_pose()))
    finally:
        env.close()
    return scenes
