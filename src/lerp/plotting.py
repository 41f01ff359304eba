"""What the plots share (a run's report, ``lerp table``'s figures): the line of each method in a panel, and axis
limits that keep reference lines (the demonstrations' mean and best, random) inside the frame."""

from __future__ import annotations

import math
from typing import Any

_STYLES = ("-", "--", "-.", ":")
_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def curve_style(k: int) -> dict[str, Any]:
    """The line of the ``k``-th method of a panel: its own line style and marker, each later one thinner and with
    smaller markers and drawn above the earlier ones, so that two methods with the same curve both show."""
    return {"ls": _STYLES[k % len(_STYLES)], "marker": _MARKERS[k % len(_MARKERS)], "lw": max(2.6 - 0.4 * k, 0.8),
            "ms": max(7.0 - 0.8 * k, 2.5), "markevery": 1, "mfc": "none" if k % 2 else None}


def padded_limits(values: list[float], pad: float = 0.08) -> tuple[float, float]:
    """Axis limits holding every finite value with ``pad`` of their span free on either side (a horizontal line
    at the extreme value then lies inside the frame, not on its border); one value: +- 1, or +- 5% of it."""
    finite = [float(v) for v in values if v is not None and math.isfinite(v)]
    if not finite:
        return 0.0, 1.0
    lo, hi = min(finite), max(finite)
    span = hi - lo if hi > lo else max(abs(hi) * 0.05, 1.0)
    return lo - pad * span, hi + pad * span


__all__ = ["curve_style", "padded_limits"]
