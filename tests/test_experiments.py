"""The lab (``experiments/``): every study runs on a small fixture of run reports, the manifest covers every kept
file of ``results/``, and the regenerate command rebuilds committed tables byte for byte from committed inputs."""

from __future__ import annotations

import glob
import importlib
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # experiments/ is a top-level package beside src/, not installed
    sys.path.insert(0, str(ROOT))

from experiments import common, regenerate  # noqa: E402

MODULES = ["atari", "baselines", "bc_selection", "curve_budget", "diagnose", "draws", "early_collapse", "exploit",
           "extrapolation",
           "freeze_check", "gpu_atari_paper_stage", "lever", "pair_cues", "paper_preset", "perf_check", "posture",
           "ppo_stability", "quick", "reaches", "regenerate", "reliability", "reward_tables"]


def report(task: str, method: str, seed: int, ret: float, demos: float = 500.0, progress: float = 40.0,
           demos_progress: float = 35.0, preset: str = "quick") -> dict:
    """A run's report.json as `lerp report` writes it, with the fields the studies read."""
    curve = [{"timesteps": t, "mean_return": ret * t / 600_000 + 10 * np.sin(t), "std_return": 5.0,
              "mean_length": 1000.0, "mean_progress": progress * t / 600_000, "train_true_return": None}
             for t in range(0, 650_000, 50_000)]
    return {
        "schema_version": 2, "task": task, "method": method, "objective": method, "seed": seed, "preset": preset,
        "progress_label": "forward progress (m)",
        "demos": {"returns": [demos - 10, demos + 10], "mean": demos, "std": 10.0, "best": demos + 10,
                  "mean_length": 1000.0, "mean_progress": demos_progress},
        "bc": {"mean": demos - 50 + 10 * seed, "std": 20.0, "best": demos, "mean_length": 1000.0,
               "mean_progress": 30.0},
        "random": {"mean": -280.0, "std": 10.0, "best": -260.0, "mean_length": 1000.0, "mean_progress": -1.0},
        "noise_curve": [{"eta": e, "mean_return": demos * (1 - e), "std_return": 10.0, "mean_length": 1000.0,
                         "mean_progress": 30.0 * (1 - e), "episodes": 5} for e in (0.0, 0.05, 0.5, 0.95)],
        "reward": {"pref_acc_entire": 0.95, "pref_acc_similar": 0.8, "corr_synthetic": 0.9 - 0.01 * seed,
                   "corr_initial": 0.5, "corr_better": -0.3 + 0.1 * seed},
        "rl": {"mean": ret, "std": 20.0, "mean_length": 1000.0, "mean_progress": progress, "episodes": 10,
               "timesteps": 600_000, "policy_mode": "stochastic",
               "other_mode": {"policy_mode": "deterministic", "mean": ret + 30, "std": 5.0, "mean_length": 1000.0,
                              "mean_progress": progress + 2}},
        "curve": curve,
        "timing": {"demonstrator": 60.0, "demos": 1.0, "bc": 5.0, "rollouts": 10.0, "pairs": 1.0, "reward": 100.0,
                   "rl": 300.0, "eval": 3.0},
        "notes": ["The learner's PPO was interrupted and went on from its snapshot at 250000 steps (its environments "
                  "started new episodes there; `rl/resumed.json`)."] if seed == 1 else [],
    }


def write_runs(folder: Path, task: str, method: str, returns: list[float], **kw: float) -> Path:
    for seed, ret in enumerate(returns):
        run = folder / f"{task.split('/')[-1]}-{method}-{seed}"
        run.mkdir(parents=True)
        (run / "report.json").write_text(json.dumps(report(task, method, seed, ret, **kw)))
    return folder


@pytest.fixture
def lab(tmp_path: Path) -> Path:
    """A base, a lever, two redraws of the base and D-REX on its data: three HalfCheetah seeds each."""
    hc = "HalfCheetah-v5"
    write_runs(tmp_path / "base", hc, "lerp", [600.0, 300.0, 900.0])
    write_runs(tmp_path / "lever", hc, "lerp", [700.0, 200.0, 1000.0])
    write_runs(tmp_path / "draw1", hc, "lerp", [550.0, 350.0, 800.0])
    write_runs(tmp_path / "draw2", hc, "lerp", [650.0, -300.0, 950.0])
    write_runs(tmp_path / "drex", hc, "drex", [400.0, 100.0, 800.0])
    return tmp_path


def run(module: str, *args: object) -> None:
    importlib.import_module(f"experiments.{module}").main([str(a) for a in args])


