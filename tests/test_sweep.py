"""`lerp sweep` on a local Ray and `lerp table`: a smoke grid run, stopped part-way and resumed; the
statistics on known numbers."""

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pytest

from lerp.analysis import stats
from lerp.analysis.table import build, markdown
from lerp.cli import main
from lerp.seeds import format_seeds, parse_seeds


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


def test_one_run_a_task_gives_no_interval_rather_than_a_zero_width_one(tmp_path):
    """With one run in every task there is nothing to resample: the IQM's and P(X > Y)'s intervals are n/a in
    the JSON (null), the table and the plot, not [x, x]; a second run in one task gives them a width again."""
    rng = np.random.default_rng(0)
    assert all(np.isnan(stats.stratified_bootstrap([np.array([1.0]), np.array([2.0])], np.mean, rng, reps=50)))
    lo, hi = stats.stratified_bootstrap([np.array([1.0, 3.0]), np.array([2.0])], np.mean, rng, reps=200)
    assert lo < hi
    assert all(np.isnan(stats.improvement_interval([np.array([2.0])], [np.array([1.0])], rng, reps=50)))
    single = [report("A", "lerp", 0, 150), report("A", "drex", 0, 50), report("B", "lerp", 0, 300, demos=200),
              report("B", "drex", 0, 100, demos=200)]
    t = build(single, reps=100)
    assert all(np.isnan(t["aggregates"]["lerp"]["iqm_ci"])) and all(np.isnan(t["improvement"]["lerp>drex"]["ci"]))
    text = markdown(t)
    assert "| lerp | 2 | 2 | 0 |" in text and "[1.50, 1.50]" not in text
    assert text.count("n/a (one run a task)") == 4, text  # two IQMs, two P(X > Y)
    assert main(["table", *map(str, _write_reports(tmp_path, single)), "--out", str(tmp_path / "t")]) == 0
    saved = json.loads((tmp_path / "t" / "table1.json").read_text())
    assert saved["aggregates"]["lerp"]["iqm_ci"] == [None, None]
    assert (tmp_path / "t" / "aggregates.png").stat().st_size > 1000
    two = build([*single, report("A", "lerp", 1, 250)], reps=200)
    lo, hi = two["aggregates"]["lerp"]["iqm_ci"]
    assert np.isfinite([lo, hi]).all() and lo < hi


def _write_reports(folder, reports):
    paths = []
    for i, r in enumerate(reports):
        run = folder / "runs" / f"run-{i}"
        run.mkdir(parents=True)
        (run / "report.json").write_text(json.dumps(r))
        paths.append(run)
    return paths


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
    # paired by seed on A (lerp - drex: 100 and 160); B has one common seed, too few for an interval
    [d] = t["paired"]
    assert (d["task"], d["a"], d["b"], d["seeds"], d["a_ahead"]) == ("A", "lerp", "drex", [0, 1], 2)
    assert d["mean"] == 130 and 100 <= d["ci"][0] <= d["ci"][1] <= 160
    assert "| A | lerp - drex | 2 | 130.0 | [" in markdown(t)
    swapped = build([report("A", "lerp", 0, 10), report("A", "lerp", 1, 20), report("A", "drex", 0, 50),
                     report("A", "drex", 1, 40)], reps=50)["paired"][0]
    assert (swapped["a"], swapped["mean"], swapped["a_ahead"]) == ("drex", 30, 2)  # the method ahead is named first


def test_a_table_whose_progress_is_the_return_has_no_progress_columns():
    """On Atari the progress measure is the game's score, the return itself: the table leaves out the progress
    columns that would repeat it, and keeps them as soon as one task measures progress otherwise."""
    def scored(task, method, seed, ret, demos=100.0):
        r = report(task, method, seed, ret, demos=demos, progress=ret)
        return {**r, "demos": {**r["demos"], "mean_progress": demos}}

    games = [scored("Pong", "lerp", 0, -19.0, demos=-8.0), scored("Pong", "drex", 0, -21.0, demos=-8.0),
             scored("Qbert", "lerp", 0, 505.0, demos=501.0)]
    text = markdown(build(games, reps=50))
    assert "progress" not in text.split("## Aggregates")[0].replace("progress measure is its return", "")
    assert "| Pong | -8.0 | 12.0 | 50.0 | 0.0 | -21.0 | n/a | 1 (0) | -19.0 | n/a | 1 (0) |" in text, text
    assert "| Qbert | 501.0 | 521.0 | 50.0 | 0.0 |  |  | 0 | 505.0 | n/a | 1 (1) |" in text, text
    mixed = markdown(build([*games, report("A", "lerp", 0, 150)], reps=50))
    assert "demos progress" in mixed and "| A | 100.0 | 120.0 | 1.0 |" in mixed


def test_table_names_the_machines_its_runs_trained_on():
    def on(r, cpu):
        return {**r, "stack": {"demos": {"cpu": "elsewhere"}, "rl": {"cpu": cpu}}}

    reps = [on(report("A", "lerp", s, 100), "x86_64, AVX2" if s < 3 else "x86_64, AVX512") for s in (0, 1, 2, 5, 6)]
    reps += [report("A", "drex", 4, 50)]
    text = markdown(build(reps, reps=50))
    assert "- x86_64, AVX2: A lerp (seeds 0-2)" in text
    assert "- x86_64, AVX512: A lerp (seeds 5-6)" in text
    assert "- unknown: A drex (seed 4)" in text


