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
MAX_FUNCTION_LINES = 100  # the issue's limit, docstrings included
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


def _imports() -> list[tuple[str, str, str, bool, int]]:
    """Every import of a ptpopt module: ``(module, target, name, in a function, line)``.

    ``target`` is the module imported from, ``name`` each name taken (a
    submodule's full path where the name is one); ``TYPE_CHECKING`` blocks count.
    """
    mods = _modules()
    out = []
    for m, p in mods.items():
        pkg = m.split(".") if p.name == "__init__.py" else m.split(".")[:-1]
        tree = ast.parse(p.read_text())
        lazy = {
            id(n)
            for f in ast.walk(tree)
            if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
            for n in ast.walk(f)
        }
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                pairs = [(a.name, a.name) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = pkg[: len(pkg) - node.level + 1] if node.level else []
                target = ".".join(base + ([node.module] if node.module else []))
                pairs = [(target, f"{target}.{a.name}") for a in node.names]
            else:
                continue
            for target, name in pairs:
                if target.split(".")[0] == "ptpopt":
                    out.append((m, target, name, id(node) in lazy, node.lineno))
    return out


def _import_graph() -> tuple[dict[str, set[str]], list[tuple[str, str]]]:
    """Explicit imports between ptpopt's modules (also inside functions), private names."""
    mods = _modules()
    graph: dict[str, set[str]] = {m: set() for m in mods}
    private = []
    for m, target, name, _, _ in _imports():
        if name in mods:
            graph[m].add(name)
        elif name != target:
            graph[m].add(target)
            alias = name.rsplit(".", 1)[1]
            if alias.startswith("_") and alias != "__version__":
                private.append((m, name))
        else:
            graph[m].add(target)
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


STAGES = (
    "model",
    "laws",
    "energy",
    "collision",
    "problem",
    "transcription",
    "optimize",
    "bound",
    "paper",
    "outputs",
    "program",
    "cli",
)
"""The stages in the order data flows: a stage imports only stages before it.

``outputs`` comes before ``program``: a robot program writes each move's
outputs (journal, CSV, replay) with ``outputs``, which renders one result and
knows nothing of programs. ``paper`` (the paper's four cases, planned and
bounded) uses ``optimize`` and ``bound``; only the CLI uses it. The modules
``exceptions``, ``version``, ``_toml`` and ``_interrupt`` are under every stage."""

ROOT_STAGES: dict[str, str] = {}
"""Modules at the package root that belong to a stage (none since the CLI became ``cli/``)."""

UPWARD: dict[tuple[str, str], str] = {}
"""Imports of a later stage that stay for now, and why."""

NEVER = (
    ("optimize", "bound", "the bound certifies the planner's result; the planner never asks it"),
    ("transcription", "optimize", "the engine serves the searches and the bound, below both"),
    ("transcription", "bound", "the engine serves the searches and the bound, below both"),
)
"""Arrows that must never exist: (from stage, to stage, why)."""

LAZY: dict[tuple[str, str], str] = {}
"""ptpopt imports inside functions outside the CLI, and why (the CLI starts lazily)."""


def _stage(module: str) -> str | None:
    parts = module.split(".")
    if len(parts) < 2:
        return None
    return (
        ROOT_STAGES.get(parts[1], parts[1])
        if parts[1] in STAGES or parts[1] in ROOT_STAGES
        else None
    )


def _stage_arrows() -> list[tuple[str, str, str, str, int]]:
    """``(from stage, to stage, module, target, line)`` of every import across stages."""
    mods = _modules()
    out = []
    for m, target, name, _, line in _imports():
        to = name if name in mods else target
        a, b = _stage(m), _stage(to)
        if a is not None and b is not None and a != b:
            out.append((a, b, m, to, line))
    return out


def test_no_stage_imports_a_later_stage() -> None:
    """Nothing below imports anything above, in the order of :data:`STAGES`."""
    late = [
        f"{m}:{line} imports {to} ({a} -> {b})"
        for a, b, m, to, line in _stage_arrows()
        if STAGES.index(b) > STAGES.index(a) and (m, to) not in UPWARD
    ]
    assert not late


@pytest.mark.parametrize("never", NEVER, ids=[f"{a}-{b}" for a, b, _ in NEVER])
def test_arrows_that_must_never_exist(never: tuple[str, str, str]) -> None:
    a, b, why = never
    found = [
        f"{m}:{line} imports {to}" for x, y, m, to, line in _stage_arrows() if (x, y) == (a, b)
    ]
    assert not found, why


def test_own_modules_are_imported_at_the_top() -> None:
    """Inside a function only optional third-party packages load, and the CLI's start-up."""
    lazy = [
        f"{m}:{line} imports {target}"
        for m, target, _, in_function, line in _imports()
        if in_function and _stage(m) != "cli" and (m, target) not in LAZY
    ]
    assert not lazy


def _calls(name: str) -> list[str]:
    """``module:line`` of every call of a function called ``name`` in the package."""
    out = []
    for module, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call):
                f = node.func
                called = f.id if isinstance(f, ast.Name) else getattr(f, "attr", None)
                if called == name:
                    out.append(f"{module}:{node.lineno}")
    return out


