"""Does a learner started from BC lose its cloned policy in PPO's first updates? Per run, from the report's learning
curve (true return and episode length of the stochastic policy): the return at step 0 (the cloned actor, before
any update), the lowest point within the first ``--window`` steps and its episode length, the end, and whether
the run beats its demonstrations with their progress. A run "collapsed early" when that lowest point falls below
``--fraction`` of the start's return (and of the demonstrations'). The last lines count how many runs of each kind
beat their demonstrations. Nothing is rerun.

    python -m experiments.early_collapse RUNS... [--window 100000] [--fraction 0.25] [--out FILE.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from experiments.common import beats, emit, reports, run_name


def early(curve: list[dict[str, Any]], demos: float, window: int, fraction: float) -> dict[str, Any]:
    """The start, the lowest point within ``window`` steps (after the start) and whether it collapsed."""
    start = curve[0]
    within = [p for p in curve[1:] if p["timesteps"] <= window] or curve[1:2]
    low = min(within, key=lambda p: p["mean_return"])
    bar = fraction * min(start["mean_return"], demos)
    return {"start": start["mean_return"], "start_length": start.get("mean_length"), "low": low["mean_return"],
            "low_at": low["timesteps"], "low_length": low.get("mean_length"), "end": curve[-1]["mean_return"],
            "collapsed": bool(low["mean_return"] < bar)}


def table(runs: list[dict[str, Any]], window: int, fraction: float) -> str:
    lines = [f"The first {window // 1000}k PPO steps of each learner (true return, stochastic policy; episode length "
             f"in brackets). Collapsed early: the lowest point below {fraction:g} x min(start, demonstrations).", "",
             "| run | demos | start | lowest (at) | curve's end | collapsed early | beats with progress |",
             "|---|---|---|---|---|---|---|"]
    kinds: dict[bool, list[bool]] = {True: [], False: []}
    for r in runs:
        e = early(r["curve"], r["demos"]["mean"], window, fraction)
        won = beats(r)
        kinds[e["collapsed"]].append(won)
        lines.append(f"| {run_name(r)} | {r['demos']['mean']:.0f} ({r['demos']['mean_length']:.0f}) | "
                     f"{e['start']:.0f} ({e['start_length']:.0f}) | {e['low']:.0f} ({e['low_length']:.0f}) at "
                     f"{e['low_at'] // 1000}k | {e['end']:.0f} | {'yes' if e['collapsed'] else 'no'} | "
                     f"{'yes' if won else 'no'} |")
    lines += [""] + [f"{'Collapsed early' if k else 'Did not collapse'}: {len(v)} runs, {sum(v)} beat their "
                     "demonstrations with their progress." for k, v in kinds.items() if v]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.early_collapse", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run folders or folders of runs")
    ap.add_argument("--window", type=int, default=100_000, help="PPO steps after the start to look at")
    ap.add_argument("--fraction", type=float, default=0.25)
    ap.add_argument("--method", default=None, help="only runs of this method")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    runs = [r for r in reports(args.runs, args.method) if r.get("curve") and len(r["curve"]) > 1]
    emit(table(runs, args.window, args.fraction), args.out)


if __name__ == "__main__":
    main()
