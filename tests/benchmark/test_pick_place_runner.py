"""The chained pipeline runner: :class:`ChainedPolicy` switches policies at the env's stage
(resetting the new one, appending the closed gripper to a placing policy's action), refuses
policies of the wrong shape; ``lerobot-equicontact pick-place`` runs two trained checkpoints in
a subprocess and writes the per-episode CSV, the table and the videos; a bad path is one line."""

import os

os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("MUJOCO_GL", "egl")

import csv  # noqa: E402
import json  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from lerobot_equicontact.benchmark.pick_place import ChainedPolicy, StagePolicy, summarize  # noqa: E402
from lerobot_equicontact.errors import UserError  # noqa: E402


class FakePolicy:
    def __init__(self, dim, value):
        self.dim, self.value, self.resets, self.prompts = dim, value, 0, []

    def reset(self):
        self.resets += 1

    def select_action(self, batch):
        self.prompts.append(batch["task"][0])
        return torch.full((1, self.dim), self.value)


def stage(policy, prompt):
    return StagePolicy(policy, lambda b: b, lambda a: a, prompt, policy.dim)


def batch(stage, h=None):
    from lerobot_equicontact import geometry as geo

    h = np.eye(4) if h is None else h
    return {"observation.stage": torch.tensor([[stage]]), "task": ["env prompt"],
            "observation.ee_pose_in_ref": torch.as_tensor(geo.pose_to_pos_rot6d(h), dtype=torch.float32)[None]}


def test_chained_policy_switches_at_the_stage_moves_near_the_new_frame_and_appends_the_gripper():
    from lerobot_equicontact import geometry as geo
    from lerobot_equicontact.benchmark.pick_place import APPROACH_HEIGHT, TRANSIT_SPEED
    from lerobot_equicontact.control import GainMode, gains_for

    pick, place = FakePolicy(13, 0.25), FakePolicy(12, 0.5)
    chained = ChainedPolicy([stage(pick, "pick it"), stage(place, "place it")], action_dim=13)
    outs = [chained.select_action(batch(0.0)) for _ in range(2)]
    assert all(torch.equal(o, torch.full((1, 13), 0.25)) for o in outs) and pick.resets == 1
    assert pick.prompts == ["pick it"] * 2

    # the switch: first the transit (Algorithm 1, step 3) towards APPROACH_HEIGHT above the new frame
    h0 = geo.make_pose(geo.rot_x(np.deg2rad(20.0)), np.array([0.1, 0.0, -0.05]))
    a = chained.select_action(batch(1.0, h0))[0].double().numpy()
    goal = np.array([0.0, 0.0, -APPROACH_HEIGHT])
    step = h0[:3, :3] @ a[:3]  # the relative translation, back in the reference frame
    np.testing.assert_allclose(np.linalg.norm(step), TRANSIT_SPEED / 30, rtol=1e-5)
    np.testing.assert_allclose(step / np.linalg.norm(step), (goal - h0[:3, 3]) / np.linalg.norm(goal - h0[:3, 3]), atol=1e-5)
    np.testing.assert_allclose(a[6:12], np.log10(gains_for(GainMode.HIGH)), atol=1e-6)
    assert a[12] == 1.0 and place.prompts == []  # gripper closed; the placing policy has not run yet

    # the hand follows; once commanded and measured poses are at the approach pose the policy takes over
    at_goal = geo.make_pose(np.eye(3), goal)
    for n in range(200):
        out = chained.select_action(batch(1.0, at_goal))
        if place.prompts:
            break
    assert 30 < chained.transit_steps < 80  # ~0.11 m / (8 cm/s / 30 Hz) = 40 steps (plus the rotation)
    assert torch.equal(out[0, :12], torch.full((12,), 0.5)) and out[0, 12].item() == 1.0  # gripper appended
    assert place.resets == 1 and place.prompts == ["place it"]
    chained.reset()
    chained.select_action(batch(0.0))
    assert pick.resets == 2 and chained.transit_steps == 0  # a new episode starts over


def test_chained_policy_refuses_a_policy_of_the_wrong_action_size():
    with pytest.raises(UserError, match="--place-policy: the policy outputs 9"):
        ChainedPolicy([stage(FakePolicy(13, 0), ""), stage(FakePolicy(9, 0), "")], action_dim=13)


def test_summary_counts_failures_by_stage():
    rows = [{"success": 1, "picked": 1, "failure_reason": ""}, {"success": 0, "picked": 0, "failure_reason": "pick_timeout"},
            {"success": 0, "picked": 1, "failure_reason": "place_jam"}, {"success": 0, "picked": 1, "failure_reason": "place_jam"}]
    s = summarize(rows)
    assert s == {"episodes": 4, "successes": 1, "picked": 3, "failures": {"pick_timeout": 1, "place_jam": 2}}


