"""Where drive numbers come from (issue 14 item 5): sources in sidecars, Drive, `ptpopt info`."""

from __future__ import annotations

import pickle
import re

import pytest
import tomllib

from ptpopt import Drive, load_robot
from ptpopt.exceptions import DriveError
from ptpopt.model.drives import DEFAULT_SOURCE, FIELDS, drive_rows, load_sidecar
from ptpopt.model.library import arm_spec, bundled_arm_names

from ..cli_run import ptpopt

# Published joint-side torque limits [N m], base to tip, written out here (not read
# from the files): UR's "Max. joint torques" by joint size, as UR's own ROS 2
# description (config/<arm>/joint_limits.yaml, max_effort) gives them for the CB3
# arms, and Franka's (franka_ros franka_description/robots/panda/joint_limits.yaml).
PUBLISHED = {
    "ur3": (56, 56, 28, 12, 12, 12),
    "ur5": (150, 150, 150, 28, 28, 28),
    "ur10": (330, 330, 150, 56, 56, 56),
    "panda": (87, 87, 87, 87, 12, 12, 12),
}
ROUNDING = 5e-3  # the files write motor-side torques to 3 significant digits


def _robot(name: str):
    spec = arm_spec(name)
    assert spec is not None
    return spec, load_robot(spec.urdf, **spec.load_kwargs())


@pytest.mark.parametrize("name", bundled_arm_names())
def test_every_bundled_drive_number_has_a_source(name: str) -> None:
    spec, robot = _robot(name)
    numbers = 0
    for joint in robot.joint_names:
        for field, _, unit, source in drive_rows(robot.drives[joint]):
            numbers += 1
            assert unit, field
            assert source.strip(), (joint, field)
            assert not source.startswith("user file"), (
                joint,
                field,
                source,
            )  # stated, not fallen back
            # either honest about being made up, or pointing at something one can look up
            assert source.startswith("illustrative") or "/" in source or source == DEFAULT_SOURCE, (
                joint,
                field,
                source,
            )
    assert numbers >= 9 * robot.n_joints
    # and every number written in the file is one of them (none bypasses the sources)
    data = tomllib.loads(spec.sidecar.read_text())
    for joint, table in data["drives"].items():
        for key in set(table) | set(data["defaults"]):
            if key != "sources":
                assert robot.drives[joint].source(key), (joint, key)


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_published_torques_match_the_files_at_the_joint(name: str) -> None:
    _, robot = _robot(name)
    assert len(robot.joint_names) == len(PUBLISHED[name])
    for joint, published in zip(robot.joint_names, PUBLISHED[name], strict=True):
        d = robot.drives[joint]
        assert d.joint_peak_torque == pytest.approx(d.peak_torque * d.gear_ratio * d.efficiency)
        assert d.joint_peak_torque == pytest.approx(published, rel=ROUNDING), joint
        assert f" {published} N m " in d.source("peak_torque"), d.source("peak_torque")


def test_info_prints_each_field_with_value_unit_and_source() -> None:
    p = ptpopt("info", "ur5")
    assert p.returncode == 0, p.stderr
    out = p.stdout
    notes = dict(re.findall(r"(?m)^  (\d+): (.+)$", out))
    rows = re.findall(r"(?m)^  (\w+)\s+(\S+)\s+(.+?)  \(source (\d+)\)$", out)
    # six joints, twelve fields each (inductance and both frictions at their defaults)
    assert len(rows) == 6 * 12
    for field, value, unit, k in rows:
        assert field in FIELDS
        float(value)
        assert unit
        assert notes[k]
    peak = [notes[k] for field, _, _, k in rows if field == "peak_torque"]
    assert "config/ur5/joint_limits.yaml" in peak[0] and "150 N m" in peak[0]
    assert "28 N m" in peak[-1]
    gear = {notes[k] for field, _, _, k in rows if field == "gear_ratio"}
    assert gear == {"illustrative"}
    assert "(= 149.98 N m at the joint)" in out


