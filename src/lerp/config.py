"""Configuration: one dataclass per pipeline stage, presets, and their resolution.

Every field documents itself (``metadata["help"]``); the CLI turns each field into an option.
A config is resolved as: dataclass defaults -> preset values (which may depend on the task) ->
explicit overrides. The resolved config of each stage is written beside its artifacts.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any

from lerp.data.pairs import DEFAULT_ETA_FLOOR
from lerp.devices import check_device
from lerp.envs import families, family_of, get_task, task_spaces
from lerp.envs.base import is_discrete
from lerp.errors import LerpError
from lerp.pipeline.method import get_method, methods
from lerp.rewards.objectives import get_objective
from lerp.rewards.reward_norms import REWARD_NORMS


def setting(default: Any, help: str, added: bool = False,  # noqa: A002 - 'help' mirrors argparse
            revised: dict[Any, Any] | None = None) -> Any:
    """A config field that documents itself: its ``help`` becomes the CLI option's help (sections here and a
    method's own ``options`` dataclass alike).

    ``added=True`` marks a setting added after run folders already existed: it enters a stage's fingerprint
    only when set away from its default (:func:`fingerprint_view`), so adding it leaves every finished stage
    made before it valid. Its default must then be what the code did before the setting existed.

    ``revised`` maps values whose meaning a change of the code altered to what a fingerprint records for them
    instead (``{"bfloat16": "bfloat16/features"}``), so that stages made before the change are not taken as
    finished by the code after it, while the other values' stages stay valid."""
    return field(default=default, metadata={"help": help, "added": added, "revised": revised or {}})


_f = setting


@dataclass(frozen=True)
class PPOConfig:
    """Stable-Baselines3 PPO settings (MuJoCo defaults of the reference unless noted)."""

    n_envs: int = _f(8, "parallel environments (DummyVecEnv; 16 x 128 is 1.2-1.35x faster, not the default: "
                     "results/perf-check.md)")
    n_steps: int = _f(256, "steps per environment per rollout (8 x 256 = 2048, the reference's rollout)")
    batch_size: int = _f(256, "minibatch size (reference: 64; 256 is 4x faster on CPU)")
    n_epochs: int = _f(10, "optimisation epochs per rollout")
    learning_rate: float = _f(3e-4, "Adam learning rate, linearly decayed to 0")
    gamma: float = _f(0.99, "discount factor")
    gae_lambda: float = _f(0.95, "GAE lambda")
    clip_range: float = _f(0.2, "PPO clip range")
    ent_coef: float = _f(0.0, "entropy bonus")
    net_arch: tuple[int, ...] = _f((64, 64), "hidden sizes of policy and value MLPs")
    norm_obs: bool = _f(True, "VecNormalize observations")
    norm_reward: bool = _f(True, "VecNormalize rewards (scaling by the running return std)")
    precision: str = setting("float32", "arithmetic of PPO's updates: float32, bfloat16 (the CNN of image "
                             "observations under torch autocast in the gradient steps; heads, distribution and losses "
                             "stay float32), or auto (bfloat16 where there is a CNN and the CPU does bfloat16 "
                             "natively); rollouts and evaluation stay float32", added=True,
                             revised={"bfloat16": "bfloat16/features", "auto": "auto/features"})


@dataclass(frozen=True)
class DemonstratorConfig:
    """Stage 1: a partially trained PPO agent on the ground-truth reward."""

    steps: int = _f(300_000, "most PPO steps before the demonstrator is frozen")
    target_return: float | None = _f(None, "freeze at the first checkpoint whose ground-truth return reaches this "
                                     "(task preset; none: freeze at `steps`)")
    unseen_steps: int = _f(0, "further PPO steps after the demonstrator, checkpointed as better 'unseen' agents")
    checkpoint_every: int = _f(10_240, "save and evaluate a checkpoint every this many steps")
    checkpoint_episodes: int = _f(3, "ground-truth episodes that score a checkpoint (the freeze test)", added=True)
    checkpoint_max_steps: int = _f(1000, "steps per episode of a checkpoint's score (task preset: Atari scores full "
                                   "games)", added=True)
    confirm_episodes: int = _f(0, "a checkpoint that reaches the target is scored over this many more episodes "
                               "(other starts) and freezes only if its mean over all of them still reaches it (0: "
                               "the first score decides; task preset)", added=True)
    episodic_life: bool = _f(False, "the demonstrator's PPO ends a training episode at a lost life and the game goes "
                             "on from there (Stable-Baselines3's EpisodicLifeEnv, as the reference's PPO trained); "
                             "its checkpoints are still scored over full games. Games with lives only", added=True)
    clip_reward: bool = _f(False, "the demonstrator's PPO trains on the sign of each step's true reward (-1, 0 or 1, "
                           "baselines' ClipRewardEnv, as the reference's PPO trained on Atari); its checkpoints are "
                           "still scored on the true reward", added=True)


