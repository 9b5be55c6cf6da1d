"""Joint friction: the drive fields, their sources, the energy and the search.

The truth is :mod:`tests.independent`: friction read from the ``Drive``
fields by name, speed zeros found by bisection on the trajectory, a dense
trapezoid rule. Nothing of ``ptpopt.energy`` is used there.
"""

from __future__ import annotations

import dataclasses
import importlib
import textwrap

import numpy as np
import pytest

import ptpopt
from ptpopt.energy import energy, piecewise_energy, subdivision
from ptpopt.energy.electrical import DriveArrays, friction_slope, friction_torque
from ptpopt.exceptions import DriveError
from ptpopt.model.drives import Drive
from ptpopt.model.loader import load_robot
from ptpopt.paper import TABLE4, case_robot_and_move
from ptpopt.problem import build_problem

from ..independent import dense_energies
from ..independent import friction as independent_friction

integrate = importlib.import_module("ptpopt.energy.integrate")

CONTRACT = 1e-6
"""Largest error of a reported energy, relative to the reference's energy."""

PAPER_2R_MOVE = ([-0.68, 1.91], [1.07, 1.32])


def with_friction(robot, b=0.0, c=0.0, sigmoid=(0.0, 0.0, 0.0), joints=None):
    """``robot`` with the same drives plus friction on ``joints`` (default all)."""
    joints = robot.joint_names if joints is None else joints
    p1, p2, p3 = sigmoid
    drives = {
        n: dataclasses.replace(
            d,
            viscous_friction=b if n in joints else 0.0,
            coulomb_friction=c if n in joints else 0.0,
            sigmoid_friction=p1 if n in joints else 0.0,
            sigmoid_slope=p2 if n in joints else 0.0,
            sigmoid_offset=p3 if n in joints else 0.0,
        )
        for n, d in robot.drives.items()
    }
    return load_robot(robot.source, drives=drives)


@pytest.fixture(scope="module")
def arm():
    return load_robot("planar_2r")


def reversing_trajectory(robot):
    """The paper's 2R move with joint 2 driven back through zero inside a piece."""
    prob = build_problem(robot, *PAPER_2R_MOVE)
    (free,) = prob.free
    alpha = np.array([0.3 * prob.duration])
    lb, _ = prob.h1_bounds(prob.free, alpha[None])
    traj = prob.trajectory(alpha, np.array([0.9 * float(lb.ravel()[0])]))
    tb = traj.breakpoints
    _, v, _ = traj.at_time(tb)
    # a reversal strictly inside a piece: the speed changes sign between two breakpoints
    assert np.any(v[:-1, free] * v[1:, free] < 0)
    return prob, traj


# -- drive fields and sources ------------------------------------------------------------


@pytest.mark.parametrize(
    "field", ["viscous_friction", "coulomb_friction", "sigmoid_friction", "sigmoid_slope"]
)
def test_negative_friction_is_refused(field):
    with pytest.raises(DriveError, match=field):
        Drive(100, 1e-5, 0.1, 1.0, **{field: -1.0})


def test_nan_sigmoid_offset_is_refused():
    with pytest.raises(DriveError, match="sigmoid_offset must be finite"):
        Drive(100, 1e-5, 0.1, 1.0, sigmoid_offset=float("nan"))


def _urdf_with_dynamics(tmp_path, damping="0.7", friction="1.5"):
    src = load_robot("planar_2r").source.read_text()
    dyn = f'<dynamics damping="{damping}" friction="{friction}"/>'
    out = src.replace(
        '<joint name="joint1" type="revolute">', f'<joint name="joint1" type="revolute">{dyn}'
    )
    assert out != src
    path = tmp_path / "arm.urdf"
    path.write_text(out)
    return path


def test_urdf_dynamics_are_read_as_friction_with_their_source(tmp_path):
    robot = load_robot(_urdf_with_dynamics(tmp_path))
    d = robot.drives["joint1"]
    assert (d.viscous_friction, d.coulomb_friction) == (0.7, 1.5)
    assert "<dynamics damping>" in d.source("viscous_friction")
    assert "<dynamics friction>" in d.source("coulomb_friction")
    assert robot.drives["joint2"].viscous_friction == 0.0


