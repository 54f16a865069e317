"""Where G-CompACT's ``select_action`` goes, network aside: a checkpoint on random observations.

    HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1 python perf/select_action_profile.py CHECKPOINT [--batch 2] [--steps 300]

Loads the checkpoint as ``lerobot-eval`` does (``make_policy`` with the peg-in-hole env's features),
switches it to ``--backend`` (default ``onnxruntime``), predicts once (the ONNX export), then times
``--steps`` calls of ``select_action`` (temporal ensembling: one chunk per call) on one fixed random
batch, and prints the mean per call, the cost of ``eval()`` (which LeRobot's ``select_action`` calls
at every step) against ``nn.Module.train(False)``'s walk over every submodule, interleaved in the
same run, and the largest entries of a ``cProfile`` of the same calls, by internal time. A 2-step checkpoint costs what a trained one does; ``perf/eval_step.py`` has the
command that makes one.
"""

from __future__ import annotations

import argparse
import cProfile
import os
import pstats
import statistics
import time
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("--batch", type=int, default=2, help="envs per call (the benchmark's --eval.batch_size)")
    ap.add_argument("--steps", type=int, default=300)
    ap.add_argument("--backend", default="onnxruntime")
    ap.add_argument("--top", type=int, default=12)
    args = ap.parse_args()

    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.policies.factory import make_policy

    from lerobot_equicontact.envs.configs import EquiContactPegInHoleEnvConfig

    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    env_cfg = EquiContactPegInHoleEnvConfig(preset="flat_ood", policy_frame="ee", reference="ground_truth",
                                            embodiment="floating", image_size=64, clip_actions=True)
    cfg = PreTrainedConfig.from_pretrained(args.checkpoint)
    cfg.pretrained_path, cfg.device, cfg.inference_backend = args.checkpoint, "cpu", args.backend
    policy = make_policy(cfg, env_cfg=env_cfg)
    policy.eval()
    gen = torch.Generator().manual_seed(0)
    batch = {k: torch.rand(args.batch, *ft.shape, generator=gen) for k, ft in cfg.input_features.items()}
    with torch.no_grad():
        policy.reset()
        policy.select_action(batch)  # the one-off export
        t = time.perf_counter()
        for _ in range(args.steps):
            policy.select_action(batch)
        per_call = (time.perf_counter() - t) / args.steps
        prof = cProfile.Profile()
        prof.enable()
        for _ in range(args.steps):
            policy.select_action(batch)
        prof.disable()
        walk, fast = [], []  # eval() on an eval-mode policy against nn.Module's own walk, interleaved
        for _ in range(200):
            t = time.perf_counter()
            torch.nn.Module.train(policy, False)
            walk.append(time.perf_counter() - t)
            t = time.perf_counter()
            policy.eval()
            fast.append(time.perf_counter() - t)
    print(f"select_action, batch {args.batch}, backend {args.backend}: {1000 * per_call:.2f} ms per call "
          f"(mean of {args.steps}, torch threads {torch.get_num_threads()})\n")
    print(f"eval() of the eval-mode policy: {1e6 * statistics.median(fast):.0f} us; nn.Module.train(False) over "
          f"its {sum(1 for _ in policy.modules())} modules: {1e6 * statistics.median(walk):.0f} us (medians of 200, interleaved)\n")
    pstats.Stats(prof).sort_stats("tottime").print_stats(args.top)


if __name__ == "__main__":
    main()
