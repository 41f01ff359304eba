"""Run folders: finished stages are skipped, interrupted ones redone, changed ones refused."""

import json

import pytest

from lerp import LerpError
from lerp.pipeline.runs import RunFolder


class Boom(Exception):
    pass


def test_interrupted_stage_is_redone_and_finished_stage_skipped(tmp_path):
    run = RunFolder(tmp_path / "r", "Hopper-v5", 0)
    with pytest.raises(Boom), run.stage("bc", {"lr": 1}, []) as out:
        (out / "half.txt").write_text("half")
        raise Boom()
    assert not run.is_done("bc")
    assert not (tmp_path / "r" / ".bc.partial").exists()  # a failed stage leaves nothing half-made
    (tmp_path / "r" / ".bc.partial").mkdir()  # as a kill -9 would leave it
    (tmp_path / "r" / ".bc.partial" / "half.txt").write_text("half")
    calls = []
    with run.stage("bc", {"lr": 1}, []) as out:
        assert out is not None and not (out / "half.txt").exists()  # redone from its start
        calls.append(1)
        (out / "policy.txt").write_text("ok")
    assert run.is_done("bc") and calls == [1]
    assert not (tmp_path / "r" / ".bc.partial").exists()
    with run.stage("bc", {"lr": 1}, []) as out:
        assert out is None  # skipped


def test_changed_config_is_refused_then_overwritten_with_a_backup(tmp_path):
    run = RunFolder(tmp_path, "Hopper-v5", 0)
    with run.stage("bc", {"lr": 1}, []) as out:
        (out / "policy.txt").write_text("first")
    with pytest.raises(LerpError, match=r"different config \(lr: 1 -> 2\).*--overwrite"), \
            run.stage("bc", {"lr": 2}, []):
        pass
    assert (tmp_path / "bc" / "policy.txt").read_text() == "first"
    with run.stage("bc", {"lr": 2}, [], overwrite=True) as out:
        (out / "policy.txt").write_text("second")
    assert (tmp_path / "bc" / "policy.txt").read_text() == "second"
    backups = list((tmp_path / ".replaced").iterdir())
    assert len(backups) == 1 and (backups[0] / "policy.txt").read_text() == "first"


def test_downstream_stage_sees_upstream_change(tmp_path):
    run = RunFolder(tmp_path, "Hopper-v5", 0)
    with run.stage("bc", {"lr": 1}, []) as out:
        pass
    with run.stage("rollouts", {"n": 1}, ["bc"]) as out:
        assert out is not None
    with run.stage("bc", {"lr": 2}, [], overwrite=True) as out:
        pass
    with pytest.raises(LerpError, match="input stage bc changed"), run.stage("rollouts", {"n": 1}, ["bc"]):
        pass


def test_folder_of_another_task_or_seed_is_refused(tmp_path):
    RunFolder(tmp_path, "Hopper-v5", 0)
    with pytest.raises(LerpError, match="made for Hopper-v5, not HalfCheetah-v5"):
        RunFolder(tmp_path, "HalfCheetah-v5", 0)
    with pytest.raises(LerpError, match="seed 0, not 1"):
        RunFolder(tmp_path, "Hopper-v5", 1)
    (tmp_path / "other").mkdir()
    (tmp_path / "other" / "data.csv").write_text("x")
    with pytest.raises(LerpError, match="not a lerp run folder"):
        RunFolder(tmp_path / "other", "Hopper-v5", 0)
    assert json.loads((tmp_path / "run.json").read_text())["task"] == "Hopper-v5"


def test_fingerprint_carries_the_code_version_and_every_setting_read(tmp_path):
    """A stage's fingerprint changes with its code version and with any setting it reads (here the
    demonstrator's, which freezes its checkpoint with ``demos.deterministic``), and with nothing else."""
    import dataclasses

    from lerp import resolve
    from lerp.pipeline.stage import RunOptions
    from lerp.pipeline.stages import get_stage

    cfg = resolve("CartPole-v1", "smoke")
    run = RunFolder(tmp_path, "CartPole-v1", 0)
    stage = get_stage("demonstrator")

    def fp(stage, cfg):
        conf, inputs = stage.record(cfg, RunOptions())
        return run.record(stage.name, conf, list(inputs))["fingerprint"]

    base = fp(stage, cfg)
    assert fp(dataclasses.replace(stage, version=stage.version + 1), cfg) != base
    other_mode = dataclasses.replace(cfg, demos=dataclasses.replace(cfg.demos, deterministic=False))
    assert fp(stage, other_mode) != base
    more_demos = dataclasses.replace(cfg, demos=dataclasses.replace(cfg.demos, episodes=9))
    assert fp(stage, more_demos) == base  # the number of demonstrations is not the demonstrator's business
    demos = get_stage("demos")
    assert demos.record(more_demos, RunOptions())[0] != demos.record(cfg, RunOptions())[0]
    # a setting added later (ppo.precision) is out of the record at its default, so folders made before it
    # stay valid, and in it as soon as it is set
    assert "precision" not in stage.record(cfg, RunOptions())[0]["ppo"]
    bf16 = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, precision="bfloat16"))
    assert fp(stage, bf16) != base and stage.record(bf16, RunOptions())[0]["ppo"]["precision"] == "bfloat16/features"
    # a value whose meaning changed (bfloat16: the CNN only, since) records its revision, not the bare value
    auto = dataclasses.replace(cfg, ppo=dataclasses.replace(cfg.ppo, precision="auto"))
    assert stage.record(auto, RunOptions())[0]["ppo"]["precision"] == "auto/features"
    assert fp(stage, auto) != fp(stage, bf16)
    # the same for an added setting read as a single field (SSRR's reward reads reward.ignore_obs)
    ssrr = get_stage("ssrr_reward")
    hopper = resolve("Hopper-v5", "smoke", method="ssrr")
    assert "reward.ignore_obs" not in ssrr.record(hopper, RunOptions())[0]
    masked = dataclasses.replace(hopper, reward=dataclasses.replace(hopper.reward, ignore_obs="2:4"))
    assert ssrr.record(masked, RunOptions())[0]["reward.ignore_obs"] == "2:4"
    with pytest.raises(KeyError, match="reward.no_such_field"):
        dataclasses.replace(ssrr, reads=("reward.no_such_field",)).record(hopper, RunOptions())


