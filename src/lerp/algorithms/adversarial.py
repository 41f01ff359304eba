"""Adversarial imitation: GAIL (Ho and Ermon 2016), AIRL (Fu, Luo and Levine 2018) and deep sample-based
ME-IRL (Ziebart et al. 2008, as guided cost learning estimates it: Finn, Levine and Abbeel 2016), one trainer
and one :class:`Discriminator` type with a subclass for each (:class:`GAILDiscriminator`,
:class:`AIRLDiscriminator`, :class:`MaxEntDiscriminator`), as the ``imitation`` library has one adversarial
trainer base with GAIL and AIRL subclasses.

A discriminator tells the demonstrations' transitions (s_t, a_t, s_{t+1}) from the policy's. PPO trains
the policy on a reward made from the discriminator's logit; after every PPO rollout the discriminator
takes ``updates`` Adam steps on that rollout's transitions (label 0) and as many demonstration
transitions (label 1), binary cross-entropy:

    GAIL:  logit = f(s_{t+1}[, a_t])                        reward = -log(1 - D) = softplus(logit)
    AIRL:  logit = f(s_t, a_t, s_{t+1}) - log pi(a_t|s_t),  f = g(s_{t+1}) + gamma h(s_{t+1}) - h(s_t)
                                                             reward = softplus(logit), or f

ME-IRL's reward r = f(s_{t+1}[, a_t]) is the learner's reward as it is; its update after each rollout
descends the maximum-entropy negative log-likelihood with the partition function estimated by
importance sampling from the transitions of the policy that collected them and the demonstrations,
each weighted by 1 / pi(a|s) of that policy (the per-transition form, as DI-engine's
``guided_cost_reward_model``; the log-weights are clipped to +-``clip`` around their median):

    L = -mean_demos r  +  log mean_j exp(r_j - log pi(a_j|s_j))  +  0.01 mean_j r_j^2

(the last term pins r's offset, which the likelihood leaves free).

with D = sigmoid(logit) the probability that a transition is the demonstrator's; at a real termination
h(s_{t+1}) = 0. AIRL's learner is rewarded, as GAIL's, with -log(1 - D) by default (never negative); the
``imitation`` library rewards it with f (``imitation/algorithms/adversarial/airl.py``), which makes it fall
at once on the tasks that end at a fall (see :class:`AdversarialReward`). f (GAIL) and g (AIRL) are a one-
member :class:`~lerp.rewards.model.RewardModel` with LERP's reward network, so the method's learned reward
is saved, loaded and analysed like LERP's (for AIRL g is the recovered, shaping-free reward; h only absorbs
shaping). As the reward changes while PPO learns, rewards are computed at each step by the current
discriminator (``AdversarialReward``, read by :class:`~lerp.rewards.vecenv.RewardVecEnv`), and VecNormalize
scales them as it does any reward.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback
from torch import nn
from torch.nn import functional as F

from lerp.algorithms import snapshot
from lerp.data.trajectories import Trajectory
from lerp.data.transitions import IndexedTransitions, Transitions, states
from lerp.envs.base import action_dim, action_features, is_discrete, pays_control_cost
from lerp.nets import body_for, is_image, mlp
from lerp.rewards.model import RewardModel

LOG_WEIGHT_CLIP = 10.0
"""ME-IRL's importance log-weights are clipped to this distance from their median."""
OUTPUT_L2 = 1e-2
"""ME-IRL's likelihood does not change when a constant is added to r, yet on the tasks that end at a fall
that constant decides whether staying alive pays: this penalty on the mean squared reward of the samples
keeps it near 0."""


