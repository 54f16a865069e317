"""The env's reference-frame error at reset (``info["reference_errors"]``: mm and deg against the true
frame, up to the square's 90-deg symmetry) for a provider, task, embodiment and presets, per seed.

    MUJOCO_GL=egl HF_HUB_OFFLINE=1 OMP_NUM_THREADS=1 .venv/bin/python perf/reference_errors_at_reset.py \\
        --reference diffedf:outputs/edf --embodiment arm --presets flat_ood tilted_30 [--task insert] \\
        [--peg-reference diffedf:outputs/edf_peg] [--seeds 1000 1020]
"""

from __future__ import annotations

import argparse
import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from lerobot_equicontact.envs import EquiContactEnv  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reference", required=True)
    ap.add_argument("--peg-reference", default=None)
    ap.add_argument("--task", default="insert")
    ap.add_argument("--embodiment", default="arm", choices=["arm", "floating"])
    ap.add_argument("--presets", nargs="+", default=["flat_ood", "tilted_30"])
    ap.add_argument("--seeds", type=int, nargs=2, default=[1000, 1020], metavar=("FIRST", "END"))
    args = ap.parse_args()
    torch.set_num_threads(1)
    print(f"task={args.task} embodiment={args.embodiment} reference={args.reference} seeds {args.seeds[0]}..{args.seeds[1] - 1}")
    print("| preset | mm: median | mm: max | deg: median | deg: max |\n|---|---:|---:|---:|---:|")
    for preset in args.presets:
        env = EquiContactEnv(task=args.task, embodiment=args.embodiment, cameras=(), preset=preset,
                             reference=args.reference, peg_reference=args.peg_reference, render_mode=None)
        try:
            e = np.array([env.reset(seed=s)[1]["reference_errors"][0] for s in range(*args.seeds)])
        finally:
            env.close()
        print(f"| {preset} | {np.median(e[:, 0]):.2f} | {e[:, 0].max():.2f} | {np.median(e[:, 1]):.2f} | {e[:, 1].max():.2f} |")


if __name__ == "__main__":
    main()
