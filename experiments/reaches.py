"""The README's table of what ``lerp run`` reaches per task with the defaults, made from one Table 1 folder's reports.

    python -m experiments.reaches results/table1-quick/runs [--out results/table1-quick/reaches.md] [--readme README.md]

Per task: where the learner started, how many LERP seeds beat the demonstrations with their progress, LERP's and
D-REX's return (mean +- sample std over seeds, mean progress beside it), the demonstrations', LERP minus D-REX
paired by seed (the same data for both) with its 95% percentile bootstrap interval, and the paper's LERP and D-REX
(:mod:`lerp.analysis.paper`). Nothing in it is typed in but the paper's numbers. With ``--readme`` the
table also replaces the README's block that names the ``--out`` file (``<!-- reaches: FILE -->`` ... ``<!-- /reaches
-->``), so that the README shows what the file holds.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import beats, by_seed, emit, method_of, ms, paired_interval, reports
from lerp.analysis.paper import TABLE1


def _start(runs: list[dict[str, Any]]) -> str:
    starts = sorted({str((r.get("learner") or {}).get("init") or "not recorded") for r in runs})
    return " and ".join("BC" if s == "bc" else s for s in starts)


def _returns(runs: list[dict[str, Any]]) -> str:
    if not runs:
        return "-"
    progress = np.mean([r["rl"]["mean_progress"] for r in runs])
    return f"{ms([r['rl']['mean'] for r in runs])} ({progress:.1f} m)"


def _difference(lerp: list[dict[str, Any]], drex: list[dict[str, Any]]) -> str:
    a, b = by_seed(lerp), by_seed(drex)
    common = sorted(set(a) & set(b))
    if len(common) < 2:
        return "-"
    diff = np.array([a[k]["rl"]["mean"] - b[k]["rl"]["mean"] for k in common])
    low, high = paired_interval(diff)
    return f"{diff.mean():+.0f} [{low:+.0f}, {high:+.0f}] ({len(common)} seeds)"


def _paper(task: str, method: str) -> str:
    value = TABLE1.get(task, {}).get(method)
    return f"{value[0]:.1f}" if value else "-"


def table(runs: list[dict[str, Any]]) -> str:
    tasks = sorted({r["task"] for r in runs if method_of(r) == "lerp"})
    lines = ["| task | learner starts from | LERP seeds that beat the demonstrations | LERP return (progress) | "
             "demonstrations | D-REX return (progress) | LERP minus D-REX, paired (95% CI) | paper's LERP | "
             "paper's D-REX |", "|---|---|---|---|---|---|---|---|---|"]
    for task in tasks:
        lerp = [r for r in runs if r["task"] == task and method_of(r) == "lerp"]
        drex = [r for r in runs if r["task"] == task and method_of(r) == "drex"]
        data = list({r["seed"]: r for r in lerp}.values())
        demos = (f"{np.mean([r['demos']['mean'] for r in data]):.0f} "
                 f"({np.mean([r['demos']['mean_progress'] for r in data]):.1f} m)")
        lines.append(f"| {task} | {_start(lerp)} | {sum(beats(r) for r in lerp)} of {len(lerp)} | {_returns(lerp)} | "
                     f"{demos} | {_returns(drex)} | {_difference(lerp, drex)} | {_paper(task, 'lerp')} | "
                     f"{_paper(task, 'drex')} |")
    mode = {r["rl"]["policy_mode"] for r in runs}
    lines += ["", f"Quick preset, {' and '.join(sorted(mode))} evaluation; \"beat\" is a return above the "
              "demonstrations' mean with at least their forward progress; mean +- sample std over seeds; the "
              "paired difference's interval is a 95% percentile bootstrap over seeds. The paper's numbers are of "
              "MuJoCo v2/v3 tasks after about 10M PPO steps (these: v5, 600k), not directly comparable."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.reaches", description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="run folders or folders of runs (a Table 1 folder's runs/)")
    ap.add_argument("--out", help="markdown file (default: stdout)")
    ap.add_argument("--readme", help="a markdown file whose block naming --out gets the table too")
    args = ap.parse_args(argv)
    text = table(reports(args.runs))
    emit(text, args.out)
    if args.readme:
        if not args.out:
            ap.error("--readme needs --out (the block names the file)")
        replace_block(Path(args.readme), args.out, text)


def replace_block(readme: Path, name: str, text: str) -> None:
    """Put ``text`` between ``<!-- reaches: name -->`` and ``<!-- /reaches -->`` in ``readme``."""
    opening, closing = f"<!-- reaches: {name} -->\n", "<!-- /reaches -->"
    doc = readme.read_text()
    if opening not in doc or closing not in doc.split(opening, 1)[1]:
        raise SystemExit(f"reaches: {readme} has no block {opening.strip()} ... {closing}")
    head, rest = doc.split(opening, 1)
    readme.write_text(head + opening + text + closing + rest.split(closing, 1)[1])


if __name__ == "__main__":
    main()
