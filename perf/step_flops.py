"""Lower bound on the closed-loop step at the paper's sizes: the floating-point work of one G-CompACT
prediction and of one ACT chunk prediction (``torch.utils.flop_counter``), against the fp32 matrix-multiply
throughput that one core of this machine reaches (a single-threaded SGEMM loop; the best of torch's
MKL, numpy's OpenBLAS and oneDNN: on AMD CPUs MKL takes a slower path).

    OMP_NUM_THREADS=1 .venv/bin/python perf/step_flops.py [--image-size 128] [--gemm 1024]

Shapes as ``perf/policy_speed.py`` (two 128x128 cameras, 12-d state and action, chunk 60, dim 512,
FFN 3200, 4 encoder layers, ResNet-18). A closed-loop step with temporal ensembling predicts a whole
chunk every step, so its work is the network's; ``work / throughput`` is the time no fp32 runtime can
beat on this core (issue #17 asks for <= 33 ms). Run it on an otherwise idle core.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch
from torch.utils.flop_counter import FlopCounterMode

from policy_speed import batch, make_policies


def flops(fn) -> int:
    with FlopCounterMode(display=False) as counter:
        fn()
    return int(counter.get_total_flops())


GEMM_LIBRARIES = ("torch", "numpy", "onednn")


def gemm_throughput(n: int, seconds: float = 3.0, library: str = "torch") -> float:
    """fp32 FLOP/s of ``n x n @ n x n`` on the current thread count (best of repeated calls): torch's
    ``@`` (MKL in PyTorch's wheels), numpy's ``@`` (OpenBLAS; threads from ``OMP_NUM_THREADS``), or
    oneDNN through PyTorch (``torch.ops.mkldnn._linear_pointwise``, what ``onednn_matmuls`` trains with)."""
    if library == "numpy":
        a, b = (np.random.default_rng(0).random((n, n), dtype=np.float32) for _ in range(2))
        product = lambda: a @ b  # noqa: E731
    elif library == "onednn":
        a, b = torch.randn(n, n), torch.randn(n, n)
        product = lambda: torch.ops.mkldnn._linear_pointwise(a, b, None, "none", [], "")  # noqa: E731
    else:
        a, b = torch.randn(n, n), torch.randn(n, n)
        product = lambda: a @ b  # noqa: E731
    for _ in range(3):
        product()
    best, t_end = float("inf"), time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        t = time.perf_counter()
        product()
        best = min(best, time.perf_counter() - t)
    return 2.0 * n**3 / best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--image-size", type=int, default=128)
    ap.add_argument("--chunk", type=int, default=60)
    ap.add_argument("--gemm", type=int, default=1024, help="SGEMM side for the throughput measurement")
    args = ap.parse_args()
    torch.set_num_threads(1)
    act, gc = make_policies(args.image_size, args.chunk)
    act.eval()
    gc.eval()
    obs = batch(1, args.image_size, args.chunk, with_action=False)
    obs["task"] = ["insert the peg"]
    with torch.inference_mode():
        f_act = flops(lambda: act.predict_action_chunk(dict(obs)))
        gc.reset()
        f_gc = flops(lambda: gc.select_action(dict(obs)))
        trunk = gc.model.backbone.trunk
        imgs = torch.cat([obs[k] for k in obs if k.startswith("observation.images")])
        f_trunk = flops(lambda: trunk(imgs))
    rates = {lib: gemm_throughput(args.gemm, library=lib) for lib in GEMM_LIBRARIES}
    peak = max(rates.values())
    print(f"machine: {platform.processor() or platform.machine()}, torch {torch.__version__}, 1 thread")
    print("| network | GFLOP per prediction | fp32 floor at this core's best SGEMM rate (ms) |")
    print("|---|---:|---:|")
    for name, f in (("ACT chunk prediction", f_act), ("G-CompACT closed-loop step", f_gc),
                    ("  of which the ResNet-18 trunk on both cameras", f_trunk)):
        print(f"| {name} | {f / 1e9:.2f} | {1000 * f / peak:.1f} |")
    print(f"\nsingle-thread SGEMM {args.gemm}x{args.gemm}, GFLOP/s: "
          + ", ".join(f"{lib} {r / 1e9:.1f}" for lib, r in rates.items())
          + f"; 33 ms would need {f_gc / 0.033 / 1e9:.1f} GFLOP/s ({f_gc / 0.033 / peak:.2f}x the best of them)")


if __name__ == "__main__":
    main()
