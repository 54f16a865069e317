"""Throughput of the batched geometry core against a per-pose pinocchio/scipy baseline.

    python perf/geometry.py [--sizes 1 1000 1000000] [--repeat 3]

For every batch size it times ``gcev``, ``se3_exp`` and ``se3_log`` in numpy and torch (CPU),
and the same work done pose by pose with pinocchio (``exp6``/``log6``) and numpy/scipy (GCEV),
in the same run. Prints a Markdown table of poses per second and the speed-up over the baseline.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import pinocchio as pin
import torch

from lerobot_equicontact import geometry as geo


def best_time(fn, repeat: int) -> float:
    fn()  # warm-up
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def baseline_gcev(g, g_ref):
    out = np.empty((len(g), 6))
    for i in range(len(g)):
        R, p, Rr, pr = g[i, :3, :3], g[i, :3, 3], g_ref[i, :3, :3], g_ref[i, :3, 3]
        M = Rr.T @ R - R.T @ Rr
        out[i, :3] = R.T @ (p - pr)
        out[i, 3:] = (M[2, 1], M[0, 2], M[1, 0])
    return out


def baseline_exp(xi):
    return [pin.exp6(pin.Motion(x)).homogeneous for x in xi]


def baseline_log(g):
    return [pin.log6(pin.SE3(gi[:3, :3], gi[:3, 3])).vector for gi in g]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[1, 1000, 1_000_000])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--baseline-max", type=int, default=20_000,
                    help="the per-pose baseline runs on at most this many poses (its rate is per pose)")
    args = ap.parse_args()
    torch.set_num_threads(max(1, torch.get_num_threads()))
    rng = np.random.default_rng(0)
    print(f"# geometry throughput ({platform.processor() or platform.machine()}, torch threads {torch.get_num_threads()})\n")
    print("| op | batch | numpy (poses/s) | torch (poses/s) | per-pose baseline (poses/s) | numpy / baseline | torch / baseline |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for n in args.sizes:
        xi = rng.normal(size=(n, 6)) * 0.5
        with geo.checks_disabled():
            g = geo.se3_exp(xi)
            g_ref = geo.se3_exp(rng.normal(size=(n, 6)) * 0.5)
        gt, grt, xit = (torch.from_numpy(a) for a in (g, g_ref, xi))
        nb = min(n, args.baseline_max)
        ops = {
            "gcev": (lambda: geo.gcev(g, g_ref), lambda: geo.gcev(gt, grt), lambda: baseline_gcev(g[:nb], g_ref[:nb])),
            "se3_exp": (lambda: geo.se3_exp(xi), lambda: geo.se3_exp(xit), lambda: baseline_exp(xi[:nb])),
            "se3_log": (lambda: geo.se3_log(g), lambda: geo.se3_log(gt), lambda: baseline_log(g[:nb])),
        }
        for name, (f_np, f_t, f_base) in ops.items():
            with geo.checks_disabled():
                t_np = best_time(f_np, args.repeat)
                t_t = best_time(f_t, args.repeat)
            t_b = best_time(f_base, 1 if nb > 1000 else args.repeat)
            r_np, r_t, r_b = n / t_np, n / t_t, nb / t_b
            print(f"| {name} | {n:,} | {r_np:,.0f} | {r_t:,.0f} | {r_b:,.0f} | {r_np / r_b:.2f}x | {r_t / r_b:.2f}x |")


if __name__ == "__main__":
    main()
