"""``lerobot-equicontact train-edf`` end to end (tiny run) and loading its checkpoint as a provider."""

import json
import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

from lerobot_equicontact.reference import SceneObservation


@pytest.mark.parametrize("source", ["synthetic", "sim"])
def test_train_edf_cli_writes_a_loadable_checkpoint(tmp_path, source):
    if source == "sim":
        pytest.importorskip("mujoco")
    from lerobot_equicontact.cli.main import main

    out = tmp_path / "edf"
    rc = main(["train-edf", "--output-dir", str(out), "--num-scenes", "2", "--num-any-scenes", "1",
               "--steps", "3", "--source", source])
    assert rc == 0
    log = json.loads((out / "training_log.json").read_text())
    assert len(log["history"]) == 3 and len(log["scene_poses"]) == 3
    assert set(log["train_rmse"]) == {"e_T,x", "e_T,y", "e_T,z", "e_R,x", "e_R,y", "e_R,z"}

    from lerobot_equicontact.reference.diffedf import DiffEDFReference

    provider = DiffEDFReference.from_pretrained(str(out), num_samples=6, num_steps=3)
    assert provider.config.extra["steps"] == 3 and provider.config.extra["source"] == source
    pose = np.asarray(log["scene_poses"][0])
    from lerobot_equicontact.reference.template import synthetic_scene

    pts, col = synthetic_scene(pose, n_points=800)
    est = provider.estimate(SceneObservation(points=pts, colors=col, nominal_pose=pose))
    assert est.pose.shape == (4, 4) and est.candidates.shape == (6, 4, 4)


def test_train_edf_cli_help_and_bad_arguments(tmp_path, capsys):
    from lerobot_equicontact.cli.main import main

    with pytest.raises(SystemExit) as exc:
        main(["train-edf", "--help"])
    assert exc.value.code == 0
    help_text = capsys.readouterr().out
    assert "--num-scenes" in help_text and "--output-dir" in help_text and "--source" in help_text

    with pytest.raises(SystemExit) as exc:  # refused while parsing: one line, exit 2, nothing written
        main(["train-edf", "--output-dir", str(tmp_path / "edf"), "--steps", "0"])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error:") and "--steps" in err[0] and "must be >= 1" in err[0]
    assert not (tmp_path / "edf").exists()


def test_train_edf_cli_trains_a_peg_model_from_pick_place_scenes(tmp_path, capsys):
    """``--object peg``: standing and held peg clouds with the peg's grasp frames; the checkpoint is a
    peg model (long-axis initialisation, the peg's query points) that ``peg_reference`` loads."""
    pytest.importorskip("mujoco")
    from lerobot_equicontact.cli.main import main
    from lerobot_equicontact.reference.diffedf import DiffEDFReference
    from lerobot_equicontact.reference.diffedf.config import PEG_QUERY_POINTS

    out = tmp_path / "peg"
    assert main(["train-edf", "--object", "peg", "--output-dir", str(out), "--num-scenes", "2", "--steps", "2"]) == 0
    log = json.loads((out / "training_log.json").read_text())
    poses = np.asarray(log["scene_poses"])
    assert poses.shape == (2, 4, 4)
    assert poses[1, 2, 3] > poses[0, 2, 3] + 0.04  # the second scene's peg is held, lifted off the pick board
    assert np.allclose(poses[:, :3, 2], [0, 0, -1], atol=0.2)  # the grasp frame's z points down the peg, to its tip
    provider = DiffEDFReference.from_pretrained(str(out))
    assert provider.config.init_axis == "long" and provider.config.query_points == PEG_QUERY_POINTS
    assert provider.config.extra["object"] == "peg"
    assert "Diff-EDF (peg)" in capsys.readouterr().out

    from lerobot_equicontact.errors import USER_ERROR_EXIT

    from lerobot_equicontact.cli.main import build_parser
    from lerobot_equicontact.reference.diffedf.config import OBJECTS

    sub = next(a for a in build_parser()._actions if a.dest == "command" or getattr(a, "choices", None) and "train-edf" in a.choices)
    edf = sub.choices["train-edf"]
    assert tuple(next(a for a in edf._actions if a.dest == "object").choices) == OBJECTS  # the CLI's list is the config's

    assert main(["train-edf", "--object", "peg", "--source", "synthetic", "--output-dir", str(tmp_path / "x")]) == USER_ERROR_EXIT
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--object peg" in err[0] and "--source synthetic" in err[0]
