"""Benchmark of ptpopt (issue 6): one table, every figure measured in this run.

Sections (numbers as in the table):

1. wall time of :func:`ptpopt.optimize` (defaults: full global search,
   collision check on) for the paper's four cases, their total, and the
   UR5 and Panda moves of ``examples/03_arms_savings.py``;
2. energy evaluations per second through
   :class:`ptpopt.optimize.double_trapezoid.search.BatchObjective` at a large
   batch, the cost per quadrature node, and the floor: the cost per
   sample of ``pin.rneaInParallel`` called directly on as many columns;
3. the straightforward method the paper used (a Python loop of ``pin.rnea``
   on a uniform 4001-point grid, trapezoid rule, 64-start SLSQP), run side
   by side on the four cases;
4. time of ``optimize`` against the number of joints (2 to 7): random serial
   chains generated here, and subsets of the Panda (last joints locked);
5. error and time of the energy against the accuracy asked: Gauss-Legendre
   nodes per piece vs a uniform grid with the trapezoid rule;
6. peak memory of the four-case run;
7. ``python -m ptpopt paper`` as a whole command, import included.

Run: ``python dev/bench/bench.py [--quick] [--json PATH]``. The default run
does 64 SLSQP starts per case for section 3 (a few minutes); ``--quick``
uses 8 starts and fewer repeats, and says so in the output.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
import traceback
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
import scipy
from scipy.optimize import minimize

import ptpopt
from ptpopt import load_robot, optimize
from ptpopt._threads import SMALL_BATCH, team_size
from ptpopt.energy import DEFAULT_NODES, DriveArrays, energy
from ptpopt.laws import DoubleTrapezoid, SumLaw, Trajectory
from ptpopt.optimize.double_trapezoid.search import SEARCH_NODES, BatchObjective
from ptpopt.paper import TABLE4, case_robot_and_move
from ptpopt.problem import ALPHA_RANGE, build_problem

HERE = Path(__file__).resolve().parent
EXAMPLES = HERE.parents[1] / "examples"
DEG = math.pi / 180

# Targets of issue 6.
TARGET_FOUR_CASES = 0.25  # [s], total of the four cases
TARGET_6_JOINTS = 1.0  # [s]
TARGET_7_JOINTS = 1.5  # [s]
TARGET_FLOOR_RATIO = 2.0  # evaluation cost per node / rneaInParallel cost per sample
TARGET_SPEEDUP = 100.0  # ptpopt vs the straightforward method
TARGET_PAPER_CMD = 3.0  # [s], `python -m ptpopt paper`

PAPER_SECONDS = 89.2  # [s], the paper's reported time for the four cases (Sect. 4)
GRID_POINTS = 4001  # uniform grid of the straightforward method
SEED = 6  # fixed seed of every random draw (starts, chains, batches)

# Fallback copies of examples/03_arms_savings.py's moves (used if it cannot be imported).
_UR_MOVE = (
    (0.0, -90 * DEG, 90 * DEG, -90 * DEG, -90 * DEG, 0.0),
    (70 * DEG, -60 * DEG, 70 * DEG, -100 * DEG, -90 * DEG, 30 * DEG),
)
_PANDA_MOVE = (
    (0.0, -45 * DEG, 0.0, -135 * DEG, 0.0, 90 * DEG, 45 * DEG),
    (45 * DEG, -10 * DEG, 15 * DEG, -115 * DEG, 0.0, 110 * DEG, 45 * DEG),
)


def log(msg: str) -> None:
    """Progress on stderr (the table goes to stdout)."""
    print(f"[bench] {msg}", file=sys.stderr, flush=True)


def arm_moves() -> dict[str, tuple[tuple[float, ...], tuple[float, ...]]]:
    """The UR5 and Panda moves of ``examples/03_arms_savings.py`` (or fallback copies)."""
    try:
        path = EXAMPLES / "03_arms_savings.py"
        spec = importlib.util.spec_from_file_location("_arms_savings", path)
        assert spec is not None and spec.loader is not None
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        return {"ur5": mod.MOVES["ur5"], "panda": mod.MOVES["panda"]}
    except Exception as err:  # noqa: BLE001
        log(f"could not import examples/03_arms_savings.py ({err}); using copies of its moves")
        return {"ur5": _UR_MOVE, "panda": _PANDA_MOVE}


def median_time(fn: Callable[[], Any], repeat: int) -> tuple[float, Any]:
    """Median wall time in [s] of ``repeat`` calls, and the last call's value."""
    times, out = [], None
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), out


