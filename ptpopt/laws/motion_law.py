"""The motion-law protocol, the sum of laws, and multi-joint trajectories."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property
from typing import Any, Protocol, runtime_checkable

import numpy as np

from ..exceptions import InvalidInputError
from .double_trapezoid import DoubleTrapezoid
from .lobe import lobe
from .trapezoid import Trapezoid

MAX_SAMPLES = 10_000_000
"""Most samples :meth:`Trajectory.sample` produces."""


def sample_times(duration: float, dt: float = 1e-3) -> np.ndarray:
    """Sample times ``0, dt, 2 dt, ..., duration`` in [s]; ``duration`` always included.

    Raises:
        InvalidInputError: ``dt`` not a finite time > 0, or more than
            :data:`MAX_SAMPLES` samples.
    """
    if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
        raise InvalidInputError(f"dt must be a finite time > 0 s, got {dt!r}")
    if duration / dt > MAX_SAMPLES:
        raise InvalidInputError(
            f"dt = {dt:g} s gives more than {MAX_SAMPLES:,} samples over T = {duration:g} s"
        )
    n = int(np.floor(duration / dt + 1e-9))
    t = np.arange(n + 1) * dt
    if duration - t[-1] > 1e-12:
        t = np.append(t, duration)
    else:
        t[-1] = duration
    return t


@runtime_checkable
class MotionLaw(Protocol):
    """A one-joint motion law on ``[0, duration]``.

    Velocity is continuous and piecewise linear in time; acceleration is
    piecewise constant, jumping only at :attr:`breakpoints`.
    """

    @property
    def duration(self) -> float:
        """Motion time in [s]."""

    @property
    def breakpoints(self) -> np.ndarray:
        """Sorted times in [s] where the acceleration may jump (0 and T incl.)."""

    def at_time(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [rad], velocity [rad/s] and acceleration [rad/s^2] at ``t``."""


