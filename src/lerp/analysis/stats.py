"""Statistics over trials and tasks, as rliable computes them (Agarwal et al. 2021), with numpy and scipy.

* mean and spread over seeds: the sample standard deviation (ddof = 1), none for a single seed;
* demonstration-normalised score: (R - R_random) / (R_demos - R_random), per run with its own data; none
  where the demonstrations are not above random (the scale means nothing there);
* IQM: the mean of the middle 50% of all runs' scores (``scipy.stats.trim_mean(x, 0.25)``);
* stratified bootstrap: runs resampled with replacement within each task, the statistic recomputed on
  every resample, the percentile interval of those;
* probability of improvement P(X > Y): per task the Mann-Whitney statistic (ties count half), averaged
  over tasks; its interval by the same stratified bootstrap of both methods' runs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence

import numpy as np
from scipy import stats


def mean_std(values: Iterable[float | None]) -> tuple[float, float, int]:
    """Mean and sample standard deviation (ddof = 1: the spread over seeds; nan for fewer than two) of the
    finite values, and how many there were (None and nan are not counted)."""
    v = np.array([x for x in values if x is not None and np.isfinite(x)], float)
    if not len(v):
        return float("nan"), float("nan"), 0
    return float(v.mean()), float(v.std(ddof=1)) if len(v) > 1 else float("nan"), len(v)


def format_mean_std(values: Sequence[float | None], digits: int = 1) -> str:
    """``mean +- std`` of :func:`mean_std` (the value alone for one), with "(k of n)" when some values are None
    or nan: a seed without a value is never dropped unseen."""
    mean, std, n = mean_std(values)
    if n == 0:
        return "n/a"
    text = f"{mean:.{digits}f} +- {std:.{digits}f}" if n > 1 else f"{mean:.{digits}f}"
    return text if n == len(values) else f"{text} ({n} of {len(values)})"


def normalized(ret: float, random: float, demos: float) -> float:
    """(R - random) / (demos - random): 0 is random, 1 the demonstrations' mean; nan where the
    demonstrations are not above random (a negative span would turn the score's sign, a tiny one blow it up)."""
    span = demos - random
    return float((ret - random) / span) if span > 0 else float("nan")


def iqm(x: np.ndarray) -> float:
    x = np.asarray(x, float)
    return float(stats.trim_mean(x, 0.25)) if len(x) else float("nan")


def stratified_bootstrap(per_task: Sequence[np.ndarray], statistic: Callable[[np.ndarray], float],
                         rng: np.random.Generator, reps: int = 2000, level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of ``statistic`` on all tasks' runs, resampling runs within each task (the values
    must be finite: leave out, and say so, what has no score before calling this). With one run in every task
    there is no spread to resample: the interval is (nan, nan), not a zero-width one."""
    per_task = [np.asarray(t, float) for t in per_task if len(t)]
    if all(len(t) < 2 for t in per_task):
        return float("nan"), float("nan")
    values = np.empty(reps)
    for r in range(reps):
        values[r] = statistic(np.concatenate([t[rng.integers(len(t), size=len(t))] for t in per_task]))
    lo, hi = np.percentile(values, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return float(lo), float(hi)


def probability_of_improvement(x_per_task: Sequence[np.ndarray], y_per_task: Sequence[np.ndarray]) -> float:
    """Mean over tasks of P(X > Y) + P(X = Y) / 2, X and Y one run of each method on the task."""
    ps = []
    for x, y in zip(x_per_task, y_per_task, strict=True):
        x, y = np.asarray(x, float)[:, None], np.asarray(y, float)[None, :]
        if x.size and y.size:
            ps.append(float(np.mean((x > y) + 0.5 * (x == y))))
    return float(np.mean(ps)) if ps else float("nan")


def improvement_interval(x_per_task: Sequence[np.ndarray], y_per_task: Sequence[np.ndarray],
                         rng: np.random.Generator, reps: int = 2000, level: float = 0.95) -> tuple[float, float]:
    """Percentile interval of :func:`probability_of_improvement`, resampling each method's runs within each task;
    (nan, nan) where every task has one run of each method (nothing to resample)."""
    if all(len(x) < 2 and len(y) < 2 for x, y in zip(x_per_task, y_per_task, strict=True)):
        return float("nan"), float("nan")
    values = np.empty(reps)
    for r in range(reps):
        xs = [np.asarray(x)[rng.integers(len(x), size=len(x))] for x in x_per_task]
        ys = [np.asarray(y)[rng.integers(len(y), size=len(y))] for y in y_per_task]
        values[r] = probability_of_improvement(xs, ys)
    lo, hi = np.percentile(values, [100 * (1 - level) / 2, 100 * (1 + level) / 2])
    return float(lo), float(hi)
