"""lerp with other tools: the learned reward as a gymnasium wrapper (any learner: SAC here), Minari datasets in and
out, and the learner's policy as a Stable-Baselines3 policy."""

import contextlib
import dataclasses
import io
import json
import shutil

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.vector import AutoresetMode

import lerp
from lerp.algorithms.ppo import make_venv
from lerp.cli import main
from lerp.config import resolve
from lerp.data import minari_io
from lerp.data import trajectories as tj
from lerp.data.rollouts import collect
from lerp.envs import make_env, task_spaces
from lerp.errors import LerpError
from lerp.pipeline import run_all
from lerp.pipeline.reading import read_run
from lerp.pipeline.stage import stage_seed
from lerp.pipeline.stages import load_demos, load_rollouts
from lerp.policies import PPOPolicy

try:
    import minari
except ImportError:  # the minari extra: only the Minari tests need it
    minari = None

needs_minari = pytest.mark.skipif(minari is None, reason="needs minari: pip install 'lerp[minari]'")

TASK = "Hopper-v5"


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A smoke run of LERP on Hopper-v5, every stage (about 20 s)."""
    out = tmp_path_factory.mktemp("eco") / "hop"
    run_all(out, resolve(TASK, "smoke", 0, method="lerp"))
    return out


@pytest.fixture()
def store(tmp_path, monkeypatch):
    """An empty local Minari store for the test."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "minari"))
    return tmp_path / "minari"


def cli(*args):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 2
    return code, out.getvalue(), err.getvalue()


def one_line_error(res, pattern):
    code, _, err = res
    assert code == 2, err
    lines = [ln for ln in err.splitlines() if ln.startswith("lerp: error:")]
    assert len(lines) == 1 and "Traceback" not in err, err
    assert pattern in lines[0], lines[0]


def actions(rng, n):
    return rng.uniform(-1, 1, size=(n, 3)).astype(np.float32)


# ---- the learned reward as a wrapper --------------------------------------------------------------

@pytest.mark.parametrize("norm", [None, "running"])
def test_the_vector_wrapper_gives_the_rewards_the_learner_got(run, norm):
    """Step for step, the rl stage's own environment (make_venv: the task's envs -> RewardVecEnv -> VecNormalize,
    with the run's reward settings) and gymnasium's vector env under the wrapper, on the same actions, seeds and
    episodes (several end in 300 steps): the same learned rewards bit for bit, with the running normaliser too,
    and the true reward only in the info."""
    src = lerp.reward_source(run, **({"reward_norm": norm} if norm else {}))
    assert src.settings == {"reward_norm": norm or "scale", "ctrl_cost": 0.001, "ensemble_penalty": 0.0}
    n, seed = src.cfg.ppo.n_envs, 5
    venv = make_venv(TASK, src.cfg.ppo, seed, src.model, **src.settings)
    venv.reset()
    vec = lerp.learned_reward_env(src, n, autoreset_mode=AutoresetMode.SAME_STEP)
    vec.reset(seed=seed)
    rng = np.random.default_rng(0)
    ends = 0
    for _ in range(300):
        a = actions(rng, n)
        _, _, dones, infos = venv.step(a)
        _, rewards, term, trunc, info = vec.step(a)
        assert np.array_equal(rewards, venv.get_original_reward())
        true = np.array([i["true_reward"] for i in infos])
        np.testing.assert_allclose(info["true_reward"], true, rtol=1e-6)  # the venv's are float32
        assert not np.allclose(rewards, true)
        assert np.array_equal(term | trunc, dones)
        ends += int(dones.sum())
    assert ends >= 4


def test_the_single_env_wrapper_gives_the_rewards_the_learner_got(run):
    """One environment under LearnedReward against the rl stage's environment with one env: the same rewards over
    episodes and their ends (the reward of a last step is of the state reached, not of the reset one)."""
    src = lerp.reward_source(run)
    seed = 3
    venv = make_venv(TASK, dataclasses.replace(src.cfg.ppo, n_envs=1), seed, src.model, **src.settings)
    venv.reset()
    env = lerp.LearnedReward(make_env(TASK), run)
    env.reset(seed=seed)
    rng = np.random.default_rng(1)
    ends = 0
    for _ in range(200):
        a = actions(rng, 1)
        _, _, dones, infos = venv.step(a)
        _, r, term, trunc, info = env.step(a[0])
        assert isinstance(r, float) and r == venv.get_original_reward()[0]
        assert info["true_reward"] == pytest.approx(infos[0]["true_reward"], rel=1e-6)
        if term or trunc:
            ends += 1
            env.reset()
        assert bool(term or trunc) == bool(dones[0])
    assert ends >= 2