def test_a_tables_interval_depends_on_its_own_runs_alone():
    """Runs of another task or method added to the table leave a cell's paired interval where it was (each
    interval draws its bootstrap from its own generator), while another seed of the table draws others."""
    base = [report("A", "lerp", s, 100 + 40 * s + 7 * s * s) for s in range(5)] + \
           [report("A", "drex", s, 90 + 25 * s) for s in range(5)]
    more = base + [report("B", "lerp", s, 300 + 10 * s) for s in range(4)] + \
        [report("B", "drex", s, 200 + 30 * s) for s in range(4)] + [report("A", "gail", s, 50 + s) for s in range(5)]

    def interval(reports, seed=0):
        t = build(reports, seed=seed, reps=300)
        return next(d["ci"] for d in t["paired"] if d["task"] == "A" and {d["a"], d["b"]} == {"lerp", "drex"})

    assert interval(more) == interval(base)
    assert interval(base, seed=1) != interval(base)


def test_table_puts_the_papers_table_1_beside_the_cells_it_has(tmp_path):
    from lerp.analysis.table import paper_rows

    reps = [report("Hopper-v5", "lerp", 0, 150), report("Hopper-v5", "lerp", 1, 250),
            report("Hopper-v5", "ssrr", 0, 90), report("A", "lerp", 0, 10)]
    t = build(reps, reps=50)
    t["paper"] = paper_rows(t)
    got = {(r["task"], r["method"]): r for r in t["paper"]}
    assert set(got) == {("Hopper-v5", "bc"), ("Hopper-v5", "random"), ("Hopper-v5", "lerp")}  # no ssrr, no task A
    assert (got[("Hopper-v5", "lerp")]["paper_avg"], got[("Hopper-v5", "lerp")]["paper_stdev"]) == (2808.6, 471.4)
    md = markdown(t)
    assert "| Hopper-v5 | lerp | 200.0 +- 70.7 (2) | 2808.6 +- 471.4 |" in md
    assert "| Hopper-v5 | random | 0.0 | 15.9 +- 8.9 |" in md
    assert "Beside the paper" not in markdown(build(reps, reps=50))  # only when asked


def test_table_names_each_learner_and_the_cells_that_mix_two():
    ppo = {"algorithm": "PPO", "n_envs": 8, "n_steps": 256, "batch_size": 256, "n_epochs": 10,
           "learning_rate": 3e-4, "net_arch": [64, 64], "target_kl": None, "init": "bc", "init_log_std": -1.0}
    reps = [report("A", "lerp", 0, 150), report("A", "lerp", 1, 250), report("A", "drex", 0, 90),
            report("A", "drex", 1, 80), report("B", "lerp", 0, 300)]
    for r in reps[:3]:
        r["learner"] = ppo
    reps[4]["learner"] = {**ppo, "n_envs": 16, "n_steps": 128, "init": "scratch", "init_log_std": None}
    md = markdown(build(reps, reps=50))
    assert "- PPO 8 envs x 256 steps, minibatch 256, 10 epochs, lr 0.0003, MLP 64 x 64, from BC (log std -1): " \
           "A drex, A lerp" in md
    assert "- PPO 16 envs x 128 steps, minibatch 256, 10 epochs, lr 0.0003, MLP 64 x 64, from scratch: B lerp" in md
    assert "- not recorded: A drex" in md  # drex seed 1's report predates the key
    assert "Mixed learner settings within a cell (its Avg. mixes them): A drex." in md
    # the same PPO on two budgets (the steps each policy trained, rounded to its budget) is two learners
    reps[0]["rl"]["timesteps"], reps[1]["rl"]["timesteps"] = 500_736, 2_000_896
    md = markdown(build(reps, reps=50))
    assert "MLP 64 x 64, from BC (log std -1), 500k steps: A lerp" in md
    assert "MLP 64 x 64, from BC (log std -1), 2M steps: A lerp" in md
    assert "Mixed learner settings within a cell (its Avg. mixes them): A drex, A lerp." in md


def test_a_learners_budget_is_the_roundest_number_its_steps_allow():
    """PPO stops at the first whole rollout past its budget: the budget shown is the roundest number within one
    rollout under the steps trained."""
    from lerp.analysis.table import step_budget

    assert step_budget(500_736, 1024) == "500k" and step_budget(2_000_896, 1024) == "2M"
    assert step_budget(1_500_160, 1024) == "1.5M" and step_budget(12_500_992, 1024) == "12.5M"
    assert step_budget(600_064, 2048) == "600k" and step_budget(10_000_384, 2048) == "10M"
    assert step_budget(1_234_567, 1) == "1.234567M" and step_budget(640, 32) == "640"


def test_a_cnn_learner_is_named_as_one_in_the_table():
    """An Atari learner (``policy`` CnnPolicy, no hidden layers: linear heads on the Nature CNN's features) is
    named so, and so is one from a report made before ``policy`` was recorded (an empty net_arch)."""
    from lerp.analysis.table import learner_label

    cnn = {"algorithm": "PPO", "policy": "CnnPolicy", "n_envs": 8, "n_steps": 128, "batch_size": 256,
           "n_epochs": 4, "learning_rate": 2.5e-4, "net_arch": [], "target_kl": None, "init": "scratch"}
    label = "PPO 8 envs x 128 steps, minibatch 256, 4 epochs, lr 0.00025, the Nature CNN, linear heads, from scratch"
    assert learner_label(cnn) == label
    assert learner_label({k: v for k, v in cnn.items() if k != "policy"}) == label
    assert "MLP 64 x 64" in learner_label({**cnn, "policy": "MlpPolicy", "net_arch": [64, 64]})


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
    assert format_seeds([7, 0, 2, 1, 5]) == "0-2,5,7" and parse_seeds(format_seeds([7, 0, 2, 1, 5])) == (0, 1, 2, 5, 7)


def status(out):
    return json.loads((out / "sweep.json").read_text())["status"]