def test_friction_from_urdf_dynamics_alone_is_flagged(tmp_path):
    """A URDF's <dynamics> is often a simulator's value: used, but the output says so."""
    from ..cli_run import ptpopt as run_cli

    urdf = _urdf_with_dynamics(tmp_path)
    res = ptpopt.optimize(load_robot(urdf), *PAPER_2R_MOVE)
    assert res.friction_guessed == ("joint1",) and res.friction_unknown == ("joint2",)
    assert "the friction of joint1 is the URDF's <dynamics>" in res.summary()
    p = run_cli("info", str(urdf))
    assert p.returncode == 0 and "the friction of joint1 is the URDF's <dynamics>" in p.stdout
    # a sidecar's own friction is not a guess
    side = tmp_path / "d.toml"
    side.write_text("[drives.joint1]\nviscous_friction = 2.0\ncoulomb_friction = 1.0\n")
    assert ptpopt.optimize(load_robot(urdf, drives=side), *PAPER_2R_MOVE).friction_guessed == ()


def test_sidecar_friction_beats_urdf_dynamics(tmp_path):
    side = tmp_path / "d.toml"
    side.write_text(
        textwrap.dedent(
            """
            [drives.joint1]
            viscous_friction = 2.0
            [drives.joint1.sources]
            viscous_friction = "data sheet"
            """
        )
    )
    robot = load_robot(_urdf_with_dynamics(tmp_path), drives=side)
    d = robot.drives["joint1"]
    assert d.viscous_friction == 2.0 and d.source("viscous_friction") == "data sheet"
    assert d.coulomb_friction == 1.5  # the URDF's, not overridden


def test_bad_urdf_dynamics_number(tmp_path):
    with pytest.raises(ptpopt.exceptions.URDFError, match="joint1.*dynamics damping='x'"):
        load_robot(_urdf_with_dynamics(tmp_path, damping="x"))


def test_user_default_beats_a_urdf_placeholder_reduction(tmp_path):
    """default_drive (typed by the user) wins over <mechanicalReduction>1 and says so."""
    src = load_robot("planar_2r").source.read_text()
    assert "mechanicalReduction" in src
    import re

    out = re.sub(
        r"<mechanicalReduction>[^<]*</mechanicalReduction>",
        "<mechanicalReduction>1</mechanicalReduction>",
        src,
    )
    out = re.sub(r"<ptpopt:drive [^>]*/>", "", out)
    path = tmp_path / "placeholder.urdf"
    path.write_text(out)
    default = {"gear_ratio": 100, "rotor_inertia": 1e-5, "torque_constant": 0.1, "resistance": 1.0}
    robot = load_robot(path, default_drive=default)
    d = robot.drives["joint1"]
    assert d.gear_ratio == 100
    assert "over URDF <transmission> mechanicalReduction = 1" in d.source("gear_ratio")


def test_info_shows_friction_and_warns_without_data():
    from ..cli_run import ptpopt as run_cli

    p = run_cli("info", "planar_2r")
    assert p.returncode == 0, p.stderr
    assert "viscous_friction" in p.stdout and "coulomb_friction" in p.stdout
    assert "no friction data for these joints: joint1, joint2" in p.stdout


# -- the friction torque -------------------------------------------------------------------


def test_friction_torque_matches_the_independent_form_and_its_slope(arm):
    robot = with_friction(arm, b=0.3, c=0.8, sigmoid=(0.5, 8.0, 0.04))
    drv = DriveArrays.of(robot)
    v = np.linspace(-2, 2, 41)[:, None] * np.ones((1, 2))
    v[20] = 0.0
    tf = friction_torque(v, drv, axis=-1)
    assert np.allclose(tf, independent_friction(robot, v), rtol=0, atol=1e-14)
    assert np.all(tf[20] == 0.0)  # no friction at rest
    h = 1e-6
    num = (friction_torque(v + h, drv, axis=-1) - friction_torque(v - h, drv, axis=-1)) / (2 * h)
    moving = np.abs(v[:, 0]) > 1e-3
    assert np.allclose(friction_slope(v, drv, axis=-1)[moving], num[moving], rtol=1e-6)


# -- the energy ----------------------------------------------------------------------------


