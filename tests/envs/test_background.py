"""``randomize_background``: a random table colour per episode, from a generator of its own seeded by
the episode's seed, so the task instance (start pose, task state, every observation but the pixels)
is that of the same seed without it; the same seed gives the same colour; the images differ only
where the table is seen. ``platform_surface``: with the wrist light, the wrist images of the same
task-relative start are the same on every platform pose. Bad values are one clear error."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")


def _state(obs):
    return {k: np.asarray(v) for k, v in obs.items() if k != "pixels"}


def test_the_table_colour_is_drawn_per_episode_and_leaves_the_task_instance_alone():
    from lerobot_equicontact.envs import EquiContactEnv

    rand = EquiContactEnv(embodiment="floating", task="wipe", image_size=32, lighting="wrist", randomize_background=True)
    fixed = EquiContactEnv(embodiment="floating", task="wipe", image_size=32, lighting="wrist")
    try:
        default = fixed.model.geom_rgba[fixed._table_geom].copy()
        colours = []
        for seed in (3, 4, 3):
            obs_r, _ = rand.reset(seed=seed, options={"preset": "flat_ood"})
            obs_f, _ = fixed.reset(seed=seed, options={"preset": "flat_ood"})
            colours.append(rand.model.geom_rgba[rand._table_geom, :3].copy())
            for k, v in _state(obs_f).items():  # the same task instance
                np.testing.assert_array_equal(_state(obs_r)[k], v, err_msg=k)
            np.testing.assert_array_equal(rand.task_impl.reference_target(), fixed.task_impl.reference_target())
            # the pixels differ (the table around the board), but not everywhere (the tool, the board)
            differ = np.any(np.stack(list(obs_r["pixels"].values())) != np.stack(list(obs_f["pixels"].values())), axis=-1)
            assert 0.02 < differ.mean() < 0.9, differ.mean()
            # the expert's rollout stays identical too (the colour is visual only)
            expert = fixed.task_impl.make_expert(fixed, seed=seed)
            expert.reset(seed=seed)
            for _ in range(5):
                action = expert.act(obs_f)
                obs_f, obs_r = fixed.step(action)[0], rand.step(action)[0]
                for k, v in _state(obs_f).items():
                    np.testing.assert_array_equal(_state(obs_r)[k], v, err_msg=k)
        np.testing.assert_array_equal(colours[0], colours[2])  # same seed, same colour
        assert np.abs(colours[0] - colours[1]).max() > 1e-3
        np.testing.assert_array_equal(fixed.model.geom_rgba[fixed._table_geom], default)  # off: never touched
    finally:
        rand.close()
        fixed.close()


def test_the_platform_surface_makes_the_wrist_images_the_same_on_every_pose():
    from lerobot_equicontact.envs import EquiContactEnv

    diffs = {}
    for surface in (False, True):
        env = EquiContactEnv(embodiment="floating", task="wipe", image_size=32, lighting="wrist",
                             platform_surface=surface, render_mode=None)
        try:
            assert ("platform_surface" in [env.model.body(i).name for i in range(env.model.nbody)]) == surface
            imgs = {}
            for preset in ("flat_ood", "x90", "x135"):
                obs, _ = env.reset(seed=1000, options={"preset": preset})
                imgs[preset] = np.stack([v.astype(float) for v in obs["pixels"].values()])
            diffs[surface] = max(np.abs(imgs[p] - imgs["flat_ood"]).mean() for p in ("x90", "x135"))
            # the board's segmented point cloud (the reference providers' input) leaves the plate out
            points, _ = env.point_cloud()
            local = (points - env.platform_pose[:3, 3]) @ env.platform_pose[:3, :3]
            assert np.abs(local[:, :2]).max() < 0.1, np.abs(local[:, :2]).max()
        finally:
            env.close()
    # measured at 64x64 (perf/wrist_image_equivariance.py --task wipe --tool-light): 33-37 -> 0.0 of 255
    assert diffs[False] > 10 and diffs[True] < 1, diffs


def test_bad_randomize_background_is_one_clear_error():
    from lerobot_equicontact.envs import EquiContactEnv
    from lerobot_equicontact.envs.configs import EquiContactEnvConfig
    from lerobot_equicontact.errors import UserError

    with pytest.raises(UserError, match="randomize_background: expected True or False, got 'yes'"):
        EquiContactEnv(cameras=(), randomize_background="yes")
    with pytest.raises(UserError, match="--env.randomize_background: expected true or false"):
        EquiContactEnvConfig(randomize_background="yes")
    assert EquiContactEnvConfig(randomize_background=True).gym_kwargs["randomize_background"] is True
    with pytest.raises(UserError, match="platform_surface: expected True or False, got 1"):
        EquiContactEnv(cameras=(), platform_surface=1)
    with pytest.raises(UserError, match="--env.platform_surface: expected true or false"):
        EquiContactEnvConfig(platform_surface="no")
    assert EquiContactEnvConfig(platform_surface=True).gym_kwargs["platform_surface"] is True
