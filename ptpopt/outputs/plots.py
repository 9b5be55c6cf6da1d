r"""PNG figures of a result: speeds, motor power, energy, tip path (matplotlib).

:func:`write_plots` writes, for one :class:`ptpopt.Result`:

* ``velocity.png``: joint speeds ``v(t)`` [rad/s], reference (dashed blue)
  and optimal (solid red), with the speed limits ``±v_max`` (dotted);
* ``power.png``: electrical power of each motor [W],

  .. math::

      i = \frac{\tau}{\eta\,k_r\,k_t}, \qquad
      P = \left(R_a\,i + L_a\,\frac{di}{dt} + k_v\,k_r\,\dot q\right) i

  with ``tau`` from :meth:`ptpopt.Robot.inverse_dynamics` on
  :data:`SAMPLES` samples (the model of :mod:`ptpopt.energy`);
* ``energy.png``: cumulative energy drawn, ``∫ Σ_j max(P_j, 0) dt`` [J];
* ``path.png`` (planar arms only, ``robot.plane`` set): the end-effector
  paths in the arm's plane [m], with the arm drawn at start and goal and the
  obstacles (if given) cut by the arm's plane, translucent amber;
* ``overview.png``: the four panels on one page.

matplotlib is imported only when a function here is called, with the
non-interactive ``Agg`` back end; it is an optional dependency
(``pip install ptpopt[plot]``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ..collision.obstacles import obstacle_list
from ..energy import DriveArrays, armature_voltage, motor_current
from ..exceptions import InvalidInputError, PtpoptError
from ..model.robot import Robot
from ..optimize.result import Result
from .naming import case_slug
from .obstacles import plane_section

SAMPLES = 2001
"""Samples of each motion used for the power and energy curves."""

REFERENCE_STYLE = {"color": "#3b7dd8", "linestyle": "--", "label": "reference"}
OPTIMAL_STYLE = {"color": "#d9443b", "linestyle": "-", "label": "optimal"}
_AXIS = "xyz"
OBSTACLE_STYLE = {"facecolor": "#e3a21a", "edgecolor": "#a06d00", "alpha": 0.35, "linewidth": 1}
"""How the obstacles' sections are drawn in ``path.png``."""
_DPI = 110


def _pyplot() -> Any:
    try:
        import matplotlib
    except ImportError:
        raise PtpoptError("plots need matplotlib: pip install 'ptpopt[plot]'") from None
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


pyplot = _pyplot
"""matplotlib's pyplot with the ``Agg`` back end (for the other figure modules)."""
DPI = _DPI
"""Resolution of every PNG figure."""


def motor_power(
    robot: Any, trajectory: Any, samples: int = SAMPLES
) -> tuple[np.ndarray, np.ndarray]:
    r"""Electrical power of each motor along a trajectory.

    .. math::

        i = \frac{\tau}{\eta\,k_r\,k_t}, \qquad
        P = \left(R_a\,i + L_a\,\frac{di}{dt} + k_v\,k_r\,\dot q\right) i

    Args:
        robot: The :class:`ptpopt.Robot`.
        trajectory: A :class:`ptpopt.laws.Trajectory` of that robot.
        samples: Number of evenly spaced samples on ``[0, T]`` (>= 3).

    The current, voltage and power come from :mod:`ptpopt.energy.electrical`
    (the paper's gearbox model, ``di/dt`` by finite differences on the
    samples); the figures show each motor's own power, as the paper's
    per-motor :class:`~ptpopt.energy.EnergyModel` counts it.

    Returns:
        ``(t, P)``: times in [s], shape ``(samples,)``, and power in [W],
        shape ``(samples, n_joints)`` (negative while braking).

    Raises:
        InvalidInputError: Fewer than 3 samples.
    """
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 3:
        raise InvalidInputError(f"samples must be an integer >= 3, got {samples!r}")
    t = np.linspace(0.0, trajectory.duration, int(samples))
    q, v, a = trajectory.at_time(t)
    tau = robot.inverse_dynamics(q, v, a)
    drv = DriveArrays.of(robot)
    # the electrical model of ptpopt.energy, joints on axis -2: (n_joints, samples)
    cur = motor_current(tau.T, v.T, drv)
    didt = np.gradient(cur, t, axis=-1) if np.any(drv.inductance > 0) else None
    volt, _ = armature_voltage(cur, v.T, drv, didt)
    return t, (volt * cur).T


