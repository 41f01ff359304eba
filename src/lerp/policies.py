"""Policies that act on batches of observations: BC, a saved PPO agent, random, and eq. (10)'s noise.

Every policy maps ``obs`` [N, ...] to actions [N, ...] of the task's action space (a Box: float32 inside
the bounds; a Discrete space: int64 indices) and draws any randomness from an explicit
:class:`numpy.random.Generator`, so rollouts are reproducible from a seed.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Protocol, cast

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from lerp.envs.base import is_discrete, space_from_json, space_to_json, uniform_actions
from lerp.errors import LerpError
from lerp.nets import body_for, load_module, save_module


class Policy(Protocol):
    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray: ...


class RowPolicy(Policy, Protocol):
    """A policy that acts row by row (:func:`acts_by_row`)."""

    def draws(self, n: int, rng: np.random.Generator) -> np.ndarray | None: ...

    def act_given(self, obs: np.ndarray, draws: np.ndarray | None) -> np.ndarray: ...


def acts_by_row(policy: Policy) -> bool:
    """Whether the policy acts row by row: it says so with a true ``acts_by_row`` attribute, and then has
    ``draws(n, rng)`` (the random numbers ``act`` would take from the generator for ``n`` rows, or ``None``) and
    ``act_given(obs, draws)`` (``act`` on those numbers), and gives each row, bit for bit, the action it would
    give that row alone whatever else is in the batch. Then :func:`noisy_act` may ask it for some rows only. A
    policy that does not say is taken not to: a float32 matmul's last bit depends on the batch size here (BC's
    MLP and CNN both), and one bit is a different MuJoCo episode."""
    return bool(getattr(policy, "acts_by_row", False))


class RandomPolicy:
    """Uniform actions over the action space: the paper's 'Random' row and U in eq. (10)."""

    def __init__(self, space: gym.Space[Any]) -> None:
        self.space = space

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return uniform_actions(self.space, len(obs), rng)


def inject_noise(actions: np.ndarray, etas: np.ndarray, space: gym.Space[Any],
                 rng: np.random.Generator, held: HeldNoise | None = None,
                 episodes: np.ndarray | None = None) -> np.ndarray:
    """Eq. (10), pi_eta(a|s) = eta U(a) + (1 - eta) pi_0(a|s): each row's action is replaced with
    probability ``etas[row]`` by a uniform one (epsilon-greedy with epsilon = eta). The one implementation
    of noise injection (:func:`_toss`); :func:`lerp.data.rollouts.collect` applies it at every step through
    :func:`noisy_act`. With ``held`` (and ``episodes``, the episode each row belongs to) each uniform action is held
    for several steps instead (:class:`HeldNoise`)."""
    noisy, uniform = _toss(etas, len(actions), space, rng) if held is None else held.toss(episodes, etas, space, rng)
    if uniform is None:
        return actions
    out = actions.copy()
    out[noisy] = uniform
    return out


def _check_etas(etas: np.ndarray, n: int) -> np.ndarray:
    etas = np.broadcast_to(np.asarray(etas, dtype=np.float64), (n,))
    if np.isnan(etas).any() or (etas < 0).any() or (etas > 1).any():
        raise LerpError("noise levels eta must lie in [0, 1]")
    return etas


