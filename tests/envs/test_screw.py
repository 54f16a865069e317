"""The ``screw`` task: registration, the Gymnasium API, the thread model (advance per turn = pitch,
the thread start stops an unturned peg, misalignment cross-threads), the scripted expert with
collect's DART noise, equivariance of env + GAC under a platform move, ``collect -> convert``."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import math  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.control import GainMode, gains_for  # noqa: E402
from lerobot_equicontact.envs import PRESETS, EquiContactEnv  # noqa: E402
from lerobot_equicontact.envs.tasks import get_task_class, task_names  # noqa: E402
from lerobot_equicontact.envs.tasks.screw import (  # noqa: E402
    PITCH,
    SUCCESS_DEPTH,
    SUCCESS_TURNS,
    THREAD_FRICTION_TORQUE,
    THREAD_START,
    ScrewTask,
)

# Paper, appendix "Text Prompts" > "Screwing Task": 3 of the 16 prompts are published.
PAPER_SCREWING = [
    "A yellow cylindrical peg rotating inside a round light-gray hole with blue tape border.",
    "yellow plastic dowel aligning with a round light-gray socket, blue tape square.",
    "A yellow peg being aligned and screwed into a light-gray target with blue markings.",
]
ALIGNED_START = geo.make_pose(np.eye(3), np.array([0.0, 0.0, -0.02]))


@pytest.fixture(scope="module")
def env():
    e = EquiContactEnv(task="screw", embodiment="floating", cameras=(), render_mode=None, max_episode_steps=300)
    yield e
    e.close()


def _act(env, pose_in_hole, mode):
    return np.concatenate([geo.pose_to_pos_rot6d(env.platform_pose @ pose_in_hole), gains_for(mode)]).astype(np.float32)


def _press_onto_thread_start(env, R=np.eye(3), steps=75):
    """Straight down the bore with INSERTION gains, 3 mm past the thread start (~4.5 N)."""
    info = None
    for k in range(steps):
        z = min(-0.02 + 0.02 * k / 30, THREAD_START + 0.003)
        _, _, term, trunc, info = env.step(_act(env, geo.make_pose(R, np.array([0.0, 0.0, z])), GainMode.INSERTION))
        assert not (term or trunc)
    return info


def test_the_task_is_registered_with_its_prompts_and_the_15_column_action():
    from lerobot_equicontact.envs.configs import EquiContactEnvConfig
    from lerobot_equicontact.prompts import PROMPT_SETS

    assert "screw" in task_names() and get_task_class("screw") is ScrewTask
    assert list(ScrewTask.prompts()) == list(PROMPT_SETS["screw"]) == PAPER_SCREWING
    cfg = EquiContactEnvConfig(task="screw", embodiment="floating", cameras=[])
    assert cfg.features["action"].shape == (15,)


def test_check_env(env):
    from gymnasium.utils.env_checker import check_env

    # check_env's first step samples the action space unseeded, and about 1 % of uniform rot6d
    # samples are (near) degenerate, which the env rejects: seed it so the test is deterministic
    env.action_space.seed(0)
    check_env(env, skip_render_check=True)
    assert env.task_description == ScrewTask.prompts()[0]


def test_advance_per_turn_is_the_pitch_and_the_wrist_sees_the_thread_torque(env):
    env.reset(seed=0, options={"start_pose": ALIGNED_START})
    task = env.task_impl
    _press_onto_thread_start(env)
    assert task.engaged and not task.cross_threaded
    depth0, turns0, adv0, yaw0 = env.tip_in_platform()[0], task.turns(), task.advance(), task.yaw()
    assert abs(depth0 - THREAD_START) < 3e-4
    torques = []
    for k in range(1, 66):  # 90 deg at 80 deg/s (less than SUCCESS_TURNS) then a hold, LOW gains, the axial target following the thread
        yaw = yaw0 + math.radians(80.0) * min(k, 34) / 30
        z = THREAD_START + PITCH * (yaw - yaw0) / (2 * math.pi) + 0.001
        obs, _, term, trunc, info = env.step(_act(env, geo.make_pose(geo.rot_z(yaw), np.array([0.0, 0.0, z])), GainMode.LOW))
        if k == 10:  # the tool turning steadily: measure the tip's travel per turn from here
            depth10, turns10 = env.tip_in_platform()[0], task.turns()
        if 10 <= k <= 30:
            torques.append(float(obs["wrench"][5]))
        assert not trunc
    d_turns = task.turns() - turns0
    assert 0.2 < d_turns < SUCCESS_TURNS
    # the tip's axial travel and the thread's own follow the pitch: the constraints' load-dependent
    # violation stays below 0.06 mm (about 1 % of the pitch)
    assert abs((env.tip_in_platform()[0] - depth10) - PITCH * (task.turns() - turns10)) < 6e-5
    assert abs((task.advance() - adv0) - PITCH * d_turns) < 6e-5
    assert abs((task.yaw() - yaw0) - 2 * math.pi * d_turns) < math.radians(1.0)  # the peg turned with the thread
    # turning forward (+z), the thread's friction torque acts backwards on the tool
    assert abs(np.median(torques) + THREAD_FRICTION_TORQUE) < 0.3 * THREAD_FRICTION_TORQUE


def test_an_unturned_peg_rests_on_the_thread_start_and_a_tilted_one_cross_threads(env):
    # aligned, pushed hard but not turned: the thread locks, the tip stays at the thread start
    env.reset(seed=0, options={"start_pose": ALIGNED_START})
    _press_onto_thread_start(env, steps=90)
    assert env.task_impl.engaged and abs(env.tip_in_platform()[0] - THREAD_START) < 3e-4
    # tilted 6 deg (beyond the tolerance), pressed and turned: cross-threaded, seized, reported so
    R = geo.rot_x(math.radians(6.0))
    env.reset(seed=0, options={"start_pose": geo.make_pose(R, np.array([0.0, 0.0, -0.02]))})
    task = env.task_impl
    _press_onto_thread_start(env, R)
    assert not task.engaged and task.at_thread_start()
    depth = env.tip_in_platform()[0]
    assert depth < THREAD_START  # its lowest point rests on the thread start
    info = None
    for k in range(1, 60):
        yaw = math.radians(90.0) * k / 30
        obs, _, term, trunc, info = env.step(_act(env, geo.make_pose(geo.rot_z(yaw) @ R, np.array([0.0, 0.0, THREAD_START + 0.003])),
                                                  GainMode.INSERTION))
        if term or trunc:
            break
    assert task.cross_threaded and not task.engaged and not info["is_success"]
    # seized for good: the episode ends at once (terminated, not truncated), saying why
    assert term and not trunc and info["failure_reason"] == "cross_threaded" and task.truncation_reason() == "cross_threaded"
    assert abs(env.tip_in_platform()[0] - depth) < 5e-4  # seized: no advance


def _expert_episode(env, seed, preset="flat_in_dist"):
    from lerobot_equicontact.datasets.collect import DEFAULT_EXECUTION_NOISE
    from lerobot_equicontact.envs.execution_noise import ExecutionNoise

    expert = env.task_impl.make_expert(env, seed=seed)
    noise = ExecutionNoise(*DEFAULT_EXECUTION_NOISE)
    obs, info = env.reset(seed=seed, options={"preset": preset})
    expert.reset(seed=seed)
    noise.reset(seed=seed)
    modes = []
    while True:
        a = expert.act(obs)
        modes.append(next(m for m in GainMode if np.allclose(gains_for(m), a[9:])))
        obs, _, term, trunc, info = env.step(noise.perturb(a))
        if term or trunc:
            return info, modes


@pytest.mark.parametrize("seed", [1, 2])
def test_the_expert_screws_in_with_the_papers_gain_sequence(env, seed):
    info, modes = _expert_episode(env, seed)
    assert info["is_success"] and info["failure_reason"] is None
    assert info["thread_engaged"] and info["thread_turns"] >= SUCCESS_TURNS
    # screwed in: the thread advanced by its pitch per turn, and the tip went below the thread start
    # by most of that (it locks up to ~0.5 mm above the start: START_REACH and the allowed tilt)
    assert info["thread_advance"] >= 0.97 * SUCCESS_TURNS * PITCH
    assert info["tip_depth"] >= SUCCESS_DEPTH - 6e-4
    # high-gain alignment -> contact (fine search) -> insertion (lock the thread) -> low gains (rotation)
    order = [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]
    assert order == [GainMode.HIGH, GainMode.CONTACT, GainMode.INSERTION, GainMode.LOW]


def test_the_pre_wind_jitter_moves_the_thread_lock_and_the_expert_still_screws_in(env):
    from lerobot_equicontact.envs.screw_expert import YAW_END, ScriptedScrewExpert

    assert ScriptedScrewExpert(env, seed=3)._prewind == -YAW_END  # the default: no jitter
    jittered = [ScriptedScrewExpert(env, seed=s, prewind_jitter_deg=20.0)._prewind for s in range(6)]
    assert all(-YAW_END < y <= -YAW_END + math.radians(20.0) for y in jittered) and len(set(jittered)) == 6
    obs, _ = env.reset(seed=3, options={"preset": "flat_in_dist"})
    expert = ScriptedScrewExpert(env, seed=3, prewind_jitter_deg=20.0)
    expert.reset(seed=3)
    locked_at = None
    for _ in range(300):
        obs, _, term, trunc, info = env.step(expert.act(obs))
        if locked_at is None and env.task_impl.engaged:
            locked_at = env.task_impl.yaw()
        if term or trunc:
            break
    assert info["is_success"] and abs(locked_at - expert._prewind) < math.radians(3.0)


def test_a_timed_out_episode_names_why():
    env = EquiContactEnv(task="screw", embodiment="floating", cameras=(), render_mode=None, max_episode_steps=30)
    env.reset(seed=0, options={"start_pose": ALIGNED_START})
    for _ in range(30):
        _, _, term, trunc, info = env.step(_act(env, ALIGNED_START, GainMode.HIGH))
    assert trunc and info["failure_reason"] == "not_engaged"
    # pressed onto the board beside the hole with HIGH gains, 8 cm deep: ~80 N, held. Past the
    # sustained-force limit success is impossible: the episode terminates there, before the limit
    env.reset(seed=0, options={"start_pose": geo.make_pose(np.eye(3), np.array([0.03, 0.0, -0.01]))})
    for k in range(30):
        _, reward, term, trunc, info = env.step(_act(env, geo.make_pose(np.eye(3), np.array([0.03, 0.0, min(0.08, -0.01 + 0.1 * k / 30)])),
                                                     GainMode.HIGH))
        if term or trunc:
            break
    assert term and not trunc and k < 29 and reward == 0.0
    assert info["failure_reason"] == "over_force" and info["peak_sustained_wrist_force"] > 50.0
    env.close()


def test_env_and_gac_are_equivariant_under_a_platform_move():
    """As tests/envs/test_env_equivariance.py for insertion (floating tool): env A at the training
    pose runs the expert (align, contact, insertion, thread lock, rotation); env B at ``g_l P``
    receives A's actions moved by ``g_l``; the hole-frame trajectories and thread states agree."""
    P = PRESETS["flat_in_dist"].platform_pose
    g_l = PRESETS["tilted_30"].platform_pose @ geo.se3_inverse(P)
    start = geo.make_pose(geo.euler_xyz_to_matrix(np.deg2rad([3.0, -2.0, 4.0])), np.array([0.004, -0.003, -0.035]))
    env_a = EquiContactEnv(task="screw", embodiment="floating", cameras=(), render_mode=None)
    env_b = EquiContactEnv(task="screw", embodiment="floating", cameras=(), render_mode=None)
    obs_a, _ = env_a.reset(seed=0, options={"platform_pose": P, "start_pose": start})
    env_b.reset(seed=0, options={"platform_pose": g_l @ P, "start_pose": start})
    expert = env_a.task_impl.make_expert(env_a, seed=0)
    worst_p = worst_r = worst_turn = 0.0
    while True:
        a = expert.act(obs_a).astype(np.float64)
        b = np.concatenate([geo.pose_to_pos_rot6d(g_l @ geo.pos_rot6d_to_pose(a[:9])), a[9:]])
        obs_a, _, term_a, trunc_a, info_a = env_a.step(a)
        _, _, term_b, trunc_b, info_b = env_b.step(b)
        ra, rb = env_a.ee_pose_in_platform(), env_b.ee_pose_in_platform()
        worst_p = max(worst_p, float(np.linalg.norm(ra[:3, 3] - rb[:3, 3])))
        worst_r = max(worst_r, float(np.linalg.norm(geo.so3_log(ra[:3, :3].T @ rb[:3, :3]))))
        worst_turn = max(worst_turn, abs(info_a["thread_turns"] - info_b["thread_turns"]))
        assert info_a["thread_engaged"] == info_b["thread_engaged"]
        if term_a or trunc_a or term_b or trunc_b:
            break
    assert info_a["is_success"] and info_b["is_success"]
    assert worst_p < 1e-5 and worst_r < 1e-4 and worst_turn < 1e-4
    env_a.close()
    env_b.close()
