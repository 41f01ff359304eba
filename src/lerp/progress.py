"""Progress display: a tqdm bar on a terminal, periodic plain lines in logs (CI, ``nohup``, files).

A count that passes its total (PPO collects whole rollouts, so it ends a few hundred steps past the steps asked
for) takes the total with it: the display reads 30208/30208 (100%), never 30208/30000 (101%)."""

from __future__ import annotations

import sys
import time
from typing import Any

from tqdm import tqdm


def log(msg: str) -> None:
    """One timestamped line on stdout, as every stage, run folder and sweep reports what it does."""
    print(f"[lerp {time.strftime('%H:%M:%S')}] {msg}", flush=True)


class LineProgress:
    """The subset of tqdm's interface we use, printing one line every ``interval`` seconds. ``initial`` is where
    the count starts (a resumed run's steps so far); the rate counts only what was done since, as tqdm's does."""

    def __init__(self, total: int, desc: str, unit: str, interval: float = 30.0, initial: int = 0) -> None:
        self.total, self.desc, self.unit, self.interval = total, desc, unit, interval
        self.n = self.initial = initial
        self.postfix: dict[str, Any] = {}
        self.start = self.last = time.time()

    def update(self, n: int = 1) -> None:
        self.n += n
        self.total = max(self.total, self.n) if self.total else self.total
        now = time.time()
        if now - self.last >= self.interval:
            self.last = now
            self._print(now)

    def set_postfix(self, postfix: dict[str, Any] | None = None, refresh: bool = True, **kw: Any) -> None:
        self.postfix = {**(postfix or {}), **kw}

    def _print(self, now: float) -> None:
        rate = (self.n - self.initial) / max(now - self.start, 1e-9)
        extra = ", ".join(f"{k}={v}" for k, v in self.postfix.items())
        pct = f" ({100 * self.n / self.total:.0f}%)" if self.total else ""
        print(f"{self.desc}: {self.n}/{self.total} {self.unit}{pct}, {rate:.0f} {self.unit}/s"
              + (f", {extra}" if extra else ""), file=sys.stderr, flush=True)

    def close(self) -> None:
        if self.n > self.initial:
            self._print(time.time())

    def __enter__(self) -> LineProgress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _Bar(tqdm):  # type: ignore[type-arg]
    """tqdm's bar, whose total grows with a count that passes it (see the module docstring)."""

    total: Any
    n: Any

    def update(self, n: float | None = 1) -> bool | None:
        if self.total and self.n + (n or 0) > self.total:
            self.total = self.n + (n or 0)
        return super().update(n)


def progress(total: int, desc: str, unit: str = "step", disable: bool = False, initial: int = 0) -> Any:
    """A progress bar with steps/s from ``initial`` on (where a resumed run starts); plain periodic lines when
    stderr is not a terminal."""
    if disable:
        return tqdm(total=total, initial=initial, disable=True)
    if sys.stderr.isatty():
        return _Bar(total=total, initial=initial, desc=desc, unit=unit, mininterval=1.0, leave=False)
    return LineProgress(total, desc, unit, initial=initial)
