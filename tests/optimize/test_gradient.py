"""The paper law's exact energy gradient (``optimize/double_trapezoid/gradient.py``).

Held to central differences of the search's own objective (the function the
searches minimise) in ``(alpha, h1)``, in the SQP's scaled variables and in
the valley's box coordinates, on the ur5, the Panda with its bundled
friction, the 2R (numpy loops) and every energy model; and the places where
it must hand back to differences: a wall of the order cell, a Coulomb step
inside a piece, an inductance, an active drive-limit penalty.
"""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt.energy import EnergyModel
from ptpopt.energy.quadrature import quadrature
from ptpopt.optimize.double_trapezoid import gradient
from ptpopt.optimize.double_trapezoid.active_set import Constraints, ScaledObjective
from ptpopt.optimize.double_trapezoid.search import SEARCH_NODES, BatchObjective, _box_gradient
from ptpopt.problem import build_problem

MODELS = [
    EnergyModel(),
    EnergyModel(bus="shared"),
    EnergyModel(recovery=0.4),
    EnergyModel(bus="shared", recovery=0.3, gearbox="physical"),
]
MOVES = {
    "ur5": ([0.0, -1.57, 1.57, -1.57, -1.57, 0.0], [1.2, -1.05, 1.22, -1.75, -1.57, 0.52]),
    "panda": ([0.0, -0.6, 0.2, -2.2, 0.1, 1.6, 0.6], [0.9, 0.2, -0.3, -1.4, -0.4, 2.3, -0.2]),
    "planar_2r": ([0.2, 0.5], [1.0, 1.2]),
}
MOVES["ur10"] = MOVES["ur5"]


def _objective(arm, model=None, **load):
    robot = ptpopt.load_robot(arm, **load)
    model = EnergyModel() if model is None else model
    q0, q1 = (np.array(x) for x in MOVES[arm])
    return BatchObjective(build_problem(robot, q0, q1), model=model)


def _central(obj, alpha, h1, h=1e-6):
    """Central differences of the objective in alpha (step h T) and h1 (step h)."""
    nf = alpha.shape[1]
    out = np.zeros((2, nf))
    for k, (x, step) in enumerate(((alpha, h * obj.problem.duration), (h1, h))):
        for f in range(nf):
            up, down = x.copy(), x.copy()
            up[0, f] += step
            down[0, f] -= step
            args = ((up, h1), (down, h1)) if k == 0 else ((alpha, up), (alpha, down))
            e = [obj.energy_ah(*a, SEARCH_NODES)[0] for a in args]
            out[k, f] = (e[0] - e[1]) / (2 * step)
    return out


def _points(obj, n, seed, umax=0.6):
    rng = np.random.default_rng(seed)
    nf = len(obj.problem.free)
    for _ in range(n):
        X = np.stack([rng.uniform(0.3, 0.7, nf), rng.uniform(-umax, umax, nf)], axis=-1)[None]
        yield X, *obj.parameters(X)


@pytest.mark.parametrize("arm", ["ur5", "panda", "ur10", "planar_2r"])
def test_gradient_matches_central_differences(arm):
    """ur5 frictionless; Panda with its bundled Gaz sigmoid; ur10 viscous and Coulomb."""
    obj = _objective(arm)
    if arm == "panda":
        assert obj.drives.sigmoid is not None
    umax = 0.6
    if arm == "ur10":  # small added laws: no joint reverses inside a piece
        assert obj.drives.has_coulomb
        umax = 0.05
    for _, alpha, h1 in _points(obj, 4, seed=1, umax=umax):
        g = gradient.energy_gradient(obj, alpha, h1, SEARCH_NODES)
        assert g is not None
        ref = _central(obj, alpha, h1)
        assert np.abs(np.stack(g) - ref).max() < 1e-6 * np.abs(ref).max()


