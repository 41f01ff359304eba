"""The command line: bad input gives one line and exit 2; the smoke preset runs end to end."""

import contextlib
import io
import json
import os
import platform
import subprocess
import sys

import numpy as np
import pytest

from lerp.cli import main
from lerp.data import trajectories as tj
from lerp.data.trajectories import Trajectory


def lerp(*args, cwd=None):
    return subprocess.run([sys.executable, "-m", "lerp.cli", *args], capture_output=True, text=True, cwd=cwd,
                          timeout=900)


def cli(*args):
    """``lerp ARGS`` in this process (``main``, as the console script calls it): what a refused command prints
    and returns, without the seconds a new interpreter spends importing torch. Runs that do work go through
    :func:`lerp`, a process of their own; ``test_unknown_task`` keeps the error path's process too."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:  # argparse's own refusals
            code = exc.code if isinstance(exc.code, int) else 2
    return subprocess.CompletedProcess(["lerp", *args], code, out.getvalue(), err.getvalue())


def one_line_error(res, pattern):
    assert res.returncode == 2, res.stderr
    lines = [ln for ln in res.stderr.splitlines() if ln.startswith("lerp: error:")]
    assert len(lines) == 1, res.stderr
    assert "Traceback" not in res.stderr
    assert pattern in lines[0], lines[0]


def write_demos(path, obs_dim, act_dim, episodes=3, length=40):
    rng = np.random.default_rng(0)
    trajs = [Trajectory(obs=rng.normal(size=(length + 1, obs_dim)).astype(np.float32),
                        acts=rng.uniform(-1, 1, size=(length, act_dim)).astype(np.float32),
                        rews=rng.normal(size=length)) for _ in range(episodes)]
    tj.save(path, trajs, {"task": "Hopper-v5"})


def test_unknown_task(tmp_path):
    one_line_error(lerp("run", "--task", "Hoppr-v5", "--out", str(tmp_path / "x")), "unknown task 'Hoppr-v5'")


def test_eta_outside_unit_interval(tmp_path):
    one_line_error(cli("run", "--preset", "smoke", "--noise-levels", "0.0,0.5,1.5", "--out", str(tmp_path)),
                   "noise level 1.5 is outside [0, 1]")


def test_bad_demonstration_files(tmp_path):
    write_demos(tmp_path / "wrong.npz", obs_dim=5, act_dim=3)
    one_line_error(cli("bc", "--task", "Hopper-v5", "--demos", str(tmp_path / "wrong.npz"), "--out",
                        str(tmp_path / "a")), "observations have 5 features, the task has 11")
    (tmp_path / "corrupt.npz").write_bytes(b"PK\x03\x04 not really a zip")
    one_line_error(cli("bc", "--task", "Hopper-v5", "--demos", str(tmp_path / "corrupt.npz"), "--out",
                        str(tmp_path / "b")), "not a readable .npz")
    np.savez(tmp_path / "empty.npz", obs=np.zeros((0, 11)), acts=np.zeros((0, 3)), lengths=np.zeros(0))
    one_line_error(cli("bc", "--task", "Hopper-v5", "--demos", str(tmp_path / "empty.npz"), "--out",
                        str(tmp_path / "c")), "holds no episodes")
    np.savez(tmp_path / "foreign.npz", images=np.zeros((3, 4)))
    one_line_error(cli("bc", "--task", "Hopper-v5", "--demos", str(tmp_path / "foreign.npz"), "--out",
                        str(tmp_path / "d")), "missing array(s) obs, acts, lengths")
    one_line_error(cli("bc", "--task", "Hopper-v5", "--demos", str(tmp_path / "nope.npz"), "--out",
                        str(tmp_path / "e")), "no such file")


def test_user_demos_start_at_bc(tmp_path):
    write_demos(tmp_path / "demos.npz", obs_dim=11, act_dim=3)
    assert main(["bc", "--task", "Hopper-v5", "--preset", "smoke", "--demos", str(tmp_path / "demos.npz"),
                 "--out", str(tmp_path / "run")]) == 0
    assert (tmp_path / "run" / "bc" / "DONE").exists()
    assert (tmp_path / "run" / "bc" / "policy.safetensors").exists()
    cfg = json.loads((tmp_path / "run" / "demos" / "config.json").read_text())
    assert cfg["config"]["source"] == "file"


def test_help_lists_every_option_with_default():
    res = cli("rl", "--help")
    assert res.returncode == 0
    for opt in ("--rl-steps", "--reward-norm", "--objective", "--noise-levels", "--eta-floor", "--ctrl-cost"):
        assert opt in res.stdout
    assert res.stdout.count("(default:") >= 50


@pytest.fixture(scope="module")
def smoke_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("smoke") / "hopper"
    res = lerp("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--out", str(out))
    assert res.returncode == 0, res.stderr[-3000:]
    return out, res


def test_smoke_run_end_to_end(smoke_run):
    out, res = smoke_run
    report = json.loads((out / "report.json").read_text())
    # the contract (schema 3): a key added, dropped or renamed must come with a schema_version bump
    assert set(report) == {"schema_version", "task", "method", "objective", "seed", "preset", "progress_label",
                           "demos", "bc", "random", "noise_curve", "reward", "rl", "curve", "timing", "stack",
                           "notes", "learner"}
    # the learner's PPO as the run resolved it: the smoke preset starts it from scratch
    assert report["learner"]["algorithm"] == "PPO" and report["learner"]["init"] == "scratch"
    assert report["learner"]["init_log_std"] is None and report["learner"]["n_envs"] >= 1
    assert report["learner"]["policy"] == "MlpPolicy"
    assert report["task"] == "Hopper-v5" and report["objective"] == "lerp"
    assert set(report["demos"]) >= {"returns", "mean", "best", "std", "mean_length", "mean_progress"}
    for section in ("bc", "random"):
        assert set(report[section]) >= {"returns", "mean", "best", "std", "episodes", "mean_length", "mean_progress"}
    assert set(report["noise_curve"][0]) >= {"eta", "mean_return", "std_return", "mean_length", "episodes"}
    assert set(report["curve"][0]) >= {"timesteps", "mean_return", "train_true_return"}
    assert set(report["rl"]) >= {"mean", "std", "mean_length", "mean_progress", "episodes", "timesteps",
                                 "policy_mode", "other_mode"}
    # the reward section carries the reward stage's own numbers, finite
    stage_metrics = json.loads((out / "reward" / "metrics.json").read_text())
    for key in ("pref_acc_entire", "pref_acc_similar", "corr_synthetic", "raw_pref_acc_entire"):  # smoke: 2 demos
        assert report["reward"][key] is not None and np.isfinite(report["reward"][key]), (key, report["reward"])
        assert report["reward"][key] == pytest.approx(stage_metrics[key]), key
    assert [c["eta"] for c in report["noise_curve"]] == [0.0, 0.25, 0.5, 0.75, 1.0]
    assert report["curve"] and "mean_return" in report["curve"][0]
    for png in ("learning_curve.png", "noise_curve.png", "reward_scatter.png"):
        assert (out / png).stat().st_size > 1000
    for stage in ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward", "rl", "eval"):
        assert (out / stage / "DONE").exists()
        assert not list((out / stage).rglob("*.pkl")) and not list((out / stage).rglob("*.zip"))
    assert report["schema_version"] == 3 and report["method"] == "lerp"
    assert report["progress_label"] == "forward progress (m)"
    import mujoco

    assert set(report["stack"]) == set(report["timing"])  # every stage says what made it
    assert report["stack"]["rl"]["mujoco"] == mujoco.__version__ and "torch" in report["stack"]["rl"]
    assert report["stack"]["rl"]["cpu"].startswith(platform.machine())
    from lerp.devices import describe_device, select_device

    device = describe_device(select_device("auto"))  # what --device auto trained the networks on: the CPU here
    assert {s: made["device"] for s, made in report["stack"].items()} == {
        "demonstrator": device, "demos": "cpu", "unseen": "cpu", "bc": device, "rollouts": "cpu", "pairs": "cpu",
        "reward": device, "rl": device, "eval": "cpu"}
    assert f"mujoco {mujoco.__version__}" in (out / "report.md").read_text()
    assert report["reward"]["reward_for_metrics"] == "rl" and "raw_corr_synthetic" in report["reward"]
    # evaluation episodes are capped like the demonstrations (100 steps at smoke scale), and said so
    assert report["rl"]["mean_length"] <= 100 and not any("same footing" in n for n in report["notes"])
    assert "reaches None" not in res.stdout
    lines = res.stdout.splitlines()
    assert lines[0] == f"run folder: {out}" and lines[-1].startswith(f"run folder: {out} (report.md")  # where it is
    # (that PPO learns from the learned reward only is tested on its rollout buffer in test_rl.py)


def test_heldout_rollouts_start_where_no_training_rollout_started(smoke_run):
    """Held-out noise rollouts have a seed stream of their own: no shared start states with training."""
    out, _ = smoke_run
    train = tj.load(out / "rollouts" / "rollouts.npz")
    held = tj.load(out / "rollouts" / "heldout.npz")
    starts = {t.obs[0].tobytes() for t in train}
    assert not any(t.obs[0].tobytes() in starts for t in held)
    assert len({t.obs[0].tobytes() for t in held}) == len(held)


def test_rerun_skips_finished_stages_and_refuses_changes(smoke_run):
    out, _ = smoke_run
    before = (out / "rl" / "policy.safetensors").stat().st_mtime_ns
    res = lerp("run", "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    assert (out / "rl" / "policy.safetensors").stat().st_mtime_ns == before
    said = [ln for ln in res.stdout.splitlines() if "skipped" in ln]  # what it skipped, in one line
    assert len(said) == 1 and said[0].endswith("skipped 9 stages finished before: demonstrator, demos, unseen, bc, "
                                               "rollouts, pairs, reward, rl, eval"), said
    one_line_error(cli("reward", "--out", str(out), "--objective", "drex"), "different config")
    assert (out / "reward" / "DONE").exists()
    one_line_error(cli("run", "--task", "HalfCheetah-v5", "--out", str(out)), "made for Hopper-v5")


def test_analyze_end_to_end(smoke_run, tmp_path):
    out, _ = smoke_run
    res = lerp("analyze", str(out), "--out", str(tmp_path / "an"))
    assert res.returncode == 0, res.stderr[-2000:]
    rep = json.loads((tmp_path / "an" / "report.json").read_text())
    run = rep["runs"][0]
    assert run["n_unseen"] == 3  # the smoke demonstrator keeps one later checkpoint, rolled out 3 times
    stage = json.loads((out / "reward" / "metrics.json").read_text())  # the model in memory, before it was saved
    for key in ("pref_acc_entire", "pref_acc_similar", "corr_synthetic"):  # the model loaded from disk
        assert run[key] is not None and run[key] == pytest.approx(stage[key]), key
    assert np.isfinite(run["corr_unseen"])
    assert (tmp_path / "an" / "preference_accuracy.png").stat().st_size > 1000
    assert "Table 2" in (tmp_path / "an" / "report.md").read_text()
    assert json.loads((out / "analysis.json").read_text())["n_unseen"] == 3
    one_line_error(cli("analyze", str(tmp_path), "--out", str(tmp_path / "x")), "no finished reward stage")
    # more trajectories of better agents: TASK=FILE, or a file whose metadata names its task
    unseen = out / "unseen" / "unseen.npz"
    assert cli("analyze", str(out), "--unseen", f"Hopper-v5={unseen}", "--out", str(tmp_path / "u")).returncode == 0
    assert json.loads((tmp_path / "u" / "report.json").read_text())["runs"][0]["n_unseen"] == 6
    assert cli("analyze", str(out), "--unseen", str(unseen), "--out", str(tmp_path / "u2")).returncode == 0
    one_line_error(cli("analyze", str(out), "--unseen", str(tmp_path / "gone.npz"), "--out", str(tmp_path / "x")),
                   "no such file")
    trajs = tj.load(unseen)
    tj.save(tmp_path / "anonymous.npz", trajs, {})
    one_line_error(cli("analyze", str(out), "--unseen", str(tmp_path / "anonymous.npz"), "--out",
                       str(tmp_path / "x")), "names no task in its metadata; pass --unseen TASK=FILE")


def test_reuse_copies_matching_stages(smoke_run, tmp_path):
    out, _ = smoke_run
    res = lerp("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "drex", "--reuse", str(out),
               "--out", str(tmp_path / "drex"))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "bc: reused" in res.stdout and "pairs: reused" in res.stdout and "reward: reused" not in res.stdout
    report = json.loads((tmp_path / "drex" / "report.json").read_text())
    assert report["objective"] == "drex"


def test_until_stops_after_the_named_stage(smoke_run, tmp_path):
    out, _ = smoke_run
    dest = tmp_path / "lerp-l"
    res = lerp("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp-l", "--reuse", str(out),
               "--until", "reward", "--out", str(dest))
    assert res.returncode == 0, res.stderr[-2000:]
    assert (dest / "reward" / "DONE").exists()
    assert not (dest / "rl").exists() and not (dest / "eval").exists()
    report = json.loads((dest / "report.json").read_text())
    assert report["objective"] == "lerp-l" and np.isfinite(report["reward"]["pref_acc_entire"])
    assert "rl" in report and report["rl"] is None and report["curve"] is None  # a stage not run is null
    one_line_error(cli("run", "--preset", "smoke", "--until", "nowhere", "--out", str(tmp_path / "x")),
                   "unknown stage 'nowhere'")


def _weights(path):
    from safetensors.numpy import load_file

    return load_file(path)


def _same(a, b):
    return a.keys() == b.keys() and all(np.array_equal(a[k], b[k]) for k in a)


def test_draws_retrain_one_stage_on_the_same_inputs(smoke_run, tmp_path):
    """``--reward-draw``/``--rl-draw`` retrain one stage with an independent stream on the inputs it had; draw 0 is
    the run's own, so a folder made before the settings existed is reused whole."""
    out, _ = smoke_run
    common = ("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--reuse", str(out))
    res = lerp(*common, "--reward-draw", "1", "--until", "reward", "--out", str(tmp_path / "reward1"))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "pairs: reused" in res.stdout and "reward: reused" not in res.stdout
    assert not _same(_weights(tmp_path / "reward1" / "reward" / "model.safetensors"),
                     _weights(out / "reward" / "model.safetensors"))
    res = lerp(*common, "--rl-draw", "1", "--until", "rl", "--out", str(tmp_path / "rl1"))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "reward: reused" in res.stdout and "rl: reused" not in res.stdout
    assert not _same(_weights(tmp_path / "rl1" / "rl" / "policy.safetensors"),
                     _weights(out / "rl" / "policy.safetensors"))
    res = lerp(*common, "--reward-draw", "0", "--rl-draw", "0", "--out", str(tmp_path / "own"))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "reward: reused" in res.stdout and "rl: reused" in res.stdout and "eval: reused" in res.stdout
    one_line_error(cli("run", "--preset", "smoke", "--rl-draw", "-1", "--out", str(tmp_path / "bad")),
                   "rl.draw must be 0")


