"""The command line's options: the parser of every ``lerp`` command and the config they resolve to.

Every config field is an option (``--noise-levels 0.0,0.05``, ``--objective drex``, ``--rl-steps 1e6``);
names shared by several stages carry the stage as a prefix, a method's own settings the method's name
(``--gail-disc-updates``). A command run on an existing run folder starts from the config saved there, so options
given to ``lerp run`` need not be repeated.

This module imports no torch, Ray or Stable-Baselines3, and neither do the registries of tasks, methods,
objectives and stages it reads: they hold declarations (names, one-line help, settings, the stages of a method),
each stage naming where its code is (:mod:`lerp.pipeline.registry`), so ``lerp --help``, ``lerp methods``,
``lerp <command> --help`` and a refused option answer without them. :mod:`lerp.cli` imports the rest when a
command runs (a stage's code when the stage is built); ``lerp sweep`` checks its grid with this parser.
"""

from __future__ import annotations

import argparse
import dataclasses
import functools
import json
import math
import typing
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lerp.config import PRESETS, SECTIONS, Config, resolve
from lerp.envs import tasks
from lerp.errors import LerpError
from lerp.io import read_json
from lerp.methods import get_method, methods
from lerp.pipeline.registry import STAGES
from lerp.pipeline.runs import damaged_run_file, made_for
from lerp.pipeline.stage import RunOptions
from lerp.rewards.objectives import objectives


class _Parser(argparse.ArgumentParser):
    """argparse refusing as the rest of lerp refuses: a :class:`LerpError` (one ``lerp: error:`` line, exit 2,
    from :func:`lerp.cli.main`) naming where to look, instead of a usage block and ``lerp run: error:``."""

    def error(self, message: str) -> typing.NoReturn:
        raise LerpError(f"{message} (see `{self.prog} --help`)")

    def parse_args(self, args: Any = None, namespace: Any = None) -> Any:
        """argparse's, with options no subcommand knows pointed at that subcommand's help."""
        known, extra = self.parse_known_args(args, namespace)
        if extra:
            command = getattr(known, "command", None)
            where = f"{self.prog} {command}" if command else self.prog
            raise LerpError(f"unrecognized arguments: {' '.join(extra)} (see `{where} --help`)")
        return known


@functools.cache
def _shown() -> Config:
    """The config whose values the help shows as defaults: HalfCheetah-v5 at the quick preset."""
    return resolve("HalfCheetah-v5", "quick")


@functools.cache
def _sections() -> tuple[tuple[str, Any], ...]:
    """(section name, the section's settings with HalfCheetah-v5 quick values) of the core sections and of
    every method that brings its own (``Method.options``)."""
    shown = _shown()
    out: list[tuple[str, Any]] = [(section, getattr(shown, section)) for section in SECTIONS]
    for m in methods().values():
        if m.options is not None:
            out.append((m.section, resolve("HalfCheetah-v5", "quick", method=m.name).method_options))
    return tuple(out)


@functools.cache
def _fields() -> tuple[tuple[str, str, Any, str], ...]:
    """(section, field, type, option name) for every config field. Core fields are named plainly unless two
    sections share a name; a method's own are prefixed with the method (``--gail-disc-updates``)."""
    sections = _sections()
    counts: dict[str, int] = {}
    for _section, sub in sections[:len(SECTIONS)]:
        for f in dataclasses.fields(sub):
            counts[f.name] = counts.get(f.name, 0) + 1
    out = []
    for section, sub in sections:
        hints = typing.get_type_hints(type(sub))
        for f in dataclasses.fields(sub):
            name = f.name if section in SECTIONS and counts[f.name] == 1 else f"{section}_{f.name}"
            out.append((section, f.name, hints[f.name], "--" + name.replace("_", "-")))
    return tuple(out)


