"""The ``lerp`` command line: ``lerp run`` for the whole pipeline, one subcommand per stage.

Every config field is an option (``--noise-levels 0.0,0.05``, ``--objective drex``, ``--rl-steps 1e6``);
names shared by several stages carry the stage as a prefix. A subcommand run on an existing run folder
starts from the config saved there, so options given to ``lerp run`` need not be repeated; a note on stderr names
the saved settings that differ from what the preset gives now (an option given then, or a preset changed since).

The options and their parser are :mod:`lerp.options`', which imports no torch, Ray or Stable-Baselines3 (nor do
the registries it reads: declarations only). :func:`_dispatch` is where a command's code is imported, once the
command line is parsed; a stage's own code is imported when the runner builds the stage
(:meth:`lerp.pipeline.stage.Stage.code`). The console script is this module's :func:`main`, not :mod:`lerp`'s
public names, so ``lerp --help``, ``lerp methods`` and a refused option answer without those libraries.
"""

from __future__ import annotations

import argparse
import errno
import json
import os
import sys
import threading
from collections.abc import Callable
from pathlib import Path
from typing import Any

from lerp.errors import LerpError
from lerp.io import as_os_error
from lerp.methods import methods
from lerp.options import build_parser, config_from_args


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0].startswith("-") and argv[0] not in ("-h", "--help"):
        argv = ["run", *argv]
    hook, threading.excepthook = threading.excepthook, _writer_thread_hook(threading.excepthook)
    try:
        return _dispatch(build_parser().parse_args(argv))
    except LerpError as exc:
        print(f"lerp: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `lerp summarize ... | head`: the reader left; no traceback
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 141
    except KeyboardInterrupt:
        print("lerp: interrupted; finished stages are kept, the interrupted one will be redone (a demonstrator's or "
              "a learner's PPO goes on from its last snapshot)", file=sys.stderr)
        return 130
    except Exception as exc:  # an OSError, or a write failure reported as another type (safetensors')
        failure = as_os_error(exc)
        if failure is None:
            raise
        print(f"lerp: error: {_os_error_line(failure)}", file=sys.stderr)
        return 2
    finally:
        threading.excepthook = hook


def _writer_thread_hook(hook: Callable[[threading.ExceptHookArgs], Any]) -> Callable[[threading.ExceptHookArgs], Any]:
    """``hook``, but silent on a write failure in TensorBoard's writer thread: that thread's writer raises it again in
    the thread that writes next (where it becomes one ``lerp: error:`` line), so it is no traceback of its own."""
    def quiet(args: threading.ExceptHookArgs) -> Any:
        if type(args.thread).__name__ == "_AsyncWriterThread" and isinstance(args.exc_value, OSError):
            return None
        return hook(args)

    return quiet


def _os_error_line(exc: OSError) -> str:
    """The machine's problem, not lerp's (a full disk, a read-only or missing folder), in one line."""
    where = f" ({exc.filename})" if exc.filename else ""
    hint = "; finished stages are kept: free some space and rerun" if exc.errno == errno.ENOSPC else ""
    return f"{exc.strerror or exc}{where}{hint}"


def _dispatch(args: argparse.Namespace) -> int:
    if args.command == "methods":
        for m in methods().values():
            print(f"{m.name:<8} {m.summary}")
        return 0
    if args.command == "analyze":
        from lerp.analysis.analyze import analyze

        analyze(args.runs, Path(args.out), args.unseen)
        print((Path(args.out) / "report.md").read_text())
        return 0
    if args.command == "theory":
        from lerp.theory.report import run_theory

        if args.mdps < 2:
            raise LerpError(f"--mdps must be at least 2, got {args.mdps}")
        run_theory(Path(args.out), seeds=args.mdps, seed=args.seed)
        print((Path(args.out) / "report.md").read_text())
        return 0
    if args.command == "sweep":
        from lerp.seeds import parse_seeds
        from lerp.sweep import SweepSpec, plan, plan_markdown, run_sweep

        if args.cpus_per_run < 1:
            raise LerpError(f"--cpus-per-run must be at least 1, got {args.cpus_per_run}")
        extra: list[str] = []
        for item in args.set:
            key, eq, value = item.partition("=")
            if not eq or not key:
                raise LerpError(f"--set {item!r}: give OPTION=VALUE, e.g. rl-steps=1e6")
            extra += [f"--{key.lstrip('-')}", value]
        spec = SweepSpec(tuple(t.strip() for t in args.tasks.split(",") if t.strip()),
                         tuple(m.strip() for m in args.methods.split(",") if m.strip()), parse_seeds(args.seeds),
                         args.preset, tuple(extra))
        if args.plan:
            print(plan_markdown(plan(Path(args.out), spec, args.cpus_per_run)), end="")
            return 0
        status = run_sweep(Path(args.out), spec, args.address, args.cpus_per_run, args.retry_failed,
                           remake_stale=args.remake_stale)
        failed = [k for k, v in status.items() if v.get("status") == "failed"]
        return 1 if failed else 0
    if args.command == "table":
        from lerp.analysis.table import write_table

        write_table(args.runs, Path(args.out), args.seed, paper=args.paper)
        print((Path(args.out) / "table1.md").read_text())
        return 0
    if args.command == "status":
        from lerp.pipeline.status import markdown, statuses

        rows = statuses(args.runs)
        print(json.dumps(rows, indent=1) if args.json else markdown(rows), end="" if not args.json else "\n")
        if all("error" in r for r in rows):
            raise LerpError(rows[0]["error"] if len(rows) == 1 else "none of these is a lerp run folder")
        return 0
    if args.command == "summarize":
        from lerp.analysis.summary import write_summary

        print(write_summary(args.runs, Path(args.out), args.title))
        return 0
    if args.command == "export":
        from lerp.pipeline.export import export_run

        if not args.minari:
            raise LerpError("say the format: lerp export RUN --minari")
        for dataset_id, folder in export_run(args.run, args.dataset_prefix, args.out, overwrite=args.overwrite).items():
            print(f"{dataset_id}: {folder}")
        return 0
    from lerp import pipeline
    from lerp.pipeline.report import write_report
    from lerp.pipeline.runs import RunFolder
    from lerp.pipeline.stage import RunOptions

    if args.command == "report":
        out = Path(args.out)
        if not (out / "config.json").exists():
            raise LerpError(f"{out} is not a lerp run folder (no config.json)")
        cfg, _ = config_from_args(argparse.Namespace(out=str(out), task=None, preset=None, seed=None,
                                                     threads=None, method=None))
        run = RunFolder(out, cfg.task, cfg.seed)
        with run.lock(args.wait):
            write_report(run, cfg)
        print(out / "report.md")
        return 0
    cfg, out = config_from_args(args, say=lambda line: print(f"lerp: note: {line}", file=sys.stderr, flush=True))
    if args.demos is not None and args.minari is not None:
        raise LerpError("give --demos or --minari, not both")
    if args.demos is not None and not Path(args.demos).is_file():
        raise LerpError(f"no such file: {args.demos}")
    if args.minari is not None:  # the demos stage's source "minari:DATASET" (lerp.data.minari_io)
        from lerp.data.minari_io import data_path, source

        data_path(args.minari)  # a missing dataset is refused before anything runs
        args.demos = source(args.minari)
    if args.command == "run":
        redo = tuple(s.strip() for s in (args.redo or "").split(",") if s.strip())
        print(f"run folder: {out}", flush=True)
        report = pipeline.run_all(out, cfg, args.overwrite, args.reuse, args.demos, args.until, redo, args.wait)
        print((out / "report.md").read_text())
        rl = report.get("rl")
        if rl and report.get("demos"):
            print(f"final: {rl['mean']:.1f} +- {rl['std']:.1f} vs demonstrations {report['demos']['mean']:.1f}")
        print(f"run folder: {out} (report.md, report.json and the plots are there)")
        return 0
    run = RunFolder(out, cfg.task, cfg.seed, mend=args.overwrite)
    options = RunOptions(args.demos, args.overwrite)
    with run.lock(args.wait):
        if args.demos is not None and args.command != "demos":
            pipeline.run_stage("demos", run, cfg, options)
        pipeline.run_stage(args.command, run, cfg, options)
        write_report(run, cfg)
    print(f"{args.command}: done ({run.stage_dir(args.command)})")
    return 0


__all__ = ["build_parser", "config_from_args", "main"]

if __name__ == "__main__":
    raise SystemExit(main())