def test_next_step_autoreset_gives_no_reward_for_the_reset_step(run):
    """gymnasium's default autoreset: the step after an episode's end resets and carries no transition; it gets 0
    and every other step the reward of its transition (as one environment alone gives it)."""
    src = lerp.reward_source(run)
    vec = lerp.learned_reward_env(src, 2)  # NextStep
    singles = [lerp.LearnedReward(make_env(TASK), src) for _ in range(2)]
    vec.reset(seed=11)
    for k, env in enumerate(singles):
        env.reset(seed=11 + k)
    rng = np.random.default_rng(2)
    resetting = np.zeros(2, bool)
    resets = 0
    for _ in range(150):
        a = actions(rng, 2)
        _, rewards, term, trunc, info = vec.step(a)
        for k, env in enumerate(singles):
            if resetting[k]:
                assert rewards[k] == 0.0 and info["true_reward"][k] == 0.0
                env.reset()
                resets += 1
                continue
            _, r, t1, t2, i1 = env.step(a[k])
            assert rewards[k] == pytest.approx(r, rel=1e-5, abs=1e-6)  # a batch of 2 against 1: float32 rounding
            assert info["true_reward"][k] == i1["true_reward"]
            assert (t1, t2) == (term[k], trunc[k])
        resetting = term | trunc
    assert resets >= 2


def test_the_true_reward_never_reaches_the_learner(run):
    """The environment's own reward replaced by NaN: the learned rewards are unchanged (they never read it), and
    the NaN shows only in the info."""
    plain = lerp.LearnedReward(make_env(TASK), run)
    poisoned = lerp.LearnedReward(gym.wrappers.TransformReward(make_env(TASK), lambda r: float("nan")), run)
    plain.reset(seed=0)
    poisoned.reset(seed=0)
    rng = np.random.default_rng(3)
    for _ in range(30):
        a = actions(rng, 1)[0]
        _, r1, t1, u1, _ = plain.step(a)
        _, r2, t2, u2, info = poisoned.step(a)
        assert r1 == r2 and np.isfinite(r2) and np.isnan(info["true_reward"])
        if t1 or u1:
            break


def test_sac_trains_on_the_learned_reward(run):
    """Any learner: Stable-Baselines3's SAC on the learned Hopper-v5 reward for 1500 steps. Its replay buffer holds
    the learned rewards of its transitions (recomputed from the buffer's states and actions), not the true ones."""
    from stable_baselines3 import SAC

    class TrueRewards(gym.Wrapper):
        def __init__(self, env):
            super().__init__(env)
            self.true, self.learned = [], []

        def step(self, action):
            out = self.env.step(action)
            self.learned.append(out[1])
            self.true.append(out[4]["true_reward"])
            return out

    env = TrueRewards(lerp.learned_reward_env(run))
    sac = SAC("MlpPolicy", env, learning_starts=300, batch_size=64, buffer_size=5000, seed=0, device="cpu",
              policy_kwargs={"net_arch": [32, 32]})
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small networks: more threads only contend (20x slower on a busy machine)
    try:
        sac.learn(1500)
    finally:
        torch.set_num_threads(threads)
    buf, n = sac.replay_buffer, sac.replay_buffer.size()
    assert n == 1500
    stored = buf.rewards[:n, 0]
    np.testing.assert_array_equal(stored, np.array(env.learned, dtype=np.float32))
    fn = lerp.reward_source(run).function()
    recomputed = fn(buf.next_observations[:n, 0].astype(np.float32), buf.actions[:n, 0], learning=False)
    np.testing.assert_allclose(stored, recomputed, rtol=1e-5, atol=1e-6)
    assert np.abs(stored - np.array(env.true)).max() > 0.1
    acts, _ = sac.predict(env.reset(seed=0)[0], deterministic=True)
    assert task_spaces(TASK)[1].contains(acts)


def test_a_reward_folder_outside_its_run_and_bad_sources(run, tmp_path):
    reward = tmp_path / "reward"
    shutil.copytree(run / "reward", reward)
    with pytest.raises(LerpError, match="not inside a run folder: give task= and reward_norm="):
        lerp.reward_source(reward)
    src = lerp.reward_source(reward, task=TASK, reward_norm="scale")
    assert src.settings == lerp.reward_source(run).settings
    a = np.full((1, 3), 0.5, np.float32)
    obs = np.random.default_rng(0).normal(size=(1, 11)).astype(np.float32)
    assert src.function()(obs, a) == lerp.reward_source(run / "reward").function()(obs, a)
    with pytest.raises(LerpError, match=r"reads Hopper-v5's observations of shape \(11,\)"):
        lerp.LearnedReward(make_env("HalfCheetah-v5"), run)
    with pytest.raises(LerpError, match="neither a run folder nor a reward folder"):
        lerp.reward_source(tmp_path)
    with pytest.raises(LerpError, match="unknown reward_norm 'nope'"):
        lerp.reward_source(run, reward_norm="nope")
    with pytest.raises(LerpError, match="is a reward of Hopper-v5, not Walker2d-v5"):
        lerp.reward_source(run, task="Walker2d-v5")


