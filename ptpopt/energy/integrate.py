r"""Electrical energy drawn by the DC motors along a motion (paper eqs. 10-15).

For each joint ``j`` with drive ``(kr, eta, kt, kv, Ra, La)``:

.. math::

    i = \frac{\tau}{\eta\,k_r\,k_t}, \qquad
    v_a = R_a\,i + L_a\,\frac{di}{dt} + k_v\,k_r\,\dot q, \qquad
    E = \sum_j \int_0^T \max(v_a\,i,\ 0)\,dt

where ``tau`` is the joint-side torque from :meth:`Robot.inverse_dynamics`
(rotors included). Braking power (``v_a i < 0``) is dissipated in each
motor's own resistor, as in the paper.

Integration. The integrand is smooth between consecutive breakpoints of the
laws (where accelerations jump), except where a motor's power changes sign.
On each piece the power is sampled at ``nodes`` Gauss-Legendre nodes and
replaced by its interpolating polynomial; the integral of that polynomial's
positive part is computed exactly, with its sign changes located by a fine
grid and Newton steps. Where the power does not change sign this is plain
Gauss-Legendre quadrature. With the default of :data:`DEFAULT_NODES` nodes
per piece the energy is within 1e-6 relative of a very fine reference on the
paper's cases (``tests/test_energy.py``; ``scripts/bench.py`` prints the
error against the node count).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InvalidInputError
from .electrical import DriveArrays, armature_voltage, motor_current
from .model import PAPER_MODEL, EnergyBreakdown, EnergyModel, breakdown_from_arrays
from .quadrature import grid_peak, positive_part, quadrature, refined_peak

if TYPE_CHECKING:
    from ..laws import Trajectory
    from ..model.robot import Robot

DEFAULT_NODES = 8
"""Gauss-Legendre nodes per piece used by :func:`energy` and the optimiser."""

MAX_SWEEP = 2.0
"""Largest angle in [rad] a joint at its speed limit sweeps within one piece.

