r"""The DC motor's electrical model: current, armature voltage and power (paper eqs. 10-12).

.. math::

    i = \frac{\tau}{\eta\,k_r\,k_t}, \qquad
    v_a = R_a\,i + L_a\,\frac{di}{dt} + k_v\,k_r\,\dot q, \qquad
    P = v_a\,i

This is the one place where ptpopt turns joint torques and speeds into motor
current, voltage and power; :mod:`ptpopt.energy`, :mod:`ptpopt.bound` and
:mod:`ptpopt.outputs.plots` call it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from ..model.robot import Robot
    from .model import EnergyModel


@dataclass(frozen=True)
class DriveArrays:
    """Drive constants as arrays over joints (for vectorised evaluation)."""

    current_per_torque: np.ndarray  # 1 / (eta kr kt)  [A / (N m)]
    resistance: np.ndarray  # Ra [ohm]
    inductance: np.ndarray  # La [H]
    emf_per_speed: np.ndarray  # kv kr [V s/rad] (joint side)
    torque_constant: np.ndarray  # kt [N m/A]
    gear_ratio_kt: np.ndarray  # kr kt [N m/A] (joint side per ampere, lossless)

    @classmethod
    def of(cls, robot: Robot) -> DriveArrays:
        """Collect the drive constants of ``robot``."""
        ds = [robot.drives[n] for n in robot.joint_names]
        return cls(
            np.array([1.0 / (d.efficiency * d.gear_ratio * d.torque_constant) for d in ds]),
            np.array([d.resistance for d in ds]),
            np.array([d.inductance for d in ds]),
            np.array([d.kv * d.gear_ratio for d in ds]),
            np.array([d.torque_constant for d in ds]),
            np.array([d.gear_ratio * d.torque_constant for d in ds]),
        )


def motor_current(
    tau: np.ndarray, v: np.ndarray, drv: DriveArrays, gearbox: str = "paper"
) -> np.ndarray:
    """Armature current in [A] from joint torque ``tau`` and speed ``v``.

    Joints are on axis ``-2`` (the quadrature arrays ``(..., n_joints, m)``);
    for joints on the last axis see :func:`motor_power_columns`.

    Args:
        tau: Joint-side torques in [N m], joints on axis ``-2``.
        v: Joint speeds in [rad/s], same shape.
        drv: The drive constants.
        gearbox: ``"paper"`` (``tau / (eta kr)`` always) or ``"physical"``
            (multiply by ``eta`` when the load drives the motor back).
    """
    if gearbox == "physical":
        eff = 1.0 / (drv.current_per_torque * drv.gear_ratio_kt)  # eta
        per = np.where(
            tau * v >= 0, drv.current_per_torque[:, None], (eff / drv.gear_ratio_kt)[:, None]
        )
        return tau * per
    return tau * drv.current_per_torque[:, None]


def armature_voltage(
    cur: np.ndarray, v: np.ndarray, drv: DriveArrays, didt: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Armature voltage ``Ra i + La di/dt + kv kr qdot`` and the back-EMF, in [V].

    Joints on axis ``-2`` as in :func:`motor_current`; ``didt`` is omitted
    (``La di/dt = 0``) when no drive has an inductance.

    Returns:
        ``(volt, emf)``.
    """
    emf = v * drv.emf_per_speed[:, None]
    volt = drv.resistance[:, None] * cur + emf
    if didt is not None:
        volt = volt + drv.inductance[:, None] * didt
    return volt, emf


def motor_power_columns(
    tau: np.ndarray, v: np.ndarray, drv: DriveArrays, model: EnergyModel | None = None
) -> np.ndarray:
    """Electrical power ``v_a i`` in [W] for joints on the *last* axis, without ``La``.

    For callers that hold torques and speeds as ``(..., n_joints)`` arrays and
    a model without inductance (see :func:`require_resistive`).
    """
    gearbox = model.gearbox if model is not None else "paper"
    cur = motor_current(tau[..., None], v[..., None], drv, gearbox)[..., 0]
    volt, _ = armature_voltage(cur[..., None], v[..., None], drv)
    return volt[..., 0] * cur
