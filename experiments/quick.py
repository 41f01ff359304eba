"""Returns of a set of runs, per task and method and per run, from their reports: the demonstrations, BC, random
and the learned policy (stochastic, the reference's protocol; the deterministic mode beside it), mean +- sample
std over seeds, and how many seeds beat the demonstrations with their progress (the library's verdict).

    python -m experiments.quick RUNS... [--title TITLE] [--out FILE.md]     (e.g. results/mujoco-quick)
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path
from typing import Any

from experiments.common import beats, emit, method_of, ms, reports, run_name


def _other(r: dict[str, Any]) -> dict[str, Any] | None:
    """The run with its deterministic (other-mode) evaluation in place of the first."""
    o = r["rl"].get("other_mode")
    return {**r, "rl": {**r["rl"], **o}} if o and o.get("mean") is not None else None


def table(runs: list[dict[str, Any]], title: str = "") -> str:
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in runs:
        groups[(r["task"], method_of(r))].append(r)
    mode = runs[0]["rl"].get("policy_mode", "stochastic")
    lines = ([f"# {title}", ""] if title else []) + [
        f"| task | method | seeds | demos mean | demos progress (m) | BC | random | learned policy ({mode}) | length | "
        "progress (m) | beats+ | other mode | its progress (m) | beats+ |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for (task, method), rs in sorted(groups.items()):
        others = [_other(r) for r in rs]
        lines.append(
            f"| {task} | {method} | {len(rs)} | {ms([r['demos']['mean'] for r in rs], 1)} | "
            f"{ms([r['demos']['mean_progress'] for r in rs], 1)} | {ms([r['bc']['mean'] for r in rs], 1)} | "
            f"{ms([r['random']['mean'] for r in rs], 1)} | **{ms([r['rl']['mean'] for r in rs], 1)}** | "
            f"{ms([r['rl']['mean_length'] for r in rs])} | {ms([r['rl']['mean_progress'] for r in rs], 1)} | "
            f"{sum(beats(r) for r in rs)} of {len(rs)} | {ms([o['rl']['mean'] if o else None for o in others], 1)} | "
            f"{ms([o['rl']['mean_progress'] if o else None for o in others], 1)} | "
            f"{sum(beats(o) for o in others if o)} of {len(rs)} |")
    lines += ["", "Mean +- sample std over seeds (n - 1). beats+: seeds whose learned policy is above the "
              "demonstrations' mean return with at least their progress (`lerp.outcome.beats_with_progress`). "
              "Other mode: the same policy evaluated with its mean action (deterministic).", "", "Per run:", "",
              "| run | demos (return, m) | learned policy (return +- std over episodes, length, m) | beats+ | "
              "other mode (return, m) | beats+ |", "|---|---|---|---|---|---|"]
    for r in runs:
        d, rl, o = r["demos"], r["rl"], _other(r)
        other = f"{o['rl']['mean']:.1f}, {o['rl']['mean_progress']:.1f} m" if o else "n/a"
        lines.append(f"| {run_name(r)} | {d['mean']:.1f}, {d['mean_progress']:.1f} m | {rl['mean']:.1f} +- "
                     f"{rl['std']:.1f}, {rl['mean_length']:.0f}, {rl['mean_progress']:.1f} m | "
                     f"{'yes' if beats(r) else 'no'} | {other} | {'yes' if o and beats(o) else 'no'} |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.quick", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run folders or folders of runs")
    ap.add_argument("--title", default="")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    emit(table(reports(args.runs), args.title), args.out)


if __name__ == "__main__":
    main()
