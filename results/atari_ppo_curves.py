"""PPO on the true score, seed 0, the quick preset's PPO: each checkpoint's score (stochastic policy), from the
demonstrator stages of exploration runs made with ``lerp run --task ALE/<Game>-v5 --preset quick --seed 0
--until demonstrator --target-return none --demonstrator-steps N --checkpoint-every 25600 --out DIR/<Game>``.
The first four games (``runs/atari-explore``, session 7) were scored over a checkpoint's first 1000 agent steps
(3 games), the later ones (``runs/atari-targets``, session 14) over 8 full games (the presets' test since
session 9); the table says which.

    python results/atari_ppo_curves.py RUNS_DIR [RUNS_DIR ...] OUT
    (python results/atari_ppo_curves.py runs/atari-explore runs/atari-targets results/atari-quick)
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> None:
    *dirs, out = (Path(p) for p in sys.argv[1:])
    out.mkdir(parents=True, exist_ok=True)
    curves, scored = {}, {}
    for runs in dirs:
        for info in sorted(runs.glob("*/demonstrator/demonstrator.json")):
            game = info.parent.parent.name
            d = json.loads((info.parent.parent / "config.json").read_text())["demonstrator"]
            cap = d.get("checkpoint_max_steps", 1000)
            scored[game] = (f"{d.get('checkpoint_episodes', 3)} full games" if cap >= 27_000
                            else f"{d.get('checkpoint_episodes', 3)} games, first {cap} steps")
            saved = json.loads(info.read_text())["checkpoints"]
            curves[game] = [{"timesteps": c["timesteps"], "score": c["eval_return"]} for c in saved]
    (out / "ppo-true-score.json").write_text(json.dumps({"scored_over": scored, "curves": curves}, indent=1) + "\n")
    fig, ax = plt.subplots(figsize=(6, 4))
    for game, rows in curves.items():
        ax.plot([r["timesteps"] / 1000 for r in rows], [r["score"] for r in rows], "o-",
                label=f"{game} ({scored[game]})")
    ax.set_xlabel("PPO agent steps (thousands)")
    ax.set_ylabel("score of a checkpoint")
    ax.set_yscale("log")
    ax.set_title("PPO on the true score, seed 0 (quick preset's PPO)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "ppo-true-score.png", dpi=100)
    lines = ["| game | scored over | " + " | ".join(f"{r['timesteps'] // 1000}k" for r in max(curves.values(), key=len))
             + " |"]
    lines.append("|---|---|" + "---|" * max(len(v) for v in curves.values()))
    for game, rows in curves.items():
        lines.append(f"| {game} | {scored[game]} | " + " | ".join(f"{r['score']:.0f}" for r in rows) + " |")
    (out / "ppo-true-score.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
