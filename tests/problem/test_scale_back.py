"""The scale-back bisection of a candidate that fails a check, and its early stop.

:meth:`CandidateValidator.validate` is driven here by a synthetic motion:
the "trajectory" is the scale itself, every scale up to ``S_PASS`` passes and
every larger one fails, and the energy falls linearly with the scale. So the
bisection's answer is known, and so is whether an early stop could have
changed what the caller keeps.
"""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from ptpopt.problem.constraints import BISECTION_STEPS, CandidateValidator

S_PASS = 0.6180339887  # the largest scale that passes
E0, FALL = 100.0, 30.0  # [J] the energy at scale 0 and its fall per unit of scale
ATOL = 1e-6  # [J] the breakdowns' tolerance


def energy_at(s: float) -> float:
    return E0 - FALL * s


class Synthetic(CandidateValidator):
    """A validator whose motions are scales, with the checks above, counting its trials."""

    def __init__(self, energy_atol: float | None = ATOL) -> None:
        self.trials: list[float] = []
        self.energy_atol = energy_atol

    def problems(self, traj):  # the candidate (scale 1) fails the clearance only
        return ["collision or clearance"], SimpleNamespace(total=energy_at(traj)), -0.01

    def passes(self, traj):
        self.trials.append(traj)
        return (SimpleNamespace(total=energy_at(traj)), 0.002) if traj <= S_PASS else None


def run(beat=None, slope=0.0, energy_atol=ATOL):
    v = Synthetic(energy_atol)
    found = v.validate(1.0, lambda s: s, beat, slope)
    return found, v.trials


def test_without_beat_the_bisection_runs_every_step_to_the_boundary() -> None:
    found, trials = run()
    assert len(trials) == BISECTION_STEPS
    assert S_PASS - 2.0**-BISECTION_STEPS < found.scale <= S_PASS
    assert found.trajectory == found.scale and found.breakdown.total == energy_at(found.scale)
    assert found.clearance_only and found.issue == "collision or clearance"


def test_a_scale_back_that_cannot_win_stops_early_and_loses() -> None:
    """With a beat far below what the scale-back can reach, it stops within a few steps, and
    the motion it returns is above the beat (so the caller keeps its own)."""
    full, _ = run()
    beat = full.breakdown.total - 5.0  # 5 J below the furthest motion that passes
    found, trials = run(beat, slope=4 * E0)
    assert len(trials) < BISECTION_STEPS // 2, len(trials)
    assert found.breakdown.total > beat and found.scale <= full.scale
    # the stop is exact under its bound: the bracket left, times the slope, and the two
    # energies' tolerances cannot close it
    assert found.breakdown.total - 4 * E0 * 2.0 ** -len(trials) - 2 * ATOL > beat


@pytest.mark.parametrize("margin", [-1e-3, -2 * ATOL, -ATOL, 0.0, 1e-7, 1.0])
def test_the_early_stop_never_changes_what_the_caller_keeps(margin) -> None:
    """Whatever the beat, the caller (which keeps the lower energy) decides as after the full
    bisection: a beat the full answer would get below never stops it early (the answer is
    the full one, trial for trial), and otherwise what is returned does not get below it.
    Within twice the tolerance of the full answer, the bisection runs to its end."""
    full, full_trials = run()
    beat = full.breakdown.total + margin
    found, trials = run(beat, slope=4 * E0)
    if full.breakdown.total < beat or margin >= -2 * ATOL:
        assert trials == full_trials and found.scale == full.scale
    else:
        assert not found.breakdown.total < beat and len(trials) < len(full_trials)


@pytest.mark.parametrize(("slope", "energy_atol"), [(-4 * E0, ATOL), (0.0, ATOL), (4 * E0, None)])
def test_no_early_stop_without_a_positive_slope_or_a_tolerance(slope, energy_atol) -> None:
    """A slope of zero or below (an energy scale that is not positive) bounds nothing, and
    without a tolerance the energies' errors are unknown: the bisection runs to its end."""
    full, full_trials = run()
    found, trials = run(full.breakdown.total - 5.0, slope=slope, energy_atol=energy_atol)
    assert trials == full_trials and found.scale == full.scale
