"""A run's learned reward as a gymnasium wrapper, for any learner (SAC, TD3, an offline method, your own).

``LearnedReward(env, run)`` replaces the reward of each step by the reward the run's ``rl`` stage optimised:
the ensemble's members of the state the action led to, each normalised as ``rl.reward_norm`` says, averaged,
minus ``rl.ensemble_penalty`` times their std and the control penalty (:func:`lerp.pipeline.stages.learned_reward`,
the rl stage's and the analysis's own function: :class:`lerp.rewards.normalizers.LearnedReward`, settings from
:func:`lerp.pipeline.stages.rl_reward_settings`). The true reward is kept in ``info["true_reward"]`` and nowhere
else. :class:`LearnedRewardVector` does the same under a gymnasium vector environment, in any autoreset mode.

What PPO did on top, inside its own training (SB3's ``VecNormalize``: observations normalised, rewards scaled
by a running estimate of the return's std where ``ppo.norm_reward``), belongs to the learner, not the reward:
it is not applied here.

The environment must give the observations the reward was learned on: those of ``lerp.envs.make_env(task)``
(on Atari the preprocessed stacks of four 84x84 frames, whose score and lives rows the model masks itself);
:func:`learned_reward_env` builds it. Another environment is refused with the shapes named.

``reward_norm="running"`` (D-REX's) normalises with running statistics of the rewards met. The learner's final
statistics are not saved, so the wrapper starts them afresh, as the learner did at its first step, and updates
them at every step (batch by batch under a vector environment: the same numbers as the rl stage's with as many
environments in ``SameStep`` mode); ``update_running=False`` holds them at the training data's mean and std
instead (what lerp's analyses use). Every other normaliser is a fixed function.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv, VectorWrapper

from lerp.config import Config, from_dict, resolve
from lerp.errors import LerpError
from lerp.io import read_json
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import LearnedReward as RewardFunction
from lerp.rewards.vecenv import _states


@dataclass(frozen=True)
class RewardSource:
    """A learned reward and the settings its learner optimised it under."""

    model: RewardModel
    cfg: Config
    """The run's config with the rl stage's own ``rl`` section (what the learner ran with)."""
    folder: Path
    """The reward's folder (``model.{safetensors,json}``)."""

    @property
    def task(self) -> str:
        return self.cfg.task

    @property
    def settings(self) -> dict[str, Any]:
        """``reward_norm``, ``ctrl_cost`` (resolved), ``ensemble_penalty``."""
        from lerp.pipeline.stages import rl_reward_settings

        return rl_reward_settings(self.cfg)

    def function(self) -> RewardFunction:
        """A new reward function on batches of (s_{t+1}, a_t) (its own running statistics, if any)."""
        from lerp.pipeline.stages import learned_reward

        return learned_reward(self.model, self.cfg)


def _run_config(run_root: Path) -> tuple[Config, str]:
    """A run's config (the rl stage's ``rl`` section where it finished) and the stage holding the reward its
    learner optimised."""
    from lerp.pipeline.method import get_method
    from lerp.pipeline.reading import read_run
    from lerp.pipeline.stages import get_stage

    run, cfg = read_run(run_root)
    method = get_method(cfg.method)
    if method.policy_stage != "rl" or method.reward_stage is None:
        raise LerpError(f"{run_root}: the learner of method {cfg.method} did not optimise a fixed learned reward "
                        f"(its policy is the {method.policy_stage or 'uniform random'} stage's); give a reward "
                        "folder with task= and reward_norm= to use one as a reward")
    if run.is_done("rl"):
        saved = read_json(run.require("rl") / "config.json")
        d = read_json(run.root / "config.json")
        d["rl"] = saved["config"]["rl"]
        cfg = from_dict(d)
    return cfg, get_stage("rl").inputs_of(cfg)[0]


