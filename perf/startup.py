"""Start-up cost: what each command pays before it does its work, and what the plugin adds to LeRobot's CLIs.

    HF_HUB_OFFLINE=1 MUJOCO_GL=egl python perf/startup.py [--repeats 3]

Every command runs in a fresh subprocess of this interpreter; each number is the median wall time
of ``--repeats`` runs. Three tables:

1. ``lerobot-equicontact`` answers that need no data: ``--help``, every subcommand's ``--help``,
   user errors (a bad flag, a missing path, a bad value), and ``import lerobot_equicontact``.
2. The data and perception commands on tiny inputs (collect 1 episode, convert it, train-edf 2
   steps): their total import time (``python -X importtime``, sum of the top-level imports; median
   of the repeats, collect once) beside LeRobot's own ``import lerobot.datasets`` (median), and
   whether ``lerobot.policies`` was imported.
3. LeRobot's CLIs (``--help``) with the plugin discovered and with it hidden from LeRobot's
   discovery (``importlib.metadata.distributions`` filtered), run alternately.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

BIN = Path(sys.executable).parent
ENV = {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def wall(cmd: list[str], repeats: int) -> tuple[float, int]:
    times, rc = [], 0
    for _ in range(repeats):
        t = time.perf_counter()
        rc = subprocess.run(cmd, capture_output=True, env=ENV).returncode
        times.append(time.perf_counter() - t)
    return statistics.median(times), rc


def import_seconds(cmd: list[str]) -> tuple[float, bool, int]:
    """Sum of top-level import times of ``python -X importtime <cmd>``, whether lerobot.policies loaded."""
    probe = ("import runpy, sys, atexit\n"
             "atexit.register(lambda: print('POLICIES=' + str('lerobot.policies' in sys.modules)))\n"
             "sys.argv = ['lerobot-equicontact', *sys.argv[1:]]\n"
             "from lerobot_equicontact.cli.main import main\n"
             "sys.exit(main())\n")
    out = subprocess.run([sys.executable, "-X", "importtime", "-c", probe, *cmd], capture_output=True, text=True,
                         env=ENV)
    total = top_level_import_us(out.stderr)
    return total / 1e6, "POLICIES=True" in out.stdout, out.returncode


def top_level_import_us(importtime_stderr: str) -> int:
    """Sum of the cumulative times of the top-level imports in ``-X importtime`` output (microseconds)."""
    total = 0
    for line in importtime_stderr.splitlines():
        parts = line.split("|")
        if line.startswith("import time:") and len(parts) == 3 and parts[1].strip().isdigit():
            if parts[2].startswith(" ") and not parts[2].startswith("  "):
                total += int(parts[1])
    return total


HIDE = """
import importlib.metadata as md, sys
hide = {hide}
if hide:
    orig = md.distributions
    md.distributions = lambda *a, **k: [d for d in orig(*a, **k) if "equicontact" not in (d.metadata.get("Name") or "")]
sys.argv = ["lerobot-{name}", "--help"]
from lerobot.scripts.lerobot_{module} import main
try:
    main()
except SystemExit:
    pass
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    r = args.repeats
    eq = str(BIN / "lerobot-equicontact")
    print(f"{os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} at start\n")

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "exists").mkdir()
        print("| answer that needs no data | exit | seconds |\n|---|---:|---:|")
        rows = [
            ("import lerobot_equicontact", [sys.executable, "-c", "import lerobot_equicontact"]),
            ("lerobot-equicontact --help", [eq, "--help"]),
            *[(f"lerobot-equicontact {c} --help", [eq, c, "--help"])
              for c in ("info", "collect", "convert", "demo", "train-edf", "benchmark")],
            ("bad flag: collect --bogus", [eq, "collect", "--bogus"]),
            ("missing path: convert --root <missing>",
             [eq, "convert", "--repo-id", "local/x", "--root", str(tmp / "missing"), "--output-repo-id", "local/y"]),
            ("existing output: collect --root <exists>",
             [eq, "collect", "--output-repo-id", "local/x", "--root", str(tmp / "exists"), "--episodes", "1"]),
            ("bad value: collect --episodes 0",
             [eq, "collect", "--output-repo-id", "local/x", "--root", str(tmp / "new"), "--episodes", "0"]),
            ("bad value: benchmark --rows nope", [eq, "benchmark", "--rows", "nope", "--output-dir", str(tmp / "b")]),
        ]
        for name, cmd in rows:
            sec, rc = wall(cmd, r)
            print(f"| `{name}` | {rc} | {sec:.2f} |")

        print("\n| command (tiny input) | imports, s | `lerobot.policies` imported |\n|---|---:|---|")
        base_s = statistics.median(
            top_level_import_us(subprocess.run([sys.executable, "-X", "importtime", "-c", "import lerobot.datasets"],
                                               capture_output=True, text=True, env=ENV).stderr) / 1e6
            for _ in range(r))
        print(f"| `import lerobot.datasets` (LeRobot alone) | {base_s:.2f} | - |")
        world = tmp / "world"
        for name, cmd in (
            ("collect (1 episode, floating, 32 px)", ["collect", "--output-repo-id", "local/w", "--root", str(world),
                                                      "--episodes", "1", "--variant", "floating", "--image-size", "32"]),
            ("convert (that episode)", ["convert", "--repo-id", "local/w", "--root", str(world),
                                        "--output-repo-id", "local/e", "--output-root", str(tmp / "ee")]),
            ("train-edf (2 steps)", ["train-edf", "--output-dir", str(tmp / "edf"), "--num-scenes", "2", "--steps",
                                     "2", "--source", "synthetic", "--no-eval"]),
        ):
            runs = []
            for i in range(r if name.startswith("convert") or name.startswith("train-edf") else 1):
                runs.append(import_seconds(cmd))
                shutil.rmtree(tmp / "ee", ignore_errors=True)
                shutil.rmtree(tmp / "edf", ignore_errors=True)
            sec, policies, rc = statistics.median(x[0] for x in runs), any(x[1] for x in runs), max(x[2] for x in runs)
            print(f"| `{name}`{'' if rc == 0 else f' (exit {rc})'} | {sec:.2f} | {policies} |")

    print("\n| LeRobot CLI | with the plugin, s | plugin hidden, s | ratio |\n|---|---:|---:|---:|")
    for name in ("calibrate", "teleoperate", "replay", "record", "train", "eval"):
        module = name.replace("-", "_")
        with_p, without = [], []
        for _ in range(r):
            for hide, acc in ((False, with_p), (True, without)):
                code = textwrap.dedent(HIDE).format(hide=hide, name=name, module=module)
                t = time.perf_counter()
                subprocess.run([sys.executable, "-c", code], capture_output=True, env=ENV)
                acc.append(time.perf_counter() - t)
        a, b = statistics.median(with_p), statistics.median(without)
        print(f"| `lerobot-{name} --help` | {a:.2f} | {b:.2f} | {a / b:.2f}x |")
    print(f"\nload average {os.getloadavg()[0]:.2f} at the end")


if __name__ == "__main__":
    main()