@pytest.mark.parametrize("model", MODELS, ids=["paper", "shared", "recovery", "physical"])
def test_gradient_of_every_energy_model(model):
    obj = _objective("ur5", model)
    for _, alpha, h1 in _points(obj, 2, seed=2):
        g = gradient.energy_gradient(obj, alpha, h1, SEARCH_NODES)
        ref = _central(obj, alpha, h1)
        assert np.abs(np.stack(g) - ref).max() < 1e-6 * np.abs(ref).max()


@pytest.mark.parametrize("arm", ["ur5", "panda", "ur10"])
def test_compiled_pullback_matches_numpy(arm, monkeypatch):
    """The compiled path (the value's nodes, :func:`gradient._pullback`) against numpy's."""
    from ptpopt import _jit

    if _jit._numba() is None:
        pytest.skip("numba is not installed")
    obj = _objective(arm)
    real, seen = gradient.call, []

    def spy(fn, *args):
        seen.append(getattr(fn, "py_func", fn).__name__)
        return real(fn, *args)

    monkeypatch.setattr(gradient, "call", spy)
    umax = 0.05 if arm == "ur10" else 0.6
    compared = 0
    for _, alpha, h1 in _points(obj, 4, seed=7, umax=umax):
        with _jit.override("1"):
            fast = gradient.energy_gradient(obj, alpha, h1, SEARCH_NODES)
        with _jit.override("0"):
            slow = gradient.energy_gradient(obj, alpha, h1, SEARCH_NODES)
        assert (fast is None) == (slow is None)  # both hand back (ur10: a Coulomb step), or not
        if slow is not None:
            scale = np.abs(np.stack(slow)).max()
            assert np.abs(np.stack(fast) - np.stack(slow)).max() < 1e-12 * scale
            compared += 1
    assert compared >= 2 and seen.count("_pullback") == compared
    # a wall: both hand back
    on_wall = alpha.copy()
    on_wall[0, 0] = obj.problem.accel_time
    for flag in ("1", "0"):
        with _jit.override(flag):
            assert gradient.energy_gradient(obj, on_wall, h1, SEARCH_NODES) is None


def test_box_and_scaled_gradients():
    """The valley's box coordinates and the SQP's scaled ones, with their values to the bit."""
    obj = _objective("ur5")
    nf = len(obj.problem.free)
    cons = Constraints.of(obj.problem)
    for X, alpha, h1 in _points(obj, 2, seed=3):
        value, g = _box_gradient(obj, X, SEARCH_NODES, np.full(nf, 1e-7))
        assert value == obj(X, SEARCH_NODES)[0]
        ref = np.zeros((nf, 2))
        for f in range(nf):
            for c in range(2):
                up, down = X.copy(), X.copy()
                up[0, f, c] += 1e-6
                down[0, f, c] -= 1e-6
                ref[f, c] = (obj(up, SEARCH_NODES)[0] - obj(down, SEARCH_NODES)[0]) / 2e-6
        assert np.abs(g - ref).max() < 1e-5 * np.abs(ref).max()
        sobj = ScaledObjective(obj, cons, SEARCH_NODES, 2.0)
        z = cons.scale(alpha, h1)[0]
        obj.exact_gradient = False
        g_fd = sobj.grad(z)
        obj.exact_gradient = True
        sobj._cache.clear()
        gz = sobj.grad(z)
        assert np.abs(gz - g_fd).max() < 1e-4 * np.abs(gz).max()  # differences, step 1e-7
        assert sobj.fun(z) == float(sobj.values(z[None])[0])  # the cached value is fun's
        ga, gh = gradient.energy_gradient(obj, alpha, h1, SEARCH_NODES)
        np.testing.assert_allclose(gz[:nf], ga * obj.problem.duration / 2.0, rtol=1e-14)
        np.testing.assert_allclose(gz[nf:], gh * cons.vlim / 2.0, rtol=1e-14)


