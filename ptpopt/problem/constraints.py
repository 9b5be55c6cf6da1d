"""Constraints on a candidate motion beyond the feasible box, and the one validator.

The search keeps every candidate inside the exact box of speed limits
(:class:`~ptpopt.problem.PTPProblem`); what remains is checked here:

* drive limits (motor torque, current, bus voltage; :data:`LIMIT_FIELDS`),
  penalised during the search and checked exactly on the result; the URDF's
  joint-side ``<limit effort>`` is one of them, held as the motor torque it
  means (:func:`limit_values`);
* collisions and clearance (:class:`ptpopt.collision.CollisionChecker`),
  checked only on the result, at every instant (by a bound between samples),
  with the clearance ``min_clearance`` (default
  :data:`ptpopt.collision.DEFAULT_CLEARANCE`);
* :class:`CandidateValidator`: every law's candidate goes through the same
  checks (limits -> energy -> drive limits -> collision), and a candidate
  that fails is scaled back by bisection towards a motion that passed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np

from ..collision.clearance import clearance_issue
from ..energy import DEFAULT_NODES, PAPER_MODEL, EnergyBreakdown, EnergyModel, energy

if TYPE_CHECKING:
    from ..laws import Trajectory
    from ..model.robot import Robot
    from .reference import PTPProblem

LIMIT_FIELDS = (
    ("peak_torque", "peak_torque", "N m"),
    ("peak_current", "max_current", "A"),
    ("peak_voltage", "bus_voltage", "V"),
)
"""(breakdown peak, drive limit, unit) of the limits beyond speed."""

BISECTION_STEPS = 30
"""Bisection steps of the scale-back of a candidate that fails a check."""

SCALE_SLOPE = 4.0
"""A bound on how fast a scaled-back motion's energy falls per unit of scale, as a multiple of
the reference's ``sum_j ∫ |P_j| dt`` (at least ``E_ref``, and positive whatever the model).

