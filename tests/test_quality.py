"""The checks on a run's data before its pairs are drawn (lerp.data.quality): demonstrations above random play
by a margin, a noise curve that falls; said by the pairs stage and in the run's report."""

import json

from lerp.cli import main
from lerp.data.quality import data_notes, demos_above_random, noise_curve_falls


def curve(means, stds=None):
    etas = [round(k / (len(means) - 1), 2) for k in range(len(means))]
    return [{"eta": e, "mean_return": m, "std_return": (stds or [10.0] * len(means))[k]}
            for k, (e, m) in enumerate(zip(etas, means, strict=True))]


def test_a_falling_curve_and_demonstrations_above_random_pass():
    c = curve([900, 800, 500, 300, 100, 20])
    assert demos_above_random(850, c)["ok"] and noise_curve_falls(c)["ok"] and data_notes(850, c) == []


def test_demonstrations_within_random_plays_margin_are_named():
    """Space Invaders-like: the demonstrations score what random play scores, give or take its spread."""
    c = curve([128, 140, 150, 165, 178], stds=[60, 70, 80, 90, 95])
    d = demos_above_random(163.5, c)
    assert not d["ok"] and d["random_eta"] == 1.0 and d["margin"] == 95
    assert demos_above_random(178 + 96, c)["ok"]
    notes = data_notes(163.5, c)
    assert len(notes) == 2 and "not above random play" in notes[0] and "does not fall" in notes[1]


def test_a_curve_that_rises_or_stays_flat_does_not_fall_but_a_failing_bc_at_eta_0_does():
    assert not noise_curve_falls(curve([100, 120, 140, 160]))["ok"]  # rises
    assert not noise_curve_falls(curve([100, 100, 100]))["ok"]  # flat: rho undefined, taken as 0
    # falls, but within the noisiest level's spread
    assert not noise_curve_falls(curve([130, 120, 110, 100], stds=[50] * 4))["ok"]
    # HalfCheetah: BC's own episodes flip at eta 0, the curve falls from there on
    assert noise_curve_falls(curve([-204, 272, 478, 467, 411, 320, 216, 53, -46, -139, -190, -266]))["ok"]
    assert noise_curve_falls(curve([500, 10]))["ok"] and not noise_curve_falls(curve([10, 500]))["ok"]


def test_the_pairs_stage_and_the_report_say_when_the_curve_does_not_fall(tmp_path, capsys):
    """CartPole with two noisy levels (0.6 and 1): both play about as random play does, the curve does not fall;
    the pairs stage says so as it draws the pairs, and the report carries the same sentence."""
    out = tmp_path / "flat"
    assert main(["run", "--task", "CartPole-v1", "--preset", "smoke", "--out", str(out), "--until", "pairs",
                 "--noise-levels", "0.6,1.0"]) == 0
    assert "pairs: The noise curve does not fall" in capsys.readouterr().out
    assert main(["report", "--out", str(out)]) == 0
    notes = json.loads((out / "report.json").read_text())["notes"]
    assert any(n.startswith("The noise curve does not fall") for n in notes)
