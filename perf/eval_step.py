"""Where a ``lerobot-eval`` step goes: one episode of a checkpoint, per inference backend.

Loads the checkpoint as ``lerobot-eval`` does (``make_policy``, saved pre/post-processors, the env's
processors, LeRobot's ``rollout``), runs one seeded episode per ``--backends`` entry and prints the
wall time per env step with the shares of ``policy.select_action`` and ``env.step`` (the rest:
processors, rendering through the observation, LeRobot's loop). A 2-step checkpoint fails every
episode, so every one of its 300 steps predicts: the cost of a trained checkpoint per step::

    MUJOCO_GL=egl HF_HUB_OFFLINE=1 lerobot-equicontact benchmark --budget small --episodes 2 --train-steps 2 \\
        --eval-episodes 1 --rows equicontact_gt:flat_ood --no-force-profile --output-dir /tmp/prof --results-dir /tmp/prof/r
    MUJOCO_GL=egl HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1 .venv/bin/python perf/eval_step.py \\
        /tmp/prof/train/equicontact/checkpoints/last/pretrained_model
"""

from __future__ import annotations

import argparse
import collections
import functools
import os
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--backends", nargs="+", default=["torch", "onnxruntime"])
    ap.add_argument("--preset", default="flat_ood")
    ap.add_argument("--seed", type=int, default=1000)
    args = ap.parse_args()

    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.envs.factory import make_env, make_env_pre_post_processors
    from lerobot.policies.factory import make_policy, make_pre_post_processors
    from lerobot.scripts.lerobot_eval import rollout

    from lerobot_equicontact.envs.configs import EquiContactPegInHoleEnvConfig

    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    env_cfg = EquiContactPegInHoleEnvConfig(preset=args.preset, policy_frame="ee", reference="ground_truth",
                                            embodiment="floating", image_size=64, clip_actions=True)
    for backend in args.backends:
        cfg = PreTrainedConfig.from_pretrained(args.checkpoint)
        cfg.pretrained_path, cfg.device, cfg.inference_backend = args.checkpoint, "cpu", backend
        policy = make_policy(cfg, env_cfg=env_cfg)
        policy.eval()
        pre, post = make_pre_post_processors(policy_cfg=cfg, pretrained_path=str(args.checkpoint),
                                             preprocessor_overrides={"device_processor": {"device": "cpu"}})
        env_pre, env_post = make_env_pre_post_processors(env_cfg=env_cfg, policy_cfg=cfg)
        vec = next(iter(next(iter(make_env(env_cfg, n_envs=1).values())).values()))
        env = vec.envs[0].unwrapped
        spent = collections.Counter()

        def timed(name, f):
            @functools.wraps(f)
            def g(*a, **k):
                t = time.perf_counter()
                try:
                    return f(*a, **k)
                finally:
                    spent[name] += time.perf_counter() - t
            return g

        policy.select_action = timed("policy.select_action", policy.select_action)
        env.step = timed("env.step", env.step)
        try:
            t0 = time.perf_counter()
            with torch.no_grad():
                ret = rollout(vec, policy, env_pre, env_post, pre, post, seeds=[args.seed])
            total = time.perf_counter() - t0
        finally:
            vec.close()
        n = ret["done"].shape[1]
        parts = "  ".join(f"{k} {1000 * v / n:.1f} ms" for k, v in spent.items())
        print(f"{backend:>12s}: {1000 * total / n:.1f} ms per env step over {n} steps ({parts})", flush=True)


if __name__ == "__main__":
    main()
