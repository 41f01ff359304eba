"""The code of the core stages, those of the preference pipeline: the functions that fill their folders.

demonstrator -> demos -> (unseen) -> bc -> rollouts -> pairs -> reward -> rl -> eval

The stages are declared in :mod:`lerp.pipeline.registry` (:data:`CORE_STAGES`, each naming its function here),
which the runner imports this module from when a core stage is built; the registry's names (:data:`STAGES`,
:func:`get_stage`, :func:`register`) are importable from here too. Each function reads its inputs from the run
folder and writes its artifacts into ``ctx.out``; fingerprints, skipping, reuse, markers and timing are the
runner's (:func:`~lerp.pipeline.stage.run_stage`). What stages share (loading a run's inputs, the learner's PPO,
the reward metrics) is :mod:`lerp.pipeline.helpers`, importable from here too. A method with other stages
declares them in its own module and lists them in its ``Method.own_stages``.
"""

from __future__ import annotations

import dataclasses
import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lerp.algorithms.bc import DemonstrationMMD, train_bc
from lerp.algorithms.ppo import Checkpoints, train_ppo
from lerp.config import Config, PairsConfig
from lerp.data import minari_io
from lerp.data import trajectories as tj
from lerp.data.pairs import PairSet, make_pairs
from lerp.data.quality import data_notes
from lerp.data.rollouts import collect, noise_curve, noise_rollouts
from lerp.envs import get_task, task_spaces
from lerp.errors import LerpError
from lerp.io import read_json, save_npz, write_json
from lerp.nets import resolve_precision
from lerp.pipeline.helpers import (
    ctrl_cost,
    learned_reward,
    learner_init,
    load_demos,
    load_pairs,
    load_rollouts,
    rl_reward_settings,
    run_reward_metrics,
    train_learner,
)
from lerp.pipeline.method import get_method
from lerp.pipeline.registry import CORE_STAGES, STAGES, StageRegistry, get_stage, register
from lerp.pipeline.runs import inside
from lerp.pipeline.stage import StageContext, stage_seed
from lerp.policies import BCPolicy, PPOPolicy, RandomPolicy
from lerp.rewards.model import RewardModel
from lerp.rewards.training import train_reward


def _demonstrator(ctx: StageContext) -> None:
    """PPO on the true reward with :class:`~lerp.algorithms.ppo.Checkpoints`; a snapshot after every checkpoint
    (the checkpoints so far, their evaluations and the freeze kept in it), gone on from after an interruption."""
    cfg, d = ctx.cfg, ctx.cfg.demonstrator
    target = d.target_return
    when = f"a checkpoint reaches {target} or at {d.steps} steps" if target is not None else f"{d.steps} steps"
    reward = "the sign of the true reward" if d.clip_reward else "the true reward"
    ctx.log(f"PPO on {reward} of {cfg.task}, frozen when {when}, then {d.unseen_steps} more steps")
    ckpt = Checkpoints(ctx.out / "checkpoints", cfg.task, ctx.seed, d.checkpoint_every, d.steps, d.unseen_steps,
                       target, cfg.demos.deterministic, tuple(cfg.ppo.net_arch), episodes=d.checkpoint_episodes,
                       max_steps_per_episode=d.checkpoint_max_steps, confirm_episodes=d.confirm_episodes)
    train_ppo(cfg.task, cfg.ppo, d.steps + d.unseen_steps, ctx.seed, ctx.out, threads=cfg.threads,
              desc="demonstrator", extra_callbacks=[ckpt], device=ctx.device, episodic_life=d.episodic_life,
              clip_reward=d.clip_reward, snapshots=ctx.snapshotting(d.checkpoint_every))
    ctx.log_resumes()
    frozen = next(c for c in ckpt.saved if c["timesteps"] == ckpt.frozen_at)
    write_json(ctx.out / "demonstrator.json", {
        "demonstrator": frozen["checkpoint"], "timesteps": frozen["timesteps"],
        "eval_return": frozen["eval_return"], "target_return": target,
        **({"confirmed_return": frozen["confirmed_return"]} if "confirmed_return" in frozen else {}),
        "reached_target": ckpt.reached_target,
        "checkpoints": ckpt.saved,
        "unseen": [c["checkpoint"] for c in ckpt.saved if c["timesteps"] > frozen["timesteps"]]})
    ctx.log(f"frozen at {frozen['timesteps']} steps, evaluation return {frozen['eval_return']:.1f}")


