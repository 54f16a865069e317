"""Accuracy and speed of the reference-frame providers on held-out simulated scenes.

Reports, in the format of the paper's Table "RMSE of Diff-EDF" (translation mm per world axis,
rotation deg as Euler-xyz angles of the error rotation), for the Diff-EDF model and the classical
registration baseline, on:

* ``flat``: held-out randomized flat platforms (seeds disjoint from training),
* ``tilted``: held-out randomized tilted platforms (15-35 deg),
* ``presets``: the env's fixed scenarios incl. the extreme ones (flat_ood, tilted_30, y45, x90, x135),
  which Diff-EDF never saw in training (x90/x135 are far outside its 10 + 10 training poses),

Diff-EDF is reported with the paper's post-processing (drop 2 lowest/highest energies, average
16) and with this package's default (average the 6 lowest energies). Plus the CPU training time and the inference time per estimate (and its ratio to the baseline,
measured in the same run). Clouds come from the MuJoCo env's two external depth cameras.

    MUJOCO_GL=egl HF_HUB_OFFLINE=1 .venv/bin/python perf/reference_accuracy.py \
        [--checkpoint DIR | --train-steps 600 --train-scenes 20] [--held-out 10] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np
import torch

from lerobot_equicontact.envs import PRESETS
from lerobot_equicontact.reference.diffedf import DiffEDFConfig, DiffEDFModel, DiffEDFReference
from lerobot_equicontact.reference.diffedf.training import train_diffedf
from lerobot_equicontact.reference.evaluation import COLUMNS, evaluate_provider, format_rmse_row
from lerobot_equicontact.reference.registration import RegistrationReference
from lerobot_equicontact.reference.scenes import random_scene_pose, simulated_scenes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--checkpoint", help="trained Diff-EDF folder (lerobot-equicontact train-edf); else train here")
    ap.add_argument("--train-scenes", type=int, default=20)
    ap.add_argument("--train-steps", type=int, default=1500)
    ap.add_argument("--held-out", type=int, default=10, help="held-out scenes per kind (flat, tilted)")
    ap.add_argument("--seed", type=int, default=1000, help="held-out scene seed (training uses 0)")
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    train_seconds = None
    if args.checkpoint:
        edf = DiffEDFReference.from_pretrained(args.checkpoint)
        train_seconds = edf.config.extra.get("train_seconds")
    else:
        scenes = simulated_scenes(args.train_scenes, seed=0)
        model = DiffEDFModel(DiffEDFConfig())
        t0 = time.perf_counter()
        train_diffedf(model, scenes, steps=args.train_steps, progress=True)
        train_seconds = time.perf_counter() - t0
        edf = DiffEDFReference(model)

    rng = np.random.default_rng(args.seed)
    sets = {
        "flat": simulated_scenes(poses=[random_scene_pose(rng, "flat") for _ in range(args.held_out)], seed=args.seed),
        "tilted": simulated_scenes(poses=[random_scene_pose(rng, "tilted") for _ in range(args.held_out)], seed=args.seed + 1),
        "presets": simulated_scenes(poses=[p.platform_pose for p in PRESETS.values()], seed=args.seed + 2),
    }
    paper = DiffEDFReference(edf.model, postprocess={"trim": 2, "keep_best": None})
    edf = DiffEDFReference(edf.model, postprocess={"trim": 0, "keep_best": 6})
    providers = {"Registration (PCA+ICP)": RegistrationReference(), "Diff-EDF (paper post-proc.)": paper,
                 "Diff-EDF (6 lowest energies)": edf}
    print(f"held-out scenes: flat {args.held_out}, tilted {args.held_out}, presets {list(PRESETS)}")
    print("\n| provider | scenes | " + " | ".join(COLUMNS) + " | max geodesic (deg) | s/estimate |")
    print("|---" * 10 + "|")
    times, per_preset = {}, {}
    for pname, prov in providers.items():
        all_s = []
        for sname, scenes in sets.items():
            res = evaluate_provider(prov, scenes, seed=args.seed)
            all_s.extend(res["seconds"])
            if sname == "presets":
                per_preset[pname] = [f"{np.linalg.norm(e[:3]):.1f} mm / {gd:.1f} deg"
                                     for e, gd in zip(res["errors"], res["geodesic_deg"])]
            print(format_rmse_row(f"{pname} | {sname}", res["rmse"])
                  + f" {res['geodesic_deg'].max():.1f} | {np.mean(res['seconds']):.3f} |")
        times[pname] = float(np.mean(all_s))
    print("\nper preset (translation error norm / geodesic rotation error):\n")
    print("| provider | " + " | ".join(PRESETS) + " |")
    print("|---" * (len(PRESETS) + 1) + "|")
    for pname, cells in per_preset.items():
        print(f"| {pname} | " + " | ".join(cells) + " |")
    base = times["Registration (PCA+ICP)"]
    t_edf = times["Diff-EDF (6 lowest energies)"]
    print(f"\nDiff-EDF training: {train_seconds if train_seconds is None else round(train_seconds, 1)} s CPU "
          f"({args.threads} thread(s)); inference {t_edf:.3f} s/estimate = "
          f"{t_edf / base:.1f}x the registration baseline ({base:.3f} s)")
    print("paper (Diff-EDF on its training data): translation 6-14 mm, rotation 4-16 deg RMSE")


if __name__ == "__main__":
    main()