def test_methods_are_listed_and_chosen_by_name(tmp_path):
    res = cli("methods")
    assert res.returncode == 0
    names = [line.split()[0] for line in res.stdout.splitlines()]
    assert names[:4] == ["drex", "lerp", "lerp-l", "less"]  # the preference methods first (all: test_giril.py)
    one_line_error(cli("run", "--method", "gail2", "--out", str(tmp_path / "x")), "unknown method 'gail2'")
    one_line_error(cli("run", "--method", "drex", "--objective", "lerp", "--out", str(tmp_path / "y")),
                   "give one of --method and --objective")


def test_bad_options_and_paths(tmp_path):
    (tmp_path / "afile").write_text("x")
    one_line_error(cli("run", "--preset", "smoke", "--out", str(tmp_path / "afile")), "is a file")
    one_line_error(cli("run", "--preset", "smoke", "--val-fraction", "1.5", "--out", str(tmp_path / "a")),
                   "bc.val_fraction must lie in (0, 1)")
    one_line_error(cli("run", "--preset", "smoke", "--rl-steps", "0", "--out", str(tmp_path / "b")),
                   "rl.steps must be at least 1")
    one_line_error(cli("run", "--preset", "smoke", "--snippet-len-max", "5", "--out", str(tmp_path / "b2")),
                   "pairs.snippet_len_max must be 0 or at least pairs.snippet_len (20)")
    one_line_error(cli("run", "--preset", "smoke", "--noise-levels", "0.0,0.5,0.5", "--out", str(tmp_path / "c")),
                   "given more than once")
    (tmp_path / "text.npz").write_text("obs,acts\n1,2\n")
    one_line_error(cli("bc", "--task", "Hopper-v5", "--demos", str(tmp_path / "text.npz"), "--out",
                        str(tmp_path / "d")), "not a zip archive")
    write_demos(tmp_path / "wild.npz", obs_dim=11, act_dim=3)
    data = dict(np.load(tmp_path / "wild.npz"))
    data["acts"] = data["acts"] * 5
    np.savez(tmp_path / "wild.npz", **data)
    one_line_error(cli("bc", "--task", "Hopper-v5", "--demos", str(tmp_path / "wild.npz"), "--out",
                        str(tmp_path / "e")), "outside the task's bounds")