@pytest.mark.parametrize(
    "b, c, sigmoid",
    [
        (0.4, 0.0, (0, 0, 0)),
        (0.0, 1.2, (0, 0, 0)),
        (0.4, 1.2, (0, 0, 0)),
        (0.1, 0.3, (0.8, 9.0, 0.03)),
    ],
)
def test_energy_with_friction_matches_an_independent_integration(arm, b, c, sigmoid):
    robot = with_friction(arm, b, c, sigmoid)
    prob, traj = reversing_trajectory(robot)
    for t in (prob.reference, traj):
        e = energy(robot, t)
        truth = dense_energies(robot, t)
        e_ref = energy(robot, prob.reference).total
        assert abs(e.total - truth["per_motor"]) <= CONTRACT * e_ref
        assert np.allclose(
            [j.total for j in e.joints], truth["joints"], rtol=0, atol=CONTRACT * e_ref
        )


def test_friction_column_is_the_work_against_friction(arm):
    robot = with_friction(arm, b=0.4, c=1.2)
    _, traj = reversing_trajectory(robot)
    e = energy(robot, traj)
    t = np.linspace(0, traj.duration, 400001)
    _, v, _ = traj.at_time(t)
    eta = np.array([robot.drives[n].efficiency for n in robot.joint_names])
    dense = np.trapezoid(independent_friction(robot, v) * v / eta, t, axis=0)
    assert np.allclose([j.friction for j in e.joints], dense, rtol=1e-6)
    assert all(j.friction > 0 for j in e.joints)


def test_batched_rule_integrates_across_a_coulomb_step_inside_a_piece(arm, monkeypatch):
    """The search's fixed rule on the laws' own pieces (not cut at the zero) is exact."""
    robot = with_friction(arm, b=0.0, c=10.0)
    _, traj = reversing_trajectory(robot)
    edges = np.unique(np.concatenate([traj.breakpoints, subdivision(robot, traj.duration)]))

    def fixed():
        return float(piecewise_energy(robot, edges[None], traj.at_time)["drawn"][0])

    exact = energy(robot, traj).total
    err_cut = abs(fixed() - exact)
    assert err_cut <= CONTRACT * exact
    monkeypatch.setattr(integrate, "_split_coulomb_steps", lambda *a, **k: None)
    err_uncut = abs(fixed() - exact)
    assert err_uncut > 100 * max(err_cut, 1e-12 * exact)  # what the cut is worth here


def test_zero_friction_is_bit_identical(arm):
    """Friction fields at 0 run the frictionless model: the same numbers to the last bit."""
    robot = with_friction(arm)
    assert not DriveArrays.of(robot).has_friction
    prob, traj = reversing_trajectory(arm)
    assert energy(robot, traj).total == energy(arm, traj).total


def test_paper_cases_keep_zero_friction_and_their_energies():
    """The paper's arm has no friction data; Table 4's reference energies are its own."""
    for case in TABLE4:
        robot, q0, q1 = case_robot_and_move(case)
        assert not any(d.has_friction for d in robot.drives.values())
        prob = build_problem(robot, q0, q1)
        e = energy(robot, prob.reference)
        assert all(j.friction == 0.0 for j in e.joints)


# -- the search ----------------------------------------------------------------------------


@pytest.mark.parametrize("law", ["double-trapezoid", "piecewise-linear"])
def test_search_with_friction_beats_the_frictionless_optimum_under_friction(arm, law):
    """Optimising with friction is never worse, under friction, than ignoring it."""
    robot = with_friction(arm, b=0.5, c=1.0)
    q0, q1 = PAPER_2R_MOVE
    res_f = ptpopt.optimize(robot, q0, q1, law=law)
    res_0 = ptpopt.optimize(arm, q0, q1, law=law)
    assert res_f.success
    assert res_f.energy_opt <= res_f.energy_ref
    e_ref = res_f.energy_ref
    blind = energy(robot, res_0.optimal, atol=1e-9 * e_ref).total
    assert res_f.energy_opt <= blind + CONTRACT * e_ref
    assert res_f.friction_unknown == () and res_0.friction_unknown == ("joint1", "joint2")
    assert res_f.friction_loss_ref > 0
    d = res_f.to_dict()
    assert d["friction_loss_opt"] == res_f.friction_loss_opt and d["friction_unknown"] == []
    assert "friction loss: reference" in res_f.summary()


