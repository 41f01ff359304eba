"""What ``--candidates K`` chose, per seed: every BC candidate's MMD to the demonstrations and the true returns of
its noise-free selection episodes (recorded for this table, never read by the selection), beside the
demonstrations' mean return and the kept BC's noise rollouts at eta = 0 (the report's noise curve).

    python -m experiments.bc_selection RUNS... [--out FILE.md]

Each run folder holds its BC stage's ``bc/training.json`` (or a copy, ``bc-training.json``) and its
``report.json``. Nothing is rerun.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from experiments.common import by_seed, emit, reports
from lerp.io import read_json


def _training(run: Path) -> dict | None:
    for path in (run / "bc" / "training.json", run / "bc-training.json"):
        if path.exists():
            return read_json(path)
    return None


def table(runs: list[Path]) -> str:
    keyed = by_seed(reports(runs))
    lines = ["| seed | demonstrations (return) | candidate: MMD, selection returns (not used) | kept "
             "| kept BC at eta 0 (return) |", "|---|---|---|---|---|"]
    rows = changed = 0
    for (_, seed), r in sorted(keyed.items(), key=lambda kv: kv[0][1]):
        info = _training(Path(r["_path"]))
        if info is None or "candidates" not in info:
            continue
        cells = []
        for row in info["candidates"]:
            text = f"{row['candidate']}: {row['mmd']:.4f}, {' / '.join(f'{x:.0f}' for x in row['returns_not_used'])}"
            cells.append(f"**{text}**" if row["candidate"] == info["chosen_candidate"] else text)
        at0 = next((c["mean_return"] for c in r.get("noise_curve") or [] if c["eta"] == 0.0), None)
        changed += info["chosen_candidate"] != 0
        rows += 1
        lines.append(f"| {seed} | {np.mean(r['demos']['returns']):.0f} | {'<br>'.join(cells)} | "
                     f"{info['chosen_candidate']} | {'' if at0 is None else f'{at0:.0f}'} |")
    lines += ["", f"Candidate 0 is the base run's own BC; another candidate was kept on {changed} of {rows} seeds "
              "(MMD: squared maximum mean discrepancy between the candidate's noise-free states and the "
              "demonstrations', both standardised by the demonstrations)."]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(prog="python -m experiments.bc_selection", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("runs", nargs="+", type=Path, help="run folders or folders of runs")
    ap.add_argument("--out", type=Path, default=None)
    args = ap.parse_args(argv)
    emit(table(args.runs), args.out)


if __name__ == "__main__":
    main()
