"""The pick variant (``EquiContactEnv(task="pick")``): free peg, actuated fingers, gripper command,
scripted pick expert, LeRobot config; and the arm links colliding with the table and board."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.control import GainMode, gains_for  # noqa: E402
from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402
from lerobot_equicontact.envs.tasks import pick as pk  # noqa: E402
from lerobot_equicontact.envs.pick_expert import ScriptedPickExpert  # noqa: E402


@pytest.fixture(scope="module")
def env():
    e = EquiContactEnv(embodiment="floating", cameras=(), task="pick")
    yield e
    e.close()


def run_pick(env, seed, options=None, on_step=None):
    obs, info = env.reset(seed=seed, options=options)
    expert = ScriptedPickExpert(env)
    for _ in range(env.max_episode_steps):
        obs, _, term, trunc, info = env.step(expert.act(obs))
        if on_step is not None:
            on_step(env, expert, obs, info)
        if term or trunc:
            break
    return info


def test_pick_expert_succeeds_on_20_seeds(env):
    results = [run_pick(env, seed) for seed in range(20)]
    ok = sum(r["is_success"] for r in results)
    assert ok >= 19, [r["failure_reason"] for r in results]
    for r in results:
        if r["is_success"]:
            assert r["peg_in_hand"] and r["peg_height"] >= pk.LIFT_HEIGHT
            # the fingers stopped on the peg faces (25 mm), not closed on air
            assert abs(r["gripper_opening"] - 0.025) < 1e-3


@pytest.mark.slow
def test_pick_expert_succeeds_on_the_arm():
    e = EquiContactEnv(embodiment="arm", cameras=(), task="pick")
    try:
        assert sum(run_pick(e, seed)["is_success"] for seed in range(3)) == 3
    finally:
        e.close()


def test_gripper_holds_peg_while_lifted_and_drops_it_when_opened(env, monkeypatch):
    """The peg is held by friction only: it stays put in the hand while lifted (sub-mm slip) and
    falls back onto the board when the gripper opens."""
    rel, lifted = [], []

    def record(env, expert, obs, info):
        if expert.phase == "lift" and info["peg_in_hand"]:
            with geo.checks_disabled():
                rel.append((geo.se3_inverse(env.ee_pose()) @ env.task_impl.peg_pose())[:3, 3])

    info = run_pick(env, 3, on_step=record)
    assert info["is_success"] and len(rel) > 20
    rel = np.array(rel)
    assert np.linalg.norm(rel - rel[0], axis=1).max() < 0.002  # < 2 mm of slip while lifting
    # the same episode with a success height out of reach, so that it goes on after the lift:
    # hold the lifted pose a little longer, then open the gripper: the peg must fall
    monkeypatch.setattr(pk, "LIFT_HEIGHT", 10.0)

    def lift_then_open(env, expert, obs, info):
        if expert.phase == "lift" and info["peg_height"] >= 0.05 and info["peg_in_hand"]:
            lifted.append(info["commanded_pose"])

    obs, info = env.reset(seed=3)
    expert = ScriptedPickExpert(env)
    for _ in range(env.max_episode_steps):
        obs, _, term, trunc, info = env.step(expert.act(obs))
        lift_then_open(env, expert, obs, info)
        assert not (term or trunc)
        if lifted:
            break
    assert lifted and info["peg_height"] >= 0.05 and info["peg_in_hand"]
    hold = np.concatenate([geo.pose_to_pos_rot6d(lifted[0]), gains_for(GainMode.HIGH), [1.0]])
    for k in range(45):
        if k == 15:
            assert info["peg_height"] >= 0.045 and info["peg_in_hand"]  # still held up (no slip)
            hold[-1] = 0.0
        _, _, term, trunc, info = env.step(hold)
        assert not (term or trunc)
    assert info["peg_height"] < 0.01 and not info["peg_in_hand"]


def test_bad_gripper_values_raise(env):
    obs, _ = env.reset(seed=0)
    a = np.concatenate([obs["agent_pos"], gains_for(GainMode.HIGH), [0.0]])
    assert env.action_space.shape == (16,) and env.action_space.contains(a.astype(np.float32))
    for bad, match in ((np.nan, "gripper command"), (1.5, r"outside \[0, 1\]"), (-0.1, r"outside \[0, 1\]"), (np.inf, "NaN or Inf")):
        with pytest.raises(ValueError, match=match):
            env.step(np.append(a[:15], bad))
    with pytest.raises(ValueError, match=r"expected shape \(16,\).*gripper"):
        env.step(a[:15])
    env.step(a)  # a valid action still works after the rejected ones
    clip = EquiContactEnv(embodiment="floating", cameras=(), task="pick", clip_actions=True)
    try:
        obs, _ = clip.reset(seed=0)
        clip.step(np.append(a[:15], 1.7))
        assert clip.task_impl.gripper_command == 1.0
        with pytest.raises(ValueError, match="gripper"):
            clip.step(np.append(a[:15], np.nan))  # NaN still raises with clipping
    finally:
        clip.close()
    with pytest.raises(ValueError, match="task"):
        EquiContactEnv(embodiment="floating", cameras=(), task="place")


def test_check_env_passes_for_pick():
    from gymnasium.utils.env_checker import check_env

    e = EquiContactEnv(embodiment="floating", task="pick", cameras=("wrist_left",), image_size=32, render_size=48, max_episode_steps=5)
    try:
        # check_env's first step samples the action space unseeded, and about 1 % of uniform rot6d
        # samples are (near) degenerate, which the env rejects: seed it so the test is deterministic
        e.action_space.seed(0)
        check_env(e, skip_render_check=False)
        obs, _ = e.reset(seed=1)
        assert obs["gripper"].shape == (1,) and obs["gripper"][0] == pytest.approx(0.025 + 2 * pk.FINGER_OPEN)
    finally:
        e.close()


def test_reference_pose_is_the_peg_grasp_frame(env):
    obs, info = env.reset(seed=5)
    with geo.checks_disabled():
        ref = geo.pos_rot6d_to_pose(obs["reference_pose"].astype(np.float64))
    np.testing.assert_allclose(ref, info["peg_pose"], atol=1e-3)  # the peg settled < 1 mm since placement
    # upright on the board, near the hole, z into the board like the hole frame
    with geo.checks_disabled():
        local = geo.se3_inverse(info["platform_pose"]) @ info["peg_pose"]
    assert local[2, 2] > 0.999 and abs(local[2, 3]) < 1e-3
    assert pk.PEG_RADIUS_RANGE[0] - 1e-3 < np.hypot(*local[:2, 3]) < pk.PEG_RADIUS_RANGE[1] + 1e-3
    noisy = EquiContactEnv(embodiment="floating", cameras=(), task="pick", reference="noisy", reference_noise=(0.01, 5.0))
    try:
        obs, info = noisy.reset(seed=5)
        p = obs["reference_pose"][:3]
        err = np.abs(p - info["peg_pose"][:3, 3])
        assert 0 < err.max() <= 0.01 + 1e-3
    finally:
        noisy.close()


def test_moving_the_platform_moves_the_peg(env):
    """Same seed, two platform poses (flat, and translated + yawed): the peg stands at the same
    spot of the board and the pick runs the same in the platform frame."""

    def local_traj(preset):
        traj = []

        def rec(env, expert, obs, info):
            with geo.checks_disabled():
                traj.append((geo.se3_inverse(info["platform_pose"]) @ info["peg_pose"])[:3, 3])

        obs, info = env.reset(seed=11, options={"preset": preset})
        with geo.checks_disabled():
            start = geo.se3_inverse(info["platform_pose"]) @ info["peg_pose"]
        final = run_pick(env, 11, options={"preset": preset}, on_step=rec)
        return start, np.array(traj), final

    s0, t0, f0 = local_traj("flat_in_dist")
    s1, t1, f1 = local_traj("flat_ood")
    np.testing.assert_allclose(s0, s1, atol=1e-9)
    assert not np.allclose(f0["peg_pose"][:3, 3], f1["peg_pose"][:3, 3], atol=0.05)  # really moved in the world
    assert f0["is_success"] and f1["is_success"] and len(t0) == len(t1)
    assert np.abs(t0 - t1).max() < 1e-4


def test_envconfig_pick_features_and_gym_make():
    from lerobot.envs.utils import env_to_policy_features

    from lerobot_equicontact.envs.configs import GYM_ID, EquiContactEnvConfig

    cfg = EquiContactEnvConfig(task="pick", embodiment="floating", cameras=[], episode_length=2)
    assert cfg.gym_id == GYM_ID
    feats = env_to_policy_features(cfg)
    assert feats["action"].shape == (16,) and feats["observation.gripper"].shape == (1,)
    assert EquiContactEnvConfig().features["action"].shape == (15,)  # insert unchanged
    assert EquiContactEnvConfig(task="pick", action_type="pose").features["action"].shape == (10,)
    vec = cfg.create_envs(n_envs=1)["equicontact_pih"][0]
    try:
        obs, _ = vec.reset(seed=0)
        assert obs["gripper"].shape == (1, 1)
        a = np.concatenate([obs["agent_pos"][0], [1000.0] * 6, [1.0]])[None]
        vec.step(a)
    finally:
        vec.close()
    with pytest.raises(ValueError, match="task"):
        EquiContactEnvConfig(task="place")
    assert EquiContactEnvConfig(task="pick", policy_frame="ee").features["action"].shape == (13,)
    with pytest.raises(ValueError, match="policy_frame"):
        EquiContactEnvConfig(task="pick", policy_frame="world_wrench")


def test_arm_links_collide_with_table_and_board():
    """The Panda's link capsules collide with the table and the board (not with each other)."""
    import mujoco

    e = EquiContactEnv(embodiment="arm", cameras=())
    try:
        e.reset(seed=0)
        m, d = e.model, e.data
        link_geoms = {g for g in range(m.ngeom) if m.body(m.geom_bodyid[g]).name.startswith("link")}
        table, board = m.geom("table").id, m.geom("hole_bottom").id
        platform = m.body("platform").id

        def link_contacts():
            mujoco.mj_forward(m, d)
            out = set()
            for c in d.contact[: d.ncon]:
                pair = {int(c.geom1), int(c.geom2)}
                if pair & link_geoms:
                    other = (pair - link_geoms) or {-1}
                    out |= {"table" if o == table else "board" if m.geom_bodyid[o] == platform else "other" for o in other}
            return out

        assert link_contacts() == set()  # nothing touches at the start pose
        d.qpos[:7] = [0.0, 1.2, 0.0, -2.5, 0.0, 1.0, 0.0]  # folded down near the base: links 5-7 in the table
        assert link_contacts() == {"table"}
        d.qpos[:7] = [0.0, 1.2, 0.0, -1.5, 0.0, 1.0, 0.0]  # reaching down onto the board at (0.5, 0, 0.04)
        assert "board" in link_contacts()
    finally:
        e.close()


