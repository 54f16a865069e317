"""Which seeds fail on which preset, from a benchmark's ``per_episode.csv``: a row whose failing seeds
are the same on every preset fails on the task instance (its random start and task state, the same
relative to the platform on every preset), not on the move of the platform; failures that appear only
on some presets are the pose-dependent ones.

    python perf/failing_seeds.py results/wipe_100x3000/per_episode.csv [--row equicontact_wipe]
"""

from __future__ import annotations

import argparse
import csv
from collections import defaultdict


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv")
    ap.add_argument("--row", default=None, help="only this row key")
    args = ap.parse_args()
    rows = list(csv.DictReader(open(args.csv)))
    fails: dict[tuple[str, str], set[int]] = defaultdict(set)
    rewards: dict[tuple[str, int], list[float]] = defaultdict(list)
    for r in rows:
        if args.row and r["row"] != args.row:
            continue
        fails.setdefault((r["row"], r["scenario"]), set())
        if r["success"] in ("0", "False"):
            fails[(r["row"], r["scenario"])].add(int(r["seed"]))
            rewards[(r["row"], int(r["seed"]))].append(float(r["max_reward"]))
    by_row: dict[str, dict[str, set[int]]] = defaultdict(dict)
    for (row, scen), seeds in fails.items():
        by_row[row][scen] = seeds
    print("| row | preset | failing seeds | of them failing on every preset |\n|---|---|---|---:|")
    for row, scen in by_row.items():
        common = set.intersection(*scen.values()) if scen else set()
        for s, seeds in scen.items():
            print(f"| {row} | {s} | {' '.join(str(x) for x in sorted(seeds)) or '-'} | {len(seeds & common)} / {len(seeds)} |")
        if common:
            mr = ", ".join(f"{x}: {max(rewards[(row, x)]):.2f}" for x in sorted(common))
            print(f"| {row} | every preset | {' '.join(str(x) for x in sorted(common))} | best max_reward {mr} |")


if __name__ == "__main__":
    main()