@dataclass(frozen=True)
class DemosConfig:
    """Stage 2: demonstrations recorded with the demonstrator."""

    episodes: int = _f(5, "number of demonstrations")
    deterministic: bool = _f(True, "demonstrator acts with its mean action (False: samples)")
    max_steps: int = _f(1000, "episode length cap (the paper: 1000)")


@dataclass(frozen=True)
class UnseenConfig:
    """Unseen trajectories: the demonstrator's later, better checkpoints rolled out (for the analysis)."""

    episodes: int = _f(2, "episodes per checkpoint after the demonstrator")
    deterministic: bool = _f(True, "checkpoints act with their mean action")


@dataclass(frozen=True)
class BCConfig:
    """Stage 3: behavioural cloning with early stopping on a held-out split."""

    hidden: tuple[int, ...] = _f((256, 256, 256, 256), "hidden sizes (reference: 4 x 256)")
    learning_rate: float = _f(1e-3, "Adam learning rate")
    weight_decay: float = _f(1e-3, "L2 penalty (reference: 1e-3)")
    batch_size: int = _f(128, "minibatch size")
    max_epochs: int = _f(200, "epoch cap")
    patience: int = _f(10, "epochs without validation improvement before stopping")
    val_fraction: float = _f(0.2, "fraction of demonstration steps held out (by episode when possible)")
    sample: bool = _f(False, "discrete actions: BC samples from its softmax instead of acting greedily (the "
                      "reference's greedy BC of a demonstrator that still acts nearly at random is one fixed "
                      "action, which noise then improves: results/atari-quick.md)", added=True)
    candidates: int = _f(1, "BC networks trained, each on its own seed and held-out split (candidate 0 is the one a "
                         "single-candidate run trains); with more than one, the run keeps the candidate whose "
                         "noise-free rollouts' states lie nearest the demonstrations' states (an RBF-kernel MMD on "
                         "states standardised by the demonstrations: no reward is read). Vector observations only "
                         "(a lever of results/levers.md, not a preset)", added=True)
    candidate_episodes: int = _f(3, "noise-free rollouts per candidate that the selection compares with the "
                              "demonstrations (as long as the longest demonstration)", added=True)


@dataclass(frozen=True)
class RolloutsConfig:
    """Stage 4: noise-injected rollouts of BC, eq. (10): pi_eta = eta U + (1 - eta) pi_0."""

    noise_levels: tuple[float, ...] = _f(tuple(round(0.05 * i, 2) for i in range(20)),
                                         "noise levels eta (the paper: 0.00, 0.05, ..., 0.95)")
    episodes_per_level: int = _f(5, "training rollouts per level (the paper: 10)")
    heldout_per_level: int = _f(2, "extra rollouts per level kept out of training (for analysis)")
    max_steps: int = _f(1000, "episode length cap")
    demos_at_zero: bool = _f(False, "the demonstrations stand in for BC's training rollouts at eta = 0 (they are "
                             "samples of pi_0 itself, where BC may not imitate it); needs 0.0 among the levels; the "
                             "other levels' rollouts and the held-out ones are unchanged (a lever of "
                             "results/levers.md, not a preset)", added=True)
    noise_hold: int = _f(1, "steps each uniform action of the noise is held (1: eq. (10)'s noise; k > 1: a "
                         "segment of k steps of one uniform action starts with the probability that keeps a share "
                         "eta of the actions uniform, which drives the joints into held postures one-step noise "
                         "never reaches; a lever of results/levers.md, not a preset)", added=True)
    precision: str = _f("float32", "arithmetic of BC's forward pass in the rollouts: float32, bfloat16 (a bfloat16 "
                        "copy of the network, the numbers of torch autocast: 2-3x faster for a CNN on CPUs "
                        "with AMX; the rollouts are noise-injected data, BC's own evaluation stays float32) or "
                        "auto (bfloat16 where the CPU supports it)",
                        added=True)


