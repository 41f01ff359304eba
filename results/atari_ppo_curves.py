"""PPO on the true score, seed 0, the quick preset's PPO: each checkpoint's score over its first 1000 agent
steps (3 games, stochastic policy), from the demonstrator stages of exploration runs made with
``lerp run --task ALE/<Game>-v5 --preset quick --seed 0 --until demonstrator --target-return none
--demonstrator-steps N --checkpoint-every 25600 --out runs/atari-explore/<Game>``.

    python results/atari_ppo_curves.py runs/atari-explore results/atari-quick
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main() -> None:
    runs, out = Path(sys.argv[1]), Path(sys.argv[2])
    out.mkdir(parents=True, exist_ok=True)
    curves = {}
    for info in sorted(runs.glob("*/demonstrator/demonstrator.json")):
        game = info.parent.parent.name
        saved = json.loads(info.read_text())["checkpoints"]
        curves[game] = [{"timesteps": c["timesteps"], "score_first_1000_steps": c["eval_return"]} for c in saved]
    (out / "ppo-true-score.json").write_text(json.dumps(curves, indent=1) + "\n")
    fig, ax = plt.subplots(figsize=(6, 4))
    for game, rows in curves.items():
        ax.plot([r["timesteps"] / 1000 for r in rows], [r["score_first_1000_steps"] for r in rows], "o-", label=game)
    ax.set_xlabel("PPO agent steps (thousands)")
    ax.set_ylabel("score over the first 1000 agent steps")
    ax.set_yscale("log")
    ax.set_title("PPO on the true score, seed 0 (quick preset's PPO)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "ppo-true-score.png", dpi=100)
    lines = ["| game | " + " | ".join(f"{r['timesteps'] // 1000}k" for r in max(curves.values(), key=len)) + " |"]
    lines.append("|---|" + "---|" * max(len(v) for v in curves.values()))
    for game, rows in curves.items():
        lines.append(f"| {game} | " + " | ".join(f"{r['score_first_1000_steps']:.0f}" for r in rows) + " |")
    (out / "ppo-true-score.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