def test_transcription_sees_friction_fast_search_and_bound(arm):
    """The NLP (fast search and bound) carries friction; the bound stays below the optimum."""
    from ptpopt.bound import energy_bound
    from ptpopt.optimize import PiecewiseLinearOptions

    robot = with_friction(arm, b=0.5, c=1.0, sigmoid=(0.3, 10.0, 0.02))
    q0, q1 = PAPER_2R_MOVE
    fast = ptpopt.optimize(
        robot, q0, q1, law="piecewise-linear", law_options=PiecewiseLinearOptions(search="fast")
    )
    assert fast.success and fast.options["fast_search_used"]
    assert fast.energy_opt < fast.energy_ref
    bound = energy_bound(robot, q0, q1, variant="a")
    frictionless = energy_bound(arm, q0, q1, variant="a")
    assert bound.energy <= fast.energy_opt
    # friction costs energy the frictionless bound does not count
    assert bound.energy > frictionless.energy + 1.0


def test_peak_current_across_a_coulomb_step_is_the_sampled_one(arm):
    """The reported peak current at a speed reversal is the true one (no overshoot
    from a polynomial across the Coulomb step): the drive-limit checks use it."""
    robot = with_friction(arm, b=0.0, c=10.0)
    _, traj = reversing_trajectory(robot)
    e = energy(robot, traj)
    t = np.unique(np.concatenate([np.linspace(0, traj.duration, 200001), traj.breakpoints]))
    q, v, a = traj.at_time(t)
    ds = [robot.drives[n] for n in robot.joint_names]
    per = np.array([1 / (d.efficiency * d.gear_ratio * d.torque_constant) for d in ds])
    cur = (robot.inverse_dynamics(q, v, a) + independent_friction(robot, v)) * per
    sampled = np.abs(cur).max(axis=0)
    reported = np.array([j.peak_current for j in e.joints])
    assert np.all(reported >= sampled * (1 - 1e-6)), (reported, sampled)
    # a sample takes one side of a step (a breakpoint, a speed zero), the report both
    assert np.all(reported <= sampled * (1 + 1e-4)), (reported, sampled)


PANDA_FRICTION_MOVE = (
    # dev/bench/friction_savings.py --arms panda --seed 11, move 6: without the frictionless
    # optimum among its starts the friction search returned 36.70 J against 35.72 J
    (-0.22250741237032745, -0.39278083022501775, 0.8570523433307591, -2.3993283996811936,
     -1.5039110149829675, 1.650433022853535, -0.886246806848667),
    (1.2002644073795572, 0.5115090595999696, 0.15921468667651495, -1.2799503036185227,
     0.6685083069578754, 2.5032460105270498, 1.4863239295479207),
)  # fmt: skip


@pytest.mark.slow
def test_panda_friction_search_never_loses_to_the_frictionless_optimum():
    """The Panda's identified friction: the friction search keeps the frictionless basin."""
    robot = load_robot("panda")
    q0, q1 = PANDA_FRICTION_MOVE
    aware = ptpopt.optimize(robot, q0, q1)
    blind = ptpopt.optimize(load_robot("panda", friction=False), q0, q1)
    e_ref = aware.energy_ref
    under_friction = energy(robot, blind.optimal, atol=1e-9 * e_ref).total
    assert aware.energy_opt <= under_friction + CONTRACT * e_ref, (aware.energy_opt, under_friction)


@pytest.mark.parametrize("bus", ["per-motor", "shared"])
@pytest.mark.parametrize("recovery", [0.0, 0.5])
@pytest.mark.parametrize("gravity", [False, True])
@pytest.mark.parametrize(
    "kind",
    [(0.4, 0.0, (0, 0, 0)), (0.0, 1.5, (0, 0, 0)), (0.2, 0.6, (0.8, 9.0, 0.03))],
    ids=["viscous", "coulomb", "all"],
)
def test_every_energy_model_with_friction(bus, recovery, gravity, kind):
    """Friction x bus x recovery x gravity against the dense reference (no inductance:
    with La > 0 and a Coulomb step the model's current jump is not checked here)."""
    from ptpopt.energy import EnergyModel

    arm = load_robot("planar_2r", gravity=gravity)
    robot = with_friction(arm, *kind)
    _, traj = reversing_trajectory(robot)
    d = dense_energies(robot, traj)
    pos = d["shared"] if bus == "shared" else d["per_motor"]
    expect = pos - recovery * (pos - d["net"])
    got = energy(robot, traj, model=EnergyModel(bus=bus, recovery=recovery))
    assert abs(got.total - expect) <= CONTRACT * energy(robot, traj).total