@dataclass(frozen=True)
class PairsConfig:
    """Stage 5: ranked snippet pairs carrying their noise labels."""

    pairs_per_member: int = _f(5000, "training pairs per ensemble member (the paper: 5000)")
    val_pairs: int = _f(500, "validation pairs (early stopping), from the training rollouts")
    test_pairs: int = _f(1200, "test pairs from the held-out rollouts (preference accuracy)")
    snippet_len: int = _f(50, "snippet length (shorter when an episode is shorter)")
    min_eta_gap: float = _f(0.05, "smallest |eta_i - eta_j| of a pair (task preset: 0.3, D-REX's value, where "
                            "episodes end at a fall)")
    progress_prior: bool = _f(True, "the better snippet starts no earlier than the worse one (task preset: "
                              "off where episodes end at a fall)")
    absorbing: bool = _f(True, "snippets may run into a fall (terminated episode), counted as reward 0 after it")
    snippet_len_max: int = _f(0, "longest snippet: each pair draws its snippets' length uniformly from snippet_len "
                              "to this (0: every pair snippet_len; the D-REX Atari reference: 50 to 200, the "
                              "Atari paper preset)", added=True)
    snippet_stride: int = _f(1, "a snippet takes every this-many-th state, so it spans (snippet_len - 1) * stride + 1 "
                             "steps (the D-REX Atari reference: 4; not a preset: on Kung Fu Master it did not help "
                             "the learner, results/atari-quick.md)", added=True)
    test_min_eta_gap: float | None = _f(None, "smallest |eta_i - eta_j| of a test pair (none: min_eta_gap, as the "
                                        "training pairs; 0 lets Figure 2's 'similar' pairs be as close as the "
                                        "levels allow)", added=True)
    test_progress_prior: bool | None = _f(None, "progress_prior for the test pairs (none: as the training pairs; "
                                          "off measures accuracy without the start-time cue)", added=True)


@dataclass(frozen=True)
class RewardConfig:
    """Stage 6: the reward model, an ensemble of MLPs trained with a preference objective."""

    objective: str = _f("lerp", "preference objective: drex (eq. 11), lerp (eq. 14), lerp-l (linear weight) or less "
                        "(`lerp methods` lists them)")
    eta_floor: float = _f(DEFAULT_ETA_FLOOR, "eta below this is raised to it before log (log 0 = -inf)")
    ensemble: int = _f(3, "ensemble members; their outputs are averaged")
    hidden: tuple[int, ...] = _f((256, 256), "hidden sizes (empty: a linear reward)")
    linear_term: bool = _f(False, "add a linear function of the standardised, clamped input to each member's MLP "
                           "(vectors only; a lever of results/levers.md, not a preset)", added=True)
    use_actions: bool = _f(False, "reward on (state, action) instead of state")
    standardize_obs: bool = _f(True, "standardise inputs with the rollouts' mean/std")
    clip_inputs: bool = _f(True, "clamp inputs to the range seen in training (no reward for extrapolation)")
    ignore_obs: str = _f("", "observation entries the reward does not read, as start:stop ranges, e.g. 27:105 "
                         "(Ant-v5's contact forces, which Ant-v2 reads as zeros under mujoco-py 2.x); their "
                         "standardised input is held at 0, so the reward is the same whatever they are (vectors "
                         "only; the reward of lerp, drex, lerp-l, less and ssrr, not a discriminator; empty: every "
                         "entry; Ant-v5's quick preset: 5:13,27:105)", added=True)
    learning_rate: float = _f(1e-4, "Adam learning rate (reference: 1e-4)")
    weight_decay: float = _f(1e-2, "L2 penalty (reference: 1e-2)")
    batch_size: int = _f(64, "pairs per optimiser step (reference: 64)")
    precision: str = _f("auto", "arithmetic of the training matmuls: bfloat16 (torch autocast; 2-3x faster where "
                        "the CPU has AMX/AVX512-BF16, far slower where it has not), float32, or auto (bfloat16 where "
                        "the CPU supports it, else float32; the one used is in reward/training.json)")
    max_updates: int = _f(3000, "optimiser steps per member (reference: 3000)")
    eval_every: int = _f(100, "optimiser steps between validation checks")
    patience: int = _f(8, "validation checks without improvement before stopping")
    draw: int = _f(0, "which draw of the reward's random numbers (initialisation, minibatch order) on the same "
                   "pairs: 0 is the run seed's own; another value retrains it afresh, for measuring how much of "
                   "an outcome is the reward's chance (results/levers.md)", added=True)


