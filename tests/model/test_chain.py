"""Chain selection on real URDFs of example-robot-data that ptpopt does not bundle.

For each robot the chain model (rotor inertia 0) must give the torques of
Pinocchio's RNEA on the *full* URDF with every other joint at its locked
value, gravity included, to 1e-10; and one optimisation runs end to end.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import ptpopt
from ptpopt.cli import main
from ptpopt.exceptions import InvalidInputError, UnknownJointError, URDFError
from ptpopt.model.library import arm_spec, example_robot_data_dir
from ptpopt.optimize import DoubleTrapezoidOptions

ERD = example_robot_data_dir()
TIAGO = ERD / "tiago_description/robots/tiago.urdf"
TIAGO_DUAL = ERD / "tiago_description/robots/tiago_dual.urdf"
BAXTER = ERD / "baxter_description/urdf/baxter.urdf"
TALOS = ERD / "talos_data/robots/talos_reduced.urdf"
SO101 = ERD / "so_arm_description/urdf/so101.urdf"

# illustrative drives for URDFs without drive data (rotor inertia 0: the
# chain model must then be exactly the URDF's rigid-body model)
RIGID = dict(
    gear_ratio=100, rotor_inertia=0.0, torque_constant=0.1, resistance=1.0, motor_speed_limit=300.0
)
DRIVE = {**RIGID, "rotor_inertia": 1e-5}
FAST = dict(
    law_options=DoubleTrapezoidOptions(grid=(2, 3), sweeps=1, maxiter=10, polish_starts=1),
    collision=False,
)

# name -> (URDF, chain, lock, start, goal); the moves keep a few joints still, which
# keeps the optimisations of this file at a few seconds in all
CASES = {
    # mobile manipulator: wheels, torso lift, head, a 7-joint arm and a hand
    "tiago": (
        TIAGO,
        ("torso_lift_link", "arm_7_link"),
        {"torso_lift_joint": 0.2, "head_1_joint": 0.5},
        (0.5, 0.2, 0.0, 1.0, 0.0, 0.3, 0.0),
        (1.2, -0.5, 0.0, 1.8, 0.0, 0.3, 0.0),
    ),
    # the same arm seen from a base that is rotated (arm_1, arm_2 locked)
    "tiago_tilted": (
        TIAGO,
        ("arm_2_link", "arm_7_link"),
        {"arm_1_joint": 0.4, "arm_2_joint": 0.7},
        (0.0, 1.0, 0.0, 0.3, 0.0),
        (0.8, 1.8, 0.8, -0.3, 0.6),
    ),
    # dual-arm robots: the right arm of TIAGo++, the left arm of Baxter
    "tiago_dual": (
        TIAGO_DUAL,
        ("torso_lift_link", "arm_right_7_link"),
        {"arm_left_4_joint": 1.0},
        (0.5, 0.2, 0.0, 1.0, 0.0, 0.3, 0.0),
        (1.2, -0.5, 0.8, 1.8, 0.8, -0.3, 0.6),
    ),
    "baxter": (
        BAXTER,
        ("left_arm_mount", "left_gripper"),
        {"right_s1": -0.5, "l_gripper_l_finger_joint": 0.01},
        (0.0, -0.5, 0.0, 1.0, 0.0, 0.5, 0.0),
        (0.8, 0.3, 0.5, 1.8, 0.5, 1.0, 0.8),
    ),
    # a humanoid's arm, the torso bent: BASE is tilted, gravity is not along -z
    "talos": (
        TALOS,
        ("torso_2_link", "arm_left_7_link"),
        {"torso_1_joint": 0.2, "torso_2_joint": 0.3},
        (-0.2, 0.5, 0.0, -1.0, 0.0, 0.0, 0.0),
        (0.3, 1.2, 0.6, -1.0, 0.0, 0.0, 0.0),
    ),
    # a hobby arm whose chain ends in the gripper's jaw: the gripper is locked
    "so101": (
        SO101,
        ("base_link", "moving_jaw_so101_v1_link"),
        {},
        (-0.5, -0.5, 0.5, 0.3, 0.0),
        (0.6, 0.3, -0.2, 0.3, 0.0),
    ),
}


def _set(model, q, name, value):
    j = model.joints[model.getJointId(name)]
    if j.nq == 2:  # continuous
        q[j.idx_q : j.idx_q + 2] = np.cos(value), np.sin(value)
    else:
        q[j.idx_q] = value


def _full_state(full, robot, q, v, a):
    qf, vf, af = pin.neutral(full), np.zeros(full.nv), np.zeros(full.nv)
    for name, value in robot.locked.items():
        if full.existJointName(name):
            _set(full, qf, name, value)
    for k, name in enumerate(robot.joint_names):
        _set(full, qf, name, q[k])
        idx = full.joints[full.getJointId(name)].idx_v
        vf[idx], af[idx] = v[k], a[k]
    return qf, vf, af


@pytest.mark.parametrize("case", list(CASES))
def test_chain_torques_equal_rnea_of_the_full_urdf(case):
    urdf, chain, lock, _, _ = CASES[case]
    robot = ptpopt.load_robot(urdf, chain=chain, lock=lock, default_drive=RIGID)
    assert robot.chain == chain and robot.end_effector == chain[1]
    assert not set(robot.joint_names) & set(robot.locked)
    full = pin.buildModelFromUrdf(str(urdf), mimic=True)
    data = full.createData()
    assert full.gravity.linear == pytest.approx([0, 0, -9.81])
    rng = np.random.default_rng(16)
    lo, hi = np.maximum(robot.lower, -2.0), np.minimum(robot.upper, 2.0)
    for _ in range(4):
        q = rng.uniform(lo, hi)
        v, a = rng.normal(size=(2, robot.n_joints))
        qf, vf, af = _full_state(full, robot, q, v, a)
        tau_full = pin.rnea(full, data, qf, vf, af)
        idx = [full.joints[full.getJointId(n)].idx_v for n in robot.joint_names]
        np.testing.assert_allclose(
            robot.inverse_dynamics(q, v, a), tau_full[idx], rtol=0, atol=1e-10
        )
        # positions are in BASE's frame, whose world pose is base_pose
        pin.framesForwardKinematics(full, data, qf)
        world = data.oMf[full.getFrameId(chain[1])].translation
        local = robot.link_positions(q)
        np.testing.assert_allclose(
            robot.base_pose[:3, :3] @ local + robot.base_pose[:3, 3], world, atol=1e-10
        )
    # gravity is the world's, expressed in BASE's frame
    np.testing.assert_allclose(robot.base_pose[:3, :3] @ robot.gravity, [0, 0, -9.81], atol=1e-12)


def test_tilted_bases_see_gravity_tilted():
    for case in ("tiago_tilted", "talos"):
        urdf, chain, lock, _, _ = CASES[case]
        robot = ptpopt.load_robot(urdf, chain=chain, lock=lock, default_drive=RIGID)
        assert abs(robot.gravity[2]) < 9.7, robot.gravity
        assert np.linalg.norm(robot.gravity) == pytest.approx(9.81)
    # an explicit gravity vector is a world vector too
    urdf, chain, lock, _, _ = CASES["talos"]
    up = ptpopt.load_robot(urdf, chain=chain, lock=lock, default_drive=RIGID, gravity=[0, 0, 9.81])
    np.testing.assert_allclose(up.gravity, -robot.gravity, atol=1e-12)


@pytest.mark.parametrize("case", ["tiago", "baxter", "talos", "so101"])
def test_chain_optimises_end_to_end(case):
    urdf, chain, lock, q0, q1 = CASES[case]
    # these references exceed their URDFs' efforts (test_chain_reference_over_its_effort_...):
    # the chain mechanics are tested without them
    robot = ptpopt.load_robot(
        urdf, chain=chain, lock=lock, default_drive=DRIVE, effort_limits=False
    )
    res = ptpopt.optimize(robot, q0, q1, **FAST)
    assert res.success, res.message
    assert res.energy_opt <= res.energy_ref + 1e-12
    rec = res.options["chain"]
    assert (rec["base"], rec["tip"]) == chain and rec["joints"] == list(robot.joint_names)
    assert rec["locked"] == dict(robot.locked)
    json.dumps(res.to_dict())


@pytest.mark.parametrize("case", ["tiago", "baxter", "talos"])
def test_chain_reference_over_its_effort_is_refused_naming_the_joint(case):
    """These arms' trapezoids at their URDF speed limits need more torque than their
    URDF <limit effort> allows (TALOS's arm_left_4_joint: 23.6 N m against 17.9 N m
    once ran silently): refused with status 3, the joint, the effort and the peak."""
    urdf, chain, lock, q0, q1 = CASES[case]
    robot = ptpopt.load_robot(urdf, chain=chain, lock=lock, default_drive=DRIVE)
    res = ptpopt.optimize(robot, q0, q1, **FAST)
    assert res.status == 3 and not res.success
    assert "effort limit" in res.message and "peak joint torque" in res.message
    assert "--no-effort-limits" in res.message  # and what to do about it


def test_load_side_branches_and_world():
    robot = ptpopt.load_robot(TIAGO, chain=("torso_lift_link", "arm_7_link"), default_drive=RIGID)
    assert robot.joint_names == tuple(f"arm_{k}_joint" for k in range(1, 8))
    # the hand rides on the arm as load, its 40 joints locked at 0
    assert "hand_palm_link" in robot.load_links and "wrist_ft_link" in robot.load_links
    assert robot.locked["hand_index_flex_1_joint"] == 0.0
    # the mobile base, head and wheels are fixed to the world
    assert {"base_link", "head_2_link", "wheel_left_link", "torso_lift_link"} <= set(
        robot.world_links
    )
    assert not {"arm_1_link", "arm_7_link"} & set(robot.load_links)
    # 0 outside a joint's limits: locked at the nearest limit
    talos = ptpopt.load_robot(TALOS, chain=("torso_2_link", "arm_left_7_link"), default_drive=RIGID)
    assert talos.locked["arm_right_4_joint"] == 0.0
    lo = ptpopt.load_robot(TIAGO, chain=("arm_1_link", "arm_7_link"), default_drive=RIGID)
    assert lo.locked["torso_lift_joint"] == 0.0


def test_chain_errors_name_links_and_candidate_tips():
    with pytest.raises(URDFError, match=r"'arm_8_link'.*candidate tips: .*arm_7_link") as info:
        ptpopt.load_robot(TIAGO, chain=("torso_lift_link", "arm_8_link"), default_drive=RIGID)
    assert "wheel_left_link" not in str(info.value)  # tips below BASE only
    with pytest.raises(URDFError, match=r"base link 'torso'.*did you mean"):
        ptpopt.load_robot(TIAGO, chain=("torso", "arm_7_link"), default_drive=RIGID)
    with pytest.raises(
        URDFError, match=r"'torso_2_link' is not downstream of base 'arm_left_7_link'"
    ):
        ptpopt.load_robot(TALOS, chain=("arm_left_7_link", "torso_2_link"), default_drive=RIGID)
    with pytest.raises(URDFError, match=r"'arm_left_1_link' is not downstream.*arm_right_7_link"):
        ptpopt.load_robot(TALOS, chain=("arm_right_1_link", "arm_left_1_link"), default_drive=RIGID)
    with pytest.raises(URDFError, match=r"no actuated joint.*arm_left_7_link"):
        ptpopt.load_robot(
            TALOS, chain=("arm_left_7_link", "gripper_left_base_link"), default_drive=RIGID
        )
    # a chain of gripper joints only: locked by the gripper rule, the message says so
    with pytest.raises(URDFError, match=r"all locked"):
        ptpopt.load_robot(
            TALOS, chain=("arm_left_7_link", "gripper_left_motor_double_link"), default_drive=RIGID
        )
    with pytest.raises(UnknownJointError, match="head_1_joint"):
        ptpopt.load_robot(
            TIAGO,
            chain=("torso_lift_link", "arm_7_link"),
            free=["head_1_joint"],
            default_drive=RIGID,
        )
    for bad in ("torso_lift_link", ("a", "b", "c"), 3, ("a", "")):
        with pytest.raises(InvalidInputError, match="chain must be"):
            ptpopt.load_robot(TIAGO, chain=bad, default_drive=RIGID)
    # without chain=, a branching URDF says how to pick the arm
    with pytest.raises(URDFError, match=r"not a serial chain.*--chain BASE:TIP.*arm_7_link"):
        ptpopt.load_robot(TIAGO, default_drive=RIGID)


def test_gripper_rule_on_so101_and_bundled_arms():
    # SO-101: the gripper is locked, with or without chain=; free= keeps it
    so = ptpopt.load_robot(SO101, default_drive=RIGID)
    assert so.n_joints == 5 and so.gripper_locked == ("gripper",) and so.locked == {"gripper": 0.0}
    kept = ptpopt.load_robot(SO101, default_drive=RIGID, free=["gripper"])
    assert kept.joint_names[-1] == "gripper" and not kept.gripper_locked
    ch = ptpopt.load_robot(
        SO101, chain=("base_link", "moving_jaw_so101_v1_link"), default_drive=RIGID
    )
    assert ch.gripper_locked == ("gripper",) and ch.end_effector == "moving_jaw_so101_v1_link"
    assert (
        ptpopt.load_robot(
            SO101, chain="base_link:moving_jaw_so101_v1_link", free=["gripper"], default_drive=RIGID
        ).n_joints
        == 6
    )
    # bundled arms from their URDFs, without their lock lists: the rule finds the grippers
    found = {}
    for name in ("ur5", "panda", "xarm7", "kinova", "z1"):
        spec = arm_spec(name)
        robot = ptpopt.load_robot(spec.urdf, drives=spec.sidecar)
        found[name] = robot.gripper_locked
        assert robot.joint_names == ptpopt.load_robot(name).joint_names
    assert found == {
        "ur5": (),
        "panda": ("panda_finger_joint1",),
        "xarm7": (),
        "kinova": (),
        "z1": ("jointGripper",),
    }
    # a parallel gripper at the chain's end: prismatic, with a mimic follower
    bx = ptpopt.load_robot(
        BAXTER, chain=("left_arm_mount", "l_gripper_l_finger"), default_drive=RIGID
    )
    assert bx.gripper_locked == ("l_gripper_l_finger_joint",) and bx.n_joints == 7


GANTRY = """<robot name="gantry">
  <link name="base"/><link name="l1"><inertial><mass value="1"/>
  <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="l2"><inertial><mass value="1"/>
  <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="x_axis" type="prismatic"><parent link="base"/><child link="l1"/>
    <axis xyz="1 0 0"/><limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
  <joint name="z_axis" type="prismatic"><parent link="l1"/><child link="l2"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="100" velocity="1"/></joint>
