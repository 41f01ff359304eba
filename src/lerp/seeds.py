"""Seed lists as the command line writes them: ``0-8``, ``0,3,5``, ``0-2,7``."""

from __future__ import annotations

from lerp.errors import LerpError


def parse_seeds(text: str) -> tuple[int, ...]:
    """``0-8`` or ``0,3,5`` or ``0-2,7``."""
    out: list[int] = []
    try:
        for part in text.split(","):
            part = part.strip()
            if "-" in part:
                lo, hi = part.split("-", 1)
                out += range(int(lo), int(hi) + 1)
            elif part:
                out.append(int(part))
    except ValueError:
        raise LerpError(f"--seeds {text!r}: give seeds as 0-8, 0,3,5 or 0-2,7") from None
    if not out:
        raise LerpError("--seeds names no seed")
    return tuple(dict.fromkeys(out))


def format_seeds(seeds: list[int]) -> str:
    """0,1,2,5 as 0-2,5 (the form :func:`parse_seeds` reads)."""
    spans: list[list[int]] = []
    for s in sorted(seeds):
        if spans and spans[-1][-1] == s - 1:
            spans[-1].append(s)
        else:
            spans.append([s])
    return ",".join(str(r[0]) if len(r) == 1 else f"{r[0]}-{r[-1]}" for r in spans)
