"""The outputs a command asks for: checked before the work, written all or none after it.

``--json``, ``--csv``, ``--html``, ``--plots``, ``--ros-yaml`` and
``--rosbag`` are each written to a temporary file beside their target and
renamed once every requested output is complete; missing parent folders are
created for all.
"""

from __future__ import annotations

import argparse
import importlib.util
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from ..exceptions import InvalidInputError, MissingDependencyError, PtpoptError
from ..outputs.writers import StagedOutputs, check_target, file_sha256, write_csv, write_json
from ..version import __version__


def provenance(args: argparse.Namespace, robot: Any) -> dict[str, Any]:
    """What the JSON records about the run: robot, URDF and its hash, version, options."""
    from ..model.library import arm_spec

    argument = str(getattr(args, "robot", robot.name))
    spec = arm_spec(argument) if os.sep not in argument else None
    drives = getattr(args, "drives", None) or (str(spec.sidecar) if spec is not None else None)
    src = robot.source

    def sha(p: Any) -> str | None:
        return file_sha256(p) if p and Path(p).is_file() else None

    options = {
        k: v
        for k, v in sorted(vars(args).items())
        if k not in ("func", "command") and v is not None
    }
    return {
        "robot": {
            "name": robot.name,
            "argument": argument,
            "urdf": str(src) if src else None,
            "urdf_sha256": sha(src),
            "drives": str(drives) if drives else None,
            "drives_sha256": sha(drives),
            "default_drive": getattr(args, "default_drive", None),
            "locked": dict(robot.locked),
            "joint_names": list(robot.joint_names),
        },
        "ptpopt_version": __version__,
        "command": args.command,
        "cli_options": options,
    }


def precheck_outputs(args: argparse.Namespace, robots: Sequence[Any]) -> None:
    """Refuse, before any optimisation, outputs that cannot be made."""
    for flag in ("json", "csv", "html", "plots"):
        if getattr(args, flag, None):
            check_target(getattr(args, flag), folder=flag == "plots")
    html = getattr(args, "html", None)
    if html:
        if Path(html).suffix.lower() not in (".html", ".htm"):
            raise InvalidInputError(
                f"--html: the replay is an HTML file; give a path ending in .html, got {html}"
            )
        from ..outputs.replay import check_meshes

        for robot in {id(r): r for r in robots}.values():
            check_meshes(robot, getattr(args, "meshes", "auto"))
    if getattr(args, "plots", None) and importlib.util.find_spec("matplotlib") is None:
        raise InvalidInputError('--plots needs matplotlib: pip install "ptpopt[plot]"')
    _precheck_ros(args)


def _precheck_ros(args: argparse.Namespace) -> None:
    """Refuse ROS outputs that cannot be made: flags without their output, a bag that exists."""
    path, bag = getattr(args, "ros_yaml", None), getattr(args, "rosbag", None)
    if getattr(args, "ros_yaml_goal", False) and not path:
        raise InvalidInputError("--ros-yaml-goal needs --ros-yaml PATH")
    if getattr(args, "ros_law", None) and not (path or bag):
        raise InvalidInputError("--ros-law needs --ros-yaml PATH or --rosbag DIR")
    if getattr(args, "ros_effort", False) and not (path or bag):
        raise InvalidInputError("--ros-effort needs --ros-yaml PATH or --rosbag DIR")
    if path:
        check_target(path)
        if importlib.util.find_spec("yaml") is None:
            raise MissingDependencyError("--ros-yaml", "PyYAML", "ros")
    if bag:
        if Path(bag).exists() or Path(bag).is_symlink():
            raise InvalidInputError(
                f"--rosbag: {bag} already exists; a rosbag2 is written to a new folder: "
                "remove it or give another path"
            )
        check_target(bag, folder=True)
        if importlib.util.find_spec("rosbags") is None:
            raise MissingDependencyError("--rosbag", "rosbags", "ros")


def _write_one(target: str, write: Callable[[], Any]) -> Any:
    """Run a staged write; an OS error names the requested file, not the temporary one."""
    try:
        return write()
    except OSError as err:
        raise PtpoptError(f"cannot write {target}: {err.strerror or err}") from None


def write_outputs(
    args: argparse.Namespace,
    cases: list[tuple[str, Any, Any]],
    payload: Any = None,
    csv: tuple[Any, Any] | None = None,
) -> list[str]:
    """Write every requested output, all or none; returns the lines to print."""
    lines: list[str] = []
    html, plots = getattr(args, "html", None), getattr(args, "plots", None)
    with StagedOutputs() as staged:
        if getattr(args, "json", None):
            tmp = staged.file(args.json)
            _write_one(args.json, lambda: write_json(tmp, payload))
            lines.append(f"wrote {args.json}")
        if csv is not None and getattr(args, "csv", None):
            tmp = staged.file(args.csv)
            _write_one(args.csv, lambda: write_csv(tmp, csv[0], csv[1], args.dt))
            lines.append(f"wrote {args.csv}")
        if csv is not None:
            lines += _write_ros(args, staged, csv[0], csv[1])
        if html:
            _write_one(html, lambda: _replay(args, cases, staged.file(html)))
            lines.append(f"wrote {html}")
        if plots:
            obstacles = getattr(args, "obstacles", None)
            files = _write_one(plots, lambda: _plots(cases, staged.directory(plots), obstacles))
            lines.append(f"wrote {len(files)} figures to {plots}")
        staged.commit()
    return lines


def _write_ros(args: argparse.Namespace, staged: StagedOutputs, robot: Any, res: Any) -> list[str]:
    """Stage ``--ros-yaml`` and ``--rosbag`` (the points of ``--csv``, one law)."""
    from ..outputs.ros import write_ros_yaml, write_rosbag

    lines: list[str] = []
    law = getattr(args, "ros_law", None) or "optimal"
    path, bag = getattr(args, "ros_yaml", None), getattr(args, "rosbag", None)
    effort = bool(getattr(args, "ros_effort", False))
    if path:
        tmp = staged.file(path)
        goal = bool(getattr(args, "ros_yaml_goal", False))
        _write_one(
            path,
            lambda: write_ros_yaml(tmp, robot, res, args.dt, law, goal=goal, effort=effort),
        )
        lines.append(f"wrote {path}")
    if bag:
        folder = staged.new_directory(bag)
        _write_one(bag, lambda: write_rosbag(folder, robot, res, args.dt, law, effort=effort))
        lines.append(f"wrote {bag}")
    return lines


def _replay(args: argparse.Namespace, cases: list[tuple[str, Any, Any]], path: Path) -> Path:
    from ..outputs.replay import replay_html, replay_html_cases

    meshes = getattr(args, "meshes", "auto")
    obstacles = getattr(args, "obstacles", None)
    if len(cases) == 1:
        return replay_html(cases[0][1], cases[0][2], path, meshes=meshes, obstacles=obstacles)
    return replay_html_cases(
        cases, path, title="The paper's cases (a)-(d)", meshes=meshes, obstacles=obstacles
    )


def _plots(cases: list[tuple[str, Any, Any]], directory: Path, obstacles: Any = None) -> list[Path]:
    from ..outputs.plots import write_plots, write_plots_cases

    if len(cases) == 1:
        return write_plots(cases[0][1], cases[0][2], directory, obstacles=obstacles)
    return write_plots_cases(cases, directory, obstacles=obstacles)