@dataclass(frozen=True)
class RLConfig:
    """Stage 7: PPO on the learned reward; the ground truth is hidden from the learner."""

    steps: int = _f(600_000, "PPO steps (task preset; the paper: about 10M)")
    reward_norm: str = _f("scale", "learned reward per member: scale (divided by its std on the training data), "
                          "fixed (minus the training mean, then divided), floor (minus its mean on the noisiest "
                          "rollouts, then divided), running (running mean/std of the "
                          "learner's states, clip 100, as D-REX), sigmoid (of the raw output, D-REX on Atari), "
                          "sigmoid-fixed (sigmoid of the fixed one), or none")
    ensemble_penalty: float = _f(0.0, "subtract this times the members' std (pessimism where they disagree)")
    ctrl_cost: float = _f(-1.0, "control penalty c * sum(a^2); negative = the task's preset value")
    curve_every: int = _f(50_000, "steps between ground-truth evaluations (learning curve)")
    curve_episodes: int = _f(3, "episodes per learning-curve point")
    learner_init: str = _f("scratch", "the learner's starting policy: scratch (PPO's own initialisation) or bc "
                           "(the PPO actor regressed on BC's actions at the demonstrations' states, the observation "
                           "normaliser started from those states; the critic is untouched). Task preset: bc at the "
                           "quick preset on the MuJoCo tasks that end at a fall, scratch elsewhere (the smoke preset, "
                           "a check that every stage runs, and the paper preset, the paper's protocol)", added=True)
    learner_log_std: float = _f(-1.0, "with learner_init bc: the log std the learner's Gaussian starts from (PPO's "
                                "own initialisation is 0: a std of 1 on actions in [-1, 1] hides the BC policy)",
                                added=True)
    critic_warmup: int = _f(0, "with learner_init bc: PPO's first this many rollouts train the critic alone, the "
                            "cloned actor held (its first advantages come from a random critic); 0: the actor "
                            "moves from the first update", added=True)
    learner_anchor: float = _f(0.0, "with learner_init bc: PPO's loss gains this weight times KL(cloned actor || "
                               "actor) on the rollout's states, the weight decaying linearly to 0 over "
                               "learner_anchor_steps steps (kickstarting); 0: none", added=True)
    learner_anchor_steps: int = _f(200_000, "with learner_anchor: the steps over which its weight decays to 0",
                                   added=True)
    draw: int = _f(0, "which draw of the learner's random numbers (PPO's initialisation, actions, environment "
                   "resets) on the same reward: 0 is the run seed's own; another value trains the learner afresh, "
                   "for measuring how much of an outcome is PPO's chance", added=True)
    learner_episodic_life: bool = _f(False, "the learner's PPO ends a training episode at a lost life and the game "
                                     "goes on from there (Stable-Baselines3's EpisodicLifeEnv, as the reference's "
                                     "learners trained); its learning curve and evaluation stay full games. Games "
                                     "with lives only", added=True)
    target_kl: float | None = _f(None, "the learner's PPO stops a rollout's epochs once an update's approx_kl passes "
                                 "1.5 x this (SB3's target_kl; none: every epoch, the reference; the demonstrator is "
                                 "untouched). The paper preset's 32 minibatches run hot on HalfCheetah: "
                                 "results/ppo-stability.md", added=True)


@dataclass(frozen=True)
class EvalConfig:
    """Stage 8: ground-truth evaluation of the final policy, BC and a random policy."""

    episodes: int = _f(10, "evaluation episodes per policy (reference: 20)")
    max_steps: int = _f(1000, "episode length cap (task preset)")
    deterministic: bool = _f(False, "PPO policy acts with its mean action (default: samples, as the D-REX "
                             "reference evaluated; the other mode is reported beside it)")


@dataclass(frozen=True)
class Config:
    """A whole run. ``task``, ``method``, ``seed`` and ``preset`` identify it; the rest configures stages."""

    task: str = "HalfCheetah-v5"
    seed: int = 0
    preset: str = "quick"
    threads: int = 1
    device: str = "auto"
    """Where the networks train (:mod:`lerp.devices`): how a run computes, like ``threads``, so in no fingerprint."""
    method: str = "lerp"
    ppo: PPOConfig = PPOConfig()
    demonstrator: DemonstratorConfig = DemonstratorConfig()
    demos: DemosConfig = DemosConfig()
    unseen: UnseenConfig = UnseenConfig()
    bc: BCConfig = BCConfig()
    rollouts: RolloutsConfig = RolloutsConfig()
    pairs: PairsConfig = PairsConfig()
    reward: RewardConfig = RewardConfig()
    rl: RLConfig = RLConfig()
    eval: EvalConfig = EvalConfig()
    method_options: Any = None
    """The method's own settings (its ``Method.options`` dataclass), None for the preference methods."""


SECTIONS = ("ppo", "demonstrator", "demos", "unseen", "bc", "rollouts", "pairs", "reward", "rl", "eval")
PRESETS = ("smoke", "quick", "paper")