def machine() -> dict[str, Any]:
    """CPU model, core counts, versions."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:
        load = "n/a"
    return {
        "cpu": cpu,
        "cores_online": os.cpu_count(),
        "cores_usable": team_size(),
        "load_average_at_start": load,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "pinocchio": pin.__version__,
        "ptpopt": ptpopt.__version__,
        "platform": platform.platform(),
    }


# --------------------------------------------------------------------------
# 1. optimize() wall times


def bench_optimize(repeat: int, moves: dict[str, Any]) -> dict[str, Any]:
    """Wall time of optimize() on the four cases (after a warm-up) and two arms."""
    cases = [(c, *case_robot_and_move(c)) for c in TABLE4]
    optimize(cases[0][1], cases[0][2], cases[0][3])  # warm-up: imports, caches, pools
    out: dict[str, Any] = {"cases": {}}
    for c, robot, q0, q1 in cases:
        t, res = median_time(lambda r=robot, a=q0, b=q1: optimize(r, a, b), repeat)
        out["cases"][c.label] = {
            "time_s": t,
            "nfev": res.nfev,
            "energy_ref": res.energy_ref,
            "energy_opt": res.energy_opt,
            "duration": res.duration,
            "saving_percent": res.saving_percent,
            "message": res.message,
        }

    # the total as one run of the four in a row (median over repeats)
    def four() -> None:
        for _, robot, q0, q1 in cases:
            optimize(robot, q0, q1)

    out["total_s"], _ = median_time(four, repeat)
    out["arms"] = {}
    for name in ("ur5", "panda"):
        try:
            robot = load_robot(name)
            q0, q1 = (np.array(q) for q in moves[name])
            optimize(robot, q0, q1)  # warm-up (collision checker build, pools)
            t, res = median_time(lambda r=robot, a=q0, b=q1: optimize(r, a, b), repeat)
            out["arms"][name] = {
                "time_s": t,
                "n_joints": robot.n_joints,
                "n_free": len(res.free),
                "nfev": res.nfev,
                "energy_ref": res.energy_ref,
                "energy_opt": res.energy_opt,
                "saving_percent": res.saving_percent,
                "message": res.message,
            }
        except Exception as err:  # noqa: BLE001
            out["arms"][name] = {"error": f"{type(err).__name__}: {err}"}
    return out


# --------------------------------------------------------------------------
# 6. memory


def bench_memory() -> dict[str, Any]:
    """tracemalloc peak of one four-case run, and the process peak RSS."""
    cases = [case_robot_and_move(c) for c in TABLE4]
    rss_before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    tracemalloc.start()
    for robot, q0, q1 in cases:
        optimize(robot, q0, q1)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # kB on Linux
    return {
        "tracemalloc_peak_MB": peak / 2**20,
        "ru_maxrss_MB": rss / 1024,
        "ru_maxrss_before_MB": rss_before / 1024,
    }


# --------------------------------------------------------------------------
# 2. evaluation throughput vs the rneaInParallel floor


def _has_drive_limits(robot: Any) -> bool:
    fn = getattr(sys.modules["ptpopt.optimize"], "_has_drive_limits", None)
    return bool(fn(robot)) if fn is not None else False


def _rnea_floor(pool: Any, threads: int, cols: tuple[np.ndarray, ...], repeat: int) -> float:
    """Median time in [s] of one direct ``pin.rneaInParallel`` call on the columns."""
    Q, V, A, tau = cols
    pin.rneaInParallel(threads, pool, Q, V, A, tau)  # warm-up
    t, _ = median_time(lambda: pin.rneaInParallel(threads, pool, Q, V, A, tau), repeat)
    return t


def bench_throughput(
    name: str, robot: Any, q0: Any, q1: Any, K: int, repeat: int
) -> dict[str, Any]:
    """Candidates/s of BatchObjective at batch K, per-node cost, rneaInParallel floor."""
    problem = build_problem(robot, q0, q1)
    nf = len(problem.free)
    if nf == 0:
        raise RuntimeError("no free joint in this move")
    penalty = _has_drive_limits(robot)  # as optimize() builds it
    obj = BatchObjective(problem, penalty=penalty)
    rng = np.random.default_rng(SEED)
    X = np.stack([rng.uniform(*ALPHA_RANGE, (K, nf)), rng.uniform(-1, 1, (K, nf))], axis=-1)
    pieces = 3 + 5 * nf  # 4 reference edges + 5 inner breakpoints per free joint
    out: dict[str, Any] = {
        "robot": name,
        "n_joints": robot.n_joints,
        "n_free": nf,
        "K": K,
        "pieces": pieces,
        "penalty": penalty,
        "nodes": {},
    }
    model = robot.model
    pool = pin.ModelPool(model, team_size())
    for m in (SEARCH_NODES, DEFAULT_NODES):
        obj(X, m)  # warm-up
        t, _ = median_time(lambda m=m: obj(X, m), repeat)
        S = K * pieces * m
        team = team_size() if S >= SMALL_BATCH else 1
        Q = np.asfortranarray(rng.uniform(-1, 1, (model.nq, S)))
        V = np.asfortranarray(rng.uniform(-1, 1, (model.nv, S)))
        A = np.asfortranarray(rng.uniform(-1, 1, (model.nv, S)))
        cols = (Q, V, A, np.empty((model.nv, S), order="F"))
        t_floor1 = _rnea_floor(pool, 1, cols, max(3, repeat))
        t_team = _rnea_floor(pool, team, cols, max(3, repeat)) if team > 1 else t_floor1
        # rnea_columns runs the faster of one thread and the team (ptpopt._threads)
        threads, t_floor = (team, t_team) if t_team < t_floor1 else (1, t_floor1)
        out["nodes"][m] = {
            "time_s": t,
            "candidates_per_s": K / t,
            "samples": S,
            "ns_per_node": 1e9 * t / S,
            "floor_threads": threads,
            "floor_ns_per_sample": 1e9 * t_floor / S,
            "floor_1thread_ns_per_sample": 1e9 * t_floor1 / S,
            "ratio": t / t_floor,
        }
    # the polish's batches: one forward-difference gradient is 1 + 2 n_free candidates
    k_small = 1 + 2 * nf
    Xs = X[:k_small]
    obj(Xs, DEFAULT_NODES)
    t_small, _ = median_time(lambda: obj(Xs, DEFAULT_NODES), max(20, repeat))
    S_small = k_small * pieces * DEFAULT_NODES
    t_floor_small = _rnea_floor(
        pool, 1, tuple(np.asfortranarray(c[:, :S_small]) for c in cols), max(20, repeat)
    )
    out["small_batch"] = {
        "K": k_small,
        "nodes": DEFAULT_NODES,
        "time_s": t_small,
        "candidates_per_s": k_small / t_small,
        "ns_per_node": 1e9 * t_small / S_small,
        "floor_ns_per_sample": 1e9 * t_floor_small / S_small,
        "ratio": t_small / t_floor_small,
    }
    return out


# --------------------------------------------------------------------------
# 3. the straightforward method (paper Sect. 3.1 / 4, fmincon -> SLSQP)


class Straightforward:
    """The paper's method, done plainly.

    Energy: ``pin.rnea`` per sample in a Python loop on a uniform grid of
    ``n`` points over ``[0, T]``, ``i = tau/(eta kr kt)``,
    ``P = (Ra i + kv kr qdot) i``, trapezoid rule on ``max(P, 0)`` (La = 0,
    as in the paper). Laws: the reference trapezoids of
    :func:`ptpopt.problem.build_problem` plus a :class:`DoubleTrapezoid`
    on each free joint. Variables ``(alpha, h1)`` per free joint in
    physical units; ``alpha`` boxed to ``ALPHA_RANGE * T``, ``h1`` kept in
    the exact feasible interval ``problem.h1_bounds(k, alpha)`` by two
    nonlinear inequality constraints per free joint (SLSQP, finite
    differences for every gradient).
    """

    def __init__(self, robot: Any, q0: Any, q1: Any, n: int = GRID_POINTS) -> None:
        self.robot = robot
        self.problem = build_problem(robot, q0, q1)
        self.t = np.linspace(0.0, self.problem.duration, n)
        self.model = robot.model
        self.data = robot.model.createData()
        drv = DriveArrays.of(robot)
        self.cpt, self.ra, self.emf = drv.current_per_torque, drv.resistance, drv.emf_per_speed
        if np.any(drv.inductance > 0):
            log("straightforward method: inductance neglected, as in the paper")
        self.nfev = 0

    def trajectory(self, x: np.ndarray) -> Trajectory:
        p = self.problem
        T = p.duration
        laws: list[Any] = list(p.reference.laws)
        for f, k in enumerate(p.free):
            alpha = float(np.clip(x[2 * f], 1e-9 * T, T * (1 - 1e-9)))
            laws[k] = SumLaw(
                p.base(k), DoubleTrapezoid(T, alpha, float(x[2 * f + 1]), p.accel_ratio)
            )
        return Trajectory(self.robot.joint_names, tuple(laws))

    def energy(self, x: np.ndarray) -> float:
        self.nfev += 1
        q, v, a = self.trajectory(x).at_time(self.t)
        tau = np.empty_like(q)
        model, data = self.model, self.data
        for i in range(len(self.t)):
            tau[i] = pin.rnea(model, data, q[i], v[i], a[i])
        cur = tau * self.cpt
        power = (self.ra * cur + self.emf * v) * cur
        return float(np.trapezoid(np.maximum(power, 0.0), self.t, axis=0).sum())

    def constraints(self, x: np.ndarray) -> np.ndarray:
        """``ub(alpha) - h1 >= 0`` and ``h1 - lb(alpha) >= 0`` per free joint."""
        g = []
        for f, k in enumerate(self.problem.free):
            lb, ub = self.problem.h1_bounds(k, np.array(x[2 * f]))
            g += [float(ub) - x[2 * f + 1], x[2 * f + 1] - float(lb)]
        return np.array(g)

    def solve(self, starts: int, seed: int = SEED) -> dict[str, Any]:
        p = self.problem
        T = p.duration
        rng = np.random.default_rng(seed)
        grid = np.linspace(ALPHA_RANGE[0] * T, ALPHA_RANGE[1] * T, 1001)
        bounds = []
        for k in p.free:
            lb, ub = p.h1_bounds(k, grid)
            bounds += [(ALPHA_RANGE[0] * T, ALPHA_RANGE[1] * T), (float(lb.min()), float(ub.max()))]
        e_ref = self.energy(np.array([0.5 * T, 0.0] * len(p.free)))  # h1 = 0: the reference
        t0 = time.perf_counter()
        self.nfev = 0
        best, n_ok = None, 0
        for _ in range(starts):
            x0 = []
            for k in p.free:  # random feasible start
                alpha = rng.uniform(ALPHA_RANGE[0] * T, ALPHA_RANGE[1] * T)
                lb, ub = p.h1_bounds(k, np.array(alpha))
                x0 += [alpha, rng.uniform(float(lb), float(ub))]
            sol = minimize(
                lambda x: self.energy(x) / e_ref,
                np.array(x0),
                method="SLSQP",
                bounds=bounds,
                constraints=[{"type": "ineq", "fun": self.constraints}],
                options={"maxiter": 100, "ftol": 1e-6},
            )
            n_ok += bool(sol.success)
            if best is None or sol.fun < best.fun:
                best = sol
        wall = time.perf_counter() - t0
        assert best is not None
        x = best.x.copy()
        viol = float(max(0.0, -self.constraints(x).min()))
        for f, k in enumerate(p.free):  # clip the optimum into the exact interval
            lb, ub = p.h1_bounds(k, np.array(x[2 * f]))
            x[2 * f + 1] = float(np.clip(x[2 * f + 1], lb, ub))
        traj = self.trajectory(x)
        return {
            "time_s": wall,
            "starts": starts,
            "nfev": self.nfev,
            "converged_starts": n_ok,
            "x": x.tolist(),
            "grid_energy_opt": float(best.fun * e_ref),
            "grid_energy_ref": e_ref,
            "energy_opt": energy(self.robot, traj).total,  # ptpopt's accurate energy
            "energy_ref": energy(self.robot, p.reference).total,
            "constraint_violation": viol,
            "limit_violations": p.violations(traj),
        }


def bench_straightforward(starts: int, ptpopt_cases: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {"cases": {}}
    for c in TABLE4:
        log(f"straightforward method, case ({c.label}), {starts} starts ...")
        robot, q0, q1 = case_robot_and_move(c)
        sf = Straightforward(robot, q0, q1)
        t_eval, _ = median_time(
            lambda s=sf: s.energy(np.array([0.5 * s.problem.duration, 0.0] * len(s.problem.free))),
            5,
        )
        res = sf.solve(starts)
        res["time_per_eval_s"] = t_eval
        mine = ptpopt_cases.get(c.label)
        if mine:
            res["speedup"] = res["time_s"] / mine["time_s"]
            res["ptpopt_energy_opt"] = mine["energy_opt"]
            res["ptpopt_rel_diff"] = (mine["energy_opt"] - res["energy_opt"]) / res["energy_opt"]
        out["cases"][c.label] = res
    out["total_s"] = sum(r["time_s"] for r in out["cases"].values())
    return out


# --------------------------------------------------------------------------
# 4. scaling with the number of joints


def chain_urdf(n: int, seed: int) -> str:
    """URDF of a random serial chain with ``n`` revolute joints and drive data."""
    from ptpopt.model.chains import random_chain_urdf

    return random_chain_urdf(n, seed)


def bench_scaling(repeat: int, panda_move: Any) -> dict[str, Any]:
    """optimize() time per number of joints: random chains and Panda subsets."""
    out: dict[str, Any] = {"chain": {}, "panda": {}}
    folder = Path(tempfile.mkdtemp(prefix="ptpopt_bench_"))
    for n in range(2, 8):
        try:
            path = folder / f"chain_{n}.urdf"
            path.write_text(chain_urdf(n, SEED + n))
            robot = load_robot(path)
            rng = np.random.default_rng(SEED + 100 + n)
            q0 = rng.uniform(-1.0, 1.0, n)
            q1 = q0 + rng.choice([-1, 1], n) * rng.uniform(0.3, 1.5, n)
            optimize(robot, q0, q1)  # warm-up
            t, res = median_time(lambda r=robot, a=q0, b=q1: optimize(r, a, b), repeat)
            out["chain"][n] = {
                "time_s": t,
                "n_free": len(res.free),
                "nfev": res.nfev,
                "saving_percent": res.saving_percent,
                "status": res.status,
            }
        except Exception as err:  # noqa: BLE001
            out["chain"][n] = {"error": f"{type(err).__name__}: {err}"}
    q0_all, q1_all = (np.array(q) for q in panda_move)
    for n in range(2, 8):
        try:
            names = [f"panda_joint{k}" for k in range(1, 8)]
            lock = {"panda_finger_joint1": 0.0}
            lock.update({names[k]: float(q0_all[k]) for k in range(n, 7)})
            robot = load_robot("panda", lock=lock)
            q0, q1 = q0_all[:n], q1_all[:n]
            optimize(robot, q0, q1)  # warm-up
            t, res = median_time(lambda r=robot, a=q0, b=q1: optimize(r, a, b), repeat)
            out["panda"][n] = {
                "time_s": t,
                "n_free": len(res.free),
                "nfev": res.nfev,
                "saving_percent": res.saving_percent,
                "status": res.status,
            }
        except Exception as err:  # noqa: BLE001
            out["panda"][n] = {"error": f"{type(err).__name__}: {err}"}
    return out


# --------------------------------------------------------------------------
# 5. accuracy: Gauss-Legendre nodes per piece vs a uniform grid


def grid_energy(robot: Any, traj: Trajectory, n: int) -> float:
    """Trapezoid rule on max(P, 0) over a uniform grid of n points (batched RNEA)."""
    t = np.linspace(0.0, traj.duration, n)
    q, v, a = traj.at_time(t)
    drv = DriveArrays.of(robot)
    cur = robot.inverse_dynamics(q, v, a) * drv.current_per_torque
    power = (drv.resistance * cur + drv.emf_per_speed * v) * cur
    return float(np.trapezoid(np.maximum(power, 0.0), t, axis=0).sum())


def bench_accuracy(repeat: int, grid_sizes: list[int]) -> dict[str, Any]:
    robot, q0, q1 = case_robot_and_move(TABLE4[0])
    res = optimize(robot, q0, q1)
    traj = res.optimal
    ref = energy(robot, traj, nodes=40).total
    out: dict[str, Any] = {
        "reference_energy": ref,
        "reference_nodes": 40,
        "pieces": len(traj.breakpoints) - 1,
        "gl": {},
        "grid": {},
    }
    for m in range(2, 13):
        energy(robot, traj, nodes=m)
        t, e = median_time(lambda m=m: energy(robot, traj, nodes=m).total, max(5, repeat))
        out["gl"][m] = {"rel_error": abs(e - ref) / ref, "time_s": t}
    for n in grid_sizes:
        t, e = median_time(lambda n=n: grid_energy(robot, traj, n), repeat)
        out["grid"][n] = {"rel_error": abs(e - ref) / ref, "time_s": t}
    ok_m = [m for m, r in out["gl"].items() if r["rel_error"] <= 1e-6]
    ok_n = [n for n, r in out["grid"].items() if r["rel_error"] <= 1e-6]
    out["gl_nodes_for_1e-6"] = min(ok_m) if ok_m else None
    out["grid_points_for_1e-6"] = min(ok_n) if ok_n else None
    return out


# --------------------------------------------------------------------------
# 7. the whole `ptpopt paper` command


def bench_paper_command(repeat: int) -> dict[str, Any]:
    times, rc = [], 0
    for _ in range(repeat):
        t0 = time.perf_counter()
        proc = subprocess.run(
            [sys.executable, "-m", "ptpopt", "paper"], capture_output=True, text=True, check=False
        )
        times.append(time.perf_counter() - t0)
        rc = rc or proc.returncode
    return {"time_s": statistics.median(times), "all_s": times, "returncode": rc}


# --------------------------------------------------------------------------
# the table


class Table:
    def __init__(self) -> None:
        self.rows: list[tuple[str, ...]] = []

    def section(self, title: str) -> None:
        self.rows.append(("#", title))

    def row(self, what: str, value: str, target: str = "", status: str = "") -> None:
        self.rows.append((what, value, target, status))

    def error(self, what: str, err: str) -> None:
        self.rows.append((what, f"ERROR: {err}", "", "ERROR"))

    def render(self) -> str:
        w = [
            max([len(r[i]) for r in self.rows if r[0] != "#" and len(r) > i] + [0])
            for i in range(4)
        ]
        w[0] = max(w[0], 44)
        width = sum(w) + 9
        head = f"{'measure':<{w[0]}} | {'value':<{w[1]}} | {'target':<{w[2]}} | result"
        lines = [head, "=" * max(width, len(head))]
        for r in self.rows:
            if r[0] == "#":
                lines.append(f"-- {r[1]} " + "-" * max(0, width - len(r[1]) - 4))
            else:
                lines.append(f"{r[0]:<{w[0]}} | {r[1]:<{w[1]}} | {r[2]:<{w[2]}} | {r[3]}")
        return "\n".join(lines)


def verdict(ok: bool) -> str:
    return "PASS" if ok else "MISS"


def ms(t: float) -> str:
    return f"{1e3 * t:.1f} ms"


def build_table(fig: dict[str, Any], quick: bool) -> Table:
    tab = Table()
    # 1
    tab.section(
        "1. ptpopt.optimize, defaults (global search + collision check), "
        f"median of {fig['repeat']}, after a warm-up"
    )
    s1 = fig.get("optimize")
    if isinstance(s1, str):
        tab.error("optimize", s1)
    elif s1:
        for label, r in s1["cases"].items():
            tab.row(
                f"case ({label})  nfev={r['nfev']}, saving {r['saving_percent']:.1f} %",
                ms(r["time_s"]),
            )
        tab.row(
            "four cases, total (one run of the four)",
            ms(s1["total_s"]),
            f"< {ms(TARGET_FOUR_CASES)}",
            verdict(s1["total_s"] < TARGET_FOUR_CASES),
        )
        for name, r in s1["arms"].items():
            if "error" in r:
                tab.error(name, r["error"])
            else:
                tab.row(
                    f"{name} move ({r['n_joints']} joints, {r['n_free']} free, "
                    f"nfev={r['nfev']}, saving {r['saving_percent']:.1f} %)",
                    ms(r["time_s"]),
                )
    # 2
    tab.section("2. energy evaluation through BatchObjective vs the rneaInParallel floor")
    for key, s2 in fig.get("throughput", {}).items():
        if isinstance(s2, str):
            tab.error(key, s2)
            continue
        for m, r in s2["nodes"].items():
            pre = f"{key} K={s2['K']}, {s2['pieces']} pieces, {m} nodes"
            tab.row(f"{pre}: candidates/s", f"{r['candidates_per_s']:,.0f} /s")
            tab.row(
                f"{pre}: per node | floor ({r['floor_threads']} thr)",
                f"{r['ns_per_node']:.0f} ns | {r['floor_ns_per_sample']:.0f} ns "
                f"(1 thr {r['floor_1thread_ns_per_sample']:.0f} ns)",
            )
            tab.row(
                f"{pre}: ratio to floor",
                f"{r['ratio']:.2f}x",
                f"<= {TARGET_FLOOR_RATIO:g}x",
                verdict(r["ratio"] <= TARGET_FLOOR_RATIO),
            )
        sb = s2.get("small_batch")
        if sb:
            tab.row(
                f"{key} K={sb['K']} (one polish gradient), {sb['nodes']} nodes: per call",
                f"{1e6 * sb['time_s']:.0f} us = {sb['candidates_per_s']:,.0f} cand/s",
            )
            tab.row(
                f"{key} K={sb['K']}: per node | floor (1 thr) | ratio",
                f"{sb['ns_per_node']:.0f} ns | {sb['floor_ns_per_sample']:.0f} ns | "
                f"{sb['ratio']:.1f}x",
                "(info)",
            )
    # 3
    s3 = fig.get("straightforward")
    starts = fig["starts"]

    def speed_verdict(x: float) -> str:
        # the target is against the paper's 64 starts: not judged on fewer
        return "n/a (--quick, 8 starts)" if quick else verdict(x >= TARGET_SPEEDUP)

    tab.section(
        f"3. straightforward method: pin.rnea loop, {GRID_POINTS}-pt grid, trapezoid, "
        f"{starts}-start SLSQP" + (" [--quick: 8 starts, not the paper's 64]" if quick else "")
    )
    if isinstance(s3, str):
        tab.error("straightforward", s3)
    elif s3:
        for label, r in s3["cases"].items():
            tab.row(
                f"case ({label}) time, {r['nfev']} evals ({ms(r['time_per_eval_s'])} each)",
                f"{r['time_s']:.2f} s",
            )
            tab.row(
                f"case ({label}) E_opt straightforward | ptpopt [J]",
                f"{r['energy_opt']:.6f} | {r.get('ptpopt_energy_opt', float('nan')):.6f} "
                f"({100 * r.get('ptpopt_rel_diff', float('nan')):+.3f} %)",
                "ptpopt <=",
                verdict(r.get("ptpopt_rel_diff", 1.0) <= 1e-9),
            )
            if r["limit_violations"] or r["constraint_violation"] > 1e-9:
                tab.row(
                    f"case ({label}) SLSQP optimum infeasible by",
                    f"{r['constraint_violation']:.2g} rad/s (clipped)",
                )
            if "speedup" in r:
                tab.row(
                    f"case ({label}) speed-up ptpopt vs straightforward",
                    f"{r['speedup']:.0f}x",
                    f">= {TARGET_SPEEDUP:g}x",
                    speed_verdict(r["speedup"]),
                )
        if s1 and not isinstance(s1, str):
            sp = s3["total_s"] / s1["total_s"]
            tab.row(
                "four cases: straightforward | ptpopt",
                f"{s3['total_s']:.1f} s | {ms(s1['total_s'])}",
            )
            tab.row(
                "four cases: speed-up", f"{sp:.0f}x", f">= {TARGET_SPEEDUP:g}x", speed_verdict(sp)
            )
        tab.row("(paper: Matlab fmincon, 64 starts, Ryzen 4500U)", f"{PAPER_SECONDS:g} s")
    # 4
    s4 = fig.get("scaling")
    tab.section(f"4. optimize() time vs number of joints (median of {fig['repeat']})")
    if isinstance(s4, str):
        tab.error("scaling", s4)
    elif s4:
        for series, label in (("chain", "random chain"), ("panda", "Panda, last joints locked")):
            for n, r in s4[series].items():
                what = f"{label}, N={n}"
                if "error" in r:
                    tab.error(what, r["error"])
                    continue
                target = {6: TARGET_6_JOINTS, 7: TARGET_7_JOINTS}.get(int(n))
                tab.row(
                    f"{what} ({r['n_free']} free, nfev={r['nfev']}, status {r['status']})",
                    ms(r["time_s"]),
                    f"< {target:g} s" if target else "",
                    verdict(r["time_s"] < target) if target else "",
                )
    # 5
    s5 = fig.get("accuracy")
    tab.section("5. energy of case (a)'s optimum vs accuracy asked (ref: 40 GL nodes per piece)")
    if isinstance(s5, str):
        tab.error("accuracy", s5)
    elif s5:
        for m, r in s5["gl"].items():
            tab.row(
                f"Gauss-Legendre, {m:>2} nodes x {s5['pieces']} pieces = "
                f"{int(m) * s5['pieces']} samples",
                f"err {r['rel_error']:.1e}, {1e6 * r['time_s']:.0f} us",
            )
        for n, r in s5["grid"].items():
            tab.row(
                f"uniform grid + trapezoid, {n} points",
                f"err {r['rel_error']:.1e}, {1e6 * r['time_s']:.0f} us",
            )
        need_m, need_n = s5["gl_nodes_for_1e-6"], s5["grid_points_for_1e-6"]
        largest = max(int(n) for n in s5["grid"])
        tab.row(
            "samples for 1e-6: GL | grid",
            (f"{need_m} nodes/piece = {need_m * s5['pieces']} samples" if need_m else "not reached")
            + " | "
            + (f"{need_n} points" if need_n else f"not reached with {largest} points"),
        )
    # 6
    s6 = fig.get("memory")
    tab.section("6. memory")
    if isinstance(s6, str):
        tab.error("memory", s6)
    elif s6:
        tab.row("tracemalloc peak during the four-case run", f"{s6['tracemalloc_peak_MB']:.1f} MB")
        tab.row("process peak RSS (ru_maxrss) after it", f"{s6['ru_maxrss_MB']:.0f} MB")
    # 7
    s7 = fig.get("paper_command")
    tab.section(f"7. `{Path(sys.executable).name} -m ptpopt paper`, import included")
    if isinstance(s7, str):
        tab.error("ptpopt paper", s7)
    elif s7:
        tab.row(
            f"wall time, median of {len(s7['all_s'])} (rc {s7['returncode']})",
            f"{s7['time_s']:.2f} s",
            f"< {TARGET_PAPER_CMD:g} s",
            verdict(s7["time_s"] < TARGET_PAPER_CMD and s7["returncode"] == 0),
        )
    return tab


def run_section(fig: dict[str, Any], key: str, fn: Callable[[], Any]) -> None:
    log(f"{key} ...")
    t0 = time.perf_counter()
    try:
        fig[key] = fn()
    except Exception as err:  # noqa: BLE001
        traceback.print_exc()
        fig[key] = f"{type(err).__name__}: {err}"
    log(f"{key} done in {time.perf_counter() - t0:.1f} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick", action="store_true", help="8 SLSQP starts instead of 64, fewer repeats"
    )
    ap.add_argument("--json", metavar="PATH", help="write all figures as JSON")
    ap.add_argument(
        "--arms",
        type=int,
        default=None,
        metavar="N",
        help="seeded random moves per arm in the real-arm section (default 50; 10 with --quick)",
    )
    args = ap.parse_args(argv)
    quick = args.quick
    repeat = 1 if quick else 3
    starts = 8 if quick else 64
    grid_sizes = [101, 1001, 4001, 10001, 100001] + ([] if quick else [1000001])
    t_start = time.perf_counter()
    fig: dict[str, Any] = {"machine": machine(), "quick": quick, "repeat": repeat, "starts": starts}
    moves = arm_moves()
    run_section(fig, "optimize", lambda: bench_optimize(repeat, moves))
    run_section(fig, "memory", bench_memory)
    fig["throughput"] = {}
    for key, loader in (
        ("2R (case a)", lambda: case_robot_and_move(TABLE4[0])),
        ("ur5", lambda: (load_robot("ur5"), *moves["ur5"])),
    ):

        def one(loader: Any = loader, key: str = key) -> Any:
            robot, q0, q1 = loader()
            return bench_throughput(key, robot, np.array(q0), np.array(q1), 400, max(3, repeat))

        sub: dict[str, Any] = {}
        run_section(sub, key, one)
        fig["throughput"][key] = sub[key]
    run_section(fig, "accuracy", lambda: bench_accuracy(repeat, grid_sizes))
    run_section(fig, "scaling", lambda: bench_scaling(repeat, moves["panda"]))
    s1 = fig["optimize"] if isinstance(fig.get("optimize"), dict) else {"cases": {}}
    run_section(fig, "straightforward", lambda: bench_straightforward(starts, s1["cases"]))
    run_section(fig, "paper_command", lambda: bench_paper_command(3))
    n_arms = args.arms if args.arms is not None else (10 if quick else 50)
    arm_lines: list[str] = []
    if n_arms > 0:
        sys.path.insert(0, str(HERE))
        import bench_arms

        run_section(
            fig, "real_arms", lambda: bench_arms.real_arm_section(n_arms, 11, ("ur5", "panda"))
        )
        arm_lines = fig["real_arms"] if isinstance(fig.get("real_arms"), list) else []
    fig["bench_wall_s"] = time.perf_counter() - t_start

    m = fig["machine"]
    print(f"ptpopt {m['ptpopt']} benchmark (issue 6){'  [--quick]' if quick else ''}")
    print(
        f"machine: {m['cpu']}, {m['cores_online']} cores ({m['cores_usable']} usable), "
        f"load average at start {m['load_average_at_start']}"
    )
    print(
        f"Python {m['python']}, numpy {m['numpy']}, scipy {m['scipy']}, "
        f"pinocchio {m['pinocchio']}, {m['platform']}"
    )
    print()
    print(build_table(fig, quick).render())
    print()
    if arm_lines:
        print("8. real arms (issue 11): optimize() with default options on seeded random moves")
        for line in arm_lines:
            print(line)
        print()
    print(f"benchmark ran in {fig['bench_wall_s']:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(fig, indent=2, default=str) + "\n")
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
