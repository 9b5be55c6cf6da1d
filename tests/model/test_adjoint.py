"""The RNEA's exact vector-Jacobian product (:mod:`ptpopt.model.adjoint`).

``rnea_vjp`` returns the torques and the gradient of ``lam . tau`` in ``q``,
``qdot`` and ``qddot``. Held to Pinocchio (``rnea``, and ``lam^T`` times
``computeRNEADerivatives``) to 1e-10 of the scale on every bundled arm,
random 3D chains with unaligned axes, a branching tree and the paper's
closed-form 2R (eqs. 4-9), compiled and in numpy; and its consumers: the
transcription's Jacobian and Hessian, the piecewise-linear law's gradient.

Its forward half alone (``rnea_rows``, ``Robot.torques``) is the search's
compiled sample: held to Pinocchio's RNEA to 1e-13 of the scale on the same
arms, chains and tree, the same bits on one thread and two, and Pinocchio's
own numbers where it does not apply.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

import ptpopt
from ptpopt import _jit
from ptpopt.model import adjoint
from ptpopt.model.chains import random_chain_urdf

from .test_robot import closed_form

RTOL = 1e-10
"""Agreement required, relative to the largest entry of the reference."""

ARMS = ("planar_2r", "ur3", "ur5", "ur10", "panda", "kinova", "xarm7", "z1")

TREE = """<robot name="tree">
<link name="base"/>
<link name="trunk"><inertial><origin xyz="0 0 0.2"/><mass value="3"/>
 <inertia ixx="0.05" iyy="0.04" izz="0.02" ixy="0.001" ixz="0" iyz="0.002"/></inertial></link>
<link name="left"><inertial><origin xyz="0.1 0.05 0"/><mass value="1"/>
 <inertia ixx="0.01" iyy="0.02" izz="0.01" ixy="0" ixz="0.001" iyz="0"/></inertial></link>
<link name="right"><inertial><origin xyz="-0.1 0 0.05"/><mass value="1.5"/>
 <inertia ixx="0.02" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
<joint name="j0" type="revolute"><parent link="base"/><child link="trunk"/>
 <axis xyz="0 0 1"/><limit lower="-3" upper="3" velocity="2" effort="50"/></joint>
<joint name="j1" type="revolute"><parent link="trunk"/><child link="left"/>
 <origin xyz="0 0.1 0.4" rpy="0.3 0 0.2"/><axis xyz="0.6 0 0.8"/>
 <limit lower="-3" upper="3" velocity="2" effort="50"/></joint>
<joint name="j2" type="revolute"><parent link="trunk"/><child link="right"/>
 <origin xyz="0 -0.1 0.4"/><axis xyz="0 1 0"/>
 <limit lower="-3" upper="3" velocity="2" effort="50"/></joint>
</robot>"""


def _pinocchio(model, q, v, a, lam):
    """Torques and ``lam^T`` times Pinocchio's RNEA derivatives, sample by sample."""
    data = model.createData()
    tau, gq, gv, ga = [], [], [], []
    for s in range(q.shape[0]):
        tau.append(pin.rnea(model, data, q[s], v[s], a[s]).copy())
        pin.computeRNEADerivatives(model, data, q[s], v[s], a[s])
        M = np.triu(data.M) + np.triu(data.M, 1).T
        gq.append(lam[s] @ data.dtau_dq)
        gv.append(lam[s] @ data.dtau_dv)
        ga.append(lam[s] @ M)
    return tuple(np.array(x) for x in (tau, gq, gv, ga))


def _samples(n, S=40, seed=0):
    rng = np.random.default_rng(seed)
    q = rng.uniform(-3.0, 3.0, (S, n))
    v = rng.uniform(-3.0, 3.0, (S, n))
    a = rng.uniform(-20.0, 20.0, (S, n))
    lam = rng.normal(size=(S, n))
    return q, v, a, lam


def _errors(robot, seed=0):
    q, v, a, lam = _samples(robot.n_joints, seed=seed)
    ref = _pinocchio(robot.model, q, v, a, lam)
    got = robot.rnea_vjp(q, v, a, lam)
    return [np.abs(x - y).max() / np.abs(y).max() for x, y in zip(got, ref, strict=True)]