def _preset_overrides(preset: str, task: str) -> dict[str, dict[str, Any]]:
    spec = get_task(task)
    over: dict[str, dict[str, Any]] = {
        "demonstrator": {"steps": spec.demonstrator_steps[preset], "target_return": spec.demonstrator_target},
        "rl": {"steps": spec.rl_steps[preset], "ctrl_cost": spec.ctrl_cost,
               "learner_init": spec.learner_init if preset == "quick" else "scratch"},
        "pairs": {"progress_prior": not spec.terminates, "min_eta_gap": 0.3 if spec.terminates else 0.05},
        "demos": {"max_steps": spec.max_steps},
        "rollouts": {"max_steps": spec.max_steps},
        "eval": {"max_steps": spec.max_steps},
    }
    if preset == "smoke":
        over["ppo"] = {"n_envs": 2, "n_steps": 256, "batch_size": 128, "n_epochs": 2}
        over["demonstrator"].update(unseen_steps=512, checkpoint_every=1024, target_return=None)
        over["demos"] = {"episodes": 2, "max_steps": 100}
        over["eval"] = {"max_steps": 100, "episodes": 2}
        over["unseen"] = {"episodes": 3}
        over["bc"] = {"hidden": (32, 32), "max_epochs": 5, "patience": 2}
        over["rollouts"] = {"noise_levels": (0.0, 0.25, 0.5, 0.75, 1.0), "episodes_per_level": 2,
                            "heldout_per_level": 1, "max_steps": 100}
        over["pairs"].update(pairs_per_member=64, val_pairs=32, test_pairs=36, snippet_len=20)
        over["reward"] = {"ensemble": 2, "hidden": (32, 32), "max_updates": 40, "eval_every": 10,
                          "batch_size": 16}
        over["rl"].update(curve_every=1024, curve_episodes=1)
    if preset == "quick":
        over["demonstrator"]["unseen_steps"] = 0
        over["pairs"]["pairs_per_member"] = 3000
        over["reward"] = {"max_updates": 1000, "patience": 5}
    if preset == "paper":
        over["ppo"] = {"batch_size": 64}
        over["demonstrator"]["unseen_steps"] = 500_000
        over["rollouts"].update(episodes_per_level=10, heldout_per_level=3)
        over["rl"].update(curve_every=250_000, curve_episodes=5)
        over["eval"]["episodes"] = 20
    for section, values in spec.preset_overrides.get(preset, {}).items():  # the family's own settings
        over.setdefault(section, {}).update(values)
    return over


def resolve(task: str = "HalfCheetah-v5", preset: str = "quick", seed: int = 0,
            overrides: dict[str, dict[str, Any]] | None = None, threads: int = 1,
            method: str | None = None, device: str = "auto") -> Config:
    """Build a :class:`Config` from a task, a preset, a method and ``{section: {field: value}}`` overrides.

    For a preference method (``lerp``, ``drex``, ...) the method is its objective: ``method="drex"`` and
    ``overrides={"reward": {"objective": "drex"}}`` are the same run; naming both differently is an error.
    """
    if preset not in PRESETS:
        raise LerpError(f"unknown preset {preset!r}; choose one of {', '.join(PRESETS)}")
    spec = get_task(task)
    overrides = {k: dict(v) for k, v in (overrides or {}).items()}
    method_sections = {mm.section: mm for mm in methods().values() if mm.options is not None}
    unknown_sections = set(overrides) - set(SECTIONS) - set(method_sections)
    if unknown_sections:
        raise LerpError(f"unknown config section(s) {', '.join(sorted(unknown_sections))}; "
                        f"sections: {', '.join((*SECTIONS, *method_sections))}")
    objective = overrides.get("reward", {}).get("objective")
    m = get_method(method if method is not None else (objective or "lerp"))
    if m.vector_only and families()[spec.family].image_observations:
        raise LerpError(f"method {m.name!r} does not run on {spec.name}'s image observations: {m.vector_only}")
    for section in set(overrides) & set(method_sections):
        if section != m.section and overrides[section]:
            raise LerpError(f"--{section.replace('_', '-')}-... options belong to method "
                            f"{method_sections[section].name!r}, not to this run's method {m.name!r}")
    if m.objective is not None:
        if objective is not None and objective != m.objective:
            raise LerpError(f"method {m.name!r} trains with objective {m.objective!r}, not {objective!r}; "
                            "give one of --method and --objective")
        overrides.setdefault("reward", {})["objective"] = m.objective
    merged = _preset_overrides(preset, task)
    for section, name, value in m.defaults:
        merged.setdefault(section, {})[name] = value
    for section, values in overrides.items():
        merged.setdefault(section, {}).update(values)
    base = Config()
    parts: dict[str, Any] = {}
    for section in SECTIONS:
        sub = getattr(base, section)
        known = {f.name for f in fields(sub)}
        values = merged.get(section, {})
        unknown = set(values) - known
        if unknown:
            raise LerpError(f"unknown option(s) for {section}: {', '.join(sorted(unknown))}")
        parts[section] = dataclasses.replace(sub, **values)
    options = None
    if m.options is not None:
        values = {**(m.preset_options(preset, spec) if m.preset_options else {}), **overrides.get(m.section, {})}
        known = {f.name for f in fields(m.options)}
        unknown = set(values) - known
        if unknown:
            raise LerpError(f"unknown option(s) for {m.section}: {', '.join(sorted(unknown))}")
        options = m.options(**values)
        check = getattr(options, "check", None)
        if check is not None:
            check()
    cfg = Config(task=spec.name, seed=seed, preset=preset, threads=threads, device=device, method=m.name, **parts,
                 method_options=options)
    validate(cfg)
    return cfg


