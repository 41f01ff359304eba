"""Run folders: finished stages are skipped, interrupted ones redone, changed ones refused."""

import json

import pytest

from lerp import LerpError
from lerp.runs import RunFolder


class Boom(Exception):
    pass


def test_interrupted_stage_is_redone_and_finished_stage_skipped(tmp_path):
    run = RunFolder(tmp_path / "r", "Hopper-v5", 0)
    with pytest.raises(Boom), run.stage("bc", {"lr": 1}, []) as out:
        (out / "half.txt").write_text("half")
        raise Boom()
    assert not run.is_done("bc")
    assert (tmp_path / "r" / ".bc.partial" / "half.txt").exists()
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
