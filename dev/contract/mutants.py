#!/usr/bin/env python3
"""Mutation check: plant plausible defects one at a time and see whether the tests notice.

Each mutant is an exact text replacement in one file of the package (one or
more ``(old, new)`` edits, every ``old`` found exactly once). It is applied in
a throwaway copy of the repository (``.git`` and caches left out), and the
relevant test files are run there::

    CI=1 PYTHONPATH=<copy> python -m pytest -q -x -p no:cacheprovider <tests>

One line per mutant: ``NAME caught TEST`` (the first failing test), ``NAME
survived`` (every test passed: a blind spot), or ``NAME error: ...`` (the
mutant could not be applied, e.g. its ``old`` text drifted after a refactor,
or the run broke down). Before the mutants, the union of their test files is
run once on the unmutated copy (``--no-baseline`` skips that): a suite that
already fails would "catch" every mutant.

Usage::

    python dev/contract/mutants.py                 # every mutant
    python dev/contract/mutants.py --list          # the names
    python dev/contract/mutants.py --check         # every edit still applies (no tests run)
    python dev/contract/mutants.py --only NAME ... # some of them
    python dev/contract/mutants.py --jobs 2        # in parallel

Exit status 0 only when every mutant run is caught (none survived, none
errored); 1 otherwise; 2 for a bad command line or a failing baseline.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
"""The repository whose package is mutated (this script's checkout)."""

TIMEOUT = 1200.0
"""Seconds a mutant's test run may take before it counts as an error."""

IGNORE = shutil.ignore_patterns(
    ".git", "__pycache__", ".pytest_cache", ".hypothesis", ".mypy_cache", ".ruff_cache",
    "*.egg-info", "build", "dist", "*.pyc",
)  # fmt: skip
"""What the throwaway copy leaves out."""

# test files, fastest and most pointed first (pytest runs them in this order, -x)
ENERGY = ("tests/contract/test_contract_energy.py", "tests/energy/test_energy.py")
OPTIMIZE = ("tests/contract/test_contract_optimize.py", "tests/optimize/test_optimize.py")
ROBOT = ("tests/model/test_robot.py", "tests/contract/test_contract_energy.py")
LIMITS = ("tests/problem/test_limits.py",)
COLLISION = (
    "tests/collision/test_collision.py",
    "tests/collision/test_collision_bound.py",
    "tests/problem/test_limits.py",
)
CONSOLE = ("tests/cli/test_console.py", "tests/cli/test_cli.py")
GRAD_TESTS = ("tests/optimize/test_gradient.py",)


@dataclass(frozen=True)
class Mutant:
    """One planted defect.

    Attributes:
        name: Short identifier (``--only``).
        path: File relative to the repository root.
        edits: ``(old, new)`` replacements; each ``old`` must occur exactly once.
        tests: Test files to run (relative to the root), in order.
        what: One line: the defect in words.
    """

    name: str
    path: str
    edits: tuple[tuple[str, str], ...]
    tests: tuple[str, ...]
    what: str


def m(name: str, path: str, edits, tests, what: str) -> Mutant:
    """A :class:`Mutant`; ``edits`` may be a single ``(old, new)`` pair."""
    if isinstance(edits[0], str):
        edits = (edits,)
    return Mutant(name, path, tuple(tuple(e) for e in edits), tuple(tests), what)


MUTANTS: tuple[Mutant, ...] = (
    # --- issue 17's fourteen ---------------------------------------------------------
    m(
        "shared_bus_per_motor",
        "ptpopt/energy/integrate.py",
        (
            '"bus": positive(power.sum(axis=2), Q, half) if model.bus == "shared" else None,',
            '"bus": positive(power, Q, hw[..., 0]).sum(axis=2) if model.bus == "shared" else None,',
        ),
        ENERGY,
        "the shared DC bus computed as separate per-motor supplies",
    ),
    m(
        "speed_margin_sign",
        "ptpopt/problem/reference.py",
        (
            "vlim = self.robot.velocity_limit[idx] * (1 - SPEED_MARGIN)",
            "vlim = self.robot.velocity_limit[idx] * (1 + SPEED_MARGIN)",
        ),
        OPTIMIZE,
        "the speed-limit margin with the wrong sign (1 + SPEED_MARGIN)",
    ),
    m(
        "gauss_legendre_off_by_one",
        "ptpopt/energy/integrate.py",
        (
            (
                "    Q = quadrature(nodes)\n    drv = drives or DriveArrays.of(robot)",
                "    nodes = nodes - 1\n    Q = quadrature(nodes)\n"
                "    drv = drives or DriveArrays.of(robot)",
            ),
        ),
        ENERGY,
        "Gauss-Legendre nodes off by one (7 instead of 8)",
    ),
    m(
        "rotor_as_armature",
        "ptpopt/model/loader.py",
        (
            ('    if rotor_model == "exact":\n', "    if False:\n"),
            (
                'if rotor_model == "armature" or joints[jname].get("type") == "prismatic":',
                "if True:",
            ),
        ),
        ("tests/contract/test_contract_energy.py", "tests/model/test_robot.py"),
        'the rotor model silently the armature model (rotor_model="exact" ignored)',
    ),
    m(
        "eta_ignored",
        "ptpopt/energy/electrical.py",
        (
            "np.array([1.0 / (d.efficiency * d.gear_ratio * d.torque_constant) for d in ds]),",
            "np.array([1.0 / (d.gear_ratio * d.torque_constant) for d in ds]),",
        ),
        ENERGY,
        "the drive efficiency eta ignored in the current",
    ),
    m(
        "positive_part_dropped",
        "ptpopt/energy/integrate.py",
        ('"pos": positive(power, Q, hw[..., 0]),', '"pos": (power @ Q.w) * hw[..., 0],'),
        ENERGY,
        "max(P, 0) dropped: braking power credited back",
    ),
    m(
        "gravity_sign",
        "ptpopt/model/loader.py",
        (
            "return np.array([0.0, 0.0, -STANDARD_GRAVITY])",
            "return np.array([0.0, 0.0, STANDARD_GRAVITY])",
        ),
        ROBOT,
        "gravity pointing up",
    ),
    m(
        "h2_formula",
        "ptpopt/laws/double_trapezoid.py",
        (
            "    h2 = h1 * alpha / (duration - alpha)\n",
            "    h2 = h1 * (duration - alpha) / duration\n",
        ),
        ("tests/laws/test_motion_laws.py",) + OPTIMIZE,
        "the second lobe's height h2 not h1 alpha / (T - alpha)",
    ),
    m(
        "collision_check_skipped",
        "ptpopt/problem/constraints.py",
        (
            "if not issues and self.checker is not None:",
            "if False:",
        ),
        LIMITS,
        "the candidate's collision check skipped",
    ),
    m(
        "scale_back_collision_skipped",
        "ptpopt/problem/constraints.py",
        (
            "        if self.checker is not None:\n            issue, dist = clearance_issue(",
            "        if False:\n            issue, dist = clearance_issue(",
        ),
        LIMITS,
        "the scale-back's steps not checked for collisions",
    ),
    m(
        "no_refinement_between_samples",
        "ptpopt/collision/trajectory.py",
        (
            "        if len(t) > 1:\n            bad = self._refine(",
            "        if False:\n            bad = self._refine(",
        ),
        COLLISION,
        "collision distances only at the coarse samples (no refinement)",
    ),
    m(
        "grid_peaks",
        "ptpopt/energy/integrate.py",
        (
            "res = _assemble(sums, jumps, model, refined_peak, arr",
            "res = _assemble(sums, jumps, model, grid_peak, arr",
        ),
        ("tests/problem/test_limits.py",),
        "peak torque/current/voltage taken on the grid, not refined",
    ),
    m(
        "position_check_removed",
        "ptpopt/problem/reference.py",
        (
            "if lo[k] < self.robot.lower[k] or hi[k] > self.robot.upper[k]:",
            "if False:",
        ),
        ("tests/optimize/test_optimize.py", "tests/problem/test_position_bounds.py"),
        "the exact position-limit check removed",
    ),
    m(
        "speed_check_ge",
        "ptpopt/problem/reference.py",
        (
            "if vmax[k] > self.robot.velocity_limit[k]:",
            "if vmax[k] >= self.robot.velocity_limit[k]:",
        ),
        OPTIMIZE,
        "'>=' instead of '>' in the exact speed check (a joint at its limit rejected)",
    ),
    # --- more ------------------------------------------------------------------------
    m(
        "drive_from_wrong_joint",
        "ptpopt/energy/electrical.py",
        (
            "ds = [robot.drives[n] for n in robot.joint_names]",
            "ds = [robot.drives[n] for n in reversed(robot.joint_names)]",
        ),
        ENERGY,
        "drive constants read from the other joint",
    ),
    m(
        "mass_matrix_diagonal_doubled",
        "ptpopt/model/robot.py",
        (
            "return np.triu(M) + np.triu(M, 1).T",
            "return np.triu(M) + np.triu(M).T",
        ),
        ("tests/model/test_robot.py",),
        "M(q) symmetrised with the diagonal counted twice",
    ),
    m(
        "coriolis_transposed",
        "ptpopt/model/robot.py",
        (
            "return np.array(pin.computeCoriolisMatrix(self.model, self._data, q, v))",
            "return np.array(pin.computeCoriolisMatrix(self.model, self._data, q, v)).T",
        ),
        ("tests/model/test_robot.py",),
        "the Coriolis matrix C(q, v) transposed (C^T v is not C v)",
    ),
    m(
        "rotor_on_child_link",
        "ptpopt/model/rotors.py",
        (
            "_add_axial_inertia(model, parent, in_parent, (1.0 - kr) * im)",
            "_add_axial_inertia(model, jid, axis, (1.0 - kr) * im)",
        ),
        ("tests/contract/test_contract_energy.py", "tests/model/test_robot.py"),
        "the rotor's share on its parent link put on the child: wrong rotor coupling term",
    ),
    m(
        "rotor_mimic_ratio_one",
        "ptpopt/model/rotors.py",
        (
            "im, kr = d.rotor_inertia, d.gear_ratio",
            "im, kr = d.rotor_inertia, 1.0",
        ),
        ("tests/contract/test_contract_energy.py", "tests/model/test_robot.py"),
        "the rotor turning at the joint speed, not kr times it",
    ),
    m(
        "bottleneck_fastest_joint",
        "ptpopt/problem/reference.py",
        (
            "np.flatnonzero(T_each >= T * (1 - 1e-9))",
            "np.flatnonzero(T_each <= T_each.min() * (1 + 1e-9))",
        ),
        OPTIMIZE,
        "the bottleneck chosen as the joint that needs the least time",
    ),
    m(
        "cycle_time_rounded_down",
        "ptpopt/problem/reference.py",
        (
            "        T *= 1 + 2.0**-50\n        if accel_time is None:",
            "        T *= 1 - 2.0**-50\n        if accel_time is None:",
        ),
        OPTIMIZE,
        "the cycle time nudged down, not up, when the reference exceeds a limit",
    ),
    m(
        "reference_ta_of_cruise",
        "ptpopt/problem/reference.py",
        ("        Ta = f * T\n    else:", "        Ta = f * float(need.max())\n    else:"),
        OPTIMIZE,
        "the reference's Ta a fraction of the cruise time, not of T",
    ),
    m(
        "accel_time_counted_twice",
        "ptpopt/problem/reference.py",
        ("        T_each = need + Ta\n", "        T_each = need + 2 * Ta\n"),
        ("tests/optimize/test_optimize.py",),
        "accel_time in seconds: T = |dq|/v + 2 Ta (no joint then at its limit)",
    ),
    m(
        "csv_columns_order",
        "ptpopt/outputs/writers.py",
        (
            '[f"{k}_{n}" for k in ("q", "v", "a", "tau") for n in names]',
            '[f"{k}_{n}" for n in names for k in ("q", "v", "a", "tau")]',
        ),
        CONSOLE,
        "CSV header per joint while the rows are per quantity",
    ),
    m(
        "recovery_ignored",
        "ptpopt/energy/integrate.py",
        (
            '"drawn": drawn_pos - model.recovery * (drawn_pos - drawn_net),',
            '"drawn": drawn_pos,',
        ),
        ENERGY,
        "the energy model's recovery ignored",
    ),
    m(
        "inductance_voltage_dropped",
        "ptpopt/energy/electrical.py",
        (
            "volt = volt + drv.inductance[:, None] * didt",
            "volt = volt",
        ),
        ENERGY + ("tests/contract/test_mutant_kills_energy.py",),
        "La di/dt dropped from the armature voltage (only the current steps kept)",
    ),
    m(
        "inductive_jumps_dropped",
        "ptpopt/energy/integrate.py",
        (
            "total = total + np.maximum(jumps, 0).sum(axis=1)",
            "total = total",
        ),
        ENERGY,
        "the energy of the current steps at the breakpoints dropped",
    ),
    m(
        "sign_change_root_at_midpoint",
        "ptpopt/energy/quadrature.py",
        (
            "Fr = legval_rows(r, coef @ Q.integ)",
            "Fr = legval_rows(0.5 * (Q.grid[col] + Q.grid[col + 1]), coef @ Q.integ)",
        ),
        ENERGY,
        "a sign change of the power placed at its grid cell's midpoint",
    ),
    m(
        "sign_change_wrong_side",
        "ptpopt/energy/quadrature.py",
        (
            "np.where(a0 >= 0, Fr - F0[row, col], F1[row, col] - Fr)",
            "np.where(a0 >= 0, F1[row, col] - Fr, Fr - F0[row, col])",
        ),
        ENERGY,
        "the positive side of a sign change swapped with the negative one",
    ),
    m(
        "no_subdivision",
        "ptpopt/energy/integrate.py",
        (
            "n = max(1, int(np.ceil(duration * float(np.max(robot.velocity_limit)) / MAX_SWEEP)))",
            "n = 1",
        ),
        ENERGY,
        "long pieces not subdivided (MAX_SWEEP ignored)",
    ),
    m(
        "copper_without_resistance",
        "ptpopt/energy/electrical.py",
        (
            "volt = drv.resistance[:, None] * cur + emf",
            "volt = cur + emf",
        ),
        ENERGY,
        "the copper term Ra i without Ra",
    ),
    m(
        "drive_limit_ignored",
        "ptpopt/problem/constraints.py",
        ("            if not value > limit:", "            if not value > 2 * limit:"),
        LIMITS,
        "drive limits checked at twice their value",
    ),
    # --- issue 15: the bound's exact Hessian and the transcription start -------------
    m(
        "hessian_qq_block_dropped",
        "ptpopt/transcription/dynamics.py",
        ("        Hs[:, :m, :m] = Hqq\n", "        Hs[:, :m, :m] = 0.0 * Hqq\n"),
        ("tests/bound/test_bound.py", "tests/model/test_adjoint.py"),
        "the RNEA's q-q second derivatives left out of IPOPT's Hessian",
    ),
    m(
        "acceptable_counts_as_converged",
        "ptpopt/bound/certificate.py",
        (
            '    success = finest.status == "Solve_Succeeded"',
            '    success = finest.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")',
        ),
        ("tests/bound/test_bound.py",),
        "a bound IPOPT stopped at its 'acceptable' level reported as converged",
    ),
    m(
        "transcription_start_discarded",
        "ptpopt/optimize/piecewise_linear/start.py",
        (
            "    return [W] + ([np.zeros_like(W)] if o.from_reference else []), note",
            "    return starts, note",
        ),
        ("tests/transcription/test_transcription_start.py",),
        "the transcription's start computed but the search started from the double trapezoid",
    ),
    m(
        "clearance_constraint_dropped",
        "ptpopt/optimize/double_trapezoid/clearance.py",
        ("        return dist(z[None])[0] - floor", "        return np.ones(len(dist.t))"),
        ("tests/problem/test_limits.py",),
        "the clearance polish run without its clearance constraint (the scale-back repairs it)",
    ),
    m(
        "knot_clearance_dropped",
        "ptpopt/optimize/piecewise_linear/clearance.py",
        (
            "        return np.asarray(self.checker.min_distance(Q), dtype=float) - self.floor",
            "        return np.ones(len(Q))",
        ),
        ("tests/problem/test_limits.py",),
        "the piecewise-linear law's clearance search without its constraint",
    ),
    m(
        "near_distance_cached",
        "ptpopt/collision/checker.py",
        ("                    req.enable_cached_gjk_guess = False", "                    pass"),
        ("tests/collision/test_collision.py",),
        "the difference quotients' distances with coal's cached guess (history-dependent)",
    ),
    m(
        "fast_search_unchecked",
        "ptpopt/optimize/piecewise_linear/fast.py",
        (
            "        issues, breakdown, dist = run.validator.problems(traj)",
            "        _, breakdown, dist = run.validator.problems(traj)\n        issues = []",
        ),
        ("tests/optimize/test_fast_search.py",),
        "the fast search returns the transcription's motion without the exact checks",
    ),
    m(
        "fast_margin_not_grown",
        "ptpopt/optimize/piecewise_linear/fast.py",
        ("        if margin > MAX_MARGIN:", "        if margin > 0.0:"),
        ("tests/optimize/test_fast_search.py",),
        "the fast search gives up at the first dip below the clearance (no larger margin)",
    ),
    m(
        "fast_drive_limits_kept",
        "ptpopt/optimize/piecewise_linear/fast.py",
        (
            "            scale *= LIMIT_SCALE / drive_ratio(problem.robot, breakdown)",
            "            scale *= 1.0",
        ),
        ("tests/optimize/test_fast_search.py",),
        "the fast search retries a drive-limit excess with the same limits",
    ),
    m(
        "fast_position_room_ignored",
        "ptpopt/transcription/nlp.py",
        ("        room = self.position_room\n", "        room = 0.0\n"),
        ("tests/optimize/test_fast_search.py",),
        "the fast search's room inside the position limits left out (the limits still imposed "
        "at the quadrature points)",
    ),
    # --- trust under abuse: the thirteen that survived an independent planting ---------
    m(
        "shared_bus_steps_clipped_per_motor",
        "ptpopt/energy/integrate.py",
        (
            "drawn_pos = drawn_pos + np.maximum(jumps.sum(axis=2), 0).sum(axis=1)",
            "drawn_pos = drawn_pos + np.maximum(jumps, 0).sum(axis=(1, 2))",
        ),
        ("tests/contract/test_mutant_kills_energy.py",),
        "on a shared bus the current steps' energies clipped per motor, not on the bus sum",
    ),
    m(
        "cli_number_without_exponent",
        "ptpopt/cli/args.py",
        (
            '_NUMBER = re.compile(r"^[+-]?(\\d+\\.?\\d*|\\.\\d+)([eE][+-]?\\d+)?$")',
            '_NUMBER = re.compile(r"^[+-]?(\\d+\\.?\\d*|\\.\\d+)$")',
        ),
        ("tests/contract/test_mutant_kills_io.py",),
        "the CLI's number pattern without its exponent (--start 1e-3,0 refused)",
    ),
    m(
        "drive_defaults_override_joint",
        "ptpopt/model/drives.py",
        (
            "numbers = {**guess[jname], **defaults, **values}",
            "numbers = {**guess[jname], **values, **defaults}",
        ),
        ("tests/contract/test_mutant_kills_model.py",),
        "[defaults] / default_drive override a joint's own drive values",
    ),
    m(
        "friction_not_supplied",
        "ptpopt/energy/electrical.py",
        (
            "    if drv.has_friction:\n        tau = tau + friction_torque(v, drv)",
            "    if False:\n        tau = tau + friction_torque(v, drv)",
        ),
        ("tests/energy/test_friction.py",),
        "the motor current leaves the joint friction out",
    ),
    m(
        "coulomb_step_not_cut_in_search",
        "ptpopt/energy/integrate.py",
        ("    if drv.has_coulomb and not has_l and positive is positive_part:", "    if False:"),
        ("tests/energy/test_friction.py",),
        "the search's batched rule integrates straight across a Coulomb step",
    ),
    m(
        "coulomb_step_not_cut_in_energy",
        "ptpopt/energy/integrate.py",
        (
            'if model.gearbox == "physical" or DriveArrays.of(robot).has_coulomb:',
            'if model.gearbox == "physical":',
        ),
        ("tests/energy/test_friction.py",),
        "the exact energy does not cut the pieces where a speed reverses (Coulomb step)",
    ),
    m(
        "defaults_lose_to_placeholder_reduction",
        "ptpopt/model/drives.py",
        (
            "numbers = {**guess[jname], **defaults, **values}",
            "numbers = {**defaults, **guess[jname], **values}",
        ),
        ("tests/energy/test_friction.py", "tests/contract/test_mutant_kills_model.py"),
        "a URDF's placeholder <mechanicalReduction> beats the user's default drive",
    ),
    m(
        "frictionless_start_dropped",
        "ptpopt/optimize/double_trapezoid/solver.py",
        (
            "    if obj.drives.has_friction:\n        fl = _frictionless_optimum",
            "    if False:\n        fl = _frictionless_optimum",
        ),
        ("tests/energy/test_friction.py",),
        "the friction search without the frictionless optimum among its starts",
    ),
    m(
        "checker_margin_ignored",
        "ptpopt/collision/clearance.py",
        (
            "check = checker.check_trajectory(traj, margin=max(clearance, checker.margin))",
            "check = checker.check_trajectory(traj, margin=clearance)",
        ),
        ("tests/contract/test_mutant_kills_model.py",),
        "a ready CollisionChecker's own larger margin ignored (only min_clearance checked)",
    ),
    m(
        "json_peak_speed_opt_of_reference",
        "ptpopt/optimize/result.py",
        (
            '"peak_speed_opt": dict(zip(self.joint_names, self.optimal.peak_speed().tolist())),',
            '"peak_speed_opt": dict(zip(self.joint_names, self.reference.peak_speed().tolist())),',
        ),
        ("tests/contract/test_mutant_kills_io.py",),
        "the JSON's peak_speed_opt copied from the reference's",
    ),
    m(
        "journal_keeps_crashes",
        "ptpopt/program/journal.py",
        ('REDO = ("crash", "exception")', 'REDO = ("exception",)'),
        ("tests/contract/test_mutant_kills_io.py",),
        'journal records with error = "crash" kept on resume instead of run again',
    ),
    m(
        "write_straight_to_target",
        "ptpopt/outputs/writers.py",
        ("    tmp = temp_path(target)\n    try:", "    tmp = target\n    try:"),
        ("tests/contract/test_mutant_kills_io.py",),
        "outputs written straight to their target: a failed write deletes the old file",
    ),
    m(
        "gripper_rule_anywhere",
        "ptpopt/model/urdf.py",
        (
            "        if name in free or not is_gripper_like(tree, name):\n            break",
            "        if name in free or not is_gripper_like(tree, name):\n            continue",
        ),
        ("tests/contract/test_mutant_kills_model.py",),
        "gripper-like joints locked anywhere along the chain, not only trailing ones",
    ),
    m(
        "wait_at_highest_holding_power",
        "ptpopt/program/run.py",
        ("        j = int(np.argmin(power))", "        j = int(np.argmax(power))"),
        ("tests/contract/test_mutant_kills_model.py",),
        "the cell waits at the waypoint with the highest holding power",
    ),
    m(
        "repeats_keyed_by_their_place",
        "ptpopt/program/worker.py",
        (
            "json.dumps(self._inputs()).encode()",
            "json.dumps([self._inputs(), self.index]).encode()",
        ),
        ("tests/program/test_program.py",),
        "a program's repeated moves are run again (the same move keyed by its index)",
    ),
    m(
        "repeats_keyed_without_duration",
        "ptpopt/program/worker.py",
        (
            '            "duration": repr(self.duration),\n            "options"',
            '            "options"',
        ),
        ("tests/program/test_program.py",),
        "the same move at another T counts as a repeat (its record copied from the other T)",
    ),
    m(
        "journaled_repeats_not_copied",
        "ptpopt/program/run.py",
        ("            rec = known.get(same)\n", "            rec = None\n"),
        ("tests/program/test_program.py",),
        "a resumed run optimises again the repeats of moves already in the journal",
    ),
    m(
        "move_override_not_restored",
        "ptpopt/_threads.py",
        ("        setattr(local, name, prev)\n", "        pass\n"),
        ("tests/test_threads.py", "tests/program/test_program.py"),
        "a program move's threads and compiled-loop choice stay set after it, in that thread",
    ),
    m(
        "tolerance_share_not_over_T",
        "ptpopt/energy/integrate.py",
        (
            "share = tol * (hi - lo) / T if T > 0 else np.zeros_like(lo)",
            "share = tol * (hi - lo) if T > 0 else np.zeros_like(lo)",
        ),
        ("tests/contract/test_mutant_kills_energy.py",),
        "each piece's share of the energy tolerance not divided by T (T times too loose)",
    ),
    m(
        "min_cycle_time_without_dwells",
        "ptpopt/program/run.py",
        (
            "least = fixed + float(prog.dwell.sum()) + float(prog.min_duration[free].sum())",
            "least = fixed + float(prog.min_duration[free].sum())",
        ),
        ("tests/contract/test_mutant_kills_model.py",),
        "the program's minimum cycle time computed without the dwells",
    ),
    m(
        "speed_bound_without_breakpoints",
        "ptpopt/collision/trajectory.py",
        ("            np.maximum.at(w, k, vb)\n", "            pass\n"),
        ("tests/contract/test_mutant_kills_model.py",),
        "the clearance certificate's speed bound ignores the laws' breakpoint speeds",
    ),
    m(
        "trajectory_lobes_summed_in_another_order",
        "ptpopt/laws/motion_law.py",
        (
            "q[..., added] = q[..., added] + (d[..., first] + d[..., second])",
            "q[..., added] = (q[..., added] + d[..., first]) + d[..., second]",
        ),
        ("tests/laws/test_motion_laws.py",),
        "a trajectory's one-call positions summed in another order than its laws' (other bits)",
    ),
    m(
        "lobe_end_acceleration",
        "ptpopt/laws/lobe.py",
        ("((rest > 0) & (rest <= r)) * slope", "((rest >= 0) & (rest <= r)) * slope"),
        ("tests/contract/test_mutant_kills_model.py",),
        "a lobe's acceleration at its exact end that of the braking, not of the rest after it",
    ),
    # --- trust under abuse: the fixes' own mutants ------------------------------------
    m(
        "symlink_replaced",
        "ptpopt/outputs/writers.py",
        (
            "    return Path(os.path.realpath(p)) if p.is_symlink() else p",
            "    return p",
        ),
        ("tests/outputs/test_outputs_abuse.py",),
        "an output to a symlink replaces the link, not the file it points to",
    ),
    m(
        "journal_checksum_ignored",
        "ptpopt/program/journal.py",
        ('                if rec.get("checksum") != checksum(rec):', "                if False:"),
        ("tests/outputs/test_outputs_abuse.py",),
        "an edited journal record trusted on resume (its checksum not checked)",
    ),
    m(
        "journal_failed_write_kept",
        "ptpopt/program/journal.py",
        ("            self._undo(start)\n", "            pass\n"),
        ("tests/outputs/test_outputs_abuse.py",),
        "a journal write that fails leaves its partial line (or an empty new journal)",
    ),
    m(
        "sigint_swallowed",
        "ptpopt/_interrupt.py",
        (
            "    if hit:\n        raise KeyboardInterrupt",
            "    if False:\n        raise KeyboardInterrupt",
        ),
        ("tests/test_interrupt.py",),
        "a Ctrl-C that CasADi swallows inside IPOPT lost (the run goes on)",
    ),
    m(
        "time_budget_never_checked",
        "ptpopt/optimize/budget.py",
        ("        raise OutOfTime\n", "        pass\n"),
        ("tests/optimize/test_time_limit.py",),
        "the search's time budget never checked (max_time ignored)",
    ),
    m(
        "ipopt_without_wall_time",
        "ptpopt/transcription/nlp.py",
        (
            '            opts["ipopt.max_wall_time"] = max(left, 1e-3)\n',
            "            pass\n",
        ),
        ("tests/optimize/test_time_limit.py",),
        "an IPOPT solve not told the time left: the budget overrun by a whole solve",
    ),
    m(
        "inline_moves_batched",
        "ptpopt/program/engine.py",
        (
            "    if isinstance(executor, InlineExecutor):\n        for i in idx:",
            "    if False:\n        for i in idx:",
        ),
        ("tests/test_interrupt.py",),
        "in this process every move runs before any is journaled (a Ctrl-C loses them)",
    ),
    m(
        "compiled_friction_work_per_torque_dropped",
        "ptpopt/energy/fused.py",
        ("sf += v * drive[3, j] * tf * c * w[n]", "sf += v * drive[3, j] * tf * w[n]"),
        ("tests/energy/test_fused.py",),
        "the compiled integrand's friction loss without the current per torque",
    ),
    m(
        "compiled_weights_root_side_swapped",
        "ptpopt/energy/fused.py",
        (
            "                        if p0:\n                            weights[r, n] += Lr",
            "                        if not p0:\n                            weights[r, n] += Lr",
        ),
        ("tests/energy/test_fused.py",),
        "the compiled exact gradient's weights take the negative side of each root",
    ),
    m(
        "compiled_value_torque_limit_read_as_voltage",
        "ptpopt/energy/fused.py",
        (
            "                col = 0 if f < 2 else 1  # the torque's peak is the current's",
            "                col = 0 if f == 1 else 1  # the torque's peak is the current's",
        ),
        ("tests/energy/test_fused.py",),
        "the search's compiled value holds the motor torque's peak from the voltage's",
    ),
    m(
        "compiled_value_net_without_electromechanical",
        "ptpopt/energy/fused.py",
        ("            dn += (c + e) + 0.0", "            dn += c + 0.0"),
        ("tests/energy/test_fused.py",),
        "the search's compiled value leaves the electromechanical part out of the net energy",
    ),
    m(
        "shared_friction_without_comparing_speeds",
        "ptpopt/energy/fused.py",
        (
            "                            if rp >= lo and vel[rp, n, j] == v:",
            "                            if rp >= lo:",
        ),
        ("tests/energy/test_fused.py",),
        "the integrand takes the candidate before's friction without comparing the speeds",
    ),
    m(
        "search_rereads_the_environment",
        "ptpopt/optimize/__init__.py",
        ("    with single_threaded_blas(), _jit.held():", "    with single_threaded_blas():"),
        ("tests/energy/test_fused.py",),
        "optimize() leaves the compiled loops' setting to the environment of each question",
    ),
    m(
        "box_bounds_reused_by_u",
        "ptpopt/problem/speed_bounds.py",
        (
            "if i > 0 and bits[i, c, 0] == bits[i - 1, c, 0]:",
            "if i > 0 and bits[i, c, 1] == bits[i - 1, c, 1]:",
        ),
        ("tests/energy/test_fused.py",),
        "the search's compiled bounds take the row before's where u, not a, is the same",
    ),
    m(
        "box_bounds_without_position_part",
        "ptpopt/problem/speed_bounds.py",
        ("                if need:\n", "                if need and False:\n"),
        ("tests/energy/test_fused.py",),
        "the search's compiled bounds leave out the position limits",
    ),
    m(
        "box_bounds_zero_tie_to_the_first",
        "ptpopt/problem/speed_bounds.py",
        (
            "lb, ub = _np_minimum(lb, 0.0), _np_maximum(ub, 0.0)",
            "lb, ub = _minimum(lb, 0.0), _maximum(ub, 0.0)",
        ),
        ("tests/energy/test_fused.py",),
        "the search's compiled bounds hold their ends to 0 with another sign of zero than numpy",
    ),
    m(
        "compiled_sign_bound_loose",
        "ptpopt/energy/fused.py",
        ("if coef[0] - rest > margin * rest:", "if coef[0] - 0.5 * rest > margin * rest:"),
        ("tests/energy/test_fused.py",),
        "the compiled positive part trusts a sign bound that does not hold",
    ),
    m(
        "compiled_states_second_lobe_height",
        "ptpopt/optimize/double_trapezoid/states.py",
        (
            "st, ln, ht = al, T - al, -h1[k, f] * al / (T - al)",
            "st, ln, ht = al, T - al, -h1[k, f]",
        ),
        ("tests/energy/test_fused.py",),
        "the compiled states give the second lobe the first one's height",
    ),
    m(
        "compiled_speed_bound_reference_dropped",
        "ptpopt/problem/speed_bounds.py",
        ("cc = vpk * lobe_at(t, 0.0, T, ref_ratio, 1.0)[1]", "cc = 0.0"),
        ("tests/energy/test_fused.py",),
        "the compiled speed interval of h1 forgets the reference's own speed",
    ),
    m(
        "compiled_position_range_zero_crossings",
        "ptpopt/optimize/double_trapezoid/limit_rows.py",
        ("frac = vp / (vp - v) if vp * v < 0 else 0.0", "frac = 0.0"),
        ("tests/energy/test_fused.py",),
        "the compiled SQP rows miss the position extremes between breakpoints",
    ),
    m(
        "interrupt_in_compiled_code_lost",
        "ptpopt/_jit.py",
        ("            raise KeyboardInterrupt from None\n", "            pass\n"),
        ("tests/energy/test_fused.py",),
        "a Ctrl-C inside compiled code becomes a SystemError (a program records a failed move)",
    ),
    m(
        "compile_noted_at_every_compile",
        "ptpopt/_jit.py",
        ("    if _COMPILE_NOTED or not module", "    if not module"),
        ("tests/energy/test_fused.py",),
        "the first run's compile note repeated for every loop numba compiles",
    ),
    m(
        "compile_note_on_a_pipe",
        "ptpopt/cli/optimize.py",
        ("_jit.COMPILE_NOTE or is_terminal(handler.stream)", "_jit.COMPILE_NOTE or True"),
        ("tests/program/test_progress.py",),
        "the compile note written into piped stderr, which scripts and tests read",
    ),
    m(
        "buffer_callback_sparse_input_unscattered",
        "ptpopt/transcription/dynamics.py",
        ("    dense[where] = nz\n", "    dense[: len(nz)] = nz\n"),
        ("tests/transcription/test_callbacks.py",),
        "a sparse input of IPOPT's callbacks read from CasADi's buffer into the wrong places",
    ),
    m(
        "buffer_callback_column_major_matrix",
        "ptpopt/transcription/dynamics.py",
        ("    if sp.is_dense() and cols == 1:\n", "    if sp.is_dense():\n"),
        ("tests/transcription/test_callbacks.py",),
        "a dense matrix input of IPOPT's callbacks taken in CasADi's column-major order",
    ),
    m(
        "kink_rounds_never_run",
        "ptpopt/optimize/double_trapezoid/search.py",
        (
            "    for _ in range(kink_rounds if better is not None else 0):",
            "    for _ in range(0):",
        ),
        ("tests/optimize/test_active_set.py",),
        "a polish still creeping along a kink after its block-Newton run stops there (status 2)",
    ),
    m(
        "pattern_step_leaves_the_box",
        "ptpopt/optimize/double_trapezoid/search.py",
        (
            "    P = better[None] + steps * (better - x)[None]\n"
            "    P[..., 0] = np.clip(P[..., 0], *ALPHA_RANGE)\n",
            "    P = better[None] + steps * (better - x)[None]\n",
        ),
        ("tests/optimize/test_active_set.py",),
        "a pattern step along a kink leaves the box of the split times",
    ),
    m(
        "exact_gradient_pullback_without_the_pieces_lengths",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        ("g_alpha[f] += share[p] * dhalf[p, f]", "g_alpha[f] += 0.0 * share[p] * dhalf[p, f]"),
        ("tests/optimize/test_gradient.py",),
        "the compiled exact gradient forgets that the pieces' lengths move with alpha",
    ),
    m(
        "exact_gradient_piece_slopes_unsorted",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        ('order = np.argsort(row, kind="mergesort")', "order = np.arange(E)"),
        ("tests/optimize/test_gradient.py",),
        "the compiled exact gradient's edge slopes are not sorted as the edges are",
    ),
    m(
        "exact_gradient_compiled_second_lobe_start_sign",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        (
            "q_a = hh * (d1 / al - v1 * s1) - h2 * v2 - h2",
            "q_a = hh * (d1 / al - v1 * s1) + h2 * v2 - h2",
        ),
        ("tests/optimize/test_gradient.py",),
        "the compiled exact gradient's second lobe shifts with alpha the wrong way in position",
    ),
    m(
        "exact_gradient_shared_nodes_under_an_active_penalty",
        "ptpopt/optimize/double_trapezoid/search.py",
        ("                if value > drawn[0]:\n", "                if value > 1e300:\n"),
        ("tests/optimize/test_gradient.py",),
        "the shared-nodes value hands the polish a gradient that ignores an active penalty",
    ),
    m(
        "compiled_positive_part_last_run_dropped",
        "ptpopt/energy/fused.py",
        ("    if fg[G - 1] >= 0:\n        total +=", "    if fg[G - 1] > 1e300:\n        total +="),
        ("tests/energy/test_fused.py",),
        "the compiled positive part forgets the run of positive power that ends its piece",
    ),
    m(
        "compiled_line_root_wrong_side",
        "ptpopt/energy/fused.py",
        ("        if c1 > 0:  # int_r^1", "        if c1 < 0:  # int_r^1"),
        ("tests/energy/test_fused.py",),
        "the compiled positive part of a line integrates the negative side",
    ),
    m(
        "blas_not_held_to_one_thread",
        "ptpopt/_threads.py",
        (
            "            if n != 1:\n                put(1)",
            "            if n != 1:\n                put(n)",
        ),
        ("tests/test_threads.py",),
        "OpenBLAS keeps its team in the search (slower, and results depend on the core count)",
    ),
    m(
        "rnea_threads_keep_the_slower",
        "ptpopt/_threads.py",
        (
            "best, other = (1, team) if one <= many else (team, 1)",
            "best, other = (team, 1) if one <= many else (1, team)",
        ),
        ("tests/test_threads.py",),
        "the RNEA runs on whichever of one thread and the team was measured slower",
    ),
    m(
        "blas_restored_by_a_nested_block",
        "ptpopt/_threads.py",
        (
            "            _DEPTH[0] -= 1\n            if _DEPTH[0] == 0:\n",
            "            _DEPTH[0] -= 1\n            if _DEPTH[0] >= 0:\n",
        ),
        ("tests/test_threads.py",),
        "a nested block's end gives OpenBLAS its team back while the outer search still runs",
    ),
    # --- the search's compiled torques and the split over threads ----------------
    m(
        "split_skips_the_helpers_range",
        "ptpopt/_threads.py",
        (
            "cuts[k + 1]) for k in range(1, threads)]",
            "cuts[k + 1]) for k in range(1, threads - 1)]",
        ),
        ("tests/model/test_adjoint.py", "tests/test_threads.py"),
        "a split over two threads never hands the second range to its helper",
    ),
    m(
        "compiled_torques_take_speeds_for_accelerations",
        "ptpopt/model/robot.py",
        (
            "            rnea_rows(A, q, v, a, out, lo, hi)",
            "            rnea_rows(A, q, v, v, out, lo, hi)",
        ),
        ("tests/model/test_adjoint.py",),
        "Robot.torques passes the speeds where the accelerations go",
    ),
    m(
        "search_torques_without_inertia",
        "ptpopt/energy/integrate.py",
        (
            "v.reshape(S, nj), a.reshape(S, nj))",
            "v.reshape(S, nj), 0.0 * a.reshape(S, nj))",
        ),
        ("tests/energy/test_fused.py",),
        "the search's candidates get their torques without the accelerations",
    ),
    m(
        "fused_rows_range_loses_its_last_row",
        "ptpopt/energy/fused.py",
        ("    for r in range(lo, hi):", "    for r in range(lo, hi - 1):"),
        ("tests/energy/test_fused.py",),
        "the compiled integrand leaves the last row of each range unintegrated",
    ),
    # --- h1's interval within the position limits, compiled ---------------------------
    m(
        "compiled_position_tangent_step_reversed",
        "ptpopt/problem/speed_bounds.py",
        ("        newton = b - Fb / gb", "        newton = b + Fb / gb"),
        ("tests/energy/test_fused.py",),
        "the compiled position root find steps along the tangent the wrong way",
    ),
    m(
        "compiled_position_without_the_margin",
        "ptpopt/problem/reference.py",
        (
            "            cache[ks] = (starts, disp, vpk, vlim, lo, hi, *_position_limits(lo, hi))",
            "            cache[ks] = (starts, disp, vpk, vlim, lo, hi, lo, hi)",
        ),
        ("tests/problem/test_position_bounds.py", "tests/energy/test_fused.py"),
        "h1's interval keeps to the position limits themselves, not the margin inside",
    ),
    m(
        "compiled_position_limits_ignored",
        "ptpopt/problem/reference.py",
        (
            "            if np.any(need):\n                lb, ub = position_interval(",
            "            if False:\n                lb, ub = position_interval(",
        ),
        ("tests/problem/test_position_bounds.py", "tests/energy/test_fused.py"),
        "with numba, h1's interval ignores the position limits",
    ),
    # --- the objective's fixed cost per call (stop 38) ------------------------------
    m(
        "inner_breakpoints_ratio_on_the_wrong_lobe",
        "ptpopt/laws/double_trapezoid.py",
        ("    out[..., 3] = alpha + ratio * rest", "    out[..., 3] = alpha + ratio * alpha"),
        ("tests/energy/test_fused.py", "tests/optimize/test_optimize.py"),
        "the search's pieces cut where the second lobe's ramp does not end",
    ),
    m(
        "integrand_constants_of_other_drives",
        "ptpopt/energy/fused.py",
        (
            "    hit = _CONSTANTS.get(key)\n"
            "    if hit is not None and hit[0] is drv and hit[1] is Q:",
            "    hit = next(iter(_CONSTANTS.values()), None)\n    if hit is not None:",
        ),
        ("tests/energy/test_fused.py",),
        "the compiled integrand keeps the first drives' constants for every drive",
    ),
    m(
        "sums_over_pieces_skip_the_first",
        "ptpopt/energy/fused.py",
        (
            "                for p in range(P):\n                    s += x[k, p, j]",
            "                for p in range(1, P):\n                    s += x[k, p, j]",
        ),
        ("tests/energy/test_fused.py",),
        "the compiled sums over the pieces leave the first piece out",
    ),
    m(
        "joint_constants_of_the_first_joints",
        "ptpopt/problem/reference.py",
        (
            "        return cache[ks]  # type: ignore[no-any-return]",
            "        return next(iter(cache.values()))  # type: ignore[no-any-return]",
        ),
        ("tests/problem/test_position_bounds.py",),
        "h1_bounds reads the limits of the first joints it was asked for, whichever are asked",
    ),
    # --- the objective's pieces and states in one compiled call (stop 39) ----------
    m(
        "candidate_nodes_without_the_sort",
        "ptpopt/optimize/double_trapezoid/states.py",
        ("        srt = np.sort(row)", "        srt = row"),
        ("tests/energy/test_fused.py", "tests/optimize/test_optimize.py"),
        "the fused front leaves each candidate's breakpoints unsorted (negative pieces)",
    ),
    m(
        "candidate_nodes_first_lobe_ramp_of_the_second",
        "ptpopt/laws/double_trapezoid.py",
        ("    out[2] = alpha - ratio * alpha", "    out[2] = alpha - ratio * rest"),
        ("tests/energy/test_fused.py", "tests/optimize/test_optimize.py"),
        "the fused front cuts the first lobe's braking ramp where the second lobe's ends",
    ),
    m(
        "candidate_nodes_from_the_piece_start",
        "ptpopt/optimize/double_trapezoid/states.py",
        ("                t[k, p, n] = c + h * x[n]", "                t[k, p, n] = a0 + h * x[n]"),
        ("tests/energy/test_fused.py", "tests/optimize/test_optimize.py"),
        "the fused front's nodes start at each piece's start, not around its middle",
    ),
    m(
        "inductance_forgotten_by_the_fused_objective",
        "ptpopt/optimize/double_trapezoid/search.py",
        (
            "        if not self.drives.has_inductance and _jit.enabled(p.robot.n_joints):",
            "        if _jit.enabled(p.robot.n_joints):",
        ),
        ("tests/energy/test_fused.py",),
        "the objective takes the node-state path with drives whose current has jumps",
    ),
    # --- the pair distances read through kept proxies ---------------------------------
    m(
        "sample_distances_read_from_the_other_scratch_data",
        "ptpopt/collision/trajectory.py",
        (
            "        results = self._results(gdata)",
            "        results = self._results(self._near_data())",
        ),
        ("tests/collision/test_collision_bound.py", "tests/collision/test_collision.py"),
        "check_trajectory queries one scratch data and reads the pair distances of the other",
    ),
    # --- the scale-back's early stop ---------------------------------------------------
    m(
        "scale_back_stops_without_the_slope",
        "ptpopt/problem/constraints.py",
        (
            "if held and kept[1].total - slope * (bad - good) > beat:",
            "if held and kept[1].total > beat:",
        ),
        ("tests/problem/test_scale_back.py",),
        "a scale-back stops as soon as its kept motion is above the beat, bracket or not",
    ),
    # --- the compiled RNEA over blocks of samples, the position ranges -------------
    m(
        "blocked_rnea_child_moment_regrouped",
        "ptpopt/model/adjoint.py",
        (
            "        C[3 * B + b] = y0 + ry * x2 - rz * x1",
            "        C[3 * B + b] = y0 + (ry * x2 - rz * x1)",
        ),
        ("tests/model/test_adjoint.py",),
        "the blocked RNEA sums a child's moment in another order: right to 1e-16, not to the bit",
    ),
    m(
        "blocked_rnea_last_block_short_by_one",
        "ptpopt/model/adjoint.py",
        ("        m = min(BLOCK, hi - s0)", "        m = min(BLOCK, hi - s0 - 1)"),
        ("tests/model/test_adjoint.py",),
        "the blocked RNEA leaves the last sample of a range that ends inside a block unwritten",
    ),
    m(
        "blocked_integrand_copper_regrouped",
        "ptpopt/energy/fused.py",
        (
            "                        SC[b] += i * i * wn",
            "                        SC[b] += i * (i * wn)",
        ),
        ("tests/energy/test_fused.py",),
        "the blocked integrand sums the copper loss in another order: right to 1e-16, not the bits",
    ),
    m(
        "blocked_integrand_peaks_without_the_piece_ends",
        "ptpopt/energy/fused.py",
        ("    for g in (0, G1):\n", "    for g in (0,):\n"),
        ("tests/energy/test_fused.py",),
        "the blocked integrand's peaks leave out the interpolant at the piece's end",
    ),
    m(
        "position_ranges_read_the_first_joints_zeros",
        "ptpopt/problem/reference.py",
        ("                start = stop\n", "                start = start\n"),
        ("tests/problem/test_position_bounds.py",),
        "every joint's position range reads the first joint's velocity zeros",
    ),
    # --- the RNEA's vector-Jacobian product and its consumers ---------------------
    m(
        "vjp_armature_dropped_from_its_gradient",
        "ptpopt/model/adjoint.py",
        ("        ga[s, i] = armature[i] * li", "        ga[s, i] = 0.0 * li"),
        ("tests/model/test_adjoint.py",),
        "the compiled VJP leaves the armature out of d(lam.tau)/dqddot",
    ),
    m(
        "vjp_parent_moment_arm_sign",
        "ptpopt/model/adjoint.py",
        (
            "            nn[p, 0] += y[0] + ry * x[2] - rz * x[1]",
            "            nn[p, 0] += y[0] - ry * x[2] + rz * x[1]",
        ),
        ("tests/model/test_adjoint.py",),
        "the compiled RNEA adds a child's force moment to its parent with the wrong sign (x)",
    ),
    m(
        "vjp_angular_adjoint_lost_on_the_way_up",
        "ptpopt/model/adjoint.py",
        (
            "            omb[p, 0] += x[0] + t1 * u[2] - t2 * u[1] + ry * s2 - rz * s1",
            "            omb[p, 0] += t1 * u[2] - t2 * u[1] + ry * s2 - rz * s1",
        ),
        ("tests/model/test_adjoint.py",),
        "the reverse sweep drops R wb from the parent's angular-velocity adjoint (x only)",
    ),
    m(
        "transcription_hessian_qdot_block_not_symmetrised",
        "ptpopt/transcription/dynamics.py",
        (
            "        Hvv = gv[m + 1 :] - gv[0]  # (i, P, k): d g_v_k / d v_i, exact",
            "        Hvv = 2.0 * (gv[m + 1 :] - gv[0])  # (i, P, k)",
        ),
        ("tests/model/test_adjoint.py",),
        "the transcription's qdot-qdot Hessian block twice its value",
    ),
    m(
        "transcription_hessian_step_too_large",
        "ptpopt/transcription/dynamics.py",
        ("        h = VJP_STEP", "        h = 1e-2"),
        ("tests/model/test_adjoint.py",),
        "the exact gradient differenced in q with a step of 1e-2 (the Hessian off by ~1e-2)",
    ),
    m(
        "knot_gradient_without_the_direct_speed_term",
        "ptpopt/optimize/piecewise_linear/objective.py",
        (
            "            G = (gq.reshape(shape), gv.reshape(shape) + d_vel, ga.reshape(shape))",
            "            G = (gq.reshape(shape), gv.reshape(shape), ga.reshape(shape))",
        ),
        ("tests/energy/test_energy_gradient.py",),
        "the piecewise-linear gradient misses dE/dqdot (the back-EMF and friction terms)",
    ),
    m(
        "exact_gradient_nodes_do_not_move",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        (
            '    g_alpha = np.einsum("pm,pmf->f", (gq * v + gv * a).sum(axis=-1), dt)',
            "    g_alpha = np.zeros(nf)",
        ),
        GRAD_TESTS,
        "the exact gradient forgets that the nodes move with alpha",
    ),
    m(
        "exact_gradient_pieces_do_not_grow",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        (
            "    g_alpha += share @ dhalf",
            "    g_alpha += 0.0",
        ),
        GRAD_TESTS,
        "the exact gradient forgets the pieces' lengths move with alpha",
    ),
    m(
        "exact_gradient_second_lobe_start_sign",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        (
            "    q_a = q_a - h2 * v2 - h2 * (d2 / rest - v2 * s2) + dh2 * d2",
            "    q_a = q_a + h2 * v2 - h2 * (d2 / rest - v2 * s2) + dh2 * d2",
        ),
        GRAD_TESTS,
        "the second lobe's shift with alpha enters the position with the wrong sign",
    ),
    m(
        "exact_gradient_across_a_coulomb_step",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        (
            "    return bool(np.any(inside & (coulomb > 0)))",
            "    return False",
        ),
        GRAD_TESTS,
        "the exact gradient is used across a Coulomb step inside a piece (the energy cuts there)",
    ),
    m(
        "exact_gradient_on_a_wall",
        "ptpopt/optimize/double_trapezoid/gradient.py",
        (
            "    if np.any((half[0] <= WALL * T) & np.any(dhalf != 0.0, axis=1)):",
            "    if False:",
        ),
        GRAD_TESTS,
        "the exact gradient is used on a wall of the order cell (one side's, maybe not the cell's)",
    ),
    m(
        "exact_gradient_under_an_active_penalty",
        "ptpopt/optimize/double_trapezoid/search.py",
        ('        if value > res["drawn"][0]:', '        if value > 2 * res["drawn"][0] + 1e300:'),
        GRAD_TESTS,
        "the exact gradient of the drawn energy is used while the drive-limit penalty is active",
    ),
    m(
        "box_gradient_bounds_slope_ignored",
        "ptpopt/optimize/double_trapezoid/search.py",
        (
            "    slope = np.where(up, ub2[0] - ub[0], -(lb2[0] - lb[0])) / (a_step * T)",
            "    slope = 0.0 * u",
        ),
        GRAD_TESTS,
        "the valley's box gradient ignores that the bounds of h1 move with alpha",
    ),
    m(
        "second_start_not_polished",
        "ptpopt/optimize/double_trapezoid/search.py",
        (
            "    for group in (head, rest) if len(rest) else (head,):",
            "    for group in (head,):",
        ),
        ("tests/optimize/test_active_set.py",),
        "polish_starts >= 2 with several free joints polishes the grid's best minimum only",
    ),
)


@dataclass
class Outcome:
    """What one mutant's run found: ``kind`` is caught, survived or error."""

    name: str
    kind: str
    detail: str
    seconds: float

    def line(self) -> str:
        if self.kind == "caught":
            return f"{self.name} caught {self.detail}"
        if self.kind == "survived":
            return f"{self.name} survived"
        return f"{self.name} error: {self.detail}"


def copy_tree(dest: Path) -> Path:
    """A copy of the repository at ``dest/repo`` (no .git, no caches)."""
    target = dest / "repo"
    shutil.copytree(ROOT, target, ignore=IGNORE, symlinks=True)
    return target


def apply(mutant: Mutant, repo: Path) -> None:
    """Apply ``mutant``'s edits in ``repo``; ``ValueError`` if an ``old`` is not there once."""
    path = repo / mutant.path
    if not path.is_file():
        raise ValueError(f"{mutant.path} does not exist")
    text = path.read_text()
    for old, new in mutant.edits:
        n = text.count(old)
        if n != 1:
            first = old.strip().splitlines()[0] if old.strip() else repr(old)
            raise ValueError(f"{mutant.path}: {first!r} found {n} times, not once")
        text = text.replace(old, new)
    path.write_text(text)


FAILED = re.compile(r"^(?:FAILED|ERROR) (.+?)(?: - .*)?$", re.MULTILINE)
"""pytest's short summary line ``FAILED <node id> - <message>`` (ids may hold spaces)."""


def run_tests(repo: Path, tests: tuple[str, ...]) -> subprocess.CompletedProcess:
    """``pytest -q -x`` on ``tests`` in ``repo`` with ``PYTHONPATH=repo`` and ``CI=1``."""
    env = dict(os.environ, PYTHONPATH=str(repo), CI="1", PYTHONDONTWRITEBYTECODE="1")
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", *tests]
    return subprocess.run(cmd, cwd=repo, env=env, capture_output=True, text=True, timeout=TIMEOUT)


def first_failure(out: str) -> str:
    """The first failing test id in pytest's short summary (or its last line)."""
    hit = FAILED.search(out)
    if hit:
        return hit.group(1)
    lines = [x for x in out.strip().splitlines() if x.strip()]
    return f"(no test id; pytest said: {lines[-1] if lines else 'nothing'})"


def run_mutant(mutant: Mutant) -> Outcome:
    """Apply ``mutant`` in a fresh copy, run its tests, classify the result."""
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix=f"mutant-{mutant.name}-") as tmp:
        repo = copy_tree(Path(tmp))
        try:
            apply(mutant, repo)
        except ValueError as err:
            return Outcome(mutant.name, "error", str(err), time.perf_counter() - t0)
        missing = [t for t in mutant.tests if not (repo / t).is_file()]
        if missing:
            return Outcome(
                mutant.name, "error", f"no test file {', '.join(missing)}",
                time.perf_counter() - t0,
            )  # fmt: skip
        try:
            proc = run_tests(repo, mutant.tests)
        except subprocess.TimeoutExpired:
            return Outcome(
                mutant.name, "error", f"tests ran over {TIMEOUT:g} s", time.perf_counter() - t0
            )
    dt = time.perf_counter() - t0
    out = proc.stdout + proc.stderr
    if proc.returncode == 0:
        return Outcome(mutant.name, "survived", "", dt)
    if proc.returncode == 1:  # tests failed: the mutant is caught
        return Outcome(mutant.name, "caught", first_failure(out), dt)
    # 2 interrupted (a collection error under -x counts: the suite broke), 3+ internal
    if proc.returncode == 2 and FAILED.search(out):
        return Outcome(mutant.name, "caught", first_failure(out), dt)
    tail = " | ".join(out.strip().splitlines()[-3:])
    return Outcome(mutant.name, "error", f"pytest exit {proc.returncode}: {tail}", dt)


