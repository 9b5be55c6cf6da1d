"""The DC-motor energy model (eqs. 10-15): closed forms and accuracy."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ptpopt
from ptpopt import Trajectory, energy
from ptpopt.energy import DEFAULT_NODES
from ptpopt.laws import DoubleTrapezoid, SumLaw, Trapezoid

ACCURACY = 1e-6
"""Required relative agreement of the quadrature with a very fine reference."""

ONE_JOINT = """<robot name="one" xmlns:ptpopt="urn:ptpopt:drive">
  <link name="base"/>
  <link name="disc"><inertial><mass value="2"/>
    <inertia ixx="0.01" iyy="0.01" izz="{J}" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="j" type="revolute"><parent link="base"/><child link="disc"/><axis xyz="0 0 1"/>
    <limit lower="-10" upper="10" effort="100" velocity="10"/></joint>
  <ptpopt:drive joint="j" gear_ratio="{kr}" rotor_inertia="{Im}" torque_constant="{kt}"
    back_emf_constant="{kv}" resistance="{Ra}" efficiency="{eta}" inductance="{La}"/>
</robot>"""


def one_joint(tmp_path, **kw):
    params = dict(J=0.05, kr=50.0, Im=1e-5, kt=0.5, kv=0.55, Ra=1.2, eta=0.9, La=0.0)
    params.update(kw)
    path = tmp_path / "one.urdf"
    path.write_text(ONE_JOINT.format(**params))
    return ptpopt.load_robot(path, gravity=False), params


def test_pure_inertia_closed_form(tmp_path):
    """One joint, no gravity: copper loss, kinetic energy, braking by hand."""
    robot, p = one_joint(tmp_path)
    D, T, Ta = 1.0, 1.0, 0.25
    traj = Trajectory(robot.joint_names, (Trapezoid(0.0, D, T, Ta),))
    J = p["J"] + p["kr"] ** 2 * p["Im"]  # rotor on the base: fully reflected
    V = D / (T - Ta)
    A = V / Ta
    i = J * A / (p["eta"] * p["kr"] * p["kt"])  # eq. (10), (15)
    c = p["kv"] / (p["eta"] * p["kt"])  # electromechanical power per unit of tau * qdot
    accel = p["Ra"] * i**2 * Ta + c * 0.5 * J * V**2
    v_star = p["Ra"] * i / (p["kv"] * p["kr"])  # below this speed braking draws power
    assert v_star < V  # this case regenerates while braking
    brake = p["Ra"] * i**2 * v_star / (2 * A)
    e = energy(robot, traj)["j"]
    assert e.total == pytest.approx(accel + brake, rel=1e-12)
    assert e.copper == pytest.approx(2 * p["Ra"] * i**2 * Ta, rel=1e-12)
    assert e.electromechanical == pytest.approx(0.0, abs=1e-12)
    assert e.braking == pytest.approx(accel + brake - 2 * p["Ra"] * i**2 * Ta, rel=1e-12)
    assert e.peak_current == pytest.approx(i, rel=1e-12)
    assert e.peak_voltage == pytest.approx(p["Ra"] * i + p["kv"] * p["kr"] * V, rel=1e-12)
    # kinetic energy scales as 1/T^2 when the same move is done slower
    slow = energy(robot, Trajectory(robot.joint_names, (Trapezoid(0.0, D, 2 * T, 2 * Ta),)))["j"]
    i_s = i / 4
    expect = p["Ra"] * i_s**2 * 2 * Ta + c * 0.5 * J * (V / 2) ** 2
    v_star_s = p["Ra"] * i_s / (p["kv"] * p["kr"])
    expect += p["Ra"] * i_s**2 * v_star_s / (2 * A / 4)
    assert slow.total == pytest.approx(expect, rel=1e-12)


def test_inductance_costs_half_la_i_squared_per_current_step(tmp_path):
    robot0, _ = one_joint(tmp_path)
    robot1, p = one_joint(tmp_path, La=2e-3)
    traj = Trajectory(robot0.joint_names, (Trapezoid(0.0, 1.0, 1.0, 0.25),))
    J = p["J"] + p["kr"] ** 2 * p["Im"]
    i = J * (1.0 / 0.75 / 0.25) / (p["eta"] * p["kr"] * p["kt"])
    e0, e1 = energy(robot0, traj)["j"], energy(robot1, traj)["j"]
    # current steps 0 -> i -> 0 -> -i -> 0: two steps up draw 1/2 La i^2 each
    assert e1.total - e0.total == pytest.approx(p["La"] * i**2, rel=1e-9)
    assert e1.inductive == pytest.approx(0.0, abs=1e-12)


def fine_reference(robot, traj, n=20001):
    """Trapezoid rule on a uniform grid inside every piece (independent of ptpopt.energy)."""
    edges = traj.breakpoints
    total = np.zeros(robot.n_joints)
    d = [robot.drives[name] for name in robot.joint_names]
    c_i = np.array([1 / (x.efficiency * x.gear_ratio * x.torque_constant) for x in d])
    ra = np.array([x.resistance for x in d])
    emf = np.array([x.kv * x.gear_ratio for x in d])
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi - lo < 1e-15:
            continue
        t = np.linspace(lo, hi, n)
        t[0], t[-1] = lo + 1e-15 * (hi - lo), hi - 1e-15 * (hi - lo)  # stay inside the piece
        q, v, a = traj.at_time(t)
        i = robot.inverse_dynamics(q, v, a) * c_i
        P = (ra * i + emf * v) * i
        total += np.trapezoid(np.maximum(P, 0.0), t, axis=0)
    return total


@pytest.fixture(scope="module")
def paper_results(paper_case):
    label, robot, q0, q1 = paper_case
    return label, robot, ptpopt.optimize(robot, q0, q1)


def test_quadrature_accuracy_on_the_paper_cases(paper_results):
    _, robot, res = paper_results
    for traj, reported in ((res.reference, res.energy_ref), (res.optimal, res.energy_opt)):
        ref = fine_reference(robot, traj).sum()
        assert abs(reported - ref) / ref < ACCURACY
        # and the default node count is converged: more nodes change nothing
        more = energy(robot, traj, nodes=3 * DEFAULT_NODES).total
        assert abs(reported - more) / more < 1e-8


@settings(max_examples=30, deadline=None)
@given(
    s=st.floats(0.05, 0.95),
    h1=st.floats(-3, 3),
    q0=st.floats(-1.5, 1.5),
    dq=st.floats(-2, 2),
    g=st.booleans(),
)
def test_breakdown_identity_and_signs(arm, arm_flat, s, h1, q0, dq, g):
    robot = arm if g else arm_flat
    T = 0.8
    traj = Trajectory(
        robot.joint_names,
        (
            Trapezoid(q0, dq, T, T / 3),
            SumLaw(Trapezoid(0.3, -0.5, T, T / 3), DoubleTrapezoid(T, s * T, h1, 1 / 3)),
        ),
    )
    for j in energy(robot, traj).joints:
        assert j.total >= 0 and j.copper >= 0 and j.braking >= -1e-9 * (1 + j.total)
        parts = j.copper + j.electromechanical + j.inductive + j.braking
        assert parts == pytest.approx(j.total, rel=1e-9, abs=1e-12)


def test_energy_models_on_the_hand_case(tmp_path):
    """Shared bus, storage and the physical gearbox direction, by hand."""
    from ptpopt.energy import EnergyModel

    robot, p = one_joint(tmp_path)
    traj = Trajectory(robot.joint_names, (Trapezoid(0.0, 1.0, 1.0, 0.25),))
    J = p["J"] + p["kr"] ** 2 * p["Im"]
    V, A, Ta = 1 / 0.75, 1 / 0.75 / 0.25, 0.25
    paper = energy(robot, traj)
    # full storage: the supply gives only the net energy, here the copper loss
    stored = energy(robot, traj, model=EnergyModel(recovery=1.0))
    assert stored.total == pytest.approx(paper["j"].copper + paper["j"].electromechanical, rel=1e-9)
    half = energy(robot, traj, model=EnergyModel(recovery=0.5))
    assert half.total == pytest.approx(paper.total - 0.5 * paper["j"].braking, rel=1e-9)
    # one motor: a shared bus changes nothing
    assert energy(robot, traj, model=EnergyModel(bus="shared")).total == pytest.approx(
        paper.total, rel=1e-9
    )
    # physical gearbox: braking (load drives the motor) multiplies by eta
    phys = energy(robot, traj, model=EnergyModel(gearbox="physical"))
    i_a = J * A / (p["eta"] * p["kr"] * p["kt"])
    i_b = J * A * p["eta"] / (p["kr"] * p["kt"])
    c = p["kv"] / (p["eta"] * p["kt"])
    accel = p["Ra"] * i_a**2 * Ta + c * 0.5 * J * V**2
    v_star = p["Ra"] * i_b / (p["kv"] * p["kr"])
    assert v_star < V
    assert phys.total == pytest.approx(accel + p["Ra"] * i_b**2 * v_star / (2 * A), rel=1e-9)


def test_shared_bus_never_draws_more(arm):
    from ptpopt.energy import EnergyModel

    T = 0.8
    traj = Trajectory(
        arm.joint_names,
        (
            Trapezoid(-0.5, 1.5, T, T / 3),
            SumLaw(Trapezoid(1.8, -0.9, T, T / 3), DoubleTrapezoid(T, 0.35, 1.5, 1 / 3)),
        ),
    )
    per_motor = energy(arm, traj)
    bus = energy(arm, traj, model=EnergyModel(bus="shared"))
    assert bus.total <= per_motor.total
    assert per_motor.total == pytest.approx(sum(j.total for j in per_motor.joints), rel=1e-12)
    with pytest.raises(ptpopt.InvalidInputError, match="bus"):
        EnergyModel(bus="ac")


def test_search_with_armature_inductance_runs_and_agrees_with_energy():
    """La > 0 (documented, no bundled arm has it): the batched search used to raise
    'cannot reshape array' in the current-jump term (found by dev/contract/fuzz.py)."""
    import dataclasses

    import ptpopt
    from ptpopt.paper import TABLE4, case_robot_and_move

    _, q0, q1 = case_robot_and_move(TABLE4[0])
    base = ptpopt.load_robot("planar_2r")
    drives = {n: dataclasses.replace(d, inductance=5e-3) for n, d in base.drives.items()}
    robot = ptpopt.load_robot("planar_2r", drives=drives)
    res = ptpopt.optimize(robot, q0, q1)
    assert res.success and res.energy_opt < res.energy_ref
    # the inductive energy is there, and the search's batched path (per-piece states,
    # fixed nodes) gives the reported (adaptive energy()) value of the returned motion
    assert any(abs(j.inductive) > 0 for j in res.breakdown_opt.joints)
    from ptpopt.optimize.double_trapezoid.search import BatchObjective
    from ptpopt.problem import build_problem

    obj = BatchObjective(build_problem(robot, q0, q1))
    p = res.parameters[0]
    batched = obj.energy_ah(np.array([[p.alpha]]), np.array([[p.h1]]), 16)[0]
    assert batched == pytest.approx(res.energy_opt, rel=1e-6)
