"""How far the int8 backend's actions move from the fp32 ones on a *trained* policy and real frames.

    OMP_NUM_THREADS=1 HF_HUB_OFFLINE=1 python perf/int8_action_diff.py CHECKPOINT DATASET_ROOT [--frames 64]

``perf/int8_probe.py`` measures the difference on random weights and inputs; this script loads a
checkpoint (``.../pretrained_model``) and its saved pre-processor, takes ``--frames`` frames spread
over the end-effector-frame dataset it was trained on (``LeRobotDataset``, video decoded), and
compares ``predict_action_chunk`` (normalised units, every step of the chunk) of
``inference_backend="onnxruntime"`` (fp32, ONNX Runtime) and ``"onnxruntime_int8"`` against PyTorch.
Prints the max and mean absolute difference and the training set's L1 loss scale for comparison
(the mean absolute normalised action, what an all-zero prediction would score).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("HF_HUB_OFFLINE", "1")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("checkpoint", type=Path)
    ap.add_argument("dataset_root", type=Path)
    ap.add_argument("--frames", type=int, default=64)
    args = ap.parse_args()

    import numpy as np
    import torch
    from lerobot.configs.policies import PreTrainedConfig
    from lerobot.datasets import LeRobotDataset
    from lerobot.policies.factory import make_pre_post_processors

    from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy

    torch.set_num_threads(int(os.environ.get("OMP_NUM_THREADS", "1")))
    cfg = PreTrainedConfig.from_pretrained(args.checkpoint)
    cfg.device = "cpu"
    policy = GCompactPolicy.from_pretrained(args.checkpoint, config=cfg)
    policy.eval()
    pre, _ = make_pre_post_processors(policy_cfg=cfg, pretrained_path=str(args.checkpoint),
                                      preprocessor_overrides={"device_processor": {"device": "cpu"}})
    ds = LeRobotDataset(repo_id="local/" + args.dataset_root.name, root=args.dataset_root)
    idx = np.linspace(0, len(ds) - 1, args.frames).round().astype(int)
    diffs = {"onnxruntime": [], "onnxruntime_int8": []}
    scale = []
    with torch.inference_mode():
        for i in idx:
            frame = ds[int(i)]
            batch = pre({k: v for k, v in frame.items() if k.startswith("observation.") or k in ("task", "action")})
            obs = {k: v for k, v in batch.items() if k.startswith("observation.") or k == "task"}
            policy.config.inference_backend = "torch"
            ref = policy.predict_action_chunk(obs)
            scale.append(batch["action"].abs().mean().item())
            for backend in diffs:
                policy.config.inference_backend = backend
                diffs[backend].append((policy.predict_action_chunk(obs) - ref).abs())
    print(f"checkpoint {args.checkpoint}, {len(idx)} frames of {args.dataset_root}, normalised units")
    print("\n| backend | max abs difference | mean abs difference |\n|---|---:|---:|")
    for backend, d in diffs.items():
        d = torch.stack(d)
        print(f"| {backend} | {d.max().item():.1e} | {d.mean().item():.1e} |")
    print(f"\nmean |normalised action| of these frames (an all-zero prediction's L1): {np.mean(scale):.3f}")


if __name__ == "__main__":
    main()