@pytest.mark.slow  # minutes on a 2-core AVX2 machine
def test_smoke_grid_on_local_ray_stopped_and_resumed(tmp_path, capsys, own_ray_tmp):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "lerp.cli", "sweep", "--tasks", "CartPole-v1,Hopper-v5", "--methods", "lerp,drex",
           "--seeds", "0-1", "--preset", "smoke", "--out", str(out)]
    driver = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True,
                              env=own_ray_tmp)
    deadline = time.time() + 600
    while time.time() < deadline and not any((out / "runs").glob("*/.*.partial")):
        time.sleep(0.2)
    if driver.poll() is None:
        os.killpg(driver.pid, signal.SIGINT)  # stopped part-way, with runs under way
    driver.wait(timeout=300)  # its runs and Ray's workers stop first: over 120 s on a 2-core machine under load
    finished = {p: p.stat().st_mtime_ns for p in out.glob("*/*/[!.]*/DONE")}  # stages finished at the stop
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=900, env=own_ray_tmp)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-2000:]
    st = status(out)
    runs = {k: v for k, v in st.items() if "shared" not in k}
    assert len(runs) == 8 and all(v["status"] == "done" for v in runs.values()), st
    assert finished and all(p.stat().st_mtime_ns == t for p, t in finished.items())  # kept, not redone
    assert "sweep: 8/8 done" in res.stdout
    # a second rerun has nothing to do
    again = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=own_ray_tmp)
    assert again.returncode == 0 and "8/8 done" in again.stdout
    assert main(["table", str(out), "--out", str(tmp_path / "table")]) == 0
    table = json.loads((tmp_path / "table" / "table1.json").read_text())
    assert table["tasks"] == ["CartPole-v1", "Hopper-v5"] and table["methods"] == ["drex", "lerp"]
    assert all(r["methods"][m]["trials"] == 2 for r in table["rows"] for m in ("drex", "lerp"))
    for png in ("figure1.png", "aggregates.png"):
        assert (tmp_path / "table" / png).stat().st_size > 1000


@pytest.mark.slow  # minutes on a 2-core AVX2 machine
def test_failed_runs_are_listed_with_their_error(tmp_path, own_ray_tmp):
    out = tmp_path / "sweep"
    cmd = [sys.executable, "-m", "lerp.cli", "sweep", "--tasks", "CartPole-v1", "--methods", "drex", "--seeds", "0",
           "--preset", "smoke", "--out", str(out), "--set", f"demos={tmp_path / 'gone.npz'}"]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env=own_ray_tmp)
    assert res.returncode == 1
    assert "failed: CartPole-v1-drex-0: the run it builds on failed: lerp: error: no such file" in res.stdout, \
        res.stdout[-3000:]
    bad = subprocess.run([*cmd[:-2], "--set", "episodes-per-level=0"], capture_output=True, text=True, timeout=120,
                         env=own_ray_tmp)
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

    from lerp.sweep import SHARED_UNTIL, Cell, SweepSpec, command, shared_method

    spec = SweepSpec(("Hopper-v5",), ("giril", "gail"), (0,), "smoke")
    shared = command(Path(tmp_path), spec, Cell("Hopper-v5", None, 0), 1)
    assert shared[shared.index("--method") + 1] == shared_method() and shared[-1] == SHARED_UNTIL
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


# --- Ray clusters, addresses, sweep folders and plans ------------------------------------------------------

def _free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _session_pids(sid):
    """The processes of session ``sid`` (from /proc): a node started in a session of its own, all of it."""
    pids = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
                if int(stat[stat.rindex(")") + 2:].split()[3]) == sid:
                    pids.append(int(d.name))
            except (OSError, ValueError, IndexError):
                pass
    return pids


def _session_of(pid):
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
        return int(stat[stat.rindex(")") + 2:].split()[3])
    except (OSError, ValueError, IndexError):
        return None


class RayCluster:
    """Ray nodes of a test's own on this machine: each ``ray start --block`` in a session of its own, with a
    temp dir (``RAY_TMPDIR``, so that its address file is no other process's) and ports of its own, stopped by
    SIGKILL to its session's processes (a machine lost), never by ``ray stop``, which ends every Ray process on
    the machine, other users' sweeps included."""

    def __init__(self):
        self.tmp = Path(tempfile.mkdtemp(prefix="lr-", dir="/tmp"))  # short: Ray's socket paths must fit 107 bytes
        self.env = {**os.environ, "RAY_TMPDIR": str(self.tmp), "RAY_USAGE_STATS_ENABLED": "0"}
        self.env.pop("RAY_ADDRESS", None)
        self.address = f"127.0.0.1:{_free_port()}"
        self.nodes = []

    def start(self, cpus, head=False):
        name = "ray" if head else f"node{len(self.nodes)}"  # the head's temp dir is RAY_TMPDIR's own `ray`
        ports = [f"--{k}={_free_port()}" for k in ("dashboard-agent-listen-port", "dashboard-agent-grpc-port",
                                                  "metrics-export-port", "runtime-env-agent-port")]
        args = [str(Path(sys.executable).parent / "ray"), "start", "--block", f"--num-cpus={cpus}",
                "--node-ip-address=127.0.0.1", f"--temp-dir={self.tmp / name}", *ports]
        if head:
            args += ["--head", f"--port={self.address.rsplit(':', 1)[1]}", "--include-dashboard=false",
                     f"--dashboard-port={_free_port()}", f"--ray-client-server-port={_free_port()}"]
        else:
            args += [f"--address={self.address}"]
        log = self.tmp / f"{name}.out"
        with open(log, "w") as f:
            node = subprocess.Popen(args, env=self.env, start_new_session=True, stdout=f, stderr=subprocess.STDOUT)
        self.nodes.append(node)
        deadline = time.time() + 120
        while "Ray runtime started" not in log.read_text():
            assert node.poll() is None and time.time() < deadline, log.read_text()[-3000:]
            time.sleep(0.5)
        return node

    def kill(self, node):
        """SIGKILL every process of the node (its raylet, its workers, the runs they started), as a machine
        that goes down; returns once none is left."""
        deadline = time.time() + 60
        while (pids := _session_pids(node.pid)) and time.time() < deadline:
            for pid in pids:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(pid, signal.SIGKILL)
            time.sleep(0.2)
        node.wait(timeout=30)
        assert not _session_pids(node.pid)

    def close(self):
        for node in self.nodes:
            self.kill(node)
        shutil.rmtree(self.tmp, ignore_errors=True)


