r"""``law="piecewise-linear"`` with ``search="fast"``: the direct transcription's optimum, checked.

The thorough search (:func:`ptpopt.optimize.piecewise_linear.solver.solve`) spends
its time in three phases (ur5, ``dev/quality/quality.py``): the double-trapezoid
optimum (about 1 s), the direct transcription started there (0.6-0.75 s)
and SLSQP (2.2-2.7 s), to 97 % of bound (a)'s saving on the median move.
The fast search keeps the one phase that carries most of that saving: IPOPT
(exact Hessian) on the direct transcription over the law's own knots
(:func:`~.knots.knot_times`: the uniform ones,
``Ta``, ``T - Ta`` and the ramps), started from the reference, to a looser
tolerance (:data:`FAST_TOL`). The transcription's motion is exactly a
piecewise-linear law on those knots; it goes through the same exact checks
as every result (speed and position limits at every instant, drive limits,
clearance) and its energy is ptpopt's own integral, not the transcription's.

What it gives up: the double-trapezoid optimum is not computed, so the
result is not guaranteed to be below it (it is never above the reference),
and no SLSQP polish follows. Where the transcription does not apply
(:func:`~.start.unsupported`: another energy model, an
inductance, no CasADi), IPOPT's point is not usable, it fails a check (the
transcription keeps the clearance at its mesh nodes only, with a margin for
what the motion dips between them: :func:`_clearance`) or it does not lower
the energy, the thorough search runs instead, the message says why and
``Result.options["fast_search_used"]`` is ``False``. Measured:
``dev/quality/quality.py --fast``, ``dev/bench/bench_arms.py --law piecewise-linear-fast``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from ...collision.clearance import SAMPLE_MARGIN
from ...energy import EnergyBreakdown
from ...laws import Trajectory
from ...problem.constraints import (
    EFFORT_WORDS,
    drive_ratio,
    drive_violations,
    effort_as_drive_limit,
)
from ...transcription.clearance import Clearance
from ..budget import check
from ..double_trapezoid import nothing_to_add
from ..result import Candidate
from ..run import Run
from .knots import knot_times, knots_candidate, trajectory_from_knots
from .start import LIMIT_SCALE, Transcribed, transcribe, unsupported

FAST_TOL = 1e-4
"""IPOPT's tolerance of the fast search (the thorough one's start: 1e-6)."""

SPEED_SCALE = 1.0 - 1e-7
"""Speed limits of the fast search's NLP, as a fraction of the joints': IPOPT
relaxes its bounds by 1e-8, the exact check allows none."""

THOROUGH = "searched thoroughly"
"""Ends the note of a fast search that handed over to the thorough one."""


Counts = tuple[int, int]
"""``(iterations, energy evaluations)`` of IPOPT, all transcriptions of a search."""


def solve_fast(run: Run, o: Any) -> tuple[Candidate | None, str, Counts]:
    """The fast search's :class:`~ptpopt.optimize.result.Candidate`, or ``None`` and why
    the thorough search must run.

    Where the transcription's motion exceeds a drive limit and nothing else
    (the NLP holds them, at :data:`~.start.LIMIT_SCALE`, at its
    two Gauss points per interval only), it runs again with the limits
    lowered by the peak's excess over that fraction: Panda moves 23 and 45 of
    ``dev/bench/bench_arms.py`` went 2.4 % and 2.4e-8 over (and to the thorough
    search, 6.7 and 14 s) before. Likewise, where a position leaves its
    limits between the quadrature points (chain7 move 20: 2.6e-4 rad), the
    limits are imposed at the quadrature points from the first solve, twice
    the excess inside them (where the reference has that room).

    Args:
        run: The prepared run, whose reference
            :func:`~ptpopt.optimize.run.check_reference` passed.
        o: The law's :class:`~.piecewise_linear.PiecewiseLinearOptions`
            (``o.search == "fast"``).

    Returns:
        ``(candidate, "", counts)``, or ``(None, note, counts)`` with ``note``
        ending in :data:`THOROUGH`; ``counts`` IPOPT's work either way.
    """
    problem = run.problem
    joints = tuple(sorted(problem.free + (problem.bottleneck if o.reshape_bottleneck else ())))
    if not joints:
        opts = {**run.options, "transcription_start_used": False, "fast_search_used": False}
        kept = run.kept(f"reference kept: {nothing_to_add(problem)}")
        return dataclasses.replace(kept, options=opts), "", (0, 0)
    why = unsupported(problem, run.settings.energy_model)
    if why is not None:
        return None, f"fast search not available ({why}); {THOROUGH}", (0, 0)
    tk = knot_times(problem.duration, problem.accel_time, int(o.knots))
    margin, scale, room, counts = SAMPLE_MARGIN, LIMIT_SCALE, 0.0, (0, 0)
    nlp_problem = problem  # the NLP reads the drives' limits, the effort once exceeded
    for _ in range(MAX_TRIES):
        check()  # the budget (ptpopt.optimize.budget), between two IPOPT solves
        out = transcribe(
            nlp_problem, joints, tk, tk, problem.reference, tol=FAST_TOL, speed_scale=SPEED_SCALE,
            clearance=_clearance(run, margin), limit_scale=scale, position_room=room,
        )  # fmt: skip
        counts = (counts[0] + out.iterations, counts[1] + out.evaluations)
        check()  # IPOPT may have stopped at the budget's wall time
        if out.W is None:
            return None, f"fast search: {out.note}, its point not usable; {THOROUGH}", counts
        traj = trajectory_from_knots(problem, joints, tk, out.W)
        issues, breakdown, dist = run.validator.problems(traj)
        if issues and all(": position range " in i for i in issues):
            # past a limit between the quadrature points: room inside the limits, twice it
            excess = problem.position_excess(traj)
            if excess > MAX_ROOM:
                break
            room += max(2.0 * excess, POSITION_ROOM)
            continue
        drive = drive_violations(problem.robot, breakdown) if issues else []
        if issues and len(drive) == len(issues):
            if nlp_problem is problem and any(EFFORT_WORDS in i for i in drive):
                # the URDF's effort, which the NLP does not read: as a drive limit
                gearbox = run.settings.energy_model.gearbox
                robot = effort_as_drive_limit(problem.robot, gearbox)
                nlp_problem = dataclasses.replace(problem, robot=robot)
                continue
            # the drive limits alone: held at the Gauss points, the peak is between them
            scale *= LIMIT_SCALE / drive_ratio(problem.robot, breakdown)
            continue
        # the clearance is checked once every other check has passed: it alone failed
        if not (len(issues) == 1 and dist is not None):
            break
        floor = max(run.settings.min_clearance, run.checker.margin)
        # twice the dip below the nodes' floor, at least twice the margin (so the loop ends)
        margin += max(2.0 * (floor + margin - dist), margin)
        if margin > MAX_MARGIN:
            break
    if issues:
        note = f"fast search: its optimum failed a check ({issues[0]}); {THOROUGH}"
        return None, note, counts
    if breakdown.total >= run.ref.total:
        return None, f"fast search: no lower energy than the reference; {THOROUGH}", counts
    note = out.note.replace(f"in {out.iterations} iterations", f"in {counts[0]} iterations")
    if margin > SAMPLE_MARGIN:
        note += f" (clearance margin {1e3 * margin:.3g} mm)"
    if scale < LIMIT_SCALE:
        note += f" (drive limits at {100 * scale:.3g} %)"
    if room > 0:
        note += f" (position limits {room:.2g} inside)"
    out = dataclasses.replace(out, note=note)
    return _candidate(run, o, joints, tk, out, counts, (traj, breakdown, dist)), "", counts


MAX_MARGIN = 0.02
"""Largest margin [m] above the clearance at the mesh nodes (see :func:`_clearance`):
at most four transcriptions for it."""

MAX_TRIES = 6
"""Transcriptions of one fast search at most: the first, then with a larger clearance
margin, lower drive limits or room inside the position limits (see :func:`solve_fast`)."""

POSITION_ROOM = 1e-6
"""Smallest room [rad or m] added inside the position limits after an excess."""

MAX_ROOM = 0.01
"""Largest position excess [rad or m] taken for an overshoot between quadrature points."""


def _clearance(run: Run, margin: float) -> Any:
    """The clearance the transcription keeps where its motion comes near contact (or ``None``).

    Imposed at the mesh nodes (:func:`ptpopt.transcription.solve_mesh`), ``margin``
    [m] above the clearance for what the motion dips between them (first
    :data:`~ptpopt.collision.clearance.SAMPLE_MARGIN`). Where it dips below the clearance,
    the transcription runs again with twice that dip (at least the margin
    again) added to the margin, as long as it stays within :data:`MAX_MARGIN`
    (the tests' ball on the README's UR5 move: 2 mm dipped 1.99 mm, 5.98 mm
    kept it).
    """
    if run.checker is None:
        return None
    return Clearance(run.checker, max(run.settings.min_clearance, run.checker.margin) + margin)


def _candidate(
    run: Run,
    o: Any,
    joints: tuple[int, ...],
    tk: np.ndarray,
    out: Transcribed,
    counts: Counts,
    found: tuple[Trajectory, EnergyBreakdown, float | None],
) -> Candidate:
    converged = out.status == "Solve_Succeeded"
    message = f"optimised (piecewise-linear law, fast search, {tk.size} interior knots); "
    message += out.note
    if not converged:
        message += " (not to its tolerance)"
    opts = {**run.options, "transcription_start_used": False, "fast_search_used": True}
    counts = (run.nit + counts[0], run.nfev + counts[1])
    return knots_candidate(run.problem, found, joints, tk, converged, message, counts, opts)
