"""Inputs from the ecosystem (issue 14): Drake's tags, Pinocchio's SRDF rotor parameters,
xacro files, MoveIt's joint_limits.yaml.

The reference is the bundled ``planar_2r``: the same arm written in another
format must give the same drives and the same optimised energies.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pinocchio as pin
import pytest

import ptpopt
from ptpopt import InvalidInputError
from ptpopt.exceptions import DriveError, UnknownJointError, URDFError
from ptpopt.model.xacro_files import find_package

from ..cli_run import MOVE, one_error_line
from ..cli_run import ptpopt as run_cli
from ..conftest import paper_move, require

ROBOTS = Path(__file__).resolve().parents[2] / "robots"
DATA = Path(__file__).resolve().parents[1] / "data"
XACRO = DATA / "planar_2r.urdf.xacro"
PACKAGES = DATA / "packages"

ELECTRICAL = """
[drives.{j}]
torque_constant = 1.5      # [N m/A]
back_emf_constant = 1.5    # [V s/rad]
resistance = 1.5           # [ohm]
inductance = 0.0           # [H]
efficiency = 1.0
motor_speed_limit = 418.87902047863906  # [rad/s], motor side
"""
"""The bundled arm's electrical data per joint, without rotor inertia and gear ratio."""

DRAKE_ACTUATOR = (
    '<actuator name="{m}"><drake:rotor_inertia value="{im}"/>'
    '<drake:gear_ratio value="{kr}"/></actuator>'
)


def bundled_text() -> str:
    return (ROBOTS / "planar_2r.urdf").read_text()


def without_drive_data(text: str) -> str:
    """The bundled URDF with neither ``<mechanicalReduction>`` nor ``<ptpopt:drive>``."""
    text, n = re.subn(r"<ptpopt:drive .*?/>", "", text, flags=re.DOTALL)
    assert n == 2
    for k in (1, 2):
        old = f'<actuator name="motor{k}"><mechanicalReduction>120</mechanicalReduction></actuator>'
        assert old in text
        text = text.replace(old, f'<actuator name="motor{k}"/>')
    return text


def with_drake(text: str, im: str = "6e-7", kr: str = "120", joints=(1, 2)) -> str:
    """``text`` with Drake's rotor inertia and gear ratio in the actuators of ``joints``."""
    head = '<robot name="planar_2r" xmlns:ptpopt="urn:ptpopt:drive">'
    if head in text:
        text = text.replace(head, head[:-1] + ' xmlns:drake="http://drake.mit.edu">')
    for k in joints:
        m = f"motor{k}"
        old = re.search(rf'<actuator name="{m}"(/>|>.*?</actuator>)', text).group(0)
        new = DRAKE_ACTUATOR.format(m=m, im=im, kr=kr)
        text = text.replace(old, new)
    return text


def srdf_text(im: str = "6e-7", kr: str = "120", extra: str = "") -> str:
    rows = "".join(f'    <joint name="joint{k}" mass="{im}" gear_ratio="{kr}"/>\n' for k in (1, 2))
    return f'<robot name="planar_2r">\n  <rotor_params>\n{rows}{extra}  </rotor_params>\n</robot>\n'


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def electrical(tmp_path: Path) -> Path:
    return write(
        tmp_path,
        "electrical.drives.toml",
        ELECTRICAL.format(j="joint1") + ELECTRICAL.format(j="joint2"),
    )


def energies(robot: ptpopt.Robot) -> tuple[float, float]:
    """``(E_ref, E_opt)`` in [J] of the paper's move (case a's elbow)."""
    q0, q1 = paper_move(robot, "righty")
    result = ptpopt.optimize(robot, q0, q1)
    assert result.success
    return result.energy_ref, result.energy_opt


@pytest.fixture(scope="module")
def bundled():
    robot = ptpopt.load_robot("planar_2r")
    return robot, energies(robot)


def assert_same_arm(robot: ptpopt.Robot, bundled) -> None:
    ref_robot, ref_energies = bundled
    assert dict(robot.drives) == dict(ref_robot.drives)
    assert list(robot.velocity_limit) == list(ref_robot.velocity_limit)
    assert energies(robot) == pytest.approx(ref_energies, rel=1e-12, abs=0)


