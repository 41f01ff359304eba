"""Does the validation-loss tie-break explain a LERP return that moved with the layout change?

Before the layout change, reward early stopping broke ties of validation accuracy with D-REX's loss
whatever the objective; now it uses the objective's own loss. This retrains a run's reward stage with the
old rule (every other input identical: the run's own rollouts and pairs), then PPO on it, and prints the
members' chosen updates and the return, to set beside the session-2 table.

    python results/layout-check/old_tiebreak.py runs/HalfCheetah-v5-lerp-2 /tmp/tiebreak-hc2
"""

import shutil
import sys
from pathlib import Path

import torch

import lerp.rewards.training as training
from lerp.cli import main

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
shutil.copytree(src, dst)
new_loss = training._loss


def old_rule(ret, pairs, rows, cfg, distance):
    if torch.is_grad_enabled():  # the training loss: the objective's, as before and now
        return new_loss(ret, pairs, rows, cfg, distance)
    return torch.nn.functional.softplus(-(ret[:, 0] - ret[:, 1])).mean()  # validation: D-REX's, as before


training._loss = old_rule
raise SystemExit(main(["run", "--out", str(dst), "--redo", "reward"]))
