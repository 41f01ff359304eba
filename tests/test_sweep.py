"""`lerp sweep` on a local Ray and `lerp table`: a smoke grid run, stopped part-way and resumed; the
statistics on known numbers."""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from lerp.analysis import stats
from lerp.analysis.table import build, markdown
from lerp.cli import main
from lerp.sweep import parse_seeds


def test_iqm_normalisation_and_improvement_on_known_numbers():
    assert stats.iqm(np.arange(1, 9)) == pytest.approx(4.5)  # the middle half: 3, 4, 5, 6
    assert stats.normalized(150.0, 50.0, 100.0) == pytest.approx(2.0)
    assert stats.normalized(50.0, 50.0, 100.0) == 0.0
    assert np.isnan(stats.normalized(1500.0, -280.0, -317.0))  # demonstrations below random: no scale to read
    assert np.isnan(stats.normalized(10.0, 5.0, 5.0))
    assert stats.mean_std([1.0, 3.0, None, float("nan")]) == (2.0, pytest.approx(np.sqrt(2)), 2)
    assert np.isnan(stats.mean_std([4.0])[1]) and stats.mean_std([])[2] == 0
    # task A: X = (1, 3) vs Y = (2, 2): pairs (1>2, 1>2, 3>2, 3>2) -> 0.5; task B: (5) vs (5) -> tie 0.5
    assert stats.probability_of_improvement([np.array([1, 3]), np.array([5])],
                                            [np.array([2, 2]), np.array([5])]) == pytest.approx(0.5)
    assert stats.probability_of_improvement([np.array([3, 4])], [np.array([1, 2])]) == 1.0


def test_stratified_bootstrap_interval_contains_the_truth():
    rng = np.random.default_rng(0)
    hits = 0
    for _ in range(40):
        tasks = [rng.normal(1.0, 0.5, size=9) for _ in range(3)]
        lo, hi = stats.stratified_bootstrap(tasks, np.mean, rng, reps=300)
        hits += lo <= 1.0 <= hi
    assert hits >= 33  # a 95% interval: about 38 of 40


def report(task, method, seed, ret, demos=100.0, random=0.0, progress=1.0):
    return {"task": task, "method": method, "objective": method, "seed": seed,
            "demos": {"mean": demos, "best": demos + 20, "mean_progress": 1.0}, "bc": {"mean": 50.0},
            "random": {"mean": random},
            "rl": {"mean": ret, "std": 1.0, "mean_progress": progress, "policy_mode": "stochastic"},
            "curve": [{"timesteps": 0, "mean_return": 0.0}, {"timesteps": 10, "mean_return": ret}]}


def test_table_on_known_reports():
    reps = [report("A", "lerp", 0, 150), report("A", "lerp", 1, 250, progress=0.5), report("A", "drex", 0, 50),
            report("A", "drex", 1, 90), report("B", "lerp", 0, 300, demos=200), report("B", "drex", 0, 100, demos=200)]
    t = build(reps, reps=200)
    a = next(r for r in t["rows"] if r["task"] == "A")
    assert a["methods"]["lerp"]["avg"] == 200
    assert a["methods"]["lerp"]["stdev"] == pytest.approx(50 * np.sqrt(2))  # the sample std over seeds
    assert a["methods"]["lerp"]["beats_demos"] == 2 and a["methods"]["drex"]["beats_demos"] == 0
    assert a["methods"]["lerp"]["beats_with_progress"] == 1  # seed 1's return came with half the progress
    assert "| A | 100.0 | 120.0 | 1.0 |" in markdown(t) and "2 (2 / 1)" in markdown(t)
    assert a["methods"]["lerp"]["normalized"] == [1.5, 2.5]
    # average increase over the demos' mean: A (200 - 100) / 100 = 1.0, B (300 - 200) / 200 = 0.5
    assert t["aggregates"]["lerp"]["increase_over_demos_mean"] == pytest.approx(0.75)
    assert t["improvement"]["lerp>drex"]["p"] == 1.0


