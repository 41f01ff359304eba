"""GAIL and AIRL: the discriminator separates demonstrations from other transitions, AIRL's shaping is a
potential difference, the learner's wrapper records exactly the transitions it rewards, and both methods
run end to end through the CLI, reports and analysis."""

import json

import numpy as np
import pytest
import torch
from gymnasium import spaces

from lerp.algorithms.adversarial import (
    AdversarialReward,
    AIRLDiscriminator,
    GAILDiscriminator,
    MaxEntDiscriminator,
    discriminator_step,
    make_discriminator,
)
from lerp.algorithms.ppo import make_venv
from lerp.cli import main
from lerp.config import PPOConfig, resolve
from lerp.data.trajectories import Trajectory
from lerp.data.transitions import Transitions
from lerp.errors import LerpError
from lerp.pipeline.stage import RunOptions

OBS, ACT = spaces.Box(-np.inf, np.inf, (5,)), spaces.Box(-1, 1, (2,))


def trajs(center: float, n: int, seed: int) -> list[Trajectory]:
    rng = np.random.default_rng(seed)
    return [Trajectory(obs=(rng.normal(size=(51, 5)) + center).astype(np.float32),
                       acts=rng.uniform(-1, 1, (50, 2)).astype(np.float32), rews=np.zeros(50)) for _ in range(n)]


@pytest.mark.parametrize("kind", ["gail", "airl"])
def test_discriminator_separates_demonstrations_from_random_transitions(kind):
    demos, others = trajs(1.0, 4, 0), trajs(-1.0, 4, 1)
    kinds = {"gail": GAILDiscriminator, "airl": AIRLDiscriminator}
    disc = make_discriminator(kinds[kind], demos, OBS, ACT, (32, 32), use_actions=kind == "gail", gamma=0.99)
    assert disc.kind == kind
    opt = torch.optim.Adam(disc.parameters(), lr=3e-3)
    d, g = Transitions.of(demos, ACT), Transitions.of(others, ACT)
    rng = np.random.default_rng(0)
    zero = torch.zeros(64)
    for _ in range(150):
        log_pi = (zero, zero) if kind == "airl" else None
        discriminator_step(disc, opt, g.take(rng.integers(len(g), size=64)), d.take(rng.integers(len(d), size=64)),
                           log_pi)
    held_d, held_g = Transitions.of(trajs(1.0, 2, 7), ACT), Transitions.of(trajs(-1.0, 2, 8), ACT)
    with torch.no_grad():
        lp = torch.zeros(len(held_d))
        acc = 0.5 * (float((disc.logit(held_d, lp) > 0).float().mean())
                     + float((disc.logit(held_g, lp) < 0).float().mean()))
    assert acc > 0.95
    # the reward the learner gets is higher on demonstration-like transitions
    for learner_reward in ("softplus", "f"):
        reward = AdversarialReward(disc, ACT, airl_reward=learner_reward,
                                   log_prob=lambda obs, acts: torch.zeros(len(obs)))
        r_d = reward(held_d.obs, held_d.acts, held_d.next_obs, held_d.dones)
        r_g = reward(held_g.obs, held_g.acts, held_g.next_obs, held_g.dones)
        assert r_d.mean() > r_g.mean()
        if kind == "gail" or learner_reward == "softplus":
            assert (r_d >= 0).all() and (r_g >= 0).all()  # -log(1 - D) is never negative


def test_airl_f_is_g_plus_a_potential_difference():
    disc = AIRLDiscriminator(5, 2, (16,), False, 0.9, np.zeros(5, np.float32), np.ones(5, np.float32))
    tr = Transitions.of(trajs(0.0, 1, 3), ACT)
    tr.dones[-1] = True
    with torch.no_grad():
        g = disc.reward.member_forward(torch.as_tensor(tr.next_obs), 0)
        h_s, h_next = disc.h(tr.obs), disc.h(tr.next_obs)
        expected = g + 0.9 * h_next * torch.as_tensor(~tr.dones, dtype=torch.float32) - h_s
        torch.testing.assert_close(disc.f(tr), expected)
        log_pi = torch.full((len(tr),), -1.5)
        torch.testing.assert_close(disc.logit(tr, log_pi), expected + 1.5)


