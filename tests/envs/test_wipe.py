"""The ``wipe`` task: registration, the Gymnasium API, the erase band (no erasing below or above it,
erasing inside it), the scripted expert with collect's DART noise, equivariance of env + GAC under
a platform move, ``collect -> convert``."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

pytest.importorskip("mujoco")

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.control import GainMode, gains_for  # noqa: E402
from lerobot_equicontact.envs import PRESETS, EquiContactEnv  # noqa: E402
from lerobot_equicontact.envs.tasks import get_task_class, task_names  # noqa: E402
from lerobot_equicontact.envs.tasks.wipe import (  # noqa: E402
    ERASE_FORCE_MAX,
    ERASE_FORCE_MIN,
    SUCCESS_FRACTION,
    WipeTask,
)
from lerobot_equicontact.errors import UserError  # noqa: E402

# Paper, appendix "Text Prompts" > "Surface Wiping Task": 4 of the 16 prompts are published.
PAPER_WIPING = [
    "A black metallic robotic gripper wiping black markings with a yellow eraser.",
    "robotic gripper grasping a yellow eraser moving on top of the black markings.",
    "a black robot gripper holding a yellow eraser moving over black lines.",
    "black markings being erased by a yellow eraser held by a robot gripper.",
]
#: a straight line along the board's x axis (3 vertices: two collinear strokes)
LINE = np.array([[-0.04, 0.0], [0.0, 0.0], [0.04, 0.0]])
START = geo.make_pose(np.eye(3), np.array([-0.06, 0.0, -0.01]))


@pytest.fixture(scope="module")
def env():
    e = EquiContactEnv(task="wipe", embodiment="floating", cameras=(), render_mode=None, max_episode_steps=300)
    yield e
    e.close()


def _act(env, xyz, mode):
    return np.concatenate([geo.pose_to_pos_rot6d(env.platform_pose @ geo.make_pose(np.eye(3), np.asarray(xyz))),
                           gains_for(mode)]).astype(np.float32)


def _pass_over_the_line(env, push, mode):
    """Press ``push`` below the surface at x = -6 cm, then slide to x = +6 cm at 4 cm/s; returns the
    pad normal forces (N) over the line (|x| <= 4 cm). Every step's reward is the erased fraction."""
    env.reset(seed=0, options={"start_pose": START, "marker_line": LINE})
    forces = []
    for k in range(30):  # press
        env.step(_act(env, [-0.06, 0.0, min(-0.01 + 0.03 * k / 30, push)], mode))
    for k in range(90):
        x = -0.06 + 0.04 * k / 30
        _, reward, term, trunc, info = env.step(_act(env, [x, 0.0, push], mode))
        assert reward == pytest.approx(info["erased_fraction"])
        if abs(env.ee_pose_in_platform()[0, 3]) <= 0.04:
            forces.append(info["pad_normal_force"])
        if term or trunc:
            break
    return np.array(forces), info


def test_the_task_is_registered_with_its_prompts_and_observation():
    from lerobot_equicontact.envs.configs import EquiContactEnvConfig
    from lerobot_equicontact.prompts import PROMPT_SETS

    assert "wipe" in task_names() and get_task_class("wipe") is WipeTask
    assert list(WipeTask.prompts()) == list(PROMPT_SETS["wipe"]) == PAPER_WIPING
    cfg = EquiContactEnvConfig(task="wipe", embodiment="floating", cameras=[])
    assert cfg.features["action"].shape == (15,) and cfg.features_map["erased_fraction"] == "observation.erased_fraction"