@pytest.fixture
def ray_cluster():
    cluster = RayCluster()
    try:
        yield cluster
    finally:
        cluster.close()


@pytest.fixture
def own_ray_tmp():
    """An environment whose embedded Ray keeps its files in a temp dir of the test's own (not /tmp/ray)."""
    tmp = Path(tempfile.mkdtemp(prefix="lr-", dir="/tmp"))
    env = {**os.environ, "RAY_TMPDIR": str(tmp), "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    yield env
    shutil.rmtree(tmp, ignore_errors=True)


def sweep_cmd(out, *extra, tasks="CartPole-v1", methods="bc", seeds="0"):
    return [sys.executable, "-m", "lerp.cli", "sweep", "--tasks", tasks, "--methods", methods, "--seeds", seeds,
            "--preset", "smoke", "--out", str(out), *extra]


@pytest.mark.slow  # about a minute: a cluster started, and a sweep beside it
def test_a_plain_sweep_runs_on_its_own_ray_beside_a_running_cluster(tmp_path, ray_cluster):
    """A `ray start --head` on the machine (no CPUs, so that a sweep joining it could run nothing) neither
    crashes nor captures a sweep without --address: it starts its own local Ray, whether the cluster is found
    from the last `ray start`'s address file or from RAY_ADDRESS."""
    ray_cluster.start(cpus=0, head=True)
    assert (ray_cluster.tmp / "ray" / "ray_current_cluster").is_file()  # what a plain ray.init() would join
    res = subprocess.run(sweep_cmd(tmp_path / "s"), env=ray_cluster.env, capture_output=True, text=True,
                         timeout=600)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    assert "sweep: 1/1 done" in res.stdout
    assert f"next: lerp table {tmp_path / 's'} --out {tmp_path / 's' / 'table'}" in res.stdout
    port = ray_cluster.address.rsplit(":", 1)[1]
    probe = ("import ray; from lerp.sweep import connect; connect(None, 1); "
             "print('GCS', ray.get_runtime_context().gcs_address); ray.shutdown()")
    env = {**ray_cluster.env, "RAY_ADDRESS": ray_cluster.address}
    res = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    gcs = [ln for ln in res.stdout.splitlines() if ln.startswith("GCS")]
    assert gcs and not gcs[0].endswith(f":{port}"), res.stdout


def test_a_wrong_address_is_one_error_line_within_seconds(tmp_path, own_ray_tmp):
    """Nothing listening at --address: exit 2 with one line naming the address, in seconds, not Ray's
    warnings for minutes; `auto` with no `ray start` cluster here and no RAY_ADDRESS likewise (Ray's own `auto`
    would attach to any Ray process on the machine, another user's embedded sweep included)."""
    port = _free_port()
    start = time.time()
    res = subprocess.run(sweep_cmd(tmp_path / "s", "--address", f"127.0.0.1:{port}"), env=own_ray_tmp,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2, res.stdout[-2000:] + res.stderr[-2000:]
    assert time.time() - start < 60
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith(f"lerp: error: --address 127.0.0.1:{port}: no Ray cluster "
                                                   "answers there (connection refused"), res.stderr
    res = subprocess.run(sweep_cmd(tmp_path / "s", "--address", "auto"), env=own_ray_tmp, capture_output=True,
                         text=True, timeout=120)
    assert res.returncode == 2 and res.stderr.startswith("lerp: error: --address auto: no Ray cluster started "
                                                         "with `ray start`"), res.stderr
    assert res.stderr.count("\n") == 1


@pytest.fixture(scope="module")
def smoke_sweep(tmp_path_factory):
    """A finished sweep: CartPole-v1, bc and drex, seed 0, at the smoke preset, on an embedded Ray."""
    out = tmp_path_factory.mktemp("smoke") / "sweep"
    tmp = Path(tempfile.mkdtemp(prefix="lr-", dir="/tmp"))
    env = {**os.environ, "RAY_TMPDIR": str(tmp), "RAY_USAGE_STATS_ENABLED": "0"}
    env.pop("RAY_ADDRESS", None)
    try:
        res = subprocess.run(sweep_cmd(out, methods="bc,drex"), env=env, capture_output=True, text=True,
                             timeout=900)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    assert res.returncode == 0, res.stdout[-2000:] + res.stderr[-3000:]
    return out


@pytest.mark.slow  # a real sweep, about a minute
def test_status_takes_a_sweep_folder_and_its_entries(smoke_sweep, capsys):
    assert main(["status", str(smoke_sweep)]) == 0
    table = capsys.readouterr().out
    runs = [str(smoke_sweep / "shared" / "CartPole-v1-0"), str(smoke_sweep / "runs" / "CartPole-v1-bc-0"),
            str(smoke_sweep / "runs" / "CartPole-v1-drex-0")]
    rows = [ln for ln in table.splitlines() if ln.startswith(f"| {smoke_sweep}")]
    assert [r.split(" | ")[0][2:] for r in rows] == runs, table
    assert all("| CartPole-v1 |" in r and "no process" in r for r in rows)
    assert main(["status", *map(str, sorted(smoke_sweep.iterdir())), "--json"]) == 0  # SWEEP/*
    got = json.loads(capsys.readouterr().out)
    assert sorted(r["run"] for r in got) == sorted(runs) and not any("error" in r for r in got)
    assert {r["method"] for r in got} == {"lerp", "bc", "drex"} and all(r["done"] for r in got)


@pytest.mark.slow  # a real sweep, about a minute
def test_plan_of_a_finished_and_a_half_finished_sweep(smoke_sweep):
    """--plan on the sweep folder: the grid it ran is all done (no CPU-hours left); the same grid on two seeds
    has seed 1 to do, estimated from seed 0's own stage times; the command starts no Ray."""
    from lerp.sweep import RUN_OVERHEAD_S, Cell, SweepSpec, own_stages, plan

    done = plan(smoke_sweep, SweepSpec(("CartPole-v1",), ("bc", "drex"), (0,), "smoke"))
    assert done["counts"]["done"] == 2 and done["counts"]["to do"] == 0 and done["cpu_hours_left"] == 0
    spec = SweepSpec(("CartPole-v1",), ("bc", "drex"), (0, 1), "smoke")
    half = plan(smoke_sweep, spec, cpus_per_run=2)
    rows = {r["cell"]: r for r in half["rows"]}
    assert half["counts"] == {"done": 2, "under way": 0, "interrupted": 0, "failed": 0, "stale": 0, "to do": 2}
    seconds = 0.0
    for name, cell in (("CartPole-v1-shared-1", Cell("CartPole-v1", None, 1)),
                       ("CartPole-v1-drex-1", Cell("CartPole-v1", "drex", 1)),
                       ("CartPole-v1-bc-1", Cell("CartPole-v1", "bc", 1))):
        folder = smoke_sweep / ("shared/CartPole-v1-0" if cell.method is None else f"runs/CartPole-v1-{cell.method}-0")
        own = own_stages(spec, cell)
        expected = sum(json.loads((folder / s / "DONE").read_text())["seconds"] for s in own) + RUN_OVERHEAD_S
        assert rows[name]["state"] == "to do" and rows[name]["estimate"] == "measured"
        assert rows[name]["stages_left"] == list(own) and rows[name]["seconds"] == pytest.approx(expected, abs=0.1)
        seconds += expected
    assert half["cpu_hours_left"] == pytest.approx(seconds * 2 / 3600, abs=1e-4)
    script = ("import sys; from lerp.cli import main; rc = main(" + repr(
        ["sweep", "--tasks", "CartPole-v1", "--methods", "bc,drex", "--seeds", "0-1", "--preset", "smoke",
         "--out", str(smoke_sweep), "--plan"]) + "); print('ray imported:', 'ray' in sys.modules); sys.exit(rc)")
    res = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    assert "| CartPole-v1 | drex | 1 (0) |  |  |  |  | 1 (1) |" in res.stdout, res.stdout
    assert "ray imported: False" in res.stdout and "CPU-hours left:" in res.stdout


def _fake_run(folder, task, method, seed, preset, seconds, report=True, steps=600_000):
    """A run folder with finished stages of the given wall seconds (their markers), as the estimator reads it."""
    folder.mkdir(parents=True)
    (folder / "run.json").write_text(json.dumps({"task": task, "seed": seed}))
    (folder / "config.json").write_text(json.dumps({"task": task, "method": method, "seed": seed,
                                                    "preset": preset, "rl": {"steps": steps}}))
    for stage, s in seconds.items():
        (folder / stage).mkdir()
        (folder / stage / "DONE").write_text(json.dumps({"format": 2, "seconds": s, "files": {}}))
    if report:
        (folder / "report.json").write_text("{}")


def test_plan_estimates_from_the_sweeps_own_stage_times_or_the_table(tmp_path):
    """Stages measured in the sweep folder (the median over its runs of the task, method and preset) estimate
    the rest; an interrupted learner counts what its snapshot has left; a run held by a process is under way;
    a failed one is counted apart; a method with nothing measured takes the per-preset table."""
    import filelock

    from lerp.sweep import RUN_OVERHEAD_S as O
    from lerp.sweep import STAGE_ESTIMATES, SweepSpec, plan, plan_markdown

    shared = {"demonstrator": 60.0, "demos": 1.0, "unseen": 0.0, "bc": 2.0, "rollouts": 3.0, "pairs": 1.0}
    own = {"reward": 400.0, "rl": 500.0, "eval": 10.0}
    for seed in (0, 1, 2):
        _fake_run(tmp_path / "shared" / f"Hopper-v5-{seed}", "Hopper-v5", "lerp", seed, "quick",
                  {k: v * (1 + seed) for k, v in shared.items()})  # medians: 2x the seed 0 times
    _fake_run(tmp_path / "runs" / "Hopper-v5-lerp-0", "Hopper-v5", "lerp", 0, "quick", {**shared, **own})
    _fake_run(tmp_path / "runs" / "Hopper-v5-lerp-1", "Hopper-v5", "lerp", 1, "quick",
              {**shared, "reward": 300.0}, report=False)  # interrupted in the learner, a quarter done
    (tmp_path / "runs" / "Hopper-v5-lerp-1" / ".rl.snapshot").mkdir()
    (tmp_path / "runs" / "Hopper-v5-lerp-1" / ".rl.snapshot" / "state.json").write_text('{"timesteps": 150000}')
    held = tmp_path / "runs" / "Hopper-v5-lerp-2"
    _fake_run(held, "Hopper-v5", "lerp", 2, "quick", shared, report=False)
    _fake_run(tmp_path / "runs" / "Hopper-v5-lerp-9", "Hopper-v5", "lerp", 9, "paper", {"rl": 9999.0})  # another preset
    (tmp_path / "sweep.json").write_text(json.dumps({"status": {"Hopper-v5-drex-1": {
        "status": "failed", "error": "lerp: error: something"}}}))
    lock = filelock.FileLock(held / ".lock")
    lock.acquire()
    try:
        (held / ".lock.json").write_text(json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                                                     "since": "now", "command": []}))
        p = plan(tmp_path, SweepSpec(("Hopper-v5",), ("lerp", "drex"), (0, 1, 2, 3), "quick"))
    finally:
        lock.release()
    rows = {r["cell"]: r for r in p["rows"]}
    assert rows["Hopper-v5-lerp-0"]["state"] == "done" and rows["Hopper-v5-lerp-0"]["seconds"] == 0
    r1 = rows["Hopper-v5-lerp-1"]
    assert r1["state"] == "interrupted" and r1["stages_left"] == ["rl", "eval"]
    assert r1["seconds"] == pytest.approx(500 * 0.75 + 10 + O) and r1["estimate"] == "measured"
    assert rows["Hopper-v5-lerp-2"]["state"] == "under way"
    assert f"pid {os.getpid()}" in rows["Hopper-v5-lerp-2"]["held_by"]
    assert rows["Hopper-v5-lerp-2"]["seconds"] == pytest.approx(350 + 500 + 10 + O)  # reward: median of 400, 300
    assert rows["Hopper-v5-shared-3"]["seconds"] == pytest.approx(sum(shared.values()) * 2 + O)
    table = STAGE_ESTIMATES[("*", "quick")]
    drex = table["reward"] + table["rl"] + table["*"] + O
    assert rows["Hopper-v5-drex-0"]["estimate"] == "table" and rows["Hopper-v5-drex-0"]["seconds"] == drex
    assert rows["Hopper-v5-drex-1"]["state"] == "failed"
    assert p["counts"] == {"done": 1, "under way": 1, "interrupted": 1, "failed": 1, "stale": 0, "to do": 4}
    assert p["cpu_hours_failed"] == pytest.approx(drex / 3600)
    expected = (sum(shared.values()) * 2 + O + r1["seconds"] + 2 * (860 + O) + 3 * drex) / 3600  # shared-3, lerp-1..3
    assert p["cpu_hours_left"] == pytest.approx(expected)
    text = plan_markdown(p)
    assert "| Hopper-v5 | lerp | 1 (0) | 1 (2) | 1 (1) |  |  | 1 (3) |" in text, text
    assert "- Hopper-v5-drex-1: failed, lerp: error: something" in text
    assert f"CPU-hours left: {expected:.2f}" in text