def test_differences_where_the_gradient_does_not_apply(monkeypatch):
    obj = _objective("ur5")
    p = obj.problem
    X, alpha, h1 = next(_points(obj, 1, seed=4))
    # a wall: an added law's breakpoint alpha on the reference's Ta
    on_wall = alpha.copy()
    on_wall[0, 0] = p.accel_time
    assert gradient.energy_gradient(obj, on_wall, h1, SEARCH_NODES) is None
    # an inductance
    la = _objective("ur5", default_drive=None)
    la.drives = type(la.drives)(**{**vars(la.drives), "inductance": la.drives.resistance * 1e-3})
    assert gradient.energy_gradient(la, alpha, h1, SEARCH_NODES) is None
    # the SQP then takes its differences
    cons = Constraints.of(p)
    sobj = ScaledObjective(obj, cons, SEARCH_NODES, 1.0)
    z = cons.scale(on_wall, h1)[0]
    assert sobj.exact_grad(z) is None and np.all(np.isfinite(sobj.grad(z)))


def test_a_coulomb_step_inside_a_piece_hands_back():
    """A free joint with Coulomb friction reversing between breakpoints: differences."""
    obj = _objective("ur10")
    nf = len(obj.problem.free)
    found = {True: 0, False: 0}
    rng = np.random.default_rng(5)
    for _ in range(40):
        X = np.stack([rng.uniform(0.1, 0.9, nf), rng.uniform(-0.3, 0.3, nf)], axis=-1)[None]
        alpha, h1 = obj.parameters(X)
        g = gradient.energy_gradient(obj, alpha, h1, SEARCH_NODES)
        found[g is None] += 1
        if g is None:  # the differences see the step: the energy cuts the piece there
            q, v = _node_speeds(obj, alpha, h1)
            assert gradient._reverses_inside(v, quadrature(SEARCH_NODES).x, obj.drives.coulomb)
    assert found[True] and found[False]


def _node_speeds(obj, alpha, h1):
    from ptpopt.optimize.double_trapezoid.states import state_function

    p = obj.problem
    edges, _ = gradient._edges(obj, alpha, p.accel_ratio)
    Q = quadrature(SEARCH_NODES)
    lo, hi = edges[:, :-1], edges[:, 1:]
    t = (lo + hi)[..., None] * 0.5 + 0.5 * (hi - lo)[..., None] * Q.x
    args = (p.duration, p.accel_time / p.duration, p.accel_ratio, obj.vpk, obj.q0)
    q, v, _ = state_function(edges, alpha, h1, *args, obj.free_index, obj.mix_added)(t)
    return q[0], v[0]


def test_an_active_penalty_hands_back():
    obj = _objective("ur5")
    obj.penalty, obj.e_ref = True, 1.0
    X, alpha, h1 = next(_points(obj, 1, seed=6))
    value, g = obj.value_and_gradient_ah(alpha, h1, SEARCH_NODES)
    assert g is not None and value == obj.energy_ah(alpha, h1, SEARCH_NODES)[0]
    obj.limits = tuple(0.01 * lim for lim in obj.limits)  # every drive far over its limits
    value, g = obj.value_and_gradient_ah(alpha, h1, SEARCH_NODES)
    assert g is None and value == obj.energy_ah(alpha, h1, SEARCH_NODES)[0]


def test_the_option_end_to_end():
    """``gradient="exact"``: recorded, every check passed, the energy near the default's."""
    from ptpopt.exceptions import InvalidInputError
    from ptpopt.optimize import DoubleTrapezoidOptions

    robot = ptpopt.load_robot("ur5")
    q0, q1 = (np.array(x) for x in MOVES["ur5"])
    default = ptpopt.optimize(robot, q0, q1)
    exact = ptpopt.optimize(robot, q0, q1, law_options=DoubleTrapezoidOptions(gradient="exact"))
    assert default.options["gradient"] == "differences" and exact.options["gradient"] == "exact"
    assert exact.status == 0 and exact.success
    assert abs(exact.energy_opt - default.energy_opt) < 1e-3 * default.energy_ref
    assert exact.nfev < default.nfev  # a gradient counts one candidate, not 1 + 2 n_free
    with pytest.raises(InvalidInputError, match="gradient must be one of"):
        DoubleTrapezoidOptions(gradient="analytic")
