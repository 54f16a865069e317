"""Do wiping's failed evaluation lines lie farther from every demonstrated line than the successful ones?

For one collect seed it rebuilds the demonstrations' marker lines (``collect`` resets attempt ``a``
with seed ``seed * 100_003 + a``; the first ``--episodes`` attempts, every wiping demonstration of
the CPU budget succeeds) and, for each episode of an evaluation row (``lerobot-eval`` output folder:
episode ``i`` used env seed ``--first-seed + i``), the distance from its line to the nearest
demonstrated line: the mean vertex distance in the board frame, the better of the two vertex orders.

    python perf/wipe_line_coverage.py --collect-seed 1 \\
        results/wipe_probes_20261223/6_wrist_light_platform_surface_seed1/equicontact_wipe__flat_ood
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lerobot_equicontact.benchmark.stages import read_episodes
from lerobot_equicontact.envs import PegInHoleEnv


def line_distance(a: np.ndarray, b: np.ndarray) -> float:
    return min(np.linalg.norm(a - b, axis=1).mean(), np.linalg.norm(a - b[::-1], axis=1).mean())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("rows", nargs="+", type=Path, help="lerobot-eval output folders (with eval_info.json)")
    ap.add_argument("--collect-seed", type=int, required=True)
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--first-seed", type=int, default=1000)
    ap.add_argument("--preset", default="flat_ood", help="the rows' preset (the line is drawn in the board frame)")
    args = ap.parse_args()
    env = PegInHoleEnv(task="wipe", cameras=(), preset="flat_in_dist")

    def line(seed: int, preset: str) -> np.ndarray:
        env.reset(seed=seed, options={"preset": preset})
        return env.task_impl.vertices.copy()

    demos = [line(args.collect_seed * 100_003 + a, "flat_in_dist") for a in range(args.episodes)]
    print("| row | episodes | nearest demonstrated line, failed (mm, mean) | successful (mm, mean) | failed, each (mm) |")
    print("|---|---:|---:|---:|---|")
    for row in args.rows:
        d = {True: [], False: []}
        for e in read_episodes(row):
            d[bool(e["success"])].append(min(line_distance(line(args.first_seed + e["episode"], args.preset), w)
                                             for w in demos) * 1000)
        fail = ", ".join(f"{x:.1f}" for x in d[False]) or "-"
        print(f"| {row.name} | {len(d[True]) + len(d[False])} | {np.mean(d[False]) if d[False] else float('nan'):.1f} | "
              f"{np.mean(d[True]):.1f} | {fail} |")


if __name__ == "__main__":
    main()