class Discriminator(nn.Module):
    """The logit of D: ``f`` (a one-member RewardModel on s_{t+1}[, a_t]) and, for AIRL, the shaping
    potential ``h`` on s_t (an MLP of the same hidden sizes on standardised states). A subclass is one kind
    (:class:`GAILDiscriminator`, :class:`AIRLDiscriminator`, :class:`MaxEntDiscriminator`): its logit, its
    update step and the reward its learner gets; this base is GAIL's in each."""

    kind: ClassVar[str]
    """The kind's name: the name of its method's stage."""
    output: ClassVar[str]
    """What the saved reward model's output is (its ``meta``)."""
    against: ClassVar[str]
    """What the learner is trained against, for the stage's help."""
    needs_log_pi: ClassVar[bool] = False
    """Whether an update needs the policy's log pi(a|s) of both sides."""

    def __init__(self, obs_dim: int | Sequence[int], act_dim: int, hidden: Sequence[int], use_actions: bool,
                 gamma: float, in_mean: np.ndarray | None, in_std: np.ndarray | None,
                 discrete_actions: bool = False, frame_mask: Sequence[Sequence[int]] = ()) -> None:
        super().__init__()
        self.gamma = gamma
        self.use_actions = use_actions
        if not isinstance(obs_dim, int | np.integer):  # image stacks: the reward model's CNN, scaled and masked
            self.reward = RewardModel(tuple(obs_dim), act_dim, hidden, 1, use_actions,
                                      discrete_actions=discrete_actions, frame_mask=frame_mask)
            self.potential = self.make_potential(gym.spaces.Box(0, 255, tuple(obs_dim), np.uint8), hidden)
            return
        assert in_mean is not None and in_std is not None
        n_in = obs_dim + (act_dim if use_actions else 0)
        mean = np.zeros(n_in, np.float32)
        std = np.ones(n_in, np.float32)
        mean[:obs_dim], std[:obs_dim] = in_mean, in_std
        self.reward = RewardModel(obs_dim, act_dim, hidden, 1, use_actions, mean, std,
                                  discrete_actions=discrete_actions)
        self.obs_mean = torch.as_tensor(in_mean, dtype=torch.float32)
        self.obs_std = torch.as_tensor(in_std, dtype=torch.float32)
        self.potential = self.make_potential(int(obs_dim), hidden)

    def make_potential(self, obs: int | gym.spaces.Box, hidden: Sequence[int]) -> nn.Module | None:
        """The shaping potential h on ``obs`` (a state size, or the space of image stacks); None: no shaping."""
        return None

    def f(self, tr: Transitions) -> torch.Tensor:
        """f of each transition [N]: GAIL's logit, AIRL's reward-plus-shaping term."""
        nxt = torch.as_tensor(tr.next_obs)
        x = torch.cat([nxt, torch.as_tensor(tr.acts)], dim=1) if self.use_actions else nxt
        out = self.reward.member_forward(x, 0)
        if self.potential is not None:
            done = torch.as_tensor(tr.dones, dtype=torch.float32)
            out = out + self.gamma * (1.0 - done) * self.h(tr.next_obs) - self.h(tr.obs)
        return out

    def h(self, states: np.ndarray) -> torch.Tensor:
        """AIRL's shaping potential of raw states [N, D] (or image stacks) -> [N]."""
        assert self.potential is not None
        if self.reward.is_image:
            return self.potential(self.reward.scaled_images(torch.as_tensor(states))).squeeze(-1)
        return self.potential((torch.as_tensor(states) - self.obs_mean) / self.obs_std).squeeze(-1)

    def logit(self, tr: Transitions, log_pi: torch.Tensor | None) -> torch.Tensor:
        """The logit of D [N]; AIRL needs the policy's log pi(a_t|s_t)."""
        return self.f(tr)

    def learner_reward(self, tr: Transitions, log_pi: Callable[[], torch.Tensor], airl_reward: str) -> torch.Tensor:
        """The learner's reward of each transition [N] (:class:`AdversarialReward`): -log(1 - D) here;
        ``log_pi`` gives the learner's log pi(a_t|s_t) where the kind needs it."""
        return F.softplus(self.logit(tr, None))

    def step(self, opt: torch.optim.Optimizer, gen: Transitions, demos: Transitions,
             log_pi: tuple[torch.Tensor, torch.Tensor] | None, precision: str = "float32"
             ) -> tuple[float, float, float]:
        """One update on the policy's transitions and the demonstrations: :func:`discriminator_step` here."""
        return discriminator_step(self, opt, gen, demos, log_pi, precision)


class GAILDiscriminator(Discriminator):
    """GAIL's discriminator: logit f(s_{t+1}[, a_t]), the learner rewarded with -log(1 - D)."""

    kind = "gail"
    output = "discriminator logit"
    against = "a discriminator of the demonstrations"


