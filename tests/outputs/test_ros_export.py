"""ROS 2 outputs (issue 14 item 1): ``--ros-yaml``, ``--ros-yaml-goal``, ``--rosbag``.

What the CLI writes is read back the way a ROS user's tools would (PyYAML;
rosbags' reader and CDR deserialiser) and compared with the CSV written by
the same command: the same points, values to 1e-12, times to the message's
nanosecond resolution.
"""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError, MissingDependencyError, PtpoptError
from ptpopt.outputs.ros import (
    ROS_TOPIC,
    TRAJECTORY_TYPE,
    joint_trajectory,
    ros_message,
    time_from_start,
    write_ros_yaml,
    write_rosbag,
)
from ptpopt.outputs.writers import StagedOutputs

from ..cli_run import MOVE, one_error_line
from ..cli_run import ptpopt as run
from ..conftest import paper_move, require

yaml = require("yaml")
rosbags = require("rosbags")
from rosbags.rosbag2 import Reader  # noqa: E402
from rosbags.typesys import Stores, get_types_from_msg, get_typestore  # noqa: E402

VALUE_TOL = 1e-12  # positions, velocities, accelerations, efforts vs the CSV
TIME_TOL = 0.5e-9 + 1e-15  # time_from_start is rounded to the nanosecond
DT = "0.01"  # [s]
UR5_MOVE = ("--start", "0,-1.57,1.57,-1.57,-1.57,0", "--goal", "1.2,-1.05,1.22,-1.75,-1.57,0.52")
FIELDS = ("positions", "velocities", "accelerations", "effort")
CSV_PREFIX = dict(zip(FIELDS, ("q", "v", "a", "tau")))


