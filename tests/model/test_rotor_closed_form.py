"""The folded rotor model against the rotors as bodies of their own, and the paper.

``rotor_model="exact"`` folds each rotor into a rotor-free model (an axial
inertia on the joint's body and on its parent's, and an armature; see
:mod:`ptpopt.model.rotors`). It must give the inverse dynamics of the direct
form (rotor links on mimic joints, :func:`rotor_body_model`) to 1e-10 of the
torque scale, on every bundled arm, on random 3D chains, on chains picked out
of larger URDFs, and the paper's closed form (eqs. 4-9). The last tests check
that these comparisons fail when one of the folded terms is dropped.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ptpopt
from ptpopt.model import rotors
from ptpopt.model.library import example_robot_data_dir
from ptpopt.model.rotors import rotor_body_model

from .test_robot import closed_form

RTOL = 1e-10
"""Agreement required, relative to the largest torque of the samples."""

ARMS = ("planar_2r", "ur3", "ur5", "ur10", "panda", "kinova", "xarm7", "z1")
DRIVE = dict(
    gear_ratio=100, rotor_inertia=1e-5, torque_constant=0.1, resistance=1.0, motor_speed_limit=300.0
)


def _states(robot, n=200, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(robot.lower, -3.0), np.minimum(robot.upper, 3.0)
    q = rng.uniform(lo, hi, (n, robot.n_joints))
    v = rng.uniform(-3.0, 3.0, (n, robot.n_joints))
    a = rng.uniform(-20.0, 20.0, (n, robot.n_joints))
    return q, v, a


def _reference(model, q, v, a):
    data = model.createData()
    return np.array([pin.rnea(model, data, *s) for s in zip(q, v, a, strict=True)])


def torque_error(robot, model=None, seed=0):
    """Max |tau - tau_ref| / max |tau_ref| over random states (gravity, v, a all on)."""
    q, v, a = _states(robot, seed=seed)
    ref = _reference(rotor_body_model(robot), q, v, a)
    tau = robot.inverse_dynamics(q, v, a) if model is None else _reference(model, q, v, a)
    return np.max(np.abs(tau - ref)) / np.max(np.abs(ref))


def mass_matrix_error(robot, seed=1):
    ref = rotor_body_model(robot)
    data = ref.createData()
    q, _, _ = _states(robot, n=30, seed=seed)
    worst = 0.0
    for qk in q:
        M_ref = pin.crba(ref, data, qk)
        M_ref = np.triu(M_ref) + np.triu(M_ref, 1).T
        worst = max(worst, np.max(np.abs(robot.mass_matrix(qk) - M_ref)) / np.max(np.abs(M_ref)))
    return worst


@pytest.mark.parametrize("name", ARMS)
def test_bundled_arms_match_the_rotor_bodies(name):
    robot = ptpopt.load_robot(name)
    # the folded model has no rotor joints; the reference has one per revolute joint
    assert robot.model.njoints == robot.n_joints + 1
    assert rotor_body_model(robot).njoints == 2 * robot.n_joints + 1
    assert torque_error(robot) < RTOL
    assert mass_matrix_error(robot) < RTOL


@pytest.mark.parametrize("n", [3, 4, 5, 6, 7])
def test_random_chains_match_the_rotor_bodies(chain_factory, n):
    for seed in (n, 100 + n):
        robot = chain_factory(n, seed)
        assert torque_error(robot, seed=seed) < RTOL
        assert mass_matrix_error(robot, seed=seed) < RTOL


@pytest.mark.parametrize(
    "urdf, chain, lock",
    [
        # BASE rotated, two joints locked upstream: rotors on a re-rooted, merged tree
        ("tiago_description/robots/tiago.urdf", ("arm_2_link", "arm_7_link"), {"arm_1_joint": 0.4}),
        ("talos_data/robots/talos_reduced.urdf", ("torso_2_link", "arm_left_7_link"), {}),
    ],
)
def test_chains_of_larger_urdfs_match_the_rotor_bodies(urdf, chain, lock):
    robot = ptpopt.load_robot(
        example_robot_data_dir() / urdf, chain=chain, lock=lock, default_drive=DRIVE
    )
    assert torque_error(robot) < RTOL


def test_paper_closed_form_with_rotor_coupling():
    """Eqs. (4)-(9): m11 holds Im2, m12 holds kr2 Im2 (motor 2 rides on link 1)."""
    robot = ptpopt.load_robot("planar_2r")
    q, v, a = _states(robot, n=100, seed=3)
    tau = robot.inverse_dynamics(q, v, a)
    for k in range(len(q)):
        M, _, _, tau_cf = closed_form(q[k], v[k], a[k])
        assert np.max(np.abs(tau[k] - tau_cf)) / np.max(np.abs(tau_cf)) < RTOL
        assert np.max(np.abs(robot.mass_matrix(q[k]) - M)) / np.max(np.abs(M)) < RTOL


# --- the comparisons above can fail: drop one folded term at a time


def _folded_without(name, monkeypatch, drop):
    """The exact model of ``name`` with one folded term left out (gear ratios > 1:
    the parent's share ``(1 - kr) Im`` is then the negative one)."""
    add, fold = rotors._add_axial_inertia, rotors.fold_rotors

    def skipping(model, body, axis, value):
        if not ((drop == "parent" and value < 0) or (drop == "child" and value > 0)):
            add(model, body, axis, value)

    def folding(model, joints, actuated, drives):
        fold(model, joints, actuated, drives)
        if drop == "armature":
            for jname in rotors.revolute_rotors(joints, actuated):
                model.armature[model.joints[model.getJointId(jname)].idx_v] = 0.0

    monkeypatch.setattr(rotors, "_add_axial_inertia", skipping)
    monkeypatch.setattr("ptpopt.model.loader.fold_rotors", folding)
    robot = ptpopt.load_robot(name)
    assert all(robot.drives[j].gear_ratio > 1 for j in robot.joint_names)
    return robot


@pytest.mark.parametrize("drop", ["parent", "child", "armature"])
@pytest.mark.parametrize("name", ["planar_2r", "ur5"])
def test_each_folded_term_is_needed(name, drop, monkeypatch):
    wrong = _folded_without(name, monkeypatch, drop)
    monkeypatch.undo()
    assert torque_error(wrong) > 1e-6
    if name == "planar_2r":
        assert not _matches_closed_form(wrong)


def _matches_closed_form(robot):
    q, v, a = _states(robot, n=20, seed=4)
    tau = robot.inverse_dynamics(q, v, a)
    return all(
        np.max(np.abs(tau[k] - closed_form(q[k], v[k], a[k])[3])) < RTOL * np.max(np.abs(tau[k]))
        for k in range(len(q))
    )


def test_gyroscopic_torque_is_checked(chain_factory):
    """With a = 0 only gravity and the velocity terms remain: the rotor spin's share
    (kr Im qdot_j (w_parent x axis)) is seen by the comparison."""
    robot = chain_factory(5, 3)
    arm = chain_factory(5, 3, rotor_model="armature")
    q, v, _ = _states(robot, n=50, seed=5)
    a = np.zeros_like(q)
    ref = _reference(rotor_body_model(robot), q, v, a)
    exact = robot.inverse_dynamics(q, v, a)
    scale = np.max(np.abs(ref))
    assert np.max(np.abs(exact - ref)) / scale < RTOL
    # the armature model misses those terms by far more than the tolerance
    assert np.max(np.abs(arm.inverse_dynamics(q, v, a) - ref)) / scale > 1e3 * RTOL


def test_fold_rotors_leaves_prismatic_joints_alone(tmp_path):
    """Prismatic joints keep the reflected inertia as armature (no rotor body)."""
    urdf = tmp_path / "rp.urdf"
    urdf.write_text(
        """<robot name="rp" xmlns:ptpopt="urn:ptpopt:drive">
<link name="base"/>
<link name="l1"><inertial><mass value="2"/><inertia ixx="0.01" iyy="0.02" izz="0.03"
 ixy="0" ixz="0" iyz="0"/></inertial></link>
<link name="l2"><inertial><origin xyz="0.1 0 0"/><mass value="1"/><inertia ixx="0.01"
 iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
 <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="10"/></joint>
<joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
 <origin xyz="0.2 0 0"/><axis xyz="1 0 0"/><limit lower="0" upper="0.5" velocity="1"
 effort="10"/></joint>
</robot>"""
    )
    robot = ptpopt.load_robot(urdf, default_drive=DRIVE)
    assert robot.model.armature[1] == pytest.approx(100**2 * 1e-5)
    assert robot.model.armature[0] == pytest.approx(100 * 99 * 1e-5)
    assert torque_error(robot) < RTOL