def test_table_takes_one_mode_counts_each_seed_once_and_leaves_nothing_out_unsaid():
    """A run evaluated deterministically first gives its stochastic value (never an average of the two); a
    progress of 0 is a value; a run with no evaluation is listed as left out; demonstrations below random
    give no normalised score (counted), instead of a score with its sign turned; the demonstrations'
    columns count a seed once however many methods ran on it."""
    det_first = report("A", "lerp", 2, 999)
    det_first["rl"] = {"mean": 999.0, "std": 1.0, "mean_progress": 0.0, "policy_mode": "deterministic",
                       "other_mode": {"policy_mode": "stochastic", "mean": 120.0, "std": 2.0, "mean_progress": 0.0}}
    unevaluated = {**report("A", "lerp", 3, 0), "rl": None, "_path": "runs/A-lerp-3"}
    below_random = report("B", "lerp", 1, 1500, demos=-317, random=-280)
    reps = [report("A", "lerp", 0, 150), report("A", "lerp", 1, 250), det_first, unevaluated,
            report("A", "drex", 0, 50), report("A", "drex", 1, 90), report("B", "lerp", 0, 300, demos=200),
            below_random, report("B", "drex", 1, 100, demos=-317, random=-280)]
    for r in reps:
        if r["rl"] and "other_mode" not in r["rl"]:
            r["rl"]["other_mode"] = {"policy_mode": "deterministic", "mean": 7.0, "std": 0.0, "mean_progress": 1.0}
    t = build(reps, reps=200, unfinished=["runs/A-drex-4"])
    assert t["policy_mode"] == "stochastic"
    a = next(r for r in t["rows"] if r["task"] == "A")
    assert a["methods"]["lerp"]["returns"] == [150, 250, 120.0] and a["methods"]["lerp"]["trials"] == 3
    assert a["methods"]["lerp"]["progress"] == pytest.approx((1.0 + 1.0 + 0.0) / 3)  # 0 counts, it is no gap
    assert t["left_out"] == ["runs/A-drex-4", "runs/A-lerp-3"] and "Left out" in markdown(t)
    b = next(r for r in t["rows"] if r["task"] == "B")
    assert b["demos_mean"] == pytest.approx((200 - 317) / 2)  # seed 1 once, though lerp and drex both ran it
    assert np.isnan(b["methods"]["lerp"]["normalized"][1])
    assert t["aggregates"]["lerp"]["no_score"] == 1 and t["aggregates"]["lerp"]["runs"] == 4
    assert np.isfinite(t["aggregates"]["lerp"]["iqm_ci"]).all()
    assert t["aggregates"]["drex"]["runs"] == 2  # B's drex run has no score: drex is scored on A alone
    old = {**report("A", "lerp", 5, 999), "_path": "runs/A-lerp-5"}  # an older report: deterministic only
    old["rl"] = {**old["rl"], "policy_mode": "deterministic"}
    t2 = build([report("A", "lerp", 0, 150), report("A", "lerp", 1, 250), old], reps=50)
    assert t2["rows"][0]["methods"]["lerp"]["returns"] == [150, 250]
    assert t2["left_out"] == ["runs/A-lerp-5 (evaluated deterministic only)"]
    one = build([report("A", "lerp", 0, 150)], reps=50)
    assert np.isnan(one["rows"][0]["methods"]["lerp"]["stdev"]) and "| 150.0 | n/a |" in markdown(one)


def test_find_runs_names_the_folders_without_a_report(tmp_path):
    from lerp.analysis.table import find_runs

    for name, files in (("a-0", ("run.json", "report.json")), ("a-1", ("run.json",)), ("old-2", ("report.json",))):
        (tmp_path / "runs" / name).mkdir(parents=True)
        for f in files:
            (tmp_path / "runs" / name / f).write_text("{}")
    found, unfinished = find_runs([tmp_path])
    assert [p.name for p in found] == ["a-0", "old-2"] and [p.name for p in unfinished] == ["a-1"]


def test_seed_ranges():
    assert parse_seeds("0-2,7") == (0, 1, 2, 7)
    assert parse_seeds("3") == (3,)


def status(out):
    return json.loads((out / "sweep.json").read_text())["status"]