def _parse_value(text: str, typ: Any) -> Any:
    origin = typing.get_origin(typ)
    args = typing.get_args(typ)
    if type(None) in args:  # an optional value: "none" clears it
        if text.lower() in ("none", "null", ""):
            return None
        typ = next(a for a in args if a is not type(None))
        origin = typing.get_origin(typ)
    try:
        if typ is bool:
            low = text.lower()
            if low in ("1", "true", "yes", "on"):
                return True
            if low in ("0", "false", "no", "off"):
                return False
            raise ValueError(text)
        if typ is int:
            value = float(text)
            if not math.isfinite(value) or value != int(value):
                raise ValueError(text)
            return int(value)
        if typ is float:
            value = float(text)
            if not math.isfinite(value):
                raise ValueError(text)
            return value
        if origin is tuple:
            inner = typing.get_args(typ)[0]
            return tuple(_parse_value(t.strip(), inner) for t in text.split(",") if t.strip())
        return text
    except ValueError:
        kind = ("true/false" if typ is bool else "finite number" if typ is float
                else getattr(typ, "__name__", "comma-separated list"))
        raise argparse.ArgumentTypeError(f"{text!r} is not a valid {kind}") from None


def _show(value: Any) -> str:
    if isinstance(value, tuple):
        return ",".join(str(v) for v in value)
    return str(value)


def _add_common(p: argparse.ArgumentParser, stage: str | None) -> None:
    g = p.add_argument_group("run")
    g.add_argument("--task", default=None, help=f"task (default: HalfCheetah-v5; one of {', '.join(tasks())})")
    g.add_argument("--method", default=None, help="method (default: lerp, or the --objective's; `lerp methods` "
                   f"lists them: {', '.join(methods())})")
    g.add_argument("--preset", default=None, choices=PRESETS, help="budget preset (default: quick)")
    g.add_argument("--seed", type=int, default=None, help="run seed (default: 0)")
    g.add_argument("--out", default=None, help="run folder (default: runs/<task>-<method>-<seed>)")
    g.add_argument("--threads", type=int, default=None, help="torch threads (default: 1)")
    g.add_argument("--device", default=None, metavar="DEVICE",
                   help="where PPO (demonstrator and learner), BC and the reward ensemble train: auto (the first CUDA "
                   "device where torch sees one, else the CPU), cpu, cuda or cuda:N (refused where there is no such "
                   "device). How a run computes, not what: it enters no stage's fingerprint, so a run folder made on "
                   "a CPU goes on, or is skipped, on a GPU machine and the other way round (the same seed takes "
                   "another course on another device); not read from the run folder's config.json, each command "
                   "takes its own machine's; each stage's DONE marker keeps the device it ran on (default: auto)")
    g.add_argument("--overwrite", action="store_true",
                   help="redo a finished stage whose config changed or whose files are damaged, and what depends "
                   "on it (the old one is kept in .replaced/); rewrite a damaged config.json or run.json of the "
                   "run folder from the options given")
    g.add_argument("--wait", action="store_true",
                   help="wait for another lerp process working on the same run folder instead of refusing")
    g.add_argument("--demos", default=None, metavar="FILE.npz",
                   help="bring your own demonstrations instead of training a demonstrator (default: none)")
    g.add_argument("--minari", default=None, metavar="DATASET",
                   help="import the demonstrations from a Minari dataset instead: an id in the local Minari store "
                   "or a dataset folder; never downloaded (default: none)")
    if stage is None:
        g.add_argument("--reuse", default=None, metavar="RUN_DIR",
                       help="copy finished stages with identical configs from another run folder "
                            "(e.g. the same seed with another objective; default: none)")
        g.add_argument("--until", default=None, metavar="STAGE",
                       help="stop after this stage, e.g. reward for a reward-inference study (default: all)")
        g.add_argument("--redo", default=None, metavar="STAGE[,STAGE]",
                       help="rebuild these finished stages (e.g. a damaged one) and every stage that depends on "
                       "them (default: none)")
    groups: dict[str, argparse._ArgumentGroup] = {}
    subs = dict(_sections())
    for section, name, typ, opt in _fields():
        if section not in groups:
            doc = (type(subs[section]).__doc__ or "").strip().splitlines()[0]
            groups[section] = p.add_argument_group(section, doc)
        meta = next(f for f in dataclasses.fields(subs[section]) if f.name == name).metadata
        default = getattr(subs[section], name)
        extra = f" (choices: {', '.join(objectives())})" if name == "objective" else ""
        # SUPPRESS: only options given appear, so that "--target-return none" (a None value) is seen as given
        groups[section].add_argument(opt, dest=f"{section}.{name}", default=argparse.SUPPRESS, metavar=_metavar(typ),
                                     type=_parser_for(typ),
                                     help=f"{meta.get('help', '')}{extra} (default: {_show(default)})")