def test_check_env(env):
    from gymnasium.utils.env_checker import check_env

    # check_env's first step samples the action space unseeded, and about 1 % of uniform rot6d
    # samples are (near) degenerate, which the env rejects: seed it so the test is deterministic
    env.action_space.seed(0)
    check_env(env, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert obs["erased_fraction"].shape == (1,) and obs["erased_fraction"][0] == 0.0
    assert info["marker_line"].shape == (3, 2) and np.abs(info["marker_line"]).max() <= 0.05
    with pytest.raises(UserError, match=r"options\['marker_line'\]: expected 3 finite \(x, y\) vertices"):
        env.reset(seed=0, options={"marker_line": [[0.0, 0.0]]})


def test_no_erasing_below_the_force_band(env):
    forces, info = _pass_over_the_line(env, 0.0015, GainMode.CONTACT)  # 300 N/m x 1.5 mm: ~0.5 N
    assert len(forces) > 30 and forces.max() > 0.2 and forces.max() < ERASE_FORCE_MIN  # touching, lightly
    assert info["erased_fraction"] == 0.0


def test_erasing_inside_the_force_band(env):
    forces, info = _pass_over_the_line(env, 0.02, GainMode.CONTACT)  # ~6 N
    inside = (forces >= ERASE_FORCE_MIN) & (forces <= ERASE_FORCE_MAX)
    assert inside.mean() > 0.8
    assert info["erased_fraction"] >= SUCCESS_FRACTION
    # erased segments are invisible (alpha 0), the others still black
    task = env.task_impl
    assert np.all((env.model.geom_rgba[task.segment_geoms, 3] == 0.0) == task.erased)


def test_no_erasing_above_the_force_band(env):
    forces, info = _pass_over_the_line(env, 0.025, GainMode.HIGH)  # 1000 N/m x 25 mm: ~25 N
    assert len(forces) > 30 and np.median(forces) > ERASE_FORCE_MAX
    assert info["erased_fraction"] < 0.2  # only where the force dipped into the band


def test_pressing_too_hard_fails_with_over_force():
    env = EquiContactEnv(task="wipe", embodiment="floating", cameras=(), render_mode=None, max_episode_steps=40)
    env.reset(seed=0, options={"start_pose": START, "marker_line": LINE})
    for k in range(40):  # HIGH gains 4 cm below the surface beside the line: ~40 N
        _, _, term, trunc, info = env.step(_act(env, [-0.06, 0.0, min(-0.01 + 0.05 * k / 30, 0.04)], GainMode.HIGH))
        if term or trunc:
            break
    # past the force limit success is impossible: terminated at once, not at the time limit
    assert term and not trunc and k < 39
    assert info["failure_reason"] == "over_force" and info["peak_normal_force"] > 30.0
    env.close()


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
            return obs, info, modes


@pytest.mark.parametrize("seed", [1, 2])
def test_the_expert_wipes_the_line_with_the_papers_gain_sequence(env, seed):
    obs, info, modes = _expert_episode(env, seed)
    assert info["is_success"] and info["failure_reason"] is None
    assert obs["erased_fraction"][0] >= SUCCESS_FRACTION and info["peak_normal_force"] < ERASE_FORCE_MAX
    order = [m for i, m in enumerate(modes) if i == 0 or modes[i - 1] != m]
    assert order == [GainMode.HIGH, GainMode.CONTACT]  # high-gain alignment, surface-contact mode while wiping


@pytest.mark.parametrize("start_x", [-0.06, 0.06])
def test_the_expert_starts_at_the_lines_end_nearer_the_tool(env, start_x):
    """The line's vertex order is arbitrary (invisible in the images): the expert touches down before
    whichever end is nearer the tool, the same for the line given in either order."""
    from lerobot_equicontact.envs.wipe_expert import LEAD

    start = geo.make_pose(np.eye(3), np.array([start_x, 0.0, -0.01]))
    touchdowns = []
    for line in (LINE, LINE[::-1]):
        obs, _ = env.reset(seed=0, options={"start_pose": start, "marker_line": line})
        expert = env.task_impl.make_expert(env, seed=0)
        expert.align_noise = 0.0
        expert.reset(seed=0)
        while expert.phase == "align":
            obs, *_ = env.step(expert.act(obs))
        touchdowns.append(expert._path[0])
    near = LINE[0] if start_x < 0 else LINE[-1]
    for p in touchdowns:
        assert np.allclose(p, near + np.sign(near) * LEAD, atol=1e-9)  # LEAD beyond the nearer end, on the line


def test_env_and_gac_are_equivariant_under_a_platform_move():
    """As tests/envs/test_env_equivariance.py for insertion (floating tool): env A at the training
    pose runs the expert, env B at ``g_l P`` receives A's actions moved by ``g_l``; the board-frame
    trajectories and the erased segments agree."""
    P = PRESETS["flat_in_dist"].platform_pose
    g_l = PRESETS["tilted_30"].platform_pose @ geo.se3_inverse(P)
    start = geo.make_pose(geo.euler_xyz_to_matrix(np.deg2rad([3.0, -2.0, 4.0])), np.array([0.004, -0.003, -0.035]))
    env_a = EquiContactEnv(task="wipe", embodiment="floating", cameras=(), render_mode=None)
    env_b = EquiContactEnv(task="wipe", embodiment="floating", cameras=(), render_mode=None)
    obs_a, _ = env_a.reset(seed=0, options={"platform_pose": P, "start_pose": start})
    env_b.reset(seed=0, options={"platform_pose": g_l @ P, "start_pose": start})
    assert np.array_equal(env_a.task_impl.vertices, env_b.task_impl.vertices)  # drawn in the board frame
    expert = env_a.task_impl.make_expert(env_a, seed=0)
    worst_p = worst_r = worst_f = 0.0
    while True:
        a = expert.act(obs_a).astype(np.float64)
        b = np.concatenate([geo.pose_to_pos_rot6d(g_l @ geo.pos_rot6d_to_pose(a[:9])), a[9:]])
        obs_a, _, term_a, trunc_a, info_a = env_a.step(a)
        _, _, term_b, trunc_b, info_b = env_b.step(b)
        ra, rb = env_a.ee_pose_in_platform(), env_b.ee_pose_in_platform()
        worst_p = max(worst_p, float(np.linalg.norm(ra[:3, 3] - rb[:3, 3])))
        worst_r = max(worst_r, float(np.linalg.norm(geo.so3_log(ra[:3, :3].T @ rb[:3, :3]))))
        worst_f = max(worst_f, abs(info_a["pad_normal_force"] - info_b["pad_normal_force"]))
        assert np.array_equal(env_a.task_impl.erased, env_b.task_impl.erased)
        if term_a or trunc_a or term_b or trunc_b:
            break
    assert info_a["is_success"] and info_b["is_success"]
    assert worst_p < 1e-5 and worst_r < 1e-4 and worst_f < 0.05
    env_a.close()
    env_b.close()
