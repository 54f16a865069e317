"""Open-loop fit of a trained G-CompACT on its own EE-frame training data.

    python perf/open_loop_fit.py --checkpoint <.../pretrained_model> --root <EE dataset root> \
        [--repo-id local/pih_ee] [--every 7]

For every ``--every``-th frame: the first action the policy predicts (pre-processor ->
``predict_action_chunk`` -> post-processor, with the frame's own task) against the dataset's
action. Prints the mean absolute error per action dimension (position in mm, rotation in deg), the
label spread, and the Pearson correlation of prediction and label per position/rotation axis. A
low rotation correlation means the policy has not learned how to correct rotation errors
(docs/policy.md, "In-simulator results and diagnosis").
"""

from __future__ import annotations

import argparse

import numpy as np


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--checkpoint", required=True)
    p.add_argument("--root", required=True)
    p.add_argument("--repo-id", default="local/pih_ee")
    p.add_argument("--every", type=int, default=7)
    args = p.parse_args()

    import torch
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_pre_post_processors

    import lerobot_equicontact  # noqa: F401  (registers the policy and its processor steps)
    from lerobot_equicontact.policies.gcompact.modeling_gcompact import GCompactPolicy

    torch.set_num_threads(1)
    policy = GCompactPolicy.from_pretrained(args.checkpoint).eval()
    pre, post = make_pre_post_processors(policy.config, pretrained_path=args.checkpoint)
    ds = LeRobotDataset(args.repo_id, root=args.root)
    pred, label = [], []
    with torch.no_grad():
        for i in range(0, len(ds), args.every):
            item = ds[i]
            batch = {k: (v.unsqueeze(0) if torch.is_tensor(v) else [v]) for k, v in item.items()}
            label.append(batch["action"][0].numpy())
            pred.append(post(policy.predict_action_chunk(pre(batch))[:, 0])[0].numpy())
    pred, label = np.array(pred), np.array(label)
    err = np.abs(pred - label).mean(0)
    np.set_printoptions(precision=3, suppress=True)
    print(f"frames: {len(label)} of {len(ds)}")
    print("MAE position (mm):", 1000 * err[:3], " rotation (deg):", np.rad2deg(err[3:6]), " log10 gains:", err[6:12])
    print("label std position (mm):", 1000 * label[:, :3].std(0), " rotation (deg):", np.rad2deg(label[:, 3:6].std(0)))
    names = ["x", "y", "z", "rx", "ry", "rz"]
    print("corr(pred, label):", {n: round(float(np.corrcoef(pred[:, d], label[:, d])[0, 1]), 3) for d, n in enumerate(names)})


if __name__ == "__main__":
    main()
