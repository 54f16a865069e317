"""``lerobot-equicontact collect``: expert demonstrations recorded as a world-frame LeRobotDataset."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
import pytest  # noqa: E402

from lerobot_equicontact import geometry as geo  # noqa: E402
from lerobot_equicontact.control.gains import GAIN_MODES  # noqa: E402
from lerobot_equicontact.datasets import schema  # noqa: E402
from lerobot_equicontact.prompts import PIH_PLACE_PROMPTS  # noqa: E402

pytest.importorskip("mujoco")

from lerobot_equicontact.envs.scene import HOLE_DEPTH  # noqa: E402


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    from lerobot_equicontact.cli.main import main

    root = tmp_path_factory.mktemp("collect") / "pih_world"
    args = ["collect", "--output-repo-id", "local/pih_world", "--root", str(root), "--episodes", "2",
            "--embodiment", "floating", "--image-size", "32", "--seed", "3"]
    assert main(args) == 0
    return root


def test_collected_dataset_opens_with_the_world_schema(collected):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/pih_world", root=collected)
    assert ds.meta.total_episodes == 2 and ds.fps == schema.FPS
    # LeRobot's native recorder layout: one named 24-dim state, the 15 named action columns
    feats = ds.meta.features
    assert {k for k in feats if k.startswith("observation.") or k == "action"} == {
        schema.STATE, schema.ACTION, *(schema.image_key(c) for c in schema.WRIST_CAMERAS)}
    assert feats[schema.STATE]["names"] == list(schema.STATE_NAMES) and tuple(feats[schema.STATE]["shape"]) == (24,)
    assert feats[schema.ACTION]["names"] == list(schema.ACTION_NAMES) and tuple(feats[schema.ACTION]["shape"]) == (15,)
    assert feats[schema.STATE]["dtype"] == feats[schema.ACTION]["dtype"] == "float32"
    for cam in schema.WRIST_CAMERAS:
        assert feats[schema.image_key(cam)]["dtype"] == "video"
    item = ds[len(ds) - 1]
    assert item[schema.STATE].shape == (24,) and item[schema.ACTION].shape == (15,)
    assert item["observation.images.wrist_right"].shape == (3, 32, 32)
    assert item["task"] in PIH_PLACE_PROMPTS
    assert {ds.meta.episodes[i]["tasks"][0] for i in range(2)} <= set(PIH_PLACE_PROMPTS)


def test_recorded_episodes_are_real_successful_insertions(collected):
    df = pd.concat([pd.read_parquet(p) for p in sorted((collected / "data").glob("*/*.parquet"))])
    for ep, rows in df.groupby("episode_index"):
        world = np.stack(rows[schema.STATE].values).astype(np.float64)
        state, ref = world[:, schema.STATE_SLICES["pose"]], world[:, schema.STATE_SLICES["reference_pose"]]
        wrench = world[:, schema.STATE_SLICES["wrench"]]
        action = np.stack(rows[schema.ACTION].values).astype(np.float64)
        g_in_ref = geo.se3_inverse(geo.pos_rot6d_to_pose(ref)) @ geo.pos_rot6d_to_pose(state)
        depth = g_in_ref[:, 2, 3]
        assert depth[0] < 0, f"episode {ep}: starts above the hole"
        assert depth[-1] > 0.7 * HOLE_DEPTH, f"episode {ep}: ends deep in the hole (depth {depth[-1]:.4f} m)"
        assert np.hypot(*g_in_ref[-1, :2, 3]) < 0.002
        assert np.abs(wrench[:, 2]).max() > 2.0  # contact: the insertion presses along the peg axis (F/T part of the state)
        # the expert's gain schedule: high -> contact -> insertion modes of the paper
        modes = [next((m for m, v in GAIN_MODES.items() if np.allclose(v, k)), None) for k in action[:, 9:]]
        assert None not in modes and modes[0] == "high" and modes[-1] == "insertion"
        geo.pos_rot6d_to_pose(action[:, :9])  # valid poses
        assert np.abs(geo.matrix_to_rot6d(geo.pos_rot6d_to_pose(action[:, :9])[:, :3, :3]) - action[:, 3:9]).max() < 1e-5


def test_collected_dataset_converts_to_the_ee_frame(collected, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_equicontact.cli.main import main

    out = tmp_path / "pih_ee"
    assert main(["convert", "--repo-id", "local/pih_world", "--root", str(collected), "--output-repo-id", "local/pih_ee", "--output-root", str(out)]) == 0
    ds = LeRobotDataset("local/pih_ee", root=out)
    assert ds[0][schema.STATE].shape == (12,) and ds[0][schema.ACTION].shape == (12,)


def test_failed_expert_episodes_are_not_kept_and_nothing_is_left(tmp_path):
    from lerobot_equicontact.datasets.collect import CollectionIncomplete, collect_demonstrations

    root = tmp_path / "never"
    with pytest.raises(CollectionIncomplete, match=r"only 0 of 1 expert episodes succeeded in 2 attempts \(failures: \{'timeout': 2\}\)"
                       r".*nothing was kept") as info:
        collect_demonstrations("local/never", root, episodes=1, embodiment="floating", image_size=16,
                               max_episode_steps=3, max_attempts=2, progress=False)
    assert info.value.kept == 0 and info.value.root is None
    assert list(tmp_path.iterdir()) == []  # no dataset, no temporary folder, no lock file


def test_lighting_and_background_flags_reach_the_collecting_env(tmp_path, monkeypatch):
    """``--lighting wrist --randomize-background --platform-surface`` build the env of the collection with them (the
    env's own tests, tests/envs/test_lighting.py and test_background.py, check what they do); nothing
    is written when the collection stops before its first episode."""
    import lerobot_equicontact.envs as envs
    from lerobot_equicontact.cli.main import main

    seen = {}

    class Built(Exception):
        pass

    def fake_env(**kwargs):
        seen.update(kwargs)
        raise Built

    monkeypatch.setattr(envs, "EquiContactEnv", fake_env)
    root = tmp_path / "wipe_world"
    base = ["collect", "--task", "wipe", "--output-repo-id", "local/w", "--root", str(root), "--episodes", "1",
            "--embodiment", "floating", "--image-size", "32"]
    for flags, lighting, background in (([], "world", False),
                                        (["--lighting", "wrist", "--randomize-background", "--platform-surface"], "wrist", True)):
        seen.clear()
        with pytest.raises(Built):
            main([*base, *flags])
        assert (seen["task"], seen["lighting"], seen["randomize_background"], seen["platform_surface"]) == (
            "wipe", lighting, background, background)
        assert not root.exists()