def cumulative_energy(t: np.ndarray, power: np.ndarray) -> np.ndarray:
    """Energy drawn from ``0`` to each ``t``, ``∫ Σ_j max(P_j, 0) dt``, in [J].

    Trapezoidal rule on the samples (braking power is not recovered).

    Args:
        t: Times in [s], shape ``(n,)``.
        power: Power per joint in [W], shape ``(n, n_joints)``.

    Returns:
        Cumulative energy in [J], shape ``(n,)``.
    """
    p = np.clip(np.asarray(power, dtype=float), 0.0, None).sum(axis=1)
    out = np.zeros_like(p)
    out[1:] = np.cumsum(0.5 * (p[1:] + p[:-1]) * np.diff(t))
    return out


def _check(robot: Any, result: Any) -> None:
    if not isinstance(robot, Robot):
        raise InvalidInputError(f"robot must be a ptpopt.Robot, got {type(robot).__name__}")
    if not isinstance(result, Result):
        raise InvalidInputError(f"result must be a ptpopt Result, got {type(result).__name__}")
    if tuple(result.joint_names) != tuple(robot.joint_names):
        raise InvalidInputError(
            f"the result's joints {list(result.joint_names)} are not the robot's "
            f"{list(robot.joint_names)}"
        )


def _unit(robot: Any, k: int, what: str) -> str:
    prismatic = (
        robot.model.joints[robot.model.getJointId(robot.joint_names[k])]
        .shortname()
        .endswith(("PX", "PY", "PZ", "Prismatic", "PrismaticUnaligned"))
    )
    return {"v": "m/s" if prismatic else "rad/s"}[what]


def _velocity_axes(axes: Sequence[Any], robot: Any, result: Any) -> None:
    t = np.linspace(0.0, result.duration, SAMPLES)
    _, v_ref, _ = result.reference.at_time(t)
    _, v_opt, _ = result.optimal.at_time(t)
    for k, ax in enumerate(axes):
        lim = robot.velocity_limit[k]
        ax.plot(t, v_ref[:, k], **REFERENCE_STYLE)
        ax.plot(t, v_opt[:, k], **OPTIMAL_STYLE)
        ax.axhline(lim, color="0.4", linestyle=":", linewidth=1, label="±speed limit")
        ax.axhline(-lim, color="0.4", linestyle=":", linewidth=1)
        ax.set_ylabel(f"{robot.joint_names[k]}\n[{_unit(robot, k, 'v')}]")
        ax.grid(True, alpha=0.3)


def _power_axes(axes: Sequence[Any], robot: Any, result: Any, curves: dict[str, Any]) -> None:
    for k, ax in enumerate(axes):
        t, p_ref = curves["reference"]
        ax.plot(t, p_ref[:, k], **REFERENCE_STYLE)
        t, p_opt = curves["optimal"]
        ax.plot(t, p_opt[:, k], **OPTIMAL_STYLE)
        ax.axhline(0.0, color="0.6", linewidth=0.8)
        ax.set_ylabel(f"{robot.joint_names[k]}\n[W]")
        ax.grid(True, alpha=0.3)


def _energy_axes(ax: Any, result: Any, curves: dict[str, Any]) -> None:
    for name, style in (("reference", REFERENCE_STYLE), ("optimal", OPTIMAL_STYLE)):
        t, p = curves[name]
        e = cumulative_energy(t, p)
        ax.plot(t, e, **{**style, "label": f"{style['label']}: {e[-1]:.4g} J"})
    ax.set_xlabel("time [s]")
    ax.set_ylabel("energy drawn [J]")
    ax.set_title(f"cumulative energy (saving {result.saving_percent:.1f} %)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper left")


def _arm_points(robot: Any, q: np.ndarray) -> np.ndarray:
    """Base-frame positions [m] of the joint origins and the end effector."""
    import pinocchio as pin

    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, dtype=float))
    pts = [np.zeros(3)]
    for name in robot.joint_names:
        pts.append(np.array(data.oMi[model.getJointId(name)].translation))
    pts.append(robot.link_positions(q))
    return np.array(pts)


