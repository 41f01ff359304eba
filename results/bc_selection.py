"""What `--candidates K` chose, per seed: every BC candidate's MMD to the demonstrations and the true returns of
its noise-free selection episodes (recorded for this table, never read by the selection), beside the
demonstrations and, where the run went on, the return of the kept BC's training rollouts at eta = 0.

    python results/bc_selection.py OUT.md RUN...      (e.g. runs/hcbcsel/HalfCheetah-v5-lerp-?)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main() -> None:
    out, runs = Path(sys.argv[1]), sorted(Path(p) for p in sys.argv[2:])
    lines = ["| seed | demonstrations (return) | candidate: MMD, selection returns (not used) | kept "
             "| kept BC at eta 0 (return) |", "|---|---|---|---|---|"]
    changed = 0
    for run in runs:
        info_path = run / "bc" / "training.json"
        if not info_path.exists():
            continue
        info = json.loads(info_path.read_text())
        seed = json.loads((run / "config.json").read_text())["seed"]
        demos = json.loads((run / "demos" / "demos.json").read_text()) if (run / "demos" / "demos.json").exists() \
            else None
        curve_path = run / "rollouts" / "noise_curve.json"
        at0 = next((c["mean_return"] for c in json.loads(curve_path.read_text()) if c["eta"] == 0.0), None) \
            if curve_path.exists() else None
        cells = []
        for row in info["candidates"]:
            text = f"{row['candidate']}: {row['mmd']:.4f}, {' / '.join(f'{r:.0f}' for r in row['returns_not_used'])}"
            cells.append(f"**{text}**" if row["candidate"] == info["chosen_candidate"] else text)
        changed += info["chosen_candidate"] != 0
        demo_text = f"{np.mean(demos['returns']):.0f}" if demos else ""
        lines.append(f"| {seed} | {demo_text} | {'<br>'.join(cells)} | {info['chosen_candidate']} | "
                     f"{'' if at0 is None else f'{at0:.0f}'} |")
    lines += ["", f"Candidate 0 is the base run's own BC; another candidate was kept on {changed} of "
              f"{len(lines) - 2} seeds (MMD: squared maximum mean discrepancy between the candidate's noise-free "
              "states and the demonstrations', both standardised by the demonstrations)."]
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
