"""The paper's Algorithm 1 from LeRobot's env config: point clouds -> estimated reference frame."""

import gymnasium as gym
import numpy as np
import pytest

from lerobot_equicontact import geometry as geo

pytest.importorskip("mujoco")


def _reference_error(env):
    obs, info = env.reset(seed=5, options={"preset": "tilted_30"})
    est = geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64))
    err = geo.se3_inverse(info["platform_pose"]) @ est
    return np.linalg.norm(err[:3, 3]), np.degrees(np.linalg.norm(geo.so3_log(err[:3, :3])))


def test_env_config_builds_point_cloud_providers():
    from lerobot_equicontact.envs.configs import EquiContactPegInHoleEnvConfig

    cfg = EquiContactPegInHoleEnvConfig(variant="floating", cameras=[], reference="registration")
    env = gym.make(cfg.gym_id, **cfg.gym_kwargs)
    try:
        dp, dr = _reference_error(env)
        assert dp < 3e-3 and dr < 2.0
    finally:
        env.close()


def test_diffedf_reference_loads_a_checkpoint_by_path(tmp_path):
    pytest.importorskip("e3nn")
    import torch

    from lerobot_equicontact.envs import PegInHoleEnv
    from lerobot_equicontact.reference.diffedf import DiffEDFConfig, DiffEDFModel, DiffEDFReference

    tiny = dict(hidden_irreps="4x0e+2x1o+1x2e", field_irreps="4x0e+2x1o+1x2e", num_nodes=48, k_neighbors=8,
                k_query=8, radial_hidden=16, score_hidden=32, num_samples=6, num_steps=4, trim=1)
    torch.manual_seed(0)
    DiffEDFReference(DiffEDFModel(DiffEDFConfig(**tiny)).eval()).save_pretrained(tmp_path / "edf")
    env = PegInHoleEnv(variant="floating", cameras=(), reference=f"diffedf:{tmp_path / 'edf'}")
    try:
        assert isinstance(env.reference_provider, DiffEDFReference)
        obs, _ = env.reset(seed=0)  # an untrained estimator: only that it runs and gives a valid pose
        geo.check_pose(geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64)), atol=1e-3)
    finally:
        env.close()
    with pytest.raises(ValueError, match="diffedf:<checkpoint>"):
        PegInHoleEnv(variant="floating", cameras=(), reference="diffedf")
