"""The pipeline, one function per stage, each reading the previous stages from the run folder.

demonstrator -> demos -> bc -> rollouts -> pairs -> reward -> rl -> eval (-> report)

Every function takes the run folder and the resolved :class:`~lerp.config.Config`, skips its work if
the stage already finished with the same config, and returns the stage's folder.
"""

from __future__ import annotations

import hashlib
import time
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from lerp import trajectories as tj
from lerp.analysis import reward_metrics
from lerp.bc import train_bc
from lerp.config import Config, to_dict
from lerp.errors import LerpError
from lerp.policies import BCPolicy, PPOPolicy, RandomPolicy
from lerp.preferences import PairSet, make_pairs
from lerp.reward import RewardModel, train_reward
from lerp.rl import Checkpoints, train_ppo
from lerp.rollouts import collect, noise_curve, noise_rollouts
from lerp.runs import RunFolder, copy_finished_stage, read_json, save_npz, write_json
from lerp.tasks import action_bounds, get_task

STAGES = ("demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward", "rl", "eval")


def stage_seed(seed: int, stage: str) -> int:
    """A seed per stage, so stages draw independent streams from one run seed."""
    return (seed * 1_000_003 + zlib.crc32(stage.encode())) % (2**31 - 1)


def _log(msg: str) -> None:
    print(f"[lerp {time.strftime('%H:%M:%S')}] {msg}", flush=True)


def stage_configs(cfg: Config, demos_file: str | None = None) -> dict[str, tuple[dict[str, Any], list[str]]]:
    """Each stage's config record and the stages it reads (for fingerprints and ``--reuse``)."""
    if demos_file is not None:
        digest = hashlib.sha256(Path(demos_file).read_bytes()).hexdigest()[:16]
        demos_cfg: tuple[dict[str, Any], list[str]] = (
            {"source": "file", "file": str(demos_file), "sha256": digest}, [])
    else:
        demos_cfg = ({"source": "demonstrator", **to_dict(cfg.demos)}, ["demonstrator"])
    return {
        "demonstrator": ({"ppo": to_dict(cfg.ppo), **to_dict(cfg.demonstrator)}, []),
        "demos": demos_cfg,
        "unseen": (to_dict(cfg.unseen), ["demonstrator"]),
        "bc": (to_dict(cfg.bc), ["demos"]),
        "rollouts": (to_dict(cfg.rollouts), ["bc"]),
        "pairs": ({**to_dict(cfg.pairs), "members": cfg.reward.ensemble}, ["rollouts"]),
        # format 2: the model carries out_floor (a format-1 model would be copied by --reuse without it)
        "reward": ({**to_dict(cfg.reward), "format": 2}, ["pairs"]),
        "rl": ({"ppo": to_dict(cfg.ppo), **to_dict(cfg.rl), "curve_deterministic": cfg.eval.deterministic},
               ["reward"]),
        "eval": (to_dict(cfg.eval), ["rl"]),
    }


def ctrl_cost(cfg: Config) -> float:
    return cfg.rl.ctrl_cost if cfg.rl.ctrl_cost >= 0 else get_task(cfg.task).ctrl_cost


