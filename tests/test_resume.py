"""A run killed with SIGKILL between or inside its stages, then run again, ends with the report of a run never
killed; a demonstrator killed inside its PPO goes on from its last snapshot, its checkpoints and its freeze kept."""

import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import pytest
from reports import report_without_timing

CMD = [sys.executable, "-m", "lerp.cli", "run", "--task", "CartPole-v1", "--preset", "smoke"]


@pytest.fixture(scope="module")
def clean_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("clean") / "run"
    res = subprocess.run([*CMD, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    return out


@pytest.fixture(scope="module")
def clean(clean_run):
    return report_without_timing(clean_run)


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


# --- the demonstrator killed inside its PPO: it goes on from its last snapshot ---------------------------------

TINY = ["demonstrator", "--task", "CartPole-v1", "--preset", "smoke", "--demonstrator-steps", "1024",
        "--checkpoint-every", "512", "--target-return", "1", "--unseen-steps", "1024"]
"""A demonstrator of three checkpoints, one a rollout: every CartPole episode returns more than 1, so it freezes at
its first checkpoint (512 steps, the target reached) and trains 1024 unseen steps after it; checkpoints at 512, 1024
and 1536, a snapshot after each of the first two."""

KILL_AT_THE_THIRD_CHECKPOINT = """
import os, signal, sys
from lerp.algorithms.ppo import Checkpoints
from lerp.cli import main
save = Checkpoints._save
def third(self):
    if len(self.saved) == 2:
        os.kill(os.getpid(), signal.SIGKILL)
    return save(self)
Checkpoints._save = third
sys.exit(main(sys.argv[1:]))
"""
"""Given to ``python -c`` with a command's arguments: that command, SIGKILLed as its demonstrator begins its third
checkpoint (a point named, not timed)."""


@pytest.fixture(scope="module")
def clean_demonstrator(tmp_path_factory):
    from lerp.cli import main

    out = tmp_path_factory.mktemp("clean-demonstrator") / "run"
    assert main([*TINY, "--out", str(out)]) == 0
    return out


def leftovers(run):
    """What a finished stage must not leave: temp files, partial folders, snapshots (and their ``.old``)."""
    return sorted(str(p.relative_to(run)) for p in run.rglob("*")
                  if ".tmp" in p.name or p.name.endswith((".partial", ".snapshot", ".snapshot.old")))


def digests(folder):
    """sha256 of every file below ``folder`` but a stage's marker (the time it took; its checksums are of these), by
    relative path; TensorBoard's event files by their folder only (their names carry the time and the process)."""
    out = {}
    for p in sorted(folder.rglob("*")):
        if p.is_file() and p.name != "DONE":
            rel = p.relative_to(folder).as_posix()
            if "tfevents" in p.name:
                out[f"{p.parent.relative_to(folder).as_posix()}/(events)"] = ""
            else:
                out[rel] = hashlib.sha256(p.read_bytes()).hexdigest()
    return out


def resumed_from(stage_folder):
    """The steps a stage went on from, one per resume (``resumed.json``)."""
    return [r["from_timesteps"] for r in json.loads((stage_folder / "resumed.json").read_text())]


def check_gone_on(clean, out, kept):
    """The demonstrator of ``out``, gone on from a snapshot of its first ``kept`` checkpoints, against ``clean``'s,
    never interrupted: the same files (and ``resumed.json``), the same demonstrator.json but for the evaluations of
    the checkpoints after the snapshot, and the checkpoints kept and the one it froze at identical, bit for bit. What
    came after the snapshot is the resumed run's own (new episodes, fresh random streams): equivalent, not equal."""
    ours, ref = digests(out / "demonstrator"), digests(clean / "demonstrator")
    assert ours.pop("resumed.json") and sorted(ours) == sorted(ref)
    info, ref_info = (json.loads((run / "demonstrator" / "demonstrator.json").read_text()) for run in (out, clean))
    assert info.keys() == ref_info.keys()
    assert [c["checkpoint"] for c in info["checkpoints"]] == [c["checkpoint"] for c in ref_info["checkpoints"]]
    assert info["checkpoints"][:kept] == ref_info["checkpoints"][:kept]  # not evaluated again
    assert {k: v for k, v in info.items() if k != "checkpoints"} == {k: v for k, v in ref_info.items()
                                                                     if k != "checkpoints"}  # the freeze kept
    assert info["demonstrator"] in [c["checkpoint"] for c in info["checkpoints"][:kept]]
    for c in [*info["checkpoints"][:kept], {"checkpoint": "config.json"}]:
        same = [f for f in ref if f.startswith(c["checkpoint"])]
        assert same and all(ours[f] == ref[f] for f in same), c["checkpoint"]


def test_an_interrupted_demonstrator_goes_on_from_its_snapshot_with_its_checkpoints_and_freeze(
        clean_demonstrator, tmp_path, monkeypatch, capsys):
    """Interrupted (a user's Ctrl-C) as it begins its third checkpoint, the demonstrator's snapshot holds the two
    before it, their files and evaluations, and its freeze at the first (the target reached); `lerp status` tells
    where it stands. The next command goes on from it: it collects the last rollout and saves and evaluates the
    third checkpoint only, keeps the freeze, says so in its log and in the run's report, and ends as a run never
    interrupted does, the snapshot gone."""
    from stable_baselines3 import PPO

    from lerp.algorithms.ppo import Checkpoints
    from lerp.cli import main
    from lerp.pipeline.status import markdown, run_status

    out = tmp_path / "run"
    save, collect = Checkpoints._save, PPO.collect_rollouts
    running, saves, rollouts = [], [], []

    def interrupted_at_the_third(self):
        if len(self.saved) == 2:
            running.append(run_status(out)["learner"])
            raise KeyboardInterrupt
        return save(self)

    monkeypatch.setattr(Checkpoints, "_save", interrupted_at_the_third)
    assert main([*TINY, "--out", str(out)]) == 130
    snap = out / ".demonstrator.snapshot"
    assert not (out / "demonstrator").exists() and not (out / ".demonstrator.partial").exists()
    ref = json.loads((clean_demonstrator / "demonstrator" / "demonstrator.json").read_text())
    state = json.loads((snap / "state.json").read_text())
    assert state["timesteps"] == 1024
    assert state["kept"]["checkpoints"] == {"saved": ref["checkpoints"][:2], "frozen_at": 512, "reached_target": True,
                                            "next": 1536}
    for name in ("step_000000512", "step_000001024"):  # their files as they were written
        assert digests(snap / "checkpoints" / name) == digests(clean_demonstrator / "demonstrator/checkpoints" / name)
    (seen,) = running
    assert seen["stage"] == "demonstrator" and seen["snapshot_timesteps"] == 1024
    assert seen["steps"] == 1536  # frozen at 512, then its 1024 unseen steps
    row = markdown([run_status(out)])
    assert f"| demonstrator at 1024 of 1536, 1024: {ref['checkpoints'][1]['eval_return']:.1f} (saved " in row, row

    monkeypatch.setattr(Checkpoints, "_save", lambda self: (saves.append(self.num_timesteps), save(self))[1])
    monkeypatch.setattr(PPO, "collect_rollouts",
                        lambda self, *a, **k: (rollouts.append(self.num_timesteps), collect(self, *a, **k))[1])
    capsys.readouterr()
    assert main([*TINY, "--out", str(out)]) == 0
    said = capsys.readouterr().out
    assert "demonstrator: went on from its snapshot at step 1024\n" in said, said
    assert rollouts == [1024] and saves == [1536]  # the last rollout and the third checkpoint only
    (resume,) = json.loads((out / "demonstrator" / "resumed.json").read_text())
    assert resume["from_timesteps"] == 1024 and resume["seconds_before"] > 0  # the first attempt's training time
    marker = json.loads((out / "demonstrator" / "DONE").read_text())
    assert marker["seconds"] > resume["seconds_before"]  # the stage's time counts both attempts
    check_gone_on(clean_demonstrator, out, kept=2)
    assert leftovers(out) == []
    assert ("The demonstrator's PPO was interrupted and went on from its snapshot at 1024 steps"
            in (out / "report.md").read_text())


def interrupt_at_the_third_checkpoint(out, monkeypatch):
    """Run TINY into ``out``, interrupted (Ctrl-C) as its demonstrator begins its third checkpoint; its snapshot."""
    from lerp.algorithms.ppo import Checkpoints
    from lerp.cli import main

    save = Checkpoints._save

    def interrupted_at_the_third(self):
        if len(self.saved) == 2:
            raise KeyboardInterrupt
        return save(self)

    monkeypatch.setattr(Checkpoints, "_save", interrupted_at_the_third)
    assert main([*TINY, "--out", str(out)]) == 130
    monkeypatch.undo()
    return out / ".demonstrator.snapshot"


def test_a_demonstrator_snapshot_is_not_gone_on_from_with_another_config_or_damaged_checkpoints(
        clean_demonstrator, tmp_path, monkeypatch, capsys):
    """A snapshot is the stage's of one config (its fingerprint), and the checkpoints it keeps are checked against
    their checksums: with another fingerprint, or one of its checkpoints damaged or gone, it is not gone on from; the
    demonstrator starts afresh, and makes what a run never interrupted makes, bit for bit."""
    from lerp.algorithms import snapshot
    from lerp.cli import main

    out, damaged = tmp_path / "run", tmp_path / "damaged"
    snap = interrupt_at_the_third_checkpoint(out, monkeypatch)
    fingerprint = json.loads((snap / "state.json").read_text())["fingerprint"]
    assert snapshot.find(snap, fingerprint, {}, ["checkpoints"]) == snap
    assert snapshot.find(snap, fingerprint, {}, ["checkpoints", "another callback's"]) is None
    assert snapshot.find(snap, "another config's", {}, ["checkpoints"]) is None
    shutil.copytree(out, damaged)
    (snap / "checkpoints" / "step_000001024" / "policy.json").unlink()
    assert snapshot.find(snap, fingerprint, {}, ["checkpoints"]) is None  # a kept file gone
    weights = damaged / ".demonstrator.snapshot" / "checkpoints" / "step_000000512" / "policy.safetensors"
    raw = bytearray(weights.read_bytes())
    raw[-1] ^= 0xFF  # a weight's last byte: the file still loads
    weights.write_bytes(bytes(raw))
    capsys.readouterr()
    assert main([*TINY, "--out", str(damaged)]) == 0
    assert "its files do not match their checksums; not used" in capsys.readouterr().out
    assert not (damaged / "demonstrator" / "resumed.json").exists() and leftovers(damaged) == []
    assert digests(damaged / "demonstrator") == digests(clean_demonstrator / "demonstrator")  # afresh: the same run


def test_a_demonstrator_snapshot_of_other_settings_is_refused_not_thrown_away(tmp_path, monkeypatch, capsys):
    """Interrupted with a snapshot, the demonstrator run again with another setting (a preset changed since, or
    another option) would start over and discard its PPO: the run is refused up front, in one line naming the
    setting's old and new value and the steps the snapshot holds, and the snapshot is kept; `lerp sweep --plan`
    lists the folder as stale for the same reason. Run again with its own settings, it goes on from the snapshot."""
    from lerp.cli import main
    from lerp.pipeline.registry import get_stage
    from lerp.pipeline.stage import changed_stages

    out = tmp_path / "run"
    snap = interrupt_at_the_third_checkpoint(out, monkeypatch)
    state = json.loads((snap / "state.json").read_text())
    assert state["record"]["fingerprint"] == state["fingerprint"]  # the stage's config record, kept with it
    other = [*TINY, "--demonstrator-steps", "2048"]
    capsys.readouterr()
    res = subprocess.run([sys.executable, "-m", "lerp.cli", *other, "--out", str(out)], capture_output=True,
                         text=True, timeout=300)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr
    assert ("lerp: error: stage 'demonstrator' in " in res.stderr
            and "was started with a different config (demonstrator.steps: 1024 -> 2048; its snapshot holds 1,024 "
                "steps)" in res.stderr), res.stderr
    assert json.loads((snap / "state.json").read_text()) == state  # kept as it was

    from lerp.options import build_parser, config_from_args

    cfg, _ = config_from_args(build_parser().parse_args([*other, "--out", str(tmp_path / "fresh")]))
    assert changed_stages(out, cfg, [get_stage("demonstrator")]) == {
        "demonstrator": "demonstrator.steps: 1024 -> 2048; its snapshot holds 1,024 steps"}
    assert main([*TINY, "--out", str(out)]) == 0
    assert resumed_from(out / "demonstrator") == [1024]


@pytest.mark.slow
def test_a_demonstrator_killed_at_its_third_checkpoint_goes_on_from_its_snapshot(clean_demonstrator, tmp_path):
    """SIGKILLed as it begins its third checkpoint (its partial folder left as it was), the demonstrator goes on
    from its snapshot after the second: the same result as a run never killed, its first two checkpoints and its
    freeze identical."""
    from lerp.cli import main

    out = tmp_path / "run"
    killed = subprocess.run([sys.executable, "-c", KILL_AT_THE_THIRD_CHECKPOINT, *TINY, "--out", str(out)],
                            capture_output=True, text=True, timeout=600)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    assert (out / ".demonstrator.partial").is_dir() and not (out / "demonstrator").exists()
    assert json.loads((out / ".demonstrator.snapshot" / "state.json").read_text())["timesteps"] == 1024
    assert main([*TINY, "--out", str(out)]) == 0
    assert resumed_from(out / "demonstrator") == [1024]
    check_gone_on(clean_demonstrator, out, kept=2)
    assert leftovers(out) == []


def _shape(obj):
    """A report's structure: its keys, nested, and the kind of every value."""
    if isinstance(obj, dict):
        return {k: _shape(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_shape(v) for v in obj]
    return "number" if isinstance(obj, int | float) and not isinstance(obj, bool) else type(obj).__name__


@pytest.mark.slow
def test_a_run_killed_inside_its_demonstrator_goes_on_to_the_report_of_a_clean_one(clean_run, tmp_path):
    """The smoke run SIGKILLed as its demonstrator begins its third (last) checkpoint, then run again: its
    demonstrator goes on from the snapshot after the second, frozen where the clean run froze (at its `steps`), the
    stages after it run on it, and the report has the structure of the clean run's, with a note that says so."""
    out = tmp_path / "run"
    killed = subprocess.run([sys.executable, "-c", KILL_AT_THE_THIRD_CHECKPOINT, *CMD[3:], "--out", str(out)],
                            capture_output=True, text=True, timeout=600)
    assert killed.returncode == -signal.SIGKILL, killed.stderr[-2000:]
    res = subprocess.run([*CMD, "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "demonstrator: went on from its snapshot at step 2048\n" in res.stdout, res.stdout[-3000:]
    check_gone_on(clean_run, out, kept=2)
    assert leftovers(out) == []
    report, ref = report_without_timing(out), report_without_timing(clean_run)
    notes = [n for n in report.pop("notes") if n.startswith("The demonstrator's PPO was interrupted")]
    assert notes == ["The demonstrator's PPO was interrupted and went on from its snapshot at 2048 steps (its "
                     "environments started new episodes there; the checkpoints saved before it were kept; "
                     "`demonstrator/resumed.json`)."]
    ref.pop("notes")
    assert _shape(report) == _shape(ref)


def test_a_snapshot_links_the_files_it_keeps_and_reads_each_once(tmp_path, monkeypatch):
    """The files a snapshot keeps for a callback (the demonstrator's checkpoints: written once, never changed) are
    hard links, not copies, and are checksummed when first kept, not again at every snapshot (a long demonstrator
    keeps hundreds)."""
    from lerp.algorithms import snapshot
    from lerp.algorithms.ppo import make_ppo, make_venv
    from lerp.config import resolve

    cfg = resolve("CartPole-v1", "smoke")
    venv = make_venv(cfg.task, cfg.ppo, 0)
    ppo = make_ppo(cfg.ppo, venv, 0, None)

    class Kept:
        kept_as = "checkpoints"
        folder = tmp_path / "checkpoints"

        def state(self):
            return {"saved": len(list(self.folder.iterdir()))}

        def tensors(self):
            return {}

    real, read = snapshot.sha256_file, []
    monkeypatch.setattr(snapshot, "sha256_file", lambda path: (read.append(path.name), real(path))[1])
    snap, digests = tmp_path / "snap", {}
    for step in ("a", "b"):
        (Kept.folder / step).mkdir(parents=True)
        (Kept.folder / step / f"{step}.bin").write_bytes(step.encode())
        snapshot.save(snap, ppo, venv, "fp", {}, [], kept={"checkpoints": Kept()}, digests=digests)
    assert [name for name in read if name.endswith(".bin")] == ["a.bin", "b.bin"]
    assert (snap / "checkpoints" / "a" / "a.bin").stat().st_ino == (Kept.folder / "a" / "a.bin").stat().st_ino
    state = json.loads((snap / "state.json").read_text())
    assert state["kept"] == {"checkpoints": {"saved": 2}}
    assert set(snapshot.kept_digests(state)) == {"checkpoints/a/a.bin", "checkpoints/b/b.bin"}
    assert snapshot.find(snap, "fp", {}, ["checkpoints"]) == snap and not list(tmp_path.glob("snap.*"))


def test_a_snapshot_keeps_a_networks_tensors_and_peek_finds_them_for_its_stage_only(tmp_path):
    """A callback's tensors (a discriminator that changes, a CVAE that does not) are saved whole in every snapshot
    and read back by name; :func:`peek` gives them, with the callback's state, to the stage that will go on from the
    snapshot (same fingerprint and inputs), and nothing to another."""
    import torch

    from lerp.algorithms import snapshot
    from lerp.algorithms.ppo import make_ppo, make_venv
    from lerp.config import resolve

    cfg = resolve("CartPole-v1", "smoke")
    venv = make_venv(cfg.task, cfg.ppo, 0)
    ppo = make_ppo(cfg.ppo, venv, 0, None)
    net = torch.nn.Linear(3, 2)
    kept = snapshot.KeptModule("cvae", net, {"history": [{"update": 50, "loss": 1.5}]})
    assert snapshot.is_kept(kept) and not snapshot.is_kept(object())
    snap = tmp_path / "snap"
    snapshot.save(snap, ppo, venv, "fp", {}, [], {"demos": "abc"}, kept={"cvae": kept})
    state, tensors = snapshot.peek(snap, "fp", {"demos": "abc"}, "cvae")
    assert state == {"history": [{"update": 50, "loss": 1.5}]}
    assert tensors.keys() == {"weight", "bias"} and torch.equal(tensors["weight"], net.weight.detach())
    other = torch.nn.Linear(3, 2)
    snapshot.KeptModule("cvae", other).restore(state, tensors)
    assert torch.equal(other.weight, net.weight) and torch.equal(other.bias, net.bias)
    assert snapshot.peek(snap, "another fp", {"demos": "abc"}, "cvae") is None
    assert snapshot.peek(snap, "fp", {"demos": "rebuilt"}, "cvae") is None
    assert snapshot.peek(snap, "fp", {"demos": "abc"}, "discriminator") is None  # not kept in it
    assert snapshot.peek(tmp_path / "none", "fp", {}, "cvae") is None
