"""The CasADi callbacks of the transcription: their buffer path gives what their DM path gives.

IPOPT evaluates the RNEA, its Jacobian and the Hessians through
:func:`ptpopt.transcription.dynamics.callback_class`'s ``eval_buffer``,
which reads CasADi's nonzero buffers (column-major) instead of building
DMs. Its function must see the same inputs as through ``eval``
(``np.asarray(DM).ravel()``: the whole matrix, row-major, zeros where the
sparsity has none), and its output must land on the same nonzeros.
"""

from __future__ import annotations

import numpy as np

from ptpopt.transcription.dynamics import _dense, _places, callback_class

from ..conftest import require

ca = require("casadi")  # the transcription's solver; fails under CI when missing


def _inputs() -> tuple[list, list]:
    """Sparsities of every kind the transcription uses, and values on them."""
    rng = np.random.default_rng(3)
    tri = ca.Sparsity.lower(3)  # a sparse 3 x 3: its nonzeros column-major
    sps = [
        ca.Sparsity.dense(4, 1),  # a dense column (the NLP's variables, multipliers)
        ca.Sparsity.dense(2, 3),  # a dense matrix
        tri,
        ca.Sparsity(5, 1),  # no nonzero at all (a Jacobian's nominal output)
    ]
    vals = [ca.DM(sp, rng.normal(size=sp.nnz()).tolist()) for sp in sps]
    return sps, vals


def test_the_buffer_path_sees_and_returns_what_the_dm_path_does() -> None:
    sps, vals = _inputs()
    out_sp = ca.Sparsity.upper(4)  # 10 nonzeros, written in their column-major order
    seen: dict[str, list] = {"calls": []}

    def fn(*xs: np.ndarray) -> np.ndarray:
        seen["calls"].append([x.copy() for x in xs])
        return np.arange(10.0) * float(sum(x.sum() for x in xs))

    Numeric = callback_class(ca)
    cb = Numeric("probe", sps, out_sp, fn)
    syms = [ca.MX.sym(f"x{i}", sp) for i, sp in enumerate(sps)]
    F = ca.Function("F", syms, [cb(*syms)])
    through_buffer = F(*vals)  # CasADi calls eval_buffer
    through_dm = cb.eval(vals)[0]  # the DM path, called directly
    buf_in, dm_in = seen["calls"]
    for a, b, v in zip(buf_in, dm_in, vals):
        assert a.shape == b.shape == (v.shape[0] * v.shape[1],)
        assert np.array_equal(a, b)
        assert np.array_equal(a, np.asarray(ca.densify(v)).ravel())
    assert through_buffer.sparsity() == through_dm.sparsity() == out_sp
    assert np.array_equal(np.asarray(through_buffer.nonzeros()), np.asarray(through_dm.nonzeros()))
    assert np.any(np.asarray(through_buffer.nonzeros()) != 0)


def test_an_input_given_as_zero_reaches_the_function_as_zeros() -> None:
    # a structural zero (no nonzeros) where the callback wants a dense column
    seen: list[np.ndarray] = []

    def fn(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        seen.append(y.copy())
        return x * 2.0

    cb = callback_class(ca)("zero", [ca.Sparsity.dense(3, 1)] * 2, ca.Sparsity.dense(3, 1), fn)
    x = ca.MX.sym("x", 3)
    F = ca.Function("F", [x], [cb(x, ca.MX(3, 1))])
    assert np.array_equal(np.asarray(F([1.0, 2.0, 3.0])).ravel(), [2.0, 4.0, 6.0])
    assert np.array_equal(seen[-1], np.zeros(3))
    # and where CasADi passes no buffer at all (a null input), zeros too
    for sp in (ca.Sparsity.dense(3, 1), ca.Sparsity.lower(2)):
        dense = _dense(_places(sp), memoryview(b""))
        assert np.array_equal(dense, np.zeros(sp.shape[0] * sp.shape[1]))
