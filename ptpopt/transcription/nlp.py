"""The direct transcription of the bound's optimal-control problem, solved by IPOPT.

One mesh at a time (:func:`solve_mesh`): the decision variables are the
node positions and speeds, the interval accelerations, the torques and the
power slacks at the quadrature points; the torques are tied to Pinocchio's
RNEA through CasADi callbacks (:func:`rnea_callbacks`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from .._interrupt import interruptible
from ..exceptions import SolverUnavailableError
from ..model.robot import Robot
from ..problem import PTPProblem
from .clearance import Clearance, clear_from_coarser, near_contact, satisfiable
from .mesh import build_nlp, mesh_and_guess, variable_bounds
from .spline import Solution, spline_at


def load_casadi() -> Any:
    """The ``casadi`` module, with IPOPT.

    Raises:
        SolverUnavailableError: CasADi is missing or has no IPOPT plugin.
    """
    try:
        import casadi
    except ImportError as err:
        raise SolverUnavailableError(str(err)) from None
    if not casadi.has_nlpsol("ipopt"):
        raise SolverUnavailableError("this CasADi build has no IPOPT plugin")
    return casadi


def ipopt_options(
    tol: float, max_iter: int, warm: bool, hessian: str = "limited-memory"
) -> dict[str, Any]:
    """IPOPT's options, quiet; ``warm`` lowers the initial barrier.

    ``hessian``: ``"exact"`` (the caller passes ``hess_lag``) or
    ``"limited-memory"`` (IPOPT's L-BFGS approximation).
    """
    opts: dict[str, Any] = {
        "ipopt.tol": tol,
        "ipopt.acceptable_tol": 1e-5,
        "ipopt.acceptable_obj_change_tol": 1e-8,
        "ipopt.acceptable_iter": 10,
        "ipopt.constr_viol_tol": 1e-9,
        "ipopt.acceptable_constr_viol_tol": 1e-9,
        "ipopt.max_iter": max_iter,
        "ipopt.hessian_approximation": hessian,
        "ipopt.print_level": 0,
        # fixed variables (start, goal, variant a's bottleneck) leave the problem, so the
        # RNEA's derivatives need not be taken in them (Dynamics.free)
        "ipopt.fixed_variable_treatment": "make_parameter",
        "ipopt.sb": "yes",
        "print_time": False,
    }
    if hessian == "limited-memory":
        opts["ipopt.limited_memory_max_history"] = 20
    if warm:
        opts["ipopt.mu_init"] = 1e-4
    return opts


def solve_mesh(
    ca: Any,
    problem: PTPProblem,
    tn: np.ndarray,
    guess: Any,
    fixed: Sequence[int],
    quad: int,
    tol: float,
    max_iter: int,
    warm: bool,
    hessian: str = "limited-memory",
    limit_scale: float = 1.0,
    clearance: Clearance | None = None,
    coarser: Solution | None = None,
    speed_scale: float = 1.0,
    position_room: float = 0.0,
    time_left: Callable[[], float | None] | None = None,
) -> Solution:
    """Build and solve the NLP on one mesh.

    Args:
        ca: The ``casadi`` module.
        problem: The PTP problem.
        tn: Mesh nodes in [s].
        guess: ``(q(t), v(t), a(t))`` functions of the initial guess.
        fixed: Joints that keep their reference law (variant ``"a"``).
        quad: Gauss-Legendre points per interval.
        tol: IPOPT's tolerance.
        max_iter: IPOPT's iteration limit.
        warm: Whether ``guess`` is a coarser mesh's solution.
        hessian: ``"exact"`` (:meth:`Dynamics.hessian` inside CasADi's
            ``hess_lag``) or ``"limited-memory"``.
        limit_scale: Factor on every drive limit (below 1: a margin).
        clearance: The collision clearance to keep (``None``: none).
        coarser: The coarser mesh's solution (``guess``). Where it had the
            clearance as a constraint, this mesh imposes it from its first
            solve, at its nodes within the longest coarse interval of those
            the coarser mesh constrained and where ``guess`` is near contact
            (:func:`clear_from_coarser`).
        speed_scale: Factor on every speed limit of the free joints (below
            1: room for IPOPT's bound relaxation, 1e-8 of a bound).
        position_room: Distance [rad or m] kept inside the position limits,
            at the nodes and (from the first solve) at the quadrature points,
            except where the guess itself is closer to a limit.
        time_left: Seconds left of a search's budget, read before each IPOPT
            solve as its ``max_wall_time`` (``None``: no budget).

    Position limits hold at the nodes; where the solution leaves one between
    nodes, the NLP is solved again from it with the limits imposed at the
    quadrature points too. Likewise, where the solution comes closer than
    ``clearance`` (at 8 samples per interval), it is solved again with the
    distance constrained at the nodes that came within :data:`CLEARANCE_BAND`
    of it (see :class:`Clearance`), and the position limits are checked
    again. That solve starts from ``guess`` (the reference or the coarser
    mesh's motion, which keep the clearance; a colliding ``start=`` given to
    the bound need not), not from the colliding solution, and with the warm
    barrier: measured lower
    and in fewer iterations on the three constrained bounds of
    ``dev/quality/quality.py`` (UR5 move 3 (a) 10.256 J in 40 iterations against
    10.767 J in 61, (b) 9.004 J in 70 against 9.024 J in 162; Panda move 8
    (b), 60 intervals, 50.466 J in 104 against 51.086 J in 136), the same on
    the tests' ball. IPOPT's default barrier from the guess: 9.106 J in 79
    on UR5 move 3 (b), 50.441 J in 130 on the Panda's move. Only then:
    inactive constraints change IPOPT's path and can change its local
    optimum. The iterations of all solves are counted.
    """
    run = _MeshSolve(
        ca, problem, tn, tuple(fixed), quad, tol, max_iter, hessian, limit_scale, speed_scale,
        position_room, time_left,
    )  # fmt: skip
    near = None
    if clearance is not None and coarser is not None and coarser.constrained:
        near = (clearance, clear_from_coarser(tn, guess, coarser, clearance))
    forced = position_room > 0
    sol = run.once(guess, warm, forced, near)
    positions = forced or leaves_position_limits(problem.robot, sol)
    if positions and not forced:  # a limit binds between nodes: at the quadrature points too
        sol = run.again(sol, True, near)
    short = False
    if clearance is not None:
        # unconstrained: too close anywhere; constrained: at a node it did not constrain
        short = not (clearance.keeps(sol) if near is None else clearance.keeps_at_nodes(sol))
    if short and clearance is not None:
        idx = near_contact(sol.q, clearance)
        if near is not None:
            idx = np.union1d(idx, near[1])
        near = (clearance, idx)
        # from the mesh's guess, which keeps the clearance (the reference, or the coarser
        # mesh's motion), not from the colliding solution, with the warm barrier even on
        # the coarsest mesh (see solve_mesh's docstring)
        tried, evaluated = sol.iterations, sol.evaluations
        sol = run.once(guess, True, positions, near)
        sol = dataclasses.replace(
            sol, iterations=sol.iterations + tried, evaluations=sol.evaluations + evaluated
        )
        if not positions and leaves_position_limits(problem.robot, sol):
            sol = run.again(sol, True, near)
    if near is not None:
        sol = dataclasses.replace(sol, clear_nodes=tuple(int(k) for k in near[1]))
    return sol


@dataclass(frozen=True)
class _MeshSolve:
    """What every IPOPT solve of one mesh shares (see :func:`solve_mesh`)."""

    ca: Any
    problem: PTPProblem
    tn: np.ndarray
    fixed: tuple[int, ...]
    quad: int
    tol: float
    max_iter: int
    hessian: str
    limit_scale: float
    speed_scale: float = 1.0
    position_room: float = 0.0
    time_left: Callable[[], float | None] | None = None

    def once(
        self, guess: Any, warm: bool, positions: bool, clear: tuple[Clearance, np.ndarray] | None
    ) -> Solution:
        """One IPOPT solve from ``guess`` (``warm``: a lower initial barrier)."""
        ca = self.ca
        problem, tn = self.problem, self.tn
        robot = problem.robot
        n, N = robot.n_joints, len(tn) - 1
        m = mesh_and_guess(problem, tn, guess, self.quad)
        if clear is not None:
            clear = satisfiable(problem, clear, N)
        keep: list[Any] = []
        exact = self.hessian == "exact"
        free = tuple(j for j in range(n) if j not in self.fixed)
        room = self.position_room
        wvars, objective, g, lbg, ubg, hess = build_nlp(
            ca, robot, m, keep, exact, self.limit_scale, positions, clear, free, room
        )
        lbx, ubx, x0 = variable_bounds(problem, m, self.fixed, self.speed_scale, room)
        opts = ipopt_options(self.tol, self.max_iter, warm, self.hessian)
        left = None if self.time_left is None else self.time_left()
        if left is not None:  # a search's max_time (IPOPT stops; the caller then says so)
            opts["ipopt.max_wall_time"] = max(left, 1e-3)
        if exact:
            opts["hess_lag"] = hess
        solver = ca.nlpsol("bound", "ipopt", {"x": wvars, "f": objective, "g": g}, opts)
        sol = interruptible(lambda: solver(x0=x0, lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg))
        stats = solver.stats()
        xs = np.asarray(sol["x"]).ravel()
        o = 0

        def take(rows_: int, cols_: int) -> np.ndarray:
            nonlocal o
            out = xs[o : o + rows_ * cols_].reshape(cols_, rows_).T
            o += rows_ * cols_
            return out

        q_s = take(n, N + 1).T
        v_s = take(n, N + 1).T * m.s_v
        a_s = take(n, N).T * m.s_a
        return Solution(
            tn,
            q_s,
            v_s,
            a_s,
            float(sol["f"]) * m.e_scale,
            str(stats.get("return_status", "")),
            bool(stats.get("success", False)),
            int(stats.get("iter_count", 0)),
            evaluations=int(stats.get("n_call_nlp_f", 0)),
        )

    def again(
        self, sol: Solution, positions: bool, clear: tuple[Clearance, np.ndarray] | None
    ) -> Solution:
        """A solve from ``sol``'s motion; the iterations of both counted."""
        start = split_state(lambda t: spline_at(sol.t, sol.q, sol.v, sol.a, t))
        # from a motion that violates the new constraints IPOPT's default barrier does
        # better than the warm one (UR5 move: 195 iterations against 342)
        new = self.once(start, clear is None, positions, clear)
        return dataclasses.replace(
            new,
            iterations=new.iterations + sol.iterations,
            evaluations=new.evaluations + sol.evaluations,
            clear_nodes=() if clear is None else tuple(int(k) for k in clear[1]),
        )


def split_state(state: Any) -> tuple[Any, Any, Any]:
    """The guess :func:`solve_mesh` takes, ``(q(t), v(t), a(t))``, from ``state(t)``."""
    return (lambda t: state(t)[0], lambda t: state(t)[1], lambda t: state(t)[2])


def leaves_position_limits(robot: Robot, sol: Solution, per_interval: int = 16) -> bool:
    """Whether the solution's piecewise-quadratic ``q`` leaves a position limit between nodes."""
    u = np.linspace(0.0, 1.0, per_interval + 1)[1:-1]
    t = (sol.t[:-1, None] + np.diff(sol.t)[:, None] * u[None]).ravel()
    q, _, _ = spline_at(sol.t, sol.q, sol.v, sol.a, t)
    return bool(np.any(q > robot.upper) or np.any(q < robot.lower))
