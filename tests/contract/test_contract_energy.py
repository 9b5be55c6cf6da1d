"""The energy model against computations that do not use ``ptpopt.energy``.

Each test here was written to fail for a specific plausible defect (named in
its docstring) that the older tests let through; the expected values come
from the paper's equations evaluated on dense grids, or from numpy's own
Gauss-Legendre rule, never from the package's output.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from numpy.polynomial import legendre as L

import ptpopt
from ptpopt import Trajectory
from ptpopt.energy import EnergyModel, energy
from ptpopt.laws import DoubleTrapezoid, SumLaw, Trapezoid
from ptpopt.problem import build_problem

from ..independent import closed_form_2r, dense_energies, drive_constants, powers_on_grid

DENSE_RTOL = 1e-6
"""Dense grid (trapezoid rule, 4001 samples per piece) vs the package's quadrature.

The package is within 1e-6 of a very fine reference by contract
(``tests/energy/test_energy.py``); the grid's own error here is ~1e-8."""


# --- 1. shared DC bus ---------------------------------------------------------------


@pytest.fixture(scope="module")
def exchanging_motion():
    """Flat 2R arm: joint 2 brakes its first lobe while joint 1 still accelerates.

    Joint 1: trapezoid, accelerating on [0, T/3]. Joint 2: zero-displacement
    double trapezoid with its first lobe on [0, 0.3 T], braking on
    [0.2 T, 0.3 T]; its second lobe accelerates while joint 1 cruises and
    brakes with it. A shared bus passes joint 2's braking power to joint 1.
    """
    robot = ptpopt.load_robot("planar_2r", gravity=False)
    T = 0.9
    traj = Trajectory(
        robot.joint_names,
        (
            Trapezoid(-0.5, 1.5, T, T / 3),
            SumLaw(Trapezoid(0.8, 0.0, T, T / 3), DoubleTrapezoid(T, 0.3 * T, -3.0, 1 / 3)),
        ),
    )
    return robot, traj, dense_energies(robot, traj)


def test_shared_bus_draws_the_net_positive_bus_power(exchanging_motion):
    """Catches: a shared bus computed as separate per-motor supplies (or any other sum)."""
    robot, traj, ref = exchanging_motion
    # the case really exchanges power: >10 % of the per-motor energy could pass
    # between the motors, and the shared bus therefore saves >10 %
    assert ref["exchanged"] > 0.1 * ref["per_motor"]
    assert ref["shared"] < 0.9 * ref["per_motor"]
    per_motor = energy(robot, traj)
    shared = energy(robot, traj, model=EnergyModel(bus="shared"))
    assert per_motor.total == pytest.approx(ref["per_motor"], rel=DENSE_RTOL)
    assert shared.total == pytest.approx(ref["shared"], rel=DENSE_RTOL)
    # each motor's own figure is unchanged by the bus (the breakdown is per motor)
    for j, own in zip(shared.joints, ref["joints"]):
        assert j.total == pytest.approx(own, rel=DENSE_RTOL)


@pytest.mark.parametrize("bus", ["per-motor", "shared"])
def test_recovery_returns_half_the_braking_energy(exchanging_motion, bus):
    """Catches: recovery applied to the wrong quantity, or ignored on one bus."""
    robot, traj, ref = exchanging_motion
    drawn = ref["per_motor"] if bus == "per-motor" else ref["shared"]
    # storage returns a fraction r of what braking gives back: drawn - r (drawn - net)
    expect = drawn - 0.5 * (drawn - ref["net"])
    got = energy(robot, traj, model=EnergyModel(bus=bus, recovery=0.5)).total
    assert got == pytest.approx(expect, rel=DENSE_RTOL)
    assert expect < 0.95 * drawn  # the recovery is not negligible in this case


# --- 2. the node count -------------------------------------------------------------


@pytest.fixture(scope="module")
def oscillating_hold():
    """Vertical 2R arm: joint 1 held horizontal while joint 2 spins 37 rad in 10 s.

    Joint 1 does not move, so its power is ``Ra i1^2`` exactly (no back-EMF):
    positive, with the gravity of link 1 keeping it well away from zero,
    while ``cos(q2)`` and ``qdot2^2 sin(q2)`` make it oscillate several times
    per piece. The motor speed limit is lowered to 30 rad/s (0.25 rad/s at
    the joint) so that ``energy`` splits the 10 s motion into two halves (its
    ``MAX_SWEEP`` subdivision); the pieces are long enough that a
    Gauss-Legendre rule of ``m`` nodes differs clearly from ``m +- 1``.
    """
    from ptpopt.energy import MAX_SWEEP

    robot = ptpopt.load_robot(
        "planar_2r",
        gravity=True,
        drives={j: {"motor_speed_limit": 30.0} for j in ("joint1", "joint2")},
    )
    T = 10.0
    traj = Trajectory(
        robot.joint_names, (Trapezoid(0.0, 0.0, T, T / 4), Trapezoid(0.0, 37.0, T, T / 4))
    )
    # energy() splits the motion uniformly so that a joint at its speed limit
    # sweeps at most MAX_SWEEP per piece, then adds the laws' breakpoints
    n = max(1, int(np.ceil(T * float(np.max(robot.velocity_limit)) / MAX_SWEEP)))
    assert n == 2  # the case exercises the subdivision
    edges = np.unique(np.concatenate([traj.breakpoints, np.linspace(0.0, T, n + 1)]))
    return robot, traj, edges


