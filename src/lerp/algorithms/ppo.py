"""PPO (Stable-Baselines3) on the ground truth (the demonstrator) and on a learned reward (the learner).

The environments are ``task envs -> RewardVecEnv (lerp.rewards.vecenv) -> VecNormalize``; the policy
class (MlpPolicy or CnnPolicy) is chosen from the observation space. :class:`Progress` shows a progress
bar and evaluates the policy on the ground truth for the learning curve; :class:`Checkpoints` saves and
evaluates the demonstrator's checkpoints and freezes it at a target return.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.vec_env import DummyVecEnv, VecEnv, VecNormalize
from torch.distributions import Distribution

from lerp.algorithms import snapshot
from lerp.algorithms.bc_anchor import BCAnchor
from lerp.config import PPOConfig
from lerp.data.rollouts import collect
from lerp.envs import family_of, make_batch, make_env
from lerp.envs.vecenv import BatchVecEnv
from lerp.errors import LerpError
from lerp.io import write_json
from lerp.nets import is_image, resolve_precision, sb3_policy_for
from lerp.policies import PPOPolicy, actor_head
from lerp.progress import progress
from lerp.rewards.model import RewardModel
from lerp.rewards.vecenv import RewardVecEnv


class InfoCopyVecEnv(DummyVecEnv):
    """SB3's DummyVecEnv, but the step's info dicts are copied shallowly instead of deep-copied.

    Gymnasium environments return a fresh info dict at every step, so a copy of each dict is enough to
    keep later wrappers from editing the buffered ones; ``deepcopy`` of eight MuJoCo info dicts costs about
    as much as the eight physics steps themselves (measured with cProfile here: 0.78 against 0.82 ms)."""

    def step_wait(self) -> Any:
        for i, env in enumerate(self.envs):
            obs, self.buf_rews[i], terminated, truncated, info = env.step(self.actions[i])
            self.buf_dones[i] = terminated or truncated
            info["TimeLimit.truncated"] = truncated and not terminated
            if self.buf_dones[i]:
                info["terminal_observation"] = obs
                obs, self.reset_infos[i] = env.reset()
            self.buf_infos[i] = info
            self._save_obs(i, obs)
        return (self._obs_from_buf(), np.copy(self.buf_rews), np.copy(self.buf_dones),
                [dict(info) for info in self.buf_infos])


def make_venv(task: str, cfg: PPOConfig, seed: int, model: RewardModel | None = None,
              reward_norm: str = "scale", ctrl_cost: float = 0.0, ensemble_penalty: float = 0.0,
              reward_fn: Any = None, record: bool = False, episodic_life: bool = False,
              clip_reward: bool = False) -> VecNormalize:
    """Task envs -> :class:`RewardVecEnv` -> VecNormalize. The task envs are a :class:`BatchVecEnv` where the
    task's family has a lean step for it (the same numbers, one call per step), else :class:`InfoCopyVecEnv`;
    with ``episodic_life``, each ends its episodes at a lost life (the family's ``episodic_life`` wrapper); with
    ``clip_reward``, PPO sees the sign of the true reward (:class:`RewardVecEnv`'s ``sign``)."""
    if episodic_life:
        wrap = family_of(task).episodic_life
        if wrap is None:
            raise LerpError(f"{task} has no lives to end an episode at")
        batch = make_batch(task, envs=[wrap(make_env(task)) for _ in range(cfg.n_envs)])
    else:
        batch = make_batch(task, n=cfg.n_envs)
    venv: DummyVecEnv = (BatchVecEnv(batch) if batch.lean is not None
                         else InfoCopyVecEnv([lambda env=env: env for env in batch.envs]))  # type: ignore[misc]
    venv.seed(seed)
    wrapped = RewardVecEnv(venv, model, reward_norm, ctrl_cost, ensemble_penalty, reward_fn=reward_fn, record=record,
                           sign=clip_reward)
    return VecNormalize(wrapped, norm_obs=cfg.norm_obs, norm_reward=cfg.norm_reward, gamma=cfg.gamma)


class AutocastPPO(PPO):
    """SB3's PPO whose gradient steps (``train``) run the policy's feature extractor (the Nature CNN) under
    bfloat16 autocast (the CPU's, or the CUDA device's where PPO runs on one) and hand its features on in float32:
    the heads, the action distribution, the losses and the optimiser stay float32, as do rollouts, advantages
    and evaluation.

    Autocast around all of ``train`` (heads and distribution included: log-probabilities, entropy and values
    rounded to bfloat16) killed the CNN on Pong: 51k steps in, the value's spread over 600 random-play frames was
    0.006 (float32: 0.24; this scope: 0.26), and PPO stayed at random play's score for 2M steps
    (``results/atari-budget/cnn-spread.md``)."""

    def train(self) -> None:
        with bfloat16_features(self.policy, self.device.type):
            super().train()


@contextmanager
def bfloat16_features(policy: Any, device_type: str) -> Iterator[None]:
    """Within it, ``policy.extract_features`` runs under bfloat16 autocast and returns float32 features; image frames
    are scaled to [0, 1] in bfloat16 (``benchmarks/ppo_precision.py``: with this, 3.06x float32's update)."""
    plain = policy.extract_features
    scaled = bool(policy.normalize_images) and is_image(policy.observation_space)

    def extract(obs: Any, features_extractor: Any = None) -> Any:
        with torch.autocast(device_type, dtype=torch.bfloat16):
            shared = (features_extractor if features_extractor is not None
                      else policy.features_extractor if policy.share_features_extractor else None)
            if scaled and shared is not None and isinstance(obs, torch.Tensor):
                # SB3's obs / 255 in float32 and autocast's cast to bfloat16 in one pass over the frames, the same
                # bits (pixel values are exact in bfloat16; the quotient rounded once either way)
                features = shared(obs.to(torch.bfloat16).div_(255.0))
            else:
                features = plain(obs, features_extractor)
        return features.float() if isinstance(features, torch.Tensor) else tuple(f.float() for f in features)

    policy.extract_features = extract
    try:
        yield
    finally:
        del policy.extract_features


def ppo_precision(precision: str, obs_space: Any, device: str | torch.device = "cpu") -> str:
    """What ``ppo.precision`` means for a policy on ``obs_space``: bfloat16 covers the CNN of image observations
    only (:class:`AutocastPPO`), so ``auto`` is float32 on vector observations and ``bfloat16`` is refused there."""
    if is_image(obs_space):
        return resolve_precision(precision, device)
    if precision == "bfloat16":
        raise LerpError("ppo.precision bfloat16 runs PPO's CNN in bfloat16; this task's observations are vectors "
                        "(no CNN): use float32 or auto")
    return "float32"


ADAM = {"eps": 1e-5, "foreach": True}
"""PPO's optimiser settings: SB3's (Adam with eps 1e-5), with torch's ``foreach`` implementation, which updates
all parameters in a few calls instead of about ten per parameter; on CPU torch otherwise picks the per-parameter
loop. The same weights bit for bit (``tests/test_env_batch.py``); results/benchmarks.md."""


def make_ppo(cfg: PPOConfig, venv: VecEnv, seed: int, tensorboard: Path | None,
             target_kl: float | None = None, device: str | torch.device = "cpu") -> PPO:
    """SB3's PPO with ``cfg``'s settings on ``device`` (:mod:`lerp.devices`); ``target_kl``: a rollout's epochs stop
    once an update's approx_kl passes 1.5 x it (none: every epoch)."""
    lr = cfg.learning_rate
    arch = list(cfg.net_arch)
    algo = AutocastPPO if ppo_precision(cfg.precision, venv.observation_space, device) == "bfloat16" else PPO
    return algo(sb3_policy_for(venv.observation_space), venv, learning_rate=lambda remaining: lr * remaining,
               n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs, gamma=cfg.gamma,
               gae_lambda=cfg.gae_lambda,
               clip_range=cfg.clip_range, ent_coef=cfg.ent_coef, target_kl=target_kl, seed=seed, device=device,
               verbose=0,
               policy_kwargs={"net_arch": {"pi": arch, "vf": arch}, "optimizer_kwargs": dict(ADAM)},
               tensorboard_log=str(tensorboard) if tensorboard else None)


def current_policy(model: Any, venv: VecNormalize, deterministic: bool) -> PPOPolicy:
    rms: Any = venv.obs_rms if venv.norm_obs else None  # VecNormalize has no obs_rms without norm_obs
    obs_mean = rms.mean.copy() if rms is not None else None
    obs_var = rms.var.copy() if rms is not None else None
    return PPOPolicy(model.policy, obs_mean, obs_var, venv.clip_obs, venv.epsilon,
                     tuple(model.policy.net_arch["pi"]) if isinstance(model.policy.net_arch, dict)
                     else tuple(model.policy.net_arch), deterministic)


class Progress(BaseCallback):
    """Progress bar (steps/s, true and learned return of recent training episodes) and ground-truth
    evaluations for the learning curve."""

    def __init__(self, total: int, task: str, desc: str, seed: int, eval_every: int = 0,
                 eval_episodes: int = 3, curve_path: Path | None = None, deterministic_eval: bool = True,
                 max_steps: int = 1000) -> None:
        super().__init__()
        self.total, self.task, self.desc, self.seed = total, task, desc, seed
        self.eval_every, self.eval_episodes, self.curve_path = eval_every, eval_episodes, curve_path
        self.deterministic_eval, self.max_steps = deterministic_eval, max_steps
        self.true_returns: deque[float] = deque(maxlen=20)
        self.learned_returns: deque[float] = deque(maxlen=20)
        self.x_progress: deque[float] = deque(maxlen=20)
        self.curve: list[dict[str, float]] = []
        self._next_eval = eval_every
        self.resumed = False

    def state(self) -> dict[str, Any]:
        """What a snapshot keeps of this callback (:mod:`lerp.algorithms.snapshot`)."""
        return {"curve": self.curve, "true_returns": list(self.true_returns),
                "learned_returns": list(self.learned_returns), "x_progress": list(self.x_progress),
                "next_eval": self._next_eval}

    def restore(self, state: dict[str, Any]) -> None:
        """Go on from a snapshot's :meth:`state`: its curve is kept, not evaluated again."""
        self.curve = list(state["curve"])
        self.true_returns.extend(state["true_returns"])
        self.learned_returns.extend(state["learned_returns"])
        self.x_progress.extend(state["x_progress"])
        self._next_eval = int(state["next_eval"])
        self.resumed = True
        if self.curve_path is not None:
            write_json(self.curve_path, self.curve)

    def _on_training_start(self) -> None:
        self.bar = progress(self.total, self.desc, initial=self.num_timesteps)  # where a resumed run starts
        self._last = self.num_timesteps
        if self.eval_every and not self.resumed:
            self.evaluate()

    def evaluate(self) -> None:
        venv = self.model.get_env()
        assert isinstance(venv, VecNormalize)
        policy = current_policy(self.model, venv, self.deterministic_eval)
        trajs = collect(self.task, policy, self.eval_episodes, seed=self.seed + 999_000 + len(self.curve),
                        max_steps=self.max_steps)
        rets = [t.ret for t in trajs]
        self.curve.append({"timesteps": int(self.num_timesteps), "mean_return": float(np.mean(rets)),
                           "std_return": float(np.std(rets)),
                           "mean_length": float(np.mean([len(t) for t in trajs])),
                           "mean_progress": float(np.mean([t.progress for t in trajs])),
                           "train_true_return": float(np.mean(self.true_returns)) if self.true_returns
                           else float("nan")})
        self.logger.record("eval/true_return", float(np.mean(rets)))
        if self.curve_path is not None:
            write_json(self.curve_path, self.curve)

    def _on_step(self) -> bool:
        ended = False
        for info in self.locals.get("infos", []):
            ep = info.get("episode")
            if ep is not None:
                self.true_returns.append(ep.get("true_r", ep["r"]))
                self.learned_returns.append(ep["r"])
                self.x_progress.append(ep.get("progress", np.nan))
                ended = True
        if ended:
            self.logger.record("rollout/true_return", float(np.mean(self.true_returns)))
        self.bar.update(self.num_timesteps - self._last)
        self._last = self.num_timesteps
        if self.eval_every and self.num_timesteps >= self._next_eval:
            self._next_eval += self.eval_every
            self.evaluate()
            ended = True
        if ended and self.true_returns:  # the bar's numbers change only when an episode ends
            post = {"true_ret": f"{np.mean(self.true_returns):.0f}", "progress": f"{np.nanmean(self.x_progress):.1f}"}
            if self.learned_returns and self.learned_returns[-1] != self.true_returns[-1]:
                post["learned_ret"] = f"{np.mean(self.learned_returns):.1f}"
            if self.curve:
                post["eval"] = f"{self.curve[-1]['mean_return']:.0f}"
            self.bar.set_postfix(post, refresh=False)
        return True

    def _on_training_end(self) -> None:
        if self.eval_every and (not self.curve or self.curve[-1]["timesteps"] < self.num_timesteps):
            self.evaluate()
        self.bar.close()


class Checkpoints(BaseCallback):
    """The demonstrator's checkpoints: every ``every`` steps the policy is saved and evaluated on the
    ground truth (``episodes`` episodes of at most ``max_steps_per_episode`` steps). The demonstrator is
    frozen at the first checkpoint whose mean return reaches ``target`` (or at ``max_steps``); with
    ``confirm_episodes``, a checkpoint that reaches it is scored over that many more episodes (other starts) and
    freezes only if its mean over all of them still does, so that one lucky sample does not freeze a policy
    that plays worse. Training then goes on for ``unseen_steps`` to make the better 'unseen' agents. A snapshot
    keeps its :meth:`state` and its folder's files (:class:`lerp.algorithms.snapshot.Kept`); :meth:`restore` goes
    on from them."""

    kept_as = "checkpoints"

    def __init__(self, folder: Path, task: str, seed: int, every: int, max_steps: int, unseen_steps: int,
                 target: float | None, deterministic: bool, net_arch: tuple[int, ...], episodes: int = 3,
                 max_steps_per_episode: int = 1000, confirm_episodes: int = 0) -> None:
        super().__init__()
        self.confirm_episodes = confirm_episodes
        self.folder, self.task, self.seed, self.every = folder, task, seed, every
        self.max_steps, self.unseen_steps, self.target = max_steps, unseen_steps, target
        self.deterministic, self.net_arch, self.episodes = deterministic, net_arch, episodes
        self.max_steps_per_episode = max_steps_per_episode
        self.saved: list[dict[str, Any]] = []
        self.frozen_at: int | None = None
        self._next = every

    @property
    def reached_target(self) -> bool:
        """Whether the checkpoint it froze at reached the target return (not: frozen at ``max_steps``), confirmed
        where the confirmation is on."""
        frozen = next((c for c in self.saved if c["timesteps"] == self.frozen_at), None)
        return frozen is not None and self.target is not None and self._reaches(frozen)

    def _reaches(self, c: dict[str, Any]) -> bool:
        assert self.target is not None
        return bool(c["eval_return"] >= self.target and c.get("confirmed_return", c["eval_return"]) >= self.target)

    def state(self) -> dict[str, Any]:
        """What a snapshot keeps of this callback (:mod:`lerp.algorithms.snapshot`; the files of :attr:`saved`
        are kept with it): the checkpoints so far with their evaluations, where it froze, the next one's step."""
        return {"saved": self.saved, "frozen_at": self.frozen_at, "reached_target": self.reached_target,
                "next": self._next}

    def tensors(self) -> dict[str, torch.Tensor]:
        """None: what it keeps is its files and :meth:`state`."""
        return {}

    def restore(self, state: dict[str, Any], tensors: dict[str, torch.Tensor] | None = None) -> None:
        """Go on from a snapshot's :meth:`state` (its files put back in :attr:`folder`): the checkpoints saved are
        kept, not saved or evaluated again, and so is the one it froze at."""
        saved = [dict(c) for c in state["saved"]]
        missing = [c["checkpoint"] for c in saved if not (self.folder / Path(c["checkpoint"]).name).is_dir()]
        if missing:
            raise LerpError(f"the snapshot's checkpoints {', '.join(missing)} are not in it; delete the snapshot to "
                            "start the stage afresh")
        self.saved = saved
        self.frozen_at = None if state["frozen_at"] is None else int(state["frozen_at"])
        self._next = int(state["next"])

    def _on_step(self) -> bool:
        if self.num_timesteps < self._next and not (self.frozen_at is None and self.num_timesteps >= self.max_steps):
            return True
        self._next += self.every
        return self._save()

    def _on_training_end(self) -> None:
        if not self.saved or self.saved[-1]["timesteps"] < self.num_timesteps:
            self._save()

    def _save(self) -> bool:
        venv = self.model.get_env()
        assert isinstance(venv, VecNormalize)
        step = int(self.num_timesteps)
        name = f"step_{step:09d}"
        PPOPolicy.save_from(self.folder / name, self.model, venv, self.net_arch, {"timesteps": step})
        policy = current_policy(self.model, venv, self.deterministic)
        trajs = collect(self.task, policy, self.episodes, seed=self.seed + 555_000,
                        max_steps=self.max_steps_per_episode)
        ret = float(np.mean([t.ret for t in trajs]))
        entry: dict[str, Any] = {"checkpoint": f"checkpoints/{name}", "timesteps": step, "eval_return": ret,
                                 "eval_progress": float(np.mean([t.progress for t in trajs]))}
        if self.frozen_at is None and self.target is not None and ret >= self.target and self.confirm_episodes:
            more = collect(self.task, policy, self.confirm_episodes, seed=self.seed + 777_000,
                           max_steps=self.max_steps_per_episode)
            entry["confirm_return"] = float(np.mean([t.ret for t in more]))
            entry["confirmed_return"] = float(np.mean([t.ret for t in [*trajs, *more]]))  # over every episode
        self.saved.append(entry)
        if self.frozen_at is None and ((self.target is not None and self._reaches(entry)) or step >= self.max_steps):
            self.frozen_at = step
        return not (self.frozen_at is not None and step >= self.frozen_at + self.unseen_steps)


@contextmanager
def no_distribution_checks() -> Iterator[None]:
    """Turn off torch.distributions' argument validation while PPO runs, and restore it afterwards.

    SB3 builds a new Normal/Categorical for every forward pass, and validating its arguments (finite
    means, positive scales) costs a large share of a small policy's step; the numbers computed are the
    same either way (``test_distribution_checks_do_not_change_ppo``)."""
    before = Distribution._validate_args
    Distribution.set_default_validate_args(False)
    try:
        yield
    finally:
        Distribution.set_default_validate_args(before)


@dataclass(frozen=True)
class ActorInit:
    """Start PPO's actor from a given policy: its mean action regressed (MSE) on ``actions`` at ``states``
    (raw observations; VecNormalize's observation statistics are started from them, as if PPO had seen
    them), its log std set to ``log_std``. The critic keeps PPO's initialisation; with ``critic_warmup`` the actor
    is held for PPO's first that many rollouts while the critic learns its values (:class:`HoldActor`); with
    ``anchor`` > 0 every PPO gradient step also pulls the actor toward the cloned one, with a weight that decays to
    zero over ``anchor_steps`` steps (:class:`~lerp.algorithms.bc_anchor.BCAnchor`)."""

    states: np.ndarray
    actions: np.ndarray
    log_std: float = -1.0
    updates: int = 2000
    batch_size: int = 256
    learning_rate: float = 1e-3
    critic_warmup: int = 0
    anchor: float = 0.0
    anchor_steps: int = 0

    def apply(self, ppo: PPO, venv: VecNormalize, seed: int) -> float:
        """Fit the actor; returns the final mean squared error on all ``states``."""
        policy: Any = ppo.policy
        x_np = self.states
        if venv.norm_obs:
            rms: Any = venv.obs_rms
            rms.mean, rms.var = self.states.mean(0).astype(np.float64), self.states.var(0).astype(np.float64)
            rms.count = float(len(self.states))
            x_np = np.asarray(venv.normalize_obs(self.states))
        x = torch.as_tensor(x_np, dtype=torch.float32, device=policy.device)
        y = torch.as_tensor(self.actions, dtype=torch.float32, device=policy.device)
        params = [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters()]
        opt = torch.optim.Adam(params, lr=self.learning_rate)
        rng = np.random.default_rng(seed)
        for _ in range(self.updates):
            idx = torch.as_tensor(rng.integers(0, len(x), size=self.batch_size), device=x.device)
            loss = torch.nn.functional.mse_loss(actor_head(policy, x[idx]), y[idx])
            opt.zero_grad()
            loss.backward()
            opt.step()
        with torch.no_grad():
            policy.log_std.fill_(self.log_std)
            return float(torch.nn.functional.mse_loss(actor_head(policy, x), y))


def actor_parameters(policy: Any) -> list[torch.nn.Parameter]:
    """The actor's parameters of an SB3 ``ActorCriticPolicy`` with separate networks: its hidden layers, its mean
    head and its log std (the critic's are the rest)."""
    return [*policy.mlp_extractor.policy_net.parameters(), *policy.action_net.parameters(), policy.log_std]


class HoldActor(BaseCallback):
    """A critic warm-up: the actor's parameters take no gradient in PPO's first ``rollouts`` updates, so that the
    first advantages, read from a critic that starts random, cannot move a cloned actor; the critic learns from the
    start. Decided from the step count alone, so a run resumed from a snapshot holds or frees the actor as an
    uninterrupted one does. Adam skips a parameter without a gradient, so a held actor is exactly unchanged."""

    def __init__(self, rollouts: int) -> None:
        super().__init__()
        self.rollouts = rollouts

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        model: Any = self.model
        hold = self.num_timesteps <= self.rollouts * model.n_steps * model.n_envs
        for p in actor_parameters(model.policy):
            p.requires_grad_(not hold)


def train_ppo(task: str, cfg: PPOConfig, steps: int, seed: int, out: Path, *, threads: int = 1,
              model: RewardModel | None = None, reward_norm: str = "scale", ctrl_cost: float = 0.0,
              ensemble_penalty: float = 0.0, eval_every: int = 0, eval_episodes: int = 3, desc: str = "ppo",
              deterministic_eval: bool = True, extra_callbacks: list[BaseCallback] | None = None,
              max_steps: int = 1000, reward_fn: Any = None, record: bool = False, init: ActorInit | None = None,
              snapshots: Snapshotting | None = None, target_kl: float | None = None,
              device: str | torch.device = "cpu", episodic_life: bool = False,
              clip_reward: bool = False) -> tuple[PPO, VecNormalize, Progress]:
    """Train PPO for ``steps`` steps on the true reward (``model=None``), on ``model``'s reward, or on
    ``reward_fn``'s (see :class:`~lerp.rewards.vecenv.RewardVecEnv`; ``record`` keeps the raw transitions),
    from PPO's own initialisation or from ``init``'s actor; with ``snapshots``, saving snapshots as it goes and
    going on from a matching one (:mod:`lerp.algorithms.snapshot`; the resumes are in ``out/resumed.json``), the
    state, tensors and files of the callbacks among ``extra_callbacks`` that a snapshot keeps
    (:class:`~lerp.algorithms.snapshot.Kept`: :class:`Checkpoints`, a discriminator's updates, a fixed network) kept
    in them and put back from them.
    The policy trains on ``device`` (SB3's ``device``); the environments, a learned reward and the saved
    policies (checkpoints, snapshots: moved to the CPU first) stay on the CPU. ``episodic_life``: the training
    episodes end at a lost life; ``clip_reward``: PPO trains on the true reward's sign (:func:`make_venv`)."""
    torch.set_num_threads(threads)
    venv = make_venv(task, cfg, seed, model, reward_norm, ctrl_cost, ensemble_penalty, reward_fn, record,
                     episodic_life=episodic_life, clip_reward=clip_reward)
    ppo = make_ppo(cfg, venv, seed, out / "tensorboard", target_kl, device)
    cb = Progress(steps, task, desc, seed, eval_every, eval_episodes, out / "curve.json" if eval_every else None,
                  deterministic_eval, max_steps)
    callbacks: list[BaseCallback] = [cb, *(extra_callbacks or [])]
    if init is not None:  # what the learner starts from, beside its curve (and under a snapshot's weights)
        write_json(out / "init.json", {"from": "actor regressed on given actions", "states": len(init.states),
                                       "mse": init.apply(ppo, venv, seed), "log_std": init.log_std,
                                       **({"critic_warmup": init.critic_warmup} if init.critic_warmup else {}),
                                       **({"anchor": init.anchor, "anchor_steps": init.anchor_steps}
                                          if init.anchor else {})})
        if init.critic_warmup:
            callbacks.append(HoldActor(init.critic_warmup))
        if init.anchor:
            BCAnchor(ppo, venv, init.anchor, init.anchor_steps, seed).attach()
    kept: dict[str, snapshot.Kept] = {c.kept_as: c for c in extra_callbacks or [] if snapshot.is_kept(c)}
    found = (snapshot.find(snapshots.folder, snapshots.fingerprint, snapshots.inputs, kept)
             if snapshots is not None else None)
    if snapshots is not None and found is None:
        snapshot.discard(snapshots.folder)  # one of another stage, inputs or damaged: not left to look resumable
    resumes: list[dict[str, Any]] = []
    digests: dict[str, str] = {}
    seconds_before = 0.0
    if found is not None:
        state = snapshot.load(found, ppo, venv)
        cb.restore(state["progress"])
        for name, callback in kept.items():  # the checkpoints saved before it, a discriminator's state, as they were
            if callback.folder is not None:
                snapshot.put_back(found / name, callback.folder)
            callback.restore(state["kept"][name], snapshot.kept_tensors(found, name))
        digests = snapshot.kept_digests(state)
        changed = snapshot.stack_change(state)
        seconds_before = float(state.get("seconds", 0.0))  # none in a snapshot from before they were recorded
        resumes = [*state["resumed"], {"from_timesteps": int(state["timesteps"]),
                                       **({"seconds_before": state["seconds"]} if "seconds" in state else {}),
                                       **({"stack_changed": changed} if changed else {})}]
        ppo.set_random_seed(seed + 7919 * len(resumes))  # fresh streams and new episodes from the snapshot on
        write_json(out / "resumed.json", resumes)
        # SB3 logs a run that goes on (reset_num_timesteps=False) in the last ``ppo_N`` it finds, a fresh one in the
        # next: with ``ppo_1`` there, the stage's log folder is named as an uninterrupted run's
        (out / "tensorboard" / "ppo_1").mkdir(parents=True, exist_ok=True)
    if snapshots is not None:
        callbacks.append(snapshot.Snapshots(snapshots.folder, snapshots.every, snapshots.fingerprint, cb,
                                            resumes, snapshots.inputs, kept, digests, snapshots.record,
                                            seconds_before))
    with no_distribution_checks():
        ppo.learn(steps - ppo.num_timesteps, callback=CallbackList(callbacks), tb_log_name="ppo",
                  reset_num_timesteps=found is None)
    return ppo, venv, cb


@dataclass(frozen=True)
class Snapshotting:
    """Where :func:`train_ppo` keeps its snapshots, how often, the fingerprint of the stage they belong to and
    what its inputs hold (:meth:`lerp.pipeline.runs.RunFolder.contents`, by stage): a snapshot is resumed only on
    both the same. ``record``: the stage's config record, kept in the snapshot to say what differs later."""

    folder: Path
    every: int
    fingerprint: str
    inputs: dict[str, str] = field(default_factory=dict)
    record: dict[str, Any] = field(default_factory=dict)