def test_recorded_transitions_are_the_ones_rewarded():
    seen: list[tuple[np.ndarray, ...]] = []

    def reward_fn(obs, acts, next_obs, dones):
        seen.append((obs.copy(), next_obs.copy(), dones.copy()))
        return np.zeros(len(obs))

    venv = make_venv("Hopper-v5", PPOConfig(n_envs=2), seed=0, reward_fn=reward_fn, record=True)
    venv.reset()
    rng = np.random.default_rng(0)
    for _ in range(120):
        venv.step(rng.uniform(-1, 1, (2, 3)).astype(np.float32))
    wrapper = venv.venv
    assert len(wrapper.recorded) == len(seen) == 120
    for (obs, _, nxt, dones), (obs2, nxt2, dones2) in zip(wrapper.recorded, seen, strict=True):
        np.testing.assert_array_equal(obs, obs2)
        np.testing.assert_array_equal(nxt, nxt2)
        np.testing.assert_array_equal(dones, dones2)
    for t in range(119):  # s_{t+1} of one step is s_t of the next, unless the episode ended
        obs, _, nxt, _ = wrapper.recorded[t]
        nxt_obs = wrapper.recorded[t + 1][0]
        ended = [i for i in range(2) if not np.array_equal(nxt[i], nxt_obs[i])]
        assert all(np.abs(nxt_obs[i][0] - 1.25) < 0.01 for i in ended)  # Hopper resets near z = 1.25
    assert any(d.any() for *_, d in wrapper.recorded)  # random Hopper actions fall within 120 steps


def test_method_options_belong_to_their_method():
    cfg = resolve("Hopper-v5", "smoke", method="gail", overrides={"gail": {"updates": 3}})
    assert cfg.method_options.updates == 3 and cfg.method_options.batch_size == 64
    assert cfg.rl.reward_norm == "softplus"  # GAIL's learner reward, also what its analysis correlates
    assert resolve("Hopper-v5", "quick", method="airl").method_options.use_actions is False
    with pytest.raises(LerpError, match="belong to method 'gail'"):
        resolve("Hopper-v5", "smoke", method="lerp", overrides={"gail": {"updates": 3}})
    with pytest.raises(LerpError, match="unknown option"):
        resolve("Hopper-v5", "smoke", method="gail", overrides={"gail": {"nope": 3}})
    with pytest.raises(LerpError, match="updates must be at least 1"):
        resolve("Hopper-v5", "smoke", method="gail", overrides={"gail": {"updates": 0}})


@pytest.mark.parametrize("method", ["gail", "airl", "me-irl"])
def test_adversarial_method_end_to_end(tmp_path, method, capsys):
    out = tmp_path / method
    assert main(["run", "--task", "Hopper-v5", "--method", method, "--preset", "smoke", "--out", str(out),
                 f"--{method}-updates", "3"]) == 0
    report = json.loads((out / "report.json").read_text())
    assert report["method"] == method and report["objective"] is None
    assert report["rl"]["episodes"] == 2 and report["rl"]["timesteps"] >= 2048
    assert report["reward"]["pref_acc_entire"] is not None  # the same reward analysis as LERP's
    assert list(report["timing"])[-2:] == [method, "eval"]
    saved = json.loads((out / "config.json").read_text())
    assert saved["method_options"]["updates"] == 3
    history = json.loads((out / method / "discriminator.json").read_text())["history"]
    assert len(history) == 4  # one entry per PPO rollout of 512 steps
    # rerun: nothing to do, the folder's method options are kept
    assert main(["run", "--out", str(out)]) == 0
    assert "reused" not in capsys.readouterr().out
    assert main(["analyze", str(out), "--out", str(tmp_path / "an")]) == 0
    assert main(["summarize", str(out), "--out", str(tmp_path / "s.md")]) == 0
    assert method in (tmp_path / "s.md").read_text()