def run_demonstrator(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Stage 1: PPO on the true reward, frozen at the first checkpoint whose ground-truth return reaches
    ``demonstrator.target_return`` (or at ``demonstrator.steps``); later checkpoints are kept as the
    better 'unseen' agents."""
    conf, inputs = stage_configs(cfg)["demonstrator"]
    with run.stage("demonstrator", conf, inputs, overwrite) as out:
        if out is not None:
            d = cfg.demonstrator
            target = d.target_return
            _log(f"demonstrator: PPO on the true reward of {cfg.task}, frozen when a checkpoint reaches "
                 f"{target} or at {d.steps} steps, then {d.unseen_steps} more steps")
            seed = stage_seed(cfg.seed, "demonstrator")
            ckpt = Checkpoints(out / "checkpoints", cfg.task, seed, d.checkpoint_every, d.steps, d.unseen_steps,
                               target, cfg.demos.deterministic, tuple(cfg.ppo.net_arch))
            train_ppo(cfg.task, cfg.ppo, d.steps + d.unseen_steps, seed, out, cfg.threads, desc="demonstrator",
                      extra_callbacks=[ckpt])
            frozen = next(c for c in ckpt.saved if c["timesteps"] == ckpt.frozen_at)
            write_json(out / "demonstrator.json", {
                "demonstrator": frozen["checkpoint"], "timesteps": frozen["timesteps"],
                "eval_return": frozen["eval_return"], "target_return": target,
                "reached_target": target is not None and frozen["eval_return"] >= target,
                "checkpoints": ckpt.saved,
                "unseen": [c["checkpoint"] for c in ckpt.saved if c["timesteps"] > frozen["timesteps"]]})
            _log(f"demonstrator: frozen at {frozen['timesteps']} steps, evaluation return {frozen['eval_return']:.1f}")
    return run.stage_dir("demonstrator")


def run_demos(run: RunFolder, cfg: Config, demos_file: str | None = None, overwrite: bool = False) -> Path:
    """Stage 2: demonstrations, recorded with the demonstrator or imported from a user's ``.npz``."""
    spec = get_task(cfg.task)
    conf, inputs = stage_configs(cfg, demos_file)["demos"]
    with run.stage("demos", conf, inputs, overwrite) as out:
        if out is not None:
            if demos_file is not None:
                trajs = tj.load(demos_file, spec.obs_dim, spec.act_dim)
                meta = {"task": cfg.task, "source": str(demos_file)}
            else:
                info = read_json(run.require("demonstrator") / "demonstrator.json")
                policy = PPOPolicy.load(run.stage_dir("demonstrator") / info["demonstrator"],
                                        deterministic=cfg.demos.deterministic)
                _log(f"demos: {cfg.demos.episodes} episodes of the demonstrator ({info['timesteps']} steps)")
                trajs = collect(cfg.task, policy, cfg.demos.episodes, stage_seed(cfg.seed, "demos"),
                                cfg.demos.max_steps)
                meta = {"task": cfg.task, "source": "demonstrator", "checkpoint": info["demonstrator"]}
            tj.save(out / "demos.npz", trajs, meta)
            s = tj.summary(trajs)
            _log(f"demos: mean return {s['mean']:.1f}, best {s['best']:.1f}, mean length {s['mean_length']:.0f}")
    return run.stage_dir("demos")


def run_unseen(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Roll out the demonstrator's checkpoints after the demonstrator: the 'unseen' better agents of the
    reward analysis (Table 2). Writes ``unseen/unseen.npz`` when there are such checkpoints."""
    conf, inputs = stage_configs(cfg)["unseen"]
    with run.stage("unseen", conf, inputs, overwrite) as out:
        if out is not None:
            info = read_json(run.require("demonstrator") / "demonstrator.json")
            trajs: list[tj.Trajectory] = []
            for k, ckpt in enumerate(info["unseen"]):
                policy = PPOPolicy.load(run.stage_dir("demonstrator") / ckpt, cfg.unseen.deterministic)
                trajs += collect(cfg.task, policy, cfg.unseen.episodes, stage_seed(cfg.seed, "unseen") + 1000 * k)
            if trajs:
                tj.save(out / "unseen.npz", trajs, {"task": cfg.task, "source": "demonstrator checkpoints",
                                                     "checkpoints": info["unseen"]})
                _log(f"unseen: {len(trajs)} episodes of {len(info['unseen'])} later checkpoints, returns "
                     f"{min(t.ret for t in trajs):.0f} .. {max(t.ret for t in trajs):.0f}")
            write_json(out / "unseen.json", {"checkpoints": info["unseen"], "episodes": len(trajs)})
    return run.stage_dir("unseen")


def load_demos(run: RunFolder) -> list[tj.Trajectory]:
    spec = get_task(run.task)
    return tj.load(run.require("demos") / "demos.npz", spec.obs_dim, spec.act_dim)


def run_bc(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Stage 3: behavioural cloning with early stopping."""
    conf, inputs = stage_configs(cfg)["bc"]
    with run.stage("bc", conf, inputs, overwrite) as out:
        if out is not None:
            demos = load_demos(run)
            low, high = action_bounds(cfg.task)
            torch.set_num_threads(cfg.threads)
            policy, info = train_bc(demos, cfg.bc, low, high, stage_seed(cfg.seed, "bc"))
            policy.save(out)
            write_json(out / "training.json", info)
            _log(f"bc: {info['epochs']} epochs, best validation MSE {info['best_val_mse']:.4f}")
    return run.stage_dir("bc")


def run_rollouts(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Stage 4: noise-injected rollouts of BC (eq. 10), plus held-out ones for analysis."""
    conf, inputs = stage_configs(cfg)["rollouts"]
    with run.stage("rollouts", conf, inputs, overwrite) as out:
        if out is not None:
            r = cfg.rollouts
            policy = BCPolicy.load(run.require("bc"))
            seed = stage_seed(cfg.seed, "rollouts")
            _log(f"rollouts: {len(r.noise_levels)} noise levels x {r.episodes_per_level} (+{r.heldout_per_level} "
                 "held out)")
            train = noise_rollouts(cfg.task, policy, r.noise_levels, r.episodes_per_level, seed, r.max_steps)
            held = noise_rollouts(cfg.task, policy, r.noise_levels, r.heldout_per_level, seed + 7, r.max_steps,
                                  desc="held-out") if r.heldout_per_level > 0 else []
            tj.save(out / "rollouts.npz", train, {"task": cfg.task, "split": "train"})
            if held:
                tj.save(out / "heldout.npz", held, {"task": cfg.task, "split": "heldout"})
            curve = noise_curve(train)
            write_json(out / "noise_curve.json", curve)
            _log("rollouts: return by eta " + ", ".join(f"{c['eta']:.2f}:{c['mean_return']:.0f}" for c in curve))
    return run.stage_dir("rollouts")


def load_rollouts(run: RunFolder, split: str = "rollouts") -> list[tj.Trajectory]:
    spec = get_task(run.task)
    path = run.require("rollouts") / f"{split}.npz"
    return tj.load(path, spec.obs_dim, spec.act_dim) if path.exists() else []


def run_pairs(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Stage 5: ranked snippet pairs with their noise labels (train per member, validation, test)."""
    conf, inputs = stage_configs(cfg)["pairs"]
    with run.stage("pairs", conf, inputs, overwrite) as out:
        if out is not None:
            p = cfg.pairs
            rng = np.random.default_rng(stage_seed(cfg.seed, "pairs"))
            train_trajs, held = load_rollouts(run), load_rollouts(run, "heldout")
            kw = {"snippet_len": p.snippet_len, "min_eta_gap": p.min_eta_gap, "progress_prior": p.progress_prior,
                  "absorbing": p.absorbing}
            members = [make_pairs(train_trajs, p.pairs_per_member, rng=rng, member=m, **kw)  # type: ignore[arg-type]
                       for m in range(cfg.reward.ensemble)]
            train = PairSet.concat(members)
            val = make_pairs(train_trajs, p.val_pairs, rng=rng, **kw)  # type: ignore[arg-type]
            arrays = {**train.arrays("train_"), **val.arrays("val_")}
            if held and p.test_pairs > 0:
                arrays.update(make_pairs(held, p.test_pairs, rng=rng, **kw).arrays("test_"))  # type: ignore[arg-type]
            save_npz(out / "pairs.npz", arrays)
            write_json(out / "pairs.json", {"train": len(train), "val": len(val),
                                            "test": int(len(arrays.get("test_better", []))),
                                            "train_refers_to": "rollouts/rollouts.npz",
                                            "test_refers_to": "rollouts/heldout.npz"})
    return run.stage_dir("pairs")


def load_pairs(run: RunFolder) -> dict[str, PairSet]:
    with np.load(run.require("pairs") / "pairs.npz", allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    return {split: PairSet.from_arrays(arrays, f"{split}_") for split in ("train", "val", "test")
            if f"{split}_better" in arrays}


def run_reward(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Stage 6: the reward ensemble, trained with ``reward.objective``; reward-inference metrics."""
    conf, inputs = stage_configs(cfg)["reward"]
    with run.stage("reward", conf, inputs, overwrite) as out:
        if out is not None:
            spec = get_task(cfg.task)
            pairs = load_pairs(run)
            trajs = load_rollouts(run)
            torch.set_num_threads(cfg.threads)
            _log(f"reward: {cfg.reward.ensemble} x {cfg.reward.hidden} MLPs, objective {cfg.reward.objective}, "
                 f"{len(pairs['train'])} training pairs")
            model, info = train_reward(trajs, pairs["train"], pairs["val"], cfg.reward, spec.obs_dim,
                                       spec.act_dim, stage_seed(cfg.seed, "reward"))
            model.save(out)
            write_json(out / "training.json", info)
            metrics = reward_metrics(model, load_rollouts(run, "heldout"), pairs["test"],
                                     load_demos(run), eta_floor=cfg.reward.eta_floor) \
                if "test" in pairs else {}
            write_json(out / "metrics.json", metrics)
            _log("reward: " + ", ".join(f"{k} {v:.3f}" for k, v in metrics.items() if isinstance(v, float)))
    return run.stage_dir("reward")


def run_rl(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Stage 7: PPO on the learned reward; the learner never sees the true reward."""
    conf, inputs = stage_configs(cfg)["rl"]
    with run.stage("rl", conf, inputs, overwrite) as out:
        if out is not None:
            model = RewardModel.load(run.require("reward"))
            c = ctrl_cost(cfg)
            _log(f"rl: PPO on the learned reward for {cfg.rl.steps} steps (normalisation {cfg.rl.reward_norm}, "
                 f"control penalty {c})")
            ppo, venv, cb = train_ppo(cfg.task, cfg.ppo, cfg.rl.steps, stage_seed(cfg.seed, "rl"), out,
                                      cfg.threads, model=model, reward_norm=cfg.rl.reward_norm, ctrl_cost=c,
                                      ensemble_penalty=cfg.rl.ensemble_penalty,
                                      eval_every=cfg.rl.curve_every, eval_episodes=cfg.rl.curve_episodes,
                                      desc="rl", deterministic_eval=cfg.eval.deterministic)
            PPOPolicy.save_from(out, ppo, venv, tuple(cfg.ppo.net_arch), {"timesteps": int(ppo.num_timesteps)})
            write_json(out / "train_episodes.json", {"true_return_last20": list(cb.true_returns),
                                                     "learned_return_last20": list(cb.learned_returns)})
    return run.stage_dir("rl")


def run_eval(run: RunFolder, cfg: Config, overwrite: bool = False) -> Path:
    """Stage 8: ground-truth returns of the final policy, BC and a random policy."""
    conf, inputs = stage_configs(cfg)["eval"]
    with run.stage("eval", conf, inputs, overwrite) as out:
        if out is not None:
            e = cfg.eval
            seed = stage_seed(cfg.seed, "eval")
            low, high = action_bounds(cfg.task)
            policies: dict[str, Any] = {
                "rl": PPOPolicy.load(run.require("rl"), deterministic=e.deterministic),
                "bc": BCPolicy.load(run.require("bc")),
                "random": RandomPolicy(low, high),
            }
            result: dict[str, Any] = {"episodes": e.episodes,
                                      "policy_mode": "deterministic" if e.deterministic else "stochastic"}
            other = "rl_deterministic" if not e.deterministic else "rl_stochastic"
            policies[other] = policies["rl"].with_mode(not e.deterministic)
            for name, policy in policies.items():
                trajs = collect(cfg.task, policy, e.episodes, seed)
                result[name] = tj.summary(trajs)
                _log(f"eval: {name} {result[name]['mean']:.1f} +- {result[name]['std']:.1f} "
                     f"(length {result[name]['mean_length']:.0f}, progress {result[name]['mean_progress']:.1f} m)")
            write_json(out / "eval.json", result)
    return run.stage_dir("eval")


STAGE_FUNCS: dict[str, Callable[..., Path]] = {
    "demonstrator": run_demonstrator, "demos": run_demos, "unseen": run_unseen, "bc": run_bc, "rollouts": run_rollouts,
    "pairs": run_pairs, "reward": run_reward, "rl": run_rl, "eval": run_eval,
}


def run_all(out: str | Path, cfg: Config, overwrite: bool = False, reuse: str | Path | None = None,
            demos_file: str | None = None, until: str | None = None) -> dict[str, Any]:
    """Run every stage (skipping finished ones) and write the report; returns ``report.json``'s content.

    With ``until`` the run stops after that stage (e.g. ``"reward"`` for a reward-inference study that
    needs no RL); the report then holds what is there."""
    if until is not None and until not in STAGES:
        raise LerpError(f"unknown stage {until!r}; stages: {', '.join(STAGES)}")
    from lerp.report import write_report

    run = RunFolder(out, cfg.task, cfg.seed)
    confs = stage_configs(cfg, demos_file)
    for name in STAGES:
        if name in ("demonstrator", "unseen") and demos_file is not None:
            continue
        if reuse is not None and not run.is_done(name):
            conf, inputs = confs[name]
            if all(run.is_done(s) for s in inputs):
                fp = run.record(name, conf, inputs)["fingerprint"]
                if copy_finished_stage(Path(reuse), run, name, fp):
                    _log(f"{name}: reused from {reuse}")
        if name == "demos":
            run_demos(run, cfg, demos_file, overwrite)
        else:
            STAGE_FUNCS[name](run, cfg, overwrite)
        write_json(run.root / "config.json", to_dict(cfg))
        if name == until:
            break
    report = write_report(run, cfg)
    return report