def test_cli_bad_policy_path_is_one_line(tmp_path):
    proc = subprocess.run([str(Path(sys.executable).parent / "lerobot-equicontact"), "pick-place", "--pick-policy",
                           str(tmp_path / "nope"), "--place-policy", str(tmp_path / "nope"), "--output-dir", str(tmp_path / "o"),
                           "--episodes", "1"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("error: --pick-policy:") and "Traceback" not in proc.stderr


@pytest.mark.parametrize("extra,match", [
    (["--reference", "registration"], "error: --peg-reference: task='pick_place' estimates the free peg"),
    (["--reference", "diffedf:./no_such_edf", "--peg-reference", "diffedf:./no_such_peg"], "error: --reference:"),
    (["--peg-reference", "diffedf:./no_such_peg"], "error: --peg-reference: only used with a point-cloud --reference"),
])
def test_cli_bad_reference_is_one_line_before_loading_policies(tmp_path, extra, match):
    proc = subprocess.run([str(Path(sys.executable).parent / "lerobot-equicontact"), "pick-place", "--pick-policy",
                           str(tmp_path / "nope"), "--place-policy", str(tmp_path / "nope"), "--output-dir", str(tmp_path / "o"),
                           "--episodes", "1", *extra], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith(match), lines[-1]
    assert "Traceback" not in proc.stderr and not (tmp_path / "o").exists()


TINY = ["--steps=2", "--batch_size=2", "--num_workers=0", "--save_freq=2", "--log_freq=1", "--policy.device=cpu",
        "--policy.push_to_hub=false", "--wandb.enable=false", "--policy.pretrained_backbone_weights=null",
        "--policy.text_encoder=null", "--policy.dim_model=32", "--policy.n_heads=2", "--policy.dim_feedforward=64",
        "--policy.n_encoder_layers=1", "--policy.n_vae_encoder_layers=1", "--policy.latent_dim=4", "--policy.chunk_size=5"]


@pytest.mark.slow
def test_cli_runs_two_trained_policies_in_one_episode(tmp_path):
    env = dict(os.environ, HF_HUB_OFFLINE="1", MUJOCO_GL="egl", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    bin_dir = Path(sys.executable).parent

    def run(cmd, timeout=600):
        proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=timeout, cwd=tmp_path)
        assert proc.returncode == 0, (cmd[:3], proc.stderr[-4000:])
        return proc

    eq = str(bin_dir / "lerobot-equicontact")
    for task, name in (("pick", "pick"), ("insert", "pih")):
        run([eq, "collect", "--task", task, "--output-repo-id", f"local/{name}_w", "--root", f"{name}_w", "--episodes", "2",
             "--embodiment", "floating", "--image-size", "32", "--seed", "0"])
        run([eq, "convert", "--repo-id", f"local/{name}_w", "--root", f"{name}_w", "--output-repo-id", f"local/{name}_ee",
             "--output-root", f"{name}_ee"])
        extra = ["--policy.task=pick"] if task == "pick" else []
        run([str(bin_dir / "lerobot-train"), "--policy.type=gcompact", *extra, f"--dataset.repo_id=local/{name}_ee",
             f"--dataset.root={name}_ee", f"--output_dir=train_{name}", *TINY])
    ckpt = "checkpoints/last/pretrained_model"
    proc = run([eq, "pick-place", "--pick-policy", f"train_pick/{ckpt}", "--place-policy", f"train_pih/{ckpt}",
                "--output-dir", "pp", "--presets", "tilted_30", "--episodes", "2", "--episode-length", "12",
                "--image-size", "32", "--videos", "1"])
    assert "| pipeline | picked | placed (success) | failure cases |" in proc.stdout
    out = tmp_path / "pp" / "tilted_30"
    rows = list(csv.DictReader(open(out / "per_episode.csv")))
    assert [r["seed"] for r in rows] == ["1000", "1001"] and "transit_steps" in rows[0]
    assert all(r["failure_reason"] == "pick_timeout" and r["steps"] == "12" for r in rows)  # 12 steps: still picking
    info = json.loads((out / "eval_info.json").read_text())
    assert info["summary"]["failures"] == {"pick_timeout": 2} and info["aggregated"]["n_episodes"] == 2
    assert (out / "videos" / "eval_episode_0.mp4").stat().st_size > 0 and not (out / "videos" / "eval_episode_1.mp4").exists()
    assert "tilted_30" in (out / "results.md").read_text()
