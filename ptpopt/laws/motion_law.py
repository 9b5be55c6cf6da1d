"""The motion-law protocol, the sum of laws, and multi-joint trajectories."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np

from ..exceptions import InvalidInputError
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

    def at_time(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Joint positions, velocities, accelerations at times ``t``.

        Args:
            t: Times in [s], scalar or shape ``(n,)``.

        Returns:
            ``(q, v, a)`` in [rad], [rad/s], [rad/s^2], each of shape
            ``(n, n_joints)`` (or ``(n_joints,)`` for scalar ``t``).
        """
        t = np.asarray(t, dtype=float)
        parts = [law.at_time(t) for law in self.laws]
        return tuple(np.stack([p[k] for p in parts], axis=-1) for k in range(3))  # type: ignore[return-value]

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
