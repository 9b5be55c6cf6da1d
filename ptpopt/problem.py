"""The PTP problem: reference motion, bottleneck, and the exact feasible box.

:func:`build_problem` validates a move and builds everything the optimiser
needs: the cycle time ``T``, the acceleration time ``Ta``, the reference
trapezoid of every joint, the bottleneck joint(s), and the joints whose
velocity margin can carry a zero-displacement law.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .exceptions import InvalidInputError
from .laws import DoubleTrapezoid, SumLaw, Trajectory, Trapezoid
from .laws.double_trapezoid import double_trapezoid, double_trapezoid_breakpoints
from .laws.lobe import lobe
from .model.robot import Robot

DEFAULT_ACCEL_FRACTION = 1.0 / 3.0
"""Default ``Ta / T`` of the reference trapezoid (the paper does not give it)."""

ALPHA_RANGE = (0.02, 0.98)
"""Search range of ``alpha / T``; lobes shorter than 2 % of T are not tried."""

SPEED_MARGIN = 1e-10
"""Relative margin kept below the speed limit, so rounding never crosses it."""

POSITION_GRID = 129
"""Time samples used to bound ``h1`` by the position limits (then checked exactly)."""

MIN_ACCEL_TIME = 1e-4
"""Shortest acceleration time accepted in [s] (shorter ramps mean absurd torques)."""

MIN_ACCEL_FRACTION = 1e-3
"""Smallest ``Ta / T`` accepted."""

MIN_MOVE = 1e-9
"""A joint that moves less than this [rad] is considered stationary."""


@dataclass(frozen=True)
class PTPProblem:
    """A validated point-to-point move and its reference motion.

    Attributes:
        robot: The robot.
        q_start: Start configuration in [rad], read-only.
        q_goal: Goal configuration in [rad], read-only.
        duration: Cycle time ``T`` in [s], set by the bottleneck joint.
        accel_time: Acceleration time ``Ta`` of the reference laws in [s].
        accel_ratio: ``t_alpha`` of the added laws (lobe acceleration time
            over lobe length).
        bottleneck: Indices of the joints that reach their speed limit.
        free: Indices of the joints that get an added law.
        reference: The reference trajectory (one trapezoid per joint).
    """

    robot: Robot
    q_start: np.ndarray
    q_goal: np.ndarray
    duration: float
    accel_time: float
    accel_ratio: float
    bottleneck: tuple[int, ...]
    free: tuple[int, ...]
    reference: Trajectory

    @property
    def bottleneck_names(self) -> tuple[str, ...]:
        """Names of the bottleneck joints."""
        return tuple(self.robot.joint_names[k] for k in self.bottleneck)

    @property
    def free_names(self) -> tuple[str, ...]:
        """Names of the joints that get an added law."""
        return tuple(self.robot.joint_names[k] for k in self.free)

    def base(self, k: int) -> Trapezoid:
        """Reference trapezoid of joint ``k``."""
        law = self.reference.laws[k]
        assert isinstance(law, Trapezoid)
        return law

    def h1_bounds(self, k: int | Sequence[int], alpha: Any) -> tuple[np.ndarray, np.ndarray]:
        """Exact interval of ``h1`` that keeps joint(s) ``k`` within their limits.

        The joint velocity ``v_ref(t) + h1 s(t)`` is piecewise linear in
        ``t`` and linear in ``h1``, so ``max_t |v| <= v_lim`` holds for all
        ``t`` iff it holds at the breakpoints of both laws: an intersection of
        linear constraints on ``h1``. Position limits are enforced on a dense
        time grid here and verified exactly by :meth:`violations`.

        Args:
            k: A joint index, or a sequence of indices matching the last axis
                of ``alpha`` (all joints in one vectorised call).
            alpha: Split times in [s]; any shape for one joint, ``(..., len(k))``
                for several.

        Returns:
            ``(lb, ub)`` in [rad/s] with the shape of ``alpha``, ``lb <= 0 <= ub``.
        """
        single = np.ndim(k) == 0
        ks = np.atleast_1d(np.asarray(k, dtype=int))
        alpha = np.asarray(alpha, dtype=float)
        a = alpha[..., None] if single else alpha  # (..., nk)
        T, r, Ta = self.duration, self.accel_ratio, self.accel_time
        starts = np.array([self.base(j).start for j in ks])
        disp = np.array([self.base(j).displacement for j in ks])
        vpk = np.array([self.base(j).peak_velocity for j in ks])
        vlim = self.robot.velocity_limit[ks] * (1 - SPEED_MARGIN)
        shape = a.shape + (4,)
        tb = np.concatenate(
            [
                double_trapezoid_breakpoints(T, a, r),
                np.broadcast_to(self.base(ks[0]).breakpoints, shape),
            ],
            axis=-1,
        )  # (..., nk, 11): where the executed velocity can peak
        _, s, _ = double_trapezoid(tb, T, a[..., None], 1.0, r)
        _, unit, _ = lobe(tb, 0.0, T, Ta / T, 1.0)  # reference velocity per unit peak
        lb, ub = _interval(vpk[:, None] * unit, s, -vlim[:, None], vlim[:, None])
        # The added displacement has the sign of h1 and at most |h1| alpha (1 - r)
        # (the first lobe's): position limits that cannot bind at the speed
        # bounds are skipped, the others are bounded on a dense time grid.
        lo, hi = self.robot.lower[ks], self.robot.upper[ks]
        reach = np.maximum(-lb, ub) * a * (1 - r)
        need = (lo > np.minimum(starts, starts + disp) - reach) | (
            hi < np.maximum(starts, starts + disp) + reach
        )
        if np.any(need):
            idx = np.nonzero(need)
            j = idx[-1]  # joint (last axis) of each entry that needs the grid
            an = a[idx]
            grid = np.linspace(0, T, POSITION_GRID)
            td = np.concatenate([tb[idx], np.broadcast_to(grid, an.shape + grid.shape)], axis=-1)
            d, _, _ = double_trapezoid(td, T, an[:, None], 1.0, r)
            dref, _, _ = lobe(td, 0.0, T, Ta / T, 1.0)
            qb = starts[j, None] + vpk[j, None] * dref
            width = np.where(np.isfinite(hi - lo), np.abs(hi - lo), 1.0)
            span = 1e-9 * np.maximum(1.0, width[j])
            plb, pub = _interval(qb, d, (lo[j] + span)[:, None], (hi[j] - span)[:, None])
            lb[idx] = np.maximum(lb[idx], plb)
            ub[idx] = np.minimum(ub[idx], pub)
        lb, ub = np.minimum(lb, 0.0), np.maximum(ub, 0.0)
        if single:
            return lb[..., 0], ub[..., 0]
        return lb, ub

    def trajectory(self, alpha: np.ndarray, h1: np.ndarray) -> Trajectory:
        """The executed trajectory for added-law parameters of the free joints."""
        laws: list[Any] = list(self.reference.laws)
        for f, k in enumerate(self.free):
            if h1[f] != 0.0:
                added = DoubleTrapezoid(
                    self.duration, float(alpha[f]), float(h1[f]), self.accel_ratio
                )
                laws[k] = SumLaw(self.base(k), added)
        return Trajectory(self.robot.joint_names, tuple(laws))

    def violations(self, trajectory: Trajectory) -> list[str]:
        """Exact check of speed and position limits; empty when all hold.

        Velocity is piecewise linear, so its extremes are at breakpoints;
        position is piecewise quadratic, so its extremes are at breakpoints
        or where the velocity crosses zero inside a piece.
        """
        out = []
        tb = trajectory.breakpoints
        _, vb, _ = trajectory.at_time(tb)
        vmax = np.abs(vb).max(axis=0)
        # zero crossings of the (piecewise linear) velocity inside pieces
        v0, v1 = vb[:-1], vb[1:]
        cross = (v0 * v1) < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            frac = np.where(cross, v0 / (v0 - v1), 0.0)
        tz = tb[:-1, None] + frac * np.diff(tb)[:, None]
        for k, name in enumerate(self.robot.joint_names):
            if vmax[k] > self.robot.velocity_limit[k]:
                out.append(
                    f"{name}: speed {vmax[k]:.9g} > limit {self.robot.velocity_limit[k]:.9g}"
                )
            ts = np.concatenate([tb, tz[cross[:, k], k]])
            qk = trajectory.at_time(ts)[0][:, k]
            if qk.min() < self.robot.lower[k] or qk.max() > self.robot.upper[k]:
                out.append(
                    f"{name}: position range [{qk.min():.6g}, {qk.max():.6g}] leaves "
                    f"[{self.robot.lower[k]:.6g}, {self.robot.upper[k]:.6g}]"
                )
        return out


def _interval(c: np.ndarray, s: np.ndarray, low: Any, high: Any) -> tuple[np.ndarray, np.ndarray]:
    """Interval of ``h`` with ``low <= c + h s <= high`` for all entries on the last axis."""
    with np.errstate(divide="ignore", invalid="ignore"):
        pos, neg = s > 1e-14, s < -1e-14
        up = np.where(pos, (high - c) / s, np.where(neg, (low - c) / s, np.inf))
        dn = np.where(pos, (low - c) / s, np.where(neg, (high - c) / s, -np.inf))
    return dn.max(axis=-1), up.min(axis=-1)


def build_problem(
    robot: Robot,
    q_start: Any,
    q_goal: Any,
    *,
    accel_fraction: float | None = None,
    accel_time: float | None = None,
    accel_ratio: float | None = None,
    optimize_stationary: bool = False,
    duration: float | None = None,
) -> PTPProblem:
    """Validate a move and build its reference motion.

    Every joint moves on a symmetric trapezoid; all share the cycle time
    ``T`` and acceleration time ``Ta``. ``T`` is the largest time any joint
    needs at its speed limit; that joint is the bottleneck.

    Args:
        robot: The robot.
        q_start: Start configuration in [rad], shape ``(n_joints,)``.
        q_goal: Goal configuration in [rad], shape ``(n_joints,)``.
        accel_fraction: ``Ta / T`` in (0, 1/2]; default 1/3.
        accel_time: ``Ta`` in [s] instead of a fraction (exclusive with
            ``accel_fraction``).
        accel_ratio: ``t_alpha`` of the added laws in (0, 1/2]; default
            ``Ta / T``.
        optimize_stationary: Also add a law to joints that do not move in
            the reference (default: they stay still).
        duration: ``T`` in [s] >= the minimum (default); see :func:`_stretched`.

    Returns:
        The :class:`PTPProblem`.

    Raises:
        InvalidInputError: Bad shapes, NaN, zero-length move, bad options or duration.
        JointLimitViolation: Start or goal outside the joint limits.
    """
    q0 = np.array(robot.check_within_limits(q_start, "start"))
    q1 = np.array(robot.check_within_limits(q_goal, "goal"))
    dq = q1 - q0
    moving = np.abs(dq) > MIN_MOVE
    if not np.any(moving):
        raise InvalidInputError("zero-length move: start and goal are the same configuration")
    if accel_fraction is not None and accel_time is not None:
        raise InvalidInputError("give accel_fraction or accel_time, not both")
    vlim = robot.velocity_limit
    need = np.abs(dq) / vlim  # time at the speed limit, cruise only
    if accel_time is None:
        try:
            f = DEFAULT_ACCEL_FRACTION if accel_fraction is None else float(accel_fraction)
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"accel_fraction must be a number, got {accel_fraction!r}"
            ) from None
        if not (math.isfinite(f) and MIN_ACCEL_FRACTION <= f <= 0.5):
            raise InvalidInputError(
                f"accel_fraction must be in [{MIN_ACCEL_FRACTION:g}, 1/2], got {accel_fraction}"
            )
        T_each = need / (1 - f)
        T = float(T_each.max())
        Ta = f * T
    else:
        try:
            Ta = float(accel_time)
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"accel_time must be a number of seconds, got {accel_time!r}"
            ) from None
        if not (math.isfinite(Ta) and Ta >= MIN_ACCEL_TIME):
            raise InvalidInputError(f"accel_time must be >= {MIN_ACCEL_TIME:g} s, got {accel_time}")
        T_each = need + Ta
        T = float(T_each.max())
        if Ta > T / 2:
            raise InvalidInputError(f"accel_time {Ta:g} s is more than half the cycle time {T:g} s")
    # round T up until no reference law exceeds its limit in floating point
    for _ in range(64):
        if np.all(np.abs(dq) / (T - Ta) <= vlim):
            break
        T *= 1 + 2.0**-50
        if accel_time is None:
            Ta = f * T
    if duration is not None:
        T, Ta, T_each = _stretched(T, Ta, T_each, duration)
    ratio = Ta / T if accel_ratio is None else float(accel_ratio)
    if not (math.isfinite(ratio) and 0 < ratio <= 0.5):
        raise InvalidInputError(f"accel_ratio must be in (0, 1/2], got {accel_ratio}")
    bottleneck = tuple(int(k) for k in np.flatnonzero(T_each >= T * (1 - 1e-9)))
    free = tuple(
        k
        for k in range(robot.n_joints)
        if k not in bottleneck and (moving[k] or optimize_stationary)
    )
    laws = tuple(Trapezoid(float(q0[k]), float(dq[k]), T, Ta) for k in range(robot.n_joints))
    q0.setflags(write=False)
    q1.setflags(write=False)
    return PTPProblem(
        robot, q0, q1, T, Ta, ratio, bottleneck, free, Trajectory(robot.joint_names, laws)
    )


DURATION_RTOL = 1e-9
"""A ``duration`` this close below the minimum is taken as the minimum (printed values)."""


def min_duration(robot: Robot, q_start: Any, q_goal: Any, **options: Any) -> float:
    """The shortest cycle time ``T`` in [s] of a move (its bottleneck at the speed limit).

    ``options`` as :func:`build_problem` (``accel_fraction``, ``accel_time``).
    """
    return build_problem(robot, q_start, q_goal, **options).duration


def _stretched(
    T: float, Ta: float, T_each: np.ndarray, duration: Any
) -> tuple[float, float, np.ndarray]:
    """``T``, ``Ta`` and the per-joint needs of the reference stretched to ``duration``.

    Every trapezoid is stretched to ``duration`` keeping its ``Ta / T`` (what
    a controller's speed override does), so no joint reaches its speed limit
    and every moving joint, the former bottleneck included, may get a law.
    Below the minimum is an error that states the minimum.
    """
    try:
        D = float(duration)
    except (TypeError, ValueError):
        raise InvalidInputError(f"duration must be a number of seconds, got {duration!r}") from None
    if not math.isfinite(D):
        raise InvalidInputError(f"duration must be finite, got {duration!r}")
    if D < T * (1 - DURATION_RTOL):
        raise InvalidInputError(
            f"duration {D:.9g} s is shorter than the move's minimum {T:.9g} s "
            "(its bottleneck joint at the speed limit)"
        )
    if D <= T:
        return T, Ta, T_each  # the minimum itself: bit-identical to duration=None
    scale = D / T
    return D, Ta * scale, T_each  # T_each < D: nobody is at the speed limit
