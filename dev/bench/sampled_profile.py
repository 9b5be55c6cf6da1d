"""Where the search's time goes as it runs: py-spy samples of seeded moves, grouped by function.

``cProfile`` (``dev/bench/profile_move.py``) charges every Python call its
own overhead, which inflates the small functions around the compiled loops;
a micro-benchmark (``dev/bench/evaluation_cost.py``) times a function in a
hot loop, with its data and code in the caches. Neither sees what a small
function costs between the search's large compiled calls: measured on the
ur5 (stop 46), ``PTPProblem.box_parameters`` took 23 us in a loop and a
median 73 us inside the search, ``ptpopt._jit.enabled`` 4 us and 14-17 us.
A sampling profiler does: py-spy (``pip install py-spy``; not a dependency
of ptpopt) reads the interpreter's stack ``--rate`` times a second from
outside, here without stopping the process (``--nonblocking``: at the
default 250 samples a second, 16 ur5 moves took about the time they take
alone; stopping it 1,000 times a second made them 4x as slow).

The script runs ``--moves`` seeded random moves of ``dev/bench/bench_arms.py``
(seed 11) with default options in a child process under ``py-spy record``
(the first move once more before, as a warm-up its samples leave out), then
prints the share of the samples inside ``optimize()`` spent with each
function on top of the stack (``self``: time in compiled loops shows as
their caller, ``ptpopt._jit.call``) and with each on the stack at all
(``inclusive``). Shares are of the same run, so they compare across runs
on a noisy machine better than wall times do.

Run: ``python dev/bench/sampled_profile.py [--arm ur5] [--moves 16] [--rate 250]
[--top 40] [--raw FILE] [--match NAME ...]``.
"""

from __future__ import annotations

import argparse
import collections
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent

CHILD = """
import sys
sys.path.insert(0, {here!r})
from pathlib import Path
import ptpopt, bench_arms
robot = bench_arms.robot_for({arm!r}, Path({tmp!r}))
moves = bench_arms.random_moves(robot, {moves}, 11)
def warm_up():
    ptpopt.optimize(robot, *moves[0])
warm_up()
for q0, q1 in moves:
    ptpopt.optimize(robot, q0, q1)
"""

OPTIMIZE = "optimize (ptpopt/optimize/__init__.py)"


def frame_name(frame: str) -> str:
    """``function (file)`` of one py-spy frame ``function (path:line)``, the path shortened."""
    name, _, where = frame.partition(" (")
    path = where.rsplit(":", 1)[0]
    for root in ("site-packages/", "/ptpopt/", "python3.11/"):
        if root in path:
            path = (root.strip("/") + "/" if root == "/ptpopt/" else "") + path.split(root, 1)[1]
            break
    return f"{name} ({path})"


def shares(raw: str) -> tuple[int, collections.Counter, collections.Counter]:
    """``(samples, self, inclusive)`` of the samples inside ``optimize()`` but not the warm-up."""
    own: collections.Counter = collections.Counter()
    incl: collections.Counter = collections.Counter()
    total = 0
    for line in raw.splitlines():
        stack, _, count = line.rpartition(" ")
        names = [frame_name(f) for f in stack.split(";")]
        if OPTIMIZE not in names or any(f.startswith("warm_up ") for f in names):
            continue
        n = int(count)
        total += n
        own[names[-1]] += n
        for name in set(names):
            incl[name] += n
    return total, own, incl


def main(argv: list[str] | None = None) -> int:
    """Sample the moves, print the shares."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arm", default="ur5", help="ur5, panda, ... or chainN")
    ap.add_argument("--moves", type=int, default=16)
    ap.add_argument("--rate", type=int, default=250, help="samples per second")
    ap.add_argument("--top", type=int, default=40)
    ap.add_argument("--raw", type=Path, help="also keep py-spy's collapsed stacks here")
    ap.add_argument(
        "--match",
        action="append",
        default=[],
        help="also the inclusive share of every "
        "function whose name contains this (repeatable), however small",
    )
    args = ap.parse_args(argv)
    spy = shutil.which("py-spy")
    if spy is None:
        print("py-spy is not installed: pip install py-spy", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as tmp:
        script = Path(tmp) / "moves.py"
        script.write_text(CHILD.format(here=str(HERE), arm=args.arm, tmp=tmp, moves=args.moves))
        raw = args.raw or Path(tmp) / "stacks.txt"
        cmd = [spy, "record", "--nonblocking", "-r", str(args.rate), "-f", "raw", "-o", str(raw)]
        done = subprocess.run(
            [*cmd, "--", sys.executable, str(script)], capture_output=True, text=True, check=False
        )
        if done.returncode != 0 or not raw.exists():
            print(
                f"py-spy failed ({done.returncode}): {done.stderr.strip()[-500:]}", file=sys.stderr
            )
            return 1
        total, own, incl = shares(raw.read_text())
    if total == 0:
        print("no samples inside optimize()", file=sys.stderr)
        return 1
    print(f"{args.arm}: {args.moves} moves (seed 11), {total} samples inside optimize()")
    for title, counter in (("self", own), ("inclusive", incl)):
        print(f"--- {title}: share of the samples")
        for name, n in counter.most_common(args.top):
            print(f"{100 * n / total:6.1f} %  {name}")
    if args.match:
        print("--- inclusive, matched")
        for name, n in incl.most_common():
            if any(m in name for m in args.match):
                print(f"{100 * n / total:6.1f} %  {name}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