</robot>"""


def test_a_lone_prismatic_end_joint_is_an_arm_joint(tmp_path: Path):
    path = tmp_path / "gantry.urdf"
    path.write_text(GANTRY)
    robot = ptpopt.load_robot(path, default_drive=RIGID)
    assert robot.joint_names == ("x_axis", "z_axis") and not robot.gripper_locked


def test_cli_info_and_optimize_with_chain(tmp_path: Path, capsys):
    drives = tmp_path / "defaults.drives.toml"
    drives.write_text("[defaults]\n" + "".join(f"{k} = {v}\n" for k, v in DRIVE.items()))
    assert (
        main(
            ["info", str(TALOS), "--chain", "torso_2_link:arm_left_7_link", "--drives", str(drives)]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert "chain torso_2_link -> arm_left_7_link: arm_left_1_joint" in out
    assert "torso_1_joint=0" in out and "leg_right_6_joint=0" in out
    assert "locked by the gripper rule" not in out
    assert "carried as load:" in out and "gripper_left_base_link" in out
    # --free keeps the gripper of SO-101
    assert main(["info", str(SO101), "--drives", str(drives), "--free", "gripper"]) == 0
    assert "\ngripper " in capsys.readouterr().out
    out_json = tmp_path / "so101.json"
    rc = main(
        [
            "optimize",
            str(SO101),
            "--chain",
            "base_link:moving_jaw_so101_v1_link",
            "--drives",
            str(drives),
            "--start",
            "-0.5,-0.5,0.5,0.3,0",
            "--goal",
            "0.6,0.3,0.5,-0.3,0",
            "--json",
            str(out_json),
        ]
    )
    assert rc == 0
    payload = json.loads(out_json.read_text())
    assert payload["min_distance_opt"] > 0  # self-collision checked, the base included
    rec = payload["options"]["chain"]
    assert rec["base"] == "base_link" and rec["gripper_locked"] == ["gripper"]
    assert (
        main(["info", str(TIAGO), "--chain", "torso_lift_link:arm_9_link", "--drives", str(drives)])
        == 2
    )
    err = capsys.readouterr().err
    assert "arm_9_link" in err and "candidate tips: head_2_link, arm_7_link" in err
    assert main(["info", str(TIAGO), "--chain", "torso_lift_link", "--drives", str(drives)]) == 2


def test_the_collision_checker_sees_the_rest_of_the_robot():
    from ptpopt.collision import CollisionChecker

    robot = ptpopt.load_robot(TALOS, chain=("torso_2_link", "arm_left_7_link"), default_drive=RIGID)
    pairs = {frozenset(p) for p in CollisionChecker(robot, srdf=None).pairs}
    # the moving arm against the other arm and the legs, fixed to the world
    assert frozenset(("arm_left_4_link", "arm_right_4_link")) in pairs
    assert frozenset(("arm_left_7_link", "leg_left_3_link")) in pairs
    assert frozenset(("arm_right_4_link", "leg_left_3_link")) not in pairs  # both fixed
    # by default the SRDF beside the URDF drops the pairs it disables, and only those
    from ptpopt.collision.pairs import sibling_srdf, srdf_disabled_pairs

    disabled = srdf_disabled_pairs(sibling_srdf(TALOS))
    default = {frozenset(p) for p in CollisionChecker(robot).pairs}
    assert default == pairs - disabled
    assert frozenset(("arm_left_5_link", "arm_left_7_link")) in disabled & pairs


def test_sibling_srdf_is_found_in_the_ros_layout():
    from ptpopt.collision import sibling_srdf

    assert sibling_srdf(TALOS) == TALOS.parent.parent / "srdf" / "talos.srdf"
    assert sibling_srdf(BAXTER).suffix == ".srdf"


def test_talos_arm_optimises_from_the_cli_with_its_srdf(tmp_path: Path):
    """The convex hulls of arm_left_5/7 overlap at the start pose; TALOS's SRDF disables
    that pair. Without the SRDF the reference 'collides' (status 3, exit 1)."""
    import subprocess
    import sys

    drive = tmp_path / "drive.toml"
    drive.write_text("".join(f"{k} = {v}\n" for k, v in DRIVE.items()))
    cmd = [sys.executable, "-m", "ptpopt", "optimize", str(TALOS)]
    cmd += ["--chain", "torso_2_link:arm_left_7_link", "--default-drive", str(drive)]
    cmd += ["--lock", "torso_1_joint=0.2,torso_2_joint=0.3"]
    cmd += ["--start=-0.2,0.5,0,-1,0,0,0", "--goal", "0.3,1.2,0.6,-1,0,0,0"]
    out = subprocess.run([*cmd, "--no-effort-limits"], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "optimised" in out.stdout
    # with the URDF's efforts (the default) this reference is refused, naming the joint
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert out.returncode == 1 and "effort limit" in out.stderr and "arm_left_" in out.stderr