def _gauss_legendre_joint1(robot, traj, edges, m):
    """``sum over pieces of (h/2) sum_k w_k P1(t_k)`` with numpy's leggauss(m).

    Also returns the smallest value, relative to the mean, of the degree m-1
    interpolant of P1 through the nodes on each piece (the package integrates
    that interpolant's positive part, which is plain Gauss-Legendre when it
    stays positive).
    """
    c_i, ra, emf = drive_constants(robot)
    x, w = L.leggauss(m)
    total, lowest = 0.0, np.inf
    for lo, hi in zip(edges[:-1], edges[1:]):
        t = 0.5 * (lo + hi) + 0.5 * (hi - lo) * x
        q, v, a = traj.at_time(t)
        i = robot.inverse_dynamics(q, v, a)[:, 0] * c_i[0]
        P = (ra[0] * i + emf[0] * v[:, 0]) * i
        total += 0.5 * (hi - lo) * (w @ P)
        interp = L.legval(np.linspace(-1, 1, 401), L.legfit(x, P, m - 1))
        lowest = min(lowest, interp.min() / P.mean())
    return total, lowest


@pytest.mark.parametrize("m", range(2, 11))
def test_nodes_per_piece_are_exactly_m(oscillating_hold, m):
    """Catches: the node count off by one (7 instead of 8), or pieces not subdivided."""
    robot, traj, edges = oscillating_hold
    mine, lowest = _gauss_legendre_joint1(robot, traj, edges, m)
    assert lowest > 0.1  # sign-definite: the plain Gauss-Legendre sum applies
    # the case discriminates: m - 1 and m + 1 nodes give clearly other sums
    for other in (m - 1, m + 1):
        assert abs(_gauss_legendre_joint1(robot, traj, edges, other)[0] - mine) > 1e-7 * mine
    # the fixed rule (the optimiser's inner loop) uses exactly m nodes ...
    got = energy(robot, traj, nodes=m, adaptive=False)["joint1"].total
    assert got == pytest.approx(mine, rel=1e-12, abs=0)
    # ... and the adaptive energy starts from m and converges whatever m is
    assert energy(robot, traj, nodes=m)["joint1"].total == pytest.approx(
        _dense_joint1(robot, traj), rel=1e-8
    )


@functools.lru_cache(maxsize=1)
def _dense_joint1_cached(key):
    robot, traj = key
    return float(dense_energies(robot, traj, n=40001)["joints"][0])


def _dense_joint1(robot, traj):
    return _dense_joint1_cached((robot, traj))


# --- 4. end to end: closed-form dynamics, edited drives, dense grid ---------------

EDITED_DRIVES = """
[drives.joint1]
gear_ratio = 100
rotor_inertia = 5e-5
torque_constant = 0.9
back_emf_constant = 0.95
resistance = 2.0
efficiency = 0.8

[drives.joint2]
gear_ratio = 80
rotor_inertia = 2e-4
torque_constant = 0.6
back_emf_constant = 0.62
resistance = 1.1
efficiency = 0.9
"""
"""Drives unlike the URDF's and unlike each other: eta != 1, rotors 83 and 333 times
heavier (kr^2 Im = 0.5 and 1.28 kg m^2 against links of ~0.2-2 kg m^2), so that
the rotor coupling, eta and a drive read from the other joint all change the
energy by far more than the tolerance."""


@pytest.fixture(scope="module", params=[True, False], ids=["vertical", "horizontal"])
def edited_arm(request, tmp_path_factory):
    path = tmp_path_factory.mktemp("drives") / "edited.toml"
    path.write_text(EDITED_DRIVES)
    return ptpopt.load_robot("planar_2r", gravity=request.param, drives=path)


def _chain(robot, traj, rotors=True):
    """Paper eqs. (4)-(9) -> (10) -> (13)-(15) on a dense grid, per motor [J]."""
    kr = (100.0, 80.0)  # written out, not read back from the robot
    im = (5e-5, 2e-4) if rotors else (0.0, 0.0)
    torque = closed_form_2r(kr, im, gravity=bool(np.any(robot.gravity)))
    if not rotors:  # the "armature" simplification: only kr^2 Im on the diagonal
        bare = torque

        def torque(q, v, a):
            return bare(q, v, a) + a * np.array([kr[0] ** 2 * 5e-5, kr[1] ** 2 * 2e-4])

    # eq. (10), (14), (15) with the sidecar's numbers written out: i = tau / (eta kr kt)
    eta, kt, kv, ra = (0.8, 0.9), (0.9, 0.6), (0.95, 0.62), (2.0, 1.1)
    constants = (
        np.array([1 / (eta[k] * kr[k] * kt[k]) for k in range(2)]),
        np.array(ra),
        np.array([kv[k] * kr[k] for k in range(2)]),
    )
    return dense_energies(robot, traj, torque=torque, constants=constants)["per_motor"]


