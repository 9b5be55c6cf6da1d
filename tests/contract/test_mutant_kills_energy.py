"""Tests written for mutants of ``dev/contract/mutants.py`` that the suite let through.

Expected values come from dense grids of the robot's torques and the paper's
electrical model written out here, never from ``ptpopt.energy``.
"""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt import Trajectory
from ptpopt.energy import EnergyModel, energy
from ptpopt.laws import DoubleTrapezoid, SumLaw, Trapezoid

from ..independent import GRID, drive_constants, positive_part

DENSE_RTOL = 1e-6
"""Dense grid vs the package's quadrature (the grid's own error is ~2e-8 here)."""

INDUCTANCE = (0.4, 0.6)
"""``La`` of joint 1 and joint 2 in [H]: large, so that ``La di/dt`` inside the
pieces changes each motor's energy by far more than :data:`DENSE_RTOL`, and
unequal, so that one joint's ``La`` used for the other shows too."""


def inductive_parts(robot, traj, inductance, n=GRID, voltage_term=True):
    """``(pieces, steps)``: the motor powers on a dense grid, and the current steps' energies.

    ``pieces``: ``(t, P)`` per piece between the laws' breakpoints, ``P = (Ra i
    + La di/dt + kv kr qdot) i`` of shape ``(n, n_joints)`` [W], ``di/dt`` by
    second-order finite differences on the dense grid (``voltage_term=False``
    leaves ``La di/dt`` out). ``steps``: ``(n_breakpoints, n_joints)`` [J]:
    where the acceleration jumps the current steps from ``i-`` to ``i+``,
    storing ``1/2 La (i+^2 - i-^2)`` in the inductance. Before the start and
    after the goal the arm is at rest and the current holds gravity.
    """
    c_i, ra, emf = drive_constants(robot)
    la = np.asarray(inductance, dtype=float)
    zero = np.zeros((1, robot.n_joints))

    def holding(t):
        q = traj.at_time(np.array([t]))[0]
        return robot.inverse_dynamics(q, zero, zero)[0] * c_i

    pieces, steps = [], []
    before = holding(0.0)
    edges = traj.breakpoints
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi - lo < 1e-12:
            continue
        t = np.linspace(lo, hi, n)
        t[0], t[-1] = lo + 1e-13 * (hi - lo), hi - 1e-13 * (hi - lo)
        q, v, a = traj.at_time(t)
        i = robot.inverse_dynamics(q, v, a) * c_i
        didt = np.gradient(i, t, axis=0, edge_order=2)
        volt = ra * i + emf * v + (la * didt if voltage_term else 0.0)
        pieces.append((t, volt * i))
        steps.append(0.5 * la * (i[0] ** 2 - before**2))
        before = i[-1]
    steps.append(0.5 * la * (holding(traj.duration) ** 2 - before**2))
    return pieces, np.array(steps)


def drawn(parts, bus="per-motor", recovery=0.0):
    """Energy drawn from the supply [J] under ``bus`` and ``recovery`` (:func:`inductive_parts`).

    Per motor: ``sum_j (∫ max(P_j, 0) + sum max(step_j, 0))``; a shared bus nets
    the motors first, in the pieces and in the steps alike. A step up is drawn
    from the supply, a step down is lost. Recovery returns the fraction ``r``
    of what braking gives back: ``drawn - r (drawn - net)``, ``net`` every
    motor's ``∫ P`` plus every step.
    """
    pieces, steps = parts
    if bus == "shared":
        pos = sum(positive_part(P.sum(axis=1), t) for t, P in pieces)
        pos += np.maximum(steps.sum(axis=1), 0.0).sum()
    else:
        pos = sum(positive_part(P, t).sum() for t, P in pieces)
        pos += np.maximum(steps, 0.0).sum()
    net = sum(np.trapezoid(P.sum(axis=1), t) for t, P in pieces) + steps.sum()
    return pos - recovery * (pos - net)


def dense_with_inductance(robot, traj, inductance, n=GRID, voltage_term=True):
    """Per-motor ``∫ max(P, 0) dt`` + ``sum max(1/2 La (i+^2 - i-^2), 0)`` [J], per joint."""
    pieces, steps = inductive_parts(robot, traj, inductance, n, voltage_term)
    return sum(positive_part(P, t) for t, P in pieces) + np.maximum(steps, 0.0).sum(axis=0)


@pytest.fixture(scope="module")
def inductive_arm():
    """The vertical 2R arm with large armature inductances."""
    return ptpopt.load_robot(
        "planar_2r",
        gravity=True,
        drives={
            "joint1": {"inductance": INDUCTANCE[0]},
            "joint2": {"inductance": INDUCTANCE[1]},
        },
    )


