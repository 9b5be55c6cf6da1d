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
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from .. import _jit
from ..exceptions import InvalidInputError
from ..laws import DoubleTrapezoid, SumLaw, Trajectory, Trapezoid
from ..laws.double_trapezoid import double_trapezoid, double_trapezoid_breakpoints
from ..laws.lobe import lobe
from ..model.robot import Robot
from .speed_bounds import box_parameters, position_interval, speed_interval

DEFAULT_ACCEL_FRACTION = 1.0 / 3.0
"""Default ``Ta / T`` of the reference trapezoid (the paper does not give it)."""

ALPHA_RANGE = (0.02, 0.98)
"""Search range of ``alpha / T``; lobes shorter than 2 % of T are not tried."""

SPEED_MARGIN = 1e-10
"""Relative margin kept below the speed limit, so rounding never crosses it."""

POSITION_MARGIN = 1e-9
"""Margin kept inside the position limits by :meth:`PTPProblem.h1_bounds`, relative
to the joint's range (at least 1 rad), so that rounding never crosses them."""

POSITION_ITER = 60
"""Most bracketing steps of the position bound's root find (it converges in ~5)."""

POSITION_RTOL = 1e-13
"""Relative width of the bracket at which the position bound's root find stops."""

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
        optimize_stationary: Whether joints that do not move got a law too.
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
    optimize_stationary: bool = False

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

    @cached_property
    def _reference_arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every joint's reference start, displacement and peak velocity (read per search call)."""
        laws = [self.base(j) for j in range(len(self.reference.laws))]
        return (
            np.array([law.start for law in laws]),
            np.array([law.displacement for law in laws]),
            np.array([law.peak_velocity for law in laws]),
        )

    def _joint_arrays(self, ks: tuple[int, ...]) -> tuple[np.ndarray, ...]:
        """:meth:`h1_bounds`' constants of joints ``ks``: reference start, displacement and
        peak speed, speed limit with its margin, position limits and those kept to.

        Computed once per set of joints (the search asks for the same free joints
        on every call of its objective); the arrays are shared, read only.
        """
        cache = self.__dict__.setdefault("_joint_arrays_cache", {})
        if ks not in cache:
            idx = np.array(ks, dtype=int)
            starts, disp, vpk = (x[idx] for x in self._reference_arrays)
            vlim = self.robot.velocity_limit[idx] * (1 - SPEED_MARGIN)
            lo, hi = self.robot.lower[idx], self.robot.upper[idx]
            cache[ks] = (starts, disp, vpk, vlim, lo, hi, *_position_limits(lo, hi))
        return cache[ks]  # type: ignore[no-any-return]

    def box_parameters(
        self, ks: tuple[int, ...], X: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray] | None:
        """The search's ``(alpha, h1, lb, ub)`` of box coordinates ``X`` ``(..., len(ks), 2)``.

        ``alpha = X[..., 0] T``, ``(lb, ub) = h1_bounds(ks, alpha)`` and ``h1 =
        u ub`` for ``u = X[..., 1] >= 0``, ``-u lb`` below, in one compiled
        call (:func:`ptpopt.problem.speed_bounds.box_parameters`): the same
        numbers to the bit. ``None`` where :meth:`h1_bounds` takes its numpy
        path (no numba, ``PTPOPT_JIT=0``, small arms, acceleration limits):
        the caller computes them so.
        """
        if not _jit.enabled(self.robot.n_joints) or self.robot.acceleration_limit is not None:
            return None
        cache = self.__dict__.setdefault("_box_cache", {})
        if ks not in cache:
            starts, disp, vpk, vlim, lo, hi, low, high = self._joint_arrays(ks)
            T = self.duration
            cache[ks] = (
                np.array([T, self.accel_ratio, self.accel_time / T, POSITION_RTOL]),
                POSITION_ITER,
                self.base(ks[0]).breakpoints,
                np.ascontiguousarray(np.stack((vpk, starts, low, high, vlim, lo, hi, disp))),
            )
        return box_parameters(X, *cache[ks])

    def h1_bounds(self, k: int | Sequence[int], alpha: Any) -> tuple[np.ndarray, np.ndarray]:
        """Exact interval of ``h1`` that keeps joint(s) ``k`` within their limits.

        The joint velocity ``v_ref(t) + h1 s(t)`` is piecewise linear in
        ``t`` and linear in ``h1``, so ``max_t |v| <= v_lim`` holds for all
        ``t`` iff it holds at the breakpoints of both laws: an intersection of
        linear constraints on ``h1``. The position ``q_ref(t) + h1 d(t)`` is
        piecewise quadratic in ``t``; its extremes lie at the breakpoints and
        where the velocity crosses zero, which moves with ``h1``. At each ``t``
        it is affine in ``h1``, so the worst excursion beyond the limits,
        ``F(h1) = max_t max(q - hi, lo - q)``, is convex in ``h1`` and the
        feasible ``h1`` form an interval around 0 whose ends are the roots of
        ``F``: found exactly (from the breakpoints and the zero crossings) by
        :func:`_position_interval`, inside the limits by
        :data:`POSITION_MARGIN`.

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
        starts, disp, vpk, vlim, lo, hi, low, high = self._joint_arrays(tuple(ks.tolist()))
        if _jit.enabled(self.robot.n_joints) and self.robot.acceleration_limit is None:
            # the speed part, then the position part where it may bind, compiled
            # (speed_bounds.py): the numpy code's numbers below, to the bit
            base = self.base(ks[0]).breakpoints
            lb, ub = speed_interval(a, T, r, Ta / T, base, vpk, vlim)
            need = _position_may_bind(lb, ub, a, r, lo, hi, starts, disp)
            if np.any(need):
                lb, ub = position_interval(
                    a, need, T, r, Ta / T, base, vpk, starts, low, high, lb, ub,
                    POSITION_ITER, POSITION_RTOL,
                )  # fmt: skip
            lb, ub = np.minimum(lb, 0.0), np.maximum(ub, 0.0)
            return (lb[..., 0], ub[..., 0]) if single else (lb, ub)
        shape = a.shape + (4,)
        tb = np.concatenate(
            [
                double_trapezoid_breakpoints(T, a, r),
                np.broadcast_to(self.base(ks[0]).breakpoints, shape),
            ],
            axis=-1,
        )  # (..., nk, 11): where the executed velocity can peak
        d, s, _ = double_trapezoid(tb, T, a[..., None], 1.0, r)
        dref, unit, _ = lobe(tb, 0.0, T, Ta / T, 1.0)  # reference per unit peak
        lb, ub = _interval(vpk[:, None] * unit, s, -vlim[:, None], vlim[:, None])
        if self.robot.acceleration_limit is not None:
            alb, aub = self._accel_interval(ks, a, tb, vpk)
            lb, ub = np.maximum(lb, alb), np.minimum(ub, aub)
        # The added displacement has the sign of h1 and at most |h1| alpha (1 - r)
        # (the first lobe's): position limits that cannot bind at the speed
        # bounds are skipped, the others bound h1 exactly (_position_interval).
        need = _position_may_bind(lb, ub, a, r, lo, hi, starts, disp)
        if np.any(need):
            idx = np.nonzero(need)
            j = idx[-1]  # joint (last axis) of each entry the limits may bind
            order = np.argsort(tb[idx], axis=-1, kind="stable")

            def sort(x: np.ndarray) -> np.ndarray:
                return np.take_along_axis(x[idx], order, axis=-1)

            low, high = low[j], high[j]
            law = _Piecewise.of(
                sort(tb),
                starts[j, None] + vpk[j, None] * sort(dref),
                vpk[j, None] * sort(unit),
                sort(d),
                sort(s),
                low,
                high,
            )
            lb[idx] = np.maximum(lb[idx], -_position_interval(law, -1.0, -lb[idx]))
            ub[idx] = np.minimum(ub[idx], _position_interval(law, 1.0, ub[idx]))
        lb, ub = np.minimum(lb, 0.0), np.maximum(ub, 0.0)
        if single:
            return lb[..., 0], ub[..., 0]
        return lb, ub

    def _accel_interval(
        self, ks: np.ndarray, a: np.ndarray, tb: np.ndarray, vpk: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Interval of ``h1`` within the acceleration limits, exactly.

        The accelerations of the reference and of the added law are constant
        between the breakpoints ``tb`` of both: ``|a_ref + h1 a_unit| <= a_max``
        on every piece (evaluated at its midpoint) is a set of linear
        constraints on ``h1``.
        """
        T, r, Ta = self.duration, self.accel_ratio, self.accel_time
        ts = np.sort(tb, axis=-1)
        mid = 0.5 * (ts[..., 1:] + ts[..., :-1])
        _, _, s_acc = double_trapezoid(mid, T, a[..., None], 1.0, r)
        _, _, ref_acc = lobe(mid, 0.0, T, Ta / T, 1.0)
        amax = np.asarray(self.robot.acceleration_limit)[ks] * (1 - SPEED_MARGIN)
        return _interval(vpk[:, None] * ref_acc, s_acc, -amax[:, None], amax[:, None])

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
        tb, vb, tz, cross = velocity_zeros(trajectory)
        vmax = np.abs(vb).max(axis=0)
        lo, hi = self._position_ranges(trajectory, tb, tz, cross)
        alim = self.robot.acceleration_limit
        amax = peak_acceleration(trajectory) if alim is not None else None
        for k, name in enumerate(self.robot.joint_names):
            if vmax[k] > self.robot.velocity_limit[k]:
                out.append(
                    f"{name}: speed {vmax[k]:.9g} > limit {self.robot.velocity_limit[k]:.9g}"
                )
            if amax is not None and alim is not None and amax[k] > alim[k]:
                out.append(
                    f"{name}: acceleration {amax[k]:.9g} rad/s^2 > limit {alim[k]:.9g} rad/s^2"
                )
            if lo[k] < self.robot.lower[k] or hi[k] > self.robot.upper[k]:
                out.append(
                    f"{name}: position range [{lo[k]:.6g}, {hi[k]:.6g}] leaves "
                    f"[{self.robot.lower[k]:.6g}, {self.robot.upper[k]:.6g}]"
                )
        return out

    def position_excess(self, trajectory: Trajectory) -> float:
        """The largest exact excess [rad or m] of any joint's position over its limits (0: none)."""
        tb, _, tz, cross = velocity_zeros(trajectory)
        lo, hi = self._position_ranges(trajectory, tb, tz, cross)
        with np.errstate(invalid="ignore"):  # inf - inf where a joint has no limit
            over = np.concatenate([hi - self.robot.upper, self.robot.lower - lo])
        return float(max(0.0, np.nanmax(over)))

    def _position_ranges(
        self, trajectory: Trajectory, tb: np.ndarray, tz: np.ndarray, cross: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Each joint's exact smallest and largest position, at the breakpoints and zeros.

        Where the motion's values at a time do not depend on the other times
        evaluated with it (:attr:`Trajectory.pointwise`), one evaluation at
        the breakpoints and every joint's zeros together; a min or max is
        exact, so that is one evaluation per joint at its own times, to the
        bit (0.9 ms a call on the ur5's scale-back, most of ``violations``).
        """
        n = self.robot.n_joints
        zeros = [tz[cross[:, k], k] for k in range(n)]
        if getattr(trajectory, "pointwise", False):
            q = trajectory.at_time(np.concatenate([tb, *zeros]))[0]
            columns, start = [], len(tb)
            for k in range(n):
                stop = start + len(zeros[k])
                columns.append(np.concatenate([q[: len(tb), k], q[start:stop, k]]))
                start = stop
        else:
            at = trajectory.at_time
            columns = [at(np.concatenate([tb, zeros[k]]))[0][:, k] for k in range(n)]
        lo = [qk.min() for qk in columns]
        hi = [qk.max() for qk in columns]
        return np.array(lo), np.array(hi)


def _piece_accelerations(trajectory: Trajectory) -> np.ndarray:
    """The (constant) acceleration of every piece between breakpoints ``(B - 1, n_joints)``."""
    tb = np.asarray(trajectory.breakpoints, dtype=float)
    return trajectory.at_time(0.5 * (tb[1:] + tb[:-1]))[2]


def peak_acceleration(trajectory: Trajectory) -> np.ndarray:
    """Exact ``max_t |qddot(t)|`` per joint [rad/s^2]: accelerations are piecewise constant."""
    return np.abs(_piece_accelerations(trajectory)).max(axis=0)


def peak_acceleration_step(trajectory: Trajectory) -> np.ndarray:
    """The largest jump of the acceleration per joint [rad/s^2], at 0 and T included.

    ptpopt's accelerations are piecewise constant, so the jerk is unbounded:
    this is what a jerk-limited controller has to smooth at a breakpoint.
    """
    acc = _piece_accelerations(trajectory)
    zero = np.zeros((1, acc.shape[1]))
    return np.abs(np.diff(np.concatenate([zero, acc, zero]), axis=0)).max(axis=0)


def velocity_zeros(
    trajectory: Trajectory,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Where the positions of a piecewise-linear-velocity motion can peak.

    Returns:
        ``(tb, vb, tz, cross)``: the breakpoints [s] ``(B,)``, the
        velocities there [rad/s] ``(B, n_joints)``, and per piece and joint
        the time [s] where the velocity crosses zero inside the piece
        ``(B - 1, n_joints)``, meaningful where ``cross`` is true.
    """
    tb = np.asarray(trajectory.breakpoints, dtype=float)
    _, vb, _ = trajectory.at_time(tb)
    v0, v1 = vb[:-1], vb[1:]
    cross = (v0 * v1) < 0
    with np.errstate(divide="ignore", invalid="ignore"):
        frac = np.where(cross, v0 / (v0 - v1), 0.0)
    tz = tb[:-1, None] + frac * np.diff(tb)[:, None]
    return tb, vb, tz, cross


class _Piecewise(NamedTuple):
    """One joint's executed law at its sorted breakpoints, per entry ``(N, B)``.

    Position ``qr + h d`` and velocity ``vr + h s`` at times ``t``; the
    velocity is linear between consecutive times. ``low``, ``high``: the
    limits ``(N,)``; ``dt`` the piece lengths and ``curv`` the added law's
    acceleration on each piece ``(N, B - 1)``.
    """

    qr: np.ndarray
    vr: np.ndarray
    d: np.ndarray
    s: np.ndarray
    low: np.ndarray
    high: np.ndarray
    dt: np.ndarray
    curv: np.ndarray

    @classmethod
    def of(cls, t: np.ndarray, qr: np.ndarray, vr: np.ndarray, d: np.ndarray, s: np.ndarray,
           low: np.ndarray, high: np.ndarray) -> _Piecewise:  # fmt: skip
        """From the values at sorted times ``t``."""
        dt = np.diff(t, axis=-1)
        with np.errstate(divide="ignore", invalid="ignore"):
            curv = np.where(dt > 0, np.diff(s, axis=-1) / dt, 0.0)
        return cls(qr, vr, d, s, low, high, dt, curv)


def _excursion(law: _Piecewise, h: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``F(h) = max_t max(q - high, low - q)`` and a subgradient ``dF/dh``, exactly.

    The position is piecewise quadratic in ``t``: its extremes are at the
    breakpoints and where the (piecewise linear) velocity crosses zero, at
    ``q0 + v0 tau / 2``. ``F`` is convex in ``h`` (a maximum of functions
    affine in ``h``); by the envelope theorem its slope is ``+-d`` at the
    maximising time.
    """
    hh = h[:, None]
    q = law.qr + hh * law.d
    v = law.vr + hh * law.s
    v0, v1 = v[:, :-1], v[:, 1:]
    cross = (v0 * v1 < 0) & (law.dt > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        tau = np.where(cross, v0 / (v0 - v1) * law.dt, 0.0)
    # at a crossing, else the piece's start again (tau = 0)
    qa = np.concatenate([q, q[:, :-1] + 0.5 * v0 * tau], axis=1)
    da = np.concatenate([law.d, law.d[:, :-1] + (law.s[:, :-1] + 0.5 * law.curv * tau) * tau], 1)
    rows = np.arange(len(h))
    kmax, kmin = np.argmax(qa, axis=1), np.argmin(qa, axis=1)
    up, dn = qa[rows, kmax] - law.high, law.low - qa[rows, kmin]
    return np.maximum(up, dn), np.where(up >= dn, da[rows, kmax], -da[rows, kmin])


def _position_interval(law: _Piecewise, sign: float, bound: np.ndarray) -> np.ndarray:
    """Largest ``u`` in ``[0, bound]`` with ``F(sign u) <= 0`` (0 if ``F(0) > 0``).

    ``G(u) = F(sign u)`` is convex, so its chord over a bracket ``[a, b]``
    (``G(a) <= 0 < G(b)``) lies above it and crosses zero at a feasible point,
    while its tangent at ``b`` lies below it and crosses zero at an infeasible
    one (or the root). Each step evaluates both and the bracket's midpoint and
    keeps the tightest bracket; the feasible end is returned.
    """
    b = np.where(np.isfinite(bound), np.maximum(bound, 0.0), 0.0)
    a = np.zeros_like(b)
    both, gb = _excursion(_tile(law, 2), np.concatenate([a, sign * b]))
    Fa, Fb, gb = both[: len(b)], both[len(b) :], sign * gb[len(b) :]
    start_out = Fa > 0  # the reference itself is outside: no room on this side
    ftol = 8 * np.finfo(float).eps * np.maximum(np.abs(law.qr).max(axis=1), 1.0)
    active = ~start_out & (Fb > 0)
    law3 = _tile(law, 3)
    cols = np.arange(len(b))
    for _ in range(POSITION_ITER):
        if not np.any(active):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            chord = a - Fa * (b - a) / (Fb - Fa)
            newton = b - Fb / gb
        chord = np.clip(np.where(active, chord, a), a, b)
        newton = np.clip(np.where(active & (gb > 0) & np.isfinite(newton), newton, b), a, b)
        pts = np.stack([chord, 0.5 * (a + b), newton])  # (3, N)
        Fp, gp = _excursion(law3, sign * pts.ravel())
        Fp, gp = Fp.reshape(3, -1), sign * gp.reshape(3, -1)
        ok = (Fp <= 0) & active
        bad = (Fp > 0) & active
        ka = np.argmax(np.where(ok, pts, -np.inf), axis=0)
        kb = np.argmin(np.where(bad, pts, np.inf), axis=0)
        take_a = ok[ka, cols] & (pts[ka, cols] > a)
        take_b = bad[kb, cols] & (pts[kb, cols] < b)
        a, Fa = np.where(take_a, pts[ka, cols], a), np.where(take_a, Fp[ka, cols], Fa)
        b, Fb = np.where(take_b, pts[kb, cols], b), np.where(take_b, Fp[kb, cols], Fb)
        gb = np.where(take_b, gp[kb, cols], gb)
        # done at 1e-13 relative, at the root to rounding, or when nothing moves
        active &= (b - a > POSITION_RTOL * b) & (Fa < -ftol) & (take_a | take_b)
    # b never moved where G(bound) <= 0: the speed bound holds; else the feasible end
    return np.where(start_out, 0.0, np.where(Fb <= 0, b, a))


def _position_limits(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The position limits that ``h1_bounds`` keeps to: :data:`POSITION_MARGIN` inside them."""
    width = np.where(np.isfinite(hi - lo), np.abs(hi - lo), 1.0)
    span = POSITION_MARGIN * np.maximum(1.0, width)
    return lo + span, hi - span


def _position_may_bind(
    lb: np.ndarray,
    ub: np.ndarray,
    a: np.ndarray,
    r: float,
    lo: np.ndarray,
    hi: np.ndarray,
    starts: np.ndarray,
    disp: np.ndarray,
) -> np.ndarray:
    """Entries whose position limits may bind within ``[lb, ub]`` (see ``h1_bounds``)."""
    reach = np.maximum(-lb, ub) * a * (1 - r)
    return (lo > np.minimum(starts, starts + disp) - reach) | (
        hi < np.maximum(starts, starts + disp) + reach
    )


def _tile(law: _Piecewise, n: int) -> _Piecewise:
    """``law`` repeated ``n`` times along the entries."""
    return _Piecewise(*(np.tile(x, (n,) + (1,) * (x.ndim - 1)) for x in law))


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
    if robot.acceleration_limit is not None:
        T, Ta, T_each = _accel_limited(robot, dq, need, accel_fraction, accel_time)
    else:
        T, Ta, T_each = _speed_limited(dq, vlim, need, accel_fraction, accel_time)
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
        robot,
        q0,
        q1,
        T,
        Ta,
        ratio,
        bottleneck,
        free,
        Trajectory(robot.joint_names, laws),
        bool(optimize_stationary),
    )


def as_problem(robot: Robot | PTPProblem, q_start: Any, q_goal: Any, **move: Any) -> PTPProblem:
    """The move of a call that takes a robot and a move, or one :class:`PTPProblem`.

    :func:`ptpopt.optimize` and :func:`ptpopt.bound.energy_bound` accept
    either ``(robot, q_start, q_goal, **move)``, with ``move`` the keywords of
    :func:`build_problem`, or the problem :func:`build_problem` returned (so
    the planner and the bound solve the very same problem).

    Raises:
        InvalidInputError: A problem together with a configuration or a
            keyword it already fixes; a robot without both configurations.
        JointLimitViolation: As :func:`build_problem`.
    """
    if isinstance(robot, PTPProblem):
        # a keyword is given when not at its default (None; a false flag)
        given = [k for k, v in move.items() if (v if k == "optimize_stationary" else v is not None)]
        if q_start is not None or q_goal is not None:
            given = ["q_start/q_goal", *given]
        if given:
            raise InvalidInputError(
                f"a PTPProblem already fixes {', '.join(given)}: give the problem alone, "
                "or a robot with q_start and q_goal"
            )
        return robot
    if q_start is None or q_goal is None:
        raise InvalidInputError("q_start and q_goal are required with a robot")
    return build_problem(robot, q_start, q_goal, **move)


def _speed_limited(
    dq: np.ndarray, vlim: np.ndarray, need: np.ndarray, accel_fraction: Any, accel_time: Any
) -> tuple[float, float, np.ndarray]:
    """``T``, ``Ta`` and each joint's time of the paper's reference (speed limits only)."""
    if accel_time is None:
        f = DEFAULT_ACCEL_FRACTION if accel_fraction is None else _fraction(accel_fraction)
        T_each = need / (1 - f)
        T = float(T_each.max())
        Ta = f * T
    else:
        Ta = _accel_time(accel_time)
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
    return T, Ta, T_each


def _accel_limited(
    robot: Robot, dq: np.ndarray, need: np.ndarray, accel_fraction: Any, accel_time: Any
) -> tuple[float, float, np.ndarray]:
    """``T``, ``Ta`` and each joint's binding time of a reference within speed and accel. limits.

    Every joint shares ``T`` and ``Ta`` (a synchronised trapezoid: all joints
    accelerate, cruise and brake together). Joint ``k`` needs
    ``|dq_k| <= v_k (T - Ta)`` and ``|dq_k| <= a_k Ta (T - Ta)``. With
    ``C = max_k |dq_k| / v_k`` and ``P = max_k |dq_k| / a_k`` the shortest
    ``T`` is ``C + P / C`` with ``Ta = P / C`` (a trapezoid) when ``C^2 >= P``,
    else ``2 sqrt(P)`` with ``Ta = T / 2`` (a triangle). A joint without an
    acceleration limit counts with the paper's shape on its own move
    (``Ta = T/3`` at its speed limit: ``a = 2 v^2 / |dq|``), so that it is
    not given infinite accelerations. With ``accel_fraction`` ``f``:
    ``T = max(C / (1 - f), sqrt(P / (f (1 - f))))``; with ``accel_time``:
    ``T = Ta + max(C, P / Ta)`` (joints without a limit then add nothing).

    Returns:
        ``(T, Ta, T_each)``: ``T_each[k]`` is ``T`` times the largest fraction
        of a limit joint ``k`` uses (``T`` for a joint at its speed or
        acceleration limit: a bottleneck).
    """
    alim = np.asarray(robot.acceleration_limit, dtype=float)
    vlim = robot.velocity_limit
    D = np.abs(dq)
    limited = np.isfinite(alim)
    C = float(need.max())
    shape_given = accel_fraction is not None or accel_time is not None
    with np.errstate(divide="ignore", invalid="ignore"):
        own = np.where(D > 0, 2 * vlim * vlim / D, np.inf)  # the paper's shape, per joint
        a_eff = np.where(limited, alim, np.inf if shape_given else own)
        P = float(np.max(D / a_eff))
    if accel_time is not None:
        Ta = _accel_time(accel_time)
        T = Ta + max(C, P / Ta)
        if Ta > T / 2:
            raise InvalidInputError(f"accel_time {Ta:g} s is more than half the cycle time {T:g} s")
        f = None
    else:
        if accel_fraction is not None:
            f = _fraction(accel_fraction)
        elif P <= 0.0:
            f = DEFAULT_ACCEL_FRACTION  # no moving joint with a limit: the paper's shape
        elif C * C >= P:
            f = (P / C) / (C + P / C)
        else:
            f = 0.5
        f = max(f, MIN_ACCEL_FRACTION)
        T = max(C / (1 - f), math.sqrt(P / (f * (1 - f))))
        Ta = f * T
    # round T up until no reference law exceeds a limit in floating point
    for _ in range(64):
        law = [Trapezoid(0.0, float(d), T, Ta) for d in dq]
        mid = np.array([0.5 * Ta, 0.5 * T, T - 0.5 * Ta])
        peaks = np.array([np.abs(np.stack(x.at_time(mid)[1:])).max(axis=1) for x in law])
        if np.all(peaks[:, 0] <= vlim) and np.all(peaks[:, 1] <= alim):
            break
        T *= 1 + 2.0**-50
        Ta = Ta if f is None else f * T
    with np.errstate(divide="ignore", invalid="ignore"):
        used = np.maximum(need / (T - Ta), np.where(limited, D / alim, 0.0) / (Ta * (T - Ta)))
    return T, Ta, used * T


def _accel_time(accel_time: Any) -> float:
    """``accel_time`` validated."""
    try:
        Ta = float(accel_time)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"accel_time must be a number of seconds, got {accel_time!r}"
        ) from None
    if not (math.isfinite(Ta) and Ta >= MIN_ACCEL_TIME):
        raise InvalidInputError(f"accel_time must be >= {MIN_ACCEL_TIME:g} s, got {accel_time}")
    return Ta


def _fraction(accel_fraction: Any) -> float:
    """``accel_fraction`` validated."""
    try:
        f = float(accel_fraction)
    except (TypeError, ValueError):
        raise InvalidInputError(
            f"accel_fraction must be a number, got {accel_fraction!r}"
        ) from None
    if not (math.isfinite(f) and MIN_ACCEL_FRACTION <= f <= 0.5):
        raise InvalidInputError(
            f"accel_fraction must be in [{MIN_ACCEL_FRACTION:g}, 1/2], got {accel_fraction}"
        )
    return f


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
