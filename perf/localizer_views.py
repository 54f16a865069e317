"""Wrist-localizer error against the tool's height above the opening (issue #13: which frames the
refiner should trust).

Renders frames around one preset's platform at start-like views (lateral offset up to
``--lateral`` mm, tilt up to ``--tilt`` deg per axis) in height bins, and prints per bin the
localizer's mean error (bias) and its spread (std) per axis, in the hole frame's axes, as markdown.

    MUJOCO_GL=egl .venv/bin/python perf/localizer_views.py outputs/bench/train/localizer --preset flat_ood
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import torch

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.envs.presets import PRESETS
from lerobot_equicontact.envs.wrist_frames import render_wrist_frames
from lerobot_equicontact.policies.gcompact.localizer import load_localizer


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("localizer")
    ap.add_argument("--preset", default="flat_ood", choices=sorted(PRESETS))
    ap.add_argument("--bins-mm", type=float, nargs="+", default=[5, 10, 20, 35, 50, 70], help="height bin edges")
    ap.add_argument("--frames", type=int, default=100, help="frames per bin")
    ap.add_argument("--lateral", type=float, default=15.0, help="mm, uniform per axis")
    ap.add_argument("--tilt", type=float, default=8.0, help="deg, uniform per axis")
    ap.add_argument("--seed", type=int, default=54321)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    model = load_localizer(args.localizer)
    platform = PRESETS[args.preset].platform_pose
    print(f"Preset `{args.preset}`, {args.frames} frames per bin, lateral +-{args.lateral:g} mm, tilt +-{args.tilt:g} deg; "
          "errors of the estimated hole position in the hole frame, mm (mean / std).\n")
    print("| height above the opening (mm) | x | y | z | angle (deg, RMS) |")
    print("|---|---:|---:|---:|---:|")
    for lo, hi in zip(args.bins_mm[:-1], args.bins_mm[1:]):
        def view(rng, lo=lo, hi=hi):
            xy = rng.uniform(-args.lateral, args.lateral, 2) / 1000.0
            ang = np.deg2rad(rng.uniform(-args.tilt, args.tilt, 3))
            return geo.make_pose(geo.euler_xyz_to_matrix(ang), np.array([xy[0], xy[1], -rng.uniform(lo, hi) / 1000.0]))

        f = render_wrist_frames(args.frames, image_size=model.config.image_size, seed=args.seed, cameras=model.config.cameras,
                                platform_poses=[platform], view_sampler=view)
        x = torch.from_numpy(f.images).permute(0, 1, 4, 2, 3).float() / 255.0
        with torch.no_grad():
            pred = torch.cat([model(x[i:i + 128]) for i in range(0, len(x), 128)]).double().numpy()
        err, ang = [], []
        for p, label in zip(pred, f.labels.astype(np.float64)):
            with geo.checks_disabled():
                g_est = geo.pos_rot6d_to_pose(p)  # g^-1 g_ref (cameras)
            g_true = geo.pos_rot6d_to_pose(label)
            # the hole as the cameras place it, in the true hole frame: g_ref^-1 g g^-1 g_ref_est
            e = geo.se3_inverse(g_true) @ g_est
            err.append(e[:3, 3] * 1000.0)
            ang.append(np.degrees(np.linalg.norm(geo.matrix_to_rotvec(e[:3, :3]))))
        err, ang = np.array(err), np.array(ang)
        cells = " | ".join(f"{m:+.2f} / {s:.2f}" for m, s in zip(err.mean(0), err.std(0)))
        print(f"| {lo:g}-{hi:g} | {cells} | {np.sqrt((ang ** 2).mean()):.2f} |", flush=True)


if __name__ == "__main__":
    main()
