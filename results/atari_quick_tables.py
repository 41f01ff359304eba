"""Tables of the Atari quick runs from their reports: per seed the demonstrations' mean and best, BC, random,
LERP and D-REX (stochastic, the deterministic mode beside it), the learned reward's test-pair accuracy, and
each run's wall time per stage. Copies each report (JSON, markdown, learning curve) under OUT.

    python results/atari_quick_tables.py OUT RUN...   (e.g. results/atari-quick runs/kfm/KungFuMaster-*)
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path


def main() -> None:
    out = Path(sys.argv[1])
    reports = {}
    for run in map(Path, sys.argv[2:]):
        if (run / "report.json").exists():
            reports[run.name] = json.loads((run / "report.json").read_text())
            frozen = run / "demonstrator" / "demonstrator.json"
            reports[run.name]["frozen_at"] = json.loads(frozen.read_text())["timesteps"] if frozen.exists() else ""
            dest = out / "runs" / run.name
            dest.mkdir(parents=True, exist_ok=True)
            for name in ("report.json", "report.md", "learning_curve.png", "noise_curve.png"):
                if (run / name).exists():
                    shutil.copy(run / name, dest / name)
    by_seed: dict[int, dict[str, dict]] = {}
    for r in reports.values():
        by_seed.setdefault(r["seed"], {})[r["method"]] = r
    lines = ["| seed | demonstrations mean (best) | BC | random | LERP (deterministic) | D-REX (deterministic) "
             "| LERP beats demos |", "|---|---|---|---|---|---|---|"]
    for seed in sorted(by_seed):
        runs = by_seed[seed]
        base = runs.get("lerp") or next(iter(runs.values()))
        d = base["demos"]

        def cell(m: str, runs: dict[str, dict] = runs) -> str:
            if m not in runs:
                return "not run"
            rl = runs[m]["rl"]
            return f"{rl['mean']:.0f} +- {rl['std']:.0f} ({rl['other_mode']['mean']:.0f})"

        beats = "yes" if "lerp" in runs and runs["lerp"]["rl"]["mean"] > d["mean"] else "no"
        lines.append(f"| {seed} | {d['mean']:.0f} ({d['best']:.0f}) | {base['bc']['mean']:.0f} | "
                     f"{base['random']['mean']:.0f} | {cell('lerp')} | {cell('drex')} | "
                     f"{beats if 'lerp' in runs else '-'} |")
    lines += ["", "| run | test-pair accuracy | corr. synthetic | demonstrator frozen at (steps) | "
              "PPO steps | wall time per stage (s) | total (min) |", "|---|---|---|---|---|---|---|"]
    for name, r in sorted(reports.items()):
        rew = r["reward"]
        acc = rew.get("pref_acc_entire", rew.get("preference_accuracy", float("nan")))
        corr = rew.get("corr_synthetic", float("nan"))
        t = r["timing"]
        stages = ", ".join(f"{k} {v:.0f}" for k, v in t.items() if v >= 1)
        frozen = r["frozen_at"]
        lines.append(f"| {name} | {acc:.3f} | {corr:.3f} | {frozen} | {r['rl']['timesteps']} | {stages} | "
                     f"{sum(t.values()) / 60:.0f} |")
    text = "\n".join(lines) + "\n"
    (out / "tables.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
