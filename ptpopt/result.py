"""The optimiser's result (scipy-like field names)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .energy import EnergyBreakdown
from .motion_laws import Trajectory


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
        status: 0 optimised, 1 reference kept (no improvement possible),
            2 optimiser did not converge (best point found is returned).
        message: Human-readable explanation.
        x: Flat optimal parameters ``[alpha_1, h1_1, alpha_2, h1_2, ...]``
            ([s], [rad/s]) of the free joints.
        fun: ``energy_opt`` in [J].
        nit: Local-polish iterations.
        nfev: Energy evaluations (one per candidate motion).
        duration: Cycle time ``T`` in [s] (unchanged).
        accel_time: ``Ta`` of the reference laws in [s].
        joint_names: Joint names.
        bottleneck: Names of the bottleneck joints.
        free: Names of the joints that carry an added law.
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
            [m] (``None`` when not checked); negative means penetration.
        min_distance_opt: The same along the returned motion.
    """

    success: bool
    status: int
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
        lines.append(
            f"{self.message} ({self.nfev} energy evaluations, {self.wall_time * 1e3:.1f} ms)"
        )
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form of the whole result."""
        from . import __version__

        assert self.breakdown_ref is not None and self.breakdown_opt is not None
        return {
            "version": __version__,
            "success": self.success,
            "status": self.status,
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
            "min_distance_ref": self.min_distance_ref,
            "min_distance_opt": self.min_distance_opt,
            "nit": self.nit,
            "nfev": self.nfev,
            "wall_time": self.wall_time,
            "options": self.options,
        }
