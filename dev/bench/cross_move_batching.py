"""Issue 27's lever 4, measured: several moves' candidates in one batched call.

A program's worker runs one thread and one move at a time, so each of its
search's batches is a gradient's few candidates (about 8 on the UR5), where
a candidate costs two to three times what it costs in a batch of a hundred
(``BatchObjective.energy_ah``: 0.15 against 0.07 ms a candidate on the
project's VM). This script runs ``--threads`` moves at once in one process,
each in its own Python thread, and merges their searches' energy
evaluations: when every running move waits for one, their states at the
nodes go through the compiled RNEA and the compiled motor integrand in one
call each (``integrate._pieces_at``, patched here). Each row of those calls
is computed alone, so every move gets the same numbers to the bit as when it
runs alone; the script checks that, and prints the moves per second of both.

It is a measurement, not a feature: the patch is this script's, and the
program runner (:mod:`ptpopt.program`) does not use it. Since the search's
values come from one compiled call (``fused.drawn_energies``), which does not
go through ``_pieces_at``, the script turns that call off in both runs: it
measures the path it was written for (stop 44's), the same numbers to the bit.

Run: ``python dev/bench/cross_move_batching.py [--arm ur5] [--moves 24] [--threads 8]``.
"""

from __future__ import annotations

import argparse
import os
import queue
import statistics
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("PTPOPT_THREADS", "1")  # as a program's worker: one thread per process

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_arms  # noqa: E402

import ptpopt  # noqa: E402
from ptpopt.energy import fused, integrate  # noqa: E402
from ptpopt.energy.quadrature import positive_part  # noqa: E402

# the search's values through _pieces_at, which the broker merges (the docstring)
fused.drawn_applies = lambda *_: False  # type: ignore[assignment]

_REAL_PIECES_AT = integrate._pieces_at


class Broker:
    """Merges the ``_pieces_at`` calls of the moves running at once into one call each.

    ``active`` moves run; when as many requests wait as moves run, the last
    to arrive computes them all (under the lock: every other move waits for
    its answer anyway) and wakes the others. A move that ends leaves, which
    may complete a set.
    """

    def __init__(self) -> None:
        self.cv = threading.Condition()
        self.active = 0
        self.pending: list[dict[str, Any]] = []
        self.calls = 0
        self.requests = 0
        self.sample: tuple[Any, ...] | None = None  # a gradient's request, for kernel_rows

    def enter(self) -> None:
        with self.cv:
            self.active += 1

    def leave(self) -> None:
        with self.cv:
            self.active -= 1
            self._trigger()

    def request(self, args: tuple[Any, ...]) -> dict[str, Any]:
        slot: dict[str, Any] = {"args": args, "done": False}
        with self.cv:
            self.pending.append(slot)
            self._trigger()
            while not slot["done"]:
                self.cv.wait()
        if "error" in slot:
            raise slot["error"]
        return slot["out"]  # type: ignore[no-any-return]

    def _trigger(self) -> None:
        if not self.pending or len(self.pending) < self.active:
            return
        batch, self.pending = self.pending, []
        if self.sample is None:  # a gradient's batch, the search's common call
            small = [b for b in batch if 2 <= b["args"][1].shape[0] <= 12]
            self.sample = small[0]["args"] if small else None
        groups: dict[tuple[int, ...], list[dict[str, Any]]] = {}
        for s in batch:
            robot, _, _, _, _, Q, drv, model, _, _ = s["args"]
            groups.setdefault((id(robot), id(Q), _digest(drv), model), []).append(s)
        for group in groups.values():
            try:
                outs = merged(group)
            except BaseException as exc:  # noqa: BLE001 - handed to each caller
                for s in group:
                    s["error"] = exc
            else:
                for s, out in zip(group, outs, strict=True):
                    s["out"] = out
        self.calls += len(groups)
        self.requests += len(batch)
        for s in batch:
            s["done"] = True
        self.cv.notify_all()


def _digest(drv: Any) -> bytes:
    """The drive constants as bytes: two moves of one arm share them (not the object)."""
    fields = ("current_per_torque", "resistance", "inductance", "emf_per_speed",
              "torque_constant", "gear_ratio_kt", "viscous", "coulomb", "sigmoid")  # fmt: skip
    parts = []
    for f in fields:
        x = getattr(drv, f)
        parts.append(b"-" if x is None else np.ascontiguousarray(x, dtype=float).tobytes() + b"|")
    return b"".join(parts)


