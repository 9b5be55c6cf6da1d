"""``ptpopt identify ROBOT LOG...``: drive constants and friction from measured currents."""

from __future__ import annotations

import argparse
import importlib.util
import math
from typing import Any

from ..energy.identify import CUTOFF_HZ, MIN_SPEED, WEAK_TORQUE_SHARE
from .args import add_robot_args
from .inputs import load


def add_parser(sub: Any) -> None:
    """Add the ``identify`` subcommand to ``sub``."""
    p = sub.add_parser(
        "identify",
        help="fit torque constants and joint friction to measured motor currents",
        description="Fit each joint's torque_constant, viscous_friction and coulomb_friction "
        "(gear ratio and efficiency kept) to the motor currents of one or more logs "
        "(UR RTDE recorder CSV, or t, q_<joint>, v_<joint>, i_<joint>), and write a drive "
        "sidecar with them.",
    )
    add_robot_args(p)
    p.add_argument("logs", nargs="+", metavar="LOG", help="CSV log(s), fitted together")
    p.add_argument("--out", metavar="OUT.toml", required=True, help="drive sidecar to write")
    p.add_argument("--plots", metavar="DIR", help="write current_<joint>.png per joint")
    p.add_argument("--joints", metavar="J1,J2", help="identify only these joints (default all)")
    p.add_argument("--min-speed", type=float, default=MIN_SPEED, metavar="RAD_PER_S",
                   help=f"leave samples slower than this [rad/s] out of a joint's fit "
                   f"(default {MIN_SPEED:g})")  # fmt: skip
    p.add_argument("--cutoff", type=float, default=CUTOFF_HZ, metavar="HZ",
                   help=f"zero-phase low-pass of qdot before differencing [Hz] "
                   f"(default {CUTOFF_HZ:g})")  # fmt: skip
    p.add_argument("--offset", action="store_true",
                   help="also fit a constant current offset (reported, not in the drive)",
                   )  # fmt: skip
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    """Run ``ptpopt identify``; 0 on success (errors raise, the CLI exits 2)."""
    from ..energy.identify import identify_drives, sidecar_text
    from ..exceptions import InvalidInputError
    from ..outputs.writers import StagedOutputs, check_target

    if not (math.isfinite(args.min_speed) and args.min_speed >= 0):
        raise InvalidInputError(
            f"--min-speed must be a finite speed >= 0 rad/s, got {args.min_speed}"
        )
    if not (math.isfinite(args.cutoff) and args.cutoff > 0):
        raise InvalidInputError(f"--cutoff must be a finite frequency > 0 Hz, got {args.cutoff}")
    if args.plots and importlib.util.find_spec("matplotlib") is None:
        raise InvalidInputError('--plots needs matplotlib: pip install "ptpopt[plot]"')
    check_target(args.out)
    if args.plots:
        check_target(args.plots, folder=True)
    joints = None
    if args.joints is not None:
        joints = [j for j in args.joints.split(",") if j]
        if not joints:
            raise InvalidInputError("--joints: give joint names, comma-separated")
    robot = load(args)
    ident = identify_drives(
        robot, args.logs, joints=joints, min_speed=args.min_speed, cutoff_hz=args.cutoff,
        offset=args.offset,
    )  # fmt: skip
    text = sidecar_text(robot, ident)
    with StagedOutputs() as staged:
        staged.file(args.out).write_text(text, encoding="utf-8")
        files = []
        if args.plots:
            from ..outputs.fit_plots import write_fit_plots

            files = write_fit_plots(staged.directory(args.plots), ident)
        staged.commit()
    print(f"robot {robot.name!r}: {ident.n_samples} samples from {len(ident.logs)} log(s); "
          f"fit on |qdot| >= {args.min_speed:g} rad/s, qdot low-passed at {args.cutoff:g} Hz",
          )  # fmt: skip
    head = f"{'joint':<22}{'kt [N m/A]':>12}{'b [N m s/rad]':>15}{'c [N m]':>10}"
    head += f"{'offset [A]':>12}" if args.offset else ""
    print(head + f"{'samples':>9}{'RMS [A]':>10}{'R^2':>8}{'torque share':>14}")
    for joint, f in ident.fits.items():
        row = f"{joint:<22}{f.torque_constant:>12.5g}{f.viscous_friction:>15.4g}"
        row += f"{f.coulomb_friction:>10.4g}"
        row += f"{f.offset:>12.4g}" if f.offset is not None else ""
        weak = " (weak kt)" if f.weak_torque_constant else ""
        row += f"{f.n_samples:>9}{f.rms_residual:>10.4g}{f.r2:>8.4f}{f.torque_share:>14.3f}"
        print(row + weak)
    weak = [j for j, f in ident.fits.items() if f.weak_torque_constant]
    if weak:
        print(f"weak kt ({', '.join(weak)}): the rigid-body torque explains under "
              f"{WEAK_TORQUE_SHARE:.0%} of the current, so kt (and b, c in N m) follow the "
              "URDF's and rotors' inertias; the current predictions hold. A log with a known "
              "payload, or larger accelerations, pins kt down.")  # fmt: skip
    print(f"wrote {args.out}")
    if args.plots:
        print(f"wrote {len(files)} figures to {args.plots}")
    return 0