def baseline(tests: list[str]) -> subprocess.CompletedProcess:
    """The selected mutants' test files on an unmutated copy."""
    with tempfile.TemporaryDirectory(prefix="mutant-baseline-") as tmp:
        return run_tests(copy_tree(Path(tmp)), tuple(tests))


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--list", action="store_true", help="print the mutants' names and exit")
    p.add_argument(
        "--check",
        action="store_true",
        help="only check that every edit applies (each old text found once) and exit",
    )
    p.add_argument("--only", nargs="+", metavar="NAME", help="run only these mutants")
    p.add_argument("--jobs", type=int, default=1, help="mutants run in parallel (default 1)")
    p.add_argument("--no-baseline", action="store_true", help="skip the run on the unmutated copy")
    return p.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    names = [x.name for x in MUTANTS]
    assert len(set(names)) == len(names), "mutant names must be unique"
    if args.list:
        width = max(map(len, names))
        for x in MUTANTS:
            print(f"{x.name:<{width}}  {x.what}")
        return 0
    if args.check:
        bad = 0
        for x in MUTANTS:
            text = (ROOT / x.path).read_text() if (ROOT / x.path).is_file() else ""
            counts = [text.count(old) for old, _ in x.edits]
            missing = [t for t in x.tests if not (ROOT / t).is_file()]
            if any(c != 1 for c in counts) or missing:
                bad += 1
                print(f"{x.name} error: old text counts {counts} in {x.path}; missing {missing}")
        print(f"{len(MUTANTS) - bad} of {len(MUTANTS)} mutants apply")
        return 0 if bad == 0 else 1
    if args.jobs < 1:
        print("mutants: --jobs must be >= 1", file=sys.stderr)
        return 2
    chosen = list(MUTANTS)
    if args.only:
        unknown = [n for n in args.only if n not in names]
        if unknown:
            print(f"mutants: unknown mutant(s) {', '.join(unknown)} (see --list)", file=sys.stderr)
            return 2
        chosen = [x for x in MUTANTS if x.name in args.only]
    t0 = time.perf_counter()
    if not args.no_baseline:
        tests = sorted({t for x in chosen for t in x.tests if (ROOT / t).is_file()})
        proc = baseline(tests)
        if proc.returncode != 0:
            print(f"baseline failed (pytest exit {proc.returncode}) on the unmutated copy:")
            print(first_failure(proc.stdout + proc.stderr))
            return 2
        print(f"baseline passed: {len(tests)} test files in {time.perf_counter() - t0:.0f} s")
    results: list[Outcome] = []
    with ThreadPoolExecutor(max_workers=args.jobs) as pool:
        for res in pool.map(run_mutant, chosen):
            results.append(res)
            print(f"{res.line()}  [{res.seconds:.0f} s]", flush=True)
    counts = {k: sum(r.kind == k for r in results) for k in ("caught", "survived", "error")}
    print(
        f"{counts['caught']} caught, {counts['survived']} survived, {counts['error']} errors "
        f"of {len(results)} mutants in {time.perf_counter() - t0:.0f} s"
    )
    return 0 if counts["caught"] == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