def test_end_to_end_energy_from_the_closed_form(edited_arm):
    """Catches: rotor model silently 'armature', eta ignored, a drive read from the
    other joint, a wrong sign of gravity or of max(P, 0): the whole chain from
    the URDF + sidecar through RNEA, the optimiser and the quadrature."""
    robot = edited_arm
    d1, d2 = robot.drives["joint1"], robot.drives["joint2"]
    assert (d1.efficiency, d2.efficiency, d1.gear_ratio, d2.gear_ratio) == (0.8, 0.9, 100, 80)
    q0 = ptpopt.planar_ik(robot, (0.300, 0.0), "righty")
    q1 = ptpopt.planar_ik(robot, (0.0, 0.400), "righty")
    res = ptpopt.optimize(robot, q0, q1)
    assert res.status == 0 and res.parameters
    for traj, reported in ((res.reference, res.energy_ref), (res.optimal, res.energy_opt)):
        expect = _chain(robot, traj)
        assert reported == pytest.approx(expect, rel=DENSE_RTOL)
        # the case is sensitive to what it claims to catch
        armature = _chain(robot, traj, rotors=False)
        assert abs(armature - expect) > 100 * DENSE_RTOL * expect, (armature, expect)
    # eta: with eta = 1 the same motion costs clearly less
    lossless = ptpopt.load_robot(
        "planar_2r",
        gravity=robot.gravity,
        drives={
            "joint1": {**_fields(d1), "efficiency": 1.0},
            "joint2": {**_fields(d2), "efficiency": 1.0},
        },
    )
    assert energy(lossless, res.reference).total < 0.9 * res.energy_ref


def _fields(d):
    return {k: getattr(d, k) for k in d.__dataclass_fields__ if getattr(d, k) is not None}


def test_dense_grid_reference_is_the_robot_torque(edited_arm):
    """The closed form and Pinocchio agree on the edited arm (the chain's first link)."""
    robot = edited_arm
    torque = closed_form_2r((100.0, 80.0), (5e-5, 2e-4), gravity=bool(np.any(robot.gravity)))
    rng = np.random.default_rng(7)
    q, v, a = (rng.uniform(-s, s, (50, 2)) for s in (3.0, 4.0, 40.0))
    np.testing.assert_allclose(
        robot.inverse_dynamics(q, v, a), torque(q, v, a), rtol=1e-10, atol=1e-9
    )
    # the grids really sample the motion: every piece, strictly inside
    traj = Trajectory(robot.joint_names, (Trapezoid(0, 1, 1, 0.25), Trapezoid(0, -1, 1, 0.25)))
    pieces = list(powers_on_grid(robot, traj, n=11))
    assert len(pieces) == 3 and all(np.all(np.isfinite(P)) for _, P in pieces)


# --- positive power between the quadrature's sample points ------------------------


@pytest.mark.parametrize(
    "alpha, h1, nodes, rtol, lost",
    [
        # optima the optimiser once returned for this move: it moved the roots of
        # joint 2's power onto Gauss nodes, and the positive power between them
        # was not counted (reported 1.2e-5 J, drawn 5.0e-3 J) ...
        (0.5037297896436241, 1.8260942667777131, 8, 1e-3, "a bump between negative nodes"),
        # ... and, with that fixed, a bump within one cell of the bracketing
        # grid, whose root one clipped Newton step put at the cell's far end
        (0.612104611470012, 0.9325583169635977, 16, 1e-5, "a bump inside one grid cell"),
    ],
)
def test_positive_power_between_samples_is_counted(arm, alpha, h1, nodes, rtol, lost):
    """Catches: sign changes judged at the nodes only; unsafeguarded root refinement."""
    q0, q1 = np.array([1.0, 0.5]), np.array([-1.0, -0.5])
    prob = build_problem(arm, q0, q1, accel_fraction=0.5)
    traj = prob.trajectory(np.array([alpha]), np.array([h1]))
    dense = dense_energies(arm, traj, n=40001)
    # the optimiser's 8 nodes (where the nodes sat on the roots), or 16 (converged
    # to ~1e-12); the dense grid's own error is ~1e-6 relative here
    got = energy(arm, traj, nodes=nodes).total
    assert got == pytest.approx(dense["per_motor"], rel=rtol), lost
    assert dense["per_motor"] > 1e-5  # (the energies at stake are small but not zero)