def _toss(etas: np.ndarray, n: int, space: gym.Space[Any],
          rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
    """Eq. (10)'s coins for ``n`` rows (which rows take a uniform action) and those uniform actions (``None``
    where no row does: then nothing more is drawn)."""
    etas = _check_etas(etas, n)
    noisy = rng.random(n) < etas
    return noisy, (uniform_actions(space, int(noisy.sum()), rng) if noisy.any() else None)


class HeldNoise:
    """Eq. (10)'s noise with every uniform action held for ``hold`` steps (temporally correlated, 'sticky'
    exploration; not the paper's, which is ``hold = 1``): a lever of ``results/levers.md``.

    One-step uniform noise averages its torques out; held, a random torque drives the joints into postures that
    the policy and one-step noise never visit, so the rankings see them at the noise levels they belong to. In
    an episode that is not holding an action, a segment starts with probability ``p = eta / (hold (1 - eta) +
    eta)`` and replaces the next ``hold`` actions (the episode's end may cut it) by one uniform draw: the share of
    replaced actions is eta in the long run, as in eq. (10), and eta = 1 is the uniform policy held ``hold`` steps
    at a time. The state is kept per episode (``episodes`` of them, numbered as
    :func:`lerp.data.rollouts.collect` numbers them). One generator stream, drawn as :func:`_toss` draws: the
    coins of all rows, then the new segments' actions.
    """

    def __init__(self, hold: int, episodes: int) -> None:
        if hold < 1:
            raise LerpError(f"the noise's hold must be at least 1 step (got {hold})")
        self.hold = hold
        self.left = np.zeros(episodes, np.int64)  # steps each episode's current segment still holds
        self.actions: np.ndarray | None = None  # each episode's held action, made at the first draw

    def toss(self, episodes: np.ndarray | None, etas: np.ndarray, space: gym.Space[Any],
             rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray | None]:
        """:func:`_toss` for rows of the given ``episodes``: which rows act uniformly (those holding a segment and those
        starting one) and their actions (``None`` where no row does)."""
        assert episodes is not None, "held noise needs the episode of each row"
        rows = np.asarray(episodes, dtype=np.int64)
        etas = _check_etas(etas, len(rows))
        holding = self.left[rows] > 0
        start = (rng.random(len(rows)) < etas / (self.hold * (1.0 - etas) + etas)) & ~holding
        if start.any():
            new = uniform_actions(space, int(start.sum()), rng)
            if self.actions is None:
                self.actions = np.zeros((len(self.left), *new.shape[1:]), new.dtype)
            self.actions[rows[start]] = new
        self.left[rows[holding]] -= 1
        self.left[rows[start]] = self.hold - 1
        noisy = holding | start
        if not noisy.any():
            return noisy, None
        assert self.actions is not None
        return noisy, self.actions[rows[noisy]]


def noisy_act(policy: Policy, obs: np.ndarray, etas: np.ndarray, space: gym.Space[Any],
              rng: np.random.Generator, held: HeldNoise | None = None,
              episodes: np.ndarray | None = None) -> np.ndarray:
    """One step of pi_eta (eq. 10) on a batch: ``inject_noise(policy.act(obs, rng), etas, space, rng)``.

    Where the policy :func:`acts_by_row` (BC's bfloat16 CNN, greedy or sampling: the Atari rollouts) it draws its
    own random numbers for every row first, as ``act`` would, then the coins are tossed and the policy acts only
    on the rows that keep its action: the generator gives the same numbers in the same order, so the same actions
    and episodes (tested), with BC's network on a fraction 1 - eta of the rows, half of them at the Atari
    levels. ``held`` and ``episodes``: :class:`HeldNoise` instead of eq. (10)'s one-step coins."""
    if not acts_by_row(policy):
        return inject_noise(policy.act(obs, rng), etas, space, rng, held, episodes)
    rows = cast(RowPolicy, policy)
    draws = rows.draws(len(obs), rng)  # what act would draw, for every row, before the coins: the same stream
    noisy, uniform = (_toss(etas, len(obs), space, rng) if held is None
                      else held.toss(episodes, etas, space, rng))
    if uniform is None:
        return rows.act_given(obs, draws)
    if noisy.all():
        return uniform
    keep = ~noisy
    kept = rows.act_given(obs[keep], None if draws is None else draws[keep])
    out = np.empty((len(obs), *kept.shape[1:]), kept.dtype)
    out[keep], out[noisy] = kept, uniform
    return out


def sample_categorical(probs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """One index per row of ``probs`` [N, K], drawn by inverse-CDF sampling with the caller's generator."""
    return categorical_given(probs, rng.random((len(probs), 1)))


def categorical_given(probs: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """:func:`sample_categorical` on its uniforms [N, 1], drawn before."""
    return (uniforms < probs.cumsum(1)).argmax(1)


class _CastTo(torch.nn.Module):
    def __init__(self, dtype: torch.dtype) -> None:
        super().__init__()
        self.dtype = dtype

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x.to(self.dtype)


class BCPolicy:
    """The policy fitted by behavioural cloning: a regressor of the mean action (Box, outputs clipped to
    the bounds) or a classifier (Discrete) acting greedily, or with ``sample`` drawing from its softmax with
    the caller's generator; inputs standardised."""

    def __init__(self, net: torch.nn.Module, obs_mean: np.ndarray, obs_std: np.ndarray,
                 obs_space: gym.Space[Any], act_space: gym.Space[Any], hidden: tuple[int, ...],
                 sample: bool = False) -> None:
        self.net, self.obs_mean, self.obs_std = net.eval(), obs_mean, obs_std
        self.obs_space, self.act_space, self.hidden, self.sample = obs_space, act_space, hidden, sample
        self.acts_by_row = False  # float32: the last bit of a row depends on the batch size (acts_by_row)

    def in_precision(self, precision: str) -> BCPolicy:
        """This policy for inference in ``precision`` (``float32``: itself; ``bfloat16``: a copy whose weights
        are bfloat16, a CNN's in the channels-last layout). Its outputs are those of the float32 network under CPU
        bfloat16 autocast, bit for bit (the same bfloat16 arithmetic on the same rounded weights and inputs;
        tested; a CNN's only on a CPU with native bfloat16, elsewhere within bfloat16's rounding), without
        autocast casting every weight at every call: 1.3-1.7x on BC's forward over 50 Atari stacks here
        (``benchmarks/bc_precision.py``), and channels-last a further 1.1-1.2x on 20 stacks. For
        inference only (save the float32 policy)."""
        if precision == "float32":
            return self
        if precision != "bfloat16":
            raise LerpError(f"unknown precision {precision!r}; choose float32 or bfloat16")
        body = copy.deepcopy(self.net).to(torch.bfloat16)
        if any(isinstance(m, torch.nn.Conv2d) for m in body.modules()):
            # oneDNN's bfloat16 convolutions are faster in this layout
            body = body.to(memory_format=torch.channels_last)  # type: ignore[call-overload]
        net = torch.nn.Sequential(_CastTo(torch.bfloat16), body)
        fast = BCPolicy(net, self.obs_mean, self.obs_std, self.obs_space, self.act_space, self.hidden, self.sample)
        # oneDNN's bfloat16 convolutions give every row the same bits at any batch size 1-49 (tested)
        fast.acts_by_row = any(isinstance(m, torch.nn.Conv2d) for m in body.modules())
        return fast

    def logits_or_actions(self, obs: np.ndarray) -> torch.Tensor:
        if obs.dtype == np.uint8:  # frame stacks: the same float32 arithmetic in torch, in place (2.5x)
            frames = torch.from_numpy(obs) if obs.flags.writeable and obs.flags.c_contiguous else torch.tensor(obs)
            x = frames.to(torch.float32).sub_(torch.from_numpy(self.obs_mean)).div_(torch.from_numpy(self.obs_std))
        else:
            x = torch.as_tensor((obs - self.obs_mean) / self.obs_std, dtype=torch.float32)
        return self.net(x)

    def draws(self, n: int, rng: np.random.Generator) -> np.ndarray | None:
        """The random numbers :meth:`act` takes from ``rng`` for ``n`` rows: one uniform per row when it samples
        a discrete action (inverse-CDF, :func:`sample_categorical`), else none."""
        return rng.random((n, 1)) if self.sample and isinstance(self.act_space, spaces.Discrete) else None

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return self.act_given(obs, self.draws(len(obs), rng))

    def act_given(self, obs: np.ndarray, draws: np.ndarray | None) -> np.ndarray:
        """:meth:`act` with its random numbers given (:meth:`draws`)."""
        with torch.no_grad():
            out = self.logits_or_actions(obs).float().numpy()
        if isinstance(self.act_space, spaces.Discrete):
            if draws is not None:  # inverse-CDF sampling from the softmax
                idx = categorical_given(torch.softmax(torch.from_numpy(out).double(), dim=-1).numpy(), draws)
            else:
                idx = out.argmax(1)
            return (idx + self.act_space.start).astype(np.int64)
        assert isinstance(self.act_space, spaces.Box)
        return np.clip(out, self.act_space.low, self.act_space.high).astype(np.float32)

    def save(self, folder: Path) -> None:
        save_module(folder, "policy", self.net.state_dict(), {
            "kind": "bc", "hidden": list(self.hidden), "obs_mean": self.obs_mean.tolist(),
            "obs_std": self.obs_std.tolist(), "obs_space": space_to_json(self.obs_space),
            "act_space": space_to_json(self.act_space), **({"sample": True} if self.sample else {})})

    @classmethod
    def load(cls, folder: Path) -> BCPolicy:
        state, meta = load_module(folder, "policy", "bc")
        obs_space, act_space = space_from_json(meta["obs_space"]), space_from_json(meta["act_space"])
        net = body_for(obs_space, 0, meta["hidden"], bc_outputs(act_space))
        net.load_state_dict(state)
        return cls(net, np.array(meta["obs_mean"], np.float32), np.array(meta["obs_std"], np.float32),
                   obs_space, act_space, tuple(meta["hidden"]), sample=bool(meta.get("sample", False)))


def bc_outputs(space: gym.Space[Any]) -> int:
    """Outputs of BC's network: one logit per action (Discrete) or the action vector (Box)."""
    if isinstance(space, spaces.Discrete):
        return int(space.n)
    return int(np.prod(space.shape or ()))


def actor_head(policy: Any, obs: torch.Tensor) -> torch.Tensor:
    """An SB3 actor-critic policy's action head on (normalised) observations: the Gaussian mean (Box) or the
    logits (Discrete), without building a torch.distributions object."""
    features = policy.extract_features(obs, policy.pi_features_extractor)
    return policy.action_net(policy.mlp_extractor.forward_actor(features))


def _sb3_class(policy: Any) -> str:
    """The SB3 class a policy is or extends (lerp's :class:`~lerp.nets.actor_critic.MlpActorCritic` is saved as
    the ``ActorCriticPolicy`` it extends: the same modules and parameters)."""
    return next(c.__name__ for c in type(policy).__mro__ if c.__module__.startswith("stable_baselines3"))


class PPOPolicy:
    """A Stable-Baselines3 actor-critic policy with the VecNormalize observation statistics it was
    trained with, saved as ``state_dict`` + JSON (no SB3 zip, no pickle).

    ``deterministic=True`` acts with the Gaussian mean (Box) or the most likely action (Discrete);
    otherwise it samples with ``rng``.
    """

    def __init__(self, policy: Any, obs_mean: np.ndarray | None, obs_var: np.ndarray | None,
                 clip_obs: float, epsilon: float, net_arch: tuple[int, ...], deterministic: bool) -> None:
        self.policy = policy.eval()
        self.obs_mean, self.obs_var = obs_mean, obs_var
        self.clip_obs, self.epsilon, self.net_arch = clip_obs, epsilon, net_arch
        self.deterministic = deterministic
        self.act_space = policy.action_space
        self.device = next(policy.parameters()).device  # a learner training on a GPU is evaluated there

    def normalize(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_mean is None or self.obs_var is None:
            return obs
        return np.clip((obs - self.obs_mean) / np.sqrt(self.obs_var + self.epsilon), -self.clip_obs,
                       self.clip_obs)

    def act(self, obs: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        x = torch.as_tensor(self.normalize(obs), dtype=torch.float32, device=self.device)
        p = self.policy
        # the actor's head directly, without building a torch.distributions object (whose argument checks
        # cost more than the 64x64 network): the same mean/std or probabilities as get_distribution's
        with torch.no_grad():
            out = actor_head(p, x)
        if is_discrete(self.act_space):
            probs = torch.softmax(out - out.logsumexp(-1, keepdim=True), dim=-1).cpu().numpy()  # as Categorical does
            # deterministic: the most likely action; else inverse-CDF sampling with the caller's generator
            idx = probs.argmax(1) if self.deterministic else sample_categorical(probs, rng)
            return (idx + self.act_space.start).astype(np.int64)
        mean = out.cpu().numpy()
        if self.deterministic:
            acts = mean
        else:
            std = torch.ones_like(out).mul_(p.log_std.detach().exp()).cpu().numpy()
            acts = mean + std * rng.standard_normal(mean.shape)
        return np.clip(acts, self.act_space.low, self.act_space.high).astype(np.float32)

    def with_mode(self, deterministic: bool) -> PPOPolicy:
        return PPOPolicy(self.policy, self.obs_mean, self.obs_var, self.clip_obs, self.epsilon,
                         self.net_arch, deterministic)

    @staticmethod
    def save_from(folder: Path, model: Any, vecnorm: Any | None, net_arch: tuple[int, ...],
                  extra: dict[str, Any] | None = None) -> None:
        """Save an SB3 ``PPO`` model's policy and its VecNormalize statistics."""
        meta: dict[str, Any] = {
            "kind": "ppo", "net_arch": list(net_arch), "policy_class": _sb3_class(model.policy),
            "obs_space": space_to_json(model.observation_space), "act_space": space_to_json(model.action_space),
            "obs_mean": None, "obs_var": None, "clip_obs": 10.0, "epsilon": 1e-8, **(extra or {})}
        if vecnorm is not None and vecnorm.norm_obs:
            meta.update(obs_mean=vecnorm.obs_rms.mean.tolist(), obs_var=vecnorm.obs_rms.var.tolist(),
                        clip_obs=float(vecnorm.clip_obs), epsilon=float(vecnorm.epsilon))
        save_module(folder, "policy", model.policy.state_dict(), meta)

    @classmethod
    def load(cls, folder: Path, deterministic: bool = True) -> PPOPolicy:
        from stable_baselines3.common.policies import ActorCriticCnnPolicy, ActorCriticPolicy

        state, meta = load_module(folder, "policy", "ppo")
        obs_space, act_space = space_from_json(meta["obs_space"]), space_from_json(meta["act_space"])
        arch = list(meta["net_arch"])
        cls_ = ActorCriticCnnPolicy if meta.get("policy_class") == "ActorCriticCnnPolicy" else ActorCriticPolicy
        policy = cls_(obs_space, act_space, lambda _: 0.0, net_arch={"pi": arch, "vf": arch})
        try:
            policy.load_state_dict(state)
        except RuntimeError as exc:
            raise LerpError(f"{folder}: policy.safetensors does not fit policy.json ({exc})") from None

        def as_array(v: Any) -> np.ndarray | None:
            return None if v is None else np.array(v, dtype=np.float64)

        return cls(policy, as_array(meta["obs_mean"]), as_array(meta["obs_var"]), meta["clip_obs"],
                   meta["epsilon"], tuple(arch), deterministic)