def merged(group: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """``_pieces_at`` of each request, the RNEA and the integrand in one call each.

    Every piece is a row of both compiled loops, computed alone: the rows of
    all requests, stacked, give each request its own numbers to the bit. The
    rest (the sums' layout, Coulomb steps) is ``_pieces_at``'s, per request.
    """
    robot, _, _, _, _, Q, drv, model, _, _ = group[0]["args"]
    nj, m = robot.n_joints, len(Q.x)
    shapes = [s["args"][1].shape for s in group]  # (K, P) each
    rows = [k * p for k, p in shapes]
    q = np.concatenate([s["args"][2].reshape(-1, nj) for s in group])
    v = np.concatenate([s["args"][3].reshape(-1, nj) for s in group])
    a = np.concatenate([s["args"][4].reshape(-1, nj) for s in group])
    half = np.concatenate([s["args"][1].reshape(-1) for s in group])
    R = int(sum(rows))
    tau = robot.torques(q, v, a).reshape(R, 1, m, nj)
    out = fused.node_integrals(tau, v.reshape(R, 1, m, nj), half.reshape(R, 1), Q, drv, model)
    results = []
    lo = 0
    for (K, P), n in zip(shapes, rows, strict=True):
        hi = lo + n
        part: dict[str, Any] = {}
        for key in ("pos", "copper", "electromechanical"):
            part[key] = out[key][lo:hi].reshape(K, P, nj)
        part["friction"] = (
            out["friction"][lo:hi].reshape(K, P, nj) if out["friction"] is not None else None
        )
        part["bus"] = out["bus"][lo:hi].reshape(K, P) if out["bus"] is not None else None
        part["cur"] = out["cur"][lo:hi].reshape(K, P, nj, m)
        part["volt"] = out["volt"][lo:hi].reshape(K, P, nj, m)
        part["node_peaks"] = tuple(
            x[lo:hi].reshape(K, P, nj).max(axis=1) for x in out["node_peaks"]
        )
        part["inductive"] = None
        if drv.has_coulomb:  # as _pieces_at: the Coulomb steps inside the pieces, per request
            tau4 = tau[lo:hi].reshape(K, P, m, nj)
            vel4 = v[lo * m : hi * m].reshape(K, P, m, nj)
            tau_j, vel_j = integrate._joints_first(tau4), integrate._joints_first(vel4)
            half_k = half[lo:hi].reshape(K, P)
            integrate._split_coulomb_steps(part, tau_j, vel_j, half_k, Q, drv, model)
        part["has_l"] = False
        results.append(part)
        lo = hi
    return results


BROKER = Broker()
_IN_MOVE = threading.local()


def pieces_at(robot, half, q, v, a, Q, drv, model, positive, compiled_rnea=False):  # type: ignore[no-untyped-def]
    """``integrate._pieces_at`` through the broker where its compiled path applies."""
    nj = robot.n_joints
    if (
        getattr(_IN_MOVE, "on", False)
        and compiled_rnea
        and positive is positive_part
        and not drv.has_inductance
        and fused.enabled(nj)
    ):
        return BROKER.request((robot, half, q, v, a, Q, drv, model, positive, compiled_rnea))
    return _REAL_PIECES_AT(robot, half, q, v, a, Q, drv, model, positive, compiled_rnea)


def kernel_rows(args: tuple[Any, ...], copies: tuple[int, ...] = (1, 4, 16, 64)) -> list[str]:
    """Time per row of the two merged loops on one real request's rows, repeated ``copies`` times.

    A row is a piece's ``m`` nodes of every joint (``m`` RNEA samples and one
    row of the integrand): real states, so the integrand takes its one-signed
    shortcut as often as in the search.
    """
    import timeit

    robot, half, q, v, a, Q, drv, model, _, _ = args
    nj, m = robot.n_joints, len(Q.x)
    q, v, a = (x.reshape(-1, nj) for x in (q, v, a))
    lines = []
    for c in copies:
        qc, vc, ac = (np.tile(x, (c, 1)) for x in (q, v, a))
        hc = np.tile(half.reshape(-1), c)
        R = hc.shape[0]
        n = max(3, 20000 // R)
        tau = robot.torques(qc, vc, ac).reshape(R, 1, m, nj)
        v4, h2 = vc.reshape(R, 1, m, nj), hc.reshape(R, 1)

        def rnea(qc=qc, vc=vc, ac=ac):  # type: ignore[no-untyped-def]
            robot.torques(qc, vc, ac)

        def integrand(tau=tau, v4=v4, h2=h2):  # type: ignore[no-untyped-def]
            fused.node_integrals(tau, v4, h2, Q, drv, model)

        t_id, t_in = (min(timeit.repeat(f, number=n, repeat=5)) / n for f in (rnea, integrand))
        lines.append(
            f"  {R:6d} rows: RNEA {t_id / R * 1e6:6.2f} us a row, "
            f"integrand {t_in / R * 1e6:6.2f} us a row, both {(t_id + t_in) * 1e3:8.3f} ms"
        )
    return lines


def run_batched(robot: Any, moves: list[Any], threads: int) -> tuple[float, list[Any]]:
    """Every move, ``threads`` at once, their evaluations merged; ``(wall, results)``."""
    todo: queue.Queue[int] = queue.Queue()
    for i in range(len(moves)):
        todo.put(i)
    results: list[Any] = [None] * len(moves)

    def worker() -> None:
        while True:
            try:
                i = todo.get_nowait()
            except queue.Empty:
                return
            BROKER.enter()
            _IN_MOVE.on = True
            try:
                results[i] = ptpopt.optimize(robot, *moves[i])
            except BaseException as exc:  # noqa: BLE001 - reported below
                results[i] = exc
            finally:
                _IN_MOVE.on = False
                BROKER.leave()

    integrate._pieces_at = pieces_at
    try:
        t0 = time.perf_counter()
        pool = [threading.Thread(target=worker) for _ in range(threads)]
        for t in pool:
            t.start()
        for t in pool:
            t.join()
        wall = time.perf_counter() - t0
    finally:
        integrate._pieces_at = _REAL_PIECES_AT
    return wall, results


def main(argv: list[str] | None = None) -> int:
    """Run both ways, check the numbers, print the rates."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", default="ur5")
    ap.add_argument("--moves", type=int, default=24)
    ap.add_argument("--threads", type=int, default=8)
    ap.add_argument("--rounds", type=int, default=2, help="alternated rounds of both ways")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        robot = bench_arms.robot_for(args.arm, Path(tmp))
        moves = bench_arms.random_moves(robot, args.moves, 11)
        ptpopt.optimize(robot, *moves[0])  # warm-up: compiled loops, caches
        seq_walls, bat_walls = [], []
        for _ in range(args.rounds):
            t0 = time.perf_counter()
            alone = [ptpopt.optimize(robot, *mv) for mv in moves]
            seq_walls.append(time.perf_counter() - t0)
            wall, together = run_batched(robot, moves, args.threads)
            bat_walls.append(wall)
    same = sum(
        1
        for x, y in zip(alone, together, strict=True)
        if not isinstance(y, BaseException)
        and x.status == y.status
        and x.energy_opt == y.energy_opt
        and np.array_equal(x.x, y.x)
    )
    errors = [y for y in together if isinstance(y, BaseException)]
    searched = sum(1 for x in alone if x.nfev)
    s, b = statistics.median(seq_walls), statistics.median(bat_walls)
    print(f"{args.arm}: {len(moves)} moves ({searched} searched), PTPOPT_THREADS=1, one process")
    walls = ", ".join(f"{w:.2f}" for w in seq_walls)
    print(f"  one move at a time: {len(moves) / s:.2f} moves/s (walls {walls} s)")
    print(
        f"  {args.threads} at once, evaluations merged: {len(moves) / b:.2f} moves/s "
        f"(walls {', '.join(f'{w:.2f}' for w in bat_walls)} s), ratio {s / b:.2f}"
    )
    print(
        f"  merged calls {BROKER.calls}, requests {BROKER.requests} "
        f"({BROKER.requests / max(1, BROKER.calls):.1f} a call)"
    )
    print(f"  same result to the bit: {same} of {len(moves)}; errors {len(errors)}")
    for e in errors[:3]:
        print(f"    {type(e).__name__}: {e}")
    if BROKER.sample is not None:
        K, P = BROKER.sample[1].shape
        print(
            f"the two loops' cost a row, on one request's real rows ({K} candidates x {P} pieces):"
        )
        print("\n".join(kernel_rows(BROKER.sample)))
    return 0 if same == len(moves) and not errors else 1


if __name__ == "__main__":
    raise SystemExit(main())