@pytest.mark.parametrize("module", MODULES)
def test_every_study_has_an_argparse_command_line(module: str, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exit_:
        run(module, "--help")
    assert exit_.value.code == 0
    assert "usage: python -m experiments." in capsys.readouterr().out


def test_the_studies_share_the_librarys_statistics_and_verdict(lab: Path) -> None:
    runs = common.reports([lab / "base"])
    assert [r["seed"] for r in runs] == [0, 1, 2] and all(r["rl"]["policy_mode"] == "stochastic" for r in runs)
    assert common.ms([1.0, 2.0, 3.0], 1) == "2.0 +- 1.0"  # the sample std (n - 1)
    assert [common.beats(r) for r in runs] == [True, False, True]  # return above 500 and progress 40 >= 35
    low, high = common.paired_interval([1.0, 2.0, 3.0, 4.0])
    assert 1.0 <= low < 2.5 < high <= 4.0


def test_lever_returns_pairs_the_seeds_and_names_the_sign(lab: Path) -> None:
    out = lab / "compare.md"
    run("lever", "returns", "--base", lab / "base", "--lever", lab / "lever", "--name", "the lever", "--out", out)
    text = out.read_text()
    assert "| HalfCheetah-v5 | 3 | 600 +- 300 | 2 of 3 | 633 +- 404 | 2 of 3 | +33" in text
    assert "paired difference: the lever minus base" in text


def test_lever_reward_compares_two_analyses(lab: Path) -> None:
    for name, shift in (("a", 0.0), ("b", 0.5)):
        runs = [{"task": "HalfCheetah-v5", "seed": s, "corr_better": -0.5 + shift + 0.1 * s} for s in range(3)]
        (lab / f"{name}.json").write_text(json.dumps({"runs": runs}))
    run("lever", "reward", "--base", lab / "a.json", "--lever", lab / "b.json", "--out", lab / "r.md")
    assert "paired difference +0.50 [+0.50, +0.50] (95% bootstrap); higher on 3 of 3" in (lab / "r.md").read_text()


def test_draws_variance_and_a_lever_against_the_draws(lab: Path) -> None:
    run("draws", "variance", "--base", lab / "base", "--reward", lab / "draw1", "--rl", lab / "draw2",
        "--out", lab / "v.md")
    text = (lab / "v.md").read_text()
    assert "between seeds (base runs): std 300 over 3 seeds; 2 beat" in text
    assert "every draw of the base's config pooled: 9 runs" in text
    run("draws", "lever", "--draws", lab / "base", lab / "draw1", lab / "draw2", "--lever", lab / "lever",
        "--out", lab / "l.md")
    assert "Mean over seeds of (lever minus the base draws' mean)" in (lab / "l.md").read_text()


def test_curve_budget_quick_and_diagnose_read_reports_only(lab: Path) -> None:
    run("curve_budget", lab / "base", "--name", "base", "--out", lab / "c.md")
    assert "(of 3)" in (lab / "c.md").read_text()
    run("quick", lab / "base", lab / "drex", "--out", lab / "q.md")
    assert "| HalfCheetah-v5 | drex | 3 |" in (lab / "q.md").read_text()
    run("diagnose", lab / "base", "--out", lab / "d.md")
    assert "beats the demonstrations on 2 of 3 seeds" in (lab / "d.md").read_text()
    assert json.loads((lab / "d.json").read_text())[1]["suspect"]


def test_early_collapse_names_the_learner_that_falls_in_its_first_updates(lab: Path) -> None:
    run("early_collapse", lab / "draw2", "--out", lab / "e.md")
    text = (lab / "e.md").read_text()
    assert "| HalfCheetah-v5-lerp-1 | 500 (1000) | 0 (1000) | -50 (1000) at 100k | -302 | yes | no |" in text
    assert "Collapsed early: 1 runs, 0 beat" in text and "Did not collapse: 2 runs, 2 beat" in text


def test_bc_selection_reads_the_bc_stage_beside_the_report(lab: Path) -> None:
    for seed in range(3):
        (lab / "base" / f"HalfCheetah-v5-lerp-{seed}" / "bc-training.json").write_text(json.dumps(
            {"chosen_candidate": seed % 2, "candidates": [
                {"candidate": c, "mmd": 0.1 * (c + 1), "returns_not_used": [500.0, 510.0, 520.0]} for c in range(2)]}))
    run("bc_selection", lab / "base", "--out", lab / "s.md")
    assert "another candidate was kept on 1 of 3 seeds" in (lab / "s.md").read_text()


def test_paper_preset_tables_and_the_resumed_steps_from_a_note(lab: Path) -> None:
    run("paper_preset", "--out", lab / "pp", *sorted((lab / "base").iterdir()))
    text = (lab / "pp" / "tables.md").read_text()
    assert "(rl: the last process only, from step 250000) | 250000 |" in text
    assert (lab / "pp" / "learning_curves.png").exists()


def test_atari_tables_and_ppo_curves(lab: Path) -> None:
    write_runs(lab / "atari", "ALE/KungFuMaster-v5", "lerp", [3000.0, 1000.0])
    write_runs(lab / "atari-drex", "ALE/KungFuMaster-v5", "drex", [2000.0, 1500.0])
    run("atari", "tables", "--out", lab / "at", "--collect", lab / "atari", lab / "atari-drex")
    text = (lab / "at" / "tables.md").read_text()
    assert "| 0 | 500 (510) |" in text and "not run" not in text
    assert (lab / "at" / "runs" / "KungFuMaster-v5-drex-1" / "report.json").exists()
    game = lab / "explore" / "Pong"
    (game / "demonstrator").mkdir(parents=True)
    (game / "config.json").write_text(json.dumps({"demonstrator": {"checkpoint_episodes": 8,
                                                                    "checkpoint_max_steps": 27_000}}))
    (game / "demonstrator" / "demonstrator.json").write_text(json.dumps(
        {"checkpoints": [{"timesteps": 25_600 * k, "eval_return": 100.0 + k} for k in range(1, 4)]}))
    # a run still training (or interrupted): its snapshot's checkpoints so far, said to be unfinished
    qbert = lab / "explore" / "Qbert"
    (qbert / ".demonstrator.snapshot").mkdir(parents=True)
    (qbert / "config.json").write_text((game / "config.json").read_text())
    (qbert / ".demonstrator.snapshot" / "state.json").write_text(json.dumps({"timesteps": 60_000, "kept": {
        "checkpoints": {"saved": [{"timesteps": 25_600 * k, "eval_return": 300.0 + k} for k in range(1, 3)]}}}))
    run("atari", "ppo-curves", "--out", lab / "at", lab / "explore")
    text = (lab / "at" / "ppo-true-score.md").read_text()
    assert "| Pong | 8 full games | 101 | 102 | 103 |" in text
    assert "| Qbert | 8 full games; unfinished, snapshot at 60k steps | 301 | 302 |  |" in text


def test_baselines_and_reward_tables_from_the_summary_and_analysis_json(lab: Path) -> None:
    from lerp.analysis.summary import write_summary

    folder = lab / "bq"
    write_summary(sorted(p for arm in ("base", "drex") for p in (lab / arm).iterdir()), folder / "returns.md")
    sets = ("synthetic", "initial", "unseen", "better")
    runs = [{"task": "HalfCheetah-v5", "method": m, "seed": s, "run": f"HalfCheetah-v5-{m}-{s}", "n_unseen": 0,
             "pref_acc_entire": 0.9 + 0.01 * s, "pref_acc_similar": 0.7,
             **{f"{k}_{x}": 0.5 + 0.1 * s for x in sets for k in ("corr", "spearman")}}
            for m in ("lerp", "drex") for s in range(3)]
    (folder / "analysis").mkdir()
    (folder / "analysis" / "report.json").write_text(json.dumps({"runs": runs, "groups": []}))
    run("baselines", folder, "--out", folder / "tables.md")
    text = (folder / "tables.md").read_text()
    assert "| HalfCheetah-v5 | lerp | 3 | 600.0 +- 300.0 | 40.0 +- 0.0 | 2 of 3 | 1106.8 +- 26.3 |" in text
    assert "| HalfCheetah-v5 | drex | 3 | 0.600 +- 0.100 | 0.900 |" in text
    run("reward_tables", folder / "analysis")
    groups = json.loads((folder / "analysis" / "report.json").read_text())["groups"]
    assert groups[0]["corr_synthetic"]["std"] == pytest.approx(0.1)  # the sample std of 0.5, 0.6, 0.7
    assert "No figures are kept here." in (folder / "analysis" / "report.md").read_text()


def test_reaches_counts_lerp_beside_drex_paired_by_seed_and_the_paper(lab: Path) -> None:
    run("reaches", lab / "base", lab / "drex", "--out", lab / "reaches.md")
    row = next(ln for ln in (lab / "reaches.md").read_text().splitlines() if ln.startswith("| HalfCheetah-v5"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # LERP 600, 300, 900 against demonstrations of 500 with progress 40 >= 35: seeds 0 and 2 beat
    assert cells[2:5] == ["2 of 3", "600 +- 300 (40.0 m)", "500 (35.0 m)"]
    assert cells[5] == "433 +- 351 (40.0 m)"  # D-REX 400, 100, 800
    # paired by seed: 200, 200, 100 -> +167, an interval inside [100, 200]
    assert cells[6].startswith("+167 [+") and cells[6].endswith("(3 seeds)")
    assert cells[7:] == ["1106.8", "908.0"]  # the paper's LERP and D-REX on HalfCheetah
    readme = lab / "README.md"
    readme.write_text(f"# x\n<!-- reaches: {lab / 'reaches.md'} -->\nold\n<!-- /reaches -->\nafter\n")
    run("reaches", lab / "base", lab / "drex", "--out", lab / "reaches.md", "--readme", readme)
    assert readme.read_text() == (f"# x\n<!-- reaches: {lab / 'reaches.md'} -->\n{(lab / 'reaches.md').read_text()}"
                                  "<!-- /reaches -->\nafter\n")


def test_the_readme_shows_the_committed_reaches_table() -> None:
    """The README's table of what the defaults reach is the file `experiments.reaches` made from Table 1's runs."""
    readme = (ROOT / "README.md").read_text()
    block = readme.split("<!-- reaches: results/table1-quick/reaches.md -->\n")[1].split("<!-- /reaches -->")[0]
    assert block == (ROOT / "results/table1-quick/reaches.md").read_text()


def test_perf_check_arms_and_bf16(lab: Path) -> None:
    run("perf_check", "arms", "--new", lab / "lever", "--old", lab / "base", "--out", lab / "perf")
    assert "P(new > old)" in (lab / "perf.md").read_text()
    for arm, acc in (("base", 0.95), ("lever", 0.96)):
        for seed in range(3):
            path = lab / arm / f"HalfCheetah-v5-lerp-{seed}" / "reward" / "metrics.json"
            path.parent.mkdir()
            path.write_text(json.dumps({"pref_acc_entire": acc, "corr_synthetic": 0.9, "corr_initial": 0.5}))
    run("perf_check", "bf16", lab / "base", lab / "lever", "--out", lab / "bf16.md")
    assert "pref_acc_entire: bfloat16 - float32 = +0.010 +- 0.000" in (lab / "bf16.md").read_text()


def _results_files() -> list[str]:
    return sorted(str(p.relative_to(ROOT)) for p in (ROOT / "results").rglob("*")
                  if p.is_file() and "table1-quick" not in p.parts)


def test_the_manifest_names_every_kept_results_file_and_only_files_that_exist() -> None:
    entries = regenerate.entries()
    covered = {f for e in entries for o in e["outputs"] for f in glob.glob(str(ROOT / o), recursive=True)}
    missing = [f for f in _results_files() if str(ROOT / f) not in covered]
    assert not missing, f"results files the manifest does not name: {missing[:10]}"
    for e in entries:
        if "table1-quick" in e["outputs"][0]:
            continue  # remade by a running sweep
        for o in e["outputs"]:
            assert glob.glob(str(ROOT / o), recursive=True), f"manifest output not found: {o}"
        if e["regenerate"]:
            module, _ = regenerate._argv(e["command"], None)
            assert (ROOT / (module.replace(".", "/") + ".py")).exists()
            for pattern in e["inputs"]:
                assert glob.glob(str(ROOT / pattern.split(" ")[0]), recursive=True), f"input not committed: {pattern}"


def test_regenerate_rebuilds_committed_tables_byte_for_byte() -> None:
    """A lever's learning-curve verdicts, Table 1 of the quick runs and a lever comparison, each from its run
    reports in results/ (the whole manifest: `python -m experiments.regenerate --check --all`)."""
    folders = ["results/levers/curve-budget-hc/base.md", "results/mujoco-quick/tables.md",
               "results/levers/epl10-hc/compare.md"]
    assert len(regenerate.selected(folders)) == 3
    assert regenerate.main(["--check", *folders]) == 0


def test_every_committed_table_has_its_run_reports_committed_beside_it():
    """A ``table1.json`` under results/ counts only runs whose ``report.json`` is tracked in its ``runs/``
    (an ignore rule that swallowed them would leave a table without a source)."""
    import subprocess

    tracked = set(subprocess.run(["git", "ls-files", "results"], cwd=ROOT, capture_output=True, text=True,
                                 check=True).stdout.split())
    tables = sorted(ROOT.glob("results/**/table1.json"))
    for table in tables:
        folder = table.parent.relative_to(ROOT)
        reports = [json.loads((ROOT / p).read_text()) for p in tracked
                   if p.startswith(f"{folder}/runs/") and p.endswith("/report.json")]
        have = {(r["task"], r.get("method") or r.get("objective"), r["seed"]) for r in reports}
        counted = {(row["task"], m, seed) for row in json.loads(table.read_text())["rows"]
                   for m, cell in row["methods"].items() for seed in cell["seeds"]}
        assert counted <= have, (str(folder), sorted(counted - have)[:5])
