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


def _lines(stream, n, timeout):
    """Up to ``n`` lines of a child's output, as many as come within ``timeout`` seconds (none: a silent child)."""
    import selectors

    out, buffer, deadline = [], "", time.time() + timeout
    with selectors.DefaultSelector() as sel:
        sel.register(stream, selectors.EVENT_READ)
        while len(out) < n and time.time() < deadline:
            if not sel.select(timeout=max(deadline - time.time(), 0)):
                break
            chunk = os.read(stream.fileno(), 4096).decode()
            if not chunk:
                break
            buffer += chunk
            *done, buffer = buffer.split("\n")
            out += [ln + "\n" for ln in done]
    return out[:n] + [""] * (n - len(out))


def test_a_second_process_on_a_busy_folder_is_refused_then_waits(tmp_path):
    """This process holds the folder's lock (as a running `lerp run` would): another is refused at once, naming
    the holder; with --wait it runs once the lock is released. No timing decides the outcome."""
    from lerp.pipeline.runs import RunFolder

    out = tmp_path / "busy"
    cmd = [sys.executable, "-m", "lerp.cli", "run", *SMOKE, "--out", str(out)]
    with RunFolder(out, "CartPole-v1", 0).lock():
        second = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
        waited = subprocess.Popen([*cmd, "--wait"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        said = _lines(waited.stdout, 2, timeout=120)  # its run folder, then that it waits (not silent)
        assert waited.poll() is None
    assert said[0].startswith("run folder: ")
    assert f"in use by another lerp process (pid {os.getpid()}" in said[1] and "waiting for it" in said[1], said
    assert second.returncode == 2, second.stderr
    assert f"in use by another lerp process (pid {os.getpid()}" in second.stderr
    assert "Traceback" not in second.stderr
    stdout, stderr = waited.communicate(timeout=600)
    assert waited.returncode == 0, stderr[-2000:]
    assert stdout.startswith("[lerp ") and "is free after" in stdout.splitlines()[0]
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


def leftovers(run):
    """Temp files and half-made folders anywhere in a run folder (what a failed write must not leave)."""
    return sorted(str(p.relative_to(run)) for p in run.rglob("*")
                  if ".tmp" in p.name or p.name.endswith(".partial") or p.name.endswith(".snapshot.tmp"))


def intact(run):
    """The finished stages of a run folder, each checked against the checksums of its marker."""
    from lerp.pipeline.runs import stage_damage

    done = sorted(p.parent.name for p in run.glob("*/DONE"))
    assert all(stage_damage(run, s) is None for s in done), [stage_damage(run, s) for s in done]
    return done


def _safetensors_full(*args, **kwargs):
    from safetensors import SafetensorError

    raise SafetensorError("Error while serializing: I/O error: No space left on device (os error 28)")


def _os_full(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


def _half_then_full(real, method=False):
    """A writer (``method``: a method, its first argument the object) that writes half of what it would to the path it
    was given, then finds the disk full."""
    def write(*args, **kwargs):
        real(*args, **kwargs)
        target = args[1] if method else args[0]
        path = os.fspath(target) if isinstance(target, str | os.PathLike) else target.name  # a path or a file
        for candidate in (path, path + ".npz"):
            if os.path.exists(candidate):
                with open(candidate, "r+b") as f:
                    f.truncate(os.path.getsize(candidate) // 2)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    return write


def _inject(monkeypatch, where):
    """Make one of the writers of a stage, of its snapshot or of the report fail as a full disk does; the command
    (on a copy of a finished run) that meets the failure."""
    import matplotlib.figure
    import numpy as np

    import lerp.algorithms.snapshot as snapshot
    import lerp.io as lerp_io
    import lerp.nets as nets

    if where == "safetensors-error":  # safetensors reports a full disk as its own error type, not an OSError
        monkeypatch.setattr(nets, "save_file", _safetensors_full)
        return ["--redo", "bc"]
    if where == "safetensors-oserror":
        monkeypatch.setattr(nets, "save_file", _os_full)
        return ["--redo", "bc"]
    if where == "snapshot":  # the learner's snapshot: the last good one stays, no temp folder
        monkeypatch.setattr(snapshot, "save_file", _safetensors_full)
        return ["--redo", "rl"]
    if where == "demonstrator-snapshot":  # its second snapshot: the first stays, whole, and no temp folder
        real, calls = snapshot.save_file, []

        def second_full(*args, **kwargs):
            calls.append(args)
            return real(*args, **kwargs) if len(calls) == 1 else _safetensors_full()

        monkeypatch.setattr(snapshot, "save_file", second_full)
        return ["--redo", "demonstrator"]
    if where == "npz":
        monkeypatch.setattr(np, "savez_compressed", _half_then_full(np.savez_compressed))
        return ["--redo", "rollouts"]
    if where == "json-marker":  # the fsyncs before the marker: the stage's files written, its DONE not
        monkeypatch.setattr(lerp_io, "_fsync", _os_full)
        return ["--redo", "pairs"]
    if where == "png":  # the report's plots
        monkeypatch.setattr(matplotlib.figure.Figure, "savefig",
                            _half_then_full(matplotlib.figure.Figure.savefig, method=True))
        return None
    raise AssertionError(where)


@pytest.mark.parametrize("where", ["safetensors-error", "safetensors-oserror", "snapshot", "demonstrator-snapshot",
                                   "npz", "json-marker", "png"])
def test_a_failed_write_is_one_line_leaves_no_temp_file_and_loses_nothing_finished(clean, tmp_path, capsys,
                                                                                    monkeypatch, where):
    run = tmp_path / "run"
    shutil.copytree(clean, run)
    before = {s: (run / s / "DONE").stat().st_mtime_ns for s in intact(run)}
    redo = _inject(monkeypatch, where)
    argv = ["run", "--out", str(run), *redo] if redo else ["report", "--out", str(run)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.startswith("lerp: error:")]
    assert len(lines) == 1 and "No space left on device" in lines[0] and "rerun" in lines[0], err
    assert "Traceback" not in err and "Exception in thread" not in err, err
    assert leftovers(run) == []
    assert intact(run) == sorted(before)  # every finished stage still there, untouched
    assert {s: (run / s / "DONE").stat().st_mtime_ns for s in before} == before
    if where == "demonstrator-snapshot":  # the snapshot before the failed one, its checkpoints included
        from lerp.algorithms import snapshot

        snap = run / ".demonstrator.snapshot"
        state = json.loads((snap / "state.json").read_text())
        assert state["timesteps"] == 1024 and len(state["kept"]["checkpoints"]["saved"]) == 1
        assert snapshot.find(snap, state["fingerprint"], state["inputs"], ["checkpoints"]) == snap
    for name in REPORT_FILES:  # and the report of before, whole (a plot that failed half-way replaced nothing)
        assert (run / name).read_bytes() == (clean / name).read_bytes(), name
    monkeypatch.undo()
    assert main(argv) == 0
    assert report_without_timing(run) == report_without_timing(clean)
    assert all((run / png).stat().st_size > 1000 for png in ("learning_curve.png", "noise_curve.png"))


REPORT_FILES = ("report.json", "report.md", "learning_curve.png", "noise_curve.png", "reward_scatter.png")


def test_a_full_disk_while_reusing_a_stage_leaves_no_half_copy(clean, tmp_path, capsys, monkeypatch):
    """--reuse copies a finished stage from another run: the disk full half-way, no half-copied folder is left."""
    copytree, copied = shutil.copytree, []

    def copy(src, dst, **kwargs):
        copied.append(src)
        if len(copied) > 2:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), dst)
        return shutil.copy2(src, dst, **kwargs)

    def tree(src, dst, *args, **kwargs):  # its own recursion passes the copy function on, positionally
        return copytree(src, dst, *args, **kwargs) if args else copytree(src, dst, copy_function=copy, **kwargs)

    monkeypatch.setattr(shutil, "copytree", tree)
    out = tmp_path / "run"
    argv = ["run", *SMOKE, "--out", str(out), "--reuse", str(clean)]
    assert main(argv) == 2
    assert "No space left on device" in one_error_line(capsys)
    assert leftovers(out) == [] and intact(out) == []
    monkeypatch.undo()
    assert main(argv) == 0
    assert report_without_timing(out) == report_without_timing(clean)


def test_a_full_disk_in_tensorboards_writer_thread_is_one_line_too(clean, tmp_path):
    """TensorBoard writes in a thread of its own and raises the failure again in the learner's: one line, no
    traceback from the thread either (a process of its own, as pytest catches threads' exceptions)."""
    run = tmp_path / "run"
    shutil.copytree(clean, run)
    before = intact(run)
    code = ("import errno, os, sys\nfrom tensorboard.summary.writer import record_writer\n"
            "def full(self, data):\n    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))\n"
            "record_writer.RecordWriter.write = full\nfrom lerp.cli import main\n"
            f"sys.exit(main(['run', '--out', {str(run)!r}, '--redo', 'rl']))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600)
    assert res.returncode == 2, res.stderr[-3000:]
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("lerp: error:")]
    assert len(lines) == 1 and "No space left on device" in lines[0], res.stderr[-3000:]
    assert "Traceback" not in res.stderr and "Exception in thread" not in res.stderr, res.stderr[-3000:]
    assert leftovers(run) == [] and intact(run) == before


def test_a_write_that_names_no_file_is_named_after_the_file_it_was_writing(tmp_path, monkeypatch):
    import builtins

    import lerp.io as lerp_io

    class Full:
        def __init__(self, f):
            self.f = f

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.f.close()

        def write(self, text):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))  # as a full disk's write(): no file named

    monkeypatch.setattr(lerp_io, "open", lambda *a, **k: Full(builtins.open(*a, **k)), raising=False)  # noqa: SIM115
    with pytest.raises(OSError) as exc:
        lerp_io.write_json(tmp_path / "x.json", {"a": 1})
    assert exc.value.errno == errno.ENOSPC and exc.value.filename == str(tmp_path / "x.json")
    assert list(tmp_path.iterdir()) == []  # no temp file