def _parser_for(typ: Any) -> Any:
    def parse(text: str) -> Any:
        return _parse_value(text, typ)

    return parse


def _metavar(typ: Any) -> str:
    if type(None) in typing.get_args(typ):
        return "X|none"
    if typing.get_origin(typ) is tuple:
        return "A,B,..."
    return {bool: "BOOL", int: "N", float: "X"}.get(typ, "STR")


def build_parser() -> argparse.ArgumentParser:
    """The parser of every ``lerp`` command (a :class:`LerpError` for what it refuses)."""
    parser = _Parser(
        prog="lerp", description="Learn rewards from suboptimal demonstrations (LERP, LERP-L, D-REX, LESS) and "
        "train policies that beat the demonstrator. Defaults shown are those of HalfCheetah-v5 with the quick "
        "preset; --task and --preset change the budgets.")
    sub = parser.add_subparsers(dest="command")
    p = sub.add_parser("run", help="the whole pipeline of a method, demonstrator to report (the default command)",
                       description="Run every stage of the method, skipping finished ones, then write "
                       "report.json/md and plots.")
    _add_common(p, None)
    for name, stage in STAGES.items():
        _add_common(sub.add_parser(name, help=stage.help, description=stage.help[0].upper() + stage.help[1:] + "."),
                    name)
    sub.add_parser("methods", help="list the methods `lerp run --method` runs, one line each")
    p = sub.add_parser("report", help="(re)write report.json, report.md and plots of a run folder")
    p.add_argument("--out", required=True, help="run folder")
    p.add_argument("--wait", action="store_true", help="wait for another lerp process working on the folder")
    p = sub.add_parser("analyze", help="reward-inference analysis (Table 2, Figure 2) of several run folders")
    p.add_argument("runs", nargs="+", help="run folders")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--unseen", action="append", default=None, metavar="[TASK=]FILE.npz",
                   help="trajectories of better agents, with true rewards (repeatable; default: the runs' own)")
    p = sub.add_parser("theory", help="check the paper's lemmas exactly on small tabular MDPs (about a minute)")
    p.add_argument("--out", default="theory", help="output folder (default: theory)")
    p.add_argument("--mdps", type=int, default=20, help="random MDPs for the whole-method experiment (default: 20)")
    p.add_argument("--seed", type=int, default=0, help="seed (default: 0)")
    p = sub.add_parser("sweep", help="a grid of runs (tasks x methods x seeds) on Ray, resumable",
                       description="Run every (task, method, seed) of the grid as a Ray task (the stages "
                       "shared by the methods of a task and seed made once); rerun to resume.")
    p.add_argument("--tasks", required=True, help="comma-separated tasks")
    p.add_argument("--methods", required=True, help="comma-separated methods (`lerp methods`)")
    p.add_argument("--seeds", required=True, help="seeds: 0-8, 0,3,5 or 0-2,7")
    p.add_argument("--preset", default="quick", choices=PRESETS, help="budget preset (default: quick)")
    p.add_argument("--out", required=True, help="sweep folder")
    p.add_argument("--address", default=None,
                   help="a running Ray cluster (e.g. auto); default: a local Ray sized to this machine")
    p.add_argument("--cpus-per-run", type=int, default=1, help="CPUs (and torch threads) per run (default: 1)")
    p.add_argument("--retry-failed", action="store_true", help="run failed runs again (default: list them)")
    p.add_argument("--remake-stale", action="store_true",
                   help="move folders made with other settings than the preset's now to SWEEP/stale/ and make "
                   "them again (default: list them)")
    p.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                   help="a `lerp run` option for every run, e.g. --set rl-steps=1e6 (repeatable)")
    p.add_argument("--plan", action="store_true",
                   help="start nothing: print the grid's runs done, under way and to do, and the CPU-hours left")
    p = sub.add_parser("table", help="Table 1, Figure 1 and aggregates (IQM, intervals) of a sweep or runs")
    p.add_argument("runs", nargs="+", help="sweep folders or run folders")
    p.add_argument("--out", required=True, help="output folder")
    p.add_argument("--seed", type=int, default=0, help="bootstrap seed (default: 0)")
    p.add_argument("--paper", action="store_true",
                   help="add the paper's Table 1 (Avg., Stdev.) beside each task and method it has")
    p = sub.add_parser("status", help="where runs stand: stages finished, the learner's step, the process on it")
    p.add_argument("runs", nargs="+", help="run folders, or sweep folders (their runs)")
    p.add_argument("--json", action="store_true", help="print JSON instead of a table")
    p = sub.add_parser("export", help="write a run's demonstrations and noise rollouts for other tools (--minari)",
                       description="Write a run's demonstrations, noise rollouts and held-out rollouts (eta per "
                       "episode) as Minari datasets <prefix>/demos-v0, <prefix>/rollouts-v0, <prefix>/heldout-v0.")
    p.add_argument("run", help="run folder")
    p.add_argument("--minari", action="store_true", help="as Minari datasets (the only format so far)")
    p.add_argument("--out", default=None, metavar="DIR",
                   help="the Minari store to write into (default: MINARI_DATASETS_PATH, else ~/.minari/datasets)")
    p.add_argument("--dataset-prefix", default=None, metavar="NAMESPACE",
                   help="the datasets' namespace (default: lerp/<task>/<run folder name>)")
    p.add_argument("--overwrite", action="store_true", help="replace datasets of the same ids")
    p = sub.add_parser("summarize", help="a returns table (mean +- std over seeds) of several run folders")
    p.add_argument("runs", nargs="+", help="run folders")
    p.add_argument("--out", required=True, help="markdown file to write (a .json beside it)")
    p.add_argument("--title", default="Returns", help="heading of the file (default: Returns)")
    return parser


