"""Helpers shared by the tests that compare a run with a clean one."""

import json


def report_without_timing(out):
    """A run's report.json less its timing: what must equal a clean run's after a fault and a rerun."""
    rep = json.loads((out / "report.json").read_text())
    rep.pop("timing")
    return rep