def test_maxent_step_raises_the_reward_of_demonstrations():
    """ME-IRL's importance-sampled likelihood: with the sampler's density equal everywhere, the reward
    rises on demonstration states and falls on the sampler's."""
    from lerp.algorithms.adversarial import maxent_step

    demos, others = trajs(1.0, 4, 0), trajs(-1.0, 4, 1)
    disc = make_discriminator(MaxEntDiscriminator, demos, OBS, ACT, (32, 32), use_actions=False, gamma=0.99)
    opt = torch.optim.Adam(disc.parameters(), lr=3e-3)
    d, g = Transitions.of(demos, ACT), Transitions.of(others, ACT)
    rng = np.random.default_rng(0)
    for _ in range(150):
        maxent_step(disc, opt, g.take(rng.integers(len(g), size=64)), d.take(rng.integers(len(d), size=64)),
                    (torch.zeros(64), torch.zeros(64)))
    held_d, held_g = Transitions.of(trajs(1.0, 2, 7), ACT), Transitions.of(trajs(-1.0, 2, 8), ACT)
    with torch.no_grad():
        assert float(disc.f(held_d).mean()) > float(disc.f(held_g).mean()) + 1.0


def test_an_interrupted_gail_learner_goes_on_against_the_discriminator_it_had(tmp_path, monkeypatch, capsys):
    """GAIL's learner keeps snapshots as LERP's does, with its discriminator: interrupted at its third curve point,
    the next run goes on from the snapshot at 1024 steps (PPO trains the remaining rollouts only), and its first
    discriminator update starts from the weights, Adam state and batch stream the discriminator had when the snapshot
    was written; its history before the snapshot is kept."""
    import copy

    from stable_baselines3 import PPO

    from lerp.algorithms import snapshot
    from lerp.algorithms.adversarial import DiscriminatorUpdates
    from lerp.algorithms.ppo import Progress

    out = tmp_path / "gail"
    argv = ["run", "--task", "Hopper-v5", "--method", "gail", "--preset", "smoke", "--out", str(out)]
    evaluate, train, save, rollout_end = (Progress.evaluate, PPO.train, snapshot.save,
                                          DiscriminatorUpdates._on_rollout_end)
    trains: list[int] = []
    at_snapshot: dict[int, dict] = {}
    seen: list[dict] = []

    def state_of(updates):
        return {"disc": copy.deepcopy(updates.disc.state_dict()), "optim": copy.deepcopy(updates.opt.state_dict()),
                "rng": copy.deepcopy(updates.rng.bit_generator.state), "history": copy.deepcopy(updates.history)}

    def saving(folder, model, venv, *args, **kwargs):
        kept = (args[4] if len(args) > 4 else kwargs.get("kept")) or {}
        if "discriminator" in kept:  # the learner's (the demonstrator's keep its checkpoints)
            at_snapshot[int(model.num_timesteps)] = state_of(kept["discriminator"])
        return save(folder, model, venv, *args, **kwargs)

    def interrupted_at_the_third_point(self):
        if len(self.curve) == 2:
            raise KeyboardInterrupt
        evaluate(self)

    def first_update_seen(self):
        if not seen:
            seen.append(state_of(self))
        return rollout_end(self)

    monkeypatch.setattr(snapshot, "save", saving)
    monkeypatch.setattr(Progress, "evaluate", interrupted_at_the_third_point)
    monkeypatch.setattr(PPO, "train", lambda self: (trains.append(self.num_timesteps), train(self))[1])
    assert main(argv) == 130
    state = json.loads((out / ".gail.snapshot" / "state.json").read_text())
    assert state["timesteps"] == 1024 and set(state["kept"]) == {"discriminator"}
    before = at_snapshot[1024]
    assert [h["timesteps"] for h in before["history"]] == [512, 1024]

    monkeypatch.setattr(Progress, "evaluate", evaluate)
    monkeypatch.setattr(DiscriminatorUpdates, "_on_rollout_end", first_update_seen)
    trains.clear()
    capsys.readouterr()
    assert main(argv) == 0
    assert "gail: went on from its snapshot at step 1024\n" in capsys.readouterr().out
    assert trains == [1536, 2048]  # the two rollouts after the snapshot only
    (first,) = seen
    assert first["disc"].keys() == before["disc"].keys()
    assert all(torch.equal(first["disc"][k], before["disc"][k]) for k in before["disc"])
    assert first["rng"] == before["rng"] and first["history"] == before["history"]
    assert first["optim"]["state"].keys() == before["optim"]["state"].keys()
    for index, moments in before["optim"]["state"].items():
        assert all(torch.equal(torch.as_tensor(first["optim"]["state"][index][name]), torch.as_tensor(value))
                   for name, value in moments.items())
    history = json.loads((out / "gail" / "discriminator.json").read_text())["history"]
    assert [h["timesteps"] for h in history] == [512, 1024, 1536, 2048]
    assert history[:2] == before["history"]
    assert json.loads((out / "gail" / "resumed.json").read_text())[0]["from_timesteps"] == 1024
    assert not (out / ".gail.snapshot").exists()