@pytest.fixture(params=["compiled", "numpy"])
def jit_mode(request, monkeypatch):
    if request.param == "compiled" and _jit._numba() is None:
        pytest.skip("numba is not installed")
    monkeypatch.setenv(_jit.JIT_ENV, "1" if request.param == "compiled" else "0")
    return request.param


@pytest.mark.parametrize("arm", ARMS)
def test_vjp_matches_pinocchio_on_every_bundled_arm(arm, jit_mode):
    robot = ptpopt.load_robot(arm)
    assert robot.has_rnea_vjp
    assert max(_errors(robot)) < RTOL


@pytest.mark.parametrize("n", [3, 6, 7])
def test_vjp_matches_pinocchio_on_random_chains(n, tmp_path, jit_mode):
    path = tmp_path / f"chain{n}.urdf"
    path.write_text(random_chain_urdf(n, seed=20 + n))
    robot = ptpopt.load_robot(path, gravity=True)
    kinds = {j.shortname() for j in list(robot.model.joints)[1:]}
    assert "JointModelRevoluteUnaligned" in kinds  # the general axis is exercised
    assert max(_errors(robot, seed=n)) < RTOL


def test_vjp_on_a_branching_tree(jit_mode):
    """Two children on one body: forces summed from both branches, both ways.

    ptpopt loads serial arms only; the recursion itself takes any tree
    (Pinocchio's model of the URDF, armatures set by hand).
    """
    model = pin.buildModelFromXML(TREE)
    model.armature[:] = [0.3, 0.1, 0.2]
    assert list(model.parents)[1:] == [0, 1, 1]
    A = adjoint.arrays(model)
    assert A is not None
    q, v, a, lam = _samples(3)
    ref = _pinocchio(model, q, v, a, lam)
    got = adjoint.rnea_vjp(A, q, v, a, lam)
    for x, y in zip(got, ref, strict=True):
        assert np.abs(x - y).max() < RTOL * np.abs(y).max()


def test_vjp_matches_the_paper_closed_form(jit_mode):
    """Eqs. (4)-(9): tau, and the gradient of lam . tau by central differences of the formula."""
    robot = ptpopt.load_robot("planar_2r")
    q, v, a, lam = _samples(2, S=20, seed=4)
    tau, gq, gv, ga = robot.rnea_vjp(q, v, a, lam)
    h = 1e-6
    for s in range(q.shape[0]):
        x = np.concatenate([q[s], v[s], a[s]])

        def phi(y, w=lam[s]):
            return w @ closed_form(y[:2], y[2:4], y[4:])[3]

        ref = closed_form(q[s], v[s], a[s])[3]
        assert np.abs(tau[s] - ref).max() < RTOL * np.abs(ref).max()
        grad = np.array([(phi(x + h * e) - phi(x - h * e)) / (2 * h) for e in np.eye(6)])
        got = np.concatenate([gq[s], gv[s], ga[s]])
        assert np.abs(got - grad).max() < 1e-7 * np.abs(grad).max()


def test_compiled_and_numpy_agree(monkeypatch):
    if _jit._numba() is None:
        pytest.skip("numba is not installed")
    robot = ptpopt.load_robot("panda")
    q, v, a, lam = _samples(7, S=64, seed=9)
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    jit = robot.rnea_vjp(q, v, a, lam)
    monkeypatch.setenv(_jit.JIT_ENV, "0")
    ref = robot.rnea_vjp(q, v, a, lam)
    for x, y in zip(jit, ref, strict=True):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-13 * np.abs(y).max())


TORQUE_RTOL = 1e-13
"""The compiled forward RNEA against Pinocchio's, relative to the largest torque."""


def _torque_error(robot, seed=0, S=300):
    q, v, a, _ = _samples(robot.n_joints, S=S, seed=seed)
    ref = robot.rnea_columns(q.T, v.T, a.T).T
    got = robot.torques(q, v, a)
    assert got.shape == ref.shape == (S, robot.n_joints)
    return np.abs(got - ref).max() / np.abs(ref).max()


@pytest.fixture
def compiled(monkeypatch):
    if _jit._numba() is None:
        pytest.skip("numba is not installed")
    monkeypatch.setenv(_jit.JIT_ENV, "1")


@pytest.mark.parametrize("arm", ARMS)
def test_compiled_torques_match_pinocchio_on_every_bundled_arm(arm, compiled):
    assert _torque_error(ptpopt.load_robot(arm)) < TORQUE_RTOL


