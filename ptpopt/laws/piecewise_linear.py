r"""Zero-displacement law with a piecewise-linear velocity.

The velocity is linear between the knots ``0 = tau_0 < tau_1 < ... <
tau_K < tau_{K+1} = T``, zero at both ends, and takes the values ``w_j`` at
the interior knots. Its displacement is

.. math::

    \int_0^T v\,dt = \sum_{j=1}^{K} w_j \frac{\tau_{j+1} - \tau_{j-1}}{2}
    = c^\top w

so zero displacement is the single linear equality ``c^T w = 0``
(:func:`displacement_weights`; :func:`zero_displacement_basis` spans its
null space). Acceleration is constant between knots.

Everything here is linear in ``w``: :func:`piecewise_linear_basis` returns
the matrices that map knot velocities to ``(d, v, a)`` at any times, so many
parameter sets are evaluated at once with one matrix product
(:func:`piecewise_linear`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..exceptions import InvalidInputError

DISPLACEMENT_RTOL = 1e-9
"""Largest ``|c^T w|`` accepted, relative to ``T max|w|`` (rounding only)."""


def _augmented(duration: float, knots: np.ndarray) -> np.ndarray:
    return np.concatenate([[0.0], knots, [duration]])


def check_knots(duration: float, knots: np.ndarray) -> np.ndarray:
    """Validate interior knot times; returns them as a float array.

    Args:
        duration: ``T`` in [s].
        knots: Interior knot times in [s], strictly increasing in ``(0, T)``.

    Raises:
        InvalidInputError: Not finite, not increasing, or outside ``(0, T)``.
    """
    if not (math.isfinite(duration) and duration > 0):
        raise InvalidInputError(f"duration must be finite and > 0, got {duration}")
    k = np.asarray(knots, dtype=float).ravel()
    if k.size == 0:
        raise InvalidInputError("a piecewise-linear law needs at least one interior knot")
    if not np.all(np.isfinite(k)):
        raise InvalidInputError("knot times must be finite")
    tau = _augmented(duration, k)
    if np.any(np.diff(tau) <= 0):
        raise InvalidInputError(
            f"interior knots must be strictly increasing in (0, T) = (0, {duration:g})"
        )
    return k


def displacement_weights(duration: float, knots: np.ndarray) -> np.ndarray:
    """Vector ``c`` [s] with displacement ``= c @ w`` for knot velocities ``w``."""
    tau = _augmented(duration, np.asarray(knots, dtype=float))
    return 0.5 * (tau[2:] - tau[:-2])


def zero_displacement_basis(duration: float, knots: np.ndarray) -> np.ndarray:
    """Orthonormal basis ``N`` (shape ``(K, K - 1)``) of ``{w : c^T w = 0}``.

    Knot velocities ``w = N z`` have zero displacement for every ``z``.
    """
    c = displacement_weights(duration, knots)
    # Householder reflection mapping c to a multiple of e_0: its other
    # columns are an orthonormal basis of the orthogonal complement of c.
    u = c / np.linalg.norm(c)
    u[0] += 1.0 if u[0] >= 0 else -1.0
    H = np.eye(c.size) - np.outer(u, u) / (u @ u) * 2.0
    return H[:, 1:]


def piecewise_linear_basis(
    t: np.ndarray | float, duration: float, knots: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Matrices mapping knot velocities to displacement, velocity, acceleration.

    Args:
        t: Times in [s], any shape (clipped to ``[0, T]``).
        duration: ``T`` in [s].
        knots: Interior knot times in [s], shape ``(K,)``.

    Returns:
        ``(Bd, Bv, Ba)``, each of shape ``t.shape + (K,)``, such that for
        knot velocities ``w`` [rad/s] the law's displacement [rad],
        velocity [rad/s] and acceleration [rad/s^2] at ``t`` are
        ``Bd @ w``, ``Bv @ w`` and ``Ba @ w``. At a knot the acceleration
        of the following piece is returned (0 at ``T``). On the last piece
        the displacement is integrated backwards from ``T``, so that it is
        exactly 0 at ``T`` whenever ``c^T w = 0``.
    """
    knots = np.asarray(knots, dtype=float)
    K = knots.size
    tau = _augmented(duration, knots)
    h = np.diff(tau)  # (K + 1,)
    t = np.clip(np.asarray(t, dtype=float), 0.0, duration)
    i = np.clip(np.searchsorted(tau, t, side="right") - 1, 0, K)  # piece index
    s = t - tau[i]
    hi = h[i]
    x = s / hi  # in [0, 1]
    # augmented columns 0..K+1 (end knots carry zero velocity), sliced at the end
    eye = np.eye(K + 2)
    left, right = eye[i], eye[i + 1]
    Bv = (1.0 - x)[..., None] * left + x[..., None] * right
    Ba = ((right - left) / hi[..., None]) * (t < duration)[..., None]
    # forward: D_i + w_i s + (w_{i+1} - w_i) s^2 / (2 h)
    area = 0.5 * h[:, None] * (eye[:-1] + eye[1:])  # piece areas, (K + 1, K + 2)
    D = np.concatenate([np.zeros((1, K + 2)), np.cumsum(area, axis=0)])[: K + 1]
    fwd = D[i] + (s - 0.5 * s * x)[..., None] * left + (0.5 * s * x)[..., None] * right
    # backward on the last piece: -(T - t)^2 w_K / (2 h_K)
    r = duration - t
    bwd = -(0.5 * r * r / h[K])[..., None] * eye[K]
    Bd = np.where((i == K)[..., None], bwd, fwd)
    return Bd[..., 1:-1], Bv[..., 1:-1], Ba[..., 1:-1]