def _demos(ctx: StageContext) -> None:
    cfg = ctx.cfg
    if ctx.options.demos_file is not None:
        load = minari_io.load if minari_io.is_source(ctx.options.demos_file) else tj.load
        trajs = load(ctx.options.demos_file, *task_spaces(cfg.task))
        meta = {"task": cfg.task, "source": str(ctx.options.demos_file)}
    else:
        info = read_json(ctx.input("demonstrator") / "demonstrator.json")
        policy = PPOPolicy.load(inside(ctx.run.stage_dir("demonstrator"), info["demonstrator"]),
                                deterministic=cfg.demos.deterministic)
        ctx.log(f"{cfg.demos.episodes} episodes of the demonstrator ({info['timesteps']} steps)")
        trajs = collect(cfg.task, policy, cfg.demos.episodes, ctx.seed, cfg.demos.max_steps)
        meta = {"task": cfg.task, "source": "demonstrator", "checkpoint": info["demonstrator"],
                "policy_mode": "deterministic" if cfg.demos.deterministic else "stochastic"}
    tj.save(ctx.out / "demos.npz", trajs, meta)
    s = tj.summary(trajs)
    ctx.log(f"mean return {s['mean']:.1f}, best {s['best']:.1f}, mean length {s['mean_length']:.0f}")


def _demos_from_file(cfg: Config, path: str) -> tuple[dict[str, Any], tuple[str, ...]]:
    if minari_io.is_source(path):  # "minari:DATASET" (lerp demos --minari)
        return minari_io.record(path), ()
    if not Path(path).is_file():
        raise LerpError(f"no such file: {path}")
    digest = hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]
    return {"source": "file", "file": str(path), "sha256": digest}, ()


def _unseen(ctx: StageContext) -> None:
    cfg = ctx.cfg
    info = read_json(ctx.input("demonstrator") / "demonstrator.json")
    trajs: list[tj.Trajectory] = []
    for k, ckpt in enumerate(info["unseen"]):
        policy = PPOPolicy.load(inside(ctx.run.stage_dir("demonstrator"), ckpt), cfg.unseen.deterministic)
        trajs += collect(cfg.task, policy, cfg.unseen.episodes, ctx.seed + 1000 * k, cfg.eval.max_steps)
    if trajs:
        tj.save(ctx.out / "unseen.npz", trajs, {"task": cfg.task, "source": "demonstrator checkpoints",
                                                "checkpoints": info["unseen"]})
        ctx.log(f"{len(trajs)} episodes of {len(info['unseen'])} later checkpoints, returns "
                f"{min(t.ret for t in trajs):.0f} .. {max(t.ret for t in trajs):.0f}")
    write_json(ctx.out / "unseen.json", {"checkpoints": info["unseen"], "episodes": len(trajs)})


def _bc(ctx: StageContext) -> None:
    cfg, b = ctx.cfg, ctx.cfg.bc
    demos = load_demos(ctx.run)
    seeds = [ctx.seed] + [stage_seed(cfg.seed, f"bc#candidate{k}") for k in range(1, b.candidates)]
    candidates = [train_bc(demos, b, *task_spaces(cfg.task), seed, ctx.device) for seed in seeds]
    for policy, info in candidates:
        if not np.isfinite(info["best_val_loss"]) or not all(torch.isfinite(p).all() for p in policy.net.parameters()):
            raise LerpError(f"bc: training diverged (best validation loss {info['best_val_loss']}); not storing it "
                            "(try a lower --bc-learning-rate)")
    chosen, extra = 0, {}
    if b.candidates > 1:  # keep the candidate whose own episodes look most like the demonstrations
        rng = np.random.default_rng(stage_seed(cfg.seed, "bc#select"))
        mmd = DemonstrationMMD(np.concatenate([d.obs for d in demos]), rng)  # one reference for every candidate
        horizon, start = max(len(d) for d in demos), stage_seed(cfg.seed, "bc#select-episodes")
        rows = []
        for k, (policy, info) in enumerate(candidates):
            trajs = collect(cfg.task, policy, b.candidate_episodes, start, horizon)  # the same starts for every one
            rows.append({"candidate": k, "seed": seeds[k], "best_val_loss": info["best_val_loss"],
                         "epochs": info["epochs"],
                         "mmd": mmd(np.concatenate([t.obs for t in trajs]), rng),
                         "returns_not_used": [t.ret for t in trajs], "lengths": [len(t) for t in trajs]})
        chosen = int(np.argmin([r["mmd"] for r in rows]))
        extra = {"chosen_candidate": chosen, "candidates": rows,
                 "selection": {"criterion": "demonstration MMD", "reference_states": len(mmd.ref),
                               "bandwidth": mmd.h}}
        ctx.log(f"{b.candidates} candidates, kept candidate {chosen}: MMD to the demonstrations "
                + ", ".join(f"{r['mmd']:.4f}" for r in rows))
    policy, info = candidates[chosen]
    policy.save(ctx.out)
    write_json(ctx.out / "training.json", {**info, **extra})
    ctx.log(f"{info['epochs']} epochs, best validation {info['loss']} {info['best_val_loss']:.4f}")


