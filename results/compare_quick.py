"""Per-run comparison of results/mujoco-quick.json against an earlier version of it (same seeds).

    python results/compare_quick.py OLD.json results/mujoco-quick.json
"""

import json
import sys
from pathlib import Path

old, new = (json.loads(Path(p).read_text()) for p in sys.argv[1:3])


def runs(d):
    out = {}
    for g in d["groups"]:
        name = g.get("method") or g["objective"]
        for i, seed in enumerate(g["seeds"]):
            out[(g["task"], name, seed)] = (g["rl"][i], g["rl_other_mode"][i])
    return out


a, b = runs(old), runs(new)
print("| task | method | seed | before (stochastic / deterministic) | now | same |")
print("|---|---|---|---|---|---|")
for key in sorted(set(a) | set(b)):
    x, y = a.get(key), b.get(key)
    same = "yes" if x and y and abs(x[0] - y[0]) < 0.05 and abs(x[1] - y[1]) < 0.05 else ("new" if not x else "no")
    fx = f"{x[0]:.1f} / {x[1]:.1f}" if x else "-"
    fy = f"{y[0]:.1f} / {y[1]:.1f}" if y else "-"
    print(f"| {key[0]} | {key[1]} | {key[2]} | {fx} | {fy} | {same} |")
