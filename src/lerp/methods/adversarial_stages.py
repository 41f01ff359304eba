"""The code of the adversarial stages, ``gail``, ``airl`` and ``me-irl`` (declared by
:func:`lerp.methods.gail.adversarial_stage` in :mod:`lerp.methods.gail`, ``.airl`` and ``.me_irl``): the
discriminator of the stage's kind (:mod:`lerp.algorithms.adversarial`) and PPO trained together, the ground truth
hidden from the learner."""

from __future__ import annotations

import torch

from lerp.algorithms.adversarial import (
    AdversarialReward,
    AIRLDiscriminator,
    Discriminator,
    DiscriminatorUpdates,
    GAILDiscriminator,
    MaxEntDiscriminator,
    make_discriminator,
)
from lerp.data.transitions import Transitions
from lerp.envs import get_task, task_spaces
from lerp.errors import LerpError
from lerp.io import write_json
from lerp.nets import resolve_precision, save_module
from lerp.pipeline.helpers import ctrl_cost, load_demos, load_rollouts, run_reward_metrics, train_learner
from lerp.pipeline.stage import StageContext
from lerp.rewards.training import output_statistics


def train(ctx: StageContext, disc_type: type[Discriminator]) -> None:
    """PPO against a discriminator of ``disc_type`` (its kind names the stage), then the discriminator's reward,
    its potential (AIRL's h) and the reward metrics saved into the stage folder."""
    kind = disc_type.kind
    cfg, opt = ctx.cfg, ctx.cfg.method_options
    obs_space, act_space = task_spaces(cfg.task)
    demos = load_demos(ctx.run)
    disc = make_discriminator(disc_type, demos, obs_space, act_space, cfg.reward.hidden, opt.use_actions,
                              cfg.ppo.gamma, frame_mask=get_task(cfg.task).frame_mask)
    reward = AdversarialReward(disc, act_space, ctrl_cost(cfg), getattr(opt, "learner_reward", "softplus"))
    precision = resolve_precision(opt.precision)
    updates = DiscriminatorUpdates(disc, Transitions.of(demos, act_space), act_space, opt.updates,
                                   opt.batch_size, opt.learning_rate, seed=ctx.seed, reward=reward, precision=precision)
    ctx.log(f"PPO for {cfg.rl.steps} steps against a {kind.upper()} discriminator ({cfg.reward.hidden}, "
            f"{opt.updates} steps of {opt.batch_size} + {opt.batch_size} transitions per rollout, in {precision})")
    train_learner(ctx, kind, reward_fn=reward, record=True, extra_callbacks=[updates])
    if not all(torch.isfinite(p).all() for p in disc.parameters()):
        raise LerpError(f"{kind}: the discriminator diverged (non-finite weights); not storing it")
    model = disc.reward.eval()
    model.meta = {"method": kind, "output": disc_type.output}
    output_statistics(model, load_rollouts(ctx.run), act_space=act_space)
    model.save(ctx.out)
    if disc.potential is not None:
        network = {"network": "drex-cnn", "frame_mask": [list(r) for r in model.frame_mask]} if model.is_image \
            else {"hidden": list(cfg.reward.hidden)}
        save_module(ctx.out, "potential", disc.potential.state_dict(), {"kind": "airl-potential", **network})
    write_json(ctx.out / "discriminator.json", {"history": updates.history, "precision": precision})
    metrics = run_reward_metrics(ctx.run, cfg, model)
    write_json(ctx.out / "metrics.json", metrics)
    if updates.history:
        last = updates.history[-1]
        ctx.log(f"discriminator accuracy at the end: demonstrations {last['acc_demos']:.2f}, "
                f"policy {last['acc_policy']:.2f}")


def gail(ctx: StageContext) -> None:
    """The ``gail`` stage: PPO against :class:`~lerp.algorithms.adversarial.GAILDiscriminator`."""
    train(ctx, GAILDiscriminator)


def airl(ctx: StageContext) -> None:
    """The ``airl`` stage (SSRR's first step too): PPO against
    :class:`~lerp.algorithms.adversarial.AIRLDiscriminator`."""
    train(ctx, AIRLDiscriminator)


def me_irl(ctx: StageContext) -> None:
    """The ``me-irl`` stage: PPO against :class:`~lerp.algorithms.adversarial.MaxEntDiscriminator`'s reward."""
    train(ctx, MaxEntDiscriminator)


__all__ = ["airl", "gail", "me_irl", "train"]
