"""The code of SSRR's own stages, ``ssrr_noise`` and ``ssrr_reward`` (declared in :mod:`lerp.methods.ssrr`, whose
first step is AIRL's stage): the AIRL policy's noise rollouts scored by AIRL's reward with the sigmoid fitted to
them, and the reward regressed on that sigmoid (:mod:`lerp.rewards.ssrr`)."""

from __future__ import annotations

import numpy as np
import torch

from lerp.data import trajectories as tj
from lerp.data.rollouts import noise_curve, noise_rollouts
from lerp.envs import task_spaces
from lerp.envs.base import action_dim, is_discrete
from lerp.errors import LerpError
from lerp.io import read_json, write_json
from lerp.pipeline.helpers import load_rollouts, run_reward_metrics
from lerp.pipeline.stage import StageContext
from lerp.policies import PPOPolicy
from lerp.rewards.model import RewardModel
from lerp.rewards.ssrr import fit_sigmoid, level_scores, sigmoid_curve, train_regression
from lerp.rewards.training import hold_ignored, output_statistics


def noise(ctx: StageContext) -> None:
    """The ``ssrr_noise`` stage: the AIRL policy's noise rollouts, their AIRL scores and the sigmoid fitted to them."""
    cfg, r = ctx.cfg, ctx.cfg.rollouts
    policy = PPOPolicy.load(ctx.input("airl"), deterministic=False)
    airl = RewardModel.load(ctx.input("airl"))
    trajs = noise_rollouts(cfg.task, policy, r.noise_levels, r.episodes_per_level, ctx.seed, r.max_steps,
                           desc="ssrr noise", hold=r.noise_hold)
    scores = np.array([airl.predict_return(t) for t in trajs])
    levels, rescaled = level_scores(trajs, scores)
    params = fit_sigmoid(levels, rescaled)
    tj.save(ctx.out / "rollouts.npz", trajs, {"task": cfg.task, "source": "AIRL policy with noise"})
    fit = {"params": {"x0": params[0], "y0": params[1], "c": params[2], "k": params[3]},
           "levels": levels.tolist(), "airl_score_rescaled": rescaled.tolist(),
           "fitted": sigmoid_curve(list(params), levels).tolist(), "airl_scores": scores.tolist()}
    write_json(ctx.out / "sigmoid.json", fit)
    write_json(ctx.out / "noise_curve.json", noise_curve(trajs))
    ctx.log(f"{len(trajs)} rollouts; sigmoid x0 {params[0]:.2f}, y0 {params[1]:.2f}, c {params[2]:.2f}, "
            f"k {params[3]:.2f}")


def reward(ctx: StageContext) -> None:
    """The ``ssrr_reward`` stage: the reward ensemble regressed on the fitted sigmoid, and its reward metrics."""
    cfg, opt = ctx.cfg, ctx.cfg.method_options
    obs_space, act_space = task_spaces(cfg.task)
    trajs = tj.load(ctx.input("ssrr_noise") / "rollouts.npz", obs_space, act_space)
    p = read_json(ctx.input("ssrr_noise") / "sigmoid.json")["params"]
    fit = [float(p["x0"]), float(p["y0"]), float(p["c"]), float(p["k"])]
    states = np.concatenate([t.obs[1:].reshape(len(t), -1) for t in trajs]).astype(np.float32)
    model = RewardModel(states.shape[1], action_dim(act_space), cfg.reward.hidden, cfg.reward.ensemble,
                        False, states.mean(0), states.std(0) + 1e-6, discrete_actions=is_discrete(act_space))
    hold_ignored(model, cfg.reward.ignore_obs)
    history = train_regression(model, trajs, fit, snippets=opt.snippets, min_len=opt.min_len, max_len=opt.max_len,
                               scale=opt.scale, l2=opt.l2, learning_rate=opt.reg_learning_rate,
                               batch_size=opt.reg_batch_size, updates=opt.reg_updates, seed=ctx.seed)
    if not all(torch.isfinite(p).all() for p in model.parameters()):
        raise LerpError("ssrr_reward: the regression diverged (non-finite weights); not storing it")
    output_statistics(model.eval(), load_rollouts(ctx.run))
    model.meta = {"method": "ssrr"}
    model.save(ctx.out)
    write_json(ctx.out / "training.json", {"history": history})
    metrics = run_reward_metrics(ctx.run, cfg, model)
    write_json(ctx.out / "metrics.json", metrics)
    ctx.log(", ".join(f"{k} {v:.3f}" for k, v in metrics.items() if isinstance(v, float)))


__all__ = ["noise", "reward"]
