"""Success table of ``lerobot-eval`` output folders (probes run outside the benchmark command).

    python perf/eval_table.py results/wipe_probes_20261220/*/     # one row per <folder>/<row>/eval_info.json

For every folder given, each sub-folder with an ``eval_info.json`` is one cell: successes / episodes,
the mean of the episodes' largest reward (wiping: the final erased fraction) and the failed seeds
(episode ``i`` of a run started with ``--seed=s`` used env seed ``s + i``; ``--first-seed``).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from lerobot_equicontact.benchmark.stages import read_episodes


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folders", nargs="+", type=Path)
    ap.add_argument("--first-seed", type=int, default=1000)
    args = ap.parse_args()
    print("| probe | row | success | mean max reward | failed seeds (max reward) |")
    print("|---|---|---:|---:|---|")
    for folder in args.folders:
        for d in sorted(p.parent for p in folder.glob("*/eval_info.json")):
            eps = read_episodes(d)
            ok = sum(e["success"] for e in eps)
            mean = sum(e["max_reward"] for e in eps) / len(eps)
            failed = ", ".join(f"{args.first_seed + e['episode']} ({e['max_reward']:.2f})" for e in eps if not e["success"])
            print(f"| {folder.name} | {d.name} | {ok} / {len(eps)} | {mean:.2f} | {failed or '-'} |")


if __name__ == "__main__":
    main()