def reward_source(source: str | Path, *, task: str | None = None, reward_norm: str | None = None,
                  ctrl_cost: float | None = None, ensemble_penalty: float | None = None) -> RewardSource:
    """The learned reward of a run folder (the one its rl stage optimised) or of a reward folder inside one, under
    the run's settings; given settings replace the run's. A reward folder outside any run needs ``task`` and
    ``reward_norm`` (``ctrl_cost`` defaults to the task's, ``ensemble_penalty`` to 0)."""
    from lerp.envs import task_spaces
    from lerp.pipeline.reading import is_run, read_run

    path = Path(source)
    if path.is_file() and path.name in ("model.json", "model.safetensors"):
        path = path.parent
    if is_run(path):
        cfg, stage = _run_config(path)
        folder = read_run(path)[0].require(stage)
    elif (path / "model.json").is_file():
        folder = path
        if is_run(path.parent):
            cfg, stage = _run_config(path.parent)
            if path.resolve() != (path.parent / stage).resolve():
                raise LerpError(f"{path} is not the reward the run's learner optimised ({path.parent / stage})")
            folder = read_run(path.parent)[0].require(stage)
        else:
            if task is None or reward_norm is None:
                raise LerpError(f"{path} is not inside a run folder: give task= and reward_norm= (and ctrl_cost=, "
                                "ensemble_penalty= where they are not the task's and 0)")
            cfg = resolve(task, "quick")
    else:
        raise LerpError(f"{path} is neither a run folder nor a reward folder (no model.json)")
    if task is not None and task != cfg.task:
        raise LerpError(f"{path} is a reward of {cfg.task}, not {task}")
    given: dict[str, Any] = {k: v for k, v in (("reward_norm", reward_norm), ("ctrl_cost", ctrl_cost),
                                               ("ensemble_penalty", ensemble_penalty)) if v is not None}
    if given:
        cfg = dataclasses.replace(cfg, rl=dataclasses.replace(cfg.rl, **given))
    model = RewardModel.load(folder)
    obs_shape = tuple(task_spaces(cfg.task)[0].shape or ())
    if model.obs_shape != obs_shape:
        raise LerpError(f"{folder}: the reward reads observations of shape {model.obs_shape}, {cfg.task} has "
                        f"{obs_shape}")
    out = RewardSource(model, cfg, folder)
    out.function()  # refuses an unknown normaliser now, not at the first step
    return out


def _check_spaces(source: RewardSource, obs_space: gym.Space[Any], act_space: gym.Space[Any]) -> None:
    from lerp.envs import task_spaces

    task_obs, task_act = task_spaces(source.task)
    if obs_space.shape != task_obs.shape:
        raise LerpError(f"the reward of {source.folder} reads {source.task}'s observations of shape {task_obs.shape}, "
                        f"as lerp.envs.make_env({source.task!r}) gives them; this environment's have shape "
                        f"{obs_space.shape} (lerp.learned_reward_env builds the right one)")
    if isinstance(act_space, spaces.Discrete) != isinstance(task_act, spaces.Discrete) or \
            act_space.shape != task_act.shape:
        raise LerpError(f"the reward of {source.folder} is for {source.task}'s actions {task_act}; this environment "
                        f"takes {act_space}")


def _source(source: str | Path | RewardSource, overrides: dict[str, Any]) -> RewardSource:
    if isinstance(source, RewardSource):
        if overrides:
            raise LerpError("give settings to reward_source(), not beside a RewardSource")
        return source
    return reward_source(source, **overrides)