# ------------------------------------------------------------------ Drake tags


def test_drake_tags_plus_sidecar_is_the_bundled_arm(tmp_path, bundled):
    urdf = write(tmp_path, "drake.urdf", with_drake(without_drive_data(bundled_text())))
    robot = ptpopt.load_robot(urdf, drives=electrical(tmp_path))
    assert_same_arm(robot, bundled)


def test_drake_numbers_are_read_not_defaulted(tmp_path):
    text = with_drake(without_drive_data(bundled_text()), im="3.25e-6", kr="77.5", joints=(1,))
    text = with_drake(text, joints=(2,))
    robot = ptpopt.load_robot(write(tmp_path, "d.urdf", text), drives=electrical(tmp_path))
    d1, d2 = robot.drives["joint1"], robot.drives["joint2"]
    assert (d1.rotor_inertia, d1.gear_ratio) == (3.25e-6, 77.5)
    assert (d2.rotor_inertia, d2.gear_ratio) == (6e-7, 120.0)
    assert robot.velocity_limit[0] == pytest.approx(
        min(418.87902047863906 / 77.5, 3.490658503988659)
    )


def test_drake_gear_ratio_wins_over_mechanical_reduction(tmp_path):
    """``<mechanicalReduction>`` (often a placeholder 1) ranks below every other source."""
    text = with_drake(bundled_text(), joints=()).replace(
        "<mechanicalReduction>120</mechanicalReduction></actuator>",
        '<mechanicalReduction>120</mechanicalReduction><drake:gear_ratio value="100"/></actuator>',
    )
    robot = ptpopt.load_robot(write(tmp_path, "d.urdf", text))
    assert [robot.drives[j].gear_ratio for j in robot.joint_names] == [100.0, 100.0]


def test_equal_values_from_two_sources_are_fine(tmp_path, bundled):
    # the bundled URDF's <ptpopt:drive> says rotor_inertia="6e-7"; Drake says 6.0e-7
    text = with_drake(bundled_text(), im="6.0e-7", kr="120")
    robot = ptpopt.load_robot(write(tmp_path, "both.urdf", text))
    assert dict(robot.drives) == dict(bundled[0].drives)


def test_drake_conflict_with_the_ptpopt_element_names_both(tmp_path):
    urdf = write(tmp_path, "clash.urdf", with_drake(bundled_text(), im="1e-6", joints=(2,)))
    with pytest.raises(DriveError) as info:
        ptpopt.load_robot(urdf)
    msg = str(info.value)
    assert info.value.joint == "joint2" and "rotor_inertia" in msg
    assert f"<ptpopt:drive> in {urdf}" in msg and f"Drake's tags in {urdf}" in msg
    assert "6e-7" in msg and "1e-6" in msg


def test_the_sidecar_overrides_drake_tags(tmp_path):
    urdf = write(tmp_path, "d.urdf", with_drake(without_drive_data(bundled_text()), im="1e-6"))
    side = electrical(tmp_path)
    side.write_text(side.read_text() + "rotor_inertia = 2e-6\n")  # in [drives.joint2]
    robot = ptpopt.load_robot(urdf, drives=side)
    assert robot.drives["joint1"].rotor_inertia == 1e-6
    assert robot.drives["joint2"].rotor_inertia == 2e-6


@pytest.mark.parametrize(
    "edit, error, match",
    [
        (("SimpleTransmission", "DifferentialTransmission"), URDFError, "SimpleTransmission"),
        (
            ('<drake:gear_ratio value="120"/>', "<drake:gear_ratio/>"),
            URDFError,
            "no value attribute",
        ),
        (
            ('<drake:gear_ratio value="120"/>', '<drake:gear_ratio value="lots"/>'),
            URDFError,
            "not a number",
        ),
        (
            ('<joint name="joint2"><hardwareInterface>', '<joint name="elbow"><hardwareInterface>'),
            UnknownJointError,
            "elbow",
        ),
        (
            (' xmlns:drake="http://drake.mit.edu"', ""),
            URDFError,
            'xmlns:drake="http://drake.mit.edu"',
        ),
    ],
)
def test_bad_drake_tags(tmp_path, edit, error, match):
    text = with_drake(without_drive_data(bundled_text()))
    assert edit[0] in text
    urdf = write(tmp_path, "bad.urdf", text.replace(edit[0], edit[1]))
    with pytest.raises(error, match=re.escape(match)):
        ptpopt.load_robot(urdf, drives=electrical(tmp_path))


