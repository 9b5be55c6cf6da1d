"""The command line's input: strict number lists, finite numbers, --lock, --default-drive.

Every case runs the real console script; errors are one line on stderr,
exit status 2, nothing on stdout.
"""

from __future__ import annotations

import json

import pytest

from ..cli_run import MOVE, one_error_line, ptpopt

BRANCHING_URDF = """<?xml version="1.0"?>
<robot name="branchy">
  <link name="base_link"/>
  <link name="link1">
    <inertial><origin xyz="0.1 0 0"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.1 0 0"/><mass value="1"/>
      <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
    <visual><geometry><mesh filename="missing_link2.stl"/></geometry></visual>
    <collision><geometry><box size="0.2 0.03 0.03"/></geometry></collision>
  </link>
  <link name="link3">
    <inertial><origin xyz="0.05 0 0"/><mass value="0.5"/>
      <inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j1" type="revolute"><parent link="base_link"/><child link="link1"/>
    <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="100"/></joint>
  <joint name="j2" type="revolute"><parent link="link1"/><child link="link2"/>
    <origin xyz="0.2 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3" upper="3" velocity="2" effort="100"/></joint>
  <joint name="j3" type="revolute"><parent link="link1"/><child link="link3"/>
    <origin xyz="0.1 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-1" upper="1" velocity="2" effort="100"/></joint>
</robot>
"""
"""Two branches from link1 (j2, j3), no drive data at all, a missing visual mesh."""

DRIVE_TOML = """gear_ratio = 100
rotor_inertia = 1e-6     # [kg m^2]
torque_constant = 0.5    # [N m/A]
resistance = 1.0         # [ohm]
motor_speed_limit = 300  # [rad/s]
"""


@pytest.fixture()
def branching(tmp_path):
    urdf, drive = tmp_path / "branchy.urdf", tmp_path / "drive.toml"
    urdf.write_text(BRANCHING_URDF)
    drive.write_text(DRIVE_TOML)
    return urdf, drive


def run_2r(*extra: str):
    return ptpopt("optimize", "planar_2r", *extra)


@pytest.mark.parametrize(
    "start, expected",
    [
        ("0.5 1,1", "contains a space"),  # used to become [0.51, 1]
        ("0.5, 1", "contains a space"),
        ("0.5,,1", "not a comma-separated list of numbers"),
        ("0.5,1,", "not a comma-separated list of numbers"),
        ("0.5;1", "not a comma-separated list of numbers"),
        ("1_0,1", "not a comma-separated list of numbers"),
        ("-inf,1", "finite"),  # used to print the whole usage
        ("nan,1", "finite"),
        ("0.5,+Infinity", "finite"),
    ],
)
def test_malformed_number_lists_are_one_line(start, expected):
    p = run_2r("--start", start, "--goal", "1,1.5")
    line = one_error_line(p)
    assert p.stdout == ""
    assert line.startswith("ptpopt: error: --start:") and expected in line, line
    assert "usage:" not in p.stderr


def test_a_space_separated_list_is_not_glued():
    """The issue's reproduction: '0.5 1,1' is refused, it never reaches the optimiser."""
    p = run_2r("--start", "0.5 1,1", "--goal", "1,1.5", "--json", "r.json")
    assert "0.51" not in p.stdout + p.stderr
    one_error_line(p)


@pytest.mark.parametrize(
    "flag, value",
    [
        ("--dt", "nan"),
        ("--dt", "inf"),
        ("--accel-fraction", "nan"),
        ("--accel-time", "-inf"),
        ("--min-clearance", "inf"),
        ("--recovery", "nan"),
    ],
)
def test_non_finite_scalars_name_their_flag(flag, value):
    p = run_2r(*MOVE, flag, value)
    line = one_error_line(p)
    assert flag in line and "finite" in line, line


@pytest.mark.parametrize(
    "extra, flag",
    [
        (["--accel-fraction", "0.9"], "--accel-fraction"),
        (["--accel-time", "5"], "--accel-time"),
        (["--min-clearance", "-1"], "--min-clearance"),
        (["--recovery", "2"], "--recovery"),
        (["--knots", "3"], "--knots"),
        (["--dt", "0"], "--dt"),
    ],
)
def test_errors_name_the_cli_flags_not_api_arguments(extra, flag):
    p = run_2r(*MOVE, *extra)
    line = one_error_line(p)
    assert flag in line, line
    api = flag.lstrip("-").replace("-", "_")
    assert api not in line.replace(flag, ""), line


def test_branching_urdf_asks_for_lock_then_drive_then_works(branching, tmp_path):
    urdf, drive = branching
    line = one_error_line(ptpopt("info", str(urdf)))
    assert "different branches" in line and "--lock" in line and "lock={" not in line
    line = one_error_line(ptpopt("info", str(urdf), "--lock", "j3=0"))
    assert "no drive data" in line and "--default-drive" in line and "default_drive=" not in line
    p = ptpopt("info", str(urdf), "--lock", "j3=0.25", "--default-drive", str(drive))
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert "locked joints: j3=0.25" in p.stdout and "j1" in p.stdout and "j2" in p.stdout
    js = tmp_path / "r.json"
    p = ptpopt(
        "optimize",
        str(urdf),
        "--lock",
        "j3=0.25",
        "--default-drive",
        str(drive),
        "--start",
        "0,0",
        "--goal",
        "1,0.5",
        "--json",
        str(js),
    )
    assert p.returncode == 0, p.stderr
    data = json.loads(js.read_text())
    assert data["robot"]["locked"] == {"j3": 0.25}
    assert data["robot"]["default_drive"] == str(drive)
    assert data["joint_names"] == ["j1", "j2"]


@pytest.mark.parametrize(
    "lock, expected",
    [
        ("j3", "not JOINT=VALUE"),
        ("=1", "not JOINT=VALUE"),
        ("j3=0, j2=0", "contains a space"),
        ("j3=abc", "not a number"),
        ("j3=nan", "finite"),
        ("j3=0,j3=1", "given twice"),
        ("j9=0", "unknown joint 'j9'"),
        ("j3=2", "j3"),  # outside its limits [-1, 1]
    ],
)
def test_bad_lock_values(branching, lock, expected):
    urdf, drive = branching
    p = ptpopt("info", str(urdf), "--lock", lock, "--default-drive", str(drive))
    line = one_error_line(p)
    assert expected in line, line


def test_bad_default_drive_files(branching, tmp_path):
    urdf, _ = branching
    bad = tmp_path / "bad.toml"
    bad.write_text("gear_ratio = 100\ntorque_konstant = 1\n")
    line = one_error_line(ptpopt("info", str(urdf), "--lock", "j3=0", "--default-drive", str(bad)))
    assert "--default-drive" in line and "torque_konstant" in line
    line = one_error_line(
        ptpopt("info", str(urdf), "--lock", "j3=0", "--default-drive", str(tmp_path / "no.toml"))
    )
    assert "--default-drive" in line and "not found" in line
    bad.write_text("gear_ratio = 100\n")  # too few fields for a drive
    line = one_error_line(ptpopt("info", str(urdf), "--lock", "j3=0", "--default-drive", str(bad)))
    assert "j1" in line


def test_lock_adds_to_a_bundled_arms_own_locks():
    """panda's fingers stay locked when one more joint is."""
    p = ptpopt("info", "panda", "--lock", "panda_joint7=0.5")
    assert p.returncode == 0, p.stderr
    locked = next(line for line in p.stdout.splitlines() if line.startswith("locked joints"))
    assert "panda_joint7=0.5" in locked and "finger" in locked
