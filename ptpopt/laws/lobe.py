"""The trapezoidal velocity lobe, vectorised: the building block of all laws.

A lobe starts at ``start``, lasts ``length`` seconds, accelerates for
``ratio * length`` seconds, cruises at ``height``, and brakes for
``ratio * length`` seconds (``0 < ratio <= 1/2``). Its displacement is
``height * length * (1 - ratio)``. All arguments broadcast against ``t``.
"""

from __future__ import annotations

import numpy as np


def lobe(
    t: np.ndarray,
    start: np.ndarray | float,
    length: np.ndarray | float,
    ratio: np.ndarray | float,
    height: np.ndarray | float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Displacement, velocity and acceleration of a trapezoidal lobe at ``t``.

    Args:
        t: Times in [s].
        start: Start time of the lobe in [s].
        length: Duration of the lobe in [s], > 0.
        ratio: Acceleration time as a fraction of ``length``, in (0, 1/2].
        height: Cruise velocity in [rad/s] (any sign).

    Returns:
        ``(d, v, a)``: displacement since ``start`` in [rad], velocity in
        [rad/s] and acceleration in [rad/s^2]. Before the lobe all are 0;
        after it ``d`` is the full displacement. At a breakpoint the
        acceleration of the *following* phase is returned.
    """
    tau = np.subtract(t, start)
    r = np.multiply(ratio, length)
    rest = np.subtract(length, tau)  # time left in the lobe
    slope = np.divide(height, r)
    # np.minimum(np.maximum(...)) is np.clip's definition, without its overhead
    rise = np.minimum(np.maximum(tau, 0.0), r)  # time spent accelerating
    fall = np.minimum(np.maximum(r - rest, 0.0), r)  # time spent braking
    with np.errstate(divide="ignore", invalid="ignore"):
        # (rise - fall) / r is exactly 1 while cruising: v never exceeds |height|
        v = (rise - fall) / r * height
    # d = integral of v: the ramps, plus r per unit time after the first ramp
    d = slope * (
        0.5 * (rise * rise - fall * fall) + r * np.maximum(np.minimum(tau, length) - r, 0.0)
    )
    a = ((tau >= 0) & (tau < r)) * slope - ((rest > 0) & (rest <= r)) * slope
    return d, v, a


def lobe_at(
    t: float, start: float, length: float, ratio: float, height: float
) -> tuple[float, float, float]:
    """:func:`lobe` at one time, operation for operation (so to the bit).

    Plain scalar Python, written for the compiled search loops
    (:mod:`ptpopt._jit` compiles it where they call it); as slow as any
    Python elsewhere. Same arguments and returns as :func:`lobe`.
    """
    tau = t - start
    r = ratio * length
    rest = length - tau
    slope = height / r
    rise = min(max(tau, 0.0), r)
    fall = min(max(r - rest, 0.0), r)
    v = (rise - fall) / r * height
    d = slope * (0.5 * (rise * rise - fall * fall) + r * max(min(tau, length) - r, 0.0))
    a = (slope if (tau >= 0 and tau < r) else 0.0) - (slope if (rest > 0 and rest <= r) else 0.0)
    return d, v, a
