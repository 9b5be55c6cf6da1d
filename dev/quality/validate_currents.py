"""Predict a log's motor currents with a drive file; RMS error per joint.

For each joint: the RMS of measured minus predicted current [A], the model
being ``i = (tau + b qdot + c sgn(qdot)) / (eta kr kt)`` with the drive
file's constants and ``tau`` from the URDF by RNEA (``qdot`` low-passed
zero-phase, ``qddot`` from its differences: the same processing as
``ptpopt identify``); where the log has the controller's own target
current (``target_current_<k>`` in a UR RTDE log, ``i_target_<joint>`` in a
generic one), also the RMS of measured minus target current, the
controller's own current model, for comparison. Both over every sample
(``all``) and over the samples where the joint moves (``|qdot| >=
--min-speed``, ``moving``); below that speed the friction terms count the
joint as at rest (no friction), as ``ptpopt identify`` leaves those
samples out of its fit.

With ``--work``: the positive joint work of each joint, ``∫ max(tau qdot,
0) dt`` [J], from the measured current (``tau = eta kr kt i``, friction
included, as the paper's drive model converts current to joint torque)
and from the rigid-body torque alone.

Run: ``python dev/quality/validate_currents.py ROBOT LOG [LOG...] --drives FILE.toml [--work]``
(ROBOT a bundled name or a URDF; the logs are the formats of ``ptpopt identify``).
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from ptpopt.energy.identify import (
    CUTOFF_HZ,
    MIN_SPEED,
    as_logs,
    at_rest_zero,
    drive_current,
    joint_states,
)
from ptpopt.exceptions import PtpoptError
from ptpopt.model.loader import load_robot


def rms(x: np.ndarray) -> float:
    """Root mean square of ``x`` (NaN when empty)."""
    return float(np.sqrt(np.mean(x**2))) if x.size else float("nan")


def positive_work(tau: np.ndarray, v: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``∫ max(tau v, 0) dt`` per joint (trapezoidal), [J]."""
    p = np.maximum(tau * v, 0.0)
    return np.sum(0.5 * (p[1:] + p[:-1]) * np.diff(t)[:, None], axis=0)


def main(argv: list[str] | None = None) -> int:
    """Print the table; 0, or 2 with a one-line error on bad input."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("robot", help="bundled robot name or URDF path")
    ap.add_argument("logs", nargs="+", metavar="LOG")
    ap.add_argument(
        "--drives", metavar="FILE.toml", help="drive sidecar (e.g. from ptpopt identify)"
    )
    ap.add_argument("--cutoff", type=float, default=CUTOFF_HZ, help="qdot low-pass [Hz]")
    ap.add_argument("--min-speed", type=float, default=MIN_SPEED, help="'moving' threshold [rad/s]")
    ap.add_argument("--work", action="store_true", help="also print the positive joint work")
    args = ap.parse_args(argv)
    try:
        robot = load_robot(args.robot, drives=args.drives)
        logs = as_logs(robot, args.logs)
        states = [joint_states(robot, lg, args.cutoff) for lg in logs]
    except (PtpoptError, OSError) as err:
        print(f"validate_currents: error: {err}", file=sys.stderr)
        return 2
    cur = np.concatenate([lg.current for lg in logs])
    pred = np.concatenate(
        [drive_current(robot, s.tau, at_rest_zero(s.v, args.min_speed)) for s in states]
    )
    v = np.concatenate([s.v for s in states])
    targets = [lg.target_current for lg in logs]
    target = np.concatenate(targets) if all(x is not None for x in targets) else None
    print(f"robot {robot.name!r}, drives {args.drives or '(URDF/bundled)'}; "
          f"{len(cur)} samples from {', '.join(lg.name for lg in logs)}")  # fmt: skip
    head = f"{'joint':<22}{'RMS i [A]':>10}{'ours all':>10}{'ours mov':>10}"
    if target is not None:
        head += f"{'target all':>12}{'target mov':>12}"
    print(head + f"{'moving':>8}")
    for j, name in enumerate(robot.joint_names):
        mov = np.abs(v[:, j]) >= args.min_speed
        err = cur[:, j] - pred[:, j]
        row = f"{name:<22}{rms(cur[:, j]):>10.4g}{rms(err):>10.4g}{rms(err[mov]):>10.4g}"
        if target is not None:
            et = cur[:, j] - target[:, j]
            row += f"{rms(et):>12.4g}{rms(et[mov]):>12.4g}"
        print(row + f"{int(mov.sum()):>8}")
    if args.work:
        ds = [robot.drives[n] for n in robot.joint_names]
        gain = np.array([d.efficiency * d.gear_ratio * d.torque_constant for d in ds])
        w_meas = sum(positive_work(lg.current * gain, s.v, lg.t) for lg, s in zip(logs, states))
        w_rigid = sum(positive_work(s.tau, s.v, lg.t) for lg, s in zip(logs, states))
        print(f"\n{'joint':<22}{'W+ measured [J]':>16}{'W+ rigid [J]':>14}{'ratio':>8}")
        for j, name in enumerate(robot.joint_names):
            print(f"{name:<22}{w_meas[j]:>16.5g}{w_rigid[j]:>14.5g}{w_meas[j] / w_rigid[j]:>8.3f}")
        print(f"{'total':<22}{w_meas.sum():>16.5g}{w_rigid.sum():>14.5g}"
              f"{w_meas.sum() / w_rigid.sum():>8.3f}")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
