"""The drive-aware robot model against the paper's closed form (eqs. 3-9)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

import ptpopt
from ptpopt import InvalidInputError
from ptpopt.exceptions import DriveError, UnknownJointError, URDFError
from ptpopt.model.rotors import rotor_body_model

from ..conftest import IM, IZZ1, IZZ2, KR, KT, L1, LC1, LC2, M1, M2, RA, VLIM, G

RTOL = 1e-10
"""Agreement required between Pinocchio and the closed form (relative)."""

ROBOTS = __import__("pathlib").Path(__file__).resolve().parents[2] / "robots"


def closed_form(q, v, a, gravity=True, rotors=True):
    """Paper eqs. (4)-(9): M, C v, g and tau for the 2R arm, written out."""
    im1 = im2 = IM if rotors else 0.0
    c2, s2 = math.cos(q[1]), math.sin(q[1])
    m11 = IZZ1 + M1 * LC1**2 + KR**2 * im1 + IZZ2 + M2 * (L1**2 + LC2**2 + 2 * L1 * LC2 * c2) + im2
    m12 = IZZ2 + M2 * (LC2**2 + L1 * LC2 * c2) + KR * im2
    m22 = IZZ2 + M2 * LC2**2 + KR**2 * im2
    M = np.array([[m11, m12], [m12, m22]])
    h = -M2 * L1 * LC2 * s2
    C = np.array([[h * v[1], h * (v[0] + v[1])], [-h * v[0], 0.0]])
    g0 = G if gravity else 0.0
    g1 = (M1 * LC1 + M2 * L1) * g0 * math.cos(q[0]) + M2 * LC2 * g0 * math.cos(q[0] + q[1])
    g2 = M2 * LC2 * g0 * math.cos(q[0] + q[1])
    g = np.array([g1, g2])
    return M, C @ v, g, M @ a + C @ v + g


def rel_err(x, y):
    return np.max(np.abs(x - y)) / max(np.max(np.abs(y)), 1e-300)


@pytest.mark.parametrize("gravity", [True, False])
def test_pinocchio_matches_closed_form(gravity):
    robot = ptpopt.load_robot("planar_2r", gravity=gravity)
    rng = np.random.default_rng(42)
    Q = rng.uniform(-np.pi, np.pi, (200, 2))
    V = rng.uniform(-4, 4, (200, 2))
    A = rng.uniform(-40, 40, (200, 2))
    tau = robot.inverse_dynamics(Q, V, A)
    for k in range(len(Q)):
        M, Cv, g, tau_cf = closed_form(Q[k], V[k], A[k], gravity)
        assert rel_err(robot.mass_matrix(Q[k]), M) < RTOL
        assert rel_err(robot.coriolis_matrix(Q[k], V[k]) @ V[k], Cv) < RTOL
        if gravity:
            assert rel_err(robot.gravity_torque(Q[k]), g) < RTOL
        else:
            assert np.all(robot.gravity_torque(Q[k]) == 0)
        assert rel_err(tau[k], tau_cf) < RTOL


def test_armature_option_misses_exactly_the_rotor_coupling():
    exact = ptpopt.load_robot("planar_2r", rotor_model="exact")
    arm = ptpopt.load_robot("planar_2r", rotor_model="armature")
    rng = np.random.default_rng(1)
    for q in rng.uniform(-3, 3, (20, 2)):
        D = exact.mass_matrix(q) - arm.mass_matrix(q)
        expected = np.array([[IM, KR * IM], [KR * IM, 0.0]])
        np.testing.assert_allclose(D, expected, rtol=1e-9, atol=1e-15)
        # and the armature model is the closed form with only kr^2 Im on the diagonal
        M, *_ = closed_form(q, np.zeros(2), np.zeros(2), rotors=True)
        np.testing.assert_allclose(arm.mass_matrix(q), M - expected, rtol=RTOL)


def test_rotors_are_folded_not_free_joints(arm):
    """The rotors add no joints (folded into the links); the reference form has
    them as mimic bodies."""
    assert arm.model.nq == arm.model.nv == 2
    assert arm.model.njoints == 3
    assert arm.joint_names == ("joint1", "joint2")
    reference = rotor_body_model(arm)
    assert reference.nq == reference.nv == 2
    rotors = [n for n in reference.names if n.endswith("__ptpopt_rotor")]
    assert sorted(rotors) == ["joint1__ptpopt_rotor", "joint2__ptpopt_rotor"]


def test_rotor_model_on_a_3d_chain(chain_factory):
    """Generic chains: the rotor terms equal Im (a.w_parent + kr qdot_j)^2 / 2."""
    exact = chain_factory(5, 3)
    arm = chain_factory(5, 3, rotor_model="armature")
    model, data = arm.model, arm.model.createData()
    rng = np.random.default_rng(0)
    for q in rng.uniform(-2, 2, (5, 5)):
        pin.computeJointJacobians(model, data, q)
        pin.updateFramePlacements(model, data)
        expected = np.zeros((5, 5))
        for j, name in enumerate(arm.joint_names):
            jid = model.getJointId(name)
            J_child = pin.getJointJacobian(model, data, jid, pin.LOCAL_WORLD_ALIGNED)[3:]
            axis = J_child[:, j]
            parent = model.parents[jid]
            J_par = (
                pin.getJointJacobian(model, data, parent, pin.LOCAL_WORLD_ALIGNED)[3:]
                if parent > 0
                else np.zeros((3, 5))
            )
            d = exact.drives[name]
            row = axis @ J_par  # angular speed of the parent about the rotor axis
            e = np.zeros(5)
            e[j] = d.gear_ratio
            full = d.rotor_inertia * np.outer(row + e, row + e)
            diag = d.rotor_inertia * np.outer(e, e)
            expected += full - diag
        np.testing.assert_allclose(
            exact.mass_matrix(q) - arm.mass_matrix(q), expected, rtol=1e-8, atol=1e-12
        )


def test_drive_data_read_from_the_urdf(arm):
    for name in arm.joint_names:
        d = arm.drives[name]
        assert d.gear_ratio == 120.0  # from <transmission><mechanicalReduction>
        assert d.rotor_inertia == 6e-7
        assert d.torque_constant == 1.5 and d.kv == 1.5
        assert d.resistance == 1.5 and d.inductance == 0.0 and d.efficiency == 1.0
        assert d.motor_speed_limit == pytest.approx(4000 * 2 * math.pi / 60, rel=1e-15)
    np.testing.assert_allclose(arm.velocity_limit, VLIM, rtol=1e-15)


def _write(tmp_path, text, name="arm.urdf"):
    path = tmp_path / name
    path.write_text(text)
    return path


def _edited_2r(**subs) -> str:
    text = (ROBOTS / "planar_2r.urdf").read_text()
    for old, new in subs.items():
        text = text.replace(old, new)
    return text


def test_transmission_and_extension_numbers_are_not_defaults(tmp_path):
    text = _edited_2r()
    text = text.replace(
        "<mechanicalReduction>120</mechanicalReduction>",
        "<mechanicalReduction>77.5</mechanicalReduction>",
        1,
    )
    text = text.replace('rotor_inertia="6e-7"', 'rotor_inertia="3.25e-6"', 1)
    text = text.replace('resistance="1.5"', 'resistance="0.73"', 1)
    robot = ptpopt.load_robot(_write(tmp_path, text))
    d1, d2 = robot.drives["joint1"], robot.drives["joint2"]
    assert (d1.gear_ratio, d1.rotor_inertia, d1.resistance) == (77.5, 3.25e-6, 0.73)
    assert (d2.gear_ratio, d2.rotor_inertia, d2.resistance) == (120.0, 6e-7, 1.5)
    # the joint limit follows the motor limit over the new ratio
    assert robot.velocity_limit[0] == pytest.approx(
        min(418.87902047863906 / 77.5, 3.490658503988659)
    )


def test_sidecar_overrides_and_is_read_exactly(tmp_path):
    side = _write(
        tmp_path,
        """
