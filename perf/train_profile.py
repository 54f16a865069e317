"""Where a G-CompACT training step goes: forward, backward, the trunk's share, the optimizer.

    OMP_NUM_THREADS=1 python perf/train_profile.py [--threads 1] [--cpu-budget] [--ops 12]

Synthetic batch of 8 (``perf/policy_speed.py``'s shapes), medians of 3 after a warm-up. The
optimizer rows step the same gradients with ACT's ``adamw`` (PyTorch's per-tensor loop on CPU) and
G-CompACT's ``adamw_fused``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

import torch

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from policy_speed import CAMS, batch, make_policies, train_step_fn  # noqa: E402
from lerobot.policies.act.configuration_act import ACTConfig  # noqa: E402


def median_ms(fn, n: int = 3, clock=time.perf_counter) -> float:
    """Median of ``n`` calls after a warm-up, in ms of ``clock`` (``time.process_time``: CPU time)."""
    fn()
    times = []
    for _ in range(n):
        t = clock()
        fn()
        times.append(clock() - t)
    return statistics.median(times) * 1e3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cpu-budget", action="store_true", help="the demo's sizes instead of the paper's")
    ap.add_argument("--ops", type=int, default=0, metavar="N",
                    help="also print the N operators with the most self CPU time in one training step (torch.profiler)")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.cpu_budget:
        size, chunk, sizes = 64, 30, dict(dim_model=128, dim_feedforward=512, n_encoder_layers=2)
    else:
        size, chunk, sizes = 128, 60, dict(dim_model=512, dim_feedforward=3200, n_encoder_layers=4)
    _, policy = make_policies(size, chunk, **sizes)
    data = batch(8, size, chunk, with_action=True)
    policy.train()
    n_params = sum(p.numel() for p in policy.parameters() if p.requires_grad)

    def forward():
        return policy.forward(data)[0]

    rows = {"forward": median_ms(forward), "forward + backward": median_ms(lambda: forward().backward())}
    trunk = policy.model.backbone.trunk
    rows["of which the trunk, both cameras, forward + backward"] = median_ms(
        lambda: trunk(torch.cat([data[k] for k in CAMS])).sum().backward())
    for label, preset in (("optimizer step, adamw (ACT)", ACTConfig.get_optimizer_preset(policy.config)),
                          ("optimizer step, adamw_fused (G-CompACT)", policy.config.get_optimizer_preset())):
        optimizer = preset.build(policy.get_optim_params())
        rows[label] = median_ms(optimizer.step)
    print(f"{'CPU budget' if args.cpu_budget else 'paper'} sizes, {args.threads} thread(s), {n_params / 1e6:.1f} M "
          f"trainable parameters, batch 8, images 2x{size}^2\n")
    print("| part | ms |\n|---|---:|")
    for label, ms in rows.items():
        print(f"| {label} | {ms:.0f} |")
    if args.ops:
        from torch.profiler import ProfilerActivity, profile

        optimizer = policy.config.get_optimizer_preset().build(policy.get_optim_params())
        step = train_step_fn(policy, optimizer, data)
        step()
        with profile(activities=[ProfilerActivity.CPU]) as prof:
            step()
        print("\n| operator (one training step, G-CompACT's optimizer) | self CPU ms | calls |\n|---|---:|---:|")
        for ev in sorted(prof.key_averages(), key=lambda e: e.self_cpu_time_total, reverse=True)[:args.ops]:
            print(f"| {ev.key} | {ev.self_cpu_time_total / 1e3:.0f} | {ev.count} |")


if __name__ == "__main__":
    main()
