"""``collect --task <task>`` -> ``convert`` -> ``lerobot-train --policy.task=<task>`` -> ``lerobot-eval
--env.task=<task>`` for the tasks beyond insertion and picking, at a microscopic budget: the experts'
episodes become a world-frame dataset with the task's prompts, convert gives the 12/12 EE features,
G-CompACT trains on them with the task's prompt set and runs in the task's env."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from lerobot_equicontact.envs.tasks import get_task_class


def _bin(name: str) -> str:
    return str(Path(sys.executable).with_name(name))


@pytest.mark.slow
@pytest.mark.parametrize("task", ["screw", "wipe"])
def test_a_task_goes_through_collect_convert_train_and_eval(task, tmp_path):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_equicontact.cli.main import main
    from lerobot_equicontact.datasets import schema

    root, out = tmp_path / f"{task}_world", tmp_path / f"{task}_ee"
    assert main(["collect", "--task", task, "--output-repo-id", f"local/{task}_world", "--root", str(root), "--episodes", "1",
                 "--embodiment", "floating", "--image-size", "32", "--seed", "1"]) == 0
    ds = LeRobotDataset(f"local/{task}_world", root=root)
    assert ds.meta.total_episodes == 1 and ds[0]["task"] in get_task_class(task).prompts()
    assert main(["convert", "--repo-id", f"local/{task}_world", "--root", str(root), "--output-repo-id", f"local/{task}_ee",
                 "--output-root", str(out)]) == 0
    ee = LeRobotDataset(f"local/{task}_ee", root=out)
    assert ee[0][schema.STATE].shape == (12,) and ee[0][schema.ACTION].shape == (12,)

    env = {**os.environ, "HF_HUB_OFFLINE": "1", "OMP_NUM_THREADS": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    train = tmp_path / "train"
    run = subprocess.run([
        _bin("lerobot-train"), "--policy.type=gcompact", f"--policy.task={task}", f"--dataset.repo_id=local/{task}_ee",
        f"--dataset.root={out}", f"--output_dir={train}", "--steps=2", "--batch_size=2", "--num_workers=0",
        "--save_freq=2", "--log_freq=1", "--policy.device=cpu", "--policy.push_to_hub=false", "--wandb.enable=false",
        "--policy.pretrained_backbone_weights=null", "--policy.text_encoder=null", "--policy.dim_model=32",
        "--policy.n_heads=2", "--policy.dim_feedforward=64", "--policy.n_encoder_layers=1",
        "--policy.n_vae_encoder_layers=1", "--policy.latent_dim=4", "--policy.chunk_size=5",
    ], capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    ckpt = train / "checkpoints" / "last" / "pretrained_model"
    config = json.loads((ckpt / "config.json").read_text())
    assert config["task"] == task and config["prompt_set"] == task

    run = subprocess.run([
        _bin("lerobot-eval"), f"--policy.path={ckpt}", "--policy.device=cpu", "--env.type=equicontact_pih",
        f"--env.task={task}", "--env.policy_frame=ee", "--env.embodiment=floating", "--env.image_size=32",
        "--env.episode_length=10", "--env.clip_actions=true", "--eval.n_episodes=1", "--eval.batch_size=1",
        "--eval.use_async_envs=false", f"--output_dir={tmp_path / 'eval'}",
    ], capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    info = json.loads((tmp_path / "eval" / "eval_info.json").read_text())
    assert info["overall"]["n_episodes"] == 1
