"""How many intra-op (OpenMP) threads a CPU-bound stage should use, decided when it starts.

PyTorch's OpenMP threads spin at every barrier waiting for each other. With one thread per core
and another CPU-bound process on the machine, one of them is preempted at almost every barrier and
the others wait for it: measured on the 2-core development machine, a G-CompACT training step took
2.2 s with two threads beside one busy process, against 0.49 s alone and 0.61 s with one thread
beside it (``perf/threads.py``). A stage therefore uses the cores that are idle when it starts:

* ``OMP_NUM_THREADS`` set by the user wins;
* otherwise ``cpu_count - busy``, at least 1, where ``busy`` is the number of other runnable
  processes, sampled a few times from ``/proc/stat`` (``procs_running``; the load average elsewhere).

Each stage decides again when it starts, so a long pipeline follows the machine's load between
stages, not within one. Standard library only.
"""

from __future__ import annotations

import os
import statistics
import time

THREAD_ENV_VARS = ("OMP_NUM_THREADS", "MKL_NUM_THREADS")


def busy_cores(samples: int = 5, interval_s: float = 0.04, stat_path: str = "/proc/stat") -> float:
    """Runnable processes other than this one, median of ``samples`` readings of ``/proc/stat``."""
    readings = []
    try:
        for i in range(samples):
            with open(stat_path) as f:
                for line in f:
                    if line.startswith("procs_running"):
                        readings.append(int(line.split()[1]) - 1)  # minus the reader itself
                        break
            if i + 1 < samples:
                time.sleep(interval_s)
    except OSError:
        readings = []
    if readings:
        return max(0.0, statistics.median(readings))
    try:
        return os.getloadavg()[0]
    except OSError:
        return 0.0


def stage_threads(cpu_count: int | None = None, busy: float | None = None) -> int:
    """Intra-op threads for a stage starting now (see the module docstring)."""
    user = os.environ.get("OMP_NUM_THREADS", "").strip()
    if user.isdigit() and int(user) > 0:
        return int(user)
    cores = cpu_count or os.cpu_count() or 1
    busy = busy_cores() if busy is None else busy
    return max(1, min(cores, cores - round(busy)))


def thread_env(threads: int) -> dict[str, str]:
    """Environment variables that give a child process ``threads`` intra-op threads."""
    return {name: str(threads) for name in THREAD_ENV_VARS}
