"""How much more does a richer added law save than the paper's?

For each of the paper's four cases (Table 1, ``Ta = T/3``) this prints the
reference energy, the paper's double-trapezoid optimum
(:func:`ptpopt.optimize`), the piecewise-linear law on the free joints
(``law="piecewise-linear"``), the same with the bottleneck
reshaped, the direct-transcription bounds (variants a and b), the share of
the available saving each captures, and the wall times.

Run: ``python examples/05_richer.py [--knots 16] [--nodes 120] [--no-bound] [--no-warm-up]``.
"""

from __future__ import annotations

import argparse

from ptpopt.optimize.piecewise_linear import DEFAULT_KNOTS
from ptpopt.paper import compare_laws


def main() -> None:
    """Print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--knots", type=int, default=DEFAULT_KNOTS, help="uniform interior knots")
    ap.add_argument("--nodes", type=int, default=120, help="finest mesh of the bounds")
    ap.add_argument("--no-bound", action="store_true", help="skip the bounds (no casadi)")
    ap.add_argument(
        "--no-warm-up",
        action="store_true",
        help="no untimed first run (the times then include imports and caches)",
    )
    args = ap.parse_args()
    if not args.no_warm_up:
        compare_laws("piecewise-linear", knots=args.knots, bound=False)  # imports, caches
    print(
        compare_laws(
            "piecewise-linear", knots=args.knots, bound=not args.no_bound, bound_nodes=args.nodes
        )
    )


if __name__ == "__main__":
    main()
