"""The README's table of what ``lerp run`` reaches per task with the defaults, made from one Table 1 folder's reports.

    python -m experiments.reaches results/table1-quick/runs [--out results/table1-quick/reaches.md] [--readme README.md]

Per task: where the learner started, how many LERP seeds beat the demonstrations with their progress, LERP's and
D-REX's return (mean +- sample std over seeds, mean progress beside it), the demonstrations', LERP minus D-REX
paired by seed (the same data for both) with its 95% percentile bootstrap interval, and the paper's LERP and D-REX
(:mod:`lerp.analysis.paper`). The numbers are ``lerp table``'s on the same reports; nothing in it is typed in but the
paper's. With ``--readme`` the
table also replaces the README's block that names the ``--out`` file (``<!-- reaches: FILE -->`` ... ``<!-- /reaches
-->``), so that the README shows what the file holds.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from experiments.common import emit, method_of, reports
from lerp.analysis.paper import TABLE1
from lerp.analysis.table import build


def _start(runs: list[dict[str, Any]]) -> str:
    starts = sorted({str((r.get("learner") or {}).get("init") or "not recorded") for r in runs})
    return " and ".join("BC" if s == "bc" else s for s in starts)


def _returns(cell: dict[str, Any]) -> str:
    if not cell["trials"]:
        return "-"
    spread = f" +- {cell['stdev']:.0f}" if cell["trials"] > 1 else ""
    return f"{cell['avg']:.0f}{spread} ({cell['progress']:.1f} m)"


def _difference(paired: list[dict[str, Any]], task: str) -> str:
    """LERP minus D-REX from the table's paired differences (which name the method ahead first)."""
    d = next((d for d in paired if d["task"] == task and {d["a"], d["b"]} == {"lerp", "drex"}), None)
    if d is None:
        return "-"
    sign = 1 if d["a"] == "lerp" else -1
    low, high = sorted(sign * x for x in d["ci"])
    return f"{sign * d['mean']:+.0f} [{low:+.0f}, {high:+.0f}] ({len(d['seeds'])} seeds)"


def _paper(task: str, method: str) -> str:
    value = TABLE1.get(task, {}).get(method)
    return f"{value[0]:.1f}" if value else "-"


def table(runs: list[dict[str, Any]]) -> str:
    """The table from ``runs``' reports: every number is :func:`lerp.analysis.table.build`'s (``lerp table``'s), so
    the two never disagree."""
    t = build(runs)
    lines = ["| task | learner starts from | LERP seeds that beat the demonstrations | LERP return (progress) | "
             "demonstrations | D-REX return (progress) | LERP minus D-REX, paired (95% CI) | paper's LERP | "
             "paper's D-REX |", "|---|---|---|---|---|---|---|---|---|"]
    for row in t["rows"]:
        task, cells = row["task"], row["methods"]
        if not cells.get("lerp", {}).get("trials"):
            continue
        lerp, drex = cells["lerp"], cells.get("drex", {"trials": 0})
        lines.append(f"| {task} | {_start([r for r in runs if r['task'] == task and method_of(r) == 'lerp'])} | "
                     f"{lerp['beats_with_progress']} of {lerp['trials']} | {_returns(lerp)} | "
                     f"{row['demos_mean']:.0f} ({row['demos_progress']:.1f} m) | {_returns(drex)} | "
                     f"{_difference(t['paired'], task)} | {_paper(task, 'lerp')} | {_paper(task, 'drex')} |")
    lines += ["", f"Quick preset, {t['policy_mode']} evaluation; \"beat\" is a return above the "
              "demonstrations' mean with at least their forward progress; mean +- sample std over seeds; the "
              "paired difference's interval is a 95% percentile bootstrap over seeds (the one in `table1.md`). The "
              "paper's numbers are of MuJoCo v2/v3 tasks after about 10M PPO steps (these: v5, 600k), not directly "
              "comparable."]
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