def test_refused_command_leaves_the_folder_untouched(tmp_path):
    """A run refused for a changed setting writes nothing: not config.json, not any stage."""
    import contextlib
    import io
    import subprocess
    import sys

    from lerp.cli import main

    out = tmp_path / "cp"
    cmd = [sys.executable, "-m", "lerp.cli", "run", "--task", "CartPole-v1", "--preset", "smoke", "--out", str(out)]
    assert subprocess.run(cmd, capture_output=True, timeout=600).returncode == 0
    def files():  # all but the lock and its owner note, which any command touches
        return {p: p.read_bytes() for p in out.rglob("*") if p.is_file() and not p.name.startswith(".lock")}

    before = files()
    err = io.StringIO()
    with contextlib.redirect_stderr(err):  # the refusal in this process: main, as the console script calls it
        assert main(["run", "--out", str(out), "--rl-steps", "4096"]) == 2
    assert "different config" in err.getvalue()
    assert files() == before
    res = subprocess.run([*cmd[:3], "run", "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]


def test_two_rebuilds_within_a_second_keep_both_backups(tmp_path):
    run = RunFolder(tmp_path / "r", "Hopper-v5", 0)
    for text in ("first", "second", "third"):
        with run.stage("bc", {"lr": 1}, [], redo=True) as out:
            (out / "policy.txt").write_text(text)
    kept = sorted(p.name for p in (tmp_path / "r" / ".replaced").iterdir())
    assert len(kept) == 2 and (tmp_path / "r" / "bc" / "policy.txt").read_text() == "third"
    assert sorted((p / "policy.txt").read_text() for p in (tmp_path / "r" / ".replaced").iterdir()) == \
        ["first", "second"]
    assert not list((tmp_path / "r").glob("**/*.tmp"))  # no temp file left behind


def test_a_stage_finished_but_not_renamed_into_place_is_kept(tmp_path, monkeypatch):
    """The disk fills (or the process is killed) after the marker is written and before the rename: the next
    run puts the finished partial folder in place instead of redoing the stage; a partial of another config is
    still redone."""
    import errno
    import os

    import lerp.pipeline.runs as runs

    run = RunFolder(tmp_path / "r", "Hopper-v5", 0)
    real = os.replace

    def full(src, dst):
        if str(dst).endswith("/bc"):
            raise OSError(errno.ENOSPC, "No space left on device")
        real(src, dst)

    monkeypatch.setattr(runs.os, "replace", full)
    with pytest.raises(OSError), run.stage("bc", {"lr": 1}, []) as out:
        (out / "policy.txt").write_text("hours of work")
    monkeypatch.setattr(runs.os, "replace", real)
    assert (tmp_path / "r" / ".bc.partial" / "DONE").exists() and not run.is_done("bc")
    with RunFolder(tmp_path / "r", "Hopper-v5", 0).stage("bc", {"lr": 1}, []) as out:
        assert out is None  # not redone
    assert (tmp_path / "r" / "bc" / "policy.txt").read_text() == "hours of work"
    assert not (tmp_path / "r" / ".bc.partial").exists()
    # a finished partial of another config is not this stage's: redone
    monkeypatch.setattr(runs.os, "replace", full)
    with pytest.raises(OSError), run.stage("bc", {"lr": 2}, [], overwrite=True) as out:
        (out / "policy.txt").write_text("lr 2")
    monkeypatch.setattr(runs.os, "replace", real)
    with run.stage("bc", {"lr": 3}, [], overwrite=True) as out:
        assert out is not None and not (out / "policy.txt").exists()
        (out / "policy.txt").write_text("lr 3")
    assert (tmp_path / "r" / "bc" / "policy.txt").read_text() == "lr 3"


@pytest.mark.parametrize("record,before", [([{"from_timesteps": 5, "seconds_before": 3600.0}], 3600.0),
                                           ([{"from_timesteps": 5}], 0.0), ('[{"from_ti', 0.0), ({}, 0.0)])
def test_a_stage_gone_on_from_a_snapshot_counts_its_earlier_attempts_time(tmp_path, record, before):
    """A stage whose resume record says how long its earlier attempts trained counts that time in its marker; one
    from an older snapshot (no such time), or whose record cannot be read, counts this attempt's alone and still
    finishes."""
    run = RunFolder(tmp_path, "CartPole-v1", 0)
    with run.stage("rl", {"steps": 1}, []) as out:
        path = out / "resumed.json"
        path.write_text(record if isinstance(record, str) else json.dumps(record))
    seconds = run.seconds("rl")
    assert seconds is not None and before <= seconds < before + 60