def _obstacle_patches(ax: Any, robot: Any, q: Any, obstacles: tuple) -> None:
    """The obstacles' sections by the arm's plane (through the arm at ``q``), as patches."""
    from matplotlib.patches import Circle, Polygon

    a, b = robot.plane
    n = ({0, 1, 2} - {a, b}).pop()
    offset = float(np.mean(_arm_points(robot, q)[:, n]))
    first = True
    for o in obstacles:
        cut = plane_section(o, (a, b), offset)
        if cut is None:  # the plane misses it: the arm cannot touch it
            continue
        label = "obstacles (section by the arm's plane)" if first else None
        if cut[0] == "circle":
            patch = Circle(cut[1], cut[2], label=label, **OBSTACLE_STYLE)
        else:
            patch = Polygon(cut[1], closed=True, label=label, **OBSTACLE_STYLE)
        patch.set_gid(f"obstacle:{o.name}")
        ax.add_patch(patch)
        cx, cy = cut[1] if cut[0] == "circle" else cut[1].mean(axis=0)
        ax.annotate(o.name, (cx, cy), ha="center", va="center", fontsize="x-small")
        first = False


def _path_axes(ax: Any, robot: Any, result: Any, obstacles: tuple = ()) -> None:
    a, b = robot.plane
    if obstacles:
        _obstacle_patches(ax, robot, result.q_start, obstacles)
    t = np.linspace(0.0, result.duration, 200)
    for name, style in (("reference", REFERENCE_STYLE), ("optimal", OPTIMAL_STYLE)):
        q, _, _ = getattr(result, name).at_time(t)
        p = robot.link_positions(q)
        ax.plot(p[:, a], p[:, b], **style)
    for q, tag in ((result.q_start, "start"), (result.q_goal, "goal")):
        if len(q) != robot.n_joints:
            continue
        arm = _arm_points(robot, q)
        ax.plot(
            arm[:, a],
            arm[:, b],
            "-o",
            color="0.45",
            linewidth=2,
            markersize=4,
            label="arm at start / goal" if tag == "start" else None,
        )
        ax.annotate(tag, (arm[-1, a], arm[-1, b]), textcoords="offset points", xytext=(5, 5))
    ax.set_xlabel(f"{_AXIS[a]} [m]")
    ax.set_ylabel(f"{_AXIS[b]} [m]")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_title("end-effector path")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")


def _curves(robot: Any, result: Any) -> dict[str, Any]:
    return {name: motor_power(robot, getattr(result, name)) for name in ("reference", "optimal")}


def path_figure(robot: Any, result: Any, *, obstacles: Any = None, title: str | None = None) -> Any:
    """The figure of ``path.png``: end-effector paths in a planar arm's plane.

    Args:
        robot: A planar :class:`ptpopt.Robot` (``robot.plane`` set).
        result: Its :class:`ptpopt.Result`.
        obstacles: Obstacles to draw (a TOML file or
            :class:`ptpopt.collision.Obstacle` objects): their sections by
            the plane through the arm, as translucent patches (a circle for a
            sphere, a polygon for a box or cylinder); one the plane misses is
            not drawn.
        title: Figure title; default the robot's name.

    Returns:
        The matplotlib figure (close it with ``matplotlib.pyplot.close``).

    Raises:
        InvalidInputError: A robot that is not planar, a result of another
            robot, or bad obstacles.
        PtpoptError: matplotlib is missing.
    """
    _check(robot, result)
    if robot.plane is None:
        raise InvalidInputError(f"robot {robot.name!r} is not planar: it has no path plot")
    obs = obstacle_list(obstacles)
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(6, 6))
    _path_axes(ax, robot, result, obs)
    fig.suptitle(title or robot.name)
    fig.tight_layout()
    return fig