SIZES_KB = (64, 330, 450, 640, 720)
"""tmpfs sizes at which a Hopper-v5 smoke run of 40 rollouts per noise level fills the disk in the demonstrator's
first checkpoint and while it replaces its snapshot, in the rollouts, while saving the learner's snapshot and at
the learner's end (that run's folder holds about 720 kB). The demonstrator needs about 400 kB at its peak (its
snapshot replaced beside its checkpoints): with the smoke preset's 2 rollouts per level no middle stage needs
more, and the disk could not fill in one."""


@pytest.mark.slow
def test_a_real_full_disk_is_one_line_at_every_stage_and_a_rerun_goes_on(tmp_path):
    """A Hopper-v5 smoke run on a small tmpfs (root: a mount of its own; skipped where mounting is not permitted),
    at several sizes, so that the disk fills in different stages: each ends in one `lerp: error:` line and exit 2,
    leaves no temp file or half-made folder, and keeps every finished stage intact; given more room, the same
    command goes on from there, the finished stages not made again."""
    failed_in = set()
    for size in SIZES_KB:
        mnt = tmp_path / f"tiny{size}"
        mnt.mkdir()
        mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}k", "tmpfs", str(mnt)],
                                 capture_output=True, text=True)
        if mounted.returncode != 0:
            pytest.skip(f"cannot mount a tmpfs here: {mounted.stderr.strip()}")
        try:
            out = mnt / "run"
            cmd = [sys.executable, "-m", "lerp.cli", "run", "--task", "Hopper-v5", "--preset", "smoke",
                   "--episodes-per-level", "40", "--out", str(out)]
            res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
            assert res.returncode == 2, (size, res.stderr[-3000:])
            lines = [ln for ln in res.stderr.splitlines() if ln.startswith("lerp: error:")]
            assert len(lines) == 1 and "No space left on device" in lines[0], (size, res.stderr[-3000:])
            assert "Traceback" not in res.stderr, (size, res.stderr[-3000:])
            assert leftovers(out) == [], size
            done = intact(out)
            failed_in.add(next(s for s in ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward",
                                           "rl", "eval") if s not in done))
            if size == SIZES_KB[-1]:
                marks = {s: (out / s / "DONE").stat().st_mtime_ns for s in done}
                subprocess.run(["mount", "-o", "remount,size=4m", str(mnt)], check=True)
                again = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
                assert again.returncode == 0, again.stderr[-3000:]
                assert {s: (out / s / "DONE").stat().st_mtime_ns for s in done} == marks  # not made again
                assert (out / "eval" / "DONE").exists() and leftovers(out) == []
        finally:
            subprocess.run(["umount", str(mnt)], capture_output=True)
    assert len(failed_in) >= 3, failed_in  # the disk filled in different stages


