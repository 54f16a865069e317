"""A point-cloud provider plugged into the env anchors the episode on the estimated frame."""

import numpy as np
import pytest

from lerobot_equicontact import geometry as geo

pytest.importorskip("mujoco")


@pytest.mark.parametrize("preset", ["flat_ood", "tilted_30"])
def test_registration_provider_sets_the_reference_pose(preset):
    from lerobot_equicontact.envs import PegInHoleEnv
    from lerobot_equicontact.reference import RegistrationReference

    env = PegInHoleEnv(variant="floating", cameras=(), reference=RegistrationReference())
    try:
        obs, info = env.reset(seed=3, options={"preset": preset})
        estimated = geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64))
        truth = info["platform_pose"]
        err = geo.se3_inverse(truth) @ estimated
        assert np.linalg.norm(err[:3, 3]) < 3e-3, err[:3, 3]
        assert np.degrees(np.linalg.norm(geo.so3_log(err[:3, :3]))) < 2.0
    finally:
        env.close()
