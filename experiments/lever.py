"""One lever against its base, seed by seed, from finished runs (nothing is rerun).

    python -m experiments.lever returns --base BASE... --lever LEVER... [--name NAME] [--out FILE.md]
    python -m experiments.lever reward --base BASE/report.json --lever LEVER/report.json [--metric corr_better]

``returns``: base and lever runs (run folders or folders of runs) paired by (task, seed). Per seed the
demonstrations' mean return and progress, then for each arm the stochastic return, episode length, progress and
the deterministic return, flagged **beats+** where it beats the demonstrations with their progress; per task
mean +- sample std, the count that beat, and the mean paired difference (lever minus base) with its 95% bootstrap
interval. ``reward``: one reward metric of two ``lerp analyze`` reports of the same seeds, side by side, with the
same paired interval.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from experiments.common import beats, by_seed, emit, ms, paired_interval, reports
from lerp.io import read_json


def _cell(r: dict[str, Any]) -> str:
    rl = r["rl"]
    det = (rl.get("other_mode") or {}).get("mean")
    flag = " **beats+**" if beats(r) else ""
    det_text = f", det {det:.0f}" if det is not None else ""
    return f"{rl['mean']:.0f}, {rl['mean_length']:.0f}, {rl['mean_progress']:.1f} m{det_text}{flag}"


def _interval(diff: np.ndarray) -> str:
    if len(diff) < 2:
        return f"{diff.mean():+.0f}"
    low, high = paired_interval(diff)
    return f"{diff.mean():+.0f} [{low:+.0f}, {high:+.0f}]"


def returns_table(base: list[dict[str, Any]], lever: list[dict[str, Any]], name: str = "lever",
                  base_name: str = "base") -> str:
    b, v = by_seed(base), by_seed(lever)
    keys = sorted(set(b) & set(v))
    lines = [f"| task | seed | demos (return, m) | {base_name} (return, length, m, det) | {name} |",
             "|---|---|---|---|---|"]
    for k in keys:
        d = b[k]["demos"]
        lines.append(f"| {k[0]} | {k[1]} | {d['mean']:.0f}, {d['mean_progress']:.1f} m | {_cell(b[k])} | "
                     f"{_cell(v[k])} |")
    lines += ["", f"| task | seeds | {base_name} mean +- std | {base_name} beats+ | {name} mean +- std | {name} beats+ "
              "| paired difference (95% bootstrap) |", "|---|---|---|---|---|---|---|"]
    for task in sorted({k[0] for k in keys}):
        ks = [k for k in keys if k[0] == task]
        rb, rv = [b[k]["rl"]["mean"] for k in ks], [v[k]["rl"]["mean"] for k in ks]
        lines.append(f"| {task} | {len(ks)} | {ms(rb)} | {sum(beats(b[k]) for k in ks)} of {len(ks)} | {ms(rv)} | "
                     f"{sum(beats(v[k]) for k in ks)} of {len(ks)} | {_interval(np.subtract(rv, rb))} |")
    lines += ["", f"Mean +- sample std over seeds; beats+: above the demonstrations' mean return with at least their "
              f"progress; paired difference: {name} minus {base_name}, mean over seeds, 95% percentile bootstrap."]
    unpaired = sorted(f"{t} seed {s}" for t, s in set(b) ^ set(v))
    if unpaired:
        lines.append(f"Without a pair (left out): {', '.join(unpaired)}.")
    return "\n".join(lines) + "\n"


def reward_table(base: Path, lever: Path, metric: str, name: str = "lever") -> str:
    def by_key(path: Path) -> dict[tuple[str, int], float]:
        return {(r["task"], int(r["seed"])): float(r[metric]) for r in read_json(path)["runs"]}

    b, v = by_key(base), by_key(lever)
    keys = sorted(set(b) & set(v))
    lines = [f"| task | seed | base {metric} | {name} |", "|---|---|---|---|"]
    lines += [f"| {k[0]} | {k[1]} | {b[k]:.2f} | {v[k]:.2f} |" for k in keys]
    bb, vv = np.array([b[k] for k in keys]), np.array([v[k] for k in keys])
    low, high = paired_interval(vv - bb)
    lines += ["", f"{len(keys)} seeds: base {ms(list(bb), 2)}, {name} {ms(list(vv), 2)} (mean +- sample std); "
              f"paired difference {np.mean(vv - bb):+.2f} [{low:+.2f}, {high:+.2f}] (95% bootstrap); "
              f"higher on {int((vv > bb).sum())} of {len(keys)}"]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.lever", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="command", required=True)
    r = sub.add_parser("returns", help="returns of a lever's runs against its base's, paired by seed")
    r.add_argument("--base", nargs="+", required=True, help="the base's run folders or folders of runs")
    r.add_argument("--lever", nargs="+", required=True, help="the lever's run folders or folders of runs")
    r.add_argument("--name", default="lever")
    r.add_argument("--base-name", default="base")
    r.add_argument("--method", default=None, help="only runs of this method (default: every method found)")
    r.add_argument("--out", type=Path, default=None)
    w = sub.add_parser("reward", help="one reward metric of two `lerp analyze` reports, paired by seed")
    w.add_argument("--base", required=True, type=Path)
    w.add_argument("--lever", required=True, type=Path)
    w.add_argument("--name", default="lever")
    w.add_argument("--metric", default="corr_better")
    w.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    if args.command == "returns":
        text = returns_table(reports(args.base, args.method), reports(args.lever, args.method), args.name,
                             args.base_name)
    else:
        text = reward_table(args.base, args.lever, args.metric, args.name)
    emit(text, args.out)


if __name__ == "__main__":
    main()