class AIRLDiscriminator(Discriminator):
    """AIRL's discriminator: logit f(s_t, a_t, s_{t+1}) - log pi(a_t|s_t), f = g(s_{t+1}) + gamma h(s_{t+1})
    - h(s_t); the learner rewarded with -log(1 - D) (``airl_reward="softplus"``) or with f."""

    kind = "airl"
    output = "AIRL g (unshaped)"
    against = "a discriminator of the demonstrations"
    needs_log_pi = True

    def make_potential(self, obs: int | gym.spaces.Box, hidden: Sequence[int]) -> nn.Module:
        if isinstance(obs, int):
            return mlp(obs, hidden, 1)
        return body_for(obs, 0, hidden, 1, cnn="drex")

    def logit(self, tr: Transitions, log_pi: torch.Tensor | None) -> torch.Tensor:
        assert log_pi is not None, "AIRL's discriminator needs log pi(a|s)"
        return self.f(tr) - log_pi

    def learner_reward(self, tr: Transitions, log_pi: Callable[[], torch.Tensor], airl_reward: str) -> torch.Tensor:
        if airl_reward == "softplus":
            return F.softplus(self.logit(tr, log_pi()))
        return self.f(tr)


class MaxEntDiscriminator(Discriminator):
    """Deep sample-based ME-IRL's reward r = f(s_{t+1}[, a_t]) in the discriminator's place: the learner is
    rewarded with r itself, and an update is :func:`maxent_step`."""

    kind = "me-irl"
    output = "ME-IRL reward"
    against = "a reward trained by max-entropy IRL"
    needs_log_pi = True

    def learner_reward(self, tr: Transitions, log_pi: Callable[[], torch.Tensor], airl_reward: str) -> torch.Tensor:
        return self.f(tr)

    def step(self, opt: torch.optim.Optimizer, gen: Transitions, demos: Transitions,
             log_pi: tuple[torch.Tensor, torch.Tensor] | None, precision: str = "float32"
             ) -> tuple[float, float, float]:
        return maxent_step(self, opt, gen, demos, log_pi, precision)


@dataclass
class AdversarialReward:
    """The reward of a step from the current discriminator, minus the task's known control penalty (the
    same penalty every method's learner pays here):

    * GAIL, and AIRL with ``airl_reward="softplus"`` (the default): -log(1 - D) = softplus(logit), never
      negative. For AIRL the logit needs log pi(a|s), from ``log_prob`` (set when PPO starts).
    * AIRL with ``airl_reward="f"``: f itself, as the ``imitation`` library rewards its AIRL learner. On the
      tasks that end at a fall f is mostly negative for the learner's states, and the learner falls at once
      (Hopper-v5 seed 0, 200k steps: episodes of 7 steps, return 5), though g ranks the held-out rollouts
      well (Pearson 0.96); imitation's AIRL benchmarks avoid this with fixed-horizon environments.
    * ME-IRL: r itself.
    """

    disc: Discriminator
    act_space: Any
    ctrl_cost: float = 0.0
    airl_reward: str = "softplus"
    log_prob: Any = None

    def __call__(self, obs: np.ndarray, acts: np.ndarray, next_obs: np.ndarray, dones: np.ndarray) -> np.ndarray:
        tr = Transitions(states(obs), action_features(self.act_space, acts).astype(np.float32), states(next_obs),
                         dones)

        def log_pi() -> torch.Tensor:
            assert self.log_prob is not None, "AIRL's softplus reward needs the learner's log pi(a|s)"
            return self.log_prob(obs, acts)

        with torch.no_grad():
            rew = self.disc.learner_reward(tr, log_pi, self.airl_reward)
        out = rew.numpy().astype(np.float64)
        if self.ctrl_cost and pays_control_cost(self.act_space):
            out = out - self.ctrl_cost * np.square(acts).sum(axis=1)
        return out


