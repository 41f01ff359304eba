"""Tables over many runs: ``lerp summarize RUN... --out FILE.md`` (returns, as in Table 1)."""

from __future__ import annotations

import json
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lerp.analysis import stats
from lerp.errors import LerpError
from lerp.io import read_json
from lerp.outcome import verdict
from lerp.pipeline.method import methods


def load_reports(paths: Sequence[str | Path]) -> list[dict[str, Any]]:
    reports = []
    for p in paths:
        f = Path(p) / "report.json"
        if not f.exists():
            raise LerpError(f"{p} has no report.json (run `lerp run` or `lerp report` on it first)")
        r = read_json(f)
        r["_path"] = str(p)
        reports.append(r)
    return reports


_ms = stats.format_mean_std


def _one_mode(r: dict[str, Any]) -> bool:
    """Whether a report's method has a policy of one mode (``Method.one_policy_mode``: BC acts with its mean
    action, random samples); a method this version does not know has not."""
    method = methods().get(r.get("method") or r.get("objective") or "")
    return method is not None and method.one_policy_mode


def choose_mode(reports: Sequence[dict[str, Any]]) -> str:
    """The policy mode a table of these runs reports: the one most of their learned policies were evaluated
    in first ('stochastic', the reference's protocol, on a tie); each run then gives its value in that mode
    (:func:`in_mode`), so no row averages the two."""
    modes = [r["rl"].get("policy_mode") for r in reports if r.get("rl") and not _one_mode(r)]
    return max(("stochastic", "deterministic"), key=modes.count)


def in_mode(r: dict[str, Any], mode: str) -> dict[str, Any] | None:
    """A run's evaluation of its learned policy in ``mode``: its ``rl`` or its ``rl.other_mode`` (with the
    episodes and steps of ``rl``); a policy that has one mode (the bc and random methods) gives its own; a
    report that kept the other mode only gives no value (``mean`` None) and that one as its ``other_mode``."""
    rl = r.get("rl")
    if not rl:
        return None
    other = rl.get("other_mode")
    if other is None and rl.get("policy_mode") not in (mode, None) and \
            not _one_mode(r):  # an older report kept the other mode only
        kept = {k: rl[k] for k in ("policy_mode", "mean", "std", "mean_length", "mean_progress") if k in rl}
        return {"policy_mode": mode, "mean": None, "std": None, "mean_length": None, "mean_progress": None,
                "episodes": rl.get("episodes"), "timesteps": rl.get("timesteps"), "other_mode": kept}
    if rl.get("policy_mode") == mode or not other:
        return dict(rl)
    return {**{k: v for k, v in rl.items() if k != "other_mode"}, **other,
            "other_mode": {k: v for k, v in rl.items() if k in other}}