@pytest.mark.parametrize("n", [3, 6, 7])
def test_compiled_torques_match_pinocchio_on_random_chains(n, tmp_path, compiled):
    path = tmp_path / f"chain{n}.urdf"
    path.write_text(random_chain_urdf(n, seed=20 + n))
    assert _torque_error(ptpopt.load_robot(path, gravity=True), seed=n) < TORQUE_RTOL


def test_compiled_torques_on_a_branching_tree(compiled):
    model = pin.buildModelFromXML(TREE)
    model.armature[:] = [0.3, 0.1, 0.2]
    A = adjoint.arrays(model)
    q, v, a, _ = _samples(3, S=50)
    out = np.full((50, 3), np.nan)
    adjoint.rnea_rows(A, q, v, a, out, 0, 20)
    adjoint.rnea_rows(A, q, v, a, out, 20, 50)
    data = model.createData()
    ref = np.array([pin.rnea(model, data, q[s], v[s], a[s]) for s in range(50)])
    assert np.abs(out - ref).max() < TORQUE_RTOL * np.abs(ref).max()


def test_compiled_torques_the_same_bits_on_one_thread_and_two(compiled):
    """The measured choice of threads alternates on the first calls: every call is equal."""
    from ptpopt import _threads

    robot = ptpopt.load_robot("ur5")
    q, v, a, _ = _samples(6, S=1000, seed=3)
    with _threads.team_override(2):
        runs = [robot.torques(q, v, a) for _ in range(4)]
    with _threads.team_override(1):
        runs.append(robot.torques(q, v, a))
    assert {k for (_, k) in robot._compiled_threads.times} == {1, 2}  # both were timed
    for r in runs[1:]:
        assert np.array_equal(r, runs[0])


@pytest.mark.parametrize("arm", ["ur5", "panda", "tree", "chain3", "chain7", "chain12"])
@pytest.mark.parametrize("per_sample", [False, True])
def test_blocked_torques_are_the_per_sample_sweeps_to_the_bit(
    arm, per_sample, compiled, tmp_path, monkeypatch
):
    """``rnea_rows`` (blocks of samples) gives the per-sample sweeps' torques, bit for bit.

    The per-sample sweeps are ``_outward`` and ``_inward`` as ``rnea_vjp``
    runs them (its first output). Ranges start and end inside blocks, and
    span one sample, none, a block and a few, several blocks; the inputs
    include zeros, a signed zero and large values. The random chains' axes
    are not aligned with their frames (no zero terms to hide a regrouped
    sum). ``per_sample``: the fallback where numba would vectorise the sines
    (``ptpopt._jit.vector_math``).
    """
    monkeypatch.setattr(adjoint, "vector_math", lambda: per_sample)
    if arm == "tree":
        model = pin.buildModelFromXML(TREE)
        model.armature[:] = [0.3, 0.1, 0.2]
    elif arm.startswith("chain"):
        n = int(arm[5:])
        path = tmp_path / f"{arm}.urdf"
        path.write_text(random_chain_urdf(n, seed=40 + n))
        model = ptpopt.load_robot(path, gravity=True).model
    else:
        model = ptpopt.load_robot(arm).model
    A = adjoint.arrays(model)
    n = A.parent.size
    B = adjoint.BLOCK
    S = 5 * B + 7
    q, v, a, lam = _samples(n, S=S, seed=17)
    q[0], v[1], a[2] = 0.0, -0.0, 0.0
    q[3] *= 40.0
    ref = adjoint.rnea_vjp(A, q, v, a, lam)[0]
    bounds = [0, 1, 2, B + 2, B + 2, 2 * B + 3, S]
    out = np.full((S, n), np.nan)
    for lo, hi in zip(bounds[:-1], bounds[1:], strict=True):
        adjoint.rnea_rows(A, q, v, a, out, lo, hi)
    assert np.array_equal(out.view(np.int64), ref.view(np.int64))