class DiscriminatorUpdates(BaseCallback):
    """After every PPO rollout: ``updates`` Adam steps of the discriminator on ``batch_size`` of the
    rollout's transitions against as many demonstration transitions (``demos``: each batch drawn with
    ``take``), in ``precision`` (float32, or bfloat16: the network's matmuls under torch autocast, as the learned
    reward's training on frames). Keeps a history of its loss and of its accuracy on each side (``history``). A
    learner's snapshot keeps it (:class:`~lerp.algorithms.snapshot.Kept`): the discriminator's weights, Adam's
    state, the batches' random stream and the history, so that an interrupted learner goes on against the
    discriminator it had."""

    kept_as = "discriminator"
    folder = None

    def __init__(self, disc: Discriminator, demos: Transitions | IndexedTransitions, act_space: Any, updates: int = 4,
                 batch_size: int = 1024, learning_rate: float = 1e-3, seed: int = 0,
                 reward: AdversarialReward | None = None, precision: str = "float32") -> None:
        super().__init__()
        if precision not in ("float32", "bfloat16"):
            raise ValueError(f"precision must be float32 or bfloat16 (resolved), got {precision!r}")
        self.disc, self.demos, self.act_space, self.reward = disc, demos, act_space, reward
        self.updates, self.batch_size, self.precision = updates, batch_size, precision
        self.rng = np.random.default_rng(seed)
        self.opt = torch.optim.Adam(disc.parameters(), lr=learning_rate)
        self.history: list[dict[str, float]] = []

    def state(self) -> dict[str, Any]:
        """What a snapshot keeps as JSON: the history, the batches' random stream, Adam's param groups."""
        return {"history": self.history, "rng": self.rng.bit_generator.state,
                "param_groups": self.opt.state_dict()["param_groups"]}

    def tensors(self) -> dict[str, torch.Tensor]:
        """The discriminator's weights (``disc.``) and Adam's state (``optim.``), CPU copies."""
        disc = {f"disc.{k}": v.detach().cpu().contiguous().clone() for k, v in self.disc.state_dict().items()}
        return {**disc, **snapshot.optimizer_tensors(self.opt)[0]}

    def restore(self, state: dict[str, Any], tensors: dict[str, torch.Tensor]) -> None:
        """Go on from a snapshot's :meth:`state` and :meth:`tensors`."""
        self.disc.load_state_dict({k[len("disc."):]: v for k, v in tensors.items() if k.startswith("disc.")})
        snapshot.load_optimizer(self.opt, tensors, state["param_groups"])
        self.rng.bit_generator.state = state["rng"]
        self.history = [dict(h) for h in state["history"]]

    def _log_prob(self, obs: np.ndarray, acts: np.ndarray) -> torch.Tensor:
        """log pi(a|s) of the learner on raw states (normalised as PPO sees them) and raw actions."""
        model: Any = self.model
        venv = model.get_env()
        x = torch.as_tensor(venv.normalize_obs(obs), dtype=torch.float32)
        a = torch.as_tensor(acts)
        if is_discrete(self.act_space):
            a = a.reshape(-1).long() - int(self.act_space.start)
        with torch.no_grad():
            _, log_prob, _ = model.policy.evaluate_actions(x, a)
        return log_prob

    def _on_training_start(self) -> None:
        self._wrapper().recorded.clear()
        if self.reward is not None:
            self.reward.log_prob = self._log_prob

    def _wrapper(self) -> Any:
        env: Any = self.model.get_env()
        while not hasattr(env, "recorded"):
            env = env.venv
        return env

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        wrapper = self._wrapper()
        gen = Transitions.concat(wrapper.recorded, self.act_space)
        wrapper.recorded.clear()
        for _ in range(self.updates):
            g = gen.take(self.rng.integers(len(gen), size=min(self.batch_size, len(gen))))
            d = self.demos.take(self.rng.integers(len(self.demos), size=min(self.batch_size, len(self.demos))))
            log_pi = None
            if self.disc.needs_log_pi:
                log_pi = (self._log_prob(g.obs, self._env_actions(g.acts)),
                          self._log_prob(d.obs, self._env_actions(d.acts)))
            loss, acc_gen, acc_demo = self.disc.step(self.opt, g, d, log_pi, self.precision)
        self.history.append({"timesteps": int(self.num_timesteps), "loss": loss, "acc_policy": acc_gen,
                             "acc_demos": acc_demo, "transitions": len(gen)})
        self.logger.record("disc/loss", loss)
        self.logger.record("disc/acc_policy", acc_gen)
        self.logger.record("disc/acc_demos", acc_demo)

    def _env_actions(self, feats: np.ndarray) -> np.ndarray:
        """Action features back to the env's actions (one-hot -> index for Discrete)."""
        if is_discrete(self.act_space):
            return feats.argmax(1) + int(self.act_space.start)
        return feats


