"""``lighting``: with ``"wrist"`` the world-fixed light is off and the headlight (at the rendering
camera) carries the light, so the wrist images of the same task-relative start differ less between
platform poses than under the world-fixed light; bad values are one clear error."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")


def _wrist_images(env, seed, preset):
    obs, _ = env.reset(seed=seed, options={"preset": preset})
    return np.stack([v.astype(float) for v in obs["pixels"].values()])


def test_wrist_light_moves_with_the_cameras_and_makes_the_images_closer_to_equivariant():
    from lerobot_equicontact.envs import EquiContactEnv
    from lerobot_equicontact.envs.scene import WRIST_HEADLIGHT_DIFFUSE

    diffs = {}
    for lighting in ("world", "wrist"):
        env = EquiContactEnv(embodiment="floating", image_size=32, lighting=lighting, render_mode=None)
        try:
            if lighting == "wrist":
                assert not env.model.light_active.any()
                np.testing.assert_allclose(env.model.vis.headlight.diffuse, WRIST_HEADLIGHT_DIFFUSE)
            else:
                assert env.model.light_active.all()
            flat = _wrist_images(env, 1000, "flat_ood")
            diffs[lighting] = np.abs(_wrist_images(env, 1000, "x135") - flat).mean()
        finally:
            env.close()
    # measured at 64x64 (perf/wrist_image_equivariance.py): 58.7 -> 34.8 of 255
    assert diffs["wrist"] < 0.8 * diffs["world"], diffs


def test_bad_lighting_is_one_clear_error():
    from lerobot_equicontact.envs import EquiContactEnv
    from lerobot_equicontact.envs.configs import EquiContactEnvConfig
    from lerobot_equicontact.errors import UserError

    with pytest.raises(UserError, match="lighting: unknown 'ring'; choose one of 'world', 'wrist'"):
        EquiContactEnv(cameras=(), lighting="ring")
    with pytest.raises(UserError, match="--env.lighting: unknown 'ring'"):
        EquiContactEnvConfig(lighting="ring")
    assert EquiContactEnvConfig(lighting="wrist").gym_kwargs["lighting"] == "wrist"