def require_at_least_one(settings: Any, *names: str) -> None:
    """Refuse any of the named fields of ``settings`` below 1, naming it (used by methods' own settings)."""
    for name in names:
        if getattr(settings, name) < 1:
            raise LerpError(f"{name} must be at least 1, got {getattr(settings, name)}")


def _check_numbers(name: str, settings: Any) -> None:
    """Every float setting of ``settings`` (a section or a method's options) finite, and every size in a tuple
    of ints (hidden layers) at least 1, naming the field."""
    for f in fields(settings):
        value = getattr(settings, f.name)
        for v in value if isinstance(value, tuple) else (value,):
            if isinstance(v, float) and not math.isfinite(v):
                raise LerpError(f"{name}.{f.name} must be a finite number, got {v}")
            if isinstance(value, tuple) and isinstance(v, int) and not isinstance(v, bool) and v < 1:
                raise LerpError(f"{name}.{f.name}: every size must be at least 1, got {v}")


def ignored_obs(spec: str, obs_dim: int) -> list[int]:
    """The observation entries named by ``reward.ignore_obs`` (comma-separated ``start:stop`` ranges, stop
    excluded, or single indices), sorted; a range outside ``[0, obs_dim)`` or an empty one is an error."""
    out: set[int] = set()
    for part in filter(None, (p.strip() for p in spec.split(","))):
        try:
            lo, hi = (int(x) for x in part.split(":")) if ":" in part else (int(part), int(part) + 1)
        except ValueError:
            raise LerpError(f"reward.ignore_obs: {part!r} is not start:stop or an index") from None
        if not 0 <= lo < hi <= obs_dim:
            raise LerpError(f"reward.ignore_obs: {part!r} is not a non-empty range within the observation's "
                            f"{obs_dim} entries")
        out.update(range(lo, hi))
    if len(out) == obs_dim:
        raise LerpError(f"reward.ignore_obs leaves the reward no observation entry to read (all {obs_dim})")
    return sorted(out)