@pytest.mark.slow
def test_collect_task_pick_writes_a_dataset_with_the_gripper_command(tmp_path):
    """``lerobot-equicontact collect --task pick`` -> a loadable world-frame LeRobotDataset with a
    16-column action whose last column is ``gripper.cmd`` (open, then closed); the EE converter
    passes that column through unchanged (EE action 13)."""
    import pandas as pd
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_equicontact.cli.main import main
    from lerobot_equicontact.datasets import schema
    from lerobot_equicontact.prompts import PIH_PICK_PROMPTS
    from lerobot_equicontact.teleop.action_keys import GRIPPER_KEY

    root = tmp_path / "pick_world"
    assert main(["collect", "--task", "pick", "--output-repo-id", "local/pick_world", "--root", str(root),
                 "--episodes", "1", "--embodiment", "floating", "--image-size", "32", "--seed", "2"]) == 0
    ds = LeRobotDataset("local/pick_world", root=root)
    feats = ds.meta.features
    assert tuple(feats[schema.ACTION]["shape"]) == (16,) and feats[schema.ACTION]["names"][-1] == GRIPPER_KEY
    item = ds[len(ds) - 1]
    assert item[schema.ACTION].shape == (16,) and item["task"] in PIH_PICK_PROMPTS
    df = pd.concat([pd.read_parquet(p) for p in sorted((root / "data").glob("*/*.parquet"))])
    grip = np.stack(df[schema.ACTION].values)[:, -1]
    assert grip[0] == 0.0 and grip[-1] == 1.0 and set(np.unique(grip)) == {0.0, 1.0}

    out = tmp_path / "pick_ee"
    assert main(["convert", "--repo-id", "local/pick_world", "--root", str(root), "--output-repo-id", "local/pick_ee",
                 "--output-root", str(out)]) == 0
    ee = LeRobotDataset("local/pick_ee", root=out)
    assert tuple(ee.meta.features[schema.ACTION]["shape"]) == (13,)
    assert ee.meta.features[schema.ACTION]["names"][-1] == GRIPPER_KEY
    df_ee = pd.concat([pd.read_parquet(p) for p in sorted((out / "data").glob("*/*.parquet"))])
    np.testing.assert_array_equal(np.stack(df_ee[schema.ACTION].values)[:, -1], grip)