class LearnedReward(gym.Wrapper[Any, Any, Any, Any]):
    """One environment whose reward is the run's learned reward (module docstring); ``info["true_reward"]`` holds
    the environment's own. ``source``: a run folder, a reward folder, or a :class:`RewardSource`; ``overrides``:
    :func:`reward_source`'s settings."""

    def __init__(self, env: gym.Env[Any, Any], source: str | Path | RewardSource, *, update_running: bool = True,
                 **overrides: Any) -> None:
        super().__init__(env)
        self.source = _source(source, overrides)
        _check_spaces(self.source, env.observation_space, env.action_space)
        self.reward_fn = self.source.function()
        self.update_running = update_running

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, true_reward, terminated, truncated, info = self.env.step(action)
        # the state the action led to (at an episode's end, the last one: the environment has not reset yet)
        r = self.reward_fn(_states(np.asarray(obs)[None], copy=False), np.asarray(action)[None],
                           learning=self.update_running)
        info = {**info, "true_reward": float(true_reward)}
        return obs, float(np.float32(r[0])), terminated, truncated, info


class LearnedRewardVector(VectorWrapper):
    """:class:`LearnedReward` for a gymnasium vector environment: one batched call per step; ``infos["true_reward"]``
    (and its mask ``"_true_reward"``) hold the environments' own rewards. In ``NextStep`` autoreset mode (gymnasium's
    default) the step that resets an environment carries no transition and gets reward 0 (and leaves any running
    statistics alone); in ``SameStep`` mode the reward of a last step is of ``infos["final_obs"]``, the state
    reached, not the reset one."""

    def __init__(self, env: VectorEnv[Any, Any, Any], source: str | Path | RewardSource, *,
                 update_running: bool = True, **overrides: Any) -> None:
        super().__init__(env)
        self.source = _source(source, overrides)
        _check_spaces(self.source, env.single_observation_space, env.single_action_space)
        self.reward_fn = self.source.function()
        self.update_running = update_running
        self.autoreset_mode = AutoresetMode(env.metadata.get("autoreset_mode", AutoresetMode.NEXT_STEP))
        self._resetting = np.zeros(self.num_envs, dtype=bool)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        self._resetting[:] = False
        return obs, info

    def step(self, actions: Any) -> tuple[Any, Any, Any, Any, dict[str, Any]]:
        obs, true_rewards, terminations, truncations, infos = self.env.step(actions)
        acts = np.asarray(actions)
        next_obs = _states(obs)
        if self.autoreset_mode == AutoresetMode.SAME_STEP and "final_obs" in infos:
            for k in np.flatnonzero(infos.get("_final_obs", np.zeros(self.num_envs, dtype=bool))):
                next_obs[k] = infos["final_obs"][k]
        rewards = np.zeros(self.num_envs, dtype=np.float32)
        moved = ~self._resetting
        if moved.all():
            rewards[:] = self.reward_fn(next_obs, acts, learning=self.update_running)
        elif moved.any():
            rewards[moved] = self.reward_fn(next_obs[moved], acts[moved], learning=self.update_running)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._resetting = np.logical_or(terminations, truncations)
        infos = {**infos, "true_reward": np.asarray(true_rewards, dtype=np.float64),
                 "_true_reward": np.ones(self.num_envs, dtype=bool)}
        return obs, rewards, terminations, truncations, infos


def learned_reward_env(source: str | Path | RewardSource, num_envs: int | None = None, *,
                       update_running: bool = True,
                       autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
                       **overrides: Any) -> LearnedReward | LearnedRewardVector:
    """The run's task environment as lerp makes it (:func:`lerp.envs.make_env`), with the learned reward:
    one environment, or ``num_envs`` of them in a gymnasium ``SyncVectorEnv`` (``autoreset_mode``)."""
    from lerp.envs import make_env

    src = _source(source, overrides)
    if num_envs is None:
        return LearnedReward(make_env(src.task), src, update_running=update_running)
    if num_envs < 1:
        raise LerpError(f"num_envs must be at least 1, got {num_envs}")
    vec = gym.vector.SyncVectorEnv([lambda: make_env(src.task) for _ in range(num_envs)],
                                   autoreset_mode=autoreset_mode)
    return LearnedRewardVector(vec, src, update_running=update_running)


__all__ = ["LearnedReward", "LearnedRewardVector", "RewardSource", "learned_reward_env", "reward_source"]