def piecewise_linear(
    t: np.ndarray | float, duration: float, knots: np.ndarray, velocities: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised evaluation of many piecewise-linear laws on one knot grid.

    Args:
        t: Times in [s], shape ``S`` (any).
        duration: ``T`` in [s].
        knots: Interior knot times in [s], shape ``(K,)``.
        velocities: Knot velocities in [rad/s], shape ``B + (K,)`` for any
            batch shape ``B``.

    Returns:
        ``(d, v, a)`` of shape ``B + S`` in [rad], [rad/s], [rad/s^2].
    """
    Bd, Bv, Ba = piecewise_linear_basis(t, duration, knots)
    W = np.asarray(velocities, dtype=float)
    d, v, a = (np.tensordot(W, M, axes=([-1], [-1])) for M in (Bd, Bv, Ba))  # B + S
    return d, v, a


@dataclass(frozen=True)
class PiecewiseLinearLaw:
    r"""A zero-displacement law whose velocity is piecewise linear in time.

    Attributes:
        duration: ``T`` in [s].
        knots: Interior knot times in [s], strictly increasing in
            ``(0, T)``, shape ``(K,)``, read-only.
        velocities: Velocity at each interior knot in [rad/s], shape
            ``(K,)``, read-only; the velocity is 0 at ``t = 0`` and ``T``.

    Raises:
        InvalidInputError: Bad knots, non-finite or mis-shaped velocities,
            or a displacement that is not zero (beyond rounding,
            :data:`DISPLACEMENT_RTOL`). Use :meth:`from_values` to project
            arbitrary knot velocities onto the zero-displacement subspace.
    """

    duration: float
    knots: np.ndarray
    velocities: np.ndarray

    def __post_init__(self) -> None:
        """Validate and freeze the arrays."""
        T = float(self.duration)
        k = check_knots(T, self.knots).copy()
        w = np.array(self.velocities, dtype=float).ravel()
        if w.shape != k.shape:
            raise InvalidInputError(
                f"one velocity per interior knot is needed: {w.size} velocities, {k.size} knots"
            )
        if not np.all(np.isfinite(w)):
            raise InvalidInputError("knot velocities must be finite")
        disp = float(displacement_weights(T, k) @ w)
        if abs(disp) > DISPLACEMENT_RTOL * T * max(float(np.abs(w).max()), 1e-300):
            raise InvalidInputError(f"displacement must be zero, got {disp:.3g} rad")
        k.setflags(write=False)
        w.setflags(write=False)
        object.__setattr__(self, "duration", T)
        object.__setattr__(self, "knots", k)
        object.__setattr__(self, "velocities", w)

    @classmethod
    def from_values(
        cls, duration: float, knots: np.ndarray, velocities: np.ndarray
    ) -> PiecewiseLinearLaw:
        """The law with the knot velocities closest to ``velocities`` (least squares).

        The component along the displacement weights ``c`` is removed, so
        the result has zero displacement.
        """
        k = check_knots(float(duration), knots)
        c = displacement_weights(float(duration), k)
        w = np.asarray(velocities, dtype=float).ravel()
        if w.shape != k.shape:
            raise InvalidInputError(
                f"one velocity per interior knot is needed: {w.size} velocities, {k.size} knots"
            )
        return cls(float(duration), k, w - c * (c @ w) / (c @ c))

    @property
    def breakpoints(self) -> np.ndarray:
        """``0``, the interior knots and ``T``, in [s]."""
        return _augmented(self.duration, self.knots)

    @property
    def peak_velocity(self) -> float:
        """``max_t |v(t)|`` of the added law alone, in [rad/s]."""
        return float(np.abs(self.velocities).max())

    def at_time(self, t: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Displacement [rad], velocity [rad/s], acceleration [rad/s^2] at ``t`` [s]."""
        return piecewise_linear(t, self.duration, self.knots, self.velocities)