def _json_problem(path: Path) -> tuple[Any, str | None]:
    """The JSON in ``path`` and ``None``, or ``None`` and what is wrong with it (unreadable, not JSON)."""
    try:
        return read_json(path), None
    except LerpError as exc:
        return None, str(exc)


def _saved(out: Path | None, args: argparse.Namespace) -> tuple[dict[str, Any], bool]:
    """The config saved in the run folder ``out`` ({} where there is none), and whether it is a damaged one that
    ``--overwrite`` is to rewrite (then {} with the task and seed of ``run.json``, or of its finished stages, and the
    preset and method its finished stages were made with, where the options do not name them)."""
    if out is None or not (out / "config.json").exists():
        return {}, False
    path = out / "config.json"
    saved, problem = _json_problem(path)
    if problem is None and not (isinstance(saved, dict) and "task" in saved):
        problem = f"{path} is not a lerp config"
    if problem is None:
        return saved, False
    if not getattr(args, "overwrite", False):
        raise damaged_run_file(path, problem)
    info, _ = _json_problem(out / "run.json")
    guess: dict[str, Any] = {k: info[k] for k in ("task", "seed") if isinstance(info, dict) and k in info} \
        or made_for(out)
    task = args.task or guess.get("task")
    if task is not None and (args.preset is None or getattr(args, "method", None) is None):
        guess.update(_made_with(out, str(task), int(args.seed if args.seed is not None else guess.get("seed", 0)),
                                args.preset, getattr(args, "method", None)))
    return guess, True