@pytest.mark.parametrize("precision", ["float32", "bfloat16"])
def test_a_discriminator_on_frames_learns_in_its_precision(precision):
    """On image stacks the discriminator's updates run its CNN in the precision asked for (bfloat16: under
    autocast, the weights and the loss float32) and tell bright demonstration frames from dark ones either way."""
    rng = np.random.default_rng(0)
    torch.manual_seed(0)
    space, acts = spaces.Box(0, 255, (4, 84, 84), np.uint8), spaces.Discrete(3)

    def frames(low, n):
        return Trajectory(obs=rng.integers(low, low + 100, (n + 1, 4, 84, 84), dtype=np.uint8),
                          acts=rng.integers(3, size=n), rews=np.zeros(n))

    demos, others = [frames(150, 40)], [frames(0, 40)]
    disc = make_discriminator(GAILDiscriminator, demos, space, acts, (32,), use_actions=False, gamma=0.99)
    seen: list[torch.dtype] = []
    conv = next(m for m in disc.modules() if isinstance(m, torch.nn.Conv2d))
    conv.register_forward_hook(lambda module, inputs, output: seen.append(output.dtype))
    opt = torch.optim.Adam(disc.parameters(), lr=1e-3)
    d, g = Transitions.of(demos, acts), Transitions.of(others, acts)
    for _ in range(60):  # on seeds 0-7 of both generators: every one separates them, in either precision
        discriminator_step(disc, opt, g.take(rng.integers(len(g), size=16)), d.take(rng.integers(len(d), size=16)),
                           precision=precision)
    assert set(seen) == {getattr(torch, precision)}
    assert all(p.dtype == torch.float32 for p in disc.parameters())
    with torch.no_grad():
        assert (disc.logit(d.take(np.arange(20)), None) > 0).all()
        assert (disc.logit(g.take(np.arange(20)), None) < 0).all()


def test_the_atari_presets_run_the_discriminators_updates_in_bfloat16_where_the_cpu_does_it():
    """GAIL's, AIRL's and ME-IRL's Atari presets set ``precision`` auto (bfloat16 where the CPU does it natively);
    elsewhere it stays float32, outside the fingerprint (a setting added after run folders existed)."""
    from lerp.pipeline.method import get_method

    for method in ("gail", "airl", "me-irl"):
        assert resolve("ALE/Pong-v5", "quick", method=method).method_options.precision == "auto"
        cfg = resolve("Hopper-v5", "quick", method=method)
        assert cfg.method_options.precision == "float32"
        stage = next(s for s in get_method(method).own_stages if s.name == method)
        record, _ = stage.record(cfg, RunOptions())
        assert "precision" not in record["method_options"]
    with pytest.raises(LerpError, match="unknown precision 'half'"):
        resolve("Hopper-v5", "smoke", method="gail", overrides={"gail": {"precision": "half"}})