def test_solvers_only_search_and_the_result_is_built_once() -> None:
    """A law's solver returns a Candidate; only the run turns it into the Result."""
    assert [c.split(":")[0] for c in _calls("build_result")] == ["ptpopt.optimize.run"]
    assert [c.split(":")[0] for c in _calls("Result")] == ["ptpopt.optimize.result"]
    checks = {c.split(":")[0] for c in _calls("check_reference")}
    assert checks == {"ptpopt.optimize"}, checks


def test_a_solver_returns_a_candidate(case_a) -> None:  # type: ignore[no-untyped-def]
    from ptpopt.optimize import DoubleTrapezoidOptions
    from ptpopt.optimize.registry import SOLVERS
    from ptpopt.optimize.result import Candidate
    from ptpopt.optimize.run import check_reference, prepare

    run = prepare(*case_a, collision=False, law_options=DoubleTrapezoidOptions())
    assert check_reference(run) is None
    found = SOLVERS["double-trapezoid"].solve(run, run.law_options)
    assert isinstance(found, Candidate) and found.energy < run.ref.total
    res = run.result(found)
    assert (res.energy_opt, res.nfev, res.status) == (found.energy, found.nfev, found.status)
    assert res.energy_opt == optimize(*case_a, collision=False).energy_opt


def test_the_reference_is_checked_once_when_the_fast_search_hands_over(monkeypatch, case_a) -> None:  # type: ignore[no-untyped-def]
    """The fast search handing over to the thorough one does not check the reference again."""
    from ptpopt.optimize import run as run_module

    robot, q0, q1 = case_a
    seen: list[int] = []
    real = run_module.clearance_issue

    def counted(checker, traj, clearance):  # type: ignore[no-untyped-def]
        seen.append(id(traj))
        return real(checker, traj, clearance)

    monkeypatch.setattr(run_module, "clearance_issue", counted)
    limited = ptpopt.load_robot("planar_2r", acceleration_limits=[6.0, 3.0])
    fast = PiecewiseLinearOptions(search="fast", knots=6, slsqp_maxiter=5)
    res = optimize(limited, q0, q1, law="piecewise-linear", law_options=fast)
    assert "searched thoroughly" in res.message, res.message  # it handed over
    assert len(seen) == 1


def test_a_motion_that_skipped_the_checks_never_becomes_a_result(monkeypatch, case_a) -> None:  # type: ignore[no-untyped-def]
    """The builder takes only the reference or a motion the run's validator passed."""
    from ptpopt.optimize.double_trapezoid import solver as dt
    from ptpopt.optimize.registry import SOLVERS

    real = dt.solve

    def unchecked(run, options):  # type: ignore[no-untyped-def]
        found = real(run, options)
        copy = dataclasses.replace(found.optimal)  # the same motion, but never checked
        return dataclasses.replace(found, optimal=copy)

    law = SOLVERS["double-trapezoid"]
    monkeypatch.setitem(SOLVERS, "double-trapezoid", dataclasses.replace(law, solve=unchecked))
    with pytest.raises(RuntimeError, match="did not pass the exact checks"):
        optimize(*case_a, collision=False)
