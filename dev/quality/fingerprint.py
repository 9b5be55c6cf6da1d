"""Bit-identity fingerprint of ptpopt's results, for refactors that must not move them.

Prints, as float hex, the energies, ``T``, the law parameters ``x``, ``nfev``,
the clearance and the friction losses of: the README's 2R move (the paper's
law and the piecewise-linear fast and thorough searches), the paper's four cases, the
README's UR5 move (both laws), two seeded Panda moves (bundled friction), and
one ``energy()`` breakdown. About a minute on 2 cores.

Run on two trees and compare::

    PYTHONPATH=<tree A> python3 dev/quality/fingerprint.py > a.txt
    PYTHONPATH=<tree B> python3 dev/quality/fingerprint.py > b.txt
    diff a.txt b.txt        # empty: bit-identical
"""

from __future__ import annotations

from typing import Any

import numpy as np

import ptpopt
from ptpopt import load_robot, optimize
from ptpopt.optimize import PiecewiseLinearOptions
from ptpopt.paper import run_paper

UR5_MOVE = ([0, -1.57, 1.57, -1.57, -1.57, 0], [1.2, -1.05, 1.22, -1.75, -1.57, 0.52])
"""The README's UR5 move [rad]."""


def hexes(x: Any) -> str:
    """Every float of ``x`` in hex (exact)."""
    return " ".join(float(v).hex() for v in np.atleast_1d(np.asarray(x, dtype=float)).ravel())


def show(tag: str, r: Any) -> None:
    """One line per result."""
    dmin = r.min_distance_opt if r.min_distance_opt is not None else np.nan
    print(
        tag, r.status, hexes(r.energy_ref), hexes(r.energy_opt), hexes(r.duration),
        "x=", hexes(r.x), "nfev=", r.nfev, "dmin=", hexes(dmin),
        "fr=", hexes([r.friction_loss_ref, r.friction_loss_opt]),
    )  # fmt: skip


def main() -> None:
    fast = {"law": "piecewise-linear", "law_options": PiecewiseLinearOptions(search="fast")}
    rob = load_robot("planar_2r")
    qs, qg = (ptpopt.planar_ik(rob, xy, "righty") for xy in ((0.3, 0.0), (0.0, 0.4)))
    show("2r-readme", optimize(rob, qs, qg))
    show("2r-pl-fast", optimize(rob, qs, qg, **fast))
    # the thorough search's SQP runs the numpy gradient (ptpopt.model.adjoint._vjp_numpy)
    show("2r-pl-thorough", optimize(rob, qs, qg, law="piecewise-linear"))
    for case, _robot, res in run_paper():
        show(f"paper-{case}", res)
    ur5 = load_robot("ur5")
    show("ur5-readme", optimize(ur5, *UR5_MOVE))
    show("ur5-pl-fast", optimize(ur5, *UR5_MOVE, **fast))
    pan = load_robot("panda")
    rng = np.random.default_rng(3)
    lo, hi = pan.lower, pan.upper
    for k in range(2):
        a = lo + (hi - lo) * rng.uniform(0.2, 0.8, lo.size)
        b = lo + (hi - lo) * rng.uniform(0.2, 0.8, lo.size)
        res = optimize(pan, a, b)
        show(f"panda-{k}", res)
    print("energy()", repr(ptpopt.energy(pan, res.optimal))[:400])


if __name__ == "__main__":
    main()