A scale-back that only has to beat a motion already found stops once it
cannot (:meth:`CandidateValidator.validate`'s ``beat``). Measured on 140
seeded ur5 moves (``python dev/bench/scale_back.py --program 100 --moves 40
--audit``): over their 38 scale-backs the energy's secant between
consecutive passing scales fell at most 0.25 times that scale per unit of
scale, and none of the 21 that stopped early would have won had it run on."""


EFFORT_RTOL = 1e-9
"""The URDF's effort limit replaces a drive's ``peak_torque`` only where it is tighter
by more than this (relative): bundled drive files that already hold it keep their value
to the bit."""


EFFORT_WORDS = "effort limit"
"""What :func:`drive_violations` says of a joint torque over its URDF effort limit."""


def effort_torque(robot: Robot, gearbox: str = "paper") -> np.ndarray:
    """The motor torque [N m] at which each joint reaches its ``<limit effort>`` (``inf``: none).

    The motor torque is ``tau / (eta kr)`` (paper eq. 10), so the joint
    torque ``|tau| <= effort`` is ``|tau_mot| <= effort / (eta kr)``; with
    ``gearbox="physical"`` a braking motor's torque is ``tau eta / kr``,
    and ``effort eta / kr`` holds the effort then too (conservatively while
    driving).
    """
    n = robot.n_joints
    effort = robot.effort_limit if robot.effort_limit is not None else np.full(n, np.inf)
    kr = np.array([robot.drives[j].gear_ratio for j in robot.joint_names])
    eta = np.array([robot.drives[j].efficiency for j in robot.joint_names])
    return np.asarray(effort) * (eta / kr if gearbox == "physical" else 1.0 / (eta * kr))


def limit_values(robot: Robot, lim: str, gearbox: str = "paper") -> np.ndarray:
    """Each joint's limit ``lim`` (a drive field of :data:`LIMIT_FIELDS`), ``inf`` where none.

    For ``peak_torque`` the stricter of the drive's and of the URDF's
    effort limit as a motor torque (:func:`effort_torque`).
    """
    vals = np.array(
        [
            np.inf
            if getattr(robot.drives[n], lim) is None
            else float(getattr(robot.drives[n], lim))
            for n in robot.joint_names
        ]
    )
    if lim == "peak_torque" and robot.effort_limit is not None:
        mot = effort_torque(robot, gearbox)
        vals = np.where(mot < vals * (1 - EFFORT_RTOL), mot, vals)
    return vals


def effort_as_drive_limit(robot: Robot, gearbox: str = "paper") -> Robot:
    """``robot`` with each URDF effort limit folded into its drive's ``peak_torque``.

    For code that reads the drives only (the transcription's NLP): the same
    limits as :func:`limit_values`, ``effort_limit`` cleared.
    """
    if robot.effort_limit is None:
        return robot
    torque = limit_values(robot, "peak_torque", gearbox)
    drives = {
        n: dataclasses.replace(d, peak_torque=float(t)) if np.isfinite(t) else d
        for (n, d), t in zip(robot.drives.items(), torque, strict=True)
    }
    return dataclasses.replace(robot, drives=MappingProxyType(drives), effort_limit=None)


def _effort_binds(robot: Robot, gearbox: str) -> np.ndarray:
    """Per joint: whether the motor-torque limit is the URDF's effort's."""
    if robot.effort_limit is None:
        return np.zeros(robot.n_joints, dtype=bool)
    drive = limit_values(dataclasses.replace(robot, effort_limit=None), "peak_torque")
    return effort_torque(robot, gearbox) < drive * (1 - EFFORT_RTOL)


def has_drive_limits(robot: Robot) -> bool:
    """Whether any joint of ``robot`` has a torque (drive or effort), current or voltage limit."""
    return any(np.isfinite(limit_values(robot, lim)).any() for _, lim, _ in LIMIT_FIELDS)


def drive_violations(robot: Robot, breakdown: Any) -> list[str]:
    """Drive limits (motor torque, current, voltage, joint effort) that a motion exceeds."""
    out = []
    gearbox = getattr(getattr(breakdown, "model", None), "gearbox", "paper")
    limits = {lim: limit_values(robot, lim, gearbox) for _, lim, _ in LIMIT_FIELDS}
    effort = _effort_binds(robot, gearbox)
    for j in breakdown.joints:
        k = robot.joint_index(j.joint)
        for peak, lim, unit in LIMIT_FIELDS:
            limit = limits[lim][k]
            value = getattr(j, peak)
            if not value > limit:
                continue
            if lim == "peak_torque" and effort[k]:
                d = robot.drives[j.joint]
                scale = (
                    d.gear_ratio * d.efficiency
                    if gearbox != "physical"
                    else (d.gear_ratio / d.efficiency)
                )
                out.append(
                    f"{j.joint}: peak joint torque {value * scale:.6g} N m > {EFFORT_WORDS} "
                    f"{robot.effort_limit[k]:.6g} N m (URDF <limit effort>; by "  # type: ignore[index]
                    f"{(value - limit) / limit:.2g} of it)"
                )
                continue
            # the excess too: a search that ends on a limit exceeds it by 1e-7 or so,
            # which six digits show as "0.967 N m > 0.967 N m"
            out.append(
                f"{j.joint}: {peak.replace('_', ' ')} {value:.6g} {unit} "
                f"> {lim.replace('_', ' ')} {limit:.6g} {unit} "
                f"(by {(value - limit) / limit:.2g} of it)"
            )
    return out


def drive_ratio(robot: Robot, breakdown: Any) -> float:
    """The largest peak / limit over the drive limits of every joint (0 without limits)."""
    gearbox = getattr(getattr(breakdown, "model", None), "gearbox", "paper")
    ratios = []
    for _, lim, _ in LIMIT_FIELDS:
        limits = limit_values(robot, lim, gearbox)
        peak = next(p for p, key, _ in LIMIT_FIELDS if key == lim)
        for j in breakdown.joints:
            limit = limits[robot.joint_index(j.joint)]
            if np.isfinite(limit):
                ratios.append(getattr(j, peak) / limit)
    return max(ratios, default=0.0)


def scale_text(scale: float) -> str:
    """A scale-back factor for a message: ``1 - 3.1e-06`` where four digits would say ``1``."""
    return f"{scale:.4g}" if not 0.9999 <= scale < 1.0 else f"1 - {1.0 - scale:.2g}"


@dataclass(frozen=True)
class Validated:
    """What :meth:`CandidateValidator.validate` found.

    Attributes:
        trajectory: The motion that passes every check (the candidate, or
            the candidate scaled back), ``None`` if nothing passed.
        breakdown: Its energy breakdown (``None`` with no trajectory).
        min_distance: Its smallest distance in [m] (``None`` without a
            collision checker).
        scale: 1 for the candidate as it is, else the bisection factor kept.
        issue: The candidate's first failed check, ``""`` if it passed.
        clearance_only: The candidate failed the clearance and nothing else.
    """

    trajectory: Trajectory | None
    breakdown: EnergyBreakdown | None
    min_distance: float | None
    scale: float
    issue: str
    clearance_only: bool = False


class CandidateValidator:
    """The exact checks every law's candidate goes through.

    Args:
        problem: The PTP problem (speed and position limits).
        checker: A collision checker or ``None``.
        clearance: Distance in [m] a motion must stay above at every instant.
        model: The energy model of the breakdowns.
        nodes: Gauss-Legendre nodes per piece of the breakdowns.
        energy_atol: Absolute tolerance of the breakdowns' energies in [J]
            (see :func:`ptpopt.energy.energy`); ``None`` for its default.
    """

    def __init__(
        self,
        problem: PTPProblem,
        checker: Any,
        clearance: float,
        model: EnergyModel = PAPER_MODEL,
        nodes: int = DEFAULT_NODES,
        energy_atol: float | None = None,
    ) -> None:
        self.problem, self.checker, self.clearance = problem, checker, clearance
        self.model, self.nodes, self.energy_atol = model, nodes, energy_atol
        self._passed: list[Trajectory] = []  # every motion that passed, for passed()

    def passed(self, traj: Trajectory) -> bool:
        """Whether this very motion (the object) passed every check of this validator."""
        return any(t is traj for t in self._passed)

    def problems(self, traj: Trajectory) -> tuple[list[str], EnergyBreakdown, float | None]:
        """Failed checks of ``traj``, its breakdown and its smallest distance [m]."""
        p = self.problem
        issues = p.violations(traj)
        bd = energy(p.robot, traj, model=self.model, nodes=self.nodes, atol=self.energy_atol)
        issues += drive_violations(p.robot, bd)
        dist = None
        if not issues and self.checker is not None:
            issue, dist = clearance_issue(self.checker, traj, self.clearance)
            if issue:
                issues.append(issue)
        if not issues:
            self._passed.append(traj)
        return issues, bd, dist

    def passes(self, traj: Trajectory) -> tuple[EnergyBreakdown, float | None] | None:
        """``(breakdown, min_distance)`` if ``traj`` passes every check, else ``None``.

        The same checks as :meth:`problems`, stopped at the first failure
        and with the collision check before the (adaptive) energy: the
        scale-back's bisection only needs to know whether a step passes, and
        half its steps fail, most often by a collision.
        """
        p = self.problem
        if p.violations(traj):
            return None
        dist = None
        if self.checker is not None:
            issue, dist = clearance_issue(self.checker, traj, self.clearance)
            if issue:
                return None
        bd = energy(p.robot, traj, model=self.model, nodes=self.nodes, atol=self.energy_atol)
        if drive_violations(p.robot, bd):
            return None
        self._passed.append(traj)
        return bd, dist

    def validate(
        self,
        candidate: Trajectory,
        scaled: Callable[[float], Trajectory],
        beat: float | None = None,
        slope: float = 0.0,
    ) -> Validated:
        """The candidate if it passes every check, else the furthest scaled motion that does.

        Position limits are sampled in the search and drive limits penalised,
        and collisions are not searched at first (both laws impose the
        clearance afterwards, where it binds: :mod:`ptpopt.optimize.double_trapezoid.clearance`),
        so a candidate may fail the exact checks; it is then scaled back
        (bisection on one factor in ``(0, 1)``) to the largest factor that
        passes.

        Args:
            candidate: The candidate motion.
            scaled: ``scaled(s)``: the motion a fraction ``s`` of the way
                from one known to pass (``s = 0``) to the candidate.
            beat: An energy [J] the caller already holds a motion for, or
                ``None``. The bisection then stops early, with the motion
                it has kept, once that motion's energy less ``slope`` times
                the bracket still open, less twice the breakdowns'
                ``energy_atol``, is above ``beat``: if the energy falls no
                faster than ``slope`` [J per unit of scale], the furthest
                motion that passes cannot come below ``beat`` either, even
                as computed, so the caller, which keeps the lower, decides as
                it would have after every step. Never without an
                ``energy_atol`` or with ``slope <= 0``.
            slope: That bound in [J] (see :data:`SCALE_SLOPE`).
        """
        issues, bd, dist = self.problems(candidate)
        if not issues:
            return Validated(candidate, bd, dist, 1.0, "")
        # the clearance is checked last, only when every other check passed
        clearance_only = dist is not None and len(issues) == 1
        good, bad, kept = 0.0, 1.0, None
        if beat is None or self.energy_atol is None or not slope > 0:
            beat = None  # no early stop (see beat)
        else:
            beat += 2.0 * self.energy_atol  # each computed energy is within atol of its own
        for _ in range(BISECTION_STEPS):
            mid = 0.5 * (good + bad)
            t_mid = scaled(mid)
            passed = self.passes(t_mid)
            if passed is None:
                bad = mid
            else:
                good, kept = mid, (t_mid, *passed)
            held = beat is not None and kept is not None
            if held and kept[1].total - slope * (bad - good) > beat:
                break  # cannot win against what the caller holds (see beat)
        if kept is None:
            return Validated(None, None, None, good, issues[0], clearance_only)
        return Validated(kept[0], kept[1], kept[2], good, issues[0], clearance_only)
