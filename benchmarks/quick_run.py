"""Wall time of a whole quick-preset run, stage by stage, against the starting point of the speed-up work.

Runs ``lerp run --task HalfCheetah-v5 --preset quick --seed 0`` twice, one after the other on the same
machine: the code of the starting point (commit BASELINE_COMMIT, checked out into a temporary git
worktree and run with its own sources first on ``PYTHONPATH``) and the current code. Prints each stage's
seconds for both, the learned policy's return of both and, last, ``ratio: X``: the starting total divided
by the current total. Goal: ratio >= 2. ``--png`` draws both as stacked bars.

``--recorded`` skips the starting point's run and divides by BASELINE, the stage times recorded for it.

    python benchmarks/quick_run.py [--task HalfCheetah-v5] [--seed 0] [--recorded] [--png FILE] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BASELINE_COMMIT = "99f1223"
BASELINE: dict[str, float] = {"demonstrator": 27.45, "demos": 0.45, "unseen": 0.0, "bc": 4.59, "rollouts": 9.58,
                              "pairs": 0.23, "reward": 92.84, "rl": 166.65, "eval": 3.02}
"""Seconds per stage of the starting point, commit 99f1223 (before the speed-up work), HalfCheetah-v5 quick
seed 0, measured by this script (from a worktree) on an idle AVX-512 machine: total 304.8 s, learned policy
428.1 (results/benchmarks-quick-run.json)."""


REPO = Path(__file__).resolve().parents[1]


def run(task: str, seed: int, out: Path, src: Path | None) -> tuple[dict[str, float], dict, float]:
    """One ``lerp run``; ``src`` puts another checkout's sources first on the path."""
    env = dict(os.environ)
    if src is not None:
        env["PYTHONPATH"] = f"{src}{os.pathsep}{env.get('PYTHONPATH', '')}"
    start = time.time()
    res = subprocess.run([sys.executable, "-m", "lerp.cli", "run", "--task", task, "--preset", "quick",
                          "--seed", str(seed), "--out", str(out)], capture_output=True, text=True, env=env)
    wall = time.time() - start
    if res.returncode != 0:
        raise SystemExit(res.stderr[-3000:])
    report = json.loads((out / "report.json").read_text())
    return {k: float(v) for k, v in report["timing"].items()}, report, wall


def baseline_run(task: str, seed: int, tmp: Path) -> tuple[dict[str, float], dict, float]:
    tree = tmp / "baseline-src"
    subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-f", str(tree), BASELINE_COMMIT],
                   check=True, capture_output=True)
    try:
        return run(task, seed, tmp / "baseline-run", tree / "src")
    finally:
        subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], capture_output=True)


def draw(path: Path, sides: dict[str, dict[str, float]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    stages = [s for s in next(iter(sides.values())) if any(t.get(s, 0) > 0.5 for t in sides.values())]
    fig, ax = plt.subplots(figsize=(7, 2.2 + 0.4 * len(sides)))
    for i, (_label, timing) in enumerate(sides.items()):
        left = 0.0
        for k, stage in enumerate(stages):
            ax.barh(i, timing.get(stage, 0.0), left=left, color=f"C{k}", label=stage if i == 0 else None)
            left += timing.get(stage, 0.0)
        ax.text(left + 2, i, f"{left:.0f} s", va="center")
    ax.set_yticks(range(len(sides)), list(sides))
    ax.set_xlabel("seconds (sum of stages)")
    ax.set_xlim(0, 1.12 * max(sum(t.values()) for t in sides.values()))
    fig.legend(ncol=len(stages), fontsize=8, loc="lower center", frameon=False)
    ax.set_title("lerp run --preset quick, HalfCheetah-v5, seed 0")
    fig.tight_layout(rect=(0, 0.12, 1, 1))
    fig.savefig(path, dpi=120)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--task", default="HalfCheetah-v5")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--recorded", action="store_true", help="divide by the recorded BASELINE instead of running it")
    ap.add_argument("--png", default=None, help="draw the stage times of both as stacked bars")
    ap.add_argument("--json", default=None, help="write both sides' stage times and returns")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as name:
        tmp = Path(name)
        if args.recorded:
            base, base_ret = dict(BASELINE), float("nan")
        else:
            base, report, _ = baseline_run(args.task, args.seed, tmp)
            base_ret = float(report["rl"]["mean"])
        timing, report, wall = run(args.task, args.seed, tmp / "run", None)
    total, base_total = sum(timing.values()), sum(base.values())
    print(f"{'stage':<13} {'now':>8}   {BASELINE_COMMIT:>8}")
    for stage, seconds in timing.items():
        print(f"{stage:<13} {seconds:8.1f} s {base.get(stage, float('nan')):8.1f} s")
    print(f"{'total':<13} {total:8.1f} s {base_total:8.1f} s   (wall now {wall:.1f} s)")
    print(f"learned policy: now {report['rl']['mean']:.1f}, {BASELINE_COMMIT} {base_ret:.1f} "
          f"(demonstrations {report['demos']['mean']:.1f})")
    if args.png:
        draw(Path(args.png), {f"{BASELINE_COMMIT} (start)": base, "now": timing})
    if args.json:
        Path(args.json).write_text(json.dumps({"baseline_commit": BASELINE_COMMIT, "recorded": args.recorded,
                                               "baseline": base, "now": timing, "baseline_return": base_ret,
                                               "return": report["rl"]["mean"]}, indent=1))
    print(f"ratio: {base_total / total:.3f}")


if __name__ == "__main__":
    main()
