"""Progress display: a tqdm bar on a terminal, periodic plain lines in logs (CI, ``nohup``, files)."""

from __future__ import annotations

import sys
import time
from typing import Any

from tqdm import tqdm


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


def progress(total: int, desc: str, unit: str = "step", disable: bool = False, initial: int = 0) -> Any:
    """A progress bar with steps/s from ``initial`` on (where a resumed run starts); plain periodic lines when
    stderr is not a terminal."""
    if disable:
        return tqdm(total=total, initial=initial, disable=True)
    if sys.stderr.isatty():
        return tqdm(total=total, initial=initial, desc=desc, unit=unit, mininterval=1.0, leave=False)
    return LineProgress(total, desc, unit, initial=initial)
