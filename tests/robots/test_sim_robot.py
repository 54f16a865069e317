"""The simulated robot ``equicontact_sim`` alone and under the real ``lerobot-record`` CLI, with the
SpaceMouse teleoperator replaying recorded HID reports (no device, no display)."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from lerobot_equicontact.control import GainMode, gains_for
from lerobot_equicontact.teleop import feedback
from lerobot_equicontact.teleop.action_keys import ACTION_KEYS, OBSERVATION_STATE_KEYS, RESET_KEY
from lerobot_equicontact.teleop.config_spacemouse import EquiContactSpaceMouseConfig
from lerobot_equicontact.teleop.hid_backend import write_recording
from lerobot_equicontact.teleop.spacemouse import EquiContactSpaceMouse
from lerobot_equicontact.teleop.spacemouse_reports import encode_axes_report, encode_buttons_report, spec_by_name

SPEC = spec_by_name("SpaceMouseCompact")
LEROBOT_RECORD = Path(sys.executable).with_name("lerobot-record")


def replay_file(path, n_ticks=90, press_at=30):
    """Push up (device -z, +z after the default sign flip) from tick 0; LEFT button at ``press_at``."""
    ticks = [encode_axes_report(SPEC, [0, 0, -0.8, 0, 0, 0])] + [[] for _ in range(n_ticks - 1)]
    ticks[press_at] = [encode_buttons_report(SPEC, {"LEFT"})]
    ticks[press_at + 1] = [encode_buttons_report(SPEC, set())]
    return write_recording(path, SPEC.name, ticks)


def test_sim_robot_features_step_and_resets(tmp_path, monkeypatch):
    monkeypatch.setenv("HF_LEROBOT_HOME", str(tmp_path / "home"))
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_equicontact.robots.config_equicontact_sim import EquiContactSimConfig

    feedback.clear()
    robot = make_robot_from_config(EquiContactSimConfig(embodiment="floating", image_size=32, reset_on_pause_s=0.5,
                                                        calibration_dir=tmp_path / "calib"))
    assert robot.name == "equicontact_sim" and set(robot.cameras) == {"wrist_left", "wrist_right"}
    assert list(robot.action_features) == list(ACTION_KEYS)
    robot.connect()
    teleop = EquiContactSpaceMouse(EquiContactSpaceMouseConfig(
        backend="replay", replay_path=replay_file(tmp_path / "r.jsonl"), listen_keys=False,
        calibration_dir=tmp_path / "calib"))
    teleop.connect()
    try:
        obs = robot.get_observation()
        assert set(obs) == set(robot.observation_features)
        assert obs["wrist_left"].shape == (32, 32, 3) and obs["wrist_left"].dtype == np.uint8
        z0 = obs["z"]
        for _ in range(20):
            robot.get_observation()
            robot.send_action(teleop.get_action())
        obs = robot.get_observation()
        assert obs["z"] > z0 + 0.005  # the tool follows the replayed +z push
        assert np.all(np.isfinite([obs[k] for k in OBSERVATION_STATE_KEYS]))

        scene = robot.scene_index
        robot.send_action({**teleop.get_action(), RESET_KEY: 1.0})  # operator asks for a new scene
        assert robot.scene_index == scene + 1
        time.sleep(0.6)  # a pause like lerobot-record's save_episode: next observation starts a scene
        robot.send_action(teleop.get_action())
        time.sleep(0.6)
        robot.get_observation()
        assert robot.scene_index == scene + 2
        with pytest.raises(KeyError, match="missing keys"):
            robot.send_action({"x": 0.0})
    finally:
        teleop.disconnect()
        robot.disconnect()


def _record_cmd(root, replay, episodes, episode_time_s):
    return [
        str(LEROBOT_RECORD), "--robot.type=equicontact_sim", "--robot.embodiment=floating", "--robot.image_size=32",
        "--teleop.type=equicontact_spacemouse", "--teleop.backend=replay", f"--teleop.replay_path={replay}",
        "--dataset.repo_id=local/teleop_test", f"--dataset.root={root}", "--dataset.single_task=insert the peg",
        f"--dataset.num_episodes={episodes}", f"--dataset.episode_time_s={episode_time_s}", "--dataset.reset_time_s=0",
        "--dataset.push_to_hub=false", "--dataset.streaming_encoding=false", "--display_data=false",
        "--play_sounds=false",
    ]


def _env(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(HF_HUB_OFFLINE="1", MUJOCO_GL="egl", HF_LEROBOT_HOME=str(tmp_path / "home"), OMP_NUM_THREADS="1",
               PYTHONUNBUFFERED="1")  # log lines arrive when printed: the interrupt test waits on one
    return env


@pytest.mark.slow
def test_sim_robot_builds_the_scene_of_collect_lighting_and_platform_surface(tmp_path, monkeypatch):
    """``--robot.lighting`` / ``--robot.platform_surface`` give the scene that ``collect --lighting``
    / ``--platform-surface`` record (the wiping benchmark's recipe); bad values fail at parse time."""
    monkeypatch.setenv("HF_LEROBOT_HOME", str(tmp_path / "home"))
    from lerobot.robots.utils import make_robot_from_config

    from lerobot_equicontact.robots.config_equicontact_sim import EquiContactSimConfig

    robot = make_robot_from_config(EquiContactSimConfig(embodiment="floating", task="wipe", image_size=32,
                                                        lighting="wrist", platform_surface=True,
                                                        calibration_dir=tmp_path / "calib"))
    robot.connect()
    try:
        m = robot.env.model
        assert not m.light_active.any() and "platform_surface" in [m.body(i).name for i in range(m.nbody)]
    finally:
        robot.disconnect()
    with pytest.raises(ValueError, match="--robot.lighting"):
        EquiContactSimConfig(lighting="ring")
    with pytest.raises(ValueError, match="--robot.platform_surface: expected true or false"):
        EquiContactSimConfig(platform_surface="yes")


def test_lerobot_record_cli_on_sim_robot_gives_the_collect_schema(tmp_path):
    if not LEROBOT_RECORD.exists():
        pytest.skip("lerobot-record script not installed next to the interpreter")
    root = tmp_path / "rec"
    proc = subprocess.run(_record_cmd(root, replay_file(tmp_path / "r.jsonl"), 1, 2), env=_env(tmp_path),
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/teleop_test", root=root)
    assert ds.num_episodes == 1 and 30 <= ds.num_frames <= 61 and ds.meta.robot_type == "equicontact_sim"
    assert ds.features["action"]["names"] == list(ACTION_KEYS)
    assert ds.features["observation.state"]["names"] == list(OBSERVATION_STATE_KEYS)
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    states = np.stack([ds[i]["observation.state"].numpy() for i in range(ds.num_frames)])
    # gains: HIGH until the LEFT button (tick 30) cycles to CONTACT
    np.testing.assert_allclose(actions[0, 9:], gains_for(GainMode.HIGH))
    np.testing.assert_allclose(actions[-1, 9:], gains_for(GainMode.CONTACT))
    # the desired z integrates the replayed push; the measured z follows it
    assert np.all(np.diff(actions[:, 2]) > 0)
    assert states[-1, 2] > states[0, 2] + 0.01
    frame = ds[0]
    assert frame["observation.images.wrist_left"].shape == (3, 32, 32) and frame["task"] == "insert the peg"

    # ---- the same schema as `lerobot-equicontact collect`, feature for feature (meta/info.json)
    from lerobot_equicontact.cli.main import main
    from lerobot_equicontact.datasets import schema

    collected = tmp_path / "collected"
    assert main(["collect", "--output-repo-id", "local/collected", "--root", str(collected), "--episodes", "1",
                 "--embodiment", "floating", "--image-size", "32", "--max-episode-steps", "300"]) == 0
    rec_info = json.loads((root / "meta" / "info.json").read_text())
    col_info = json.loads((collected / "meta" / "info.json").read_text())
    assert list(rec_info["features"]) == list(col_info["features"])
    for key, ft in rec_info["features"].items():
        assert ft == col_info["features"][key], key  # dtype, shape, names, and the video info
    assert rec_info["fps"] == col_info["fps"] == schema.FPS
    assert rec_info["features"]["observation.state"]["names"] == list(schema.STATE_NAMES)

    # ---- convertible as recorded, without any finishing step
    ee = tmp_path / "rec_ee"
    assert main(["convert", "--repo-id", "local/teleop_test", "--root", str(root), "--output-repo-id", "local/rec_ee",
                 "--output-root", str(ee)]) == 0
    from lerobot_equicontact.processors import frames

    conv = LeRobotDataset("local/rec_ee", root=ee)
    assert conv.num_frames == ds.num_frames and conv.features["observation.state"]["shape"] == (12,)
    want_state, want_h = frames.world_to_ee_observation(states[:, schema.STATE_SLICES["pose"]].astype(np.float64),
                                                        states[:, schema.STATE_SLICES["reference_pose"]].astype(np.float64),
                                                        states[:, schema.STATE_SLICES["wrench"]].astype(np.float64))
    want_action = frames.world_to_ee_action(states[:, :9].astype(np.float64), actions.astype(np.float64))
    got = [conv[i] for i in range(conv.num_frames)]
    np.testing.assert_allclose(np.stack([g["observation.state"].numpy() for g in got]), want_state, atol=2e-5)
    np.testing.assert_allclose(np.stack([g["observation.ee_pose_in_ref"].numpy() for g in got]), want_h, atol=2e-5)
    np.testing.assert_allclose(np.stack([g["action"].numpy() for g in got]), want_action, atol=2e-5)
    assert got[0]["task"] == "insert the peg"
    wrench_view = tmp_path / "rec_wrench"
    assert main(["convert", "--repo-id", "local/teleop_test", "--root", str(root), "--output-repo-id", "local/rec_wrench",
                 "--output-root", str(wrench_view), "--target", "world_pose_wrench"]) == 0
    view = LeRobotDataset("local/rec_wrench", root=wrench_view)
    np.testing.assert_array_equal(view[5]["observation.state"].numpy(), states[5, :15])

    # ---- optional: the paper's per-episode prompts (in place, LeRobot's modify_tasks; schema unchanged)
    import shutil

    from lerobot_equicontact.datasets.record import assign_paper_prompts
    from lerobot_equicontact.prompts import PIH_PLACE_PROMPTS

    prompted = tmp_path / "prompted"
    shutil.copytree(root, prompted)
    prompts = assign_paper_prompts(prompted, "pih_place", seed=0, repo_id="local/teleop_test")
    again = LeRobotDataset("local/teleop_test", root=prompted)
    assert again[0]["task"] == prompts[0] and prompts[0] in PIH_PLACE_PROMPTS
    assert json.loads((prompted / "meta" / "info.json").read_text())["features"] == rec_info["features"]


@pytest.mark.slow
def test_interrupted_recording_keeps_saved_episodes_loadable(tmp_path):
    if not LEROBOT_RECORD.exists():
        pytest.skip("lerobot-record script not installed next to the interpreter")
    root = tmp_path / "rec"
    cmd = _record_cmd(root, replay_file(tmp_path / "r.jsonl", n_ticks=300), episodes=3, episode_time_s=2)
    # A shell that starts the test suite in the background (`cmd &`) ignores SIGINT, and children
    # inherit that: Python then installs no KeyboardInterrupt handler and Ctrl+C does nothing.
    # Give the recorder the default disposition, as a terminal would.
    proc = subprocess.Popen(cmd, env=_env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    log = []
    try:
        for line in proc.stdout:  # wait until the second episode is being recorded
            log.append(line)
            if "Recording episode 1" in line:
                time.sleep(0.7)
                assert proc.poll() is None, "lerobot-record ended before it could be interrupted"
                proc.send_signal(signal.SIGINT)  # Ctrl+C mid-episode
                break
        try:
            rest, _ = proc.communicate(timeout=10)
        except subprocess.TimeoutExpired:  # a Ctrl+C that landed inside a C call: press it again
            proc.send_signal(signal.SIGINT)
            rest, _ = proc.communicate(timeout=120)
        log.append(rest)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert any("Recording episode 1" in line for line in log), "".join(log)[-3000:]
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/teleop_test", root=root)
    # the finished episode stays; the interrupted one is dropped
    assert ds.num_episodes == 1, f"{ds.num_episodes} episodes: the interrupt did not stop the recording as expected"
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 1 and info["total_frames"] == ds.num_frames
    ds[ds.num_frames - 1]  # last frame decodes (data + video)
    assert not (root / "images").exists() or not any((root / "images").rglob("*.png"))


@pytest.mark.slow
@pytest.mark.parametrize("task", ["screw", "wipe"])
def test_lerobot_record_of_screwing_and_wiping_gives_their_collect_schema(tmp_path, task):
    """Issue #15: ``lerobot-record --robot.task=screw|wipe`` with the SpaceMouse (replayed) records the
    world-frame dataset of ``collect --task``, feature for feature; the gain-mode button works as for
    insertion, and ``convert`` takes the recording as it is."""
    if not LEROBOT_RECORD.exists():
        pytest.skip("lerobot-record script not installed next to the interpreter")
    root = tmp_path / "rec"
    replay = replay_file(tmp_path / "r.jsonl", press_at=5)  # early: a loaded machine records fewer than 60 frames in 2 s
    cmd = [c.replace("insert the peg", f"{task} demo") for c in _record_cmd(root, replay, 1, 2)]
    proc = subprocess.run([*cmd, f"--robot.task={task}"], env=_env(tmp_path), capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/teleop_test", root=root)
    assert ds.num_episodes == 1 and 10 <= ds.num_frames <= 61 and ds[0]["task"] == f"{task} demo"
    actions = np.stack([ds[i]["action"].numpy() for i in range(ds.num_frames)])
    np.testing.assert_allclose(actions[0, 9:], gains_for(GainMode.HIGH))  # LEFT at tick 5: HIGH -> CONTACT
    np.testing.assert_allclose(actions[-1, 9:], gains_for(GainMode.CONTACT))

    from lerobot_equicontact.cli.main import main

    collected = tmp_path / "collected"
    assert main(["collect", "--task", task, "--output-repo-id", "local/collected", "--root", str(collected),
                 "--episodes", "1", "--embodiment", "floating", "--image-size", "32", "--max-episode-steps", "300"]) == 0
    rec_info = json.loads((root / "meta" / "info.json").read_text())
    col_info = json.loads((collected / "meta" / "info.json").read_text())
    assert rec_info["features"] == col_info["features"]
    ee = tmp_path / "rec_ee"
    assert main(["convert", "--repo-id", "local/teleop_test", "--root", str(root), "--output-repo-id", "local/rec_ee",
                 "--output-root", str(ee)]) == 0
    assert LeRobotDataset("local/rec_ee", root=ee).num_frames == ds.num_frames
