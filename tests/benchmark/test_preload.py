"""Stages as forks of the preloaded server (benchmark/preload.py): the command's argv, exactly its
environment, its output in the log, its exit code and its CPU time, as a subprocess would have them."""

from __future__ import annotations

import os
import signal
import sys
import time

import pytest

from lerobot_equicontact.benchmark.preload import Forks, console_script
from lerobot_equicontact.benchmark.stages import base_env, bin_path, run_timed

pytestmark = pytest.mark.skipif(sys.platform == "win32", reason="no forkserver")


@pytest.fixture(scope="module")
def forks():
    f = Forks(base_env())
    f.start()
    return f


def _timeit(statement: str) -> list[str]:
    return ["timeit", "-n", "1", "-r", "1", "-s", "import os, sys, time", statement]


def test_a_fork_gets_exactly_its_environment_argv_and_log(forks, tmp_path, monkeypatch):
    monkeypatch.setenv("EQUICONTACT_ONLY_IN_PARENT", "1")
    log = tmp_path / "stage.log"
    log.write_text("$ header\n")
    env = {"PATH": os.environ["PATH"], "EQUICONTACT_X": "42"}
    rc, cpu = forks.run(_timeit("print(os.environ.get('EQUICONTACT_X'), os.environ.get('EQUICONTACT_ONLY_IN_PARENT', "
                                "'absent'), sys.argv[0], flush=True)"), env, log, entry="timeit:main")
    assert rc == 0 and cpu >= 0.0
    lines = log.read_text().splitlines()
    assert lines[0] == "$ header"  # appended, not overwritten
    assert lines[1] == "42 absent timeit"


def test_a_failing_fork_returns_its_exit_code_and_counts_its_cpu(forks, tmp_path):
    log = tmp_path / "stage.log"
    rc, _ = forks.run(_timeit("raise RuntimeError('boom')"), {"PATH": os.environ["PATH"]}, log, entry="timeit:main")
    assert rc == 1 and "RuntimeError: boom" in log.read_text()
    rc, cpu = forks.run(_timeit("t = time.process_time()\nwhile time.process_time() - t < 0.5: pass"),
                        {"PATH": os.environ["PATH"]}, log, entry="timeit:main")
    assert rc == 0 and 0.45 < cpu < 5.0


def test_a_console_script_stage_runs_as_a_fork_with_its_one_line_error(forks, tmp_path):
    cmd = [bin_path("lerobot-equicontact"), "collect", "--output-repo-id", "local/x", "--root", str(tmp_path / "x"),
           "--episodes", "0"]
    assert forks.can_run(cmd) and console_script(cmd[0]) is not None and not forks.can_run(["/bin/true"])
    log = tmp_path / "collect.log"
    with pytest.raises(SystemExit, match=r"exit 2"):
        run_timed(cmd, log=log, stage="test", forks=forks)
    text = log.read_text()
    assert text.startswith("$ ") and "--episodes" in text and "Traceback" not in text
    assert not (tmp_path / "x").exists()
    # a command that is not a console script runs as a subprocess, as before
    assert run_timed(["/bin/true"], log=log, stage="test", forks=forks)[0] >= 0.0


def test_an_interrupt_while_waiting_stops_the_fork(forks, tmp_path):
    log = tmp_path / "sleep.log"

    def interrupt(*_):
        raise KeyboardInterrupt

    old = signal.signal(signal.SIGALRM, interrupt)
    signal.alarm(3)
    try:
        with pytest.raises(KeyboardInterrupt):
            forks.run(_timeit("print(os.getpid(), flush=True); time.sleep(60)"), {"PATH": os.environ["PATH"]}, log,
                      entry="timeit:main")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    pid = int(log.read_text().split()[0])
    deadline = time.time() + 10
    while time.time() < deadline:
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            break
        time.sleep(0.1)
    else:
        pytest.fail(f"the fork {pid} still runs after the interrupt")
