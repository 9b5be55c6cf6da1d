"""Symmetric trapezoidal velocity law (the reference PTP law, paper Fig. 2)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidInputError
from .lobe import lobe


@dataclass(frozen=True)
class Trapezoid:
    """Move one joint by ``displacement`` in ``duration`` with a trapezoid.

    Attributes:
        start: Start position in [rad].
        displacement: Goal minus start in [rad] (0 = the joint stays still).
        duration: Motion time ``T`` in [s].
        accel_time: Acceleration (and braking) time ``Ta`` in [s],
            ``0 < Ta <= T/2``.
    """

    start: float
    displacement: float
    duration: float
    accel_time: float

    def __post_init__(self) -> None:
        """Validate: finite values, ``T > 0``, ``0 < Ta <= T/2``."""
        for name in ("start", "displacement", "duration", "accel_time"):
            if not math.isfinite(getattr(self, name)):
                raise InvalidInputError(f"Trapezoid.{name} must be finite")
        if self.duration <= 0:
            raise InvalidInputError(f"duration must be > 0, got {self.duration}")
        if not 0 < self.accel_time <= self.duration / 2 * (1 + 1e-12):
            raise InvalidInputError(
                f"accel_time must be in (0, T/2] = (0, {self.duration / 2:g}], "
                f"got {self.accel_time}"
            )

    @property
    def peak_velocity(self) -> float:
        """Cruise velocity ``displacement / (T - Ta)`` in [rad/s] (signed)."""
        return self.displacement / (self.duration - self.accel_time)

    @property
    def breakpoints(self) -> np.ndarray:
        """Times where the acceleration jumps: ``0, Ta, T - Ta, T`` [s]."""
        return np.array([0.0, self.accel_time, self.duration - self.accel_time, self.duration])

    def at_time(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position [rad], velocity [rad/s], acceleration [rad/s^2] at ``t`` [s]."""
        d, v, a = lobe(
            np.asarray(t, dtype=float),
            0.0,
            self.duration,
            self.accel_time / self.duration,
            self.peak_velocity,
        )
        return self.start + d, v, a
