"""The zero-displacement double trapezoidal law (paper Fig. 3, eq. 16)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidInputError
from .lobe import lobe


@dataclass(frozen=True)
class DoubleTrapezoid:
    r"""Two trapezoidal lobes with zero net displacement.

    A lobe of height ``h1`` on ``[0, alpha]`` and one of height ``-h2`` on
    ``[alpha, T]``, both with acceleration time ``accel_ratio`` times their
    length, and

    .. math:: h_2 = h_1 \frac{\alpha}{T - \alpha}

    so that the displacement is exactly zero.

    Attributes:
        duration: ``T`` in [s].
        alpha: Split time in [s], ``0 < alpha < T``.
        h1: Height of the first lobe in [rad/s] (any sign).
        accel_ratio: ``t_alpha``, acceleration time over lobe length, in
            (0, 1/2].
    """

    duration: float
    alpha: float
    h1: float
    accel_ratio: float

    def __post_init__(self) -> None:
        """Validate: finite, ``0 < alpha < T``, ``0 < accel_ratio <= 1/2``."""
        for name in ("duration", "alpha", "h1", "accel_ratio"):
            if not math.isfinite(getattr(self, name)):
                raise InvalidInputError(f"DoubleTrapezoid.{name} must be finite")
        if not 0 < self.alpha < self.duration:
            raise InvalidInputError(
                f"alpha must be in (0, T) = (0, {self.duration:g}), got {self.alpha}"
            )
        if not 0 < self.accel_ratio <= 0.5:
            raise InvalidInputError(f"accel_ratio must be in (0, 1/2], got {self.accel_ratio}")

    @property
    def h2(self) -> float:
        """Height of the second (opposite-sign) lobe in [rad/s], eq. (16)."""
        return self.h1 * self.alpha / (self.duration - self.alpha)

    @property
    def breakpoints(self) -> np.ndarray:
        """Times where the acceleration jumps, in [s]."""
        return double_trapezoid_breakpoints(self.duration, self.alpha, self.accel_ratio)

    def at_time(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Displacement [rad], velocity [rad/s], acceleration [rad/s^2] at ``t``."""
        return double_trapezoid(
            np.asarray(t, dtype=float), self.duration, self.alpha, self.h1, self.accel_ratio
        )


def double_trapezoid_breakpoints(
    duration: np.ndarray | float, alpha: np.ndarray | float, ratio: np.ndarray | float
) -> np.ndarray:
    """Breakpoints of double trapezoids, vectorised: shape ``(..., 7)``."""
    T, al, r = np.broadcast_arrays(
        np.asarray(duration, float), np.asarray(alpha, float), np.asarray(ratio, float)
    )
    rest = T - al
    return np.stack([0 * T, r * al, al - r * al, al, al + r * rest, T - r * rest, T], axis=-1)


def inner_breakpoints(duration: float, alpha: np.ndarray, ratio: float) -> np.ndarray:
    """The five interior breakpoints of double trapezoids of one duration and ratio.

    :func:`double_trapezoid_breakpoints` ``[..., 1:-1]`` for a float ``duration``
    and ``ratio`` and a float array ``alpha``, operation for operation (so to
    the bit), without the broadcasting: shape ``alpha.shape + (5,)``. The
    search computes them on every call of its objective.
    """
    rest = duration - alpha
    out = np.empty(alpha.shape + (5,))
    out[..., 0] = ratio * alpha
    out[..., 1] = alpha - ratio * alpha
    out[..., 2] = alpha
    out[..., 3] = alpha + ratio * rest
    out[..., 4] = duration - ratio * rest
    return out


def breakpoints_into(out: np.ndarray, duration: float, alpha: float, ratio: float) -> None:
    """:func:`double_trapezoid_breakpoints` of one law into ``out[:7]``, operation for operation.

    Plain scalar Python, written for the compiled search loops (which compile
    it where they call it, as :func:`ptpopt.laws.lobe.lobe_at`).
    """
    rest = duration - alpha
    out[0] = 0 * duration
    out[1] = ratio * alpha
    out[2] = alpha - ratio * alpha
    out[3] = alpha
    out[4] = alpha + ratio * rest
    out[5] = duration - ratio * rest
    out[6] = duration


def double_trapezoid(
    t: np.ndarray,
    duration: np.ndarray | float,
    alpha: np.ndarray | float,
    h1: np.ndarray | float,
    ratio: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised double trapezoid: all parameters broadcast against ``t``."""
    h2 = h1 * alpha / (duration - alpha)
    d1, v1, a1 = lobe(t, 0.0, alpha, ratio, h1)
    d2, v2, a2 = lobe(t, alpha, duration - alpha, ratio, -h2)
    return d1 + d2, v1 + v2, a1 + a2
