"""What the stages of a run share, core stages and methods' alike: the run's inputs read back (demonstrations,
rollouts, pairs), the reward PPO optimises, the reward metrics of a stage's model and the learner's PPO
(:func:`train_learner`). A method's stages (:mod:`lerp.methods`) are made of these; the core stages are
:mod:`lerp.pipeline.stages`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from lerp.algorithms.ppo import ActorInit, train_ppo
from lerp.config import Config
from lerp.data import trajectories as tj
from lerp.data.pairs import PairSet
from lerp.envs import get_task, task_spaces
from lerp.io import write_json
from lerp.pipeline.method import get_method
from lerp.pipeline.runs import RunFolder
from lerp.pipeline.stage import StageContext
from lerp.policies import BCPolicy, PPOPolicy
from lerp.rewards.metrics import reward_metrics
from lerp.rewards.model import RewardModel
from lerp.rewards.normalizers import LearnedReward


def ctrl_cost(cfg: Config) -> float:
    """The control penalty of RL: ``rl.ctrl_cost``, or the task's when negative."""
    return cfg.rl.ctrl_cost if cfg.rl.ctrl_cost >= 0 else get_task(cfg.task).ctrl_cost


def learned_reward(model: RewardModel, cfg: Config) -> LearnedReward:
    """The reward PPO optimises in this run (also the one the analysis correlates, and
    :class:`lerp.wrappers.LearnedReward`'s): the model under :func:`rl_reward_settings`, as the rl stage's."""
    return LearnedReward(model, act_space=task_spaces(cfg.task)[1], **rl_reward_settings(cfg))


def load_demos(run: RunFolder) -> list[tj.Trajectory]:
    return tj.load(run.require("demos") / "demos.npz", *task_spaces(run.task))


def load_rollouts(run: RunFolder, split: str = "rollouts") -> list[tj.Trajectory]:
    path = run.require("rollouts") / f"{split}.npz"
    return tj.load(path, *task_spaces(run.task)) if path.exists() else []


def load_pairs(run: RunFolder) -> dict[str, PairSet]:
    arrays = tj.read_npz(run.require("pairs") / "pairs.npz")
    return {split: PairSet.from_arrays(arrays, f"{split}_") for split in ("train", "val", "test")
            if f"{split}_better" in arrays}


def rl_reward_settings(cfg: Config) -> dict[str, Any]:
    """The settings that turn the model's output into the reward PPO optimises."""
    return {"reward_norm": cfg.rl.reward_norm, "ctrl_cost": ctrl_cost(cfg), "ensemble_penalty": cfg.rl.ensemble_penalty}


def run_reward_metrics(run: RunFolder, cfg: Config, model: RewardModel | None = None,
                       pairs: dict[str, PairSet] | None = None,
                       unseen: Sequence[tj.Trajectory] = ()) -> dict[str, Any]:
    """Reward-inference metrics of a run's model on its held-out rollouts, test pairs, demonstrations (and
    ``unseen`` trajectories), for the reward PPO optimises under ``cfg`` (``corr_*``) and the raw ensemble
    mean (``raw_corr_*``); empty when the run kept no test pairs."""
    if model is None:
        stage = get_method(cfg.method).reward_stage
        if stage is None:
            return {}
        model = RewardModel.load(run.require(stage))
    pairs = pairs if pairs is not None else load_pairs(run)
    if "test" not in pairs:
        return {}
    metrics = reward_metrics(model, load_rollouts(run, "heldout"), pairs["test"], load_demos(run), unseen,
                             eta_floor=cfg.reward.eta_floor, rl_reward=learned_reward(model, cfg))
    return {**metrics, "rl_reward_settings": rl_reward_settings(cfg)}


def learner_init(ctx: StageContext) -> ActorInit | None:
    """``rl.learner_init``: None (PPO's own initialisation) or BC's actions at the demonstrations' states for the
    learner's actor to start from (continuous actions, vector observations: :func:`~lerp.config.validate`)."""
    cfg = ctx.cfg
    if cfg.rl.learner_init == "scratch":
        return None
    states = np.concatenate([t.obs[:-1] for t in load_demos(ctx.run)]).astype(np.float32)
    actions = BCPolicy.load(ctx.input("bc")).act(states, np.random.default_rng(0))
    warm = f", the critic alone for the first {cfg.rl.critic_warmup} rollouts" if cfg.rl.critic_warmup else ""
    anchor = (f", pulled toward it with weight {cfg.rl.learner_anchor:g} decaying over "
              f"{cfg.rl.learner_anchor_steps} steps" if cfg.rl.learner_anchor else "")
    ctx.log(f"the learner's actor starts from BC ({len(states)} demonstration states, log std "
            f"{cfg.rl.learner_log_std}{warm}{anchor})")
    return ActorInit(states, actions, cfg.rl.learner_log_std, critic_warmup=cfg.rl.critic_warmup,
                     anchor=cfg.rl.learner_anchor, anchor_steps=cfg.rl.learner_anchor_steps)


def train_learner(ctx: StageContext, desc: str, **reward: Any) -> tuple[Any, Any, Any]:
    """PPO with the learner's budget and settings (``ppo``, ``rl.steps``, the learning curve of ``rl``, the seed
    of ``rl.draw``) on the reward ``reward`` describes (:func:`~lerp.algorithms.ppo.train_ppo`'s model / reward_fn
    arguments), the ground truth hidden; saves the policy and the last training episodes into the stage folder.
    It keeps snapshots at every point of the learning curve and goes on from the last one after an interruption
    (:mod:`lerp.algorithms.snapshot`); a ``reward_fn`` that learns beside PPO (an adversarial method's
    discriminator) or was built before it (GIRIL's CVAE) must have its state kept in them by a callback among
    ``extra_callbacks`` (:class:`~lerp.algorithms.snapshot.Kept`). PPO trains on the run's device (``--device``)
    on a fixed reward; beside a ``reward_fn`` (the adversarial methods' discriminators, GIRIL) on the CPU, where
    that reward's networks are."""
    cfg = ctx.cfg
    snapshots = ctx.snapshotting(cfg.rl.curve_every or max(cfg.rl.steps // 10, 1))
    ppo, venv, cb = train_ppo(cfg.task, cfg.ppo, cfg.rl.steps, ctx.drawn_seed(cfg.rl.draw), ctx.out,
                              threads=cfg.threads, eval_every=cfg.rl.curve_every,
                              eval_episodes=cfg.rl.curve_episodes, desc=desc,
                              deterministic_eval=cfg.eval.deterministic, max_steps=cfg.eval.max_steps,
                              init=learner_init(ctx), snapshots=snapshots, target_kl=cfg.rl.target_kl,
                              device=ctx.device if reward.get("reward_fn") is None else "cpu",
                              episodic_life=cfg.rl.learner_episodic_life, **reward)
    ctx.log_resumes()
    PPOPolicy.save_from(ctx.out, ppo, venv, tuple(cfg.ppo.net_arch), {"timesteps": int(ppo.num_timesteps)})
    write_json(ctx.out / "train_episodes.json", {"true_return_last20": list(cb.true_returns),
                                                 "learned_return_last20": list(cb.learned_returns)})
    return ppo, venv, cb


__all__ = ["ctrl_cost", "learned_reward", "learner_init", "load_demos", "load_pairs", "load_rollouts",
           "rl_reward_settings", "run_reward_metrics", "train_learner"]