def _truncate(path):
    path.write_text(path.read_text()[: len(path.read_text()) // 3])


@pytest.mark.parametrize("names,damage_it", [
    (("config.json",), _truncate),
    (("config.json",), lambda p: p.write_bytes(b"\xff\xfe\x00garbage")),  # not even text
    (("run.json",), _truncate),
    (("run.json",), lambda p: p.write_text("[]")),  # JSON, not a run's
    (("config.json", "run.json"), _truncate),  # both: the task and seed read from the finished stages
])
def test_a_damaged_run_file_says_what_to_do_and_overwrite_mends_it(clean, tmp_path, capsys, names, damage_it):
    """A truncated top-level config.json or run.json: every command names it and says to rerun with --overwrite
    (--redo too, which cannot mend it); --overwrite, given no other option, rewrites it from the task, seed, preset
    and method the finished stages were made with, and keeps every finished stage."""
    run = tmp_path / "run"
    shutil.copytree(clean, run)
    marks = {s: (run / s / "DONE").stat().st_mtime_ns for s in intact(run)}
    for name in names:
        damage_it(run / name)
    for argv in (["run", "--out", str(run)], ["run", "--out", str(run), "--redo", "eval"],
                 ["eval", "--out", str(run)], ["report", "--out", str(run)]):
        assert main(argv) == 2, argv
        line = one_error_line(capsys)
        assert names[0] in line and "rerun with --overwrite to rewrite" in line, line
    if names == ("run.json",):  # not for another task than its stages were made for
        assert main(["run", "--out", str(run), "--overwrite", "--task", "Hopper-v5"]) == 2
        assert "made for CartPole-v1, seed 0" in one_error_line(capsys)
    assert main(["run", "--out", str(run), "--overwrite"]) == 0
    capsys.readouterr()
    assert {s: (run / s / "DONE").stat().st_mtime_ns for s in intact(run)} == marks  # nothing made again
    assert not (run / ".replaced").exists()
    for name in names:
        saved = json.loads((run / name).read_text())
        assert saved["task"] == "CartPole-v1" and saved["seed"] == 0
        if name == "config.json":
            assert saved["preset"] == "smoke" and saved["method"] == "lerp"  # as its stages were made
    assert report_without_timing(run) == report_without_timing(clean)
    assert main(["run", "--out", str(run)]) == 0  # mended: an ordinary rerun


def test_a_waiting_process_says_so_when_it_starts_and_while_it_waits(tmp_path, capsys, monkeypatch):
    """--wait: one line when it starts waiting (naming the holder), one every RunFolder.WAIT_NOTE_EVERY seconds,
    one when the folder is free."""
    from lerp.pipeline.runs import RunFolder

    out = tmp_path / "busy"
    RunFolder(out, "CartPole-v1", 0)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys, time; from lerp.pipeline.runs import RunFolder\n"
         f"with RunFolder({str(out)!r}, 'CartPole-v1', 0).lock():\n    print('held', flush=True); time.sleep(2.5)"],
        stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "held"
    monkeypatch.setattr(RunFolder, "WAIT_NOTE_EVERY", 0.5)
    with RunFolder(out, "CartPole-v1", 0).lock(wait=True):
        pass
    assert holder.wait(timeout=60) == 0
    lines = capsys.readouterr().out.splitlines()
    assert f"is in use by another lerp process (pid {holder.pid} on " in lines[0] and "waiting for it" in lines[0]
    assert sum("still waiting for run folder" in ln for ln in lines) >= 2, lines
    assert "is free after" in lines[-1], lines
