"""Pipeline stages as subprocesses: LeRobot's CLIs run with the exact command printed first, and
what ``lerobot-eval`` writes (``eval_info.json``) read back.

Used by the benchmark runner (:mod:`.runner`) and by ``lerobot-equicontact demo``. Standard library
only: importing this module stays cheap.
"""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path


def bin_path(name: str) -> str:
    """The console script installed next to this interpreter (works without an activated venv)."""
    candidate = Path(sys.executable).with_name(name)
    return str(candidate) if candidate.exists() else name


def format_command(cmd: list[str]) -> str:
    return " ".join(shlex.quote(c) for c in cmd)


def run(cmd: list[str], log: Path | None = None, stage: str = "demo", extra_env: dict | None = None) -> float:
    """Run ``cmd`` (printed first); raise ``SystemExit`` naming the stage if it fails. Returns seconds.

    ``log``: append the command and its output there instead of the terminal.
    """
    return run_timed(cmd, log=log, stage=stage, extra_env=extra_env)[0]


def base_env() -> dict[str, str]:
    """What every stage runs with, on top of the caller's environment (LeRobot reads these at import)."""
    return {"HF_HUB_OFFLINE": os.environ.get("HF_HUB_OFFLINE", "1"),
            "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), "WANDB_MODE": "disabled"}


def run_timed(cmd: list[str], log: Path | None = None, stage: str = "demo", extra_env: dict | None = None,
              forks=None) -> tuple[float, float]:
    """:func:`run` returning ``(wall seconds, CPU seconds of the child process tree)``.

    The CPU time comes from ``os.wait4`` on the child (user + system of it and its waited-for
    descendants), so stages running in parallel threads are timed separately. ``forks``: a
    :class:`.preload.Forks`; a console-script command then runs as a fork of its preloaded server
    (the CPU time measured in the fork), anything else as a subprocess.
    """
    print("\n$ " + format_command(cmd), flush=True)
    env = {**os.environ, **base_env(), **(extra_env or {})}
    t = time.perf_counter()
    f = None
    if log is not None:
        log.parent.mkdir(parents=True, exist_ok=True)
        f = open(log, "a")
        f.write("$ " + format_command(cmd) + "\n")
        f.flush()
    try:
        if forks is not None and forks.can_run(cmd):
            if f is not None:  # the fork appends to the log itself
                f.close()
                f = None
            returncode, cpu = forks.run(cmd, env, log)
        else:
            proc = subprocess.Popen(cmd, env=env, stdout=f, stderr=subprocess.STDOUT if f is not None else None)
            _, status, usage = os.wait4(proc.pid, 0)
            returncode, cpu = os.waitstatus_to_exitcode(status), usage.ru_utime + usage.ru_stime
    finally:
        if f is not None:
            f.close()
    if returncode != 0:
        where = f" (output in {log})" if log is not None else ""
        raise SystemExit(f"{stage}: stage failed (exit {returncode}): {' '.join(cmd[:2])} ...{where}")
    dt = time.perf_counter() - t
    print(f"   ({stage}: {dt:.0f} s)", flush=True)
    return dt, cpu


def read_success(eval_dir: Path) -> tuple[int, int]:
    """(successes, episodes) from the ``eval_info.json`` that ``lerobot-eval`` writes."""
    info = json.loads((eval_dir / "eval_info.json").read_text())
    successes = [bool(s) for task in info.get("per_task", []) for s in task["metrics"]["successes"]]
    if successes:
        return sum(successes), len(successes)
    overall = info["overall"]
    n = int(overall["n_episodes"])
    return round(float(overall["pc_success"]) * n / 100.0), n


def read_episodes(eval_dir: Path) -> list[dict]:
    """Per-episode rows ``{episode, seed, success, sum_reward, max_reward}`` from ``eval_info.json``
    (the wiping task's ``max_reward`` is the episode's final erased fraction).

    LeRobot 0.6.1 writes ``per_task[i].metrics.successes`` (one bool per episode, in rollout
    order); episode ``i`` of a run started with ``--seed=s`` used env seed ``s + i``.
    """
    info = json.loads((eval_dir / "eval_info.json").read_text())
    rows: list[dict] = []
    for task in info.get("per_task", []):
        m = task["metrics"]
        nan = [float("nan")] * len(m["successes"])
        for s, r, top in zip(m["successes"], m.get("sum_rewards") or nan, m.get("max_rewards") or nan):
            rows.append({"episode": len(rows), "success": bool(s), "sum_reward": float(r), "max_reward": float(top)})
    if not rows and "per_episode" in info:
        for ep in info["per_episode"]:
            rows.append({"episode": int(ep["episode_ix"]), "success": bool(ep["success"]),
                         "sum_reward": float(ep["sum_reward"]), "max_reward": float(ep.get("max_reward", float("nan"))),
                         "seed": ep.get("seed")})
    if not rows:
        raise ValueError(f"{eval_dir / 'eval_info.json'}: no per-episode successes found (not a lerobot-eval output?).")
    return rows


def gcompact_backend(device: str) -> str:
    """What runs G-CompACT's network in the evaluations: ONNX Runtime on the CPU when it is installed
    (the ``fast`` extra; the same actions to ~1e-6, the network in about 0.6x and an env step in about
    0.8x the time at the CPU budgets' sizes, docs/benchmarks.md), PyTorch otherwise. LeRobot's ACT baselines always run PyTorch."""
    import importlib.util

    return "onnxruntime" if device == "cpu" and importlib.util.find_spec("onnxruntime") else "torch"
