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
    robot = make_robot_from_config(EquiContactSimConfig(variant="floating", image_size=32, reset_on_pause_s=0.5,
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
        str(LEROBOT_RECORD), "--robot.type=equicontact_sim", "--robot.variant=floating", "--robot.image_size=32",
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
def test_lerobot_record_cli_on_sim_robot_gives_schema_dataset(tmp_path):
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

    import argparse

    from lerobot_equicontact.cli import finish_recording

    parser = argparse.ArgumentParser()
    finish_recording.register(parser.add_subparsers())
    out = tmp_path / "schema"
    args = parser.parse_args(["finish-recording", f"--root={root}", f"--output-root={out}", "--prompts=pih_place"])
    assert args.func(args) == 0
    split = LeRobotDataset("local/teleop_test", root=out)
    for key, dim in {"observation.state": 9, "observation.wrench": 6, "observation.reference_pose": 9, "action": 15}.items():
        assert split.features[key]["shape"] == (dim,)
    f0, g0 = ds[5], split[5]
    np.testing.assert_array_equal(g0["observation.state"], f0["observation.state"][:9])
    np.testing.assert_array_equal(g0["observation.wrench"], f0["observation.state"][9:15])
    np.testing.assert_array_equal(g0["observation.reference_pose"], f0["observation.state"][15:])
    np.testing.assert_allclose(split.meta.stats["observation.wrench"]["mean"], ds.meta.stats["observation.state"]["mean"][9:15])
    from lerobot_equicontact.prompts import PIH_PLACE_PROMPTS

    assert g0["task"] in PIH_PLACE_PROMPTS

    from lerobot_equicontact.robots.record_layout import world_layout_root

    assert world_layout_root(out, tmp_path / "work") == out  # already in the schema: untouched
    assert world_layout_root(root, tmp_path / "work") == tmp_path / "work" / "rec_world"
    try:
        from lerobot_equicontact.datasets.record import world_features
    except ImportError:
        return
    for key, ft in world_features(image_size=32).items():  # same schema as `lerobot-equicontact collect`
        assert split.features[key]["names"] == ft["names"] and tuple(split.features[key]["shape"]) == tuple(ft["shape"])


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
