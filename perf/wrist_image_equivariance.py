"""How equivariant are the wrist images? The same task-relative start (same seed) on every preset:
mean absolute pixel difference of each wrist camera's first image against ``flat_ood``'s, and the
mean intensity. An equivariant observation would give 0 everywhere; the scene's lights and
background are fixed in the world, so they are not.

    MUJOCO_GL=egl python perf/wrist_image_equivariance.py --task screw --seeds 1000 1003 1010
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np  # noqa: E402

from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402
from lerobot_equicontact.envs.tasks import task_names  # noqa: E402

PRESETS = ("flat_ood", "tilted_30", "y45", "x90", "x135")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--task", default="insert", choices=task_names())
    ap.add_argument("--embodiment", default="floating", choices=["floating", "arm"])
    ap.add_argument("--image-size", type=int, default=64)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1000, 1003, 1010])
    ap.add_argument("--tool-light", action="store_true",
                    help="the env's lighting='wrist' (docs/env.md 'Lighting'): the world-fixed light off, the light "
                         "at each rendering camera, i.e. moving with the wrist cameras")
    ap.add_argument("--platform-surface", action="store_true",
                    help="the env's platform_surface=True (docs/env.md 'Background'): a plate around the board "
                         "that moves with the platform")
    args = ap.parse_args()
    env = EquiContactEnv(embodiment=args.embodiment, task=args.task, image_size=args.image_size,
                         lighting="wrist" if args.tool_light else "world", platform_surface=args.platform_surface)
    diff = {p: [] for p in PRESETS}
    mean = {p: [] for p in PRESETS}
    for seed in args.seeds:
        imgs = {}
        for p in PRESETS:
            obs, _ = env.reset(seed=seed, options={"preset": p})
            imgs[p] = np.stack([v.astype(float) for v in obs["pixels"].values()])
        for p in PRESETS:
            diff[p].append(np.abs(imgs[p] - imgs["flat_ood"]).mean())
            mean[p].append(imgs[p].mean())
    env.close()
    print(f"task={args.task} embodiment={args.embodiment} {args.image_size}x{args.image_size} seeds {args.seeds}"
          + (" tool light" if args.tool_light else "") + (" platform surface" if args.platform_surface else ""))
    print("| preset | mean abs pixel difference to flat_ood (0-255) | mean intensity |\n|---|---:|---:|")
    for p in PRESETS:
        print(f"| {p} | {np.mean(diff[p]):.1f} | {np.mean(mean[p]):.1f} |")


if __name__ == "__main__":
    main()
