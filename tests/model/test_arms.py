"""Bundled example-robot-data arms: registry, offline loading, drive sidecars."""

from __future__ import annotations

import socket
import sys

import numpy as np
import pytest
from lxml import etree

from ptpopt import load_robot
from ptpopt.exceptions import DriveError
from ptpopt.model.library import (
    ArmSpec,
    arm_spec,
    arm_spec_for_urdf,
    bundled_arm_names,
    example_robot_data_dir,
    robots_dir,
)

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

EXPECTED = {"ur3": 6, "ur5": 6, "ur10": 6, "panda": 7, "xarm7": 7, "kinova": 6, "z1": 6}


def _arm_params() -> list:
    return list(EXPECTED)


def _load(name: str):
    spec = arm_spec(name)
    assert spec is not None
    return spec, load_robot(spec.urdf, drives=spec.sidecar, lock=spec.lock)


def test_registry_names_and_specs() -> None:
    assert set(EXPECTED) <= set(bundled_arm_names())
    for name in bundled_arm_names():
        spec = arm_spec(name)
        assert isinstance(spec, ArmSpec)
        assert spec.name == name
        assert spec.urdf.is_file() and spec.urdf.is_relative_to(example_robot_data_dir())
        assert spec.srdf is None or spec.srdf.is_file()
        assert spec.sidecar == robots_dir() / f"{name}.drives.toml"
        assert arm_spec_for_urdf(spec.urdf) == spec


def test_unknown_name_is_none() -> None:
    assert arm_spec("ur5e_does_not_exist") is None
    assert arm_spec_for_urdf(robots_dir() / "planar_2r.urdf") is None


@pytest.fixture
def no_network(monkeypatch: pytest.MonkeyPatch) -> None:
    """Any attempt to open a socket or resolve a name fails the test."""

    def refuse(*args: object, **kwargs: object) -> None:
        raise AssertionError("ptpopt tried to use the network")

    monkeypatch.setattr(socket, "socket", refuse)
    monkeypatch.setattr(socket, "create_connection", refuse)
    monkeypatch.setattr(socket, "getaddrinfo", refuse)
    example_robot_data_dir.cache_clear()  # redo the lookup with the network off
    yield
    example_robot_data_dir.cache_clear()


def test_no_network_fixture_can_fail(no_network: None) -> None:
    with pytest.raises(AssertionError, match="network"):
        socket.create_connection(("example.org", 80))


@pytest.mark.parametrize("name", _arm_params())
def test_load_offline(name: str, no_network: None) -> None:
    spec, robot = _load(name)
    assert robot.n_joints == EXPECTED[name]
    per_joint = tomllib.loads(spec.sidecar.read_text())["drives"]
    assert set(robot.joint_names) == set(per_joint)
    assert not set(spec.lock) & set(robot.joint_names)
    robot.check_within_limits(spec.home, "home")
    # dynamics work: gravity torques finite, mass matrix positive definite
    assert np.all(np.isfinite(robot.gravity_torque(spec.home)))
    assert np.all(np.linalg.eigvalsh(robot.mass_matrix(spec.home)) > 0)


def test_ur5_sidecar_values_spot_check() -> None:
    _, robot = _load("ur5")
    d = robot.drives["shoulder_pan_joint"]
    assert (d.gear_ratio, d.rotor_inertia, d.torque_constant) == (101, 7e-5, 0.13)
    assert (d.resistance, d.efficiency, d.motor_speed_limit) == (0.3, 0.9, 318.2)
    assert (d.peak_torque, d.max_current, d.bus_voltage) == (1.65, 12.7, 48)
    w = robot.drives["wrist_3_joint"]
    assert (w.rotor_inertia, w.torque_constant, w.peak_torque) == (1e-5, 0.05, 0.308)
    np.testing.assert_allclose(robot.velocity_limit, [3.15, 3.15, 3.15, 3.2, 3.2, 3.2])


@pytest.mark.parametrize("name", _arm_params())
def test_sidecar_values_are_the_file_values(name: str) -> None:
    spec, robot = _load(name)
    data = tomllib.loads(spec.sidecar.read_text())
    for joint, values in data["drives"].items():
        merged = {**data.get("defaults", {}), **values}
        merged.pop("sources", None)  # where the numbers come from, not numbers
        for key, value in merged.items():
            assert getattr(robot.drives[joint], key) == pytest.approx(value), (joint, key)


@pytest.mark.parametrize("name", list(EXPECTED))
def test_sidecar_is_consistent_with_the_urdf(name: str) -> None:
    spec = arm_spec(name)
    assert spec is not None
    text = spec.sidecar.read_text()
    assert "ILLUSTRATIVE VALUES, NOT MANUFACTURER DATA, except where" in text
    assert "drives=" in text  # says how to supply your own
    data = tomllib.loads(text)
    defaults = data["defaults"]
    urdf = etree.parse(str(spec.urdf)).getroot()
    for joint, values in data["drives"].items():
        d = {**defaults, **values}
        (j,) = [el for el in urdf.findall("joint") if el.get("name") == joint]
        vel = float(j.find("limit").get("velocity"))
        effort = float(j.find("limit").get("effort"))
        kr = d["gear_ratio"]
        # motor speed = URDF joint speed x gear ratio (rounded up to 0.1 rad/s)
        assert vel * kr - 1e-9 <= d["motor_speed_limit"] < vel * kr + 0.1 + 1e-9, joint
        joint_peak = d["peak_torque"] * kr * d["efficiency"]
        if not name.startswith("ur"):  # UR arms: UR's published torques, test_drive_sources.py
            assert joint_peak == pytest.approx(effort, rel=5e-3), joint
        assert d["max_current"] == pytest.approx(d["peak_torque"] / d["torque_constant"], rel=5e-3)
        emf = d["torque_constant"] * d["motor_speed_limit"]
        assert emf + d["resistance"] * d["max_current"] <= d["bus_voltage"], joint
        assert 0.85 <= d["efficiency"] <= 0.95


def test_missing_drive_names_the_joint(tmp_path) -> None:
    spec = arm_spec("ur5")
    assert spec is not None
    text = spec.sidecar.read_text()
    start = text.index("[drives.elbow_joint]")
    end = text.index("[drives.wrist_1_joint]")
    broken = tmp_path / "ur5_no_elbow.drives.toml"
    broken.write_text(text[:start] + text[end:])
    with pytest.raises(DriveError) as info:
        load_robot(spec.urdf, drives=broken, lock=spec.lock)
    assert info.value.joint == "elbow_joint"
    assert "elbow_joint" in str(info.value)


def test_z1_without_lock_gripper_rule_locks_gripper() -> None:
    spec = arm_spec("z1")
    assert spec is not None
    robot = load_robot(spec.urdf, drives=spec.sidecar)
    assert robot.gripper_locked == ("jointGripper",) and robot.n_joints == 6
    # kept with free=, the gripper needs drive data the sidecar does not have
    with pytest.raises(DriveError) as info:
        load_robot(spec.urdf, drives=spec.sidecar, free=["jointGripper"])
    assert info.value.joint == "jointGripper"


@pytest.mark.parametrize("name", list(EXPECTED))
def test_load_robot_by_bundled_name(name):
    robot = load_robot(name)
    spec = arm_spec(name)
    assert robot.name == name and robot.n_joints == EXPECTED[name]
    assert set(robot.locked) == set(spec.lock)
    assert robot.source == spec.urdf
