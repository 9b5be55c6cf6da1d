"""``ptpopt bound``: a bound IPOPT did not converge on is not a bound (exit 1, said on stderr)."""

from __future__ import annotations

from ..cli_run import MOVE, one_error_line, ptpopt
from ..conftest import require

require("casadi")  # the bound's solver (ptpopt[bound]); fails under CI when missing


def test_a_bound_that_did_not_converge_exits_1_and_says_so():
    """As the README's variant (b), which stops at IPOPT's iteration limit, but quicker."""
    p = ptpopt("bound", "planar_2r", *MOVE, "--variant", "b", "--nodes", "30", "--max-iter", "3")
    line = one_error_line(p, code=1)
    assert "bound (b)" in line and "Maximum_Iterations_Exceeded" in line
    assert "not a bound" in line and "--max-iter" in line
    assert "NOT CONVERGED" in p.stdout and "captures" not in p.stdout


def test_a_converged_bound_exits_0():
    p = ptpopt("bound", "planar_2r", *MOVE, "--variant", "a", "--nodes", "30")
    assert p.returncode == 0 and p.stderr == "", p.stderr
    assert "Solve_Succeeded" in p.stdout and "the planner captures" in p.stdout


def test_warm_start_gives_the_same_bound_from_the_planner_optimum():
    cold = ptpopt("bound", "planar_2r", *MOVE, "--variant", "a", "--nodes", "30")
    warm = ptpopt("bound", "planar_2r", *MOVE, "--variant", "a", "--nodes", "30", "--warm-start")
    assert warm.returncode == 0 and warm.stderr == "", warm.stderr

    def bound(out: str) -> float:
        line = next(x for x in out.splitlines() if x.startswith("bound (a)"))
        return float(line.split(":")[1].split("J")[0])

    assert abs(bound(warm.stdout) - bound(cold.stdout)) <= 1e-3 * bound(cold.stdout)


def test_hessian_option():
    """``--hessian`` picks IPOPT's Hessian; an unknown one is a usage error."""
    p = ptpopt("bound", "planar_2r", *MOVE, "--variant", "a", "--nodes", "30", "--hessian", "exact")
    assert p.returncode == 0 and "Solve_Succeeded" in p.stdout, p.stderr
    bad = ptpopt("bound", "planar_2r", *MOVE, "--hessian", "bfgs")
    assert bad.returncode == 2 and "--hessian" in bad.stderr