def _rollouts(ctx: StageContext) -> None:
    cfg, r = ctx.cfg, ctx.cfg.rollouts
    precision = resolve_precision(r.precision)
    policy = BCPolicy.load(ctx.input("bc")).in_precision(precision)
    ctx.log(f"{len(r.noise_levels)} noise levels x {r.episodes_per_level} (+{r.heldout_per_level} held out)"
            + (f", BC in {precision}" if precision != "float32" else "")
            + (f", each uniform action held {r.noise_hold} steps" if r.noise_hold != 1 else ""))
    train = noise_rollouts(cfg.task, policy, r.noise_levels, r.episodes_per_level, ctx.seed, r.max_steps,
                           hold=r.noise_hold)
    if r.demos_at_zero:  # made and dropped, so that every other level's episodes are those of a run without it
        train = [t for t in train if t.eta != 0.0] + [dataclasses.replace(t, eta=0.0) for t in load_demos(ctx.run)]
        ctx.log("the demonstrations stand in for BC's rollouts at eta = 0")
    tj.save(ctx.out / "rollouts.npz", train, {"task": cfg.task, "split": "train"})
    if r.heldout_per_level > 0:
        # A seed stream of their own: the episodes reset with seed + i, so the training stream's seed + 7
        # (used before) started held-out episode i where training episode i + 7 started.
        held = noise_rollouts(cfg.task, policy, r.noise_levels, r.heldout_per_level,
                              stage_seed(cfg.seed, "rollouts-heldout"), r.max_steps, desc="held-out",
                              hold=r.noise_hold)
        tj.save(ctx.out / "heldout.npz", held, {"task": cfg.task, "split": "heldout"})
    curve = noise_curve(train)
    write_json(ctx.out / "noise_curve.json", curve)
    ctx.log("return by eta " + ", ".join(f"{c['eta']:.2f}:{c['mean_return']:.0f}" for c in curve))


def pair_settings(p: PairsConfig, test: bool = False) -> dict[str, Any]:
    """:func:`~lerp.data.pairs.make_pairs`' settings for the training pairs, or (``test``) for the test pairs: the
    same but where ``test_min_eta_gap`` and ``test_progress_prior`` are set."""
    kw: dict[str, Any] = {"snippet_len": p.snippet_len, "min_eta_gap": p.min_eta_gap,
                          "progress_prior": p.progress_prior, "absorbing": p.absorbing, "stride": p.snippet_stride,
                          "snippet_len_max": p.snippet_len_max}
    if test and p.test_min_eta_gap is not None:
        kw["min_eta_gap"] = p.test_min_eta_gap
    if test and p.test_progress_prior is not None:
        kw["progress_prior"] = p.test_progress_prior
    return kw


