"""Held-out accuracy of a wrist localizer on frames rendered around each env preset (issue #13).

The localizer trains on random flat and tilted platforms (``train-localizer``); this renders new
frames (same view-pose distribution, another seed) around every preset's platform pose, including
the extremes it never saw, and prints the RMSE per preset as a markdown table.

    .venv/bin/python perf/localizer_presets.py outputs/bench/localizer --frames 300
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import torch

from lerobot_equicontact.envs.presets import PRESETS
from lerobot_equicontact.envs.wrist_frames import render_wrist_frames
from lerobot_equicontact.policies.gcompact.localizer import load_localizer, pose_errors


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("localizer")
    ap.add_argument("--frames", type=int, default=300, help="frames per preset")
    ap.add_argument("--seed", type=int, default=12345)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = load_localizer(args.localizer)
    print("| preset | frames | RMSE x (mm) | RMSE y (mm) | RMSE z (mm) | RMSE angle (deg) |")
    print("|---|---:|---:|---:|---:|---:|")
    for name, preset in PRESETS.items():
        f = render_wrist_frames(args.frames, image_size=model.config.image_size, seed=args.seed,
                                cameras=model.config.cameras, platform_poses=[preset.platform_pose])
        x = torch.from_numpy(f.images).permute(0, 1, 4, 2, 3).float() / 255.0
        with torch.no_grad():
            pred = torch.cat([model(x[i:i + 128]) for i in range(0, len(x), 128)])
        e = pose_errors(pred, torch.from_numpy(f.labels))
        print(f"| {name} | {args.frames} | {e['rmse_x_mm']:.2f} | {e['rmse_y_mm']:.2f} | {e['rmse_z_mm']:.2f} | "
              f"{e['rmse_angle_deg']:.2f} |", flush=True)


if __name__ == "__main__":
    main()
