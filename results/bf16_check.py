"""bfloat16 against float32 reward training, seed for seed on the same pairs.

    python results/bf16_check.py sweeps/perf-old/runs sweeps/bf16check

The first folder's runs trained their reward in float32; the second's are the same runs with only the
reward stage redone in bfloat16 (``lerp run --until reward --reuse RUN --precision bfloat16``, the
demonstrator, BC, rollouts and pairs copied). Prints, per run, both rewards' preference accuracy on the
test pairs and Pearson correlations with the true return (held-out noise rollouts, demonstrations), and
the mean differences with their standard errors. Markdown on stdout.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

KEYS = ("pref_acc_entire", "corr_synthetic", "corr_initial")


def metrics(folder: Path) -> dict[str, dict]:
    out = {}
    for path in sorted(folder.glob("*/reward/metrics.json")):
        out[path.parent.parent.name] = json.loads(path.read_text())
    return out


def main() -> None:
    f32, bf16 = metrics(Path(sys.argv[1])), metrics(Path(sys.argv[2]))
    names = sorted(set(f32) & set(bf16))
    print("| run | " + " | ".join(f"{k} float32 / bfloat16" for k in KEYS) + " |")
    print("|---|" + "---|" * len(KEYS))
    diffs: dict[str, list[float]] = {k: [] for k in KEYS}
    for n in names:
        cells = []
        for k in KEYS:
            a, b = f32[n].get(k), bf16[n].get(k)
            cells.append(f"{a:.3f} / {b:.3f}")
            if a is not None and b is not None and np.isfinite(a) and np.isfinite(b):
                diffs[k].append(b - a)
        print(f"| {n} | " + " | ".join(cells) + " |")
    print()
    for k, d in diffs.items():
        d_arr = np.array(d)
        se = d_arr.std(ddof=1) / np.sqrt(len(d_arr)) if len(d_arr) > 1 else float("nan")
        print(f"- {k}: bfloat16 - float32 = {d_arr.mean():+.3f} +- {se:.3f} (mean +- s.e., {len(d_arr)} runs)")


if __name__ == "__main__":
    main()
