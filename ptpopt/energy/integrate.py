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
replaced by its interpolating polynomial, whose positive part is integrated
exactly. Where the power does not change sign this is plain Gauss-Legendre
quadrature.

* :func:`piecewise_energy` (the optimiser's batched inner loop) uses this
  fixed rule, sign changes bracketed on a grid: fast, no error control.
* :func:`energy` (every energy a result reports) is adaptive: all roots of
  each interpolant are found (colleague-matrix eigenvalues), each piece is
  compared with its two halves and halved again where they disagree by more
  than its share of an absolute tolerance ``atol`` [J]; without one,
  :data:`DEFAULT_RTOL` times the motion's own ``sum_j ∫ |P_j| dt``. A caller
  comparing motions passes one ``atol`` for all (relative to the reference's
  energy), so that a near-zero optimum is as accurate in joules as the
  reference (a 2.5e-5 J optimum was once off by 1.3e-6 J: positive
  power inside one grid cell of the fixed rule). The error against
  an independent dense integration is tested on random moves
  (``tests/energy/test_energy_adaptive.py``).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.polynomial import legendre as L

from .._threads import single_threaded_blas
from ..exceptions import InvalidInputError
from . import fused
from .electrical import (
    DriveArrays,
    armature_voltage,
    current_per_torque,
    friction_torque,
    motor_current,
)
from .model import PAPER_MODEL, EnergyBreakdown, EnergyModel, breakdown_from_arrays
from .quadrature import (
    Quadrature,
    grid_peak,
    node_peak,
    positive_part,
    positive_part_exact,
    quadrature,
    refined_peak,
)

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


DEFAULT_RTOL = 1e-9
"""Default tolerance of :func:`energy` relative to the motion's ``sum_j ∫ |P_j| dt``.

``∫ |P|`` can exceed the drawn energy many times over (a motion that mostly
brakes: 44 times on a near-zero optimum of the contract run), so the default is kept
well below the 1e-6 of ``E_ref`` that the optimiser's results promise."""

MAX_DEPTH = 24
"""Most times :func:`energy` halves a piece of the laws (then it stops, estimate reported)."""

ROUNDOFF = 1e-13
"""A piece whose estimate is below this times its own ``∫ |P|`` is accepted (rounding)."""


StateFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def piecewise_energy(
    robot: Robot,
    edges: np.ndarray,
    state: StateFn,
    nodes: int = DEFAULT_NODES,
    peaks: bool | str = False,
    drives: DriveArrays | None = None,
    model: EnergyModel = PAPER_MODEL,
    compiled_rnea: bool = False,
) -> dict[str, np.ndarray]:
    """Energy of a batch of motions, integrated piece by piece with a fixed rule.

    The inner loop of the optimiser: one batched RNEA call for every node of
    every piece of every motion, and numpy around it. No error control: sign
    changes of the power are bracketed on a grid of :data:`GRID` points per
    piece (a positive bump inside one grid cell is missed); :func:`energy`
    is the adaptive, error-controlled evaluation.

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
            each piece's grid maximum 32-fold (what :func:`energy` does),
            ``"nodes"`` for the maxima at the nodes and piece ends only (the
            search's penalty, which keeps a margin for what lies between).
        drives: Precomputed :class:`DriveArrays` (optional).
        model: The :class:`EnergyModel` (default: the paper's).
        compiled_rnea: The torques by :meth:`Robot.torques` (the search's
            candidates: compiled where it applies, Pinocchio's to rounding)
            instead of Pinocchio's RNEA (what ptpopt reports).

    Returns:
        Arrays of shape ``(K, n_joints)`` in [J]: ``total``, ``copper``,
        ``electromechanical``, ``friction`` (its share spent against joint
        friction), ``inductive``, ``braking`` (per motor); with
        ``peaks`` also ``peak_torque`` [N m], ``peak_current`` [A],
        ``peak_voltage`` [V]; and ``drawn`` of shape ``(K,)``: the energy
        drawn from the supply under ``model``.
    """
    Q = quadrature(nodes)
    drv = drives or DriveArrays.of(robot)
    pc = _pieces(
        robot, edges[:, :-1], edges[:, 1:], state, Q, drv, model, positive_part, compiled_rnea
    )
    jumps = None
    if pc["has_l"]:
        jumps = _inductive_jumps(robot, edges, state, pc["cur"], Q, drv)  # (K, P + 1, nj)
    return _finish(pc, jumps, robot.n_joints, model, peaks, Q, drv)


def piecewise_energy_at_nodes(
    robot: Robot,
    half: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    nodes: int,
    peaks: bool | str,
    drives: DriveArrays,
    model: EnergyModel,
    compiled_rnea: bool = False,
) -> dict[str, np.ndarray]:
    """:func:`piecewise_energy` of motions whose states at the nodes are known already.

    ``half``: the pieces' half lengths [s] ``(K, P)``; ``q``, ``v``, ``a``: the
    states at ``nodes`` Gauss-Legendre nodes of each piece, ``(K, P, nodes,
    n_joints)`` (what ``state`` returns there). The same numbers as
    :func:`piecewise_energy`, to the bit. Not for drives with an inductance
    (their current's jumps at the piece ends need the state function).
    """
    if drives.has_inductance:
        raise ValueError("piecewise_energy_at_nodes: drives with an inductance need the states")
    Q = quadrature(nodes)
    pc = _pieces_at(robot, half, q, v, a, Q, drives, model, positive_part, compiled_rnea)
    return _finish(pc, None, robot.n_joints, model, peaks, Q, drives)


def _finish(
    pc: dict[str, Any],
    jumps: np.ndarray | None,
    nj: int,
    model: EnergyModel,
    peaks: bool | str,
    Q: Quadrature,
    drv: DriveArrays,
) -> dict[str, np.ndarray]:
    """:func:`piecewise_energy`'s arrays from :func:`_pieces`' integrals."""
    return _assemble(
        _sums(pc, nj),
        jumps,
        model,
        peaks and {"refined": refined_peak, "nodes": node_peak}.get(str(peaks), grid_peak),
        pc["cur"],
        pc["volt"],
        Q,
        drv,
        pc.get("node_peaks") if peaks == "nodes" else None,
    )


_SUMMED = ("pos", "copper", "electromechanical", "friction", "inductive", "bus")
"""Per-piece integrals that :func:`_assemble` sums over pieces."""


def _sums(pc: dict[str, Any], nj: int) -> dict[str, np.ndarray]:
    """:data:`_SUMMED`'s integrals of :func:`_pieces` summed over the pieces.

    The ``(K, P, nj)`` ones in one compiled call where the compiled loops run
    and every array is C-contiguous (:func:`fused.sum_over_pieces`, numpy's sums
    to the bit; numpy sums another layout pairwise), else numpy's; ``None`` (the
    compiled integrand's zero friction and inductive terms) as zeros without
    adding them; the shared bus's ``(K, P)`` by numpy.
    """
    keys = [k for k in _SUMMED[:-1] if pc.get(k) is not None]
    contiguous = all(pc[k].flags.c_contiguous for k in keys)
    if nj >= 2 and contiguous and fused.enabled(nj):
        sums = dict(zip(keys, fused.sum_over_pieces([pc[k] for k in keys]), strict=True))
    else:
        sums = {k: pc[k].sum(axis=1) for k in keys}
    for k in ("friction", "inductive"):  # None: zero on every piece, so their sums are zeros
        if k not in sums:
            sums[k] = np.zeros(pc["pos"].shape[::2])
    if pc.get("bus") is not None:
        sums["bus"] = pc["bus"].sum(axis=1)
    return sums


def _pieces(
    robot: Robot,
    lo: np.ndarray,
    hi: np.ndarray,
    state: StateFn,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
    positive: Callable[..., np.ndarray],
    compiled_rnea: bool = False,
) -> dict[str, Any]:
    """Per-piece integrals of ``K`` motions on pieces ``[lo, hi]`` of shape ``(K, P)``.

    ``compiled_rnea``: torques by :meth:`Robot.torques` (see :func:`piecewise_energy`).

    Returns ``pos``, ``copper``, ``electromechanical``, ``friction``, ``inductive`` of
    shape ``(K, P, nj)`` (each motor's ``∫ max(P, 0)`` and the parts of ``∫ P``; from
    the compiled integrand ``inductive``, and ``friction`` without friction, are
    ``None``: zero),
    ``bus`` ``(K, P)`` (``∫ max(sum_j P_j, 0)``, shared bus only, else
    ``None``), the node values ``cur``, ``volt`` ``(K, P, nj, m)`` (and
    ``power`` on the numpy path), ``has_l`` (some drive has an inductance),
    and, from the compiled integrand, ``node_peaks`` (see :func:`_assemble`).
    """
    half = 0.5 * (hi - lo)  # (K, P)
    t = (lo + hi)[..., None] * 0.5 + half[..., None] * Q.x  # (K, P, m)
    q, v, a = state(t)
    return _pieces_at(robot, half, q, v, a, Q, drv, model, positive, compiled_rnea)


def _pieces_at(
    robot: Robot,
    half: np.ndarray,
    q: np.ndarray,
    v: np.ndarray,
    a: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
    positive: Callable[..., np.ndarray],
    compiled_rnea: bool = False,
) -> dict[str, Any]:
    """:func:`_pieces` from the states at the nodes, ``(K, P, m, nj)`` each."""
    nodes = len(Q.x)
    K, P = half.shape
    nj = robot.n_joints
    S = K * P * nodes
    if compiled_rnea:
        tau4 = robot.torques(q.reshape(S, nj), v.reshape(S, nj), a.reshape(S, nj))
    else:
        tau4 = robot.rnea_columns(q.reshape(S, nj).T, v.reshape(S, nj).T, a.reshape(S, nj).T).T
    tau4 = tau4.reshape(K, P, nodes, nj)  # (K, P, m, nj), as the states
    has_l = drv.has_inductance
    tau_j = vel_j = None  # the same in (K, P, nj, m): the quadrature axis last
    if positive is positive_part and not has_l and fused.enabled(nj):
        out = fused.node_integrals(tau4, v, half, Q, drv, model)  # compiled (fused.py)
        out["inductive"] = None  # zero: piecewise_energy's sums are zeros without adding them
    else:
        tau_j, vel_j = _joints_first(tau4), _joints_first(v)
        out = _node_integrals(tau_j, vel_j, half, Q, drv, model, positive, has_l)
    if drv.has_coulomb and not has_l and positive is positive_part:
        if tau_j is None or vel_j is None:
            tau_j, vel_j = _joints_first(tau4), _joints_first(v)
        _split_coulomb_steps(out, tau_j, vel_j, half, Q, drv, model)
    return {**out, "has_l": has_l}


def _joints_first(x: np.ndarray) -> np.ndarray:
    """``(K, P, m, nj)`` node arrays as ``(K, P, nj, m)``, contiguous."""
    return np.ascontiguousarray(x.transpose(0, 1, 3, 2))


def _node_integrals(
    tau: np.ndarray,
    vel: np.ndarray,
    half: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
    positive: Callable[..., np.ndarray],
    has_l: bool,
) -> dict[str, Any]:
    """The per-piece integrals and node values of :func:`_pieces`, in numpy.

    ``tau`` and ``vel`` are ``(K, P, nj, m)``; :func:`fused.node_integrals`
    is the compiled twin (fixed rule, no inductance).
    """
    K, P, nj, _ = tau.shape
    cur, fric = _current_and_friction_work(tau, vel, drv, model)
    hw = half[..., None, None]  # (K, P, 1, 1)
    didt = (cur @ Q.deriv) / np.where(half > 0, half, np.inf)[..., None, None] if has_l else None
    volt, emf = armature_voltage(cur, vel, drv, didt)
    power = volt * cur
    if has_l:
        wq = Q.w * hw  # (K, P, 1, m)
        inductive = np.sum(wq * drv.inductance[:, None] * didt * cur, axis=-1)
    else:
        inductive = np.zeros((K, P, nj))
    return {
        "pos": positive(power, Q, hw[..., 0]),
        "copper": ((cur * cur) @ Q.w * half[..., None]) * drv.resistance,
        "electromechanical": (emf * cur) @ Q.w * half[..., None],
        "friction": fric @ Q.w * half[..., None] if fric is not None else np.zeros((K, P, nj)),
        "inductive": inductive,
        "bus": positive(power.sum(axis=2), Q, half) if model.bus == "shared" else None,
        "cur": cur,
        "volt": volt,
        "power": power,
    }


def _current_and_friction_work(
    tau: np.ndarray, vel: np.ndarray, drv: DriveArrays, model: EnergyModel
) -> tuple[np.ndarray, np.ndarray | None]:
    """The armature current [A] and the power [W] its back-EMF delivers against friction.

    The current is :func:`motor_current`'s, to the last bit; the friction's
    power is ``kv kr qdot i_f``, ``i_f`` the friction's share of the current
    (:func:`friction_torque` times the node's current per torque): with
    ``kv = kt`` this is ``tau_f qdot / eta``, the friction's share of the
    electromechanical term (``None`` without friction). Both from one
    friction torque and one current per torque (the hot path computed them
    twice).
    """
    if not drv.has_friction:
        return motor_current(tau, vel, drv, model.gearbox), None
    tf = friction_torque(vel, drv)
    total = tau + tf
    per = current_per_torque(total, vel, drv, model.gearbox)
    return total * per, vel * drv.emf_per_speed[:, None] * tf * per


def _split_coulomb_steps(
    out: dict[str, Any],
    tau: np.ndarray,
    vel: np.ndarray,
    half: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    model: EnergyModel,
) -> None:
    """Integrate exactly across the Coulomb steps inside the pieces of the batched rule.

    The speed is linear inside a piece (the laws' accelerations are constant
    between breakpoints), so where a joint with Coulomb friction reverses is
    known exactly. A piece with such zeros is cut there; the rigid-body
    torque, smooth across the piece, is interpolated to each part's nodes
    from the piece's own nodes (no further RNEA call), the speed exactly,
    and each part integrated with the same rule. Updates ``out``'s
    integrals of those pieces in place.
    """
    # Q.to_coef is stored transposed: coefficients = node values @ Q.to_coef
    ends = L.legvander(np.array([-1.0, 1.0]), len(Q.x) - 1) @ Q.to_coef.T  # (2, m)
    v_end = vel @ ends.T  # (K, P, nj, 2): the speed at each piece's ends
    v0, v1 = v_end[..., 0], v_end[..., 1]
    cross = (v0 * v1 < 0) & (drv.coulomb > 0)  # (K, P, nj)
    hit = np.nonzero(cross.any(axis=2))
    if not len(hit[0]):
        return
    with np.errstate(divide="ignore", invalid="ignore"):
        xz = np.where(cross[hit], -1.0 + 2.0 * v0[hit] / (v0[hit] - v1[hit]), 1.0)  # (G, nj)
    cuts = np.sort(xz, axis=1)
    cuts = cuts[:, : int(cross[hit].sum(axis=1).max())]  # (G, c); padding at +1
    a = np.concatenate([-np.ones((len(cuts), 1)), cuts], axis=1)  # (G, c + 1) part starts
    b = np.concatenate([cuts, np.ones((len(cuts), 1))], axis=1)
    xs = 0.5 * (a + b)[..., None] + 0.5 * (b - a)[..., None] * Q.x  # (G, c + 1, m)
    interp = L.legvander(xs, len(Q.x) - 1) @ Q.to_coef.T  # (G, c + 1, m_sub, m)
    t_s = np.einsum("gcsm,gjm->gcjs", interp, tau[hit])  # (G, c + 1, nj, m)
    v_s = np.einsum("gcsm,gjm->gcjs", interp, vel[hit])
    cur, fric = _current_and_friction_work(t_s, v_s, drv, model)
    volt, emf = armature_voltage(cur, v_s, drv)
    hs = half[hit][:, None] * 0.5 * (b - a)  # (G, c + 1) half-lengths of the parts
    w = hs[..., None]
    out["pos"][hit] = positive_part(volt * cur, Q, w).sum(axis=1)
    out["copper"][hit] = (((cur * cur) @ Q.w) * w).sum(axis=1) * drv.resistance
    out["electromechanical"][hit] = (((emf * cur) @ Q.w) * w).sum(axis=1)
    out["friction"][hit] = ((fric @ Q.w) * w).sum(axis=1)  # type: ignore[operator]
    if out["bus"] is not None:
        out["bus"][hit] = positive_part((volt * cur).sum(axis=2), Q, hs).sum(axis=1)


def _assemble(
    sums: dict[str, np.ndarray],
    jumps: np.ndarray | None,
    model: EnergyModel,
    peak: Callable[..., np.ndarray] | None | bool,
    cur: np.ndarray,
    volt: np.ndarray,
    Q: Quadrature,
    drv: DriveArrays,
    node_peaks: tuple[np.ndarray, np.ndarray] | None = None,
) -> dict[str, np.ndarray]:
    """The output arrays of :func:`piecewise_energy` from integrals summed over pieces.

    ``node_peaks``: the current's and voltage's :func:`node_peak`, when the
    compiled integrand computed them already (``peak`` is then not called).
    """
    total, copper, electromech = sums["pos"], sums["copper"], sums["electromechanical"]
    inductive = sums["inductive"]
    if jumps is not None:
        total = total + np.maximum(jumps, 0).sum(axis=1)
        inductive = inductive + jumps.sum(axis=1)
    net = copper + electromech + inductive  # ∫ P dt per motor
    if model.bus != "shared":
        drawn_pos, drawn_net = total.sum(axis=1), net.sum(axis=1)
    else:
        drawn_pos = sums["bus"]
        if jumps is not None:
            drawn_pos = drawn_pos + np.maximum(jumps.sum(axis=2), 0).sum(axis=1)
        drawn_net = net.sum(axis=1)
    out = {
        "total": total,
        "copper": copper,
        "electromechanical": electromech,
        "friction": sums["friction"],
        "inductive": inductive,
        "braking": total - net,
        # storage returns a fraction r of what braking gives back
        "drawn": drawn_pos - model.recovery * (drawn_pos - drawn_net),
    }
    if peak:
        assert callable(peak)
        pc, pv = node_peaks if node_peaks is not None else (peak(cur, Q), peak(volt, Q))
        out["peak_current"] = pc
        out["peak_torque"] = out["peak_current"] * drv.torque_constant
        out["peak_voltage"] = pv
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
    atol: float | None = None,
    rtol: float = DEFAULT_RTOL,
    adaptive: bool = True,
) -> EnergyBreakdown:
    """Electrical energy drawn by each motor along ``trajectory``, error-controlled.

    The motion is cut at the laws' breakpoints (and by :func:`subdivision`);
    each piece is integrated with ``nodes`` Gauss-Legendre nodes and again as
    two halves, every sign change of the power located exactly
    (:func:`~.quadrature.positive_part_exact`). Where the two disagree by
    more than the piece's share of the tolerance (``atol`` times its length
    over ``T``) the halves are split again, up to :data:`MAX_DEPTH` times.
    The halves' values are returned; the disagreement of their parent bounds
    their error in practice (it is the error of the coarser rule).

    Args:
        robot: The robot (its drives and dynamics).
        trajectory: One law per joint of ``robot``, in the same order.
        nodes: Gauss-Legendre nodes per piece (the starting count; with
            ``adaptive=False`` the only one).
        model: The :class:`EnergyModel` (default: the paper's).
        atol: Absolute tolerance in [J] on every returned energy (each
            motor's, their parts, the drawn total). Default: ``rtol`` times
            the motion's own ``sum_j ∫ |P_j| dt`` (the scale of what is
            integrated, so cancellation-free; it is at least the total). To
            compare motions pass one ``atol`` relative to the *reference's*
            energy, so that a near-zero optimum is as accurate, in joules,
            as the reference.
        rtol: Relative tolerance of the default ``atol``.
        adaptive: ``False``: the fixed ``nodes``-point rule on every piece,
            signs bracketed on a grid, as the optimiser's inner loop
            (:func:`piecewise_energy`): no error control.

    Returns:
        The :class:`EnergyBreakdown` (energies in [J]); its ``error_estimate``
        is the summed estimate of the pieces (``None`` when not adaptive).

    Raises:
        InvalidInputError: The trajectory's joints are not the robot's, or a
            bad tolerance.
    """
    if tuple(trajectory.joint_names) != tuple(robot.joint_names):
        raise InvalidInputError(
            f"trajectory joints {trajectory.joint_names} are not the robot's {robot.joint_names}"
        )
    for name, tol in (("atol", atol), ("rtol", rtol)):
        if tol is not None and not (
            isinstance(tol, (int, float, np.floating)) and not isinstance(tol, bool) and tol >= 0
        ):
            raise InvalidInputError(f"{name} must be a number >= 0, got {tol!r}")

    def state(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return trajectory.at_time(t)

    with single_threaded_blas():  # the same numbers on any core count (ptpopt._threads)
        edges = _edges(robot, trajectory, model)
        if not adaptive:
            res = piecewise_energy(
                robot, edges[None], state, nodes=nodes, peaks="refined", model=model
            )
            return breakdown_from_arrays(robot, {k: v[0] for k, v in res.items()}, model)
        res, err = _adaptive_energy(robot, edges, state, quadrature(nodes), model, atol, rtol)
    bd = breakdown_from_arrays(robot, {k: v[0] for k, v in res.items()}, model)
    return dataclasses.replace(bd, error_estimate=err)


def _edges(robot: Robot, trajectory: Trajectory, model: EnergyModel) -> np.ndarray:
    """Piece boundaries: the laws' breakpoints, :func:`subdivision`, current jumps."""
    edges = np.unique(
        np.concatenate([trajectory.breakpoints, subdivision(robot, trajectory.duration)])
    )
    if model.gearbox == "physical" or DriveArrays.of(robot).has_coulomb:
        # the current jumps where a joint's (piecewise-linear) speed changes sign
        _, vb, _ = trajectory.at_time(edges)
        v0, v1 = vb[:-1], vb[1:]
        cross = v0 * v1 < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            tz = edges[:-1, None] + np.where(cross, v0 / (v0 - v1), 0) * np.diff(edges)[:, None]
        edges = np.unique(np.concatenate([edges, tz[cross]]))
    return edges


_KEPT = ("pos", "copper", "electromechanical", "friction", "inductive", "bus", "cur", "volt")
"""Per-piece arrays the adaptive loop carries (piece axis first)."""


def _adaptive_energy(
    robot: Robot,
    edges: np.ndarray,
    state: StateFn,
    Q: Quadrature,
    model: EnergyModel,
    atol: float | None,
    rtol: float,
) -> tuple[dict[str, np.ndarray], float]:
    """The arrays of :func:`piecewise_energy` (one motion) by adaptive bisection, and the error."""
    drv = DriveArrays.of(robot)
    has_l = bool(np.any(drv.inductance > 0))

    def pieces(lo: np.ndarray, hi: np.ndarray) -> dict[str, np.ndarray]:
        pc = _pieces(robot, lo[None], hi[None], state, Q, drv, model, positive_part_exact)
        return {k: pc[k][0] for k in _KEPT if pc[k] is not None}

    lo, hi = edges[:-1], edges[1:]
    T = float(edges[-1] - edges[0])
    first = np.ones(len(lo), dtype=bool)  # the piece starts at an edge of the laws
    n = len(lo)
    mid = 0.5 * (lo + hi)
    # the pieces and their halves in one call (one RNEA, one evaluation of the laws)
    both = pieces(
        np.concatenate([lo, np.stack([lo, mid], 1).ravel()]),
        np.concatenate([hi, np.stack([mid, hi], 1).ravel()]),
    )
    par = {k: v[:n] for k, v in both.items()}
    ch: dict[str, np.ndarray] | None = {k: v[n:] for k, v in both.items()}
    # ∫ |P_j| = 2 ∫ max(P_j, 0) - ∫ P_j, per piece summed over joints: the scale
    scale = (2 * par["pos"] - par["copper"] - par["electromechanical"] - par["inductive"]).sum(1)
    scale = np.abs(scale)
    tol = float(atol) if atol is not None else rtol * float(scale.sum())
    done: list[tuple[np.ndarray, np.ndarray, np.ndarray, dict[str, np.ndarray]]] = []
    err = 0.0
    for depth in range(MAX_DEPTH + 1):
        mid = 0.5 * (lo + hi)
        clo, chi = np.stack([lo, mid], 1).ravel(), np.stack([mid, hi], 1).ravel()
        if ch is None:
            ch = pieces(clo, chi)
        est = _disagreement(par, ch, drv, Q, has_l)
        share = tol * (hi - lo) / T if T > 0 else np.zeros_like(lo)
        ok = (est <= np.maximum(share, ROUNDOFF * scale)) | (mid <= lo) | (mid >= hi)
        if depth == MAX_DEPTH:
            ok[:] = True
        err += float(est[ok].sum())
        kids = np.stack([ok, ok], 1).ravel()
        cfirst = np.stack([first, np.zeros_like(first)], 1).ravel()
        done.append((clo[kids], chi[kids], cfirst[kids], {k: v[kids] for k, v in ch.items()}))
        if ok.all():
            break
        again = ~kids
        lo, hi, first = clo[again], chi[again], cfirst[again]
        par, ch = {k: v[again] for k, v in ch.items()}, None
        scale = np.repeat(scale[~ok] / 2, 2)
    lo = np.concatenate([d[0] for d in done])
    order = np.argsort(lo, kind="stable")
    hi = np.concatenate([d[1] for d in done])[order]
    first = np.concatenate([d[2] for d in done])[order]
    arr = {k: np.concatenate([d[3][k] for d in done])[order] for k in done[0][3]}
    sums = {k: arr[k].sum(axis=0)[None] for k in _SUMMED if k in arr}
    jumps = None
    if has_l:
        fine = np.concatenate([lo[order], hi[-1:]])[None]
        jumps = _inductive_jumps(robot, fine, state, arr["cur"][None], Q, drv)
        # the current is continuous where a piece was only split
        jumps = jumps * np.concatenate([[True], first[1:], [True]])[None, :, None]
    res = _assemble(sums, jumps, model, refined_peak, arr["cur"][None], arr["volt"][None], Q, drv)
    return res, err


def _disagreement(
    par: dict[str, np.ndarray],
    ch: dict[str, np.ndarray],
    drv: DriveArrays,
    Q: Quadrature,
    has_l: bool,
) -> np.ndarray:
    """Per parent piece, ``sum_j`` of ``|parent - its two halves|`` over every integral, [J]."""
    n = len(par["pos"])
    est = np.zeros(n)
    for k in ("pos", "copper", "electromechanical", "friction", "inductive", "bus"):
        if k in par:
            d = np.abs(par[k] - ch[k].reshape((n, 2) + ch[k].shape[1:]).sum(axis=1))
            est += d.reshape(n, -1).sum(axis=1)
    if has_l:
        # the current at the ends, and the mismatch where the halves meet
        pe = par["cur"] @ Q.to_grid[:, [0, -1]]  # (n, nj, 2)
        ce = (ch["cur"] @ Q.to_grid[:, [0, -1]]).reshape(n, 2, -1, 2)
        sq = (
            np.abs(pe[..., 0] ** 2 - ce[:, 0, :, 0] ** 2)
            + np.abs(pe[..., 1] ** 2 - ce[:, 1, :, 1] ** 2)
            + np.abs(ce[:, 0, :, 1] ** 2 - ce[:, 1, :, 0] ** 2)
        )
        est += (0.5 * drv.inductance * sq).sum(axis=1)
    return est


def _inductive_jumps(
    robot: Robot, edges: np.ndarray, state: StateFn, cur: np.ndarray, Q: Any, drv: DriveArrays
) -> np.ndarray:
    """Energy ``1/2 La (i+^2 - i-^2)`` of the current jumps at the breakpoints, ``(K, P+1, nj)``.

    At rest before the start and after the goal the current holds gravity.
    """
    K, nj = edges.shape[0], robot.n_joints
    ends = cur @ Q.to_grid[:, [0, -1]]  # (K, P, nj, 2): start, end of each piece
    # the start and goal positions, asked of ``state`` in its own (K, P, m)
    # shape (one time per piece: its start, then its end); a state function
    # of the search is defined per piece and cannot take other shapes
    q_lo, _, _ = state(edges[:, :-1, None])
    q_hi, _, _ = state(edges[:, 1:, None])
    q0 = np.ascontiguousarray(q_lo[:, 0, 0, :])  # (K, nj)
    q1 = np.ascontiguousarray(q_hi[:, -1, 0, :])
    zero = np.zeros((nj, K))
    rest0 = robot.rnea_columns(q0.T, zero, zero).T * drv.current_per_torque
    rest1 = robot.rnea_columns(q1.T, zero, zero).T * drv.current_per_torque
    before = np.concatenate([rest0[:, None, :], ends[:, :, :, 1]], axis=1)
    after = np.concatenate([ends[:, :, :, 0], rest1[:, None, :]], axis=1)
    return 0.5 * drv.inductance * (after**2 - before**2)