@pytest.mark.parametrize("args, pattern", [
    (("--rl-steps", "inf"), "argument --rl-steps: 'inf' is not a valid int (see `lerp run --help`)"),
    (("--rl-steps", "1e400"), "'1e400' is not a valid int"),
    (("--target-return", "nan"), "'nan' is not a valid finite number"),
    (("--ppo-learning-rate", "inf"), "'inf' is not a valid finite number"),
    (("--seed", "abc"), "argument --seed: invalid int value: 'abc'"),
    (("--preset", "bogus"), "argument --preset: invalid choice: 'bogus'"),
    (("--bogus", "1"), "unrecognized arguments: --bogus 1 (see `lerp run --help`)"),
    (("--seed", "-1"), "seed must be at least 0, got -1"),
    (("--threads", "0"), "threads must be at least 1, got 0"),
    (("--snippet-stride", "0"), "pairs.snippet_stride must be at least 1"),
    (("--clip-range", "0"), "ppo.clip_range must be positive"),
    (("--ent-coef", "-1"), "ppo.ent_coef must be at least 0"),
    (("--checkpoint-episodes", "0"), "demonstrator.checkpoint_episodes must be at least 1"),
    (("--curve-episodes", "0"), "rl.curve_episodes must be at least 1"),
    (("--reward-patience", "0"), "reward.patience must be at least 1"),
    (("--net-arch", "64,0"), "ppo.net_arch: every size must be at least 1, got 0"),
    (("--bc-hidden", "-5"), "bc.hidden: every size must be at least 1, got -5"),
    (("--method", "ssrr", "--ssrr-l2", "-1"), "l2 >= 0"),
    (("--method", "giril", "--giril-kl-weight", "-1"), "kl_weight >= 0"),
    (("--method", "gail", "--objective", "drex"), "--objective is for the preference methods"),
    (("--reuse", "nowhere"), "--reuse nowhere is not a lerp run folder"),
    (("--target-kl", "0"), "rl.target_kl must be positive, got 0.0"),
    (("--learner-anchor", "1"), "rl.learner_anchor pulls the learner toward the actor it was cloned from: it needs "
                                "learner_init bc (this run's is scratch; --learner-init bc)"),
    (("--learner-init", "bc", "--learner-anchor", "-1"), "rl.learner_anchor is a weight (0 or more)"),
])
def test_a_bad_value_is_refused_in_one_line_before_anything_runs(tmp_path, args, pattern):
    """Values argparse refuses (a parse error, an integer option given inf) come out as lerp's own one-line error,
    and values a run could not use are refused before its first stage, not hours into it."""
    res = cli("run", "--preset", "smoke", *args, "--out", str(tmp_path / "x"))
    one_line_error(res, pattern)
    assert "usage:" not in res.stderr and not (tmp_path / "x").exists()


def test_resolve_rejects_a_misspelled_section():
    from lerp import LerpError, resolve

    with pytest.raises(LerpError, match="unknown config section.*rewrad"):
        resolve("Hopper-v5", overrides={"rewrad": {"objective": "drex"}})


def test_discrete_task_end_to_end(tmp_path):
    """CartPole-v1 (Discrete actions): BC is a classifier, noise and the random policy are uniform over
    actions, PPO's policy is categorical, there is no control cost, progress is the family's."""
    out = tmp_path / "cartpole"
    res = lerp("run", "--task", "CartPole-v1", "--preset", "smoke", "--method", "less", "--out", str(out))
    assert res.returncode == 0, res.stderr[-3000:]
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == "less" and report["progress_label"] == "steps balanced"
    assert json.loads((out / "bc" / "training.json").read_text())["loss"] == "cross-entropy"
    rollouts = tj.load(out / "rollouts" / "rollouts.npz")
    acts = np.concatenate([t.acts for t in rollouts if t.eta == 1.0])
    assert acts.dtype == np.int64 and set(np.unique(acts)) == {0, 1}
    assert json.loads((out / "rl" / "policy.json").read_text())["act_space"]["type"] == "Discrete"
    assert report["rl"]["mean"] > 0 and report["random"]["mean"] > 0


