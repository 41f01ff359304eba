"""What the studies share: run reports read through the library, the paired bootstrap, the verdict, output."""

from __future__ import annotations

import sys
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from lerp.analysis import stats
from lerp.analysis.summary import choose_mode, in_mode, load_reports
from lerp.analysis.table import find_runs
from lerp.errors import LerpError
from lerp.outcome import beats_with_progress

PAIRED_REPS = 10_000
"""Resamples of the paired bootstrap (seed 0): the interval of every lever table."""

__all__ = ["PAIRED_REPS", "beats", "by_seed", "emit", "method_of", "ms", "paired_interval", "reports", "run_name"]


def reports(paths: Iterable[str | Path], method: str | None = None, task: str | None = None) -> list[dict[str, Any]]:
    """The finished runs' reports under ``paths`` (run folders, or folders holding them: a sweep's ``runs/``, a
    results folder), each in the policy mode most of them were evaluated in first
    (:func:`~lerp.analysis.summary.choose_mode`, the other mode as ``rl.other_mode``), optionally of one method
    and task; runs without an evaluated learner are left out. Sorted by (task, method, seed, folder)."""
    found, _ = find_runs(list(paths))
    loaded = load_reports(found)
    mode = choose_mode(loaded)
    out = []
    for r in loaded:
        rl = in_mode(r, mode)
        if not rl or rl.get("mean") is None or not r.get("demos"):
            continue
        if (method is None or method_of(r) == method) and (task is None or r["task"] == task):
            out.append({**r, "rl": rl})
    return sorted(out, key=lambda r: (r["task"], method_of(r), r["seed"], r["_path"]))


def method_of(r: dict[str, Any]) -> str:
    return str(r.get("method") or r.get("objective"))


def run_name(r: dict[str, Any]) -> str:
    """The run's folder name."""
    return Path(r["_path"]).name


def by_seed(runs: Sequence[dict[str, Any]]) -> dict[tuple[str, int], dict[str, Any]]:
    """Runs keyed by (task, seed); two runs of one task and seed are an error (give one arm per call)."""
    out: dict[tuple[str, int], dict[str, Any]] = {}
    for r in runs:
        key = (r["task"], int(r["seed"]))
        if key in out:
            raise LerpError(f"two runs of {key[0]} seed {key[1]}: {out[key]['_path']} and {r['_path']}")
        out[key] = r
    return out


def beats(r: dict[str, Any]) -> bool:
    """Above the demonstrations' mean return with at least their progress (the library's one verdict)."""
    return bool(beats_with_progress(r))


def paired_interval(diff: Sequence[float] | np.ndarray) -> tuple[float, float]:
    """95% percentile bootstrap interval of the mean of paired differences (the library's bootstrap, one
    stratum, :data:`PAIRED_REPS` resamples, seed 0)."""
    return stats.stratified_bootstrap([np.asarray(diff, float)], np.mean, np.random.default_rng(0), PAIRED_REPS)


def ms(values: Sequence[float | None], digits: int = 0) -> str:
    """Mean +- sample standard deviation (n - 1), the value alone for one
    (:func:`lerp.analysis.stats.format_mean_std`)."""
    return stats.format_mean_std(list(values), digits)


def emit(text: str, out: str | Path | None) -> None:
    """Write ``text`` to ``out`` (its folder made), or to stdout when there is none."""
    if out is None:
        sys.stdout.write(text)
        return
    path = Path(out)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
