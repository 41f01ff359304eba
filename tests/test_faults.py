"""Run folders under faults: damaged artifacts are named and rebuilt, a busy folder is refused, a full disk
loses nothing finished, nothing is ever unpickled, and paths read from a folder stay inside it."""

import errno
import json
import os
import pickle
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest
from reports import report_without_timing

from lerp.cli import main

SMOKE = ["--task", "CartPole-v1", "--preset", "smoke"]


@pytest.fixture(scope="module")
def clean(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean") / "run"
    assert main(["run", *SMOKE, "--out", str(out)]) == 0
    return out


def artifacts(run):
    """Every file a finished stage wrote, but the markers (whose damage is its own case)."""
    return sorted(p for stage in run.iterdir() if (stage / "DONE").exists()
                  for p in stage.rglob("*") if p.is_file() and p.name != "DONE")


def damage(path, how):
    data = path.read_bytes()
    if how == "truncate":
        path.write_bytes(data[: len(data) // 2])
    else:  # flip one byte in the middle
        i = len(data) // 2
        path.write_bytes(data[:i] + bytes([data[i] ^ 0xFF]) + data[i + 1:])


def one_error_line(capsys):
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("lerp: error:")]
    assert len(lines) == 1, err
    return lines[0]


def check_detected_and_mended(clean, tmp_path, capsys, rel, how):
    run = tmp_path / "run"
    shutil.copytree(clean, run)
    damage(run / rel, how)
    stage = rel.split("/")[0]
    assert main(["report", "--out", str(run)]) == 2
    line = one_error_line(capsys)
    assert rel in line and f"--redo {stage}" in line, line
    assert main(["run", "--out", str(run)]) == 2  # still refused, not trusted
    assert rel in one_error_line(capsys)
    assert not list(run.glob(".*.partial"))  # refused before any stage started
    assert main(["run", "--out", str(run), "--redo", stage]) == 0
    assert report_without_timing(run) == report_without_timing(clean)


@pytest.mark.parametrize("rel,how", [("reward/model.safetensors", "truncate"), ("pairs/pairs.npz", "flip"),
                                     ("demos/demos.npz", "truncate"), ("rl/policy.json", "flip"),
                                     ("eval/eval.json", "truncate")])
def test_damaged_artifact_is_named_then_rebuilt(clean, tmp_path, capsys, rel, how):
    check_detected_and_mended(clean, tmp_path, capsys, rel, how)


@pytest.mark.slow
def test_every_artifact_damaged_in_turn_is_detected(clean, tmp_path, capsys):
    """Each file of every finished stage, truncated and flipped in turn: the next command names it."""
    rels = [p.relative_to(clean).as_posix() for p in artifacts(clean)]
    for k, rel in enumerate(rels):
        for how in ("truncate", "flip"):
            run = tmp_path / f"r{k}-{how}"
            shutil.copytree(clean, run)
            if (run / rel).stat().st_size == 0:
                continue
            damage(run / rel, how)
            assert main(["report", "--out", str(run)]) == 2, rel
            assert rel in one_error_line(capsys)
            shutil.rmtree(run)


def test_overwrite_also_rebuilds_a_damaged_stage_and_what_depends_on_it(clean, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(clean, run)
    damage(run / "bc" / "policy.safetensors", "truncate")
    before = (run / "eval" / "eval.json").stat().st_mtime_ns
    assert main(["run", "--out", str(run), "--overwrite"]) == 0
    assert (run / "eval" / "eval.json").stat().st_mtime_ns != before  # rebuilt from the new BC
    assert report_without_timing(run) == report_without_timing(clean)


def test_a_second_process_on_a_busy_folder_is_refused_then_waits(tmp_path):
    """This process holds the folder's lock (as a running `lerp run` would): another is refused at once, naming
    the holder; with --wait it runs once the lock is released. No timing decides the outcome."""
    from lerp.pipeline.runs import RunFolder

    out = tmp_path / "busy"
    cmd = [sys.executable, "-m", "lerp.cli", "run", *SMOKE, "--out", str(out)]
    with RunFolder(out, "CartPole-v1", 0).lock():
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        waited = subprocess.Popen([*cmd, "--wait"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        time.sleep(1.0)
        assert waited.poll() is None
    assert second.returncode == 2, second.stderr
    assert f"in use by another lerp process (pid {os.getpid()}" in second.stderr
    assert "Traceback" not in second.stderr
    assert waited.wait(timeout=600) == 0, waited.stderr.read()[-2000:]
    assert (out / "eval" / "DONE").exists()


def test_the_lock_of_a_killed_process_is_taken_over(tmp_path):
    out = tmp_path / "stale"
    proc = subprocess.Popen([sys.executable, "-m", "lerp.cli", "run", *SMOKE, "--out", str(out)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 60
    while not (out / ".lock.json").exists() and time.time() < deadline:
        time.sleep(0.05)
    proc.kill()
    proc.wait()
    assert json.loads((out / ".lock.json").read_text())["pid"] == proc.pid  # its note is still there
    assert main(["run", *SMOKE, "--out", str(out)]) == 0


def test_full_disk_during_a_stage_loses_nothing_finished(clean, tmp_path, capsys, monkeypatch):
    import lerp.pipeline.stages as stages

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), "pairs.npz")

    out = tmp_path / "run"
    monkeypatch.setattr(stages, "save_npz", full)  # the pairs stage writes pairs.npz with it
    assert main(["run", *SMOKE, "--out", str(out)]) == 2
    line = one_error_line(capsys)
    assert "No space left on device" in line and "rerun" in line
    assert not list(out.glob(".*.partial"))
    done = sorted(p.parent.name for p in out.glob("*/DONE"))
    assert done == ["bc", "demonstrator", "demos", "rollouts", "unseen"]
    monkeypatch.undo()
    assert main(["run", "--out", str(out)]) == 0
    assert report_without_timing(out) == report_without_timing(clean)


def test_unwritable_output_folder_is_one_error_line(tmp_path, capsys):
    if os.geteuid() == 0:
        pytest.skip("root writes everywhere")
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o500)
    try:
        assert main(["run", *SMOKE, "--out", str(ro / "run")]) == 2
        assert "Permission denied" in one_error_line(capsys)
    finally:
        ro.chmod(0o700)


def test_nothing_is_unpickled(clean, tmp_path, capsys):
    demos = tmp_path / "pickled.npz"
    np.savez(demos, obs=np.array([object()] * 3, dtype=object), acts=np.zeros(2), lengths=np.array([2]))
    assert main(["bc", *SMOKE, "--demos", str(demos), "--out", str(tmp_path / "a")]) == 2
    assert "pickled" in one_error_line(capsys)
    run = tmp_path / "run"
    shutil.copytree(clean, run)
    (run / "reward" / "model.safetensors").write_bytes(pickle.dumps({"weights": [1, 2, 3]}))
    (run / "reward" / "DONE").write_text(json.dumps({"seconds": 1.0}))  # a marker without checksums
    assert main(["run", "--out", str(run), "--redo", "rl"]) == 2  # PPO loads the reward model
    assert "not a readable safetensors file" in one_error_line(capsys)


def test_paths_read_from_a_run_folder_stay_inside_it(clean, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(clean, run)
    info = json.loads((run / "demonstrator" / "demonstrator.json").read_text())
    info["demonstrator"] = "../../../../etc"
    (run / "demonstrator" / "demonstrator.json").write_text(json.dumps(info))
    (run / "demonstrator" / "DONE").write_text(json.dumps({"seconds": 1.0}))  # a marker without checksums
    assert main(["run", "--out", str(run), "--redo", "demos"]) == 2
    assert "leaves it" in one_error_line(capsys)


def test_a_folder_that_cannot_be_written_is_one_error_line(tmp_path, capsys, monkeypatch):
    """As a read-only run folder answers (injected: as root, chmod does not stop writes)."""
    import lerp.pipeline.runs as runs

    def refuse(path, obj, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(path))

    monkeypatch.setattr(runs, "write_json", refuse)
    assert main(["run", *SMOKE, "--out", str(tmp_path / "run")]) == 2
    line = one_error_line(capsys)
    assert "Permission denied" in line and "run.json" in line


def test_a_finished_partial_made_before_its_input_was_rebuilt_is_redone(clean, tmp_path):
    """`pairs` finished but was not renamed into place (a kill just then); the next command rebuilds the
    rollouts it reads (`--redo rollouts`): the old partial is not put in place, pairs is made again, and so is
    everything after it. Without the input's rebuild it would be put in place (test_runs)."""
    import time

    run = tmp_path / "run"
    shutil.copytree(clean, run)
    os.replace(run / "pairs", run / ".pairs.partial")  # as a kill between the marker and the rename leaves it
    old = (run / ".pairs.partial" / "pairs.npz").stat().st_mtime_ns
    reward_before = (run / "reward" / "DONE").stat().st_mtime_ns
    time.sleep(0.01)
    assert main(["run", "--out", str(run), "--redo", "rollouts"]) == 0
    assert (run / "pairs" / "pairs.npz").stat().st_mtime_ns != old  # made again, from the new rollouts
    assert (run / "reward" / "DONE").stat().st_mtime_ns != reward_before
    assert not (run / ".pairs.partial").exists()
    assert report_without_timing(run) == report_without_timing(clean)
