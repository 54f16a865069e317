"""Reference providers on the simulator's own depth clouds (external cameras, segmented platform)."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from lerobot_equicontact.geometry.alignment import rotation_angle
from lerobot_equicontact.reference import SceneObservation
from lerobot_equicontact.reference.registration import RegistrationReference

pytest.importorskip("mujoco")


@pytest.fixture(scope="module")
def env():
    from lerobot_equicontact.envs import PegInHoleEnv

    e = PegInHoleEnv(variant="floating", cameras=())
    yield e
    e.close()


@pytest.mark.parametrize("preset", ["flat_in_dist", "flat_ood", "tilted_30", "y45", "x90", "x135"])
def test_registration_recovers_the_simulated_platform_pose(env, preset):
    _, info = env.reset(seed=0, options={"preset": preset})
    true = info["platform_pose"]
    pts, col = env.point_cloud(segment=True)
    # nominal: the true frame turned by 30 deg about its hole axis (the yaw prior is only approximate)
    c, s = np.cos(0.5), np.sin(0.5)
    nominal = true @ np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1]])
    est = RegistrationReference().estimate(SceneObservation(points=pts, colors=col, nominal_pose=nominal))
    assert np.linalg.norm(est.pose[:3, 3] - true[:3, 3]) < 2e-3
    assert np.rad2deg(rotation_angle(est.pose[:3, :3], true[:3, :3])) < 1.0
