"""Tests of the PNG figures (ptpopt.outputs.plots)."""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError
from ptpopt.optimize import optimize
from ptpopt.outputs.plots import cumulative_energy, motor_power, write_plots, write_plots_cases

Q_START = [-0.680, 1.911]  # paper case (a), righty
Q_GOAL = [1.066, 1.318]
ENERGY_RTOL = 1e-4  # sampled trapezoid vs the optimiser's piecewise quadrature
PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def case_a():
    robot = ptpopt.load_robot("planar_2r", gravity=True)
    return robot, optimize(robot, Q_START, Q_GOAL)


def _check_png(path):
    from PIL import Image

    assert path.read_bytes()[:8] == PNG_MAGIC
    img = np.asarray(Image.open(path).convert("L")).astype(float)
    assert min(img.shape) > 200
    assert img.std() > 5  # not a blank page
    assert (img < 128).mean() > 0.005  # some dark ink: lines, labels


def test_write_plots(case_a, tmp_path):
    robot, res = case_a
    paths = write_plots(robot, res, tmp_path / "plots")
    names = [p.name for p in paths]
    assert names == ["velocity.png", "power.png", "energy.png", "path.png", "overview.png"]
    for p in paths:
        assert p.is_file()
        _check_png(p)


def test_power_integrates_to_result_energy(case_a):
    robot, res = case_a
    for traj, energy in ((res.reference, res.energy_ref), (res.optimal, res.energy_opt)):
        t, p = motor_power(robot, traj)
        assert p.shape == (len(t), robot.n_joints)
        e = cumulative_energy(t, p)
        assert e[0] == 0 and np.all(np.diff(e) >= 0)
        assert e[-1] == pytest.approx(energy, rel=ENERGY_RTOL)


def test_power_at_rest_is_copper_loss(case_a):
    robot, res = case_a
    t, p = motor_power(robot, res.reference, samples=3)
    q0, v0, a0 = res.reference.at_time(0.0)
    assert np.all(v0 == 0)  # at rest: no back-EMF term, P = Ra i^2
    tau = robot.inverse_dynamics(q0, v0, a0)
    assert np.any(np.abs(tau - robot.gravity_torque(q0)) > 1e-3)  # inertia counts too
    d = [robot.drives[n] for n in robot.joint_names]
    i = tau / np.array([x.efficiency * x.gear_ratio * x.torque_constant for x in d])
    np.testing.assert_allclose(p[0], np.array([x.resistance for x in d]) * i**2, rtol=1e-9)


def test_write_plots_cases(case_a, tmp_path):
    robot, res = case_a
    paths = write_plots_cases([("(a) first", robot, res), ("(a) again", robot, res)], tmp_path)
    assert (tmp_path / "a_first" / "overview.png") in paths
    assert (tmp_path / "a_again" / "velocity.png") in paths
    for name in ("cases_energy.png", "cases_paths.png"):
        assert tmp_path / name in paths
        _check_png(tmp_path / name)


def test_bad_input(case_a, tmp_path):
    robot, res = case_a
    with pytest.raises(InvalidInputError, match="Result"):
        write_plots(robot, object(), tmp_path)
    with pytest.raises(InvalidInputError, match="samples"):
        motor_power(robot, res.optimal, samples=2)
    with pytest.raises(InvalidInputError, match="empty"):
        write_plots_cases([], tmp_path)
