"""Remake the tables of ``results/`` whose inputs are committed, from ``experiments/manifest.json``.

    python -m experiments.regenerate RESULTS_FOLDER...     (e.g. results/levers, results/mujoco-quick)
    python -m experiments.regenerate --all
    python -m experiments.regenerate --check RESULTS_FOLDER... | --all   (remake into a temporary folder and
                                                                          compare the text outputs byte for byte)
    python -m experiments.regenerate --list [RESULTS_FOLDER...]

Each manifest entry marked ``regenerate`` is a ``python -m experiments.MODULE ...`` command; it is run in this
process from the repository root. An entry is taken when one of its outputs lies under a folder given. With
``--check`` every ``--out`` of a command points into a temporary folder instead, and each text output made there
must equal the committed file (figures are redrawn but not compared: their bytes depend on matplotlib's version).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import json
import shlex
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
MANIFEST = Path(__file__).resolve().parent / "manifest.json"
TEXT = (".md", ".json", ".txt")


def entries() -> list[dict[str, Any]]:
    return json.loads(MANIFEST.read_text())["entries"]


def _under(path: str, folders: list[str]) -> bool:
    p = Path(path)
    return any(p == Path(f) or Path(f) in p.parents for f in folders)


def selected(folders: list[str] | None) -> list[dict[str, Any]]:
    """The regenerable entries with an output under one of ``folders`` (all of them for None)."""
    return [e for e in entries() if e["regenerate"]
            and (folders is None or any(_under(o, folders) for o in e["outputs"]))]


def _argv(command: str, into: Path | None) -> tuple[str, list[str]]:
    words = shlex.split(command)
    if words[:2] != ["python", "-m"] or not words[2].startswith("experiments."):
        raise SystemExit(f"regenerate: not an experiments command: {command}")
    args = words[3:]
    if into is not None:
        args = [str(into / a) if i and args[i - 1] == "--out" else a for i, a in enumerate(args)]
    return words[2], args


def run(entry: dict[str, Any], into: Path | None = None) -> None:
    """Run one entry's command (its ``--out`` under ``into`` when given), quietly."""
    module, args = _argv(entry["command"], into)
    with contextlib.redirect_stdout(io.StringIO()):
        importlib.import_module(module).main(args)


def check(entry: dict[str, Any], tmp: Path) -> list[str]:
    """The entry's text outputs that its command does not remake byte for byte."""
    run(entry, tmp)
    return [o for o in entry["outputs"] if o.endswith(TEXT)
            and (not (tmp / o).exists() or (tmp / o).read_bytes() != (ROOT / o).read_bytes())]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m experiments.regenerate", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("folders", nargs="*", help="results folders (or files) whose tables to remake")
    ap.add_argument("--all", action="store_true", help="every regenerable entry")
    ap.add_argument("--check", action="store_true", help="remake into a temporary folder and compare")
    ap.add_argument("--list", action="store_true", help="list the entries that would run")
    args = ap.parse_args(argv)
    if not args.folders and not args.all and not args.list:
        ap.error("give RESULTS_FOLDER... or --all")
    todo = selected(None if args.all or not args.folders else [f.rstrip("/") for f in args.folders])
    if args.list:
        for e in todo:
            print(e["command"])
        return 0
    if not todo:
        print("regenerate: no regenerable entry there", file=sys.stderr)
        return 1
    with contextlib.chdir(ROOT):
        if not args.check:
            for e in todo:
                run(e)
                print("made", ", ".join(e["outputs"]))
            return 0
        with tempfile.TemporaryDirectory() as tmp:
            differ = [o for e in todo for o in check(e, Path(tmp))]
    for o in differ:
        print(f"differs: {o}")
    print(f"{len(todo)} commands; {'all text outputs equal' if not differ else f'{len(differ)} outputs differ'}")
    return 1 if differ else 0


if __name__ == "__main__":
    raise SystemExit(main())