def validate(cfg: Config) -> None:
    """Reject values that would fail deep inside a library or give a meaningless run, naming the field."""
    for section in SECTIONS:
        _check_numbers(section, getattr(cfg, section))
    if cfg.method_options is not None:
        _check_numbers(cfg.method, cfg.method_options)
    get_objective(cfg.reward.objective)
    check_device(cfg.device)  # the name only: whether this machine has it is asked when a stage is to run
    levels = cfg.rollouts.noise_levels
    for eta in levels:
        if not 0.0 <= eta <= 1.0:
            raise LerpError(f"noise level {eta} is outside [0, 1]")
    if len(set(levels)) != len(levels):
        dup = sorted({e for e in levels if levels.count(e) > 1})
        raise LerpError(f"noise level(s) {', '.join(map(str, dup))} given more than once")
    if len(set(levels)) < 2:
        raise LerpError("at least two distinct noise levels are needed to rank rollouts")
    if cfg.rl.reward_norm not in REWARD_NORMS:
        raise LerpError(f"unknown reward_norm {cfg.rl.reward_norm!r}; choose one of {', '.join(REWARD_NORMS)}")
    if cfg.rl.learner_init not in ("scratch", "bc"):
        raise LerpError(f"unknown rl.learner_init {cfg.rl.learner_init!r}; choose scratch or bc")
    if cfg.rl.critic_warmup < 0:
        raise LerpError(f"rl.critic_warmup counts PPO rollouts: 0 or more, not {cfg.rl.critic_warmup}")
    if cfg.rl.learner_anchor < 0 or cfg.rl.learner_anchor_steps <= 0:
        raise LerpError("rl.learner_anchor is a weight (0 or more) and rl.learner_anchor_steps a number of steps "
                        f"(1 or more), not {cfg.rl.learner_anchor} and {cfg.rl.learner_anchor_steps}")
    if cfg.rl.learner_anchor and cfg.rl.learner_init != "bc":
        raise LerpError("rl.learner_anchor pulls the learner toward the actor it was cloned from: it needs "
                        f"learner_init bc (this run's is {cfg.rl.learner_init}; --learner-init bc)")
    for name, draw in (("reward.draw", cfg.reward.draw), ("rl.draw", cfg.rl.draw)):
        if draw < 0:
            raise LerpError(f"{name} must be 0 (the run seed's own draw) or a positive draw number, not {draw}")
    if cfg.reward.linear_term and family_of(cfg.task).image_observations:
        raise LerpError(f"reward.linear_term is for vector observations; {cfg.task}'s reward is the reference's CNN")
    if cfg.reward.ignore_obs:
        if family_of(cfg.task).image_observations:
            raise LerpError(f"reward.ignore_obs is for vector observations; {cfg.task}'s reward is the reference's "
                            "CNN (its masked rows are the task's frame_mask)")
        ignored_obs(cfg.reward.ignore_obs, math.prod(task_spaces(cfg.task)[0].shape or (1,)))
    if cfg.rl.learner_init == "bc":
        obs_space, act_space = task_spaces(cfg.task)
        if is_discrete(act_space) or len(obs_space.shape or ()) != 1:
            raise LerpError(f"learner_init bc starts a Gaussian actor on vector observations; {cfg.task} has "
                            f"{'discrete actions' if is_discrete(act_space) else 'image observations'}")
    for name, precision in (("reward.precision", cfg.reward.precision), ("ppo.precision", cfg.ppo.precision),
                            ("rollouts.precision", cfg.rollouts.precision)):
        if precision not in ("auto", "float32", "bfloat16"):
            raise LerpError(f"unknown {name} {precision!r}; choose auto, float32 or bfloat16")
    for name, on in (("demonstrator.episodic_life", cfg.demonstrator.episodic_life),
                     ("rl.learner_episodic_life", cfg.rl.learner_episodic_life)):
        if on and family_of(cfg.task).episodic_life is None:
            raise LerpError(f"{name} ends PPO's training episodes at a lost life; {cfg.task} has no lives")
    if cfg.ppo.precision == "bfloat16" and not family_of(cfg.task).image_observations:
        raise LerpError(f"ppo.precision bfloat16 runs PPO's CNN in bfloat16; {cfg.task}'s observations are vectors "
                        "(no CNN): use float32 or auto")
    if not 0.0 < cfg.reward.eta_floor < 1.0:
        raise LerpError(f"eta_floor must lie in (0, 1), got {cfg.reward.eta_floor}")
    if not 0.0 < cfg.bc.val_fraction < 1.0:
        raise LerpError(f"bc.val_fraction must lie in (0, 1), got {cfg.bc.val_fraction}")
    if cfg.bc.candidates < 1 or cfg.bc.candidate_episodes < 1:
        raise LerpError(f"bc.candidates and bc.candidate_episodes must be at least 1, got {cfg.bc.candidates} and "
                        f"{cfg.bc.candidate_episodes}")
    if cfg.bc.candidates > 1 and family_of(cfg.task).image_observations:
        raise LerpError(f"bc.candidates > 1 compares state distributions of vector observations; {cfg.task} has "
                        "image observations")
    if cfg.rollouts.demos_at_zero and 0.0 not in cfg.rollouts.noise_levels:
        raise LerpError("rollouts.demos_at_zero needs 0.0 among the noise levels (the demonstrations are its rollouts)")
    if cfg.pairs.snippet_len_max and cfg.pairs.snippet_len_max < cfg.pairs.snippet_len:
        raise LerpError(f"pairs.snippet_len_max must be 0 or at least pairs.snippet_len ({cfg.pairs.snippet_len}), "
                        f"got {cfg.pairs.snippet_len_max}")
    for name, gap in (("pairs.min_eta_gap", cfg.pairs.min_eta_gap),
                      ("pairs.test_min_eta_gap", cfg.pairs.test_min_eta_gap)):
        if gap is not None and not 0.0 <= gap <= 1.0:
            raise LerpError(f"{name} must lie in [0, 1], got {gap}")
    positive: list[tuple[str, float]] = [
                ("demos.episodes", cfg.demos.episodes), ("demos.max_steps", cfg.demos.max_steps),
                ("rollouts.episodes_per_level", cfg.rollouts.episodes_per_level),
                ("rollouts.max_steps", cfg.rollouts.max_steps), ("rollouts.noise_hold", cfg.rollouts.noise_hold),
                ("pairs.pairs_per_member", cfg.pairs.pairs_per_member), ("pairs.val_pairs", cfg.pairs.val_pairs),
                ("pairs.snippet_len", cfg.pairs.snippet_len), ("reward.ensemble", cfg.reward.ensemble),
                ("reward.batch_size", cfg.reward.batch_size), ("reward.max_updates", cfg.reward.max_updates),
                ("reward.eval_every", cfg.reward.eval_every), ("ppo.n_envs", cfg.ppo.n_envs),
                ("ppo.n_steps", cfg.ppo.n_steps), ("ppo.batch_size", cfg.ppo.batch_size),
                ("ppo.n_epochs", cfg.ppo.n_epochs), ("demonstrator.steps", cfg.demonstrator.steps),
                ("demonstrator.checkpoint_every", cfg.demonstrator.checkpoint_every),
                ("rl.steps", cfg.rl.steps), ("eval.episodes", cfg.eval.episodes),
                ("eval.max_steps", cfg.eval.max_steps), ("bc.max_epochs", cfg.bc.max_epochs),
                ("bc.batch_size", cfg.bc.batch_size), ("threads", cfg.threads),
                ("pairs.snippet_stride", cfg.pairs.snippet_stride),
                ("demonstrator.checkpoint_episodes", cfg.demonstrator.checkpoint_episodes),
                ("demonstrator.checkpoint_max_steps", cfg.demonstrator.checkpoint_max_steps),
                ("rl.curve_episodes", cfg.rl.curve_episodes), ("reward.patience", cfg.reward.patience),
                ("bc.patience", cfg.bc.patience)]
    for name, value in positive:
        if value < 1:
            raise LerpError(f"{name} must be at least 1, got {value}")
    non_negative: list[tuple[str, float]] = [("demonstrator.unseen_steps", cfg.demonstrator.unseen_steps),
                    ("demonstrator.confirm_episodes", cfg.demonstrator.confirm_episodes),
                    ("rollouts.heldout_per_level", cfg.rollouts.heldout_per_level),
                    ("pairs.test_pairs", cfg.pairs.test_pairs), ("unseen.episodes", cfg.unseen.episodes),
                    ("rl.curve_every", cfg.rl.curve_every), ("rl.ensemble_penalty", cfg.rl.ensemble_penalty),
                    ("reward.weight_decay", cfg.reward.weight_decay), ("bc.weight_decay", cfg.bc.weight_decay),
                    ("seed", cfg.seed), ("ppo.ent_coef", cfg.ppo.ent_coef)]
    for name, value in non_negative:
        if value < 0:
            raise LerpError(f"{name} must be at least 0, got {value}")
    for name, value in (("ppo.learning_rate", cfg.ppo.learning_rate), ("bc.learning_rate", cfg.bc.learning_rate),
                        ("reward.learning_rate", cfg.reward.learning_rate), ("ppo.clip_range", cfg.ppo.clip_range),
                        *([("rl.target_kl", cfg.rl.target_kl)] if cfg.rl.target_kl is not None else [])):
        if not value > 0:
            raise LerpError(f"{name} must be positive, got {value}")
    for name, value in (("ppo.gamma", cfg.ppo.gamma), ("ppo.gae_lambda", cfg.ppo.gae_lambda)):
        if not 0.0 <= value <= 1.0:
            raise LerpError(f"{name} must lie in [0, 1], got {value}")