def write_plots(
    robot: Any,
    result: Any,
    directory: str | os.PathLike[str],
    *,
    title: str | None = None,
    obstacles: Any = None,
) -> list[Path]:
    """Write PNG figures of a result into a folder.

    Args:
        robot: The :class:`ptpopt.Robot` the result was computed for.
        result: The :class:`ptpopt.Result` of :func:`ptpopt.optimize`.
        directory: Output folder, created if missing. Existing files of the
            same names are overwritten.
        title: Figure title prefix; default the robot's name.
        obstacles: Obstacles drawn in the path plots of a planar arm (see
            :func:`path_figure`); ``None`` draws none.

    Returns:
        The paths written: ``velocity.png``, ``power.png``, ``energy.png``,
        ``path.png`` (planar arms only) and ``overview.png``, in that order.

    Raises:
        InvalidInputError: A result that does not belong to the robot, or
            bad obstacles.
        PtpoptError: matplotlib is missing or the folder cannot be written.
    """
    _check(robot, result)
    obs = obstacle_list(obstacles)
    plt = _pyplot()
    out_dir = Path(directory)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise PtpoptError(f"cannot create {out_dir}: {err}") from None
    name = title or robot.name
    curves = _curves(robot, result)
    n = robot.n_joints
    written: list[Path] = []

    def save(fig: Any, fname: str) -> None:
        path = out_dir / fname
        try:
            fig.savefig(path, dpi=_DPI)
        except OSError as err:
            raise PtpoptError(f"cannot write {path}: {err}") from None
        finally:
            plt.close(fig)
        written.append(path)

    height = 1.2 + 1.5 * n
    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7, height), squeeze=False)
    _velocity_axes(axes[:, 0], robot, result)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize="small")
    fig.suptitle(f"{name}: joint speeds [rad/s] (T = {result.duration:.3f} s)")
    fig.tight_layout()
    save(fig, "velocity.png")

    fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7, height), squeeze=False)
    _power_axes(axes[:, 0], robot, result, curves)
    axes[-1, 0].set_xlabel("time [s]")
    axes[0, 0].legend(loc="best", fontsize="small")
    fig.suptitle(f"{name}: motor electrical power [W]")
    fig.tight_layout()
    save(fig, "power.png")

    fig, ax = plt.subplots(figsize=(7, 4))
    _energy_axes(ax, result, curves)
    fig.suptitle(name)
    fig.tight_layout()
    save(fig, "energy.png")

    if robot.plane is not None:
        save(path_figure(robot, result, obstacles=obs, title=name), "path.png")

    save(_overview(plt, robot, result, curves, name, obs), "overview.png")
    return written


def _overview(
    plt: Any, robot: Any, result: Any, curves: dict[str, Any], name: str, obstacles: tuple = ()
) -> Any:
    """One page: speeds, total power, energy, path (or per-joint energy)."""
    fig, axes = plt.subplots(2, 2, figsize=(11, 7.5))
    ax = axes[0, 0]
    t = np.linspace(0.0, result.duration, SAMPLES)
    _, v_ref, _ = result.reference.at_time(t)
    _, v_opt, _ = result.optimal.at_time(t)
    for k, jname in enumerate(robot.joint_names):
        ax.plot(t, v_ref[:, k], color=f"C{k}", linestyle="--", linewidth=1)
        ax.plot(t, v_opt[:, k], color=f"C{k}", linestyle="-", label=jname)
    vmax = float(np.max(robot.velocity_limit))
    ax.axhline(vmax, color="0.4", linestyle=":", linewidth=1, label="±speed limit")
    ax.axhline(-vmax, color="0.4", linestyle=":", linewidth=1)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("joint speed [rad/s]")
    ax.set_title("speeds (dashed: reference, solid: optimal)")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="x-small")

    ax = axes[0, 1]
    for label, style in (("reference", REFERENCE_STYLE), ("optimal", OPTIMAL_STYLE)):
        tt, p = curves[label]
        ax.plot(tt, p.sum(axis=1), **style)
    ax.axhline(0.0, color="0.6", linewidth=0.8)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("total motor power [W]")
    ax.set_title("electrical power, all motors")
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="small")

    _energy_axes(axes[1, 0], result, curves)

    ax = axes[1, 1]
    if robot.plane is not None:
        _path_axes(ax, robot, result, obstacles)
    else:
        x = np.arange(robot.n_joints)
        e = {}
        for label in ("reference", "optimal"):
            tt, p = curves[label]
            pos = np.clip(p, 0.0, None)
            e[label] = np.sum(0.5 * (pos[1:] + pos[:-1]) * np.diff(tt)[:, None], axis=0)
        ax.bar(x - 0.2, e["reference"], 0.4, color=REFERENCE_STYLE["color"], label="reference")
        ax.bar(x + 0.2, e["optimal"], 0.4, color=OPTIMAL_STYLE["color"], label="optimal")
        ax.set_xticks(x, robot.joint_names, rotation=30, ha="right", fontsize="small")
        ax.set_ylabel("energy drawn [J]")
        ax.set_title("energy per joint")
        ax.grid(True, axis="y", alpha=0.3)
        ax.legend(loc="best", fontsize="small")
    fig.suptitle(
        f"{name}: E_ref = {result.energy_ref:.4g} J, E_opt = {result.energy_opt:.4g} J "
        f"({result.saving_percent:.1f} % saved), T = {result.duration:.3f} s"
    )
    fig.tight_layout()
    return fig


