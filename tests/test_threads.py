"""Intra-op threads chosen from the machine's load when a stage starts (``lerobot_equicontact.threads``)."""

from __future__ import annotations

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


def test_busy_cores_reads_procs_running_without_the_reader(tmp_path):
    stat = tmp_path / "stat"
    stat.write_text("cpu  1 2 3 4\nctxt 99\nprocs_running 4\nprocs_blocked 0\n")
    assert busy_cores(samples=3, interval_s=0.0, stat_path=str(stat)) == 3
    stat.write_text("procs_running 1\n")
    assert busy_cores(samples=1, stat_path=str(stat)) == 0
    assert busy_cores(samples=1, stat_path=str(tmp_path / "missing")) >= 0  # falls back to the load average