def from_dict(d: dict[str, Any]) -> Config:
    """Rebuild a :class:`Config` from what :func:`to_dict` wrote (a run folder's ``config.json``), checking it
    as :func:`resolve` does. Fields missing from an older file take the task's preset values."""
    try:
        overrides = {s: {k: tuple(v) if isinstance(v, list) else v for k, v in d.get(s, {}).items()}
                     for s in SECTIONS if s in d}
        if d.get("method_options"):
            overrides[get_method(d["method"]).section] = {k: tuple(v) if isinstance(v, list) else v
                                                          for k, v in d["method_options"].items()}
        return resolve(d["task"], d.get("preset", "quick"), int(d.get("seed", 0)), overrides,
                       int(d.get("threads", 1)), d.get("method"), str(d.get("device", "auto")))
    except (KeyError, TypeError, AttributeError) as exc:
        raise LerpError(f"not a lerp config ({type(exc).__name__}: {exc})") from None


def to_dict(obj: Any) -> Any:
    """A JSON-ready view of a config (tuples become lists)."""
    return dataclasses.asdict(obj)


def fingerprint_view(section: Any) -> dict[str, Any]:
    """What of a config section enters a stage's fingerprint: every field, except settings marked ``added``
    (:func:`setting`) that are at their default, a ``revised`` value as its revision."""
    out = to_dict(section)
    for f in fields(section):
        value = getattr(section, f.name)
        if f.metadata.get("added") and value == f.default:
            del out[f.name]
        elif isinstance(value, str | int | float | bool) and value in f.metadata.get("revised", {}):
            out[f.name] = f.metadata["revised"][value]
    return out
