"""Is there something to rank? Two checks on a run's data before its pairs are drawn, read from the noise curve
(:func:`~lerp.data.rollouts.noise_curve`) and the demonstrations' returns.

* The demonstrations are above random play by a margin. Random play is the noisiest level's rollouts: at
  eta = 1, pi_eta = eta U + (1 - eta) pi_0 (eq. 10) is the uniform policy itself. The margin is one standard
  deviation of those returns (at least a tenth of their mean's size): demonstrations within it come from a
  player little better than random, whatever the checkpoint that recorded them scored.
* The noise curve falls: the mean return decreases with eta (Spearman's rho over the levels at most
  :data:`MAX_RHO`) and the least noisy third of the levels averages above the noisiest by the same margin (a
  third, not the least noisy level alone: BC's own episodes at eta = 0 can all fail the same way). Where it does
  not, the pairs' noise labels say little about the return, and the reward learns what else the rollouts differ
  in.

A failed check does not stop a run (a user may study exactly that case); the pairs stage says so when it draws
the pairs, and the run's report carries a note (:func:`data_notes`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy import stats

MAX_RHO = -0.5
"""Spearman's rho of (eta, mean return) over the noise levels above which the curve is said not to fall."""


def random_margin(curve: Sequence[dict[str, Any]]) -> tuple[float, float, float]:
    """The noisiest level's eta, its mean return and the margin: the std of its returns, at least a tenth of the
    size of its mean (1e-8 at least)."""
    noisiest = max(curve, key=lambda c: c["eta"])
    mean = float(noisiest["mean_return"])
    return float(noisiest["eta"]), mean, max(float(noisiest.get("std_return", 0.0)), 0.1 * abs(mean), 1e-8)


def demos_above_random(demos_mean: float, curve: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Whether the demonstrations' mean return is above the noisiest rollouts' mean by the margin."""
    eta, random_mean, margin = random_margin(curve)
    return {"ok": bool(demos_mean >= random_mean + margin), "demos_mean": float(demos_mean),
            "random_eta": eta, "random_mean": random_mean, "margin": margin}


def noise_curve_falls(curve: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Whether the mean return falls with eta: Spearman's rho at most :data:`MAX_RHO` and the least noisy third of
    the levels (one at least) above the noisiest by the margin, on average. Two levels: rho is -1, 0 or 1."""
    rows = sorted(curve, key=lambda c: c["eta"])
    etas = np.array([c["eta"] for c in rows], float)
    means = np.array([c["mean_return"] for c in rows], float)
    if np.ptp(means) == 0:  # every level the same return: no fall
        rho = 0.0
    else:
        rho = float(stats.spearmanr(etas, means)[0]) if len(rows) > 2 else float(np.sign(means[-1] - means[0]))
    _, random_mean, margin = random_margin(rows)
    low = means[: max(1, len(rows) // 3)]
    drop = float(low.mean() - random_mean)
    return {"ok": bool(rho <= MAX_RHO and drop >= margin), "spearman": rho, "drop": drop, "margin": margin,
            "least_noisy_etas": [float(e) for e in etas[: len(low)]], "least_noisy_mean": float(low.mean())}


def data_notes(demos_mean: float, curve: Sequence[dict[str, Any]]) -> list[str]:
    """One sentence per failed check, for the pairs stage's log and the run's report."""
    notes = []
    d = demos_above_random(demos_mean, curve)
    if not d["ok"]:
        notes.append(f"The demonstrations ({d['demos_mean']:.1f}) are not above random play (the rollouts at eta "
                     f"{d['random_eta']:g}: {d['random_mean']:.1f}) by its margin ({d['margin']:.1f}, the std of "
                     "those rollouts' returns): the demonstrator plays little better than random, and there is "
                     "little for the pairs to rank.")
    f = noise_curve_falls(curve)
    if not f["ok"]:
        notes.append(f"The noise curve does not fall (Spearman's rho of eta and return {f['spearman']:.2f}; the least "
                     f"noisy third of the levels {f['least_noisy_mean']:.1f}, above the noisiest by {f['drop']:.1f}, "
                     f"margin {f['margin']:.1f}): the pairs' noise labels say little about the return.")
    return notes


__all__ = ["MAX_RHO", "data_notes", "demos_above_random", "noise_curve_falls", "random_margin"]