def _made_with(out: Path, task: str, seed: int, preset: str | None, method: str | None) -> dict[str, str]:
    """The preset and method (those not given) under which the most finished stages of ``out`` have the config
    they were made with (the first preset and method listed on a tie, quick and lerp with no finished stage)."""
    made: dict[str, str] = {}
    for stage in STAGES:
        record, _ = _json_problem(out / stage / "config.json")
        if isinstance(record, dict) and (out / stage / "DONE").exists():
            made[stage] = json.dumps(record.get("config"), sort_keys=True)
    presets = [preset] if preset else ["quick", *[p for p in PRESETS if p != "quick"]]
    names = [method] if method else ["lerp", *[m for m in methods() if m != "lerp"]]
    best, best_score = {"preset": presets[0], "method": names[0]}, 0
    for p in presets:
        for m in names:
            try:
                cfg = resolve(task, p, seed, method=m)
            except LerpError:  # a method that does not run on this task
                continue
            score = sum(json.dumps(STAGES[s].record(cfg, RunOptions())[0], sort_keys=True, default=list) == conf
                        for s, conf in made.items())
            if score > best_score:
                best, best_score = {"preset": p, "method": m}, score
    return best


def config_from_args(args: argparse.Namespace, say: Callable[[str], None] | None = None) -> tuple[Config, Path]:
    """Resolve the config: saved run config (if any) < preset < explicit options. A damaged saved config is an
    error saying what to do, or with ``--overwrite`` is set aside (the pipeline rewrites it from this config).

    ``say`` (when given) is told, in one line, which of the folder's saved settings differ from what its preset
    gives now and are kept because no option names them: a folder made with an option, or under an older preset,
    goes on as it was made, and the line says so."""
    out = Path(args.out) if args.out else None
    if out is not None and out.exists() and not out.is_dir():
        raise LerpError(f"--out {out} is a file, not a run folder")
    saved, mended = _saved(out, args)
    task = args.task or saved.get("task") or "HalfCheetah-v5"
    preset = args.preset or saved.get("preset") or "quick"
    seed = args.seed if args.seed is not None else int(saved.get("seed", 0))
    threads = args.threads if args.threads is not None else int(saved.get("threads", 1))
    device = getattr(args, "device", None) or "auto"  # the machine's, not the folder's: never the saved one
    if device.startswith("cuda"):  # a CUDA device this machine lacks: refused before a folder is made (imports torch)
        from lerp.devices import select_device

        select_device(device)
    overrides: dict[str, dict[str, Any]] = {}
    kept: list[str] = []  # the saved settings no option names that differ from the preset's: kept, and said
    if saved and not mended and task == saved.get("task") and preset == saved.get("preset"):
        base = resolve(task, preset, seed, method=saved.get("method"))
        saved_sections = [(section, saved.get(section) or {}, getattr(base, section)) for section in SECTIONS]
        if base.method_options is not None:
            saved_sections.append((get_method(base.method).section, saved.get("method_options") or {},
                                   base.method_options))
        for section, values, defaults in saved_sections:
            for key, value in values.items():
                default = getattr(defaults, key, None)
                value = tuple(value) if isinstance(value, list) else value
                if default is not None and value != default:
                    overrides.setdefault(section, {})[key] = value
                    if f"{section}.{key}" not in vars(args):
                        kept.append(f"{section}.{key} {_setting(value)} (preset: {_setting(default)})")
    if kept and say is not None:
        more = f" and {len(kept) - 4} more" if len(kept) > 4 else ""
        say(f"{out} keeps its own settings where preset {preset}'s differ: {', '.join(kept[:4])}{more}")
    for key, value in vars(args).items():
        if "." in key:
            section, name = key.split(".", 1)
            overrides.setdefault(section, {})[name] = value
    explicit_objective = vars(args).get("reward.objective")
    method = getattr(args, "method", None)
    if method is None and explicit_objective is None and saved.get("task") == task:
        method = saved.get("method")  # the folder's method, unless --objective names another
    if method is not None and explicit_objective is None:
        overrides.get("reward", {}).pop("objective", None)  # the method decides it
    cfg = resolve(task, preset, seed, overrides, threads, method, device)
    if explicit_objective is not None and get_method(cfg.method).objective is None:
        raise LerpError(f"--objective is for the preference methods (`lerp methods`); method {cfg.method!r} does "
                        "not train a reward with one")
    if out is None:
        out = Path("runs") / f"{task.replace('/', '_')}-{cfg.method}-{seed}"
    return cfg, out


def _setting(value: Any) -> str:
    return ",".join(map(str, value)) if isinstance(value, tuple) else str(value)


__all__ = ["build_parser", "config_from_args"]
