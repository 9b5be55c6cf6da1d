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

from ptpopt.problem import constraints
from ptpopt.problem.constraints import BISECTION_STEPS, CandidateValidator

S_PASS = 0.6180339887  # the largest scale that passes
E0, FALL = 100.0, 30.0  # [J] the energy at scale 0 and its fall per unit of scale


def energy_at(s: float) -> float:
    return E0 - FALL * s


class Synthetic(CandidateValidator):
    """A validator whose motions are scales, with the checks above, counting its trials."""

    def __init__(self) -> None:
        self.trials: list[float] = []

    def problems(self, traj):  # the candidate (scale 1) fails the clearance only
        return ["collision or clearance"], SimpleNamespace(total=energy_at(traj)), -0.01

    def passes(self, traj):
        self.trials.append(traj)
        return (SimpleNamespace(total=energy_at(traj)), 0.002) if traj <= S_PASS else None


def run(beat=None, slope=0.0):
    v = Synthetic()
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
    # the stop is exact under its bound: the bracket left, times the slope, cannot close it
    assert found.breakdown.total - 4 * E0 * 2.0 ** -len(trials) > beat


@pytest.mark.parametrize("margin", [-1e-3, 0.0, 1e-7, 1.0])
def test_the_early_stop_never_changes_what_the_caller_keeps(margin) -> None:
    """Whatever the beat, the caller (which keeps the lower energy) decides as after the full
    bisection: a beat the full answer would get below never stops it early (the answer is
    the full one, trial for trial), and otherwise what is returned does not get below it."""
    full, full_trials = run()
    beat = full.breakdown.total + margin
    found, trials = run(beat, slope=4 * E0)
    if full.breakdown.total < beat:
        assert trials == full_trials and found.scale == full.scale
    else:
        assert not found.breakdown.total < beat
        assert margin < 0 or trials == full_trials  # at the beat itself: no stop either


def test_the_slope_bound_keeps_a_fourfold_margin_over_the_measured_fall() -> None:
    """The solver passes ``SCALE_SLOPE`` times ``E_ref``; the bound is far above the fall
    measured on real clearance moves (0.48 ``E_ref`` per unit of scale)."""
    assert constraints.SCALE_SLOPE >= 4 * 0.48