def test_torques_are_pinocchios_where_the_compiled_sample_does_not_apply(monkeypatch, tmp_path):
    """Compiled loops off, or a prismatic joint: Robot.torques is Pinocchio's RNEA, to the bit."""
    from .test_chain import GANTRY, RIGID

    monkeypatch.setenv(_jit.JIT_ENV, "0")
    robot = ptpopt.load_robot("ur5")
    q, v, a, _ = _samples(6, S=100)
    assert np.array_equal(robot.torques(q, v, a), robot.rnea_columns(q.T, v.T, a.T).T)
    monkeypatch.setenv(_jit.JIT_ENV, "1")
    path = tmp_path / "gantry.urdf"
    path.write_text(GANTRY)
    gantry = ptpopt.load_robot(path, default_drive=RIGID)
    q, v, a, _ = _samples(gantry.n_joints, S=100)
    assert np.array_equal(gantry.torques(q, v, a), gantry.rnea_columns(q.T, v.T, a.T).T)


def test_split_covers_every_range_and_raises_what_a_range_raises():
    from ptpopt import _threads

    seen = []
    _threads.split(10, 3, lambda lo, hi: seen.append((lo, hi)))
    assert sorted(seen) == [(0, 3), (3, 6), (6, 10)]

    def fail(lo, hi):
        if lo > 0:
            raise ValueError("helper range failed")

    with pytest.raises(ValueError, match="helper range failed"):
        _threads.split(10, 2, fail)


def test_prismatic_joints_are_not_covered(tmp_path):
    """A gantry (prismatic joints): no VJP; the transcription keeps its RNEA differences."""
    from ptpopt.transcription.dynamics import Dynamics

    from .test_chain import GANTRY, RIGID

    path = tmp_path / "gantry.urdf"
    path.write_text(GANTRY)
    robot = ptpopt.load_robot(path, default_drive=RIGID)
    assert adjoint.arrays(robot.model) is None and not robot.has_rnea_vjp
    assert not Dynamics(robot, 3).exact


def _exact_hessian_by_differences(dyn, x, mu):
    """Central differences of the exact Jacobian, contracted with ``mu`` (free columns only)."""
    P, k, n = dyn.npts, 3 * dyn.n, dyn.n
    h = 1e-5
    H = np.zeros((P, k, k))
    for c in range(k):
        xp, xm = x.reshape(P, k).copy(), x.reshape(P, k).copy()
        xp[:, c] += h
        xm[:, c] -= h
        dJ = (dyn.jacobian(xp.ravel()) - dyn.jacobian(xm.ravel())) / (2 * h)  # (P, d, r)
        H[:, :, c] = np.einsum("pdr,pr->pd", dJ, mu.reshape(P, n))
    mask = np.zeros(k, dtype=bool)
    mask[dyn._columns()] = True
    return H * mask[None, :, None] * mask[None, None, :]


@pytest.mark.parametrize("free", [None, (0, 2, 3)])
def test_transcription_derivatives_from_the_vjp(free):
    """Dynamics: the VJP Jacobian is the differences' to their error; the Hessian far closer."""
    from ptpopt.transcription.dynamics import Dynamics

    robot = ptpopt.load_robot("ur5")
    rng = np.random.default_rng(3)
    P = 4
    x = rng.uniform(-1.5, 1.5, (P, 3 * robot.n_joints)).ravel()
    mu = rng.normal(size=(P, robot.n_joints)).ravel()
    dyn = Dynamics(robot, P, free)
    assert dyn.exact
    J, H = dyn.jacobian(x), dyn.hessian(x, mu)
    ref = _exact_hessian_by_differences(dyn, x, mu)
    dyn.exact = False  # the RNEA differences, as for a prismatic joint
    J_fd, H_fd = dyn.jacobian(x), dyn.hessian(x, mu)
    scale = np.abs(ref).max()
    assert np.abs(J - J_fd).max() < 1e-9 * np.abs(J).max()
    assert np.abs(H - ref).max() < 1e-6 * scale
    # what the exact gradient improves on (1.2e-4 and 2.8e-4 of the scale measured); the
    # differences are still the Hessian a prismatic joint's arm gets, to their error
    assert 1e-5 * scale < np.abs(H_fd - ref).max() < 3e-3 * scale
    np.testing.assert_array_equal(H, H.transpose(0, 2, 1))
    if free is not None:
        other = np.setdiff1d(np.arange(3 * robot.n_joints), dyn._columns())
        assert not J[:, other].any() and not H[:, other].any() and not H[:, :, other].any()
