"""Smoke-run every numbered example (ruckig's convention) and the dev/ scripts' cheap modes."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

from .conftest import require

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
BENCH = ROOT / "dev" / "bench"
QUALITY = ROOT / "dev" / "quality"


def run(*args: str) -> str:
    out = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    return out.stdout


def test_quickstart_runs():
    text = run(str(EXAMPLES / "01_quickstart.py"))
    assert "E_ref" in text and "saving" in text and "peak speeds" in text


def test_replay_script_writes_a_page(tmp_path):
    page = tmp_path / "replay.html"
    text = run(str(EXAMPLES / "02_replay.py"), "--out", str(page))
    assert page.stat().st_size > 100_000 and "wrote" in text


@pytest.mark.slow
def test_arms_savings_script_runs():
    text = run(str(EXAMPLES / "03_arms_savings.py"))
    assert "ur5" in text and "panda" in text


def test_bound_example_runs():
    require("casadi")  # the bound's solver
    text = run(str(EXAMPLES / "04_bound.py"), "--nodes", "20", "--levels", "1")  # coarse: ~3 s
    assert "share" in text and text.count("Solve_Succeeded") == 8  # 4 cases, variants a and b


def test_richer_example_runs():
    require("casadi")  # the bounds' solver
    # the untimed warm-up run of the laws is left out: it doubled this test's time
    text = run(str(EXAMPLES / "05_richer.py"), "--knots", "4", "--nodes", "20", "--no-warm-up")
    assert "E_piec" in text and all(f"({c})" in text for c in "abcd")


def test_examples_are_numbered_without_gaps_and_all_run_here():
    names = sorted(p.name for p in EXAMPLES.glob("*.py"))
    assert [n[:3] for n in names] == [f"{k:02d}_" for k in range(1, len(names) + 1)], names
    here = Path(__file__).read_text()
    assert all(f'EXAMPLES / "{n}"' in here for n in names), names  # each one smoke-run above


def test_profile_script_counts_the_inverse_dynamics():
    text = run(str(BENCH / "profile_move.py"), "chain3", "0", "--top", "3")
    assert "RNEA calls" in text and "certificate" in text


def test_quality_script_compares_the_laws(tmp_path):
    import json

    out = tmp_path / "q.json"
    text = run(str(QUALITY / "quality.py"), "--arms", "chain3", "--moves", "2", "--json", str(out))
    assert "double-trapezoid   median time" in text and "piecewise-linear   median time" in text
    recs = json.loads(out.read_text())["chain3"]
    assert len(recs) == 2
    for r in recs:  # the richer law never does worse than the paper's, which never beats E_ref
        assert r["piecewise-linear"]["energy"] <= r["double-trapezoid"]["energy"] <= r["e_ref"]


def test_gap_script_splits_the_gap_by_joint(tmp_path):
    import json

    require("casadi")  # the bound's solver
    out = tmp_path / "g.json"
    text = run(
        str(QUALITY / "gap.py"), "--arms", "chain3", "--valid", "1", "--nodes", "30",
        "--samples", "201", "--json", str(out),
    )  # fmt: skip
    assert "median share of the gap per joint" in text and "bound motions closer" in text
    rec = [r for r in json.loads(out.read_text())["arms"]["chain3"] if not r.get("invalid")][0]
    e = rec["energy"]
    # per-motor energies add up to each motion's total, and the gap's shares to 1
    assert sum(e["bound"]) == pytest.approx(rec["total"]["bound"], rel=1e-9)
    assert sum(e["piecewise-linear"]) == pytest.approx(rec["total"]["piecewise-linear"], rel=1e-6)
    assert rec["motions"]["bound"]["speed_ratio"][0] <= 1 + 1e-9


def test_cost_floor_script_counts_samples_per_phase():
    text = run(str(BENCH / "cost_floor.py"), "--arms", "chain3", "--moves", "2")
    assert "median inverse-dynamics samples" in text and "(a floor)" in text
    assert "coarse grid" in text and "samples needed / target" in text
    # the phases' samples are counted (a positive number on the coarse grid's line)
    lines = [ln for ln in text.splitlines() if ln.strip().startswith("coarse grid")]
    assert lines, text
    assert int(lines[0].split("ms")[1].split()[0].replace(",", "")) > 0
    # and its time inside the objective, a positive part of its wall time
    wall, objective = (float(x.split()[-1].replace(",", "")) for x in lines[0].split("ms")[:2])
    assert 0 < objective <= wall, lines[0]


def test_gradient_cost_script_times_both_gradients_and_checks_them():
    text = run(
        str(BENCH / "gradient_cost.py"), "--arms", "ur5", "--moves", "2", "--points", "1",
        "--repeat", "1",
    )  # fmt: skip
    row = next(ln for ln in text.splitlines() if ln.startswith("ur5"))
    cols = row.split()
    points, agree = int(cols[1]), float(cols[5])
    assert points >= 1 and agree < 1e-5, text
    shares = [float(c.rstrip("%")) for c in cols[6:8]]  # the weights' and compiled loops' shares
    assert len(shares) == 2 and all(0 <= x <= 100 for x in shares) and sum(shares) > 0, text


def test_cross_move_batching_merges_evaluations_and_keeps_every_move_to_the_bit():
    require("numba")  # the merged loops are the compiled ones
    text = run(
        str(BENCH / "cross_move_batching.py"), "--arm", "chain3", "--moves", "3",
        "--threads", "2", "--rounds", "1",
    )  # fmt: skip
    calls, requests = (
        int(x) for x in re.search(r"merged calls (\d+), requests (\d+)", text).groups()
    )
    assert 0 < calls < requests, text  # some calls held two moves' rows: the check below bites
    assert "same result to the bit: 3 of 3; errors 0" in text, text
    assert text.count(" rows: RNEA ") == 4, text


def test_evaluation_cost_script_times_the_call_and_its_sample_per_batch():
    require("numba")
    text = run(str(BENCH / "evaluation_cost.py"), "--arms", "ur5", "--moves", "1", "--repeat", "2")
    rows = [ln.split() for ln in text.splitlines() if ln.startswith("ur5")]
    # one row per batch (K 1, 13, 108) and team size, each timed: call and sample positive
    assert {(int(r[2]), int(r[3])) for r in rows} == {(1, 4), (13, 4), (108, 2)}, text
    assert all(float(r[4]) > 0 and float(r[5]) > 0 for r in rows), text
    assert all(abs(float(r[4]) - float(r[5]) - float(r[6])) < 0.2 for r in rows), text


def test_line_search_script_counts_the_sqp_values_gradients_and_stalls():
    require("numba")
    text = run(str(BENCH / "line_search.py"), "--arms", "ur5", "--moves", "2", "--stall", "2")
    rows = [ln.split() for ln in text.splitlines() if ln.startswith("ur5")]
    assert len(rows) == 2, text
    for row in rows:
        values, gradients, stalls, at_kink = (int(x) for x in (row[3], row[4], row[6], row[7]))
        # a polished move asks for values and gradients (each iteration at least one value,
        # the run's start one more); a stall is an iteration (runs end one), a kink a stall
        assert int(row[2]) == 3 or (values >= gradients > 0), text
        assert 0 <= at_kink <= stalls <= values, text
    total = next(ln for ln in text.splitlines() if ln.startswith("all:"))
    assert int(total.split()[1]) == sum(int(r[3]) for r in rows), text


def test_scale_back_script_counts_the_early_stops_and_audits_them():
    """Program move 3 (seed 12) collides unconstrained: its later candidates' scale-backs stop
    early, and run to their end none would have beaten the motion held."""
    text = run(str(BENCH / "scale_back.py"), "--program", "4", "--moves", "0", "--audit")
    summary = next(ln for ln in text.splitlines() if ln.startswith("4 moves in"))
    scale_backs, trials, early = (
        int(re.search(rf"(\d+) {w}", summary).group(1))  # type: ignore[union-attr]
        for w in ("scale-backs", "trials", "stopped early")
    )
    assert scale_backs >= 2 and early >= 1 and trials < 30 * scale_backs, text
    audit = next(ln for ln in text.splitlines() if ln.startswith("audit:"))
    assert re.search(rf"0 of {early} would have won", audit), text


def test_compiled_sample_script_times_both_samples_and_checks_them():
    require("numba")
    script = str(BENCH / "compiled_sample.py")
    text = run(script, "--arms", "ur5", "--sizes", "100", "--repeat", "2")
    row = next(ln for ln in text.splitlines() if ln.startswith("ur5"))
    cells = row.split()
    assert int(cells[1]) == 100 and all(float(c) > 0 for c in cells[2:5]), text
    assert float(cells[5]) < 1e-12, text


def test_arm_benchmark_compares_only_moves_with_the_same_reference_energy(tmp_path):
    """A recorded move whose E_ref differs (other drive data, e.g. friction) is not compared."""
    import importlib.util
    import json

    spec = importlib.util.spec_from_file_location("bench_arms_cmp", BENCH / "bench_arms.py")
    mod = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(BENCH))
    try:
        spec.loader.exec_module(mod)  # type: ignore[union-attr]
    finally:
        sys.path.remove(str(BENCH))

    def move(k: int, e_ref: float, e_opt: float) -> dict:
        return {"index": k, "q_start": [k], "status": 0, "energy_ref": e_ref, "energy_opt": e_opt}

    old = {"arms": [{"arm": "x", "moves": [move(0, 10.0, 8.0), move(1, 10.0, 8.0)]}]}
    path = tmp_path / "old.json"
    path.write_text(json.dumps(old))
    now = {"arms": [{"arm": "x", "moves": [move(0, 10.0 * (1 + 1e-7), 8.1), move(1, 11.0, 9.5)]}]}
    lines = mod.compare(now, path)
    assert "1 of 2 moves not compared" in lines[0]
    assert "1 moves compared, 0 lower E_opt, 1 higher (worst +1.0000 % of E_ref)" in lines[1]


def test_value_path_script_runs_both_paths_and_finds_the_same_moves():
    require("numba")  # the compiled value needs the compiled loops
    text = run(str(BENCH / "value_path.py"), "--arm", "chain3", "--moves", "2", "--rounds", "2")
    assert "the same energies, evaluations and statuses both ways: True" in text, text
    per_round = int(re.search(r"compiled calls per round: (\d+), general: 0", text).group(1))
    assert per_round > 10, text  # the compiled value ran (the search's every batch)


def test_value_path_script_times_the_compiled_bounds_and_finds_the_same_moves():
    require("numba")  # the compiled bounds need the compiled loops
    text = run(
        str(BENCH / "value_path.py"), "--path", "bounds", "--arm", "chain3", "--moves", "2",
        "--rounds", "2",
    )  # fmt: skip
    assert "the same energies, evaluations and statuses both ways: True" in text, text
    per_round = int(re.search(r"compiled calls per round: (\d+), general: 0", text).group(1))
    assert per_round > 10, text  # the compiled bounds ran (each batch the search maps from its box)
    inside = re.search(r"general (\d+\.\d+), compiled (\d+\.\d+)", text)
    assert inside and float(inside.group(1)) > 0 and float(inside.group(2)) > 0, text


def test_sampled_profile_counts_the_searchs_samples_and_leaves_out_the_warm_up():
    """The py-spy stacks' shares (py-spy itself is not needed: the parsing on made-up stacks)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("sampled", BENCH / "sampled_profile.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    opt = "optimize (/x/ptpopt/optimize/__init__.py:150)"
    call = "call (/x/ptpopt/_jit.py:5)"
    raw = "\n".join(
        [
            f"<module> (moves.py:9);{opt};solve (/x/ptpopt/optimize/s.py:3);{call} 6",
            f"<module> (moves.py:9);{opt};solve (/x/ptpopt/optimize/s.py:3) 2",
            f"<module> (moves.py:9);warm_up (moves.py:8);{opt};call (/x/ptpopt/_jit.py:5) 50",
            "<module> (moves.py:2);import (/usr/lib/python3.11/site-packages/numba/x.py:1) 40",
        ]
    )
    total, own, incl = mod.shares(raw)
    assert total == 8  # the warm-up's and the import's samples are not the search's
    assert own["call (ptpopt/_jit.py)"] == 6 and own["solve (ptpopt/optimize/s.py)"] == 2
    assert incl["solve (ptpopt/optimize/s.py)"] == 8 and incl["call (ptpopt/_jit.py)"] == 6


def test_first_compile_lists_each_loop_above_the_helpers_it_compiled():
    """numba reports a compile as it ends (helpers first); the script prints parents first."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("first", BENCH / "first_compile.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    events = [  # (depth, seconds, name) in numba's order: a helper ends before its caller
        [1, 0.1, "tiny"],
        [2, 2.0, "sort_inner"],
        [1, 3.0, "sort"],
        [0, 9.0, "loop_a"],
        [0, 4.0, "loop_b"],
    ]
    lines = [line.split() for line in mod.tree(events, least=0.5)]
    assert [(float(s), n) for s, n in lines] == [
        (9.0, "loop_a"), (3.0, "sort"), (2.0, "sort_inner"), (4.0, "loop_b"),
    ]  # fmt: skip
    indent = [len(x) - len(x.lstrip()) for x in mod.tree(events, least=0.5)]
    assert indent[0] < indent[1] < indent[2] and indent[3] == indent[0]
