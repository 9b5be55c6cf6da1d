"""A MoveIt config's files as they come, and robot files ptpopt does not read.

* ``joint_limits.yaml`` written for a larger setup (gripper fingers, a
  second arm): entries of joints the URDF does not have are skipped with a
  note, as MoveIt skips them; they used to be a fatal error.
* ``--srdf`` / ``collision_srdf=``: a MoveIt SRDF's ``<disable_collisions>``
  for the collision check (``--rotor-srdf`` reads ``<rotor_params>`` only).
* An SDFormat file (``<sdf>`` root) is refused with what to do instead.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import ptpopt
from ptpopt.collision import CollisionChecker
from ptpopt.exceptions import URDFError

from ..cli_run import MOVE, one_error_line
from ..cli_run import ptpopt as run_cli

LIMITS = """joint_limits:
  joint1:
    has_velocity_limits: true
    max_velocity: 2.0
  panda_finger_joint1:
    has_velocity_limits: true
    max_velocity: 0.1
  right_arm_joint1:
    max_velocity: 1.0
"""

SRDF = """<?xml version="1.0"?>
<robot name="planar_2r">
  <group name="arm"><chain base_link="base_link" tip_link="tool"/></group>
  <disable_collisions link1="base_link" link2="link2" reason="Never"/>
</robot>
"""

SDF = """<?xml version="1.0"?>
<sdf version="1.7"><model name="arm"><link name="base"/></model></sdf>
"""


def write(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_joint_limits_of_joints_the_urdf_lacks_are_skipped_with_a_note(tmp_path):
    path = write(tmp_path, "joint_limits.yaml", LIMITS)
    robot = ptpopt.load_robot("planar_2r", joint_limits=path)
    assert robot.velocity_limit[0] == 2.0
    [note] = robot.notes
    assert "skipped 2 joint(s)" in note and "panda_finger_joint1, right_arm_joint1" in note
    assert f"note: {note}" in robot.summary()
    assert ptpopt.load_robot("planar_2r").notes == ()


def test_cli_prints_the_note_and_succeeds(tmp_path):
    path = write(tmp_path, "joint_limits.yaml", LIMITS)
    p = run_cli("info", "planar_2r", "--joint-limits", str(path))
    assert p.returncode == 0, p.stderr
    assert p.stderr.startswith("ptpopt: note: joint limits file") and "right_arm_joint1" in p.stderr


def test_collision_srdf_disables_its_pairs(tmp_path):
    srdf = write(tmp_path, "arm.srdf", SRDF)
    plain = CollisionChecker(ptpopt.load_robot("planar_2r"))
    assert ("base_link", "link2") in {tuple(sorted(p)) for p in plain.pairs}
    robot = ptpopt.load_robot("planar_2r", collision_srdf=srdf)
    checker = CollisionChecker(robot)
    assert checker.srdf == srdf
    assert ("base_link", "link2") not in {tuple(sorted(p)) for p in checker.pairs}
    assert checker.n_pairs < plain.n_pairs


def test_a_bad_collision_srdf_is_refused_at_load(tmp_path):
    with pytest.raises(URDFError, match="cannot read file"):
        ptpopt.load_robot("planar_2r", collision_srdf=tmp_path / "missing.srdf")
    sdf = write(tmp_path, "x.srdf", SDF)
    with pytest.raises(URDFError, match="expected an SRDF's <robot>"):
        ptpopt.load_robot("planar_2r", collision_srdf=sdf)


def test_cli_srdf(tmp_path):
    bad = write(tmp_path, "bad.srdf", "<robot")
    line = one_error_line(run_cli("optimize", "planar_2r", *MOVE, "--srdf", str(bad)))
    assert "bad.srdf" in line and "malformed XML" in line
    good = write(tmp_path, "arm.srdf", SRDF)
    p = run_cli("optimize", "planar_2r", *MOVE, "--srdf", str(good))
    assert p.returncode == 0, p.stderr


def test_sdformat_is_refused_with_what_to_do(tmp_path):
    sdf = write(tmp_path, "model.sdf", SDF)
    with pytest.raises(URDFError, match=r"SDFormat \(<sdf>\) is not read.*sdf2urdf"):
        ptpopt.load_robot(sdf)
    line = one_error_line(run_cli("info", str(sdf)))
    assert "SDFormat" in line and "gz sdf -p goes the other way" in line