Long pieces are split uniformly: the gravity torques vary like the sine of
the joint angles, and 8 nodes per piece keep 1e-6 only over a limited sweep
(measured: 7e-6 over a 4.4 rad cruise, 5e-9 when it is halved)."""


StateFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def piecewise_energy(
    robot: Robot,
    edges: np.ndarray,
    state: StateFn,
    nodes: int = DEFAULT_NODES,
    peaks: bool | str = False,
    drives: DriveArrays | None = None,
    model: EnergyModel = PAPER_MODEL,
) -> dict[str, np.ndarray]:
    """Energy of a batch of motions, integrated piece by piece.

    The inner loop of the optimiser: one batched RNEA call for every node of
    every piece of every motion, and numpy around it.

    Args:
        robot: The robot.
        edges: Piece boundaries in [s], shape ``(K, P + 1)``, sorted along the
            last axis (zero-length pieces are allowed), for ``K`` motions.
        state: ``state(t) -> (q, v, a)``: for times of shape ``(K, P, m)``,
            arrays of shape ``(K, P, m, n_joints)``. Accelerations are only
            asked for inside pieces.
        nodes: Gauss-Legendre nodes per piece.
        peaks: Also return peak motor torque, current and voltage: ``True``
            for the maxima on the bracketing grid, ``"refined"`` to refine
            each piece's grid maximum 32-fold (what :func:`energy` does).
        drives: Precomputed :class:`DriveArrays` (optional).
        model: The :class:`EnergyModel` (default: the paper's).

    Returns:
        Arrays of shape ``(K, n_joints)`` in [J]: ``total``, ``copper``,
        ``electromechanical``, ``inductive``, ``braking`` (per motor); with
        ``peaks`` also ``peak_torque`` [N m], ``peak_current`` [A],
        ``peak_voltage`` [V]; and ``drawn`` of shape ``(K,)``: the energy
        drawn from the supply under ``model``.
    """
    Q = quadrature(nodes)
    drv = drives or DriveArrays.of(robot)
    K, P1 = edges.shape
    P = P1 - 1
    nj = robot.n_joints
    lo, hi = edges[:, :-1], edges[:, 1:]
    half = 0.5 * (hi - lo)  # (K, P)
    t = (lo + hi)[..., None] * 0.5 + half[..., None] * Q.x  # (K, P, m)
    q, v, a = state(t)
    S = K * P * nodes
    tau = robot.rnea_columns(q.reshape(S, nj).T, v.reshape(S, nj).T, a.reshape(S, nj).T)  # (nj, S)
    # work in (K, P, nj, m): the quadrature axis last
    tau = np.ascontiguousarray(tau.T.reshape(K, P, nodes, nj).transpose(0, 1, 3, 2))
    vel = np.ascontiguousarray(v.transpose(0, 1, 3, 2))
    cur = motor_current(tau, vel, drv, model.gearbox)
    hw = half[..., None, None]  # (K, P, 1, 1)
    has_l = bool(np.any(drv.inductance > 0))
    didt = (cur @ Q.deriv) / np.where(half > 0, half, np.inf)[..., None, None] if has_l else None
    volt, emf = armature_voltage(cur, vel, drv, didt)
    power = volt * cur
    wq = Q.w * hw  # (K, P, 1, m)
    copper = ((cur * cur) @ Q.w * half[..., None]).sum(axis=1) * drv.resistance
    electromech = ((emf * cur) @ Q.w * half[..., None]).sum(axis=1)
    if has_l:
        inductive = np.sum(wq * drv.inductance[:, None] * didt * cur, axis=-1).sum(axis=1)
    else:
        inductive = np.zeros((K, nj))
    pos = positive_part(power, Q, hw[..., 0])  # (K, P, nj)
    total = pos.sum(axis=1)
    bus_power = power.sum(axis=2) if model.bus == "shared" else None
    jumps = None
    if has_l:
        jumps = _inductive_jumps(robot, edges, state, cur, Q, drv)  # (K, P + 1, nj)
        total = total + np.maximum(jumps, 0).sum(axis=1)
        inductive = inductive + jumps.sum(axis=1)
    net = copper + electromech + inductive  # ∫ P dt per motor
    if bus_power is None:
        drawn_pos, drawn_net = total.sum(axis=1), net.sum(axis=1)
    else:
        drawn_pos = positive_part(bus_power, Q, half).sum(axis=1)
        if jumps is not None:
            drawn_pos = drawn_pos + np.maximum(jumps.sum(axis=2), 0).sum(axis=1)
        drawn_net = net.sum(axis=1)
    out = {
        "total": total,
        "copper": copper,
        "electromechanical": electromech,
        "inductive": inductive,
        "braking": total - net,
        # storage returns a fraction r of what braking gives back
        "drawn": drawn_pos - model.recovery * (drawn_pos - drawn_net),
    }
    if peaks:
        peak = refined_peak if peaks == "refined" else grid_peak
        out["peak_current"] = peak(cur, Q)
        out["peak_torque"] = out["peak_current"] * drv.torque_constant
        out["peak_voltage"] = peak(volt, Q)
    return out


def subdivision(robot: Robot, duration: float) -> np.ndarray:
    """Uniform interior times that cap each piece's sweep at :data:`MAX_SWEEP`."""
    n = max(1, int(np.ceil(duration * float(np.max(robot.velocity_limit)) / MAX_SWEEP)))
    return np.linspace(0.0, duration, n + 1)[1:-1]


def energy(
    robot: Robot,
    trajectory: Trajectory,
    *,
    nodes: int = DEFAULT_NODES,
    model: EnergyModel = PAPER_MODEL,
) -> EnergyBreakdown:
    """Electrical energy drawn by each motor along ``trajectory``.

    Args:
        robot: The robot (its drives and dynamics).
        trajectory: One law per joint of ``robot``, in the same order.
        nodes: Gauss-Legendre nodes per piece between breakpoints.
        model: The :class:`EnergyModel` (default: the paper's).

    Returns:
        The :class:`EnergyBreakdown` (energies in [J]).

    Raises:
        InvalidInputError: The trajectory's joints are not the robot's.
    """
    if tuple(trajectory.joint_names) != tuple(robot.joint_names):
        raise InvalidInputError(
            f"trajectory joints {trajectory.joint_names} are not the robot's {robot.joint_names}"
        )
    edges = np.unique(
        np.concatenate([trajectory.breakpoints, subdivision(robot, trajectory.duration)])
    )
    if model.gearbox == "physical":
        # the current jumps where a joint's (piecewise-linear) speed changes sign
        _, vb, _ = trajectory.at_time(edges)
        v0, v1 = vb[:-1], vb[1:]
        cross = v0 * v1 < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            tz = edges[:-1, None] + np.where(cross, v0 / (v0 - v1), 0) * np.diff(edges)[:, None]
        edges = np.unique(np.concatenate([edges, tz[cross]]))
    edges = edges[None, :]

    def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return trajectory.at_time(t)

    res = piecewise_energy(robot, edges, state, nodes=nodes, peaks="refined", model=model)
    return breakdown_from_arrays(robot, {k: v[0] for k, v in res.items()}, model)


def _inductive_jumps(
    robot: Robot, edges: np.ndarray, state: StateFn, cur: np.ndarray, Q: Any, drv: DriveArrays
) -> np.ndarray:
    """Energy ``1/2 La (i+^2 - i-^2)`` of the current jumps at the breakpoints, ``(K, P+1, nj)``.

    At rest before the start and after the goal the current holds gravity.
    """
    K, nj = edges.shape[0], robot.n_joints
    ends = cur @ Q.to_grid[:, [0, -1]]  # (K, P, nj, 2): start, end of each piece
    q0, _, _ = state(edges[:, :1, None])
    q1, _, _ = state(edges[:, -1:, None])
    rest0 = (
        robot.rnea_columns(
            q0.reshape(K, nj).T, 0 * q0.reshape(K, nj).T, 0 * q0.reshape(K, nj).T
        ).T
        * drv.current_per_torque
    )
    rest1 = (
        robot.rnea_columns(
            q1.reshape(K, nj).T, 0 * q1.reshape(K, nj).T, 0 * q1.reshape(K, nj).T
        ).T
        * drv.current_per_torque
    )
    before = np.concatenate([rest0[:, None, :], ends[:, :, :, 1]], axis=1)
    after = np.concatenate([ends[:, :, :, 0], rest1[:, None, :]], axis=1)
    return 0.5 * drv.inductance * (after**2 - before**2)