def test_closed_output_pipe_gives_no_traceback(tmp_path):
    """`lerp summarize ... | head` must not end in a BrokenPipeError traceback."""
    import os

    run = tmp_path / "r0"
    run.mkdir()
    (run / "report.json").write_text(json.dumps({
        "task": "Hopper-v5", "objective": "lerp", "seed": 0,
        "demos": {"mean": 1.0, "best": 2.0, "mean_progress": 1.0}, "bc": {"mean": 1.0}, "random": {"mean": 0.0},
        "rl": {"mean": 3.0, "std": 0.0, "mean_length": 10, "mean_progress": 2.0}, "timing": {"rl": 1.0}}))
    read, write = os.pipe()
    os.close(read)  # the reader is gone before lerp writes anything
    res = subprocess.run([sys.executable, "-m", "lerp.cli", "summarize", str(run), "--out", str(tmp_path / "s.md")],
                         stdout=write, stderr=subprocess.PIPE, text=True, timeout=120)
    os.close(write)
    assert "Traceback" not in res.stderr, res.stderr
    assert (tmp_path / "s.md").exists()


def test_an_optional_option_set_to_none_is_given():
    from lerp.cli import build_parser, config_from_args

    args = build_parser().parse_args(["run", "--task", "Ant-v5", "--target-return", "none", "--out", "/nonexistent/x"])
    assert config_from_args(args)[0].demonstrator.target_return is None
    args = build_parser().parse_args(["run", "--task", "Ant-v5", "--out", "/nonexistent/x"])
    assert config_from_args(args)[0].demonstrator.target_return == 1200  # the task's preset value


