r"""The drawn energy's derivatives with respect to the torques and speeds at the nodes.

:func:`~ptpopt.energy.piecewise_energy` turns the joint torques ``tau`` and
speeds ``qdot`` at the Gauss-Legendre nodes of every piece into the drawn
energy ``E``. :func:`node_sensitivities` computes the same ``E`` and its
exact partial derivatives ``dE/dtau`` and ``dE/dqdot`` at those nodes, so a
search whose motions depend smoothly on parameters ``theta`` gets
``dE/dtheta = sum (dE/dtau dtau/dtheta + dE/dqdot dqdot/dtheta)`` from one
motion and the torque's Jacobian, instead of one motion per parameter.

Per motor, ``i = c tau`` (``c = 1/(eta kr kt)``; with
``gearbox="physical"``, ``eta/(kr kt)`` where the load drives the motor:
the node's own factor, as :func:`~ptpopt.energy.motor_current`) and
``P = (Ra i + kv kr qdot) i``, so ``dP/dtau = (2 Ra i + kv kr qdot) c`` and
``dP/dqdot = kv kr i``; with joint friction ``i = c (tau + tau_f(qdot))``
and ``dP/dqdot`` gains ``dP/dtau tau_f'(qdot)`` (the Coulomb step at
``qdot = 0`` is a wall between cells, like the power's sign changes). The
positive part's derivative with respect to the node values is
:func:`~ptpopt.energy.quadrature.positive_part_weights`; the net energy's
is the plain Gauss-Legendre weight. Resistive drives only
(``La = 0``): the inductive terms and current jumps are not differentiated.
"""

from __future__ import annotations

import numpy as np

from . import fused
from .electrical import (
    DriveArrays,
    armature_voltage,
    current_per_torque,
    friction_torque_and_slope,
)
from .model import EnergyModel
from .quadrature import Quadrature, positive_part_weights


def differentiable(drv: DriveArrays) -> bool:
    """Whether :func:`node_sensitivities` applies (no drive has an inductance)."""
    return not bool(np.any(drv.inductance > 0))


def node_sensitivities(
    tau: np.ndarray,
    vel: np.ndarray,
    half: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
    per_piece: bool = False,
) -> tuple[np.ndarray, ...]:
    """Drawn energy of ``K`` motions and its derivatives at the nodes.

    Args:
        tau: Joint torques [N m] at the nodes, shape ``(K, P, n_joints, m)``.
        vel: Joint speeds [rad/s], same shape.
        half: Half-lengths [s] of the ``P`` pieces, shape ``(K, P)``.
        Q: The quadrature (``m`` nodes).
        drv: Drive constants (resistive: see :func:`differentiable`).
        model: The energy model.

        per_piece: Also return each piece's share of ``E``, ``(K, P)`` [J]
            (the rule is homogeneous in ``half``: the share over ``half`` is
            ``dE/dhalf``).

    Returns:
        ``(E, dE_dtau, dE_dvel)``: the drawn energy [J], shape ``(K,)``, as
        :func:`~ptpopt.energy.piecewise_energy` computes it, and its partial
        derivatives [J/(N m)] and [J s/rad], shape of ``tau``; with
        ``per_piece``, the pieces' shares as a fourth.
    """
    # the friction torque and its slope once (one sigmoid), then motor_current's current:
    # its ``(tau + tau_f) * per``, the same operations
    tf, slope = friction_torque_and_slope(vel, drv) if drv.has_friction else (None, None)
    total = tau + tf if drv.has_friction else tau
    # the current per torque at each node (the physical gearbox's depends on the power's sign)
    per = current_per_torque(total, vel, drv, model.gearbox)
    cur = total * per
    volt, emf = armature_voltage(cur, vel, drv)
    power = volt * cur
    dp_dtau = (drv.resistance[:, None] * cur + volt) * per
    dp_dvel = drv.emf_per_speed[:, None] * cur
    if drv.has_friction:  # the motor also supplies tau_f(qdot); Coulomb's step is a cell wall
        dp_dvel = dp_dvel + dp_dtau * slope
    # the compiled twin where the compiled loops run (numpy's to rounding, 3-10x as fast)
    weigh = fused.positive_part_weights if fused.enabled(tau.shape[2]) else positive_part_weights
    if model.bus == "shared":
        vals, w = weigh(power.sum(axis=2), Q, half)  # (K, P), (K, P, m)
        pos, w_pos = vals.sum(axis=1), w[:, :, None, :]
    else:
        vals, w_pos = weigh(power, Q, half[..., None])  # (K, P, nj[, m])
        pos = vals.sum(axis=(1, 2))
    w_net = Q.w * half[..., None, None]  # (K, P, 1, m)
    net = (power * w_net).sum(axis=(1, 2, 3))
    r = model.recovery
    weights = (1.0 - r) * w_pos + r * w_net
    out = (pos - r * (pos - net), weights * dp_dtau, weights * dp_dvel)
    if per_piece:  # each value is its nodes' values times their weights
        return (*out, np.einsum("kpjm,kpjm->kp", np.broadcast_to(weights, power.shape), power))
    return out