def test_plan_table_takes_a_tasks_own_row_before_its_familys(tmp_path):
    """A game with a longer quick budget (Pong) is estimated from its own row, another game from the family's."""
    from lerp.sweep import RUN_OVERHEAD_S as O
    from lerp.sweep import STAGE_ESTIMATES, SweepSpec, plan

    p = plan(tmp_path, SweepSpec(("ALE/Pong-v5", "ALE/Seaquest-v5"), ("drex",), (0,), "quick"))
    rows = {r["cell"]: r for r in p["rows"]}
    pong, family = STAGE_ESTIMATES[("ALE/Pong-v5", "quick")], STAGE_ESTIMATES[("atari", "quick")]
    assert pong["rl"] > family["rl"] and pong["demonstrator"] > family["demonstrator"]
    assert rows["ALE_Pong-v5-drex-0"]["seconds"] == pytest.approx(pong["reward"] + pong["rl"] + pong["eval"] + O)
    assert rows["ALE_Seaquest-v5-drex-0"]["seconds"] == pytest.approx(
        family["reward"] + family["rl"] + family["eval"] + O)
    assert rows["ALE_Pong-v5-shared-0"]["seconds"] > rows["ALE_Seaquest-v5-shared-0"]["seconds"]
    # a policy stage with an entry of its own (GAIL's, its discriminator's steps on frames) is estimated from it
    rows = {r["cell"]: r for r in plan(tmp_path, SweepSpec(("ALE/Pong-v5",), ("gail", "giril"), (0,), "quick"))["rows"]}
    assert pong["gail"] > pong["giril"] > pong["rl"]
    assert rows["ALE_Pong-v5-gail-0"]["seconds"] == pytest.approx(pong["gail"] + pong["eval"] + O)
    assert rows["ALE_Pong-v5-giril-0"]["seconds"] == pytest.approx(pong["giril"] + pong["eval"] + O)


