"""Tests of the package layout: no cycles, no redirect modules, Status, law options."""

from __future__ import annotations

import ast
import dataclasses
import importlib
import json
from pathlib import Path

import numpy as np
import pytest

import ptpopt
from ptpopt.exceptions import InvalidInputError
from ptpopt.optimize import STATUS_MESSAGES, PiecewiseLinearOptions, Status, optimize
from ptpopt.paper import TABLE4, case_robot_and_move

PACKAGE = Path(ptpopt.__file__).resolve().parent
MAX_FUNCTION_LINES = 100  # the limit, docstrings included
REMOVED = (  # module paths of 0.1.0 that only redirected, removed in 0.2.0 (CHANGELOG.md)
    "ptpopt.arms",
    "ptpopt.chains",
    "ptpopt.drives",
    "ptpopt.export",
    "ptpopt.kinematics",
    "ptpopt.motion_laws",
    "ptpopt.motion_laws.double_trapezoid",
    "ptpopt.motion_laws.lobe",
    "ptpopt.motion_laws.motion_law",
    "ptpopt.motion_laws.piecewise_linear",
    "ptpopt.motion_laws.trapezoid",
    "ptpopt.plots",
    "ptpopt.result",
    "ptpopt.richer",
    "ptpopt.robot",
    "ptpopt.visualization",
)


def _modules() -> dict[str, Path]:
    out = {}
    for p in PACKAGE.rglob("*.py"):
        parts = list(p.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = p
    return out


def _import_graph() -> tuple[dict[str, set[str]], list[tuple[str, str]]]:
    """Explicit imports between ptpopt's modules (also inside functions), private names."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    private = []
    for m, p in mods.items():
        pkg = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        for node in ast.walk(ast.parse(p.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            base = pkg[: len(pkg) - node.level + 1] if node.level else []
            target = ".".join(base + ([node.module] if node.module else []))
            if not target.startswith("ptpopt"):
                continue
            for alias in node.names:
                sub = f"{target}.{alias.name}"
                if sub in mods:
                    graph[m].add(sub)
                else:
                    graph[m].add(target)
                    if alias.name.startswith("_") and alias.name != "__version__":
                        private.append((m, f"{target}.{alias.name}"))
    return {m: {t for t in ts if t in mods and t != m} for m, ts in graph.items()}, private


def test_no_import_cycle_and_no_private_import() -> None:
    graph, private = _import_graph()
    assert not private
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for t in sorted(graph[m]):
            assert state.get(t) != 1, f"import cycle: {' -> '.join(path + [t])}"
            if t not in state:
                visit(t, path + [t])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_no_function_over_the_limit() -> None:
    long = []
    for m, p in _modules().items():
        for node in ast.walk(ast.parse(p.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{m}.{node.name}: {n} lines")
    assert not long


@pytest.mark.parametrize("old", REMOVED)
def test_old_module_paths_are_gone(old: str) -> None:
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module(old)


def _only_re_exports(path: Path) -> bool:
    """The whole body (docstring aside) imports from inside the package and assigns."""
    body = [
        n
        for n in ast.parse(path.read_text()).body
        if not (isinstance(n, ast.Expr) and isinstance(n.value, ast.Constant))
    ]
    relative = any(isinstance(n, ast.ImportFrom) and n.level for n in body)
    return relative and all(isinstance(n, (ast.Import, ast.ImportFrom, ast.Assign)) for n in body)


def test_no_redirect_module_is_left() -> None:
    """No module (packages' ``__init__`` aside) only re-exports another, as 0.1.0's aliases did."""
    mods = _modules()
    assert not [m for m, p in mods.items() if p.name != "__init__.py" and _only_re_exports(p)]


def test_status_is_an_int_enum_with_a_message_table() -> None:
    assert [int(s) for s in Status] == [0, 1, 2, 3, 4]
    assert set(STATUS_MESSAGES) == set(Status)
    assert Status.REFERENCE_INVALID == 3 and f"{Status.STOPPED_EARLY}" == "2"
    assert ptpopt.Status is Status


@pytest.fixture(scope="module")
def case_a() -> tuple[ptpopt.Robot, np.ndarray, np.ndarray]:
    return case_robot_and_move(TABLE4[0])


def test_result_status_is_a_status_and_json_an_int(case_a) -> None:  # type: ignore[no-untyped-def]
    res = optimize(*case_a, collision=False)
    assert isinstance(res.status, Status) and res.status == 0
    assert res.status.description == STATUS_MESSAGES[Status.OPTIMISED]
    assert json.loads(json.dumps(res.to_dict()))["status"] == 0


def test_law_options_are_checked(case_a) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InvalidInputError, match="must be a DoubleTrapezoidOptions"):
        optimize(*case_a, law_options=PiecewiseLinearOptions())
    with pytest.raises(TypeError, match="knots"):
        optimize(*case_a, knots=4)  # type: ignore[call-arg]  # removed in 0.2.0: law_options
    with pytest.raises(InvalidInputError, match="knots must be an integer"):
        PiecewiseLinearOptions(knots=-1)


def test_bound_refuses_what_it_cannot_honour(case_a) -> None:  # type: ignore[no-untyped-def]
    from ptpopt.bound import energy_bound

    robot, q0, q1 = case_a
    with pytest.raises(InvalidInputError, match="energy model"):
        energy_bound(robot, q0, q1, energy_model=ptpopt.EnergyModel(bus="shared"))
    drives = {n: dataclasses.replace(robot.drives[n], inductance=1e-3) for n in robot.joint_names}
    with_l = ptpopt.load_robot("planar_2r", drives=drives)
    with pytest.raises(InvalidInputError, match="La > 0"):
        energy_bound(with_l, q0, q1)