def read_csv(path: Path, law: str) -> tuple[list[str], np.ndarray, dict[str, np.ndarray]]:
    """``(joint names, t, {field: array})`` of one law's rows of a ``--csv`` file."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], [r for r in rows[1:] if r[0] == law]
    names = [h[2:] for h in header if h.startswith("q_")]
    cols = {h: i for i, h in enumerate(header)}
    t = np.array([float(r[cols["t"]]) for r in body])
    data = {
        f: np.array([[float(r[cols[f"{CSV_PREFIX[f]}_{n}"]]) for n in names] for r in body])
        for f in FIELDS
    }
    return names, t, data


def seconds(stamp) -> float:
    return stamp["sec"] + stamp["nanosec"] * 1e-9


def assert_same_as_csv(
    msg: dict, csv_path: Path, law: str, duration: float, effort: bool = False
) -> None:
    """``msg`` (JointTrajectory as plain data) holds exactly the CSV's ``law`` rows;
    ``effort`` empty unless ``effort`` (``--ros-effort``)."""
    names, t, data = read_csv(csv_path, law)
    assert msg["joint_names"] == names
    points = msg["points"]
    assert len(points) == len(t) > 2
    if not effort:
        # a position-only JointTrajectoryController rejects points with efforts
        assert all(list(p["effort"]) == [] for p in points)
    for f in FIELDS if effort else FIELDS[:-1]:
        got = np.array([p[f] for p in points], dtype=float)
        assert got.shape == data[f].shape
        np.testing.assert_allclose(got, data[f], rtol=0, atol=VALUE_TOL, err_msg=f)
    stamps = [p["time_from_start"] for p in points]
    assert all(isinstance(s["sec"], int) and 0 <= s["nanosec"] < 10**9 for s in stamps)
    keys = [(s["sec"], s["nanosec"]) for s in stamps]
    assert keys == sorted(set(keys)), "time_from_start must increase strictly"
    np.testing.assert_allclose([seconds(s) for s in stamps], t, rtol=0, atol=TIME_TOL)
    assert abs(seconds(stamps[-1]) - duration) <= 1e-9  # the last point is at T
    assert stamps[0] == {"sec": 0, "nanosec": 0}


def bag_messages(folder: Path) -> list[tuple[str, str, object]]:
    """``(topic, msgtype, message)`` of every message in a rosbag2, deserialised."""
    store = get_typestore(Stores.ROS2_JAZZY)
    with Reader(folder) as reader:
        return [
            (c.topic, c.msgtype, store.deserialize_cdr(raw, c.msgtype))
            for c, _, raw in reader.messages()
        ]


def as_data(msg) -> dict:
    """A deserialised JointTrajectory as the same plain data as the YAML."""
    return {
        "joint_names": list(msg.joint_names),
        "points": [
            {
                **{f: getattr(p, f).tolist() for f in FIELDS},
                "time_from_start": {
                    "sec": p.time_from_start.sec,
                    "nanosec": p.time_from_start.nanosec,
                },
            }
            for p in msg.points
        ],
    }


@pytest.fixture(scope="module")
def outputs_2r(tmp_path_factory):
    """One run on the 2R arm writing --csv, --json, --ros-yaml and --rosbag."""
    d = tmp_path_factory.mktemp("ros2r")
    p = run(
        "optimize", "planar_2r", *MOVE, "--dt", DT, "--csv", str(d / "r.csv"),
        "--json", str(d / "r.json"), "--ros-yaml", str(d / "r.yaml"),
        "--rosbag", str(d / "bag"),
    )  # fmt: skip
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert f"wrote {d / 'r.yaml'}" in p.stdout and f"wrote {d / 'bag'}" in p.stdout
    return d, json.loads((d / "r.json").read_text())["duration"]


def test_yaml_is_the_csv_optimal_motion(outputs_2r) -> None:
    d, duration = outputs_2r
    msg = yaml.safe_load((d / "r.yaml").read_text())
    assert list(msg) == ["header", "joint_names", "points"]
    assert msg["header"] == {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""}
    assert_same_as_csv(msg, d / "r.csv", "optimal", duration)
    # and not the reference: the optimum moves joint2 differently
    _, _, ref = read_csv(d / "r.csv", "reference")
    q = np.array([p["positions"] for p in msg["points"]])
    assert np.max(np.abs(q - ref["positions"])) > 1e-3


def test_rosbag_is_an_mcap_bag_of_the_csv_motion(outputs_2r) -> None:
    d, duration = outputs_2r
    assert sorted(p.name for p in (d / "bag").iterdir()) == ["bag.mcap", "metadata.yaml"]
    meta = yaml.safe_load((d / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["message_count"] == 1
    [(topic, msgtype, msg)] = bag_messages(d / "bag")
    assert topic == ROS_TOPIC == "/joint_trajectory"
    assert msgtype == TRAJECTORY_TYPE == "trajectory_msgs/msg/JointTrajectory"
    assert msg.header.stamp.sec == msg.header.stamp.nanosec == 0 and msg.header.frame_id == ""
    assert_same_as_csv(as_data(msg), d / "r.csv", "optimal", duration)
    # bit for bit the YAML's message
    assert as_data(msg) == {
        k: v for k, v in yaml.safe_load((d / "r.yaml").read_text()).items() if k != "header"
    }
    assert not [p for p in d.iterdir() if p.name.startswith(".")]  # no temporary left


def test_reference_law_and_the_goal_form(tmp_path) -> None:
    cv, gy, js = tmp_path / "r.csv", tmp_path / "goal.yaml", tmp_path / "r.json"
    p = run(
        "optimize", "planar_2r", *MOVE, "--dt", "0.05", "--csv", str(cv), "--json", str(js),
        "--ros-yaml", str(gy), "--ros-yaml-law", "reference", "--ros-yaml-goal",
    )  # fmt: skip
    assert p.returncode == 0 and p.stderr == "", p.stderr
    goal = yaml.safe_load(gy.read_text())
    assert list(goal) == ["trajectory"]
    assert_same_as_csv(goal["trajectory"], cv, "reference", json.loads(js.read_text())["duration"])
    # a FollowJointTrajectory goal: it maps onto the goal's fields (those common to
    # every ROS 2 release of control_msgs) and survives CDR serialisation
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(
        get_types_from_msg(
            "string name\nfloat64 position\nfloat64 velocity\nfloat64 acceleration\n"
            "float64 effort\n",
            "control_msgs/msg/JointTolerance",
        )
        | get_types_from_msg(
            "trajectory_msgs/JointTrajectory trajectory\n"
            "control_msgs/JointTolerance[] path_tolerance\n"
            "control_msgs/JointTolerance[] goal_tolerance\n"
            "builtin_interfaces/Duration goal_time_tolerance\n",
            "control_msgs/action/FollowJointTrajectory_Goal",
        )
    )
    kind = "control_msgs/action/FollowJointTrajectory_Goal"
    back = store.deserialize_cdr(store.serialize_cdr(ros_message(goal, kind, store), kind), kind)
    assert as_data(back.trajectory) == {
        k: v for k, v in goal["trajectory"].items() if k != "header"
    }
    assert back.goal_tolerance == [] and back.goal_time_tolerance.sec == 0
    with pytest.raises(InvalidInputError, match="no field trajectoryy"):
        ros_message({"trajectoryy": goal["trajectory"]}, kind, store)


def test_ur5_yaml_and_bag_match_the_csv(tmp_path) -> None:
    cv, ry, bag, js = tmp_path / "r.csv", tmp_path / "r.yaml", tmp_path / "bag", tmp_path / "r.json"
    p = run(
        "optimize", "ur5", *UR5_MOVE, "--no-collision", "--dt", "0.02", "--csv", str(cv),
        "--json", str(js), "--ros-yaml", str(ry), "--rosbag", str(bag), "--ros-effort",
    )  # fmt: skip
    assert p.returncode == 0 and p.stderr == "", p.stderr
    duration = json.loads(js.read_text())["duration"]
    msg = yaml.safe_load(ry.read_text())
    assert len(msg["joint_names"]) == 6
    assert_same_as_csv(msg, cv, "optimal", duration, effort=True)
    [(_, _, from_bag)] = bag_messages(bag)
    assert_same_as_csv(as_data(from_bag), cv, "optimal", duration, effort=True)
    efforts = np.array([pt["effort"] for pt in msg["points"]])
    assert np.max(np.abs(efforts)) > 1.0  # real torques [N m], not zeros


@pytest.mark.parametrize(
    ("t", "sec", "nanosec"),
    [
        (0.0, 0, 0),
        (1.5, 1, 500_000_000),
        (0.7499056267284114, 0, 749_905_627),
        (2.9999999999, 3, 0),  # rounds up to 10^9 ns: carried into sec
        (3.0000000004, 3, 0),
        (12.000000001, 12, 1),
    ],
)
def test_time_from_start_rounds_to_the_nanosecond_with_carry(t, sec, nanosec) -> None:
    assert time_from_start(t) == {"sec": sec, "nanosec": nanosec}


@pytest.fixture(scope="module")
def result_2r(arm):
    return ptpopt.optimize(arm, *paper_move(arm, "righty"))


def test_bad_api_inputs_raise_specific_errors(arm, result_2r, chain_factory, tmp_path) -> None:
    res = result_2r
    with pytest.raises(InvalidInputError, match="not the result's"):
        joint_trajectory(chain_factory(3, 0), res, 0.1)
    for bad in (0.0, -0.01, float("nan"), float("inf")):
        with pytest.raises(InvalidInputError, match="dt must be a finite time > 0 s"):
            joint_trajectory(arm, res, bad)
    with pytest.raises(InvalidInputError, match="optimal, reference"):
        joint_trajectory(arm, res, 0.1, law="best")
    with pytest.raises(InvalidInputError, match="time_from_start"):
        time_from_start(-1e-3)
    (tmp_path / "bag").mkdir()
    (tmp_path / "bag" / "keep.txt").write_text("x")
    with pytest.raises(InvalidInputError, match="already exists"):
        write_rosbag(tmp_path / "bag", arm, res, 0.1)
    assert [p.name for p in (tmp_path / "bag").iterdir()] == ["keep.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]


def test_without_the_ros_extra_the_error_names_it(arm, result_2r, tmp_path, monkeypatch) -> None:
    res = result_2r
    monkeypatch.setitem(sys.modules, "yaml", None)  # import yaml -> ImportError
    with pytest.raises(MissingDependencyError, match=r'PyYAML: pip install "ptpopt\[ros\]"'):
        write_ros_yaml(tmp_path / "r.yaml", arm, res, 0.1)
    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)
    with pytest.raises(MissingDependencyError, match=r'rosbags: pip install "ptpopt\[ros\]"'):
        write_rosbag(tmp_path / "bag", arm, res, 0.1)
    assert not list(tmp_path.iterdir())


def test_a_staged_new_folder_is_all_or_nothing(tmp_path) -> None:
    """A bag folder that appears before the commit: nothing is left, the other file neither."""
    with pytest.raises(PtpoptError, match="already exists"), StagedOutputs() as staged:
        f = staged.file(tmp_path / "a.txt")
        f.write_text("a")
        folder = staged.new_directory(tmp_path / "bag")
        folder.mkdir()
        (folder / "x").write_text("x")
        (tmp_path / "bag").mkdir()  # someone else's, made meanwhile
        staged.commit()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]
    assert not list((tmp_path / "bag").iterdir())
    with StagedOutputs() as staged:  # and the normal case: renamed whole
        folder = staged.new_directory(tmp_path / "sub" / "bag2")
        folder.mkdir()
        (folder / "x").write_text("x")
        staged.commit()
    assert [p.name for p in (tmp_path / "sub").iterdir()] == ["bag2"]
    assert (tmp_path / "sub" / "bag2" / "x").read_text() == "x"


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (("--dt", "0"), ("--dt", "> 0 s")),
        (("--dt", "-0.01"), ("--dt", "> 0 s")),
        (("--dt", "1e-7"), ("--dt", "trajectory points", "larger --dt")),
        (("--ros-yaml-goal",), ("--ros-yaml-goal needs --ros-yaml",)),
        (("--ros-law", "reference"), ("--ros-law needs",)),
        (("--ros-effort",), ("--ros-effort needs",)),
    ],
)
def test_cli_bad_inputs_give_one_error_line(tmp_path, args, words) -> None:
    out = tmp_path / "out"
    ros = ("--ros-yaml", str(out / "r.yaml"), "--rosbag", str(out / "bag"))
    if args[0] in ("--ros-yaml-goal", "--ros-law", "--ros-effort"):
        ros = ("--csv", str(out / "r.csv"))
    line = one_error_line(run("optimize", "planar_2r", *MOVE, *ros, *args))
    for w in words:
        assert w in line, line
    assert not out.exists()  # nothing written


def test_cli_refuses_an_existing_bag_before_the_work(tmp_path) -> None:
    (tmp_path / "bag").mkdir()
    p = run(
        "optimize", "planar_2r", *MOVE, "--rosbag", str(tmp_path / "bag"),
        "--csv", str(tmp_path / "r.csv"),
    )  # fmt: skip
    line = one_error_line(p)
    assert "--rosbag" in line and "already exists" in line and p.stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bag"]
    assert not list((tmp_path / "bag").iterdir())


# moveit_resources' panda_moveit_config/config/joint_limits.yaml, rebuilt here with its
# structure (robot_description_planning:, jerk entries, two finger joints) and numbers
PANDA_MOVEIT_LIMITS = {
    **{f"panda_joint{k}": (2.175, a) for k, a in zip(range(1, 5), (3.75, 1.875, 2.5, 3.125))},
    **{f"panda_joint{k}": (2.61, a) for k, a in zip(range(5, 8), (3.75, 5.0, 5.0))},
}


def _moveit_limits_file(path: Path) -> Path:
    lines = ["robot_description_planning:", "  joint_limits:"]
    for name, (v, a) in PANDA_MOVEIT_LIMITS.items():
        lines += [f"    {name}:", "      has_velocity_limits: true", f"      max_velocity: {v}",
                  "      has_acceleration_limits: true", f"      max_acceleration: {a}",
                  "      has_jerk_limits: true", "      max_jerk: 500.0"]  # fmt: skip
    for finger in ("panda_finger_joint1", "panda_finger_joint2"):
        lines += [f"    {finger}:", "      has_velocity_limits: true",
                  "      max_velocity: 0.1", "      has_acceleration_limits: false",
                  "      max_acceleration: 0.0"]  # fmt: skip
    path.write_text("\n".join(lines) + "\n")
    return path


def test_panda_with_moveit_limits_every_output_sample_keeps_them(tmp_path) -> None:
    """Every sample of the CSV, the YAML and the bag keeps the speed, acceleration and
    effort limits, on the Panda with moveit_resources' joint_limits.yaml; a saving is
    reported. The jerk limits are said to be unhonoured."""
    limits = _moveit_limits_file(tmp_path / "joint_limits.yaml")
    move = (
        "--start",
        "0,-0.785,0,-2.356,0,1.571,0.785",
        "--goal",
        "0.785,-0.175,0.262,-2.007,0,1.92,0.785",
    )
    files = {k: tmp_path / n for k, n in (("csv", "m.csv"), ("yaml", "m.yaml"), ("bag", "bag"),
                                          ("json", "m.json"))}  # fmt: skip
    p = run("optimize", "panda", *move, "--joint-limits", str(limits), "--dt", "0.002",
            "--csv", str(files["csv"]), "--ros-yaml", str(files["yaml"]),
            "--rosbag", str(files["bag"]), "--ros-effort",
            "--json", str(files["json"]))  # fmt: skip
    assert p.returncode == 0, p.stderr
    assert "warning: jerk limits of panda_joint1" in p.stderr  # said, not silent
    result = json.loads(files["json"].read_text())
    assert result["saving_percent"] > 0
    robot = ptpopt.load_robot("panda")
    names = list(robot.joint_names)
    vmax = np.array([PANDA_MOVEIT_LIMITS[n][0] for n in names])
    amax = np.array([PANDA_MOVEIT_LIMITS[n][1] for n in names])
    effort = robot.urdf_effort
    assert np.all(np.isfinite(effort))

    def keeps(v, a, tau, what):
        assert np.all(np.abs(v) <= vmax * (1 + 1e-9)), what
        assert np.all(np.abs(a) <= amax * (1 + 1e-9)), what
        if tau is not None:
            assert np.all(np.abs(tau) <= effort * (1 + 1e-9)), what

    for law in ("reference", "optimal"):
        got, _, data = read_csv(files["csv"], law)
        assert got == names
        keeps(data["velocities"], data["accelerations"], data["effort"], f"csv {law}")
        # the acceleration limit binds somewhere: the check is not vacuous
        assert np.max(np.abs(data["accelerations"]) / amax) > 0.99
    msg = yaml.safe_load(files["yaml"].read_text())
    for source in (msg, as_data(bag_messages(files["bag"])[0][2])):
        pts = source["points"]
        v, a, e = (np.array([q[f] for q in pts], dtype=float) for f in FIELDS[1:])
        keeps(v, a, e, "ros")