# ------------------------------------------------------- Pinocchio SRDF rotor params


def test_srdf_rotor_params_plus_sidecar_is_the_bundled_arm(tmp_path, bundled):
    urdf = write(tmp_path, "bare.urdf", without_drive_data(bundled_text()))
    srdf = write(tmp_path, "arm.srdf", srdf_text())
    robot = ptpopt.load_robot(urdf, srdf=srdf, drives=electrical(tmp_path))
    assert_same_arm(robot, bundled)


def test_srdf_mass_is_the_rotor_inertia(tmp_path):
    urdf = write(tmp_path, "bare.urdf", without_drive_data(bundled_text()))
    srdf = write(tmp_path, "arm.srdf", srdf_text(im="2.5e-6", kr="90"))
    robot = ptpopt.load_robot(urdf, srdf=srdf, drives=electrical(tmp_path))
    assert robot.drives["joint1"].rotor_inertia == 2.5e-6
    assert robot.drives["joint1"].gear_ratio == 90.0
    # Pinocchio's own reader agrees: its rotorInertia, rotorGearRatio and armature
    model = pin.buildModelFromUrdf(str(urdf))
    pin.loadRotorParameters(model, str(srdf), False)
    for name in robot.joint_names:
        k = model.joints[model.getJointId(name)].idx_v
        d = robot.drives[name]
        assert (model.rotorInertia[k], model.rotorGearRatio[k]) == (d.rotor_inertia, d.gear_ratio)
        assert model.armature[k] == pytest.approx(d.reflected_inertia, rel=1e-15)


def test_srdf_conflict_with_drake_names_both(tmp_path):
    urdf = write(tmp_path, "drake.urdf", with_drake(without_drive_data(bundled_text())))
    srdf = write(tmp_path, "arm.srdf", srdf_text(kr="100"))
    with pytest.raises(DriveError) as info:
        ptpopt.load_robot(urdf, srdf=srdf, drives=electrical(tmp_path))
    msg = str(info.value)
    assert info.value.joint == "joint1" and "gear_ratio" in msg
    assert f"Drake's tags in {urdf}" in msg and f"<rotor_params> in {srdf}" in msg
    assert "120" in msg and "100" in msg


def test_srdf_entries_of_locked_joints_are_ignored(tmp_path):
    urdf = write(tmp_path, "bare.urdf", without_drive_data(bundled_text()))
    srdf = write(tmp_path, "arm.srdf", srdf_text())
    robot = ptpopt.load_robot(urdf, srdf=srdf, drives=electrical(tmp_path), lock={"joint2": 0.1})
    assert robot.joint_names == ("joint1",) and robot.drives["joint1"].gear_ratio == 120.0


@pytest.mark.parametrize(
    "text, error, match",
    [
        ("<robot name='x'/>", URDFError, "no <rotor_params>"),
        (srdf_text(), None, None),
        (
            srdf_text(extra='    <joint name="wrist" mass="1e-6" gear_ratio="50"/>\n'),
            UnknownJointError,
            "wrist",
        ),
        (srdf_text().replace(' gear_ratio="120"', "", 1), URDFError, "lacks gear_ratio"),
        (srdf_text(im="heavy"), URDFError, "not a number"),
        ("<robot><rotor_params>", URDFError, "malformed SRDF"),
    ],
)
def test_bad_srdf(tmp_path, text, error, match):
    urdf = write(tmp_path, "bare.urdf", without_drive_data(bundled_text()))
    srdf = write(tmp_path, "arm.srdf", text)
    if error is None:
        ptpopt.load_robot(urdf, srdf=srdf, drives=electrical(tmp_path))
        return
    with pytest.raises(error, match=re.escape(match)):
        ptpopt.load_robot(urdf, srdf=srdf, drives=electrical(tmp_path))