# ---- Minari -----------------------------------------------------------------------------------------

def collect_dataset(dataset_id, env, episodes=3, steps=60, seed=0, bad=None):
    """A small dataset made with Minari's own DataCollector (random actions, episodes cut at ``steps``)."""
    env = minari.DataCollector(gym.wrappers.TimeLimit(env, steps))
    for e in range(episodes):
        env.reset(seed=seed + e)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(env.action_space.sample())
            done = term or trunc
    with pytest.warns(UserWarning):  # author, permalink, ...: Minari's reminders
        return env.create_dataset(dataset_id, algorithm_name="random", description="test")


@needs_minari
def test_minari_demonstrations_are_imported_and_checked(store, tmp_path):
    ds = collect_dataset("test/hopper/random-v0", gym.make(TASK))
    res = cli("demos", "--task", TASK, "--preset", "smoke", "--minari", "test/hopper/random-v0", "--out",
              str(tmp_path / "run"))
    assert res[0] == 0, res[2]
    got = tj.load(tmp_path / "run" / "demos" / "demos.npz", *task_spaces(TASK))
    assert len(got) == ds.total_episodes == 3
    for traj, ep in zip(got, ds.iterate_episodes(), strict=True):
        np.testing.assert_array_equal(traj.obs, ep.observations.astype(np.float32))
        np.testing.assert_array_equal(traj.acts, ep.actions.astype(np.float32))
        np.testing.assert_array_equal(traj.rews, ep.rewards)
        assert traj.terminated == bool(ep.terminations[-1])
    record = json.loads((tmp_path / "run" / "demos" / "config.json").read_text())["config"]
    assert record["source"] == "minari" and record["dataset"] == "test/hopper/random-v0"
    # the same dataset by path, and the pipeline on from there
    res = cli("bc", "--task", TASK, "--preset", "smoke", "--minari", str(store / "test/hopper/random-v0"),
              "--out", str(tmp_path / "by-path"))
    assert res[0] == 0, res[2]
    assert (tmp_path / "by-path" / "bc" / "DONE").exists()


@needs_minari
@pytest.mark.filterwarnings("ignore:Observation is not in observation space")  # the NaN dataset's, as made
def test_bad_minari_datasets_are_refused_in_one_line(store, tmp_path):
    collect_dataset("test/hopper/random-v0", gym.make(TASK), episodes=1)
    collect_dataset("test/cartpole/random-v0", gym.make("CartPole-v1"), episodes=1)

    class NaNs(gym.ObservationWrapper):
        def observation(self, obs):
            return np.where(np.arange(len(obs)) == 3, np.nan, obs)

    collect_dataset("test/hopper/nan-v0", NaNs(gym.make(TASK)), episodes=1)
    out = str(tmp_path / "r")
    one_line_error(cli("demos", "--task", "HalfCheetah-v5", "--minari", "test/hopper/random-v0", "--out", out + "1"),
                   "Minari dataset test/hopper/random-v0: observations have 11 features, the task has 17")
    one_line_error(cli("demos", "--task", TASK, "--minari", "test/cartpole/random-v0", "--out", out + "2"),
                   "its action space is Discrete(2), the task's is Box")
    one_line_error(cli("demos", "--task", TASK, "--minari", "test/hopper/nan-v0", "--out", out + "3"),
                   "observations or actions contain NaN or infinity")
    one_line_error(cli("demos", "--task", TASK, "--minari", "test/hopper/expert-v0", "--out", out + "4"),
                   "no Minari dataset test/hopper/expert-v0 in the local store")
    one_line_error(cli("demos", "--task", TASK, "--minari", "not a dataset!", "--out", out + "5"),
                   "neither a folder nor a Minari dataset id")
    one_line_error(cli("demos", "--task", TASK, "--minari", str(tmp_path), "--out", out + "6"),
                   "is not a Minari dataset")
    one_line_error(cli("demos", "--task", TASK, "--minari", "test/hopper/random-v0", "--demos", "x.npz", "--out",
                       out + "7"), "--demos or --minari")
    assert not any((tmp_path / f"r{i}" / "demos" / "DONE").exists() for i in range(1, 8))