def test_an_interrupted_rl_stage_goes_on_from_its_last_snapshot(smoke_run, tmp_path, monkeypatch, capsys):
    """The learner's stage keeps a snapshot at every point of its curve (between two rollouts); killed before
    it finishes, the next `lerp run` goes on from the last snapshot: the curve so far is kept (not evaluated
    again), PPO trains the remaining steps only, the stage records where it went on from, and the snapshot is
    gone once the stage has finished. A snapshot of another config is not used."""
    import shutil

    from stable_baselines3 import PPO

    from lerp.algorithms.ppo import Progress
    from lerp.cli import main

    base, _ = smoke_run
    out = tmp_path / "run"
    argv = ["run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--reuse", str(base),
            "--until", "rl", "--rl-draw", "2", "--out", str(out)]  # another draw: the rl stage is not reused
    evaluate, train = Progress.evaluate, PPO.train
    trains: list[int] = []
    first: list[dict] = []

    from lerp.pipeline.status import run_status

    running: list[dict] = []

    def killed_at_the_third_point(self):
        if len(self.curve) == 2:
            running.append(run_status(out)["learner"])  # while it runs: its snapshot, speed and time left
            raise KeyboardInterrupt  # as the end of a user's shell would
        evaluate(self)
        first[:] = self.curve

    monkeypatch.setattr(Progress, "evaluate", killed_at_the_third_point)
    monkeypatch.setattr(PPO, "train", lambda self: (trains.append(self.num_timesteps), train(self))[1])
    assert main(argv) == 130
    snap = out / ".rl.snapshot"
    assert not (out / "rl").exists() and (snap / "state.json").exists()
    assert json.loads((snap / "state.json").read_text())["timesteps"] == 1024 and len(trains) == 3
    (seen,) = running
    assert seen["snapshot_timesteps"] == 1024 and seen["steps_per_s"] > 0
    assert 0 <= seen["eta_s"] <= (2048 - 1024) / seen["steps_per_s"] + 1  # the steps left at this attempt's speed
    status = cli("status", str(out), str(base))  # where it stands, read while nobody holds the folder
    assert status.returncode == 0, status.stderr
    row = next(ln for ln in status.stdout.splitlines() if ln.startswith(f"| {out} "))
    assert "| 7/9 |  | rl at 1024 of 2048, 1024: " in row and "| no process |" in row  # interrupted: no partial
    assert " s ago)" in row and "steps/s" not in row  # nobody runs it: no speed
    done = next(ln for ln in status.stdout.splitlines() if ln.startswith(f"| {base} "))
    assert "| 9/9 |" in done and "(" in done.split("|")[-2]  # its final return beside the demonstrations'
    from lerp.pipeline.runs import RunFolder

    with RunFolder(out, "Hopper-v5", 0).lock():
        assert f"| pid {os.getpid()} since " in cli("status", str(out)).stdout
    one_line_error(cli("status", str(tmp_path)), "is not a lerp run folder (no config.json)")
    mixed = cli("status", str(out), str(tmp_path))  # one folder that is no run: its row says so, the others stay
    assert mixed.returncode == 0 and f"| {tmp_path} | {tmp_path} is not a lerp run folder" in mixed.stdout
    other, rebuilt, corrupt = tmp_path / "other", tmp_path / "rebuilt", tmp_path / "corrupt"
    alone, legacy = tmp_path / "alone", tmp_path / "legacy"
    for copy in (other, rebuilt, corrupt, alone, legacy):
        shutil.copytree(out, copy)
    state = json.loads((snap / "state.json").read_text())
    assert set(state["inputs"]) == {"reward"}  # what the reward it learns on holds
    del state["inputs"]  # as a snapshot written before inputs were kept (2026-12-18): matched on its fingerprint
    del state["seconds"]  # and before its training time was: the resume then says none
    (legacy / ".rl.snapshot" / "state.json").write_text(json.dumps(state))

    monkeypatch.setattr(Progress, "evaluate", evaluate)
    trains.clear()
    capsys.readouterr()
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "rl: went on from its snapshot at step 1024\n" in said, said  # a sentence, not a list of dicts
    assert "skipped 7 stages finished before: demonstrator, demos, unseen, bc, rollouts, pairs, reward\n" in said
    curve = json.loads((out / "rl" / "curve.json").read_text())
    assert [p["timesteps"] for p in curve] == [0, 1024, 2048]
    kept = [(p["timesteps"], p["mean_return"], p["mean_length"]) for p in curve[:2]]
    assert kept == [(p["timesteps"], p["mean_return"], p["mean_length"]) for p in first]  # not evaluated again
    assert trains == [1536, 2048]  # the remaining two rollouts only (a fresh stage trains after four)
    (resume,) = json.loads((out / "rl" / "resumed.json").read_text())
    assert resume["from_timesteps"] == 1024 and resume["seconds_before"] > 0
    assert json.loads((out / "rl" / "DONE").read_text())["seconds"] > resume["seconds_before"]  # both attempts
    assert json.loads((out / "rl" / "policy.json").read_text())["timesteps"] == 2048
    assert not snap.exists()
    assert main(["report", "--out", str(out)]) == 0
    assert "went on from its snapshot at 1024 steps" in (out / "report.md").read_text()

    trains.clear()  # the same interrupted folder with another PPO draw: another fingerprint, refused, not discarded
    capsys.readouterr()
    assert main([*argv[:-1], str(other), "--rl-draw", "3"]) == 2
    err = capsys.readouterr().err
    assert "was started with a different config (rl.draw: 2 -> 3; its snapshot holds 1,024 steps)" in err, err
    assert trains == [] and (other / ".rl.snapshot" / "state.json").exists()
    assert main([*argv[:-1], str(other), "--rl-draw", "3", "--overwrite"]) == 0  # asked for: a fresh stage
    assert len(trains) == 4 and not (other / "rl" / "resumed.json").exists() and not (other / ".rl.snapshot").exists()
    trains.clear()  # the reward it learns from rebuilt (same config, new files): the snapshot is not used
    assert main([*argv[:-1], str(rebuilt), "--redo", "reward"]) == 0
    assert len(trains) == 4 and not (rebuilt / "rl" / "resumed.json").exists()
    # The reward deleted and rebuilt by its own subcommand, then the learner by `lerp run`: rebuilt to the same
    # files, the snapshot goes on; rebuilt to other numbers of the same config (as on another machine: here
    # another stream for the stage), the snapshot made on the old reward is not used.
    reward_cmd = ["reward", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--out"]
    again = tmp_path / "again"
    shutil.copytree(alone, again)
    for copy in (alone, again):
        shutil.rmtree(copy / "reward")
    assert main([*reward_cmd, str(again)]) == 0
    trains.clear()
    assert main([*argv[:-1], str(again)]) == 0
    assert trains == [1536, 2048]
    import lerp.pipeline.stage as stage_module

    seeded = stage_module.stage_seed
    monkeypatch.setattr(stage_module, "stage_seed", lambda seed, name: seeded(seed + 1, name) if name == "reward"
                        else seeded(seed, name))
    assert main([*reward_cmd, str(alone)]) == 0
    monkeypatch.undo()
    monkeypatch.setattr(PPO, "train", lambda self: (trains.append(self.num_timesteps), train(self))[1])
    trains.clear()
    assert main([*argv[:-1], str(alone)]) == 0
    assert len(trains) == 4 and not (alone / "rl" / "resumed.json").exists()
    trains.clear()
    assert main([*argv[:-1], str(legacy)]) == 0
    assert trains == [1536, 2048]
    assert json.loads((legacy / "rl" / "resumed.json").read_text()) == [{"from_timesteps": 1024}]
    trains.clear()  # a snapshot whose tensors were zeroed on disk (the header intact): not used, and said so
    weights = corrupt / ".rl.snapshot" / "weights.safetensors"
    raw = bytearray(weights.read_bytes())
    start = 8 + int.from_bytes(raw[:8], "little")  # safetensors: header length, header, then the data
    raw[start:] = bytes(len(raw) - start)
    weights.write_bytes(bytes(raw))
    assert main([*argv[:-1], str(corrupt)]) == 0
    assert len(trains) == 4 and not (corrupt / "rl" / "resumed.json").exists()


def test_a_snapshot_puts_back_the_weights_the_optimiser_and_the_statistics(tmp_path):
    import torch

    from lerp.algorithms import snapshot
    from lerp.algorithms.ppo import make_ppo, make_venv, train_ppo
    from lerp.config import resolve
    from lerp.rewards.model import RewardModel

    cfg = resolve("Hopper-v5", "smoke")
    model = RewardModel(11, 3, (8,), 2)  # D-REX's running normalisation: statistics of the learner's states
    ppo, venv, _ = train_ppo(cfg.task, cfg.ppo, 1024, 0, tmp_path / "a", model=model, reward_norm="running")
    snapshot.save(tmp_path / "snap", ppo, venv, "fp", {"curve": []}, [])
    assert snapshot.find(tmp_path / "snap", "another") is None
    found = snapshot.find(tmp_path / "snap", "fp")
    assert found is not None
    written = json.loads((found / "state.json").read_text())
    assert snapshot.stack_change(written) == {} and "torch" in written["stack"]
    assert snapshot.stack_change({**written, "stack": {**written["stack"], "torch": "0.1"}}) == \
        {"torch": ["0.1", written["stack"]["torch"]]}  # resumed on another stack: said in resumed.json
    venv2 = make_venv(cfg.task, cfg.ppo, 1, model, "running")
    ppo2 = make_ppo(cfg.ppo, venv2, 1, None)
    assert not torch.equal(ppo2.policy.state_dict()["action_net.weight"], ppo.policy.state_dict()["action_net.weight"])
    state = snapshot.load(found, ppo2, venv2)
    assert state["progress"] == {"curve": []} and ppo2.num_timesteps == 1024 and ppo2._n_updates == ppo._n_updates
    for k, v in ppo.policy.state_dict().items():
        assert torch.equal(ppo2.policy.state_dict()[k], v), k
    a, b = ppo.policy.optimizer.state_dict(), ppo2.policy.optimizer.state_dict()
    assert a["param_groups"] == b["param_groups"] and a["state"].keys() == b["state"].keys()
    for i in a["state"]:
        for name, value in a["state"][i].items():
            assert torch.equal(torch.as_tensor(b["state"][i][name]), torch.as_tensor(value)), (i, name)
    # a snapshot made before PPO used Adam's foreach loop resumes with it: how, not what, it computes
    state_json = json.loads((found / "state.json").read_text())
    for group in state_json["param_groups"]:
        group["foreach"] = None
    (found / "state.json").write_text(json.dumps(state_json))
    ppo3 = make_ppo(cfg.ppo, make_venv(cfg.task, cfg.ppo, 1, model, "running"), 1, None)
    snapshot.load(found, ppo3, ppo3.get_env())
    assert all(g["foreach"] is True for g in ppo3.policy.optimizer.param_groups)
    for rms in ("obs_rms", "ret_rms"):
        np.testing.assert_array_equal(getattr(venv2, rms).mean, getattr(venv, rms).mean)
        np.testing.assert_array_equal(getattr(venv2, rms).var, getattr(venv, rms).var)
        assert getattr(venv2, rms).count == getattr(venv, rms).count
    for a_rms, b_rms in zip(venv.venv.reward.normalizer.rms, venv2.venv.reward.normalizer.rms, strict=True):
        assert (b_rms.mean, b_rms.var, b_rms.count) == (a_rms.mean, a_rms.var, a_rms.count) and a_rms.count > 1000


def test_the_demonstrations_stand_in_for_bcs_rollouts_at_eta_zero(smoke_run, tmp_path):
    """``--demos-at-zero``: the training rollouts at eta = 0 are the demonstrations themselves (relabelled 0),
    every other level's episodes and the held-out rollouts are those of the run without it; without 0.0 among the
    levels it is one clear error."""
    from lerp.data import trajectories as tj

    base, _ = smoke_run
    out = tmp_path / "demos0"
    res = lerp("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--reuse", str(base),
               "--demos-at-zero", "true", "--until", "rollouts", "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "bc: reused" in res.stdout and "rollouts: reused" not in res.stdout
    new, old = (tj.load(d / "rollouts" / "rollouts.npz") for d in (out, base))
    demos = tj.load(base / "demos" / "demos.npz")
    at_zero = [t for t in new if t.eta == 0.0]
    assert len(at_zero) == len(demos)
    assert not np.array_equal(next(t for t in old if t.eta == 0.0).acts, demos[0].acts)  # BC's own, before
    for t, d in zip(at_zero, demos, strict=True):
        np.testing.assert_array_equal(t.obs, d.obs)
        np.testing.assert_array_equal(t.acts, d.acts)
    rest_new, rest_old = ([t for t in ts if t.eta != 0.0] for ts in (new, old))
    assert len(rest_new) == len(rest_old) > 0
    for x, y in zip(rest_new, rest_old, strict=True):
        assert x.eta == y.eta
        np.testing.assert_array_equal(x.obs, y.obs)
    for x, y in zip(*(tj.load(d / "rollouts" / "heldout.npz") for d in (out, base)), strict=True):
        np.testing.assert_array_equal(x.obs, y.obs)
    one_line_error(cli("run", "--preset", "smoke", "--demos-at-zero", "true", "--noise-levels", "0.25,0.75",
                        "--out", str(tmp_path / "bad")), "demos_at_zero needs 0.0 among the noise levels")


def test_held_noise_redoes_the_rollouts_only_and_holds_each_uniform_action(smoke_run, tmp_path):
    """``--noise-hold 5``: the rollouts stage is redone (BC reused) with each uniform action held 5 steps (eta = 1:
    one draw for the first 5 steps; eta = 0: BC's own episode, as before); a run at the default keeps the
    fingerprint it had before the setting existed; a hold below 1 is one clear error."""
    from lerp.data import trajectories as tj

    base, _ = smoke_run
    assert "noise_hold" not in (base / "rollouts" / "config.json").read_text()
    out = tmp_path / "held"
    res = lerp("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--reuse", str(base),
               "--noise-hold", "5", "--until", "rollouts", "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "bc: reused" in res.stdout and "rollouts: reused" not in res.stdout
    assert "held 5 steps" in res.stdout
    for name in ("rollouts.npz", "heldout.npz"):
        for t, before in zip(*(tj.load(d / "rollouts" / name) for d in (out, base)), strict=True):
            a = t.acts
            assert t.eta == before.eta
            if t.eta == 1.0 and len(a) > 5:
                np.testing.assert_array_equal(a[:5], np.broadcast_to(a[0], a[:5].shape))  # one draw for 5 steps
                assert not np.array_equal(a[0], a[5])
            if t.eta == 0.0:  # BC alone, deterministic: the episode of the run without held noise
                np.testing.assert_array_equal(a, before.acts)
    one_line_error(cli("run", "--preset", "smoke", "--noise-hold", "0", "--out", str(tmp_path / "bad")),
                   "rollouts.noise_hold must be at least 1")


def test_bc_candidates_keep_the_one_whose_episodes_look_most_like_the_demonstrations(smoke_run, tmp_path):
    """``--bc-candidates K``: K BC networks on their own seeds; the stage keeps the one with the smallest MMD
    between its noise-free episodes and the demonstrations, records every candidate, and candidate 0 is the
    network a single-candidate run trains (so the default run's stage is reused, fingerprint unchanged)."""
    import torch

    from lerp.algorithms.bc import train_bc
    from lerp.config import resolve
    from lerp.envs import task_spaces
    from lerp.pipeline.stage import stage_seed
    from lerp.policies import BCPolicy

    base, _ = smoke_run
    same = lerp("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--reuse", str(base),
                "--candidates", "1", "--until", "bc", "--out", str(tmp_path / "one"))
    assert same.returncode == 0 and "bc: reused" in same.stdout, same.stderr[-2000:]
    out = tmp_path / "three"
    res = lerp("run", "--task", "Hopper-v5", "--preset", "smoke", "--objective", "lerp", "--reuse", str(base),
               "--candidates", "3", "--candidate-episodes", "2", "--until", "bc", "--out", str(out))
    assert res.returncode == 0, res.stderr[-2000:]
    assert "bc: reused" not in res.stdout and "3 candidates, kept candidate" in res.stdout
    info = json.loads((out / "bc" / "training.json").read_text())
    rows = info["candidates"]
    assert [r["candidate"] for r in rows] == [0, 1, 2] and len({r["seed"] for r in rows}) == 3
    assert all(len(r["lengths"]) == 2 for r in rows)
    assert info["chosen_candidate"] == int(np.argmin([r["mmd"] for r in rows]))
    assert len({round(r["mmd"], 12) for r in rows}) == 3
    demo_states = sum(len(t.obs) for t in tj.load(base / "demos" / "demos.npz"))  # one reference, all of them here
    assert info["selection"]["reference_states"] == min(1000, demo_states) and info["selection"]["bandwidth"] > 0
    chosen = rows[info["chosen_candidate"]]
    assert info["best_val_loss"] == chosen["best_val_loss"]
    # the stored network is the chosen candidate's, retrained here from its seed
    cfg = resolve("Hopper-v5", "smoke", 0)
    policy, _ = train_bc(tj.load(base / "demos" / "demos.npz"), cfg.bc, *task_spaces("Hopper-v5"), chosen["seed"])
    kept = BCPolicy.load(out / "bc")
    for a, b in zip(policy.net.parameters(), kept.net.parameters(), strict=True):
        assert torch.equal(a, b)
    assert rows[0]["seed"] == stage_seed(0, "bc")
    one_line_error(cli("run", "--task", "ALE/Pong-v5", "--preset", "smoke", "--candidates", "2",
                        "--out", str(tmp_path / "bad")), "bc.candidates > 1 compares state distributions")


GRID = ("sweep", "--tasks", "Hopper-v5", "--methods", "lerp")


@pytest.mark.parametrize("args, pattern", [
    (("theory", "--mdps", "1"), "--mdps must be at least 2, got 1"),
    ((*GRID, "--seeds", "0", "--cpus-per-run", "0"), "--cpus-per-run must be at least 1, got 0"),
    ((*GRID, "--seeds", "0", "--set", "rl-steps"), "--set 'rl-steps': give OPTION=VALUE"),
    ((*GRID, "--seeds", "5-2"), "--seeds names no seed"),
    ((*GRID, "--seeds", "a-b"), "give seeds as 0-8, 0,3,5 or 0-2,7"),
    (("summarize", "nowhere"), "nowhere has no report.json"),
    (("table", "nowhere"), "no such run or sweep folder: nowhere"),
    (("report",), "is not a lerp run folder (no config.json)"),
])
def test_the_other_commands_refuse_bad_input_in_one_line(tmp_path, args, pattern):
    """Each subcommand's own checks, before any work: one `lerp: error:` line and exit 2."""
    out = tmp_path / "out"
    out.mkdir()
    res = cli(*args, "--out", str(out))
    one_line_error(res, pattern)
    assert not list(out.iterdir())


def test_test_pairs_can_have_their_own_gap_and_prior(smoke_run, tmp_path):
    """Figure 2's test pairs follow the training pairs' settings unless told otherwise: Hopper's training pairs
    are at least 0.3 apart in eta (D-REX's), its test pairs then as close as the levels allow (0.25 here)."""
    base, _ = smoke_run
    out = tmp_path / "close"
    assert cli("run", "--task", "Hopper-v5", "--preset", "smoke", "--reuse", str(base), "--until", "pairs",
               "--test-min-eta-gap", "0", "--test-progress-prior", "false", "--out", str(out)).returncode == 0
    pairs, kept = np.load(out / "pairs" / "pairs.npz"), np.load(base / "pairs" / "pairs.npz")
    gap = lambda p, split: np.abs(p[f"{split}_eta_better"] - p[f"{split}_eta_worse"])  # noqa: E731
    assert gap(pairs, "train").min() >= 0.3 - 1e-9 and gap(kept, "test").min() >= 0.3 - 1e-9
    assert gap(pairs, "test").min() == pytest.approx(0.25)
    np.testing.assert_array_equal(pairs["train_better"], kept["train_better"])  # the training pairs unchanged
    one_line_error(cli("run", "--preset", "smoke", "--test-min-eta-gap", "2", "--out", str(tmp_path / "x")),
                   "pairs.test_min_eta_gap must lie in [0, 1], got 2.0")


@pytest.mark.parametrize("args", [["--help"], ["methods"], ["run", "--help"], ["gail", "--help"],
                                  ["ssrr_noise", "--help"], ["run", "--preset", "nope"], ["run", "--rl-steps", "many"],
                                  ["run", "--bogus"]])
def test_help_methods_and_a_refused_option_import_no_torch_ray_or_sb3(args):
    """The parser answers without the heavy libraries (the command line imports them once a command runs):
    what it printed, its exit code, and which of torch, ray and stable_baselines3 it imported."""
    code = ("import json, sys\nfrom lerp.cli import main\n"
            f"try:\n    rc = main({args!r})\nexcept SystemExit as exc:\n    rc = exc.code\n"
            "print(json.dumps([rc, [m for m in ('torch', 'ray', 'stable_baselines3') if m in sys.modules]]))")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    rc, heavy = json.loads(res.stdout.splitlines()[-1])
    assert heavy == [], (args, heavy)
    if "--help" in args:
        assert rc == 0 and "usage: lerp" in res.stdout
    elif args == ["methods"]:
        assert rc == 0 and all(f"{m} " in res.stdout for m in ("lerp", "drex", "gail", "ssrr", "giril", "random"))
    else:
        assert rc == 2 and res.stderr.startswith("lerp: error:") and "Traceback" not in res.stderr, res.stderr


def test_progress_shows_a_count_past_its_total_as_the_total(monkeypatch, capsys):
    """PPO collects whole rollouts and so ends past the steps asked for: the bar and the log lines read n/n (100%)."""
    from lerp import progress as progress_mod
    from lerp.progress import LineProgress, progress

    line = LineProgress(total=30_000, desc="rl", unit="step", interval=0.0)
    line.update(30_208)
    assert capsys.readouterr().err.startswith("rl: 30208/30208 step (100%)")
    monkeypatch.setattr(progress_mod.sys.stderr, "isatty", lambda: True)
    bar = progress(30_000, "rl")
    try:
        bar.update(29_696)
        assert bar.total == 30_000
        bar.update(512)
        assert bar.n == bar.total == 30_208 and "101%" not in str(bar)
    finally:
        bar.close()


@pytest.fixture
def figures(monkeypatch):
    """The figures a plot function makes, kept open for the test to read (their files are written as ever)."""
    import matplotlib.pyplot as plt

    close, before = plt.close, set(plt.get_fignums())
    monkeypatch.setattr(plt, "close", lambda fig=None: None)

    def made():
        return [plt.figure(n) for n in plt.get_fignums() if n not in before]

    yield made
    for fig in made():
        close(fig)


def _report(returns, demos_mean, demos_best, method="lerp"):
    curve = [{"timesteps": 1000 * k, "mean_return": r} for k, r in enumerate(returns)]
    return {"task": "Hopper-v5", "method": method, "objective": method, "curve": curve, "rl": {"mean": returns[-1]},
            "demos": {"mean": demos_mean, "best": demos_best}, "noise_curve": None}


def test_a_runs_learning_curve_holds_the_demonstrations_best_inside_its_frame(tmp_path, figures):
    import lerp.pipeline.report as report

    report.write_plots(_report([8.0, 15.0, 11.0], 75.8, 78.6), tmp_path)
    (ax,) = figures()[0].axes
    low, high = ax.get_ylim()
    assert high > 78.6 + 0.05 * (high - low) and low < 8.0 - 0.05 * (high - low)
    assert (tmp_path / "learning_curve.png").stat().st_size > 1000


def test_figure1_shows_two_methods_with_one_curve_and_aggregates_hold_random_inside(tmp_path, figures):
    """Two methods with identical curves: each its own line style and marker, the later thinner and drawn above;
    the aggregates' random level (0) and demonstrations' (1) inside the frame, not on its border."""
    import lerp.analysis.table as table

    reports = [_report([8.0, 15.0, 11.0], 75.8, 78.6, method) for method in ("lerp", "drex")]
    t = {"tasks": ["Hopper-v5"], "methods": ["drex", "lerp"],
         "rows": [{"task": "Hopper-v5", "demos_mean": 75.8, "demos_best": 78.6}]}
    table.figure1(reports, t, tmp_path / "figure1.png")
    (ax, *_) = figures()[0].axes
    first, second = (ln for ln in ax.get_lines() if ln.get_label().startswith(("drex", "lerp")))
    assert list(first.get_ydata()) == list(second.get_ydata())  # the same curve
    assert first.get_linestyle() != second.get_linestyle() and first.get_marker() != second.get_marker()
    assert second.get_linewidth() < first.get_linewidth() and second.get_zorder() > first.get_zorder()
    assert ax.get_ylim()[1] > 78.6 + 1.0
    agg = {m: {"iqm": 0.1, "iqm_ci": [0.09, 0.11]} for m in ("drex", "lerp")}
    table.aggregates_plot({"aggregates": agg}, tmp_path / "aggregates.png")
    low, high = figures()[1].axes[0].get_ylim()
    assert low < -0.05 and high > 1.05
    assert (tmp_path / "figure1.png").stat().st_size > 1000 and (tmp_path / "aggregates.png").stat().st_size > 1000


def test_device_auto_is_the_cpu_without_cuda_and_cuda_where_torch_sees_one(monkeypatch):
    """``--device``: auto takes the first CUDA device where torch sees one and the CPU elsewhere; a CUDA device
    this machine lacks and a name that is no device are one clear error each."""
    import torch

    from lerp import LerpError, resolve
    from lerp.devices import describe_device, select_device

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert select_device("auto") == torch.device("cpu") == select_device("cpu")
    assert describe_device(torch.device("cpu")) == "cpu"
    for name in ("cuda", "cuda:1"):
        with pytest.raises(LerpError, match=f"--device {name}: torch sees no CUDA device on this machine"):
            select_device(name)
    with pytest.raises(LerpError, match="unknown device 'gpu'; choose auto, cpu, cuda or cuda:N"):
        resolve("Hopper-v5", "smoke", device="gpu")
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 2)
    monkeypatch.setattr(torch.cuda, "get_device_name", lambda index=None: "NVIDIA H100 80GB HBM3")
    assert select_device("auto") == torch.device("cuda", 0) == select_device("cuda")
    assert select_device("cuda:1") == torch.device("cuda", 1) and select_device("cpu") == torch.device("cpu")
    with pytest.raises(LerpError, match=r"--device cuda:2: this machine has 2 CUDA device\(s\), cuda:0 to cuda:1"):
        select_device("cuda:2")
    assert describe_device(torch.device("cuda", 1)) == "cuda:1 (NVIDIA H100 80GB HBM3)"


@pytest.mark.parametrize("command", ["run", "bc"])
def test_a_cuda_device_this_machine_lacks_is_refused_in_one_line_before_anything_runs(tmp_path, monkeypatch,
                                                                                   command):
    import torch

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    res = cli(command, "--preset", "smoke", "--device", "cuda", "--out", str(tmp_path / "x"))
    one_line_error(res, "--device cuda: torch sees no CUDA device on this machine")
    assert "give --device cpu or auto" in res.stderr and not (tmp_path / "x").exists()
    one_line_error(cli(command, "--preset", "smoke", "--device", "gpu", "--out", str(tmp_path / "y")),
                   "unknown device 'gpu'")
    assert not (tmp_path / "y").exists()


def test_the_device_enters_no_stage_fingerprint():
    """Every stage of every method keeps the same config record whatever the device: a run folder made on a CPU is
    skipped or gone on with on a GPU machine, and the other way round."""
    from lerp.config import resolve
    from lerp.methods import methods
    from lerp.pipeline.stage import RunOptions
    from lerp.pipeline.stages import get_stage

    for name in methods():
        cfgs = [resolve("Hopper-v5", "smoke", method=name, device=device) for device in ("auto", "cpu", "cuda:1")]
        assert {c.device for c in cfgs} == {"auto", "cpu", "cuda:1"}
        for stage in (get_stage(s) for s in methods()[name].stages):
            records = [json.dumps(stage.record(c, RunOptions()), sort_keys=True, default=list) for c in cfgs]
            assert records[0] == records[1] == records[2] and "cuda" not in records[0], (name, stage.name)


def test_a_smoke_stage_records_its_device_and_is_skipped_under_another_device(tmp_path, monkeypatch):
    """The bc stage of a smoke run keeps the device it trained on in its marker's stack record (the CPU here); the
    same folder asked for again with a CUDA device (torch seeing one) or the CPU finds it finished, unchanged, and
    a stage made on a GPU is said so in report.md."""
    import torch

    from lerp.devices import describe_device, select_device

    write_demos(tmp_path / "demos.npz", obs_dim=11, act_dim=3)
    out = tmp_path / "run"
    res = lerp("bc", "--task", "Hopper-v5", "--preset", "smoke", "--demos", str(tmp_path / "demos.npz"),
               "--out", str(out))
    assert res.returncode == 0, res.stderr[-3000:]
    marker = json.loads((out / "bc" / "DONE").read_text())
    assert marker["stack"]["device"] == describe_device(select_device("auto")) and "torch" in marker["stack"]
    assert json.loads((out / "demos" / "DONE").read_text())["stack"]["device"] == "cpu"  # asks for no device
    assert json.loads((out / "config.json").read_text())["device"] == "auto"
    done = (out / "bc" / "DONE").read_bytes()
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    monkeypatch.setattr(torch.cuda, "device_count", lambda: 1)
    res = cli("bc", "--out", str(out), "--device", "cuda")
    assert res.returncode == 0, res.stderr
    assert (out / "bc" / "DONE").read_bytes() == done  # skipped: the same fingerprint
    monkeypatch.undo()
    marker["stack"]["device"] = "cuda:0 (NVIDIA H100 80GB HBM3)"  # as a GPU machine would have made it
    (out / "bc" / "DONE").write_text(json.dumps(marker))
    res = cli("bc", "--out", str(out), "--device", "cpu")
    assert res.returncode == 0, res.stderr
    assert json.loads((out / "bc" / "DONE").read_text())["stack"]["device"].startswith("cuda:0")  # still finished
    report = (out / "report.md").read_text()
    assert "On cuda:0 (NVIDIA H100 80GB HBM3): bc." in report and "device" not in report


def test_a_folders_settings_that_differ_from_its_preset_are_kept_and_named(tmp_path, capsys):
    """A folder made with an option (or under a preset that has changed since) goes on with its own settings
    when a later command names no option; the command says, in one line, which settings those are, and an option
    given now takes precedence and is not named."""
    from lerp.cli import main
    from lerp.config import resolve, to_dict
    from lerp.io import write_json

    saved = to_dict(resolve("CartPole-v1", "smoke", 0))
    preset_steps, preset_levels = saved["rl"]["steps"], saved["rollouts"]["noise_levels"]
    saved["rl"]["steps"] = preset_steps + 1000  # as an older preset or an option would have made it
    saved["rollouts"]["noise_levels"] = [0.0, 0.5]
    write_json(tmp_path / "config.json", saved)
    write_json(tmp_path / "run.json", {"task": "CartPole-v1", "seed": 0})
    missing = str(tmp_path / "missing.npz")
    assert main(["run", "--out", str(tmp_path), "--demos", missing]) == 2  # refused after the config is resolved
    err = capsys.readouterr().err
    note = [line for line in err.splitlines() if line.startswith("lerp: note:")]
    assert note == [f"lerp: note: {tmp_path} keeps its own settings where preset smoke's differ: "
                    f"rollouts.noise_levels 0.0,0.5 (preset: {','.join(map(str, preset_levels))}), "
                    f"rl.steps {preset_steps + 1000} (preset: {preset_steps})"], err
    assert main(["run", "--out", str(tmp_path), "--rl-steps", "64", "--demos", missing]) == 2
    note = [line for line in capsys.readouterr().err.splitlines() if line.startswith("lerp: note:")]
    assert len(note) == 1 and "rl.steps" not in note[0] and "rollouts.noise_levels 0.0,0.5" in note[0]
    write_json(tmp_path / "config.json", to_dict(resolve("CartPole-v1", "smoke", 0)))
    assert main(["run", "--out", str(tmp_path), "--demos", missing]) == 2
    assert "lerp: note:" not in capsys.readouterr().err  # nothing differs: nothing said