@dataclass(frozen=True)
class SumLaw:
    """A base law plus a zero-displacement law: what the joint executes.

    Attributes:
        base: The reference trapezoid.
        added: The zero-displacement law added to it (a :class:`DoubleTrapezoid`
            or a :class:`~ptpopt.laws.piecewise_linear.PiecewiseLinearLaw`).
    """

    base: Trapezoid
    added: MotionLaw

    def __post_init__(self) -> None:
        """Check that both laws share the duration."""
        if abs(self.base.duration - self.added.duration) > 1e-12 * self.base.duration:
            raise InvalidInputError("base and added laws must have the same duration")

    @property
    def duration(self) -> float:
        """Motion time in [s]."""
        return self.base.duration

    @property
    def breakpoints(self) -> np.ndarray:
        """Union of both laws' breakpoints in [s]."""
        return np.unique(np.concatenate([self.base.breakpoints, self.added.breakpoints]))

    def at_time(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [rad], velocity [rad/s] and acceleration [rad/s^2] at ``t``."""
        q, v, a = self.base.at_time(t)
        dq, dv, da = self.added.at_time(t)
        return q + dq, v + dv, a + da


@dataclass(frozen=True)
class Trajectory:
    """One motion law per joint, sharing one cycle time.

    Attributes:
        joint_names: Joint names, in the robot's order.
        laws: One :class:`MotionLaw` per joint.
    """

    joint_names: tuple[str, ...]
    laws: tuple[MotionLaw, ...]

    def __post_init__(self) -> None:
        """Check that there is one law per joint and one duration."""
        if len(self.joint_names) != len(self.laws):
            raise InvalidInputError("one law per joint is needed")
        T = self.laws[0].duration
        if any(abs(law.duration - T) > 1e-12 * T for law in self.laws):
            raise InvalidInputError("all joint laws must share one duration")

    @property
    def duration(self) -> float:
        """Cycle time ``T`` in [s]."""
        return float(self.laws[0].duration)

    @property
    def breakpoints(self) -> np.ndarray:
        """Sorted union of all joints' breakpoints in [s]."""
        return np.unique(np.concatenate([law.breakpoints for law in self.laws]))

    @property
    def pointwise(self) -> bool:
        """Whether :meth:`at_time` at a time gives the same bits whatever times come with it.

        True where :meth:`at_time` evaluates lobes (every joint a trapezoid,
        or a trapezoid plus a double trapezoid: only ``+ - * /``, ``min``,
        ``max`` and comparisons, element by element). False otherwise, which
        is conservative: a piecewise-linear law's basis products go through
        BLAS, whose sums can move a last bit with the batch (measured).
        """
        return self._lobe_table is not None

    def at_time(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities, accelerations at times ``t``.

        Args:
            t: Times in [s], scalar or shape ``(n,)``.

        Returns:
            ``(q, v, a)`` in [rad], [rad/s], [rad/s^2], each of shape
            ``(n, n_joints)`` (or ``(n_joints,)`` for scalar ``t``).
        """
        t = np.asarray(t, dtype=float)
        table = self._lobe_table
        if table is None:
            return self.at_time_by_law(t)
        starts, lengths, ratios, heights, offset, base, first, second, added = table
        d, v, a = lobe(t[..., None], starts, lengths, ratios, heights)  # (..., n_lobes)
        # each law's own sums, in its own order: start + base, then + (lobe 1 + lobe 2)
        q, qd, qdd = offset + d[..., base], v[..., base], a[..., base]
        if len(added):
            q[..., added] = q[..., added] + (d[..., first] + d[..., second])
            qd[..., added] = qd[..., added] + (v[..., first] + v[..., second])
            qdd[..., added] = qdd[..., added] + (a[..., first] + a[..., second])
        return q, qd, qdd

    def at_time_by_law(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`at_time` law by law (any :class:`MotionLaw`; the same numbers, to the bit)."""
        t = np.asarray(t, dtype=float)
        parts = [law.at_time(t) for law in self.laws]
        return tuple(np.stack([p[k] for p in parts], axis=-1) for k in range(3))  # type: ignore[return-value]

    @cached_property
    def _lobe_table(self) -> tuple[Any, ...] | None:
        """Every joint's lobes as columns, for one :func:`lobe` call (``None``: another law).

        Only trapezoids and trapezoids plus a double trapezoid: their
        :meth:`at_time` is lobes, operation for operation, so evaluating all
        lobes in one call gives the same bits as law by law (tested), for
        a fraction of the calls (the clearance check evaluates trajectories
        thousands of times).
        """
        rows: list[tuple[float, float, float, float]] = []
        offset, base, first, second, added = [], [], [], [], []
        for j, law in enumerate(self.laws):
            ref = law.base if type(law) is SumLaw else law
            if type(ref) is not Trapezoid:
                return None
            base.append(len(rows))
            offset.append(ref.start)
            rows.append((0.0, ref.duration, ref.accel_time / ref.duration, ref.peak_velocity))
            if type(law) is SumLaw:
                dt = law.added
                if type(dt) is not DoubleTrapezoid:
                    return None
                h2 = dt.h1 * dt.alpha / (dt.duration - dt.alpha)  # as double_trapezoid()
                added.append(j)
                first.append(len(rows))
                rows.append((0.0, dt.alpha, dt.accel_ratio, dt.h1))
                second.append(len(rows))
                rows.append((dt.alpha, dt.duration - dt.alpha, dt.accel_ratio, -h2))
        cols = np.array(rows, dtype=float).T
        index = [np.array(x, dtype=np.intp) for x in (base, first, second, added)]
        return (*cols, np.array(offset, dtype=float), *index)

    def sample(self, dt: float = 1e-3) -> np.ndarray:
        """Sample times ``0, dt, 2 dt, ..., T`` in [s]; ``T`` always included."""
        return sample_times(self.duration, dt)

    def peak_speed(self) -> np.ndarray:
        """Exact ``max_t |v(t)|`` per joint in [rad/s] (velocity is piecewise linear)."""
        _, v, _ = self.at_time(self.breakpoints)
        return np.max(np.abs(v), axis=0)

    def law_of(self, joint: str) -> MotionLaw:
        """The law of one joint."""
        return self.laws[self.joint_names.index(joint)]
