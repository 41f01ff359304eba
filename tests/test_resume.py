"""A run killed with SIGKILL between or inside its stages, then run again, ends with the report of a run never
killed."""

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


def kill_then_rerun(tmp_path, after):
    """SIGKILL the run as soon as stage ``after`` is finished (the next stage has begun or is about to), then
    run it again. The point is named, not timed: a machine's speed does not move it, and the kill lands before
    the learner's first snapshot (a resumed learner is another run, said in its report's notes)."""
    out = tmp_path / f"killed-after-{after}"
    proc = subprocess.Popen([*CMD, "--out", str(out)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 600
    while not (out / after / "DONE").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    assert proc.poll() is None, "the run ended before the kill"
    os.kill(proc.pid, signal.SIGKILL)
    assert proc.wait() == -signal.SIGKILL
    assert not (out / "eval" / "DONE").exists()
    res = subprocess.run([*CMD, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert not list(out.glob(".*.partial"))
    return report_without_timing(out)


def test_kill_then_rerun_equals_a_clean_run(clean, tmp_path):
    assert kill_then_rerun(tmp_path, "bc") == clean


@pytest.mark.slow
@pytest.mark.parametrize("after", ["demonstrator", "demos", "unseen", "rollouts", "pairs"])
def test_kill_at_many_moments(clean, tmp_path, after):
    assert kill_then_rerun(tmp_path, after) == clean
