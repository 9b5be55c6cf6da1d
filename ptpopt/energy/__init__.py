"""Electrical energy drawn by the DC motors along a motion (paper eqs. 10-15).

* :mod:`.electrical`: the motor's electrical model (``i``, ``v_a``, ``P``)
  and the drive constants as arrays (:class:`DriveArrays`);
* :mod:`.quadrature`: Gauss-Legendre rules per piece and the exact integral
  of a positive part (grid-bracketed, or with every root found);
* :mod:`.model`: :class:`EnergyModel` (bus, recovery, gearbox) and the
  per-joint :class:`EnergyBreakdown`;
* :mod:`.integrate`: :func:`piecewise_energy` (the optimiser's batched inner
  loop, fixed nodes) and :func:`energy` (one trajectory, adaptive to an
  absolute tolerance).
"""

from .electrical import DriveArrays, armature_voltage, motor_current, motor_power_columns
from .integrate import (
    DEFAULT_NODES,
    DEFAULT_RTOL,
    MAX_DEPTH,
    MAX_SWEEP,
    StateFn,
    energy,
    piecewise_energy,
    subdivision,
)
from .model import (
    BUSES,
    GEARBOXES,
    PAPER_MODEL,
    EnergyBreakdown,
    EnergyModel,
    JointEnergy,
    breakdown_from_arrays,
)
from .quadrature import GRID, NEWTON_STEPS, Quadrature, quadrature

__all__ = [
    "BUSES",
    "DEFAULT_NODES",
    "DEFAULT_RTOL",
    "MAX_DEPTH",
    "GEARBOXES",
    "GRID",
    "MAX_SWEEP",
    "NEWTON_STEPS",
    "PAPER_MODEL",
    "DriveArrays",
    "EnergyBreakdown",
    "EnergyModel",
    "JointEnergy",
    "Quadrature",
    "StateFn",
    "armature_voltage",
    "breakdown_from_arrays",
    "energy",
    "motor_current",
    "motor_power_columns",
    "piecewise_energy",
    "quadrature",
    "subdivision",
]