def _pairs(ctx: StageContext) -> None:
    cfg, p = ctx.cfg, ctx.cfg.pairs
    rng = np.random.default_rng(ctx.seed)
    train_trajs, held = load_rollouts(ctx.run), load_rollouts(ctx.run, "heldout")
    curve = read_json(ctx.input("rollouts") / "noise_curve.json")  # the one the report reads too
    for note in data_notes(tj.summary(load_demos(ctx.run))["mean"], curve):
        ctx.log(note)  # is there something to rank? (lerp.data.quality; the report says it too)
    kw = pair_settings(p)
    members = [make_pairs(train_trajs, p.pairs_per_member, rng=rng, member=m, **kw)
               for m in range(cfg.reward.ensemble)]
    train = PairSet.concat(members)
    val = make_pairs(train_trajs, p.val_pairs, rng=rng, **kw)
    arrays = {**train.arrays("train_"), **val.arrays("val_")}
    if held and p.test_pairs > 0:
        arrays.update(make_pairs(held, p.test_pairs, rng=rng, **pair_settings(p, test=True)).arrays("test_"))
    save_npz(ctx.out / "pairs.npz", arrays)
    write_json(ctx.out / "pairs.json", {"train": len(train), "val": len(val),
                                        "test": int(len(arrays.get("test_better", []))),
                                        "train_refers_to": "rollouts/rollouts.npz",
                                        "test_refers_to": "rollouts/heldout.npz"})


def _reward(ctx: StageContext) -> None:
    cfg = ctx.cfg
    pairs = load_pairs(ctx.run)
    trajs = load_rollouts(ctx.run)
    ctx.log(f"{cfg.reward.ensemble} x {cfg.reward.hidden} networks, objective {cfg.reward.objective}, "
            f"{len(pairs['train'])} training pairs")
    model, info = train_reward(trajs, pairs["train"], pairs["val"], cfg.reward, *task_spaces(cfg.task),
                               ctx.drawn_seed(cfg.reward.draw), frame_mask=get_task(cfg.task).frame_mask,
                               device=ctx.device)
    if not all(torch.isfinite(p).all() for p in model.parameters()):
        raise LerpError("reward: training diverged (non-finite weights); not storing it (try a lower "
                        "--reward-learning-rate)")
    model.save(ctx.out)
    write_json(ctx.out / "training.json", info)
    metrics = run_reward_metrics(ctx.run, cfg, model, pairs)
    write_json(ctx.out / "metrics.json", metrics)
    ctx.log(", ".join(f"{k} {v:.3f}" for k, v in metrics.items() if isinstance(v, float) and np.isfinite(v))
            + " (the unseen and better sets: lerp analyze)")


def _rl(ctx: StageContext) -> None:
    cfg = ctx.cfg
    model = RewardModel.load(ctx.input(ctx.stage.inputs_of(cfg)[0]))
    c = ctrl_cost(cfg)
    ctx.log(f"PPO on the learned reward for {cfg.rl.steps} steps (normalisation {cfg.rl.reward_norm}, "
            f"control penalty {c})")
    train_learner(ctx, "rl", model=model, **rl_reward_settings(cfg))


def _eval(ctx: StageContext) -> None:
    cfg, e = ctx.cfg, ctx.cfg.eval
    bc, random = BCPolicy.load(ctx.input("bc")), RandomPolicy(task_spaces(cfg.task)[1])
    policy_stage = get_method(cfg.method).policy_stage
    learned: Any = (PPOPolicy.load(ctx.input(policy_stage), deterministic=e.deterministic)
                    if policy_stage not in (None, "bc") else bc if policy_stage == "bc" else random)
    policies: dict[str, Any] = {"rl": learned, "bc": bc, "random": random}
    mode = "deterministic" if e.deterministic else "stochastic"
    if not isinstance(learned, PPOPolicy):  # the bc and random methods: their policy has one mode
        mode = "deterministic" if learned is bc else "stochastic"
    result: dict[str, Any] = {"episodes": e.episodes, "max_steps": e.max_steps, "policy_mode": mode}
    if isinstance(learned, PPOPolicy):
        other = "rl_deterministic" if not e.deterministic else "rl_stochastic"
        policies[other] = learned.with_mode(not e.deterministic)
    for name, policy in policies.items():
        trajs = collect(cfg.task, policy, e.episodes, ctx.seed, e.max_steps)
        result[name] = tj.summary(trajs)
        ctx.log(f"{name} {result[name]['mean']:.1f} +- {result[name]['std']:.1f} "
                f"(length {result[name]['mean_length']:.0f}, progress {result[name]['mean_progress']:.1f})")
    write_json(ctx.out / "eval.json", result)


__all__ = ["CORE_STAGES", "STAGES", "StageRegistry", "ctrl_cost", "get_stage", "learned_reward", "learner_init",
           "load_demos", "load_pairs", "load_rollouts", "pair_settings", "register", "rl_reward_settings",
           "run_reward_metrics", "train_learner"]
