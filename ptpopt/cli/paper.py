"""``ptpopt paper``: the paper's four cases (Table 3), beside its published results."""

from __future__ import annotations

import argparse
import time
from typing import Any

import numpy as np

from ..exceptions import InvalidInputError
from ..optimize.piecewise_linear import MAX_KNOTS
from ..optimize.registry import LAWS
from .args import add_output_args, finite_float
from .outputs import precheck_outputs, provenance, write_outputs
from .report import progress_bar, say, verdict


def _paper_entry(case: Any) -> dict[str, Any]:
    return {
        "case": case.label,
        "elbow": case.elbow,
        "gravity": case.gravity,
        "paper": {
            "E_ref_mJ": case.paper_e_ref,
            "E_opt_mJ": case.paper_e_opt,
            "saving_percent": case.paper_saving,
            "h1": case.paper_h1,
            "alpha": case.paper_alpha,
        },
    }


def _case_label(case: Any) -> str:
    return f"case ({case.label}) {case.elbow}, gravity {'on' if case.gravity else 'off'}"


def run(args: argparse.Namespace) -> int:
    from ..paper import run_paper, table

    precheck_outputs(args, [])
    if args.law != "double-trapezoid":
        return _paper_law(args)
    if args.knots is not None or args.no_bound:
        raise InvalidInputError("--knots and --no-bound need --law piecewise-linear")
    t0 = time.perf_counter()
    results = run_paper(accel_fraction=args.accel_fraction)
    wall = time.perf_counter() - t0
    say(
        "The paper's four cases (Table 3) on robots/planar_2r.urdf, Table 1 taken literally,",
        f"Ta = {args.accel_fraction or 1 / 3:.4g} T. "
        "Our energies in J; the paper's in mJ as published.",
        table(results),
        f"optimised in {wall:.3f} s",
    )
    payload = None
    if args.json:
        payload = [
            {**_paper_entry(c), "result": r.to_dict(), **provenance(args, rb)}
            for c, rb, r in results
        ]
    say(*write_outputs(args, [(_case_label(c), rb, r) for c, rb, r in results], payload))
    return verdict([r for _, _, r in results])


def _paper_law(args: argparse.Namespace) -> int:
    """``paper --law L``: the comparison table; files hold the law ``L`` results."""
    from ..paper import compare_laws

    if args.accel_fraction is not None:
        raise InvalidInputError(f"--accel-fraction is not used with --law {args.law}")
    rows: list[tuple[Any, Any, dict[str, Any]]] = []
    bar = progress_bar(args, 4 * (3 + 2 * (not args.no_bound)), f"paper --law {args.law}")
    try:
        text = compare_laws(
            args.law, knots=args.knots, bound=not args.no_bound, results=rows, progress=bar.advance
        )
    finally:
        bar.close()
    say(text)

    def energy(x: float) -> float | None:
        return float(x) if np.isfinite(x) else None

    payload = None
    if args.json:
        payload = [
            {
                **_paper_entry(c),
                "law": args.law,
                "result": r["law"].to_dict(),
                "paper_law": r["paper"].to_dict(),
                "reshaped": r["reshaped"].to_dict(),
                "bound_a": energy(r["bound_a"]),
                "bound_b": energy(r["bound_b"]),
                **provenance(args, rb),
            }
            for c, rb, r in rows
        ]
    cases = [(f"{_case_label(c)}, {args.law}", rb, r["law"]) for c, rb, r in rows]
    say(*write_outputs(args, cases, payload))
    return verdict([r["law"] for _, _, r in rows])


def add_parser(sub: Any) -> None:
    what = "the paper's four cases (Table 3), beside its published results"
    p = sub.add_parser(
        "paper",
        help=what,
        description=f"Run {what}, on the bundled planar 2R arm.",
    )
    p.add_argument(
        "--law",
        default="double-trapezoid",
        choices=sorted(LAWS),
        help="with a richer law: compare it, the reshaped bottleneck and the bounds "
        "(the files then hold that law's results)",
    )
    p.add_argument(
        "--knots", type=int, help=f"knots of the piecewise-linear law (at most {MAX_KNOTS})"
    )
    p.add_argument("--no-bound", action="store_true", help="with --law: skip the bounds")
    p.add_argument("--accel-fraction", type=finite_float, default=None, help="Ta/T (default 1/3)")
    add_output_args(
        p, "write all four results as JSON", "write one offline HTML page with all cases"
    )
    p.add_argument("--quiet", action="store_true", help="no progress on stderr")
    p.set_defaults(func=run)
