"""Intra-op threads chosen from the machine's load when a stage starts (``lerobot_equicontact.threads``)."""

from __future__ import annotations

import subprocess
import sys
import time

from lerobot_equicontact.threads import busy_cores, stage_threads, thread_env


def test_idle_cores_become_threads(monkeypatch):
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    assert stage_threads(cpu_count=2, busy=0) == 2
    assert stage_threads(cpu_count=2, busy=1) == 1
    assert stage_threads(cpu_count=2, busy=7) == 1  # never 0
    assert stage_threads(cpu_count=16, busy=3.4) == 13


def test_the_users_omp_num_threads_wins(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert stage_threads(cpu_count=2, busy=2) == 3
    monkeypatch.setenv("OMP_NUM_THREADS", "")
    assert stage_threads(cpu_count=2, busy=0) == 2
    assert thread_env(1) == {"OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1"}


#: a busy process at the lowest priority that ends by itself: it never starves the other tests
HOG = ("import os, sys, time\nos.nice(19)\nend = time.monotonic() + 6\nprint('spinning', flush=True)\n"
       "while time.monotonic() < end: pass")


def test_busy_processes_are_seen():
    hogs = [subprocess.Popen([sys.executable, "-c", HOG], stdout=subprocess.PIPE, text=True) for _ in range(2)]
    try:
        for h in hogs:  # both started (a loaded machine can take a while to start Python)
            assert h.stdout.readline().strip() == "spinning"
        time.sleep(0.2)
        assert busy_cores(samples=7) >= 2  # other tests may add load, never remove it
    finally:
        for h in hogs:
            h.kill()
            h.wait(timeout=30)
