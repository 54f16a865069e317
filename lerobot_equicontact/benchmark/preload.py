"""Stage commands run as forks of one process that has imported LeRobot once.

Every ``lerobot-eval`` and ``lerobot-train`` of the benchmark spends about 7 s of one core importing
torch, transformers, torchvision and LeRobot before it reads its first flag (``perf/startup.py``;
``python -X importtime``). Over the small budget's 17 LeRobot stages that is about two minutes of
CPU. Here the standard library's ``forkserver`` imports them once (:data:`PRELOAD`), and each stage
is a fork of that server running the command's own console-script entry point with the command's
``argv``: the same code with the same flags, only without the import. What a stage reads from its
environment at run time (threads, ``MUJOCO_GL``) is set in the fork before the entry point runs;
what libraries read at import time (``HF_HUB_OFFLINE``, ``WANDB_MODE``) is set before the server
starts (:func:`Forks.start`).

A command whose first word is not an installed console script runs as a plain subprocess
(:mod:`.stages`).
"""

from __future__ import annotations

import importlib
import os
import resource
import sys
import threading
from importlib.metadata import entry_points
from pathlib import Path

#: what the server imports once (``set_forkserver_preload`` skips one that fails to import: the
#: stage then imports it itself and reports what fails)
PRELOAD = (
    "torch",
    "mujoco",
    "lerobot.scripts.lerobot_eval",
    "lerobot.scripts.lerobot_train",
    "lerobot_equicontact.benchmark.preload",
)


def console_script(cmd0: str):
    """The entry point object of console script ``cmd0`` (a name or a path to it), or None."""
    name = Path(cmd0).name
    found = entry_points(group="console_scripts", name=name)
    return next(iter(found), None)


def _run_stage(entry: str, argv: list[str], env: dict[str, str], log: str | None, usage_w) -> None:
    """In the fork: the stage's environment and output, then its entry point; sends back the CPU
    seconds of the fork and its children."""
    try:
        os.environ.clear()
        os.environ.update(env)
        if log is not None:
            fd = os.open(log, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            os.dup2(fd, 1)
            os.dup2(fd, 2)
            os.close(fd)
        threads = env.get("OMP_NUM_THREADS", "")
        if threads.isdigit() and int(threads) > 0:
            import torch

            torch.set_num_threads(int(threads))
        sys.argv = list(argv)
        module, _, attr = entry.partition(":")
        fn = importlib.import_module(module)
        for part in attr.split("."):
            fn = getattr(fn, part)
        rc = fn()
        if rc not in (None, 0):
            sys.exit(rc)
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        me, kids = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
        usage_w.send(me.ru_utime + me.ru_stime + kids.ru_utime + kids.ru_stime)
        usage_w.close()


class Forks:
    """Starts stages as forks of a ``forkserver`` that preloaded :data:`PRELOAD`.

    ``base_env``: variables read at import time, in the server's environment (not in this process's).
    Each fork then runs with the environment :meth:`run` gives it. Thread-safe: stages may start
    from several threads.
    """

    def __init__(self, base_env: dict[str, str]) -> None:
        import multiprocessing as mp

        self._ctx = mp.get_context("forkserver")
        self._base_env = dict(base_env)
        self._lock = threading.Lock()
        self._started = False

    def start(self) -> None:
        """Start the server now (it imports :data:`PRELOAD`, about 7 s of one core)."""
        with self._lock:
            if self._started:
                return
            from multiprocessing import forkserver

            self._ctx.set_forkserver_preload(list(PRELOAD))
            saved = dict(os.environ)
            os.environ.update(self._base_env)  # inherited by the server only: restored below
            try:
                forkserver.ensure_running()
            finally:
                os.environ.clear()
                os.environ.update(saved)
            self._started = True

    @staticmethod
    def can_run(cmd: list[str]) -> bool:
        """Whether ``cmd`` starts with an installed console script (else: run it as a subprocess)."""
        return bool(cmd) and console_script(cmd[0]) is not None

    def server_cpu_s(self) -> float | None:
        """CPU seconds the server has used so far (its preload, the forks' set-up), from ``/proc``;
        None if it was not started or cannot be read."""
        from multiprocessing import forkserver

        pid = getattr(getattr(forkserver, "_forkserver", None), "_forkserver_pid", None)
        if not self._started or pid is None:
            return None
        try:
            fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
            return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except (OSError, ValueError, IndexError):
            return None

    def run(self, cmd: list[str], env: dict[str, str], log: Path | None, entry: str | None = None) -> tuple[int, float]:
        """Run ``cmd`` as a fork with exactly the environment ``env``, its output appended to ``log``
        (None: this process's stdout); ``(exit code, CPU seconds)``. ``entry`` (``"module:function"``)
        defaults to the entry point of console script ``cmd[0]`` (:meth:`can_run`)."""
        if entry is None:
            ep = console_script(cmd[0])
            if ep is None:
                raise ValueError(f"{cmd[0]}: not an installed console script")
            entry = ep.value
        self.start()
        usage_r, usage_w = self._ctx.Pipe(duplex=False)
        proc = self._ctx.Process(target=_run_stage, args=(entry, list(cmd), env,
                                                          None if log is None else str(log), usage_w))
        proc.start()
        usage_w.close()
        try:
            proc.join()
        except BaseException:
            proc.terminate()
            proc.join(10)
            raise
        cpu = usage_r.recv() if usage_r.poll() else 0.0
        usage_r.close()
        return proc.exitcode, float(cpu)
