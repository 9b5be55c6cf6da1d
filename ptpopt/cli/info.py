"""``ptpopt info ROBOT``: the model, its drive data and limits, torques along a sample move."""

from __future__ import annotations

import argparse
from typing import Any

import numpy as np

from .args import add_robot_args
from .inputs import load
from .report import say


def add_parser(sub: Any) -> None:
    """Add the ``info`` subcommand to ``sub``."""
    p = sub.add_parser("info", help="model summary and torques along a sample move")
    add_robot_args(p)
    p.set_defaults(func=run)


def _drive_lines(robot: Any) -> list[str]:
    """Each drive field of each joint: value, unit and a numbered source (listed after)."""
    from ..model.drives import drive_rows

    notes: dict[str, int] = {}
    lines = ["\ndrive data, joint by joint: value, unit, (source k), the sources listed below"]
    for name in robot.joint_names:
        d = robot.drives[name]
        lines.append(name)
        for field, value, unit, source in drive_rows(d):
            k = notes.setdefault(source or "not recorded", len(notes) + 1)
            extra = ""
            if field == "peak_torque" and d.joint_peak_torque is not None:
                extra = f" (= {d.joint_peak_torque:.5g} N m at the joint)"
            elif field == "rotor_inertia":
                extra = f" (kr^2 Im = {d.reflected_inertia:.4g} kg m^2 at the joint)"
            elif field == "motor_speed_limit":
                extra = f" (= {value / d.gear_ratio:.5g} rad/s at the joint)"
            lines.append(f"  {field:<18}{value:<11.6g} {unit}{extra}  (source {k})")
    lines.append("sources:")
    lines += [f"  {k}: {source}" for source, k in notes.items()]
    unknown = [n for n in robot.joint_names if not robot.drives[n].has_friction]
    if unknown:
        lines.append(
            f"no friction data for these joints: {', '.join(unknown)}: "
            "the saving is an upper estimate"
        )
    from ..optimize.result import friction_guessed, friction_guessed_line

    if guessed := friction_guessed(robot):
        lines.append(friction_guessed_line(guessed))
    return lines


def _limit_lines(robot: Any) -> list[str]:
    """``ptpopt info``'s joint limits: speed, acceleration, effort (``not given`` where none)."""
    lines = [
        "\njoint limits: speed [rad/s], acceleration [rad/s^2], effort [N m] (URDF <limit effort>)"
    ]
    w = max(len(n) for n in robot.joint_names) + 1
    for k, name in enumerate(robot.joint_names):
        acc = robot.acceleration_limit
        a = f"{acc[k]:.6g}" if acc is not None and np.isfinite(acc[k]) else "none"
        eff = robot.urdf_effort
        e = (
            f"{eff[k]:.6g}" + (" (enforced)" if robot.effort_limit is not None else "")
            if eff is not None and np.isfinite(eff[k])
            else "not given (absent or 0 in the URDF: no limit)"
        )
        lines.append(
            f"  {name:<{w}}speed {robot.velocity_limit[k]:<10.6g} acceleration {a:<10} effort {e}"
        )
    if robot.jerk_limited:
        lines.append(f"  jerk limits given for {', '.join(robot.jerk_limited)}: not honoured")
    if robot.urdf_effort is not None and robot.effort_limit is None:
        lines.append("  efforts not enforced (--effort-limits enforces them)")
    return lines


def run(args: argparse.Namespace) -> int:
    from ..problem import build_problem

    robot = load(args)
    say(robot.summary())
    say(*_drive_lines(robot))
    say(*_limit_lines(robot))
    q0 = np.clip(np.zeros(robot.n_joints), robot.lower, robot.upper)
    q1 = np.clip(q0 + 0.5, robot.lower, robot.upper)
    prob = build_problem(robot, q0, q1)
    t = np.linspace(0, prob.duration, 6)
    q, v, a = prob.reference.at_time(t)
    tau = robot.inverse_dynamics(q, v, a)
    shape = (
        "trapezoids, Ta = T/3"
        if robot.acceleration_limit is None
        else f"synchronised trapezoids within the acceleration limits, Ta = {prob.accel_time:.4g} s"
    )
    say(
        f"\nsample move: every joint +0.5 rad from zero, T = {prob.duration:.4g} s "
        f"({shape}); joint torques [N m], rotors included:"
    )
    w = max(12, *(len(n) + 2 for n in robot.joint_names))
    say(f"{'t [s]':>8}" + "".join(f"{n:>{w}}" for n in robot.joint_names))
    for k in range(len(t)):
        say(f"{t[k]:>8.4f}" + "".join(f"{x:>{w}.5g}" for x in tau[k]))
    return 0