def test_missing_srdf_is_an_error(tmp_path):
    with pytest.raises(URDFError, match="SRDF file not found"):
        ptpopt.load_robot("planar_2r", srdf=tmp_path / "none.srdf")


# ------------------------------------------------------------------------ xacro


def test_xacro_version_is_the_bundled_arm(bundled):
    require("xacro")
    robot = ptpopt.load_robot(XACRO, xacro_args={"gear_ratio": "120"}, package_path=[PACKAGES])
    assert robot.source == XACRO
    assert_same_arm(robot, bundled)


def test_xacro_arguments_reach_the_model(monkeypatch):
    require("xacro")
    robot = ptpopt.load_robot(XACRO, xacro_args={"gear_ratio": 100}, package_path=[PACKAGES])
    assert [robot.drives[j].gear_ratio for j in robot.joint_names] == [100.0, 100.0]
    monkeypatch.setenv("ROS_PACKAGE_PATH", f"/nonexistent:{PACKAGES}")
    robot = ptpopt.load_robot(XACRO, xacro_args={"gear_ratio": "80"})  # found via the env
    assert robot.drives["joint1"].gear_ratio == 80.0


def test_xacro_missing_package_is_named(monkeypatch, tmp_path):
    require("xacro")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    with pytest.raises(URDFError, match=r"package 'ptpopt_test_arm' not found"):
        ptpopt.load_robot(XACRO, xacro_args={"gear_ratio": "120"}, package_path=[tmp_path])


def test_xacro_missing_argument_is_named():
    require("xacro")
    with pytest.raises(URDFError, match="Undefined substitution argument gear_ratio"):
        ptpopt.load_robot(XACRO, package_path=[PACKAGES])


def test_xacro_that_does_not_parse(tmp_path):
    require("xacro")
    bad = write(tmp_path, "bad.urdf.xacro", '<robot name="x"><link name="a"></robot>')
    with pytest.raises(URDFError, match="xacro: malformed XML: mismatched tag"):
        ptpopt.load_robot(bad)
    pkg = tmp_path / "pkgs" / "broken_pkg"
    pkg.mkdir(parents=True)
    (pkg / "part.xacro").write_text("<robot><oops></robot>")
    inc = write(
        tmp_path,
        "inc.urdf.xacro",
        '<robot name="x" xmlns:xacro="http://www.ros.org/wiki/xacro">'
        '<xacro:include filename="$(find broken_pkg)/part.xacro"/></robot>',
    )
    with pytest.raises(URDFError, match=re.escape(f"(in {pkg / 'part.xacro'})")):
        ptpopt.load_robot(inc, package_path=[tmp_path / "pkgs"])


def test_xacro_options_on_a_plain_urdf_are_refused():
    with pytest.raises(InvalidInputError, match=r"\.xacro files only"):
        ptpopt.load_robot("planar_2r", xacro_args={"a": "1"})
    with pytest.raises(InvalidInputError, match="not a folder"):
        ptpopt.load_robot(XACRO, package_path=["/no/such/folder"])


def test_find_package_rules(tmp_path):
    (tmp_path / "plain_pkg").mkdir()
    deep = tmp_path / "src" / "group" / "checkout"
    deep.mkdir(parents=True)
    (deep / "package.xml").write_text("<package><name>renamed_pkg</name></package>")
    inner = deep / "inside"
    inner.mkdir()
    (inner / "package.xml").write_text("<package><name>hidden_pkg</name></package>")
    assert find_package("plain_pkg", [tmp_path]) == tmp_path / "plain_pkg"
    assert find_package("renamed_pkg", [tmp_path]) == deep
    assert find_package("renamed_pkg", [deep]) == deep  # the folder itself
    assert find_package("hidden_pkg", [tmp_path]) is None  # not inside another package
    assert find_package("absent", [tmp_path]) is None