def write_plots_cases(
    cases: Sequence[tuple[str, Any, Any]],
    directory: str | os.PathLike[str],
    *,
    obstacles: Any = None,
) -> list[Path]:
    """Write :func:`write_plots` figures for several cases, plus a comparison.

    Each case goes to its own subfolder (named after its label, made
    file-name safe); ``cases_energy.png`` in ``directory`` compares the
    energies of all cases, and ``cases_paths.png`` (when every robot is
    planar) draws each case's end-effector paths on a grid, like the
    paper's Fig. 4.

    Args:
        cases: ``(label, robot, result)`` triples.
        directory: Output folder, created if missing.
        obstacles: Obstacles drawn in every case's path plots (see
            :func:`path_figure`).

    Returns:
        All paths written.

    Raises:
        InvalidInputError: No cases or a malformed case.
        PtpoptError: matplotlib is missing or a file cannot be written.
    """
    items = list(cases)
    if not items:
        raise InvalidInputError("cases is empty: give at least one (label, robot, result)")
    for k, case in enumerate(items):
        if not isinstance(case, (tuple, list)) or len(case) != 3:
            raise InvalidInputError(
                f"case {k} must be a (label, robot, result) triple, got {case!r}"
            )
        _check(case[1], case[2])
    obs = obstacle_list(obstacles)
    out_dir = Path(directory)
    written: list[Path] = []
    slugs: list[str] = []
    for k, (label, robot, result) in enumerate(items):
        slug = case_slug(str(label), k)
        if slug in slugs:
            slug = f"{slug}_{k}"
        slugs.append(slug)
        written += write_plots(robot, result, out_dir / slug, title=str(label), obstacles=obs)
    plt = _pyplot()

    fig, ax = plt.subplots(figsize=(1.5 + 1.4 * len(items), 4))
    x = np.arange(len(items))
    ax.bar(
        x - 0.2,
        [c[2].energy_ref for c in items],
        0.4,
        color=REFERENCE_STYLE["color"],
        label="reference",
    )
    ax.bar(
        x + 0.2,
        [c[2].energy_opt for c in items],
        0.4,
        color=OPTIMAL_STYLE["color"],
        label="optimal",
    )
    for k, c in enumerate(items):
        ax.annotate(
            f"−{c[2].saving_percent:.1f} %",
            (k, max(c[2].energy_ref, c[2].energy_opt)),
            ha="center",
            va="bottom",
            fontsize="small",
        )
    # one bar pair per 1.4 in: wrap each label to its slot so neighbours never overlap
    ax.set_xticks(x, [_wrap(str(c[0]), TICK_CHARS) for c in items], fontsize="small")
    ax.set_ylabel("energy drawn [J]")
    ax.grid(True, axis="y", alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    written.append(_save(plt, fig, out_dir / "cases_energy.png"))

    if all(c[1].plane is not None for c in items):
        ncol = int(np.ceil(np.sqrt(len(items))))
        nrow = int(np.ceil(len(items) / ncol))
        fig, axes = plt.subplots(nrow, ncol, figsize=(4.5 * ncol, 4.5 * nrow), squeeze=False)
        for k, (label, robot, result) in enumerate(items):
            ax = axes.flat[k]
            _path_axes(ax, robot, result, obs)
            ax.set_title(f"{label}: −{result.saving_percent:.1f} %")
        for ax in list(axes.flat)[len(items) :]:
            ax.set_visible(False)
        fig.tight_layout()
        written.append(_save(plt, fig, out_dir / "cases_paths.png"))
    return written


TICK_CHARS = 16
"""Characters per line of a case label under its bars in ``cases_energy.png``
(a 1.4 in slot at matplotlib's "small" font holds about 18)."""


def _wrap(text: str, width: int) -> str:
    """``text`` on lines of at most ``width`` characters (long words are split)."""
    import textwrap

    return "\n".join(textwrap.wrap(text, width, break_on_hyphens=True)) or text


def _save(plt: Any, fig: Any, path: Path) -> Path:
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, dpi=_DPI)
    except OSError as err:
        raise PtpoptError(f"cannot write {path}: {err}") from None
    finally:
        plt.close(fig)
    return path