def _autocast(precision: str) -> torch.autocast:
    """bfloat16 autocast on the CPU where ``precision`` says so (the weights, the loss and Adam stay float32)."""
    return torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bfloat16")


def discriminator_step(disc: Discriminator, opt: torch.optim.Optimizer, gen: Transitions, demos: Transitions,
                       log_pi: tuple[torch.Tensor, torch.Tensor] | None = None, precision: str = "float32"
                       ) -> tuple[float, float, float]:
    """One Adam step of the binary cross-entropy, demonstrations labelled 1 and the policy's transitions 0
    (AIRL: with the policy's log pi of each side), the network's forward in ``precision``; returns the loss and
    the accuracy on each side."""
    both = Transitions(np.concatenate([gen.obs, demos.obs]), np.concatenate([gen.acts, demos.acts]),
                       np.concatenate([gen.next_obs, demos.next_obs]), np.concatenate([gen.dones, demos.dones]))
    labels = torch.cat([torch.zeros(len(gen)), torch.ones(len(demos))])
    with _autocast(precision):
        logit = disc.logit(both, torch.cat(log_pi) if log_pi is not None else None)
    logit = logit.float()
    loss = F.binary_cross_entropy_with_logits(logit, labels)
    opt.zero_grad()
    loss.backward()
    opt.step()
    with torch.no_grad():
        acc_gen = float((logit[: len(gen)] < 0).float().mean())
        acc_demo = float((logit[len(gen):] > 0).float().mean())
    return float(loss.detach()), acc_gen, acc_demo


def maxent_step(disc: Discriminator, opt: torch.optim.Optimizer, gen: Transitions, demos: Transitions,
                log_pi: tuple[torch.Tensor, torch.Tensor] | None, precision: str = "float32"
                ) -> tuple[float, float, float]:
    """One Adam step of ME-IRL's importance-sampled negative log-likelihood (module docstring); the
    samples are the policy's transitions and the demonstrations, ``log_pi`` their log pi(a|s) under the
    policy that collected the former. Returns the loss and, as for the discriminators, the fraction of
    policy transitions rewarded below and of demonstrations above the median of all rewards."""
    assert log_pi is not None, "ME-IRL needs the sampling policy's log pi(a|s)"
    both = Transitions(np.concatenate([gen.obs, demos.obs]), np.concatenate([gen.acts, demos.acts]),
                       np.concatenate([gen.next_obs, demos.next_obs]), np.concatenate([gen.dones, demos.dones]))
    with _autocast(precision):
        r = disc.f(both)
    r = r.float()
    lq = torch.cat(log_pi)
    med = lq.median()
    lq = torch.clamp(lq, med - LOG_WEIGHT_CLIP, med + LOG_WEIGHT_CLIP)
    loss = -r[len(gen):].mean() + torch.logsumexp(r - lq, dim=0) - float(np.log(len(r))) + OUTPUT_L2 * (r ** 2).mean()
    opt.zero_grad()
    loss.backward()
    opt.step()
    with torch.no_grad():
        mid = r.median()
        acc_gen = float((r[: len(gen)] < mid).float().mean())
        acc_demo = float((r[len(gen):] > mid).float().mean())
    return float(loss.detach()), acc_gen, acc_demo


def make_discriminator(kind: type[Discriminator], demos: Sequence[Trajectory], obs_space: Any, act_space: Any,
                       hidden: Sequence[int], use_actions: bool, gamma: float,
                       frame_mask: Sequence[Sequence[int]] = ()) -> Discriminator:
    """A discriminator of the ``kind`` subclass whose inputs are standardised with the demonstrations' state
    statistics (image stacks: scaled to [0, 1], ``frame_mask`` rows zeroed, through the reward CNN)."""
    if is_image(obs_space):
        return kind(tuple(obs_space.shape), action_dim(act_space), hidden, use_actions, gamma,
                    None, None, discrete_actions=is_discrete(act_space), frame_mask=frame_mask)
    flat = np.concatenate([t.obs.reshape(len(t.obs), -1) for t in demos]).astype(np.float32)
    return kind(int(np.prod(obs_space.shape)), action_dim(act_space), hidden, use_actions, gamma,
                flat.mean(0), flat.std(0) + 1e-6, discrete_actions=is_discrete(act_space))
