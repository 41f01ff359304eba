"""Is the PPO budget short? Per run, the learning curve on the true return (the report's ``curve``: the stochastic
policy's mean over the curve's episodes, each point averaged with the one before it so that one point's few
episodes do not decide a verdict): the return at half the budget, three quarters and the end, the peak and where
it was, and how the last quarter moved. A run "fell after its peak" if it ends more than 10% of the
demonstrations' mean return (at least 50) below its peak ("recovering" if its last quarter gained more than
that), else it is "rising" if its last quarter gained more than that, else "flat". The last line counts the runs
that end below the demonstrations' mean while still rising (those more steps might help) and those above it at
their peak but not at the end. Nothing is rerun.

    python -m experiments.curve_budget RUNS... [--name base] [--out FILE.md]
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

from experiments.common import emit, reports, run_name


def verdict(curve: list[dict[str, Any]], demos: float) -> tuple[str, dict[str, float]]:
    steps = [p["timesteps"] for p in curve][1:]
    raw = [p["mean_return"] for p in curve]
    ret = [(a + b) / 2 for a, b in zip(raw[:-1], raw[1:], strict=True)]  # each point with the one before it
    end = steps[-1]

    def at(frac: float) -> float:
        i = min(range(len(steps)), key=lambda k: abs(steps[k] - frac * end))
        return ret[i]

    peak = max(range(len(ret)), key=lambda k: ret[k])
    tol = max(50.0, 0.1 * abs(demos))
    gain = ret[-1] - at(0.75)
    if ret[peak] - ret[-1] > tol:
        kind = "fell after its peak" + (", recovering" if gain > tol else "")
    else:
        kind = "rising" if gain > tol else "flat"
    return kind, {"half": at(0.5), "three_quarters": at(0.75), "end": ret[-1], "peak": ret[peak],
                  "peak_at": steps[peak], "gain": gain, "steps": end, "tol": tol}


def table(runs: list[dict[str, Any]], name: str = "") -> str:
    lines = [f"Curves of {name or 'the runs'} (true return, stochastic policy):", "",
             "| run | demos | at 1/2 | at 3/4 | end | peak (at) | last quarter | verdict |",
             "|---|---|---|---|---|---|---|---|"]
    kinds: dict[str, int] = {}
    short = passed = 0
    for r in runs:
        demos = r["demos"]["mean"]
        kind, v = verdict(r["curve"], demos)
        kinds[kind] = kinds.get(kind, 0) + 1
        passed += int(v["peak"] > demos >= v["end"])
        short += int(v["gain"] > v["tol"] and v["end"] < demos)
        lines.append(f"| {run_name(r)} | {demos:.0f} | {v['half']:.0f} | {v['three_quarters']:.0f} | {v['end']:.0f} | "
                     f"{v['peak']:.0f} ({v['peak_at'] // 1000:.0f}k) | {v['gain']:+.0f} | {kind} |")
    lines += ["", ", ".join(f"{k}: {n}" for k, n in sorted(kinds.items())) + f" (of {len(runs)}); below the "
              f"demonstrations and still rising at the end: {short}; above them at the peak, not at the end: {passed}"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.curve_budget", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", help="run folders or folders of runs")
    ap.add_argument("--name", default="")
    ap.add_argument("--method", default=None, help="only runs of this method")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    emit(table([r for r in reports(args.runs, args.method) if r.get("curve")], args.name), args.out)


if __name__ == "__main__":
    main()
