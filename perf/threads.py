"""Training-step time alone and beside one CPU-bound process, for two intra-op thread policies.

    python perf/threads.py [--steps 8]

Each measurement is a fresh child process that trains G-CompACT at the demo's sizes (two 64x64
wrist cameras, dim 128, FFN 512, 2+1 layers, chunk 30, batch 8, synthetic batch, the policy's own
optimizer preset) and reports the median step time. Thread policies:

* ``all cores``: ``OMP_NUM_THREADS`` = the number of cores (torch's default; the demo's training
  stage before ``lerobot_equicontact.threads``);
* ``stage_threads()``: what the demo, the benchmark and ``train-edf`` now choose when a stage
  starts (the idle cores, at least one);
* ``all cores, OMP_WAIT_POLICY=PASSIVE``: the alternative, OpenMP threads that sleep at barriers
  instead of spinning.

"beside a CPU hog": one ``while True: pass`` Python process runs during the measurement (started
before the child, as "another job on the machine"). Prints a Markdown table.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

from lerobot_equicontact.threads import stage_threads, thread_env

CHILD = r"""
import json, statistics, sys, time, torch
sys.path.insert(0, {perf!r})
from policy_speed import batch, make_policies
_, policy = make_policies(64, 30, dim_model=128, dim_feedforward=512, n_encoder_layers=2)
data = batch(8, 64, 30, with_action=True)
policy.train()
opt = policy.config.get_optimizer_preset().build(policy.get_optim_params())
def step():
    loss, _ = policy.forward(data); opt.zero_grad(); loss.backward(); opt.step()
step()
times = []
for _ in range({steps}):
    t = time.perf_counter(); step(); times.append(time.perf_counter() - t)
print(json.dumps({{"threads": torch.get_num_threads(), "median_s": statistics.median(times)}}))
"""


def measure(threads: int, steps: int, extra_env: dict | None = None) -> dict:
    code = CHILD.format(perf=os.path.dirname(os.path.abspath(__file__)), steps=steps)
    out = subprocess.run([sys.executable, "-c", code], env={**os.environ, **thread_env(threads), **(extra_env or {})},
                         capture_output=True, text=True, check=True).stdout
    return json.loads(out.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=8)
    args = ap.parse_args()
    os.environ.pop("OMP_NUM_THREADS", None)
    cores = os.cpu_count() or 1
    rows = []
    for hog in (False, True):
        proc = subprocess.Popen([sys.executable, "-c", "while True: pass"]) if hog else None
        try:
            if proc:
                time.sleep(1.0)
            for policy, threads, extra in (("all cores", cores, None), ("stage_threads()", stage_threads(), None),
                                           ("all cores, OMP_WAIT_POLICY=PASSIVE", cores, {"OMP_WAIT_POLICY": "PASSIVE"})):
                r = measure(threads, args.steps, extra)
                rows.append((policy, "beside a CPU hog" if hog else "alone", r["threads"], r["median_s"]))
                print(rows[-1], flush=True, file=sys.stderr)
        finally:
            if proc:
                proc.kill()
                proc.wait()
    alone = {p: s for p, where, _, s in rows if where == "alone"}
    print(f"{cores} cores, load average {os.getloadavg()[0]:.1f} at the end; median of {args.steps} steps\n")
    print("| thread policy | machine | threads | step (ms) | vs the same policy alone |")
    print("|---|---|---:|---:|---:|")
    for policy, where, threads, s in rows:
        print(f"| {policy} | {where} | {threads} | {s * 1e3:.0f} | {s / alone[policy]:.2f}x |")


if __name__ == "__main__":
    main()
