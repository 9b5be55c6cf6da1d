"""The trapezoidal velocity lobe, vectorised: the building block of all laws.

A lobe starts at ``start``, lasts ``length`` seconds, accelerates for
``ratio * length`` seconds, cruises at ``height``, and brakes for
``ratio * length`` seconds (``0 < ratio <= 1/2``). Its displacement is
``height * length * (1 - ratio)``. All arguments broadcast against ``t``.
"""

from __future__ import annotations

import numpy as np


def lobe(
    t: np.ndarray, start: np.ndarray, length: np.ndarray, ratio: np.ndarray, height: np.ndarray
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
    tau = np.asarray(t, dtype=float) - start
    r = ratio * length
    # np.errstate: r may be 0 for a degenerate (zero-length) lobe.
    with np.errstate(divide="ignore", invalid="ignore"):
        rise = np.clip(tau, 0.0, r)
        cruise = np.clip(tau - r, 0.0, length - 2 * r)
        fall = np.clip(tau - (length - r), 0.0, r)
        slope = np.where(r > 0, height / r, 0.0)
        d = slope * 0.5 * rise**2 + height * cruise + (height * fall - slope * 0.5 * fall**2)
        v = slope * rise - slope * fall
        a = np.where(
            (tau >= 0) & (tau < r), slope, np.where((tau >= length - r) & (tau < length), -slope, 0.0)
        )
    return d, v, a
