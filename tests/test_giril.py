"""GIRIL: the CVAE's intrinsic reward is higher on transitions unlike the demonstrations', its latent
learns the action, and the method runs end to end (no reward stage: its reward reads (s, a, s'))."""

import json

import numpy as np
import pytest
import torch
from gymnasium import spaces

from lerp.cli import main
from lerp.rewards.giril import IntrinsicReward, train_cvae


def demo_dynamics(n: int, rng: np.random.Generator, act_space, noise: float = 0.05):
    """s' = s + B a (+ a little noise): the demonstrations' world."""
    s = rng.normal(size=(n, 4)).astype(np.float32)
    if isinstance(act_space, spaces.Discrete):
        a = rng.integers(act_space.n, size=n)
        step = np.eye(act_space.n, 4)[a]
    else:
        a = rng.uniform(-1, 1, (n, 2)).astype(np.float32)
        step = a @ np.array([[1.0, 0.5, 0.0, 0.0], [0.0, -0.5, 1.0, 0.0]])
    return s, a, (s + step + noise * rng.normal(size=s.shape)).astype(np.float32)


@pytest.mark.parametrize("act_space", [spaces.Box(-1, 1, (2,)), spaces.Discrete(3)])
def test_intrinsic_reward_is_higher_away_from_the_demonstrations(act_space):
    rng = np.random.default_rng(0)
    s, a, s2 = demo_dynamics(3000, rng, act_space)
    model, history = train_cvae(s, a, s2, act_space, (64, 64), 1500, 128, 1e-3, 1.0, 10.0, seed=0,
                                show_progress=False)
    assert history[-1]["recon"] < history[0]["recon"]
    reward = IntrinsicReward(model, act_space)
    hs, ha, hs2 = demo_dynamics(500, np.random.default_rng(1), act_space)
    like = reward(hs, ha, hs2, np.zeros(500, bool))
    unlike = reward(hs, ha, (hs2 + rng.normal(scale=1.0, size=hs2.shape)).astype(np.float32), np.zeros(500, bool))
    assert unlike.mean() > 3 * like.mean()


def test_giril_end_to_end(tmp_path):
    out = tmp_path / "giril"
    assert main(["run", "--task", "Hopper-v5", "--method", "giril", "--preset", "smoke", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == "giril" and report["reward"] is None and report["rl"]["episodes"] == 2
    assert list(report["timing"]) == ["demonstrator", "demos", "unseen", "bc", "giril", "eval"]
    assert (out / "giril" / "cvae.safetensors").exists() and (out / "giril" / "policy.safetensors").exists()
    assert main(["analyze", str(out), "--out", str(tmp_path / "an")]) == 2  # one clear error: no reward stage


def test_every_baseline_is_a_method(capsys):
    assert main(["methods"]) == 0
    names = [line.split()[0] for line in capsys.readouterr().out.splitlines() if line.strip()]
    assert names == ["drex", "lerp", "lerp-l", "less", "gail", "airl", "ssrr", "me-irl", "giril", "bc", "random"]


@pytest.mark.parametrize("method", ["bc", "random"])
def test_reference_rows_run_as_methods(tmp_path, method):
    out = tmp_path / method
    assert main(["run", "--task", "Hopper-v5", "--method", method, "--preset", "smoke", "--out", str(out)]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["rl"]["mean"] == pytest.approx(report[method]["mean"])  # the same policy, the same episodes
    assert "other_mode" not in report["rl"] and report["reward"] is None


def test_an_interrupted_giril_learner_goes_on_with_its_cvae_not_one_trained_again(tmp_path, monkeypatch, capsys):
    """GIRIL's learner keeps snapshots with the CVAE it learns on: interrupted at its third curve point, the next run
    goes on from the snapshot at 1024 steps with that CVAE (not trained again: no Adam step) and saves it as the
    stage's; PPO trains the remaining rollouts only."""
    from safetensors.torch import load_file
    from stable_baselines3 import PPO

    import lerp.methods.giril_stages as stages
    from lerp.algorithms.ppo import Progress

    out = tmp_path / "giril"
    argv = ["run", "--task", "Hopper-v5", "--method", "giril", "--preset", "smoke", "--out", str(out)]
    evaluate, train, train_cvae = Progress.evaluate, PPO.train, stages.train_cvae_on
    trains: list[int] = []
    cvae_updates: list[int] = []
    trained: list[dict] = []

    def interrupted_at_the_third_point(self):
        if len(self.curve) == 2:
            raise KeyboardInterrupt
        evaluate(self)

    def counting(tr, act_space, hidden, updates, *args, **kwargs):
        cvae_updates.append(updates)
        model, history = train_cvae(tr, act_space, hidden, updates, *args, **kwargs)
        trained.append({k: v.clone() for k, v in model.state_dict().items()})
        return model, history

    monkeypatch.setattr(stages, "train_cvae_on", counting)
    monkeypatch.setattr(Progress, "evaluate", interrupted_at_the_third_point)
    monkeypatch.setattr(PPO, "train", lambda self: (trains.append(self.num_timesteps), train(self))[1])
    assert main(argv) == 130
    state = json.loads((out / ".giril.snapshot" / "state.json").read_text())
    assert state["timesteps"] == 1024 and state["kept"]["cvae"]["history"]
    assert cvae_updates == [50]  # the smoke preset's Adam steps

    monkeypatch.setattr(Progress, "evaluate", evaluate)
    trains.clear()
    capsys.readouterr()
    assert main(argv) == 0
    said = capsys.readouterr().out
    assert "giril: the CVAE of its snapshot, not trained again" in said
    assert "giril: went on from its snapshot at step 1024\n" in said
    assert cvae_updates == [50, 0] and trains == [1536, 2048]
    saved = load_file(str(out / "giril" / "cvae.safetensors"))
    first = trained[0]
    assert saved.keys() == first.keys() and all(torch.equal(saved[k], first[k]) for k in first)
    assert json.loads((out / "giril" / "training.json").read_text())["history"] == state["kept"]["cvae"]["history"]
    assert not (out / ".giril.snapshot").exists()