def test_a_sidecar_without_sources_is_sourced_as_the_user_file(tmp_path) -> None:
    spec = arm_spec("ur5")
    assert spec is not None
    lines = spec.sidecar.read_text().splitlines()
    old_style = []  # the file as it was before sources: no [sources] tables
    skip = False
    for line in lines:
        if line.startswith("["):
            skip = line.split("]")[0].endswith("sources")
        if not skip:
            old_style.append(line)
    mine = tmp_path / "mine.drives.toml"
    mine.write_text("\n".join(old_style) + "\n")
    assert "sources" not in tomllib.loads(mine.read_text())
    robot = load_robot(spec.urdf, drives=mine)
    d = robot.drives["elbow_joint"]
    assert d == _robot("ur5")[1].drives["elbow_joint"]  # the same numbers
    for field in ("gear_ratio", "efficiency", "peak_torque", "bus_voltage"):
        assert d.source(field) == f"user file {mine}"
    assert d.source("inductance") == DEFAULT_SOURCE


def test_source_precedence_joint_then_file_field_then_default(tmp_path) -> None:
    side = tmp_path / "arm.drives.toml"
    side.write_text(
        "[sources]\n"
        'default = "data sheet A"\n'
        'resistance = "bench measurement B"\n'
        "[defaults]\n"
        "efficiency = 0.8\n"
        "torque_constant = 0.1\n"
        "[defaults.sources]\n"
        'efficiency = "gearbox catalogue C"\n'
        "[drives.j1]\n"
        "gear_ratio = 50\n"
        "rotor_inertia = 1e-5\n"
        "resistance = 1.0\n"
        "[drives.j1.sources]\n"
        'gear_ratio = "drawing D"\n'
        "[drives.j2]\n"
        "gear_ratio = 40\n"
        "rotor_inertia = 1e-5\n"
        "resistance = 2.0\n"
        "efficiency = 0.9\n"
    )
    s = load_sidecar(side)
    assert s.sources["j1"] == {
        "gear_ratio": "drawing D",
        "rotor_inertia": "data sheet A",
        "resistance": "bench measurement B",
    }
    # j2's own efficiency is not the [defaults] one: it does not take that source
    assert s.sources["j2"]["efficiency"] == "data sheet A"
    assert s.default_sources == {
        "efficiency": "gearbox catalogue C",
        "torque_constant": "data sheet A",
    }
    assert "sources" not in s.defaults and "sources" not in s.drives["j1"]


@pytest.mark.parametrize(
    ("table", "line", "message"),
    [
        ("[sources]", 'peak_torq = "x"', "'peak_torq' is not a drive field"),
        ("[drives.j1.sources]", "gear_ratio = 3", "must be a non-empty string"),
        ("[drives.j1.sources]", 'gear_ratio = "  "', "must be a non-empty string"),
        ("[drives.j1.sources]", 'default = "x"', "'default' is not a drive field"),
    ],
)
def test_bad_sources_are_refused_clearly(tmp_path, table: str, line: str, message: str) -> None:
    side = tmp_path / "bad.drives.toml"
    side.write_text(
        f"[drives.j1]\ngear_ratio = 50\nrotor_inertia = 1e-5\n{table}\n{line}\n"
        if table.startswith("[drives")
        else f"{table}\n{line}\n[drives.j1]\ngear_ratio = 50\n"
    )
    with pytest.raises(DriveError, match=re.escape(message)) as info:
        load_sidecar(side)
    assert str(side) in str(info.value)


def test_urdf_drive_data_is_sourced_to_the_urdf() -> None:
    robot = load_robot("planar_2r")
    d = robot.drives[robot.joint_names[0]]
    assert d.source("gear_ratio").endswith("<transmission> mechanicalReduction")
    assert d.source("rotor_inertia").endswith("<ptpopt:drive>")
    assert "planar_2r.urdf" in d.source("rotor_inertia")


def test_sources_do_not_change_equality_and_survive_pickling() -> None:
    a = Drive(100, 1e-5, 0.1, 1.0, sources={"gear_ratio": "sheet"})
    b = Drive(100, 1e-5, 0.1, 1.0)
    assert a == b and hash(a) == hash(b)
    c = pickle.loads(pickle.dumps(a))
    assert c.source("gear_ratio") == "sheet"
    with pytest.raises(DriveError, match="not a drive field"):
        Drive(100, 1e-5, 0.1, 1.0, sources={"gear": "sheet"})


def test_drive_objects_passed_as_a_mapping_keep_their_sources() -> None:
    _, robot = _robot("ur5")
    again = load_robot(arm_spec("ur5").urdf, drives=dict(robot.drives))
    for joint in robot.joint_names:
        assert again.drives[joint].sources == robot.drives[joint].sources