def test_inductance_voltage_inside_the_pieces(inductive_arm):
    """Catches: ``La di/dt`` dropped from the armature voltage (only the current
    steps at the breakpoints counted). The older inductance test uses a motion
    whose current is constant on every piece, where ``di/dt = 0``; here gravity
    and the Coriolis terms make the current vary inside the pieces."""
    robot = inductive_arm
    assert tuple(robot.drives[j].inductance for j in robot.joint_names) == INDUCTANCE
    T = 0.9
    traj = Trajectory(
        robot.joint_names,
        (
            Trapezoid(-0.5, 1.5, T, T / 3),
            SumLaw(Trapezoid(0.8, -0.6, T, T / 3), DoubleTrapezoid(T, 0.3 * T, -2.0, 1 / 3)),
        ),
    )
    expect = dense_with_inductance(robot, traj, INDUCTANCE)
    without = dense_with_inductance(robot, traj, INDUCTANCE, voltage_term=False)
    # the case discriminates: without La di/dt each motor's energy is clearly off
    assert np.all(np.abs(without - expect) > 50 * DENSE_RTOL * expect), (without, expect)
    # ... and so is the other joint's La
    swapped = dense_with_inductance(robot, traj, INDUCTANCE[::-1])
    assert np.all(np.abs(swapped - expect) > 50 * DENSE_RTOL * expect), (swapped, expect)
    got = energy(robot, traj)
    for j, e in zip(got.joints, expect):
        assert j.total == pytest.approx(e, rel=DENSE_RTOL), j.joint
    assert got.total == pytest.approx(expect.sum(), rel=DENSE_RTOL)


def _two_lobes(gravity=False, la=(4.0, 6.0)):
    """planar_2r with inductances ``la``; at ``t = T/8`` joint 2 stops accelerating: its
    current steps down while joint 1's, relieved of the coupling, steps up."""
    robot = ptpopt.load_robot(
        "planar_2r",
        gravity=gravity,
        drives={"joint1": {"inductance": la[0]}, "joint2": {"inductance": la[1]}},
    )
    T = 0.9
    traj = Trajectory(
        robot.joint_names, (Trapezoid(-0.5, 1.5, T, T / 3), Trapezoid(0.8, -2.6, T, T / 8))
    )
    return robot, traj


def test_shared_bus_with_inductance_nets_the_current_steps():
    """Catches: on a shared bus, the energies of the current steps at the breakpoints
    clipped per motor (``sum_j max(step_j, 0)``) instead of on the bus
    (``max(sum_j step_j, 0)``)."""
    la = (4.0, 6.0)  # large: the steps' energy well above the quadrature's error
    robot, traj = _two_lobes(la=la)
    parts = inductive_parts(robot, traj, la)
    expect = drawn(parts, "shared")
    # the case discriminates: clipping the steps per motor costs more than the tolerance
    pieces, steps = parts
    clipped = expect - np.maximum(steps.sum(axis=1), 0).sum() + np.maximum(steps, 0).sum()
    assert clipped > expect * (1 + 100 * DENSE_RTOL)
    got = energy(robot, traj, model=EnergyModel(bus="shared"))
    assert got.total == pytest.approx(expect, rel=DENSE_RTOL)


@pytest.mark.parametrize("bus", ["per-motor", "shared"])
@pytest.mark.parametrize("la", [(0.0, 0.0), (4.0, 6.0), (0.0, 6.0)])
@pytest.mark.parametrize("recovery", [0.0, 0.5])
@pytest.mark.parametrize("gravity", [False, True])
def test_every_combination_of_bus_inductance_and_recovery(bus, la, recovery, gravity):
    """The family behind the shared-bus mutant: every energy model (bus x recovery)
    with and without inductance (one motor's, both), with and without gravity,
    against the dense reference."""
    robot, traj = _two_lobes(gravity, la)
    expect = drawn(inductive_parts(robot, traj, la), bus, recovery)
    got = energy(robot, traj, model=EnergyModel(bus=bus, recovery=recovery))
    assert got.total == pytest.approx(expect, rel=DENSE_RTOL)


@pytest.mark.parametrize("atol", [1e-4, 1e-5, 1e-6])
def test_adaptive_tolerance_holds_on_a_move_longer_than_a_second(atol):
    """Catches: each piece's share of ``atol`` not divided by ``T`` (``T`` times
    too loose on a 4 s move). With 2 nodes per piece the rule is coarse, so the
    bisection decides the error; its estimate, and the true error against a
    tight reference, must both stay within ``atol``."""
    robot = ptpopt.load_robot("planar_2r", gravity=True)
    T = 4.0
    traj = Trajectory(
        robot.joint_names,
        (
            Trapezoid(-0.5, 1.5, T, T / 3),
            SumLaw(Trapezoid(0.8, -0.6, T, T / 3), DoubleTrapezoid(T, 0.3 * T, -2.0, 1 / 3)),
        ),
    )
    tight = energy(robot, traj, atol=1e-12).total
    got = energy(robot, traj, atol=atol, nodes=2)
    assert got.error_estimate <= atol
    assert abs(got.total - tight) <= atol
