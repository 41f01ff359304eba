"""Do the learners' falls follow PPO updates that move the policy too far?

Reads each learner's TensorBoard log (``RUN/rl/tensorboard`` or ``RUN/.rl.partial/tensorboard``: a run still
going), finds its falls (the training episodes' true return drops by at least ``--drop`` within ``--within``
steps, from a level the run had held), and reports PPO's approx_kl, clip fraction and action std before each
fall against the same run's updates elsewhere. No true reward is read by the learner; this only looks.

    python -m experiments.ppo_stability RUN... --out results/ppo-stability.md
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import numpy as np
from tensorboard.backend.event_processing.event_accumulator import EventAccumulator


def series(run: Path) -> dict[str, np.ndarray] | None:
    logs = sorted(run.glob("rl/tensorboard/*")) or sorted(run.glob(".rl.partial/tensorboard/*"))
    if not logs:
        return None
    ea = EventAccumulator(str(logs[-1]), size_guidance={"scalars": 0})
    ea.Reload()
    out = {}
    for tag, key in (("train/approx_kl", "kl"), ("train/clip_fraction", "clip"), ("train/std", "std"),
                     ("rollout/true_return", "ret")):
        if tag not in ea.Tags()["scalars"]:
            return None
        out[key] = np.array([(e.step, e.value) for e in ea.Scalars(tag)], float)
    return out


def falls(ret: np.ndarray, drop: float, within: float) -> list[tuple[float, float, float]]:
    """(step where the fall starts, return before, return after): the return at a step minus the lowest
    return within ``within`` steps after it, at least ``drop``; one fall per ``2 * within`` steps."""
    steps, vals = ret[:, 0], ret[:, 1]
    found: list[tuple[float, float, float]] = []
    for i in range(len(steps)):
        if found and steps[i] < found[-1][0] + 2 * within:
            continue
        later = (steps > steps[i]) & (steps <= steps[i] + within)
        if later.any() and vals[i] - vals[later].min() >= drop:
            found.append((steps[i], vals[i], float(vals[later].min())))
    return found


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.ppo_stability", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--drop", type=float, default=500.0, help="a fall: the return drops at least this much")
    ap.add_argument("--within", type=float, default=60_000, help="... within this many steps")
    ap.add_argument("--before", type=float, default=30_000, help="updates looked at before a fall's start")
    ap.add_argument("--spike", type=float, default=0.5, help="an update with approx_kl above this is a spike")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args(argv)
    rows: list[dict[str, Any]] = []
    before_kl: list[float] = []
    other_kl: list[float] = []
    for run in args.runs:
        s = series(run)
        if s is None:
            continue
        kl = s["kl"]
        fs = falls(s["ret"], args.drop, args.within)
        near = np.zeros(len(kl), bool)
        for start, _, _ in fs:
            near |= (kl[:, 0] > start - args.before) & (kl[:, 0] <= start + args.within)
        for start, hi, lo in fs:
            win = (kl[:, 0] > start - args.before) & (kl[:, 0] <= start + args.within / 2)
            before_kl.append(float(kl[win, 1].max()) if win.any() else float("nan"))
            std_at = s["std"][np.searchsorted(s["std"][:, 0], start).clip(0, len(s["std"]) - 1), 1]
            rows.append({"run": str(run), "step": int(start), "from": round(hi), "to": round(lo),
                         "max_kl_near": before_kl[-1], "std": float(std_at)})
        # the same-length windows elsewhere in the run, for the base rate of spikes
        width = args.before + args.within / 2
        edges = np.arange(kl[0, 0], kl[-1, 0] - width, width)
        for e in edges:
            win = (kl[:, 0] > e) & (kl[:, 0] <= e + width)
            if win.any() and not near[win].any():
                other_kl.append(float(kl[win, 1].max()))
        rows.append({"run": str(run), "summary": True, "updates": len(kl),
                     "kl_median": float(np.median(kl[:, 1])), "clip_median": float(np.median(s["clip"][:, 1])),
                     "spikes": int((kl[:, 1] > args.spike).sum()), "falls": len(fs),
                     "std_first_last": [float(s["std"][0, 1]), float(s["std"][-1, 1])],
                     "steps": [int(kl[0, 0]), int(kl[-1, 0])]})
    b, o = np.array(before_kl), np.array(other_kl)
    spike_b = float(np.mean(b > args.spike)) if len(b) else float("nan")
    spike_o = float(np.mean(o > args.spike)) if len(o) else float("nan")
    lines = ["# PPO's updates before the learners' falls", "",
             f"A fall: the training episodes' true return drops at least {args.drop:.0f} within "
             f"{args.within / 1000:.0f}k steps. Window: {args.before / 1000:.0f}k steps before a fall's start to "
             f"{args.within / 2000:.0f}k after. A spike: an update with approx_kl above {args.spike}.", "",
             f"Falls: {len(b)}; windows with a spike: **{spike_b:.0%}** of the windows around falls, "
             f"**{spike_o:.0%}** of {len(o)} windows of the same width elsewhere in the same runs.", "",
             "| run | steps logged | updates | approx_kl median | clip fraction median | spikes | falls "
             "| action std first / last |",
             "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if r.get("summary"):
            lines.append(f"| {Path(r['run']).parent.name}/{Path(r['run']).name} | {r['steps'][0]}-{r['steps'][1]} | "
                         f"{r['updates']} | {r['kl_median']:.3f} | {r['clip_median']:.2f} | {r['spikes']} | "
                         f"{r['falls']} | {r['std_first_last'][0]:.3f} / {r['std_first_last'][1]:.3f} |")
    lines += ["", "| run | fall at step | return from | to | largest approx_kl near it | action std |",
              "|---|---|---|---|---|---|"]
    for r in rows:
        if not r.get("summary"):
            lines.append(f"| {Path(r['run']).parent.name}/{Path(r['run']).name} | {r['step']} | {r['from']} | "
                         f"{r['to']} | {r['max_kl_near']:.3f} | {r['std']:.3f} |")
    args.out.write_text("\n".join(lines) + "\n")
    args.out.with_suffix(".json").write_text(json.dumps({"rows": rows, "spike_rate_near_falls": spike_b,
                                                         "spike_rate_elsewhere": spike_o, "args": {
                                                             k: str(v) for k, v in vars(args).items()}}, indent=1))
    print("\n".join(lines[:6]))


if __name__ == "__main__":
    main()
