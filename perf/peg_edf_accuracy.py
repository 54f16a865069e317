"""Accuracy of a peg Diff-EDF (``train-edf --object peg``) on held-out pick_place scenes.

Renders ``--held-out`` scenes with seeds disjoint from training (``simulated_peg_scenes``, seed
``--seed``): the first half standing on the pick board (the pick frame the pipeline estimates at
reset), the second half held after the scripted grasp (the in-hand estimate of the place frame).
Prints the paper's RMSE table (mm per world axis, deg as Euler-xyz of the error rotation, against
the copy of the true frame nearest the estimate: the square peg's 4-fold yaw) per group, the
largest error and the time per estimate.

    MUJOCO_GL=egl HF_HUB_OFFLINE=1 .venv/bin/python perf/peg_edf_accuracy.py --checkpoint DIR [--held-out 20] [--seed 5000]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import torch

from lerobot_equicontact import geometry as geo
from lerobot_equicontact.reference.base import SceneObservation
from lerobot_equicontact.reference.diffedf import DiffEDFReference
from lerobot_equicontact.reference.evaluation import COLUMNS, format_rmse_row, pose_errors, reference_error
from lerobot_equicontact.reference.postprocess import resolve_yaw_symmetry
from lerobot_equicontact.reference.scenes import simulated_peg_scenes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", required=True)
    ap.add_argument("--held-out", type=int, default=20)
    ap.add_argument("--seed", type=int, default=5000)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    provider = DiffEDFReference.from_pretrained(args.checkpoint)
    scenes = simulated_peg_scenes(args.held_out, seed=args.seed, progress=True)
    n_standing = (args.held_out + 1) // 2
    rows = {"standing": [], "held": []}
    secs = []
    for i, s in enumerate(scenes):
        provider.reset(args.seed + i)
        # the nominal pose a deployed robot has: its TCP, here the true frame turned 20 deg about the peg axis
        nominal = s.pose @ geo.make_pose(geo.rot_z(np.deg2rad(20.0)), np.zeros(3))
        t0 = time.perf_counter()
        est = provider.estimate(SceneObservation(points=s.points, colors=s.colors, nominal_pose=nominal)).pose
        secs.append(time.perf_counter() - t0)
        true = resolve_yaw_symmetry(s.pose, est)
        rows["standing" if i < n_standing else "held"].append((pose_errors(est, true), reference_error(est, s.pose)))
    print(f"peg Diff-EDF {args.checkpoint}: {len(scenes)} held-out scenes (seed {args.seed}), {np.mean(secs):.2f} s/estimate")
    print("| peg | " + " | ".join(COLUMNS) + " | max mm | max deg |")
    print("|---" * 9 + "|")
    for name, r in rows.items():
        if not r:
            continue
        e = np.array([x[0] for x in r])
        worst = np.array([x[1] for x in r]).max(0)
        print(format_rmse_row(f"{name} ({len(r)})", np.sqrt((e**2).mean(0))) + f" {worst[0]:.1f} | {worst[1]:.1f} |")


if __name__ == "__main__":
    main()