def summarize(reports: list[dict[str, Any]]) -> tuple[str, dict[str, Any]]:
    """Markdown and JSON: one row per (task, method) with mean +- sample std over seeds, then one per run.
    Every learned policy is reported in one mode first (:func:`choose_mode`), the other beside it."""
    mode = choose_mode(reports)
    other = {"stochastic": "deterministic", "deterministic": "stochastic"}[mode]
    reports = [{**r, "rl": in_mode(r, mode)} for r in reports]
    groups: dict[tuple[str, str], list[dict[str, Any]]] = defaultdict(list)
    for r in reports:
        groups[(r["task"], r.get("method") or r["objective"])].append(r)
    single = sorted({f"{k[1]} ({r['rl']['policy_mode']})" for k, rs in groups.items() for r in rs
                     if r.get("rl") and r["rl"].get("policy_mode") not in (mode, None)})
    other_only = sorted(Path(r["_path"]).name for r in reports if r.get("rl") and r["rl"]["mean"] is None)
    labels = {r.get("progress_label", "forward progress (m)") for r in reports}
    prog = "progress (m)" if labels == {"forward progress (m)"} else "progress"  # Atari: the score, CartPole: steps
    lines = [f"| task | method | seeds | demos mean | demos best | BC | random | learned policy ({mode}) | length | "
             f"{prog} | demos {prog} | beats demos | learned policy ({other}) | {prog} | beats demos "
             "| wall time (min) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    rows = []
    for (task, obj), rs in sorted(groups.items()):
        ok = [r for r in rs if r.get("rl") and r.get("demos") and r["rl"]["mean"] is not None]
        if not ok:
            continue
        wins = sum(1 for r in ok if r["rl"]["mean"] > r["demos"]["mean"])
        wall = [sum(v for v in r["timing"].values() if v) / 60 for r in ok]
        row: dict[str, Any] = {"task": task, "objective": obj, "seeds": [r["seed"] for r in ok],
               "runs": len(rs), "demos_mean": [r["demos"]["mean"] for r in ok],
               "demos_best": [r["demos"]["best"] for r in ok],
               "bc": [r["bc"]["mean"] for r in ok], "random": [r["random"]["mean"] for r in ok],
               "rl": [r["rl"]["mean"] for r in ok], "rl_length": [r["rl"]["mean_length"] for r in ok],
               "rl_progress": [r["rl"]["mean_progress"] for r in ok],
               "demos_progress": [r["demos"].get("mean_progress") for r in ok], "wins": wins, "wall_min": wall,
               "policy_mode": ok[0]["rl"].get("policy_mode"),
               "rl_other_mode": [(r["rl"].get("other_mode") or {}).get("mean") for r in ok],
               "rl_other_mode_progress": [(r["rl"].get("other_mode") or {}).get("mean_progress") for r in ok],
               "wins_other_mode": sum(1 for r in ok if (r["rl"].get("other_mode") or {}).get("mean", -np.inf)
                                      > r["demos"]["mean"])}
        rows.append(row)
        seeds = f"{len(ok)}" if len(ok) == len(rs) else f"{len(ok)} of {len(rs)}"
        lines.append(f"| {task} | {obj} | {seeds} | {_ms(row['demos_mean'])} | {_ms(row['demos_best'])} | "
                     f"{_ms(row['bc'])} | {_ms(row['random'])} | **{_ms(row['rl'])}** | {_ms(row['rl_length'], 0)} | "
                     f"{_ms(row['rl_progress'])} | {_ms(row['demos_progress'])} | {wins}/{len(ok)} | "
                     f"{_ms(row['rl_other_mode'])} | {_ms(row['rl_other_mode_progress'])} | "
                     f"{row['wins_other_mode']}/{len(ok)} | {_ms(wall)} |")
    lines += ["", "Mean +- sample standard deviation over seeds; `k of n`: runs with a value among those given."]
    if single:
        lines.append(f"Policies with one mode, shown in the {mode} column: {', '.join(single)}.")
    if other_only:
        lines.append(f"Evaluated {other} only (older reports; left out of the rows): {', '.join(other_only)}.")
    unfinished = [Path(r["_path"]).name for r in reports if not (r.get("rl") and r.get("demos"))]
    if unfinished:
        lines.append(f"Not evaluated (left out of the rows): {', '.join(sorted(unfinished))}.")
    lines += ["", "Per run:", "",
              f"| run | demos mean | learned policy ({mode}) | length | {prog} | verdict | "
              f"learned policy ({other}) | verdict |", "|---|---|---|---|---|---|---|---|"]
    unit = " m" if prog.endswith("(m)") else ""
    for r in sorted(reports, key=lambda r: (r["task"], r.get("method") or r["objective"], r["seed"])):
        if r.get("rl") and r.get("demos") and r["rl"]["mean"] is not None:
            o = r["rl"].get("other_mode")
            alt = {**r, "rl": {**r["rl"], **o}} if o else None
            lines.append(f"| {Path(r['_path']).name} | {r['demos']['mean']:.1f} | "
                         f"{r['rl']['mean']:.1f} +- {r['rl']['std']:.1f} | {r['rl']['mean_length']:.0f} | "
                         f"{r['rl']['mean_progress']:.1f} | {verdict(r)} | "
                         + (f"{o['mean']:.1f} +- {o['std']:.1f}, {o['mean_progress']:.1f}{unit} | {verdict(alt)} |"
                            if o and alt else "n/a | |"))
    return "\n".join(lines) + "\n", {"groups": rows, "policy_mode": mode}


def write_summary(paths: list[str | Path], out: Path, title: str = "Returns") -> str:
    md, data = summarize(load_reports(paths))
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(f"# {title}\n\n{md}")
    out.with_suffix(".json").write_text(json.dumps(data, indent=2) + "\n")
    return md
