r"""The DC motor's electrical model: current, armature voltage and power (paper eqs. 10-12).

.. math::

    i = \frac{\tau + \tau_f(\dot q)}{\eta\,k_r\,k_t}, \qquad
    \tau_f = b\,\dot q + c\,\mathrm{sign}(\dot q) + \tau_\sigma(\dot q), \qquad
    v_a = R_a\,i + L_a\,\frac{di}{dt} + k_v\,k_r\,\dot q, \qquad
    P = v_a\,i

``tau_f`` is the joint friction the motor also supplies (joint side, from
the drives' ``viscous_friction`` ``b``, ``coulomb_friction`` ``c``, and
Gaz et al.'s smooth ``tau_sigma = phi1 / (1 + exp(-phi2 (qdot + phi3))) -
phi1 / (1 + exp(-phi2 phi3))``); ``sign(0) = 0``: no friction at rest. All
three are 0 without friction data, and the model is the paper's.

This is the one place where ptpopt turns joint torques and speeds into motor
current, voltage and power; :mod:`ptpopt.energy`, :mod:`ptpopt.bound` and
:mod:`ptpopt.outputs.plots` call it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property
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
    viscous: np.ndarray | None = None  # b [N m s/rad], joint side; None: no joint has friction
    coulomb: np.ndarray | None = None  # c [N m], joint side
    sigmoid: np.ndarray | None = None  # (3, n_joints): phi1 [N m], phi2 [s/rad], phi3 [rad/s]

    @classmethod
    def of(cls, robot: Robot) -> DriveArrays:
        """Collect the drive constants of ``robot``."""
        ds = [robot.drives[n] for n in robot.joint_names]
        friction: tuple[np.ndarray | None, ...] = (None, None, None)
        if any(d.has_friction for d in ds):
            friction = (
                np.array([d.viscous_friction for d in ds]),
                np.array([d.coulomb_friction for d in ds]),
                np.array([[d.sigmoid_friction, d.sigmoid_slope, d.sigmoid_offset] for d in ds]).T
                if any(d.sigmoid_friction for d in ds)
                else None,
            )
        return cls(
            np.array([1.0 / (d.efficiency * d.gear_ratio * d.torque_constant) for d in ds]),
            np.array([d.resistance for d in ds]),
            np.array([d.inductance for d in ds]),
            np.array([d.kv * d.gear_ratio for d in ds]),
            np.array([d.torque_constant for d in ds]),
            np.array([d.gear_ratio * d.torque_constant for d in ds]),
            *friction,
        )

    @property
    def has_friction(self) -> bool:
        """Whether some joint has friction (else the paper's frictionless model)."""
        return self.viscous is not None

    def without_friction(self) -> DriveArrays:
        """The same drives with no friction (the paper's model)."""
        return dataclasses.replace(self, viscous=None, coulomb=None, sigmoid=None)

    @cached_property
    def has_coulomb(self) -> bool:
        """Whether some joint has Coulomb friction (its torque jumps where ``qdot`` = 0)."""
        return self.coulomb is not None and bool(np.any(self.coulomb > 0))

    @cached_property
    def has_inductance(self) -> bool:
        """Whether some drive has an armature inductance (its current lags the voltage)."""
        return bool(np.any(self.inductance > 0))


def _col(x: np.ndarray, axis: int) -> np.ndarray:
    """Per-joint constants ``(n_joints,)`` shaped to broadcast with joints on ``axis``."""
    return x if axis == -1 else x[:, None]


def friction_torque(v: np.ndarray, drv: DriveArrays, axis: int = -2) -> np.ndarray:
    """Joint friction torque ``tau_f(qdot)`` in [N m] that the motor supplies.

    Args:
        v: Joint speeds in [rad/s], joints on ``axis`` (``-2``: the quadrature
            arrays ``(..., n_joints, m)``; ``-1``: ``(..., n_joints)``).
        drv: The drive constants.
        axis: Where the joints are: ``-2`` or ``-1``.

    Returns:
        Same shape as ``v``; zeros without friction data.
    """
    if drv.viscous is None or drv.coulomb is None:
        return np.zeros_like(v)
    tf = _col(drv.viscous, axis) * v + _col(drv.coulomb, axis) * np.sign(v)
    if drv.sigmoid is not None:
        p1, p2, p3 = (_col(x, axis) for x in drv.sigmoid)
        tf = tf + p1 * (_sigmoid(p2 * (v + p3)) - _sigmoid(p2 * p3))
    return tf


def friction_slope(v: np.ndarray, drv: DriveArrays, axis: int = -2) -> np.ndarray:
    """``d tau_f / d qdot`` in [N m s/rad] away from ``qdot = 0`` (Coulomb's step excluded)."""
    if drv.viscous is None:
        return np.zeros_like(v)
    d = np.broadcast_to(_col(drv.viscous, axis), v.shape).astype(float)
    if drv.sigmoid is not None:
        p1, p2, p3 = (_col(x, axis) for x in drv.sigmoid)
        sg = _sigmoid(p2 * (v + p3))
        d = d + p1 * p2 * sg * (1.0 - sg)
    return d


def friction_torque_and_slope(
    v: np.ndarray, drv: DriveArrays, axis: int = -2
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`friction_torque` and :func:`friction_slope` together, one sigmoid for both.

    The same operations as the two, so the same numbers to the bit
    (``tests/energy/test_energy_gradient.py``).
    """
    if drv.viscous is None or drv.coulomb is None:
        return np.zeros_like(v), friction_slope(v, drv, axis)
    visc = _col(drv.viscous, axis)
    tf = visc * v + _col(drv.coulomb, axis) * np.sign(v)
    d = np.broadcast_to(visc, v.shape).astype(float)
    if drv.sigmoid is not None:
        p1, p2, p3 = (_col(x, axis) for x in drv.sigmoid)
        sg = _sigmoid(p2 * (v + p3))
        tf = tf + p1 * (sg - _sigmoid(p2 * p3))
        d = d + p1 * p2 * sg * (1.0 - sg)
    return tf, d


def _sigmoid(x: np.ndarray) -> np.ndarray:
    """The logistic function, without overflow warnings."""
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def current_per_torque(
    tau: np.ndarray, v: np.ndarray, drv: DriveArrays, gearbox: str = "paper"
) -> np.ndarray:
    """Armature current per joint-side torque [A/(N m)] at each point (joints on axis ``-2``).

    ``tau`` is the whole torque the motor supplies (rigid body and
    friction): with ``gearbox="physical"`` its sign against ``v`` chooses
    between ``1/(eta kr kt)`` and ``eta/(kr kt)``.
    """
    if gearbox == "physical":
        eff = 1.0 / (drv.current_per_torque * drv.gear_ratio_kt)  # eta
        return np.where(
            tau * v >= 0, drv.current_per_torque[:, None], (eff / drv.gear_ratio_kt)[:, None]
        )
    return np.broadcast_to(drv.current_per_torque[:, None], np.shape(tau))


def motor_current(
    tau: np.ndarray, v: np.ndarray, drv: DriveArrays, gearbox: str = "paper"
) -> np.ndarray:
    """Armature current in [A] from joint torque ``tau`` and speed ``v``.

    Joints are on axis ``-2`` (the quadrature arrays ``(..., n_joints, m)``);
    for joints on the last axis see :func:`motor_power_columns`.

    The motor supplies ``tau`` and the joint's friction
    (:func:`friction_torque`, zero without friction data).

    Args:
        tau: Rigid-body joint-side torques in [N m] (the RNEA's, rotors
            included), joints on axis ``-2``.
        v: Joint speeds in [rad/s], same shape.
        drv: The drive constants.
        gearbox: ``"paper"`` (``tau / (eta kr)`` always) or ``"physical"``
            (multiply by ``eta`` when the load drives the motor back).
    """
    if drv.has_friction:
        tau = tau + friction_torque(v, drv)
    if gearbox == "physical":
        return tau * current_per_torque(tau, v, drv, gearbox)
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