[defaults]
peak_torque = 2.5
[drives.joint2]
efficiency = 0.85
gear_ratio = 101.25
rotor_inertia = 1.5e-5
torque_constant = 0.42
back_emf_constant = 0.43
resistance = 2.2
inductance = 1e-3
motor_speed_limit = 300.0
""",
        "drives.toml",
    )
    robot = ptpopt.load_robot("planar_2r", drives=side)
    d2 = robot.drives["joint2"]
    assert (
        d2.gear_ratio,
        d2.rotor_inertia,
        d2.torque_constant,
        d2.kv,
        d2.resistance,
        d2.inductance,
        d2.efficiency,
    ) == (101.25, 1.5e-5, 0.42, 0.43, 2.2, 1e-3, 0.85)
    assert robot.velocity_limit[1] == pytest.approx(300.0 / 101.25)
    # [defaults] fills fields that neither the URDF nor the joint's table sets
    assert robot.drives["joint1"].peak_torque == 2.5 and d2.peak_torque == 2.5
    assert robot.drives["joint1"].efficiency == 1.0  # the URDF's value is kept
    assert robot.drives["joint1"].gear_ratio == 120.0


def test_explicit_gravity_vector():
    robot = ptpopt.load_robot("planar_2r", gravity=[9.81, 0, 0])
    q = np.array([0.3, -0.4])
    _, _, g_down, _ = closed_form(q, np.zeros(2), np.zeros(2))
    # turning gravity from -z to +x (by +90 degrees in the arm's plane) is the
    # same as turning the arm by -90 degrees under the usual gravity
    _, _, g_rot, _ = closed_form(q - np.array([math.pi / 2, 0]), np.zeros(2), np.zeros(2))
    np.testing.assert_allclose(robot.gravity_torque(q), g_rot, rtol=1e-12)
    assert not np.allclose(g_rot, g_down)


def test_bad_input_errors(tmp_path):
    with pytest.raises(URDFError, match="file not found"):
        ptpopt.load_robot(tmp_path / "missing.urdf")
    with pytest.raises(URDFError, match="malformed XML"):
        ptpopt.load_robot(_write(tmp_path, "<robot name='x'><link name='a'>", "bad.urdf"))
    with pytest.raises(URDFError, match="neither a URDF file nor a bundled robot"):
        ptpopt.load_robot("no_such_robot")
    no_drive = _edited_2r().replace('<ptpopt:drive joint="joint2"', '<ptpopt:unused joint="joint2"')
    no_drive = no_drive.replace(
        '<joint name="joint2"><hardwareInterface>', '<joint name="x"><hardwareInterface>'
    )
    with pytest.raises(DriveError, match="joint2"):
        ptpopt.load_robot(_write(tmp_path, no_drive, "nodrive.urdf"))
    zero = _edited_2r().replace(
        "<mechanicalReduction>120</mechanicalReduction>",
        "<mechanicalReduction>0</mechanicalReduction>",
        1,
    )
    with pytest.raises(DriveError, match="gear_ratio must be > 0"):
        ptpopt.load_robot(_write(tmp_path, zero, "zero.urdf"))
    neg = _edited_2r().replace('resistance="1.5"', 'resistance="-1"', 1)
    with pytest.raises(DriveError, match="resistance"):
        ptpopt.load_robot(_write(tmp_path, neg, "neg.urdf"))
    tree = _edited_2r().replace(
        '<joint name="joint2" type="revolute">\n    <parent link="link1"/>',
        '<joint name="joint2" type="revolute">\n    <parent link="base_link"/>',
    )
    with pytest.raises(URDFError, match="not a serial chain"):
        ptpopt.load_robot(_write(tmp_path, tree, "tree.urdf"))
    side = _write(tmp_path, "[drives.elbow]\ngear_ratio = 3\n", "bad.toml")
    with pytest.raises(UnknownJointError, match="elbow"):
        ptpopt.load_robot("planar_2r", drives=side)
    robot = ptpopt.load_robot("planar_2r")
    with pytest.raises(InvalidInputError, match="NaN"):
        robot.inverse_dynamics([np.nan, 0], [0, 0], [0, 0])
    with pytest.raises(InvalidInputError, match="shape"):
        robot.inverse_dynamics([0, 0, 0], [0, 0, 0], [0, 0, 0])


def test_missing_drive_opt_in_default(tmp_path):
    text = _edited_2r()
    text = text[: text.index("<!-- Gear ratios")] + "</robot>\n"
    path = _write(tmp_path, text, "bare.urdf")
    with pytest.raises(DriveError, match="joint1.*no drive data"):
        ptpopt.load_robot(path)
    robot = ptpopt.load_robot(
        path,
        default_drive=ptpopt.Drive(
            gear_ratio=50, rotor_inertia=1e-6, torque_constant=KT, resistance=RA
        ),
    )
    assert robot.drives["joint2"].gear_ratio == 50
    # no motor speed limit: the URDF's <limit velocity> is used
    np.testing.assert_allclose(robot.velocity_limit, 3.490658503988659)


def test_lock_and_continuous_joints(tmp_path):
    text = _edited_2r().replace(
        '<joint name="joint2" type="revolute">', '<joint name="joint2" type="continuous">'
    )
    robot = ptpopt.load_robot(_write(tmp_path, text, "cont.urdf"))
    assert math.isinf(robot.lower[1]) and math.isinf(robot.upper[1])
    assert robot.model.nq == 2
    locked = ptpopt.load_robot("planar_2r", lock={"joint2": 0.5})
    assert locked.joint_names == ("joint1",)
    full = ptpopt.load_robot("planar_2r")
    np.testing.assert_allclose(
        locked.link_positions([0.2]), full.link_positions([0.2, 0.5]), atol=1e-12
    )
    # joint 1 sees the whole arm with link 2 frozen at 0.5 rad; a locked
    # joint's rotor is not modelled, so exactly Im2 * a1 is missing
    q = np.array([0.2, 0.5])
    tau_full = full.inverse_dynamics(q, [1.0, 0.0], [2.0, 0.0])
    tau_locked = locked.inverse_dynamics([0.2], [1.0], [2.0])
    assert tau_locked[0] == pytest.approx(tau_full[0] - IM * 2.0, rel=1e-12)


def test_summary_mentions_every_joint(arm):
    text = arm.summary()
    assert "joint1" in text and "joint2" in text and "120" in text


def test_more_bad_input(tmp_path):
    with pytest.raises(DriveError, match="True is not a number"):
        ptpopt.load_robot("planar_2r", drives={"joint1": {"gear_ratio": True}})
    side = _write(tmp_path, "[drives.joint1]\nresistance = true\n", "bool.toml")
    with pytest.raises(DriveError, match="resistance=True"):
        ptpopt.load_robot("planar_2r", drives=side)
    with pytest.raises(InvalidInputError, match="gravity"):
        ptpopt.load_robot("planar_2r", gravity="yes")
    with pytest.raises(InvalidInputError, match="not a number"):
        ptpopt.load_robot("planar_2r", lock={"joint2": "abc"})
    with pytest.raises(ptpopt.exceptions.JointLimitViolation, match="joint2"):
        ptpopt.load_robot("planar_2r", lock={"joint2": 100.0})
    dup = _edited_2r().replace(
        '<joint name="tool_joint" type="fixed">', '<joint name="joint2" type="fixed">'
    )
    with pytest.raises(URDFError, match="used twice: joint2"):
        ptpopt.load_robot(_write(tmp_path, dup, "dup.urdf"))
    neg = _edited_2r().replace('<mass value="10"/>', '<mass value="-10"/>', 1)
    with pytest.raises(URDFError, match="negative mass"):
        ptpopt.load_robot(_write(tmp_path, neg, "negmass.urdf"))
    # a URDF velocity of 0 means "not given": the motor's limit is used
    zero_v = _edited_2r().replace('velocity="3.490658503988659"', 'velocity="0"')
    robot = ptpopt.load_robot(_write(tmp_path, zero_v, "zerov.urdf"))
    np.testing.assert_allclose(robot.velocity_limit, VLIM)