def test_a_folder_made_with_other_settings_is_listed_and_remade_on_request(tmp_path, capsys):
    """A shared folder whose demonstrator was made before the preset changed (here: the sweep's own
    --demonstrator-steps) is stale: --plan lists it with the setting's old and new value and every stage built
    on it, counted apart, and estimates nothing from its stages' times; the sweep keeps it by default and with
    --remake-stale moves it to stale/ (kept) to be made again. The same folder under the settings it was made with
    is not stale."""
    from lerp.sweep import Cell, SweepSpec, _handle_stale, measured, paths, plan, plan_markdown, shared_stages

    same = SweepSpec(("CartPole-v1",), ("drex",), (0,), "smoke")
    folder = paths(tmp_path, Cell("CartPole-v1", None, 0))[0]
    res = subprocess.run([sys.executable, "-m", "lerp.cli", "run", "--task", "CartPole-v1", "--preset", "smoke",
                          "--method", "lerp", "--until", "demos", "--out", str(folder)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    steps = json.loads((folder / "demonstrator" / "config.json").read_text())["config"]["demonstrator"]["steps"]
    rows = {r["cell"]: r for r in plan(tmp_path, same)["rows"]}
    assert rows["CartPole-v1-shared-0"]["state"] == "interrupted" and not rows["CartPole-v1-shared-0"]["changed"]
    assert ("CartPole-v1", "shared", "demonstrator") in measured(tmp_path, same)

    other = SweepSpec(("CartPole-v1",), ("drex",), (0,), "smoke", ("--demonstrator-steps", str(steps * 2)))
    p = plan(tmp_path, other)
    row = {r["cell"]: r for r in p["rows"]}["CartPole-v1-shared-0"]
    assert row["state"] == "stale" and list(row["changed"]) == ["demonstrator", "demos"]
    assert row["changed"]["demonstrator"] == f"demonstrator.steps: {steps} -> {steps * 2}"
    assert row["changed"]["demos"] == "input stage demonstrator changed"
    assert row["stages_left"] == list(shared_stages())  # remade from nothing, counted apart from the rest
    # its stages' times are not the new settings' (a budget changed): nothing measured, the table estimates it
    assert measured(tmp_path, other) == {} and row["estimate"] == "table"
    assert p["cpu_hours_stale"] == pytest.approx(row["cpu_hours"]) and row["cpu_hours"] > 0
    assert p["cpu_hours_left"] == pytest.approx(sum(r["cpu_hours"] for r in p["rows"] if r is not row))
    text = plan_markdown(p)
    assert (f"- CartPole-v1-shared-0: stale, made with other settings (demonstrator: demonstrator.steps: {steps} -> "
            f"{steps * 2} (and 1 stage built on it)); --remake-stale") in text, text

    _handle_stale(tmp_path, other, remake=False)
    assert "kept: the methods' runs make these stages themselves" in capsys.readouterr().out
    assert (folder / "demonstrator" / "DONE").exists()
    _handle_stale(tmp_path, other, remake=True)
    out = capsys.readouterr().out
    moved = list((tmp_path / "stale").iterdir())
    assert not folder.exists() and len(moved) == 1 and (moved[0] / "demonstrator" / "DONE").exists()
    assert f"moved to {moved[0]}, made again" in out
    assert {r["cell"]: r for r in plan(tmp_path, other)["rows"]}["CartPole-v1-shared-0"]["state"] == "to do"


def _wait_for(what, timeout, why):
    deadline = time.time() + timeout
    while (got := what()) is None or got is False:
        assert time.time() < deadline, why()
        time.sleep(0.2)
    return got


def _holder_pid(folder):
    try:
        return json.loads((folder / ".lock.json").read_text())["pid"]
    except (OSError, ValueError, KeyError):
        return None


@pytest.mark.slow  # 5-10 minutes: a two-node cluster, a node lost, the driver stopped and run again
def test_a_sweep_survives_losing_a_node_and_its_drivers_own_stop(tmp_path, ray_cluster, capsys):
    """A head and a worker node (a CPU each) on this machine; the worker is SIGKILLed, all of it, while a run is
    in its learner there: Ray runs the lost run again on the head, where it goes on from its folder's last
    finished stage and the learner from its snapshot. The driver is then stopped (SIGINT) and run again: every
    run ends done, with nothing finished redone, no folder locked, half-written or damaged. The figures are
    printed (run with -s) for results/reliability.md."""
    import filelock

    from lerp.pipeline.runs import stage_damage
    from lerp.pipeline.status import held_by
    from lerp.sweep import ATTEMPT

    head = ray_cluster.start(cpus=1, head=True)
    worker = ray_cluster.start(cpus=1)
    out = tmp_path / "sweep"
    cmd = sweep_cmd(out, "--address", ray_cluster.address, "--set", "rl-steps=30000", methods="lerp,drex",
                    seeds="0-1")
    log1 = tmp_path / "driver1.out"
    with open(log1, "w") as f:
        driver = subprocess.Popen(cmd, env=ray_cluster.env, start_new_session=True, stdout=f,
                                  stderr=subprocess.STDOUT)
    try:
        def on_worker_in_its_learner():
            for run in sorted((out / "runs").glob("*")):
                pid = _holder_pid(run)
                if (run / ".rl.snapshot" / "state.json").exists() and pid and _session_of(pid) == worker.pid:
                    return run
            return None

        victim = _wait_for(on_worker_in_its_learner, 600, lambda: log1.read_text()[-3000:])
        lost_pid = _holder_pid(victim)
        ray_cluster.kill(worker)
        killed = time.time()
        assert _session_of(lost_pid) is None  # the run's `lerp run` went down with its node
        _wait_for(lambda: "sweep: lost node" in log1.read_text(), 180, lambda: log1.read_text()[-3000:])
        seen = time.time() - killed
        def resumed() -> bool:
            return any((victim / d / "resumed.json").exists() for d in (".rl.partial", "rl"))

        # the lost run again under way on the head (seen holding its folder), or already gone on there: a fast
        # machine resumes a 30k-step learner from its snapshot in the time between two looks
        _wait_for(lambda: resumed() or ((pid := _holder_pid(victim)) and pid != lost_pid
                                        and _session_of(pid) == head.pid), 300, lambda: log1.read_text()[-3000:])
        _wait_for(resumed, 300, lambda: log1.read_text()[-3000:])  # its learner gone on from the lost snapshot
        os.killpg(driver.pid, signal.SIGINT)  # the driver's own stop, with runs under way
        driver.wait(timeout=120)
    finally:
        if driver.poll() is None:
            os.killpg(driver.pid, signal.SIGKILL)
    finished = {p: p.stat().st_mtime_ns for p in out.glob("*/*/[!.]*/DONE")}  # not a partial folder's
    res = subprocess.run(cmd, env=ray_cluster.env, capture_output=True, text=True, timeout=1200)
    assert res.returncode == 0, log1.read_text()[-3000:] + res.stdout[-3000:] + res.stderr[-3000:]
    assert "sweep: 4/4 done" in res.stdout
    state = json.loads((out / "sweep.json").read_text())
    assert all(v["status"] == "done" for v in state["status"].values()) and len(state["status"]) >= 4
    assert all(p.stat().st_mtime_ns == t for p, t in finished.items())  # nothing finished was redone
    assert len(state["nodes_lost"]) == 1 and victim.name in state["nodes_lost"][0]["runs"]
    assert json.loads((victim / "rl" / "resumed.json").read_text())  # the learner went on from its snapshot
    tries = {}
    for log in (out / "logs").glob("*.log"):  # the first driver's attempts of each run, and their nodes
        lines = [ln.split() for ln in log.read_text().splitlines() if ln.startswith(ATTEMPT)]
        first = [w for w in lines if w[4] == lines[0][4]]
        tries[log.stem] = {"attempts": len(first), "nodes": len({w[6] for w in first})}
    retried = sorted(k for k, v in tries.items() if v["attempts"] > 1)
    assert victim.name in retried and tries[victim.name]["nodes"] == 2
    for folder in [*out.glob("shared/*"), *out.glob("runs/*")]:
        assert not list(folder.glob(".*.partial")) and not list(folder.glob(".*.snapshot")), folder
        assert held_by(folder) == ""
        filelock.FileLock(folder / ".lock").acquire(timeout=0)  # free: no lock of a lost process is left
        assert all(stage_damage(folder, d.parent.name) is None for d in folder.glob("*/DONE"))
    with capsys.disabled():
        print(f"\nnode loss: nodes lost {len(state['nodes_lost'])}, runs retried {len(retried)} ({', '.join(retried)}),"
              f" runs lost {sum(v['status'] != 'done' for v in state['status'].values())}, the driver stopped once "
              f"and run again: {sum(1 for c in state['status'] if 'shared' not in c)} runs done; the lost run's "
              f"learner went on from {json.loads((victim / 'rl' / 'resumed.json').read_text())}; the loss seen by "
              f"the driver {seen:.0f} s after the kill")


def test_execute_tells_a_killed_run_from_a_stopped_or_failed_one(tmp_path):
    """A SIGKILLed `lerp run` (the OOM killer, a machine's loss seen from a live worker) raises RunKilled, which
    Ray runs again; one stopped by SIGTERM or failing is a result with its reason; each attempt is counted."""
    from lerp.sweep import RunKilled, attempts, execute

    log = tmp_path / "run.log"
    suicide = [sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIG{})"]
    with pytest.raises(RunKilled, match="SIGKILL"):
        execute([suicide[0], suicide[1], suicide[2].format("KILL")], str(log), token="t1")
    stopped = execute([suicide[0], suicide[1], suicide[2].format("TERM")], str(log), token="t1")
    assert stopped["ok"] is False and stopped["error"] == "lerp run was stopped by SIGTERM"
    failed = execute([sys.executable, "-c", "print('lerp: error: no such file: x'); raise SystemExit(2)"],
                     str(log), token="t1")
    assert failed == {**failed, "ok": False, "error": "lerp: error: no such file: x", "attempts": 3}
    assert [a["pid"] for a in attempts(log, "t1")] == [str(os.getpid())] * 3 and attempts(log, "t2") == []


def test_a_run_killed_under_a_live_worker_is_run_again(tmp_path, own_ray_tmp):
    """On an embedded Ray, the sweep's task: a run whose `lerp run` is SIGKILLed on its first attempt is run
    again and its result counts two attempts."""
    marker = tmp_path / "first"
    script = f"""
import sys, ray
from lerp.sweep import connect, remote_execute
connect(None, 1)
remote = remote_execute(1)
cmd = [sys.executable, "-c", "import os, pathlib, signal; p = pathlib.Path({str(marker)!r}); "
       "(p.exists() or (p.touch(), os.kill(os.getpid(), signal.SIGKILL)))"]
print("RESULT", ray.get(remote.remote(cmd, {str(tmp_path / "run.log")!r}, None, "tok")))
ray.shutdown()
"""
    res = subprocess.run([sys.executable, "-c", script], env=own_ray_tmp, capture_output=True, text=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr[-3000:]
    result = eval(next(ln for ln in res.stdout.splitlines() if ln.startswith("RESULT"))[7:])
    assert result["ok"] is True and result["attempts"] == 2, result


def test_status_reads_a_sweep_folder_as_its_runs(tmp_path, capsys):
    """`lerp status SWEEP` and `lerp status SWEEP/*` list the sweep's shared folders and runs (its logs and
    sweep.json are no run folders, and no error); a folder that is neither stays an error row."""
    from lerp.config import resolve, to_dict
    from lerp.pipeline.status import run_folders

    sweep = tmp_path / "sweep"
    folders = [sweep / "shared" / "CartPole-v1-0", sweep / "runs" / "CartPole-v1-bc-0",
               sweep / "runs" / "CartPole-v1-drex-0"]
    for folder, method in zip(folders, ("lerp", "bc", "drex"), strict=True):
        folder.mkdir(parents=True)
        (folder / "run.json").write_text(json.dumps({"task": "CartPole-v1", "seed": 0}))
        (folder / "config.json").write_text(json.dumps(to_dict(resolve("CartPole-v1", "smoke", 0, method=method))))
    (sweep / "logs").mkdir()
    (sweep / "logs" / "CartPole-v1-bc-0.log").write_text("")
    (sweep / "sweep.json").write_text("{}")
    assert run_folders([sweep]) == folders
    assert sorted(run_folders(sorted(sweep.iterdir()))) == sorted(folders)
    assert run_folders([sweep / "runs", sweep / "runs" / "CartPole-v1-bc-0"]) == folders[1:]
    assert main(["status", str(sweep)]) == 0
    out = capsys.readouterr().out
    assert [ln.split(" | ")[0][2:] for ln in out.splitlines() if ln.startswith(f"| {sweep}")] == list(map(str, folders))
    assert main(["status", *map(str, sorted(sweep.iterdir())), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert sorted(r["method"] for r in rows) == ["bc", "drex", "lerp"] and not any("error" in r for r in rows)
    assert main(["status", str(tmp_path / "elsewhere"), str(sweep / "runs")]) == 0
    assert "| " + str(tmp_path / "elsewhere") + " | " in capsys.readouterr().out