# ------------------------------------------------------------- MoveIt joint limits


LIMITS = """
default_velocity_scaling_factor: 0.1
joint_limits:
  joint1:
    has_velocity_limits: true
    max_velocity: {v1}
    has_acceleration_limits: false
    max_acceleration: 0
  joint2:
    has_velocity_limits: {has2}
    max_velocity: {v2}
"""


def test_joint_limits_stricter_wins_both_ways(tmp_path, bundled):
    urdf_v = bundled[0].velocity_limit  # 3.4907 rad/s from the URDF and the motor
    path = write(tmp_path, "joint_limits.yaml", LIMITS.format(v1=2.0, has2="true", v2=10))
    robot = ptpopt.load_robot("planar_2r", joint_limits=path)
    assert robot.velocity_limit[0] == 2.0  # the file is stricter
    assert robot.velocity_limit[1] == urdf_v[1]  # the URDF is stricter
    assert energies(robot) != pytest.approx(bundled[1], rel=1e-6)


def test_joint_limits_without_velocity_limits_leave_the_joint(tmp_path, bundled):
    path = write(tmp_path, "joint_limits.yaml", LIMITS.format(v1=3.0, has2="false", v2=0.5))
    robot = ptpopt.load_robot("planar_2r", joint_limits=path)
    assert robot.velocity_limit[0] == 3.0
    assert robot.velocity_limit[1] == bundled[0].velocity_limit[1]


def test_joint_limits_of_locked_joints_are_ignored(tmp_path):
    path = write(tmp_path, "joint_limits.yaml", LIMITS.format(v1=2.0, has2="true", v2=0.5))
    robot = ptpopt.load_robot("planar_2r", joint_limits=path, lock={"joint2": 0.0})
    assert list(robot.velocity_limit) == [2.0]


@pytest.mark.parametrize(
    "text, error, match",
    [
        (
            "joint_limits:\n  joint1:\n    max_velocty: 1\n",
            InvalidInputError,
            "unknown key(s) max_velocty",
        ),
        (
            "joint_limits:\n  joint1:\n    has_velocity_limits: true\n",
            InvalidInputError,
            "max_velocity is missing",
        ),
        ("joint_limits:\n  joint1:\n    max_velocity: -1\n", InvalidInputError, "> 0"),
        (
            "joint_limits:\n  joint1:\n    has_velocity_limits: yes please\n",
            InvalidInputError,
            "true or false",
        ),
        ("limits: {}\n", InvalidInputError, "'joint_limits:'"),
        ("joint_limits: [\n", InvalidInputError, "not valid YAML"),
    ],
)
def test_bad_joint_limits(tmp_path, text, error, match):
    path = write(tmp_path, "joint_limits.yaml", text)
    with pytest.raises(error, match=re.escape(match)) as info:
        ptpopt.load_robot("planar_2r", joint_limits=path)
    assert str(path) in str(info.value)


# --------------------------------------------------------------------------- CLI


def test_cli_xacro_and_srdf_end_to_end(tmp_path, bundled):
    require("xacro")
    srdf = write(tmp_path, "arm.srdf", srdf_text())  # agrees with the xacro's drives
    js = tmp_path / "r.json"
    p = run_cli(
        "optimize",
        str(XACRO),
        "--xacro-arg",
        "gear_ratio:=120",
        "--package-path",
        str(PACKAGES),
        "--rotor-srdf",
        str(srdf),
        *MOVE,
        "--json",
        str(js),
    )
    assert p.returncode == 0, p.stderr
    data = json.loads(js.read_text())
    robot = bundled[0]
    q0, q1 = (ptpopt.planar_ik(robot, xy, "righty") for xy in ((0.3, 0.0), (0.0, 0.4)))
    ref = ptpopt.optimize(robot, q0, q1)
    assert (data["energy_ref"], data["energy_opt"]) == pytest.approx(
        (ref.energy_ref, ref.energy_opt), rel=1e-12, abs=0
    )


