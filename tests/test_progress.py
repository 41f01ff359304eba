"""The progress lines of logs: a resumed run's rate counts the steps done since it resumed, not its whole count."""

import re

from lerp import progress as progress_mod
from lerp.progress import LineProgress, progress


def test_a_resumed_line_counts_its_rate_from_where_it_started(monkeypatch, capsys):
    clock = iter([100.0, 110.0, 110.0])  # start, the update's time, close's time
    monkeypatch.setattr(progress_mod.time, "time", lambda: next(clock))
    bar = LineProgress(total=10_000, desc="rl", unit="step", interval=5.0, initial=6_000)
    bar.update(1_000)
    line = capsys.readouterr().err.strip()
    assert line.startswith("rl: 7000/10000 step (70%)")
    assert re.search(r", 100 step/s$", line), line  # 1000 steps in 10 s, not 7000 in 10 s
    bar.close()
    assert "7000/10000" in capsys.readouterr().err


def test_a_line_bar_with_nothing_done_since_it_started_prints_nothing_at_close(capsys):
    LineProgress(total=10, desc="rl", unit="step", initial=4).close()
    assert capsys.readouterr().err == ""


def test_the_terminal_bar_starts_at_initial_too(monkeypatch):
    monkeypatch.setattr(progress_mod.sys.stderr, "isatty", lambda: True)
    bar = progress(10_000, "rl", initial=6_000)
    try:
        assert bar.n == 6_000 and bar.initial == 6_000  # tqdm's rate is (n - initial) / elapsed
    finally:
        bar.close()