@needs_minari
def test_a_run_is_exported_as_minari_datasets(run, store, tmp_path):
    """lerp export RUN --minari: the demonstrations and noise rollouts as datasets Minari reads, eta per episode;
    read back, the same episodes."""
    where = tmp_path / "exported"
    res = cli("export", str(run), "--minari", "--out", str(where), "--dataset-prefix", "lerp/hop")
    assert res[0] == 0, res[2]
    r, _ = read_run(run)
    for split, trajs in (("demos", load_demos(r)), ("rollouts", load_rollouts(r)),
                         ("heldout", load_rollouts(r, "heldout"))):
        ds = minari.MinariDataset(where / f"lerp/hop/{split}-v0" / "data")
        assert ds.total_episodes == len(trajs) and ds.total_steps == sum(len(t) for t in trajs)
        assert ds.observation_space == task_spaces(TASK)[0] and ds.env_spec.id == TASK
        meta = list(ds.storage.get_episode_metadata(range(len(trajs))))
        np.testing.assert_array_equal([m["eta"] for m in meta], [t.eta for t in trajs])
        for t, ep in zip(trajs, ds.iterate_episodes(), strict=True):
            np.testing.assert_array_equal(ep.observations, t.obs)
            np.testing.assert_array_equal(ep.actions, t.acts)
            np.testing.assert_array_equal(ep.rewards, t.rews)
            assert ep.terminations[-1] == t.terminated and ep.truncations[-1] != t.terminated
            np.testing.assert_array_equal(ep.infos["eta"], np.full(len(t) + 1, t.eta))
        back = minari_io.load(str(where / f"lerp/hop/{split}-v0"), *task_spaces(TASK))
        np.testing.assert_array_equal([(len(b), b.eta, b.terminated, b.progress) for b in back],
                                      [(len(t), t.eta, t.terminated, t.progress) for t in trajs])  # NaN as NaN
    assert any(t.eta > 0 for t in load_rollouts(r))
    one_line_error(cli("export", str(run), "--minari", "--out", str(where), "--dataset-prefix", "lerp/hop"),
                   "a Minari dataset lerp/hop/demos-v0 exists")
    assert cli("export", str(run), "--minari", "--out", str(where), "--dataset-prefix", "lerp/hop",
               "--overwrite")[0] == 0
    # into the local store by default, named after the run
    assert cli("export", str(run), "--minari")[0] == 0
    assert (store / "lerp" / TASK / "hop" / "demos-v0" / "data" / "metadata.json").is_file()
    one_line_error(cli("export", str(tmp_path), "--minari"), "is not a lerp run folder")
    one_line_error(cli("export", str(run)), "--minari")


# ---- the policy as an SB3 policy ------------------------------------------------------------------

def test_the_learner_loads_as_an_sb3_policy_with_the_eval_stages_returns(run):
    """load_sb3_policy: an SB3 ActorCriticPolicy taking raw observations (VecNormalize's statistics inside) whose
    deterministic actions replay the eval stage's deterministic episodes to the same returns, and which SB3's PPO
    builds and trains on."""
    from stable_baselines3 import PPO
    from stable_baselines3.common.policies import ActorCriticPolicy

    policy = lerp.load_sb3_policy(run)
    assert isinstance(policy, ActorCriticPolicy) and not policy.training
    saved = PPOPolicy.load(run / "rl")
    np.testing.assert_array_equal(policy.obs_mean.numpy(), saved.obs_mean)
    obs = np.random.default_rng(0).normal(size=(9, 11)) * 3  # float64, as the environment gives them
    np.testing.assert_array_equal(policy.predict(obs, deterministic=True)[0], saved.act(obs, None))

    class AsLerpPolicy:
        def act(self, o, rng):
            return policy.predict(o, deterministic=True)[0]

    evaluation = json.loads((run / "eval" / "eval.json").read_text())
    key = "rl" if evaluation["policy_mode"] == "deterministic" else "rl_deterministic"
    trajs = collect(TASK, AsLerpPolicy(), evaluation["episodes"], stage_seed(0, "eval"), evaluation["max_steps"])
    assert [t.ret for t in trajs] == evaluation[key]["returns"]

    env = make_env(TASK)
    model = PPO(type(policy), env, policy_kwargs=policy.policy_kwargs, n_steps=64, batch_size=32, n_epochs=1,
                seed=0, device="cpu")
    model.policy.load_state_dict(policy.state_dict())
    np.testing.assert_array_equal(model.predict(obs, deterministic=True)[0], saved.act(obs, None))
    model.learn(64)
    assert not np.array_equal(model.predict(obs, deterministic=True)[0], saved.act(obs, None))


def test_policies_that_are_not_ppo_are_refused(run, tmp_path):
    with pytest.raises(LerpError, match="neither a run folder nor a policy folder"):
        lerp.load_sb3_policy(tmp_path)
    with pytest.raises(LerpError, match="describes a 'bc', not a 'ppo'"):
        lerp.load_sb3_policy(run / "bc")
    bc = tmp_path / "bc-run"
    run_all(bc, resolve(TASK, "smoke", 0, method="bc"), reuse=run)
    with pytest.raises(LerpError, match="method bc's policy is BC"):
        lerp.load_sb3_policy(bc)
