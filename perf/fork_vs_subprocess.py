"""The same ``lerobot-train`` as a subprocess and as a fork of the benchmark's preloaded server.

    HF_HUB_OFFLINE=1 MUJOCO_GL=egl python perf/fork_vs_subprocess.py BENCH_OUT REPORT [--method act] [--steps 200] [--repeats 2]
    HF_HUB_OFFLINE=1 MUJOCO_GL=egl python perf/fork_vs_subprocess.py --startup-only [--repeats 3]

``BENCH_OUT``: a benchmark ``--output-dir`` whose datasets exist; ``REPORT``: its ``results.md``, whose
``lerobot-train --policy.type=<method>`` command is rerun from ``BENCH_OUT`` with ``--steps`` steps
(into a temporary ``--output_dir``), one torch thread, alternating subprocess and fork ``--repeats``
times each. Prints wall and CPU seconds and LeRobot's logged ``updt_s``/``data_s`` per run: the fork
should save the start-up (imports) and leave the step as it was. First, the start-up alone:
``lerobot-eval --help`` the same way, ``--repeats`` times each (after the server has preloaded).
"""

from __future__ import annotations

import argparse
import os
import re
import shlex
import subprocess
import tempfile
import time
from pathlib import Path


def _run(mode: str, cmd: list[str], env: dict, log: Path, forks) -> tuple[int, float]:
    """``(exit code, CPU seconds)`` of ``cmd`` as a subprocess or as a fork, its output in ``log``."""
    if mode == "fork":
        return forks.run(cmd, env, log)
    with open(log, "w") as f:
        proc = subprocess.Popen(cmd, env=env, stdout=f, stderr=subprocess.STDOUT)
        _, status, usage = os.wait4(proc.pid, 0)
    return os.waitstatus_to_exitcode(status), usage.ru_utime + usage.ru_stime


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("bench_out", type=Path, nargs="?")
    ap.add_argument("report", type=Path, nargs="?")
    ap.add_argument("--startup-only", action="store_true", help="only the lerobot-eval --help comparison")
    ap.add_argument("--method", default="act", help="the policy type of the training command to rerun")
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--repeats", type=int, default=2)
    args = ap.parse_args()

    from lerobot_equicontact.benchmark.preload import Forks
    from lerobot_equicontact.benchmark.stages import base_env, bin_path
    from lerobot_equicontact.threads import thread_env

    if not args.startup_only and (args.bench_out is None or args.report is None):
        ap.error("BENCH_OUT and REPORT are needed unless --startup-only")
    env = {**os.environ, **base_env(), **thread_env(1)}
    forks = Forks({**base_env(), **thread_env(1)})
    forks.start()
    help_cmd = [bin_path("lerobot-eval"), "--help"]
    with tempfile.TemporaryDirectory() as tmp:
        _run("fork", help_cmd, env, Path(tmp) / "warm.log", forks)  # waits for the server's preload: not timed
    for i, mode in enumerate(["subprocess", "fork"] * args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            rc, cpu = _run(mode, help_cmd, env, Path(tmp) / "help.log", forks)
        print(f"lerobot-eval --help, {mode:>10s} (run {i + 1}): exit {rc}, wall {time.perf_counter() - t:.2f} s, "
              f"CPU {cpu:.2f} s", flush=True)
    if args.startup_only:
        return
    line = next(ln for ln in args.report.read_text().splitlines() if ln.startswith(f"lerobot-train --policy.type={args.method} "))
    words = shlex.split(line)
    drop = ("--steps", "--save_freq", "--log_freq", "--output_dir")
    base = [bin_path(words[0])] + [w for w in words[1:] if not w.startswith(drop)]
    os.chdir(args.bench_out)
    for i, mode in enumerate(["subprocess", "fork"] * args.repeats):
        with tempfile.TemporaryDirectory() as tmp:
            cmd = base + [f"--steps={args.steps}", f"--save_freq={args.steps}", f"--log_freq={max(1, args.steps // 4)}",
                          f"--output_dir={tmp}/train"]
            log = Path(tmp) / "train.log"
            t = time.perf_counter()
            rc, cpu = _run(mode, cmd, env, log, forks)
            wall = time.perf_counter() - t
            steps = re.findall(r"updt_s:([0-9.]+) data_s:([0-9.]+)", log.read_text())
        print(f"{mode:>10s} (run {i + 1}): exit {rc}, wall {wall:.1f} s, CPU {cpu:.1f} s, "
              f"updt_s/data_s {' '.join(f'{u}/{d}' for u, d in steps)}", flush=True)


if __name__ == "__main__":
    main()
