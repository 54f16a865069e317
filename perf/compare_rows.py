"""Per-row success of a benchmark run against a reference run, with the reference's 95% binomial interval.

    python perf/compare_rows.py REFERENCE/per_episode.csv NEW/per_episode.csv

Both files are ``lerobot-equicontact benchmark``'s ``per_episode.csv``. For each row (row id and
scenario) it prints both success counts, the Clopper-Pearson 95% interval of the reference's rate
(scipy's ``binomtest``), whether the new count lies in it, and the seeds whose outcome changed.
Issue #17's criterion for a faster benchmark is every row inside its interval. Exits 1 if a row
is outside it or is missing from one file.
"""

from __future__ import annotations

import argparse
import csv
import sys
from collections import defaultdict

from scipy.stats import binomtest


def outcomes(path: str) -> dict[tuple[str, str], dict[int, int]]:
    rows: dict[tuple[str, str], dict[int, int]] = defaultdict(dict)
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            rows[(r["row"], r["scenario"])][int(r["seed"])] = int(r["success"])
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("reference")
    ap.add_argument("new")
    args = ap.parse_args()
    ref, new = outcomes(args.reference), outcomes(args.new)
    ok = True
    print("| row | scenario | reference | new | reference's 95% interval | inside | seeds that changed |")
    print("|---|---|---:|---:|---|---|---|")
    for key in sorted(ref.keys() | new.keys()):
        if key not in ref or key not in new:
            print(f"| {key[0]} | {key[1]} | {'missing' if key not in ref else ''} | {'missing' if key not in new else ''} | | no | |")
            ok = False
            continue
        a, b = ref[key], new[key]
        n, k_ref, k_new = len(a), sum(a.values()), sum(b.values())
        lo, hi = binomtest(k_ref, n).proportion_ci(0.95, method="exact")
        inside = lo <= k_new / len(b) <= hi
        ok &= inside
        changed = ", ".join(f"{s}: {a.get(s)}->{b.get(s)}" for s in sorted(a.keys() | b.keys()) if a.get(s) != b.get(s))
        print(f"| {key[0]} | {key[1]} | {k_ref} / {n} | {k_new} / {len(b)} | {lo:.2f}-{hi:.2f} | "
              f"{'yes' if inside else '**no**'} | {changed or 'none'} |")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
