"""A run's outcome against its demonstrations, read from a report (``report.json``'s ``task``, ``demos`` and
``rl``): :func:`beats_with_progress`, the criterion every table counts, and :func:`verdict`, the sentence a run's
report and ``lerp summarize`` give."""

from __future__ import annotations

from typing import Any

import numpy as np

from lerp.envs import family_of, get_task
from lerp.errors import LerpError


def beats_with_progress(r: dict[str, Any]) -> bool:
    """Above the demonstrations' mean return *and* at least their forward progress (the project's criterion: a
    higher return earned by standing until the time limit does not count). Where a run has no progress
    measure, the return alone."""
    prog, dprog = r["rl"].get("mean_progress"), r["demos"].get("mean_progress")
    above = bool(r["rl"]["mean"] > r["demos"]["mean"])
    if prog is None or dprog is None or not (np.isfinite(prog) and np.isfinite(dprog)):
        return above
    return above and bool(prog >= dprog)


def _num(x: float) -> str:
    """A return for a sentence: no decimals from 10 on, one below; never '-0'."""
    text = f"{x:.0f}" if abs(x) >= 10 else f"{x:.1f}"
    return text.lstrip("-") if float(text) == 0 else text


def _can_win_by_surviving(task: str | None) -> bool:
    """Whether standing still until the time limit can pass for progress: on tasks that end at a fall and
    whose progress measure is neither survival itself (CartPole) nor the return (Atari's score);
    HalfCheetah cannot fall."""
    try:
        family = family_of(task or "")
        return get_task(task or "").terminates and not (family.survival_counts_as_progress
                                                         or family.progress_is_return)
    except LerpError:  # a report of a task this version does not know: keep the check
        return True


def verdict(r: dict[str, Any]) -> str:
    """One honest sentence on whether a run beat its demonstrator, and how."""
    d, rl = r.get("demos"), r.get("rl")
    if not d or not rl:
        return "incomplete run"
    vs = f"({_num(rl['mean'])} vs {_num(d['mean'])})"
    if rl["mean"] <= d["mean"]:
        return f"does not beat the demonstrations {vs}"
    prog, dprog = rl.get("mean_progress") or 0.0, d.get("mean_progress") or 0.0
    unit = r.get("progress_label", "forward progress (m)")
    if _can_win_by_surviving(r.get("task")) and prog < max(1.0, 0.5 * dprog):
        return (f"beats the demonstrations' mean {vs} only by surviving: {unit} {prog:.1f} against the "
                f"demonstrations' {dprog:.1f}")
    best = " and their best" if rl["mean"] > d["best"] else ""
    return f"beats the demonstrations' mean{best} {vs}, {unit} {prog:.1f} (demonstrations {dprog:.1f})"


__all__ = ["beats_with_progress", "verdict"]
