"""A run killed with SIGKILL at any moment, then run again, ends with the report of a run never killed."""

import os
import signal
import subprocess
import sys
import time

import pytest
from reports import report_without_timing

CMD = [sys.executable, "-m", "lerp.cli", "run", "--task", "CartPole-v1", "--preset", "smoke"]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean") / "run"
    res = subprocess.run([*CMD, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    return report_without_timing(out)


def kill_then_rerun(tmp_path, delay):
    out = tmp_path / f"killed-{delay}"
    proc = subprocess.Popen([*CMD, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    time.sleep(delay)
    if proc.poll() is None:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    res = subprocess.run([*CMD, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert not list(out.glob(".*.partial"))
    return report_without_timing(out)


def test_kill_then_rerun_equals_a_clean_run(clean, tmp_path):
    assert kill_then_rerun(tmp_path, 4.0) == clean


@pytest.mark.slow
@pytest.mark.parametrize("delay", [1.0, 2.0, 3.0, 5.0, 6.0, 7.0])
def test_kill_at_many_moments(clean, tmp_path, delay):
    assert kill_then_rerun(tmp_path, delay) == clean
