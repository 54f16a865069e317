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


def test_chained_policy_switches_at_the_stage_and_appends_the_closed_gripper():
    pick, place = FakePolicy(13, 0.25), FakePolicy(12, 0.5)
    chained = ChainedPolicy([stage(pick, "pick it"), stage(place, "place it")], action_dim=13)
    chained.reset()
    outs = [chained.select_action({"observation.stage": torch.tensor([[s]]), "task": ["env prompt"]})
            for s in (0.0, 0.0, 1.0, 1.0)]
    assert all(o.shape == (1, 13) for o in outs)
    assert torch.equal(outs[0], torch.full((1, 13), 0.25))
    assert torch.equal(outs[2][0, :12], torch.full((12,), 0.5)) and outs[2][0, 12].item() == 1.0  # gripper closed
    assert pick.resets == 1 and place.resets == 1  # each policy starts fresh when its stage starts
    assert pick.prompts == ["pick it"] * 2 and place.prompts == ["place it"] * 2
    chained.reset()
    chained.select_action({"observation.stage": torch.tensor([[0.0]]), "task": [""]})
    assert pick.resets == 2  # a new episode resets the first stage's policy again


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
    assert [r["seed"] for r in rows] == ["1000", "1001"]
    assert all(r["failure_reason"] == "pick_timeout" and r["steps"] == "12" for r in rows)  # 12 steps: still picking
    info = json.loads((out / "eval_info.json").read_text())
    assert info["summary"]["failures"] == {"pick_timeout": 2} and info["aggregated"]["n_episodes"] == 2
    assert (out / "videos" / "eval_episode_0.mp4").stat().st_size > 0 and not (out / "videos" / "eval_episode_1.mp4").exists()
    assert "tilted_30" in (out / "results.md").read_text()