def test_cli_joint_limits_end_to_end(tmp_path):
    path = write(tmp_path, "joint_limits.yaml", LIMITS.format(v1=2.0, has2="true", v2=10))
    js = tmp_path / "r.json"
    p = run_cli("optimize", "planar_2r", "--joint-limits", str(path), *MOVE, "--json", str(js))
    assert p.returncode == 0, p.stderr
    robot = ptpopt.load_robot("planar_2r", joint_limits=path)
    q0, q1 = (ptpopt.planar_ik(robot, xy, "righty") for xy in ((0.3, 0.0), (0.0, 0.4)))
    ref = ptpopt.optimize(robot, q0, q1)
    data = json.loads(js.read_text())
    assert data["energy_opt"] == pytest.approx(ref.energy_opt, rel=1e-12, abs=0)
    assert data["duration"] == pytest.approx(ref.duration, rel=1e-12)


def test_cli_bad_inputs_are_one_line(tmp_path, monkeypatch):
    require("xacro")
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    line = one_error_line(run_cli("info", str(XACRO), "--xacro-arg", "gear_ratio=120"))
    assert "--xacro-arg" in line and "NAME:=VALUE" in line
    line = one_error_line(run_cli("info", str(XACRO), "--xacro-arg", "gear_ratio:=120"))
    assert "package 'ptpopt_test_arm' not found" in line and "--package-path" in line
    bad = write(tmp_path, "joint_limits.yaml", "joint_limits:\n  joint1:\n    max_velocty: 1\n")
    line = one_error_line(run_cli("info", "planar_2r", "--joint-limits", str(bad)))
    assert "unknown key(s) max_velocty" in line and str(bad) in line
    urdf = write(tmp_path, "drake.urdf", with_drake(bundled_text(), im="1e-6"))
    missing = str(tmp_path / "x.srdf")
    line = one_error_line(run_cli("optimize", str(urdf), *MOVE, "--rotor-srdf", missing))
    assert "SRDF file not found" in line
    line = one_error_line(run_cli("optimize", str(urdf), *MOVE))
    assert "rotor_inertia" in line and "<ptpopt:drive>" in line and "Drake's tags" in line
    assert "--drives FILE.toml" in line


def test_program_workers_reload_what_the_new_inputs_shaped(tmp_path):
    """A worker process rebuilds the robot from its spec: the MoveIt limits and
    xacro arguments travel with it (else the program falls back to one process)."""
    from ptpopt.program.worker import RobotSpec, same_robot

    path = write(tmp_path, "joint_limits.yaml", LIMITS.format(v1=2.0, has2="true", v2=10))
    for robot in (
        ptpopt.load_robot("planar_2r", joint_limits=path),
        ptpopt.load_robot(XACRO, xacro_args={"gear_ratio": "100"}, package_path=[PACKAGES]),
    ):
        spec = RobotSpec.of(robot)
        assert spec is not None and spec.options  # recorded ...
        again = spec.load()
        assert again is not robot and same_robot(robot, again)  # ... and enough
        bare = RobotSpec(spec.source, spec.gravity, spec.drives, spec.rotor_model, spec.lock)
        if "joint_limits" in robot.load_options:  # without them the limits differ
            assert not same_robot(robot, bare.load())


def test_drake_and_srdf_numbers_carry_their_source(tmp_path):
    """Drive.sources (``ptpopt info``) names the Drake tags and the SRDF."""
    text = with_drake(without_drive_data(bundled_text()), joints=(1,))
    urdf = write(tmp_path, "d.urdf", text)
    srdf = write(tmp_path, "r.srdf", srdf_text())
    robot = ptpopt.load_robot(urdf, drives=electrical(tmp_path), srdf=srdf)
    d1 = robot.drives["joint1"]  # Drake and the SRDF agree on joint 1: the first one counts
    assert d1.source("rotor_inertia") == f"URDF {urdf}: Drake's tags"
    d2 = robot.drives["joint2"]  # only the SRDF has joint 2
    assert d2.source("rotor_inertia") == f"SRDF {srdf}: <rotor_params>"
    assert d2.source("gear_ratio") == f"SRDF {srdf}: <rotor_params>"
    assert d2.source("resistance").startswith("user file ")
