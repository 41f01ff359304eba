"""The code of GIRIL's stage, ``giril`` (declared in :mod:`lerp.methods.giril`): the conditional VAE of the
demonstrations' transitions (:mod:`lerp.rewards.giril`), then PPO on its prediction error, the ground truth
hidden."""

from __future__ import annotations

from typing import Any

import torch

from lerp.algorithms import snapshot
from lerp.data.transitions import Transitions
from lerp.envs import get_task, task_spaces
from lerp.errors import LerpError
from lerp.io import write_json
from lerp.nets import save_module
from lerp.pipeline.helpers import ctrl_cost, load_demos, train_learner
from lerp.pipeline.stage import StageContext
from lerp.rewards.giril import FrameCVAE, IntrinsicReward, train_cvae_on


def train(ctx: StageContext) -> None:
    """The ``giril`` stage: the CVAE on the demonstrations' transitions, then PPO on its prediction error."""
    cfg, opt = ctx.cfg, ctx.cfg.method_options
    obs_space, act_space = task_spaces(cfg.task)
    demos = load_demos(ctx.run)
    snap = ctx.snapshotting(1)
    kept = snapshot.peek(snap.folder, snap.fingerprint, snap.inputs, "cvae")  # going on: the CVAE it had
    model, history = train_cvae_on(Transitions.of(demos, act_space), act_space, cfg.reward.hidden,
                                   0 if kept else opt.updates, opt.batch_size, opt.learning_rate, opt.kl_weight,
                                   opt.action_weight, ctx.seed, frame_mask=get_task(cfg.task).frame_mask)
    if kept is not None:
        model.load_state_dict(kept[1])
        history = [dict(h) for h in kept[0]["history"]]
        ctx.log("the CVAE of its snapshot, not trained again")
    if not all(torch.isfinite(p).all() for p in model.parameters()):
        raise LerpError("giril: the CVAE diverged (non-finite weights); not storing it")
    if isinstance(model, FrameCVAE):
        meta: dict[str, Any] = {"kind": "giril-cvae", "network": "frame-cvae", "latent": model.latent,
                                "frame_mask": [list(r) for r in model.frame_mask]}
    else:
        meta = {"kind": "giril-cvae", "hidden": list(cfg.reward.hidden), "latent": model.latent,
                "mean": model.mean.tolist(), "std": model.std.tolist()}
    save_module(ctx.out, "cvae", model.state_dict(), meta)
    write_json(ctx.out / "training.json", {"history": history})  # cvae.json is the network's description
    ctx.log(f"CVAE: {history[-1]}; PPO for {cfg.rl.steps} steps on its prediction error")
    train_learner(ctx, "giril", reward_fn=IntrinsicReward(model, act_space, ctrl_cost(cfg)),
                  extra_callbacks=[snapshot.KeptModule("cvae", model, {"history": history})])


__all__ = ["train"]