@pytest.mark.slow  # minutes on an AVX2 machine (session 16: the suite took 22 min there)
def test_smoke_grid_on_local_ray_stopped_and_resumed(tmp_path, capsys):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "lerp.cli", "sweep", "--tasks", "CartPole-v1,Hopper-v5", "--methods", "lerp,drex",
           "--seeds", "0-1", "--preset", "smoke", "--out", str(out)]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 600
    while time.time() < deadline and not any((out / "runs").glob("*/.*.partial")):
        time.sleep(0.2)
    if driver.poll() is None:
        os.killpg(driver.pid, signal.SIGINT)  # stopped part-way, with runs under way
    driver.wait(timeout=120)
    finished = {p: p.stat().st_mtime_ns for p in out.glob("*/*/*/DONE")}  # stages finished at the stop
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    st = status(out)
    runs = {k: v for k, v in st.items() if "shared" not in k}
    assert len(runs) == 8 and all(v["status"] == "done" for v in runs.values()), st
    assert finished and all(p.stat().st_mtime_ns == t for p, t in finished.items())  # kept, not redone
    assert "sweep: 8/8 done" in res.stdout
    # a second rerun has nothing to do
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert again.returncode == 0 and "8/8 done" in again.stdout
    assert main(["table", str(out), "--out", str(tmp_path / "table")]) == 0
    table = json.loads((tmp_path / "table" / "table1.json").read_text())
    assert table["tasks"] == ["CartPole-v1", "Hopper-v5"] and table["methods"] == ["drex", "lerp"]
    assert all(r["methods"][m]["trials"] == 2 for r in table["rows"] for m in ("drex", "lerp"))
    for png in ("figure1.png", "aggregates.png"):
        assert (tmp_path / "table" / png).stat().st_size > 1000


@pytest.mark.slow  # minutes on an AVX2 machine (session 16: the suite took 22 min there)
def test_failed_runs_are_listed_with_their_error(tmp_path):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "lerp.cli", "sweep", "--tasks", "CartPole-v1", "--methods", "drex", "--seeds", "0",
           "--preset", "smoke", "--out", str(out), "--set", f"demos={tmp_path / 'gone.npz'}"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    assert res.returncode == 1
    assert "failed: CartPole-v1-drex-0: the run it builds on failed: lerp: error: no such file" in res.stdout, \
        res.stdout[-3000:]
    bad = subprocess.run([*cmd[:-2], "--set", "episodes-per-level=0"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "rollouts.episodes_per_level must be at least 1" in bad.stderr


@pytest.mark.parametrize("options, pattern", [
    (("--noise-hold", "abc"), "--set --noise-hold abc: argument --noise-hold: 'abc' is not a valid int"),
    (("--bogus", "1"), "--set --bogus 1: unrecognized arguments: --bogus 1"),
])
def test_a_bad_set_option_is_named_with_its_own_reason(options, pattern):
    """A grid's `--set` options are checked before Ray starts, with the parser's reason (a bad value of a real
    option is not reported as an unknown option)."""
    from lerp.errors import LerpError
    from lerp.sweep import SweepSpec, validate

    with pytest.raises(LerpError) as exc:
        validate(SweepSpec(("Hopper-v5",), ("lerp",), (0,), "smoke", options))
    assert pattern in str(exc.value) and "\n" not in str(exc.value)


def test_shared_stages_are_made_by_a_run_with_them_whatever_the_grid(tmp_path):
    """A grid of GIRIL (no rollouts or pairs stages) and GAIL still makes one shared folder up to the pairs,
    with a method that has those stages, and each cell copies from it."""
    from pathlib import Path

    from lerp.sweep import SHARED_METHOD, SHARED_UNTIL, Cell, SweepSpec, command

    spec = SweepSpec(("Hopper-v5",), ("giril", "gail"), (0,), "smoke")
    shared = command(Path(tmp_path), spec, Cell("Hopper-v5", None, 0), 1)
    assert shared[shared.index("--method") + 1] == SHARED_METHOD and shared[-1] == SHARED_UNTIL
    cell = command(Path(tmp_path), spec, Cell("Hopper-v5", "giril", 0), 1)
    assert cell[cell.index("--method") + 1] == "giril" and "--reuse" in cell


def test_ssrr_builds_on_the_grids_airl_run(tmp_path):
    """With AIRL in the grid, an SSRR cell copies from the AIRL run of its (task, seed) (its first step),
    otherwise from the shared stages."""
    from pathlib import Path

    from lerp.sweep import Cell, SweepSpec, command

    both = SweepSpec(("Hopper-v5",), ("ssrr", "airl"), (0,), "smoke")
    cmd = command(Path(tmp_path), both, Cell("Hopper-v5", "ssrr", 0), 1)
    assert Path(cmd[cmd.index("--reuse") + 1]).name == "Hopper-v5-airl-0"
    alone = SweepSpec(("Hopper-v5",), ("ssrr",), (0,), "smoke")
    cmd = command(Path(tmp_path), alone, Cell("Hopper-v5", "ssrr", 0), 1)
    assert Path(cmd[cmd.index("--reuse") + 1]).parent.name == "shared"
