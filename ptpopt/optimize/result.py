"""The optimiser's result (scipy-like field names), its status codes, and its one builder.

A law's search returns a :class:`Candidate`: the motion it found, already
through the exact checks, and how it got there. :func:`ptpopt.optimize`
turns it into the :class:`Result` with :func:`build_result`, the one place
a :class:`Result` is assembled.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from enum import IntEnum
from typing import TYPE_CHECKING, Any

import numpy as np

from ..energy import EnergyBreakdown
from ..exceptions import InvalidInputError
from ..laws import Trajectory
from ..problem import peak_acceleration, peak_acceleration_step
from ..version import __version__

if TYPE_CHECKING:
    from ..problem import PTPProblem


class Status(IntEnum):
    """Outcome code of :func:`ptpopt.optimize` (:attr:`Result.status`).

    An ``IntEnum``: it compares equal to the plain integers ``0``-``4``
    (``result.status == 1``) and is written to JSON as that integer. The
    meaning of each code is in :data:`STATUS_MESSAGES` (scipy's
    ``_status_message`` habit) and in :attr:`description`.
    """

    OPTIMISED = 0
    REFERENCE_KEPT = 1
    STOPPED_EARLY = 2
    REFERENCE_INVALID = 3
    TIME_LIMIT = 4

    def __str__(self) -> str:
        """The integer, as ``str(int)`` (also on Python 3.10)."""
        return str(int(self))

    __format__ = int.__format__

    @property
    def description(self) -> str:
        """What the code means (from :data:`STATUS_MESSAGES`)."""
        return STATUS_MESSAGES[self]


STATUS_MESSAGES = {
    Status.OPTIMISED: "optimised: the returned motion uses less energy and passes every check",
    Status.REFERENCE_KEPT: "reference kept: no added law lowers the energy within the limits",
    Status.STOPPED_EARLY: "optimised, but the local search stopped before converging "
    "(the best motion found is returned)",
    Status.REFERENCE_INVALID: "reference invalid: the reference motion violates a drive limit "
    "or collides (success is False)",
    Status.TIME_LIMIT: "time limit reached: the search stopped at its max_time; the best valid "
    "motion found by then is returned (the double-trapezoid optimum or the reference)",
}
"""One line per :class:`Status` code."""


@dataclass(frozen=True)
class JointParameters:
    """Parameters of the zero-displacement law added to one joint.

    Attributes:
        joint: Joint name.
        alpha: Split time in [s].
        h1: Height of the first lobe in [rad/s].
        h2: Height of the second lobe in [rad/s] (opposite sign).
        h1_bounds: Feasible interval of ``h1`` at this ``alpha`` [rad/s].
    """

    joint: str
    alpha: float
    h1: float
    h2: float
    h1_bounds: tuple[float, float]


@dataclass(frozen=True)
class Result:
    """Outcome of :func:`ptpopt.optimize`.

    Attributes:
        success: Whether the returned trajectory is valid and at least as
            good as the reference (a reference returned because nothing
            improves on it is a success).
        status: A :class:`Status` (an ``IntEnum``, equal to its integer):
            0 optimised, 1 reference kept (no improvement possible), 2 the
            local search stopped early (the best point found is returned),
            3 the reference itself violates a drive limit or collides
            (``success`` is False), 4 the time budget (``max_time``) ran
            out (the best valid motion found by then is returned;
            ``options["time_limit_reached"]`` names the stage). See
            :data:`STATUS_MESSAGES`.
        message: Human-readable explanation.
        x: Flat optimal parameters of the added laws; their meaning depends
            on the law: ``"double-trapezoid"``: ``[alpha_1, h1_1, alpha_2,
            h1_2, ...]`` ([s], [rad/s]) of the free joints;
            ``"piecewise-linear"``: the knot velocities [rad/s], joint by
            joint in the order of :attr:`free` (knots in
            ``options["knot_times"]``). Empty when the reference is kept.
        fun: ``energy_opt`` in [J].
        nit: Local-polish iterations.
        nfev: Energy evaluations (one per candidate motion).
        duration: Cycle time ``T`` in [s] (unchanged).
        accel_time: ``Ta`` of the reference laws in [s].
        joint_names: Joint names.
        bottleneck: Names of the bottleneck joints.
        free: Names of the joints that carry an added law (with
            ``reshape_bottleneck`` this includes the bottleneck).
        reference: The reference trajectory.
        optimal: The returned trajectory (same T, start, goal).
        energy_ref: Energy of the reference in [J].
        energy_opt: Energy of the returned trajectory in [J].
        breakdown_ref: Per-joint breakdown of the reference.
        breakdown_opt: Per-joint breakdown of the returned trajectory.
        parameters: Added-law parameters per free joint.
        q_start: Start configuration [rad].
        q_goal: Goal configuration [rad].
        options: The options used.
        wall_time: Time spent in [s].
        min_distance_ref: Smallest collision distance along the reference in
            [m] (``None`` when not checked); negative means penetration. It
            is the smallest *sampled* distance: over the samples the
            clearance check evaluated (every 20 ms, and more where its bound
            needed them), so the true minimum between samples can be lower
            (by up to 0.125 mm on the moves measured). What is certified at
            every instant is the clearance (``min_clearance`` or the
            checker's margin), not this number.
        min_distance_opt: The same along the returned motion.
        certificate: First-order optimality evidence of the returned motion
            (``law="double-trapezoid"``): ``stencil`` (True when no feasible
            stencil point around it is lower by ``stencil_rtol``) and
            ``kkt_residual`` (KKT residual in ``(alpha / T, h1 / v_lim)``
            under the speed and position limits, in units of ``E_ref`` per
            unit: a feasible step of length ``d`` lowers the energy by at
            most about ``residual * d * E_ref`` to first order). ``None``
            when the returned motion is not the polished point (the
            reference, or a motion scaled back by a check).
        friction_unknown: Joints whose drives have no friction data (every
            friction field 0 and not given): the model leaves their friction
            out, and the saving is then an upper estimate (added motion costs
            friction that the model does not see).
        friction_guessed: Joints whose friction comes only from the URDF's
            ``<dynamics damping friction>``, which are often a simulator's
            values, not measured ones (the summary says to check them).
        acceleration_limit: The joints' acceleration limits [rad/s^2] by
            name (joints with one only); ``None`` when the robot has none.
        jerk_limited: Joints whose limits file sets a jerk limit, which
            ptpopt does not honour (piecewise-constant accelerations).
    """

    success: bool
    status: Status
    message: str
    x: np.ndarray
    fun: float
    nit: int
    nfev: int
    duration: float
    accel_time: float
    joint_names: tuple[str, ...]
    bottleneck: tuple[str, ...]
    free: tuple[str, ...]
    reference: Trajectory = field(repr=False)
    optimal: Trajectory = field(repr=False)
    energy_ref: float = 0.0
    energy_opt: float = 0.0
    breakdown_ref: EnergyBreakdown | None = field(default=None, repr=False)
    breakdown_opt: EnergyBreakdown | None = field(default=None, repr=False)
    parameters: tuple[JointParameters, ...] = ()
    q_start: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    q_goal: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    options: dict[str, Any] = field(default_factory=dict, repr=False)
    wall_time: float = 0.0
    min_distance_ref: float | None = None
    min_distance_opt: float | None = None
    certificate: dict[str, Any] | None = None
    friction_unknown: tuple[str, ...] = ()
    friction_guessed: tuple[str, ...] = ()

    @property
    def friction_loss_ref(self) -> float:
        """The reference's energy spent against joint friction in [J] (see :class:`JointEnergy`)."""
        return sum(j.friction for j in self.breakdown_ref.joints) if self.breakdown_ref else 0.0

    @property
    def friction_loss_opt(self) -> float:
        """The returned motion's energy spent against joint friction in [J]."""
        return sum(j.friction for j in self.breakdown_opt.joints) if self.breakdown_opt else 0.0

    acceleration_limit: dict[str, float] | None = None
    jerk_limited: tuple[str, ...] = ()

    def peak_accel(self, which: str = "optimal") -> np.ndarray:
        """Exact ``max_t |qddot|`` per joint [rad/s^2] of ``"optimal"`` or ``"reference"``."""
        return peak_acceleration(self._trajectory(which))

    def peak_accel_step(self, which: str = "optimal") -> np.ndarray:
        """Largest jump of the acceleration per joint [rad/s^2] (0 and T included).

        The accelerations are piecewise constant: a controller that limits
        jerk has to smooth these steps.
        """
        return peak_acceleration_step(self._trajectory(which))

    def _trajectory(self, which: str) -> Trajectory:
        if which not in ("optimal", "reference"):
            raise InvalidInputError(f"which must be 'optimal' or 'reference', got {which!r}")
        return self.optimal if which == "optimal" else self.reference

    def _accel_line(self) -> str:
        """The summary's line on accelerations (with acceleration or jerk limits only)."""
        parts = []
        for which in ("reference", "optimal"):
            peak, step = self.peak_accel(which), self.peak_accel_step(which)
            k, j = int(np.argmax(peak)), int(np.argmax(step))
            parts.append(
                f"{which} {peak[k]:.4g} ({self.joint_names[k]}), "
                f"largest step {step[j]:.4g} ({self.joint_names[j]})"
            )
        return f"peak acceleration [rad/s^2]: {'; '.join(parts)}"

    @property
    def saving(self) -> float:
        """``energy_ref - energy_opt`` in [J]."""
        return self.energy_ref - self.energy_opt

    @property
    def saving_percent(self) -> float:
        """Saving relative to the reference, in [%]."""
        return 100.0 * self.saving / self.energy_ref if self.energy_ref > 0 else 0.0

    def summary(self) -> str:
        """Short human-readable summary."""
        lines = [
            f"cycle time T = {self.duration:.6g} s (Ta = {self.accel_time:.6g} s), "
            f"bottleneck: {', '.join(self.bottleneck)}",
            f"E_ref = {self.energy_ref:.6g} J, E_opt = {self.energy_opt:.6g} J, "
            f"saving = {self.saving:.6g} J ({self.saving_percent:.2f} %)",
        ]
        for p in self.parameters:
            lines.append(
                f"  {p.joint}: alpha = {p.alpha:.6g} s, h1 = {p.h1:.6g} rad/s, "
                f"h2 = {p.h2:.6g} rad/s"
            )
        if self.min_distance_opt is not None and self.min_distance_ref is not None:
            lines.append(
                f"min. collision distance: reference {self.min_distance_ref * 1e3:.1f} mm, "
                f"optimal {self.min_distance_opt * 1e3:.1f} mm"
            )
        if len(self.friction_unknown) < len(self.joint_names):
            lines.append(
                f"friction loss: reference {self.friction_loss_ref:.6g} J, "
                f"optimal {self.friction_loss_opt:.6g} J"
            )
        if self.friction_unknown:
            lines.append(
                f"no friction data for {', '.join(self.friction_unknown)}: "
                "the saving is an upper estimate"
            )
        if self.friction_guessed:
            lines.append(friction_guessed_line(self.friction_guessed))
        if self.certificate is not None:
            c = self.certificate
            lines.append(
                f"local optimum: stencil check {'passed' if c['stencil'] else 'FAILED'} "
                f"(rtol {c['stencil_rtol']:g}), KKT residual {c['kkt_residual']:.2g}"
            )
        if self.acceleration_limit is not None or self.jerk_limited:
            lines.append(self._accel_line())
        if self.jerk_limited:
            lines.append(
                f"jerk limits of {', '.join(self.jerk_limited)} not honoured: accelerations "
                "are piecewise constant (unbounded jerk)"
            )
        lines.append(
            f"{self.message} ({self.nfev} energy evaluations, {self.wall_time * 1e3:.1f} ms)"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form of the whole result."""
        assert self.breakdown_ref is not None and self.breakdown_opt is not None
        return {
            "version": __version__,
            "success": self.success,
            "status": int(self.status),
            "message": self.message,
            "joint_names": list(self.joint_names),
            "q_start": self.q_start.tolist(),
            "q_goal": self.q_goal.tolist(),
            "duration": self.duration,
            "accel_time": self.accel_time,
            "bottleneck": list(self.bottleneck),
            "free": list(self.free),
            "energy_ref": self.energy_ref,
            "energy_opt": self.energy_opt,
            "saving": self.saving,
            "saving_percent": self.saving_percent,
            "parameters": {
                p.joint: {"alpha": p.alpha, "h1": p.h1, "h2": p.h2, "h1_bounds": list(p.h1_bounds)}
                for p in self.parameters
            },
            "breakdown_ref": self.breakdown_ref.as_dict(),
            "breakdown_opt": self.breakdown_opt.as_dict(),
            "peak_speed_ref": dict(zip(self.joint_names, self.reference.peak_speed().tolist())),
            "peak_speed_opt": dict(zip(self.joint_names, self.optimal.peak_speed().tolist())),
            "peak_accel_ref": dict(zip(self.joint_names, self.peak_accel("reference").tolist())),
            "peak_accel_opt": dict(zip(self.joint_names, self.peak_accel("optimal").tolist())),
            "peak_accel_step_ref": dict(
                zip(self.joint_names, self.peak_accel_step("reference").tolist())
            ),
            "peak_accel_step_opt": dict(
                zip(self.joint_names, self.peak_accel_step("optimal").tolist())
            ),
            "acceleration_limit": self.acceleration_limit,
            "jerk_limited": list(self.jerk_limited),
            "min_distance_ref": self.min_distance_ref,
            "min_distance_opt": self.min_distance_opt,
            "certificate": self.certificate,
            "friction_loss_ref": self.friction_loss_ref,
            "friction_loss_opt": self.friction_loss_opt,
            "friction_unknown": list(self.friction_unknown),
            "friction_guessed": list(self.friction_guessed),
            "nit": self.nit,
            "nfev": self.nfev,
            "wall_time": self.wall_time,
            "options": self.options,
        }


@dataclass(frozen=True)
class Candidate:
    """What a law's search returns: a checked motion and how it was found, not yet a Result.

    Attributes:
        optimal: The motion (the reference when nothing improves on it).
        breakdown: Its exact energy breakdown.
        min_distance: Its smallest collision distance [m], or ``None``.
        status: The :class:`Status` code.
        message: Human-readable explanation.
        x: Flat law parameters (see :attr:`Result.x`).
        nit: Iterations.
        nfev: Energy evaluations.
        options: The options recorded in :attr:`Result.options`.
        parameters: Double-trapezoid parameters per free joint, or ``()``.
        free: Joints carrying an added law; ``None``: the problem's free joints.
        certificate: Optimality evidence (see :attr:`Result.certificate`).
        success: Whether the motion is valid (``False`` only with status 3).
    """

    optimal: Trajectory
    breakdown: EnergyBreakdown
    min_distance: float | None
    status: int
    message: str
    x: np.ndarray
    nit: int
    nfev: int
    options: dict[str, Any]
    parameters: tuple[JointParameters, ...] = ()
    free: tuple[str, ...] | None = None
    certificate: dict[str, Any] | None = None
    success: bool = True

    @property
    def energy(self) -> float:
        """Its energy in [J]."""
        return float(self.breakdown.total)


def build_result(
    problem: PTPProblem,
    ref: EnergyBreakdown,
    found: Candidate,
    *,
    t_start: float,
    distance_ref: float | None,
) -> Result:
    """The :class:`Result` of ``problem`` with the candidate ``found``.

    The one place a :class:`Result` is assembled, for every law (called by
    :meth:`ptpopt.optimize.run.Run.result`).

    Args:
        problem: The PTP problem (reference, bottleneck, free joints).
        ref: Breakdown of the reference.
        found: What the law's search returned.
        t_start: ``time.perf_counter()`` at the start of the call.
        distance_ref: Smallest distance along the reference [m] or ``None``.
    """
    opt = found.breakdown
    return Result(
        success=found.success,
        status=Status(found.status),
        message=found.message,
        x=found.x,
        fun=opt.total,
        nit=found.nit,
        nfev=found.nfev,
        duration=problem.duration,
        accel_time=problem.accel_time,
        joint_names=problem.robot.joint_names,
        bottleneck=problem.bottleneck_names,
        free=problem.free_names if found.free is None else found.free,
        reference=problem.reference,
        optimal=found.optimal,
        energy_ref=ref.total,
        energy_opt=opt.total,
        breakdown_ref=ref,
        breakdown_opt=opt,
        parameters=found.parameters,
        q_start=problem.q_start,
        q_goal=problem.q_goal,
        options=found.options,
        wall_time=time.perf_counter() - t_start,
        min_distance_ref=distance_ref,
        min_distance_opt=found.min_distance,
        certificate=found.certificate,
        friction_unknown=friction_unknown(problem.robot),
        friction_guessed=friction_guessed(problem.robot),
        acceleration_limit=_named_limits(problem.robot),
        jerk_limited=problem.robot.jerk_limited,
    )


def friction_unknown(robot: Any) -> tuple[str, ...]:
    """The joints of ``robot`` whose drives have no friction data (``Result.friction_unknown``)."""
    return tuple(n for n in robot.joint_names if not robot.drives[n].has_friction)


def friction_guessed(robot: Any) -> tuple[str, ...]:
    """The joints whose friction is only the URDF's ``<dynamics>`` (``Result.friction_guessed``)."""
    out = []
    for n in robot.joint_names:
        d = robot.drives[n]
        fields = [f for f in ("viscous_friction", "coulomb_friction") if getattr(d, f)]
        only_urdf = fields and all("<dynamics" in d.source(f) for f in fields)
        if d.has_friction and only_urdf and not d.sigmoid_friction:
            out.append(n)
    return tuple(out)


def friction_guessed_line(joints: Any) -> str:
    """The warning on friction taken from a URDF's ``<dynamics>`` alone."""
    return (
        f"the friction of {', '.join(joints)} is the URDF's <dynamics> (often a simulator's "
        "values, not measured): check it (ptpopt info), or give your own"
    )


def _named_limits(robot: Any) -> dict[str, float] | None:
    """The finite acceleration limits by joint name (``None`` without any)."""
    lim = robot.acceleration_limit
    if lim is None:
        return None
    return {n: float(a) for n, a in zip(robot.joint_names, lim) if np.isfinite(a)}
