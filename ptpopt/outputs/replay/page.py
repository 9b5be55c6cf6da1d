"""The replay page: one self-contained HTML file holding the scene, its metadata and the viewer."""

from __future__ import annotations

import base64
import html
import json
import math
import os
import re
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...collision.obstacles import obstacle_list
from ...exceptions import InvalidInputError, PtpoptError
from ...version import __version__
from ..naming import case_slug
from .cases import (
    MOTIONS,
    Case,
    check_case,
    fit_camera,
    grid_name,
    layout,
    sample_motions,
    scene_parts,
)
from .meshes import MESH_MODES, check_meshes
from .scene import (
    END_HOLD,
    OBSTACLE_COLOR,
    OPTIMAL_COLOR,
    REFERENCE_COLOR,
    Recorder,
    animate_case,
    draw_obstacles,
)


def _meta(
    cases: list[Case], title: str, fps: float, camera: Any, modes: Any, ncol: int,
    obstacles: tuple = (),
) -> dict[str, Any]:  # fmt: skip
    """The page's metadata (also embedded in the page, see :func:`read_replay_meta`)."""
    return {
        "obstacles": [
            {
                "name": o.name,
                "shape": o.shape,
                "size": list(o.size),
                "position": list(o.position),
                "rpy": list(o.rpy),
            }
            for o in obstacles
        ],
        "ptpopt": _version(),
        "title": title,
        "fps": fps,
        "frames": [len(c.times) for c in cases],
        "hold": END_HOLD,
        "camera": camera,
        "meshes": sorted(set(modes)),
        "cases": [
            {
                "label": c.label,
                "slug": c.slug,
                "robot": c.robot.name,
                "position": grid_name(k, len(cases), ncol),
                "duration": c.result.duration,
                "frames": len(c.times),
                "energy_ref": c.result.energy_ref,
                "energy_opt": c.result.energy_opt,
                "saving_percent": c.result.saving_percent,
                "motions": [m for m, _ in MOTIONS],
            }
            for k, c in enumerate(cases)
        ],
    }


def _render_cases(
    cases: list[Case], *, fps: float, title: str, meshes: str, obstacles: tuple = ()
) -> tuple[str, dict[str, Any]]:
    """Build the HTML page text and its metadata."""
    from meshcat.animation import Animation
    from meshcat.commands import SetAnimation

    rec = Recorder()
    root = ("meshcat", "ptpopt")
    parts_of, mode_of = scene_parts(cases, meshes)
    max_T = max(c.result.duration for c in cases)
    for c in cases:
        sample_motions(c, parts_of[id(c.robot)], fps, obstacles)
    ncol, lo, hi = layout(cases)
    centre = 0.5 * (lo + hi)
    half = 0.5 * (hi - lo)
    T = np.eye(4)
    T[:3, 3] = -centre
    rec.set_transform(root, T)
    extent = float(np.max(hi - lo))
    tube_r = max(0.004 * extent, 5e-4)
    # static scene and animation: robots, paths, markers
    anim = Animation(default_framerate=fps)
    n_hold = (max_T + END_HOLD) * fps
    for c in cases:
        animate_case(rec, anim, c, parts_of[id(c.robot)], root, fps, n_hold, tube_r)
        draw_obstacles(rec, root + (c.slug,), obstacles)
    # floor grid below the scene, axes hidden (the base is not at the origin)
    G = np.eye(4)
    G[1:3, 1:3] = [[0.0, -1.0], [1.0, 0.0]]  # meshcat's own grid rotation (x-y plane)
    G[2, 3] = lo[2] - centre[2] - 0.02 * extent
    rec.set_transform(("Grid",), G)
    rec.set_property(("Axes",), "visible", False)
    rec.send(SetAnimation(anim, play=True, repetitions=1_000_000))
    camera = fit_camera(cases[0].robot, half)
    meta = _meta(cases, title, fps, camera, mode_of.values(), ncol, obstacles)
    return _page(rec.commands, meta), meta


def _version() -> str:
    return __version__


def _viewer_bundle() -> str:
    import meshcat

    path = Path(meshcat.viewer_assets_path()) / "dist" / "main.min.js"
    try:
        js = path.read_text(encoding="utf-8")
    except OSError as err:
        raise PtpoptError(f"meshcat's viewer bundle is missing: {err}") from None
    return js.replace("</script", "<\\/script")


def _json_for_script(obj: Any) -> str:
    return json.dumps(obj, separators=(",", ":")).replace("<", "\\u003c").replace(">", "\\u003e")


_BOOT = r"""
(function () {
  var status = document.getElementById("ptpopt-status");
  function fail(msg) {
    status.textContent = "error: " + msg;
    document.body.setAttribute("data-ptpopt", "error");
    document.title = "ptpopt replay: error";
  }
  window.addEventListener("error", function (e) { fail(e.message || String(e)); });
  try {
    var meta = JSON.parse(document.getElementById("ptpopt-meta").textContent);
    var cmds = JSON.parse(document.getElementById("ptpopt-scene").textContent);
    var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
    window.viewer = viewer;
    for (var k = 0; k < cmds.length; k++) {
      var bin = atob(cmds[k]);
      var buf = new Uint8Array(bin.length);
      for (var i = 0; i < bin.length; i++) buf[i] = bin.charCodeAt(i);
      viewer.handle_command_bytearray(buf);
    }
    var cam = meta.camera;
    viewer.camera.fov = cam.fov;
    viewer.camera.position.set(cam.position[0], cam.position[1], cam.position[2]);
    viewer.controls.target.set(cam.target[0], cam.target[1], cam.target[2]);
    viewer.controls.update();
    viewer.set_dirty();
    var m = /[#&]t=([0-9.eE+-]+)/.exec(window.location.hash);
    if (m) {
      var t = parseFloat(m[1]);
      viewer.animator.pause();
      viewer.animator.seek(t);
      viewer.animator.display_progress(t);
    }
    if (!/[#&]controls=0/.test(window.location.hash)) viewer.gui.open();
    status.textContent = "ready: " + cmds.length + " commands";
    document.body.setAttribute("data-ptpopt", "ready");
    document.title = meta.title;
  } catch (e) {
    fail(e && e.message ? e.message : String(e));
  }
})();
"""

CONTROLS_WIDTH = 245 + 15
"""Width in [px] meshcat's controls panel takes at the page's top right
(dat.gui's default 245 px, placed at ``right: 0``, plus 15 px for a scroll bar)."""

LEGEND_LEFT = 8
"""The legend's distance from the left edge in [px]."""

LEGEND_CLEAR = LEGEND_LEFT + CONTROLS_WIDTH + 24
"""The legend is at most ``100vw - LEGEND_CLEAR`` px wide (its padding
included), so it ends 24 px left of the controls panel at any window width
(at 800 x 600 it ends at 508 px; the panel starts at 555 px); long case labels wrap."""

_STYLE = """
body { margin: 0; font-family: sans-serif; }
#meshcat-pane { width: 100vw; height: 100vh; overflow: hidden; }
#ptpopt-legend { position: absolute; left: LEGEND_LEFTpx; top: 8px; padding: 6px 10px;
  box-sizing: border-box; max-width: calc(100vw - LEGEND_CLEARpx);
  background: rgba(255,255,255,0.85); border-radius: 4px; font-size: 13px;
  line-height: 1.35; }
#ptpopt-legend h1 { font-size: 14px; margin: 0 0 4px 0; }
#ptpopt-legend .sw { display: inline-block; width: 18px; height: 8px; margin-right: 4px; }
#ptpopt-legend table { border-collapse: collapse; }
#ptpopt-legend td { padding: 0 6px 0 0; white-space: nowrap; }
#ptpopt-legend td:first-child { white-space: normal; }
#ptpopt-status { display: none; }
""".replace("LEGEND_LEFT", str(LEGEND_LEFT)).replace("LEGEND_CLEAR", str(LEGEND_CLEAR))


def _legend(meta: dict[str, Any]) -> str:
    ref = f"#{REFERENCE_COLOR:06x}"
    opt = f"#{OPTIMAL_COLOR:06x}"
    rows = []
    for c in meta["cases"]:
        where = f" ({html.escape(c['position'])})" if c["position"] else ""
        rows.append(
            f"<tr><td><b>{html.escape(c['label'])}</b>{where}</td>"
            f"<td>T = {c['duration']:.3f} s</td>"
            f"<td>E<sub>ref</sub> = {c['energy_ref']:.4g} J</td>"
            f"<td>E<sub>opt</sub> = {c['energy_opt']:.4g} J</td>"
            f"<td>&minus;{c['saving_percent']:.1f} %</td></tr>"
        )
    obstacles = ""
    if meta["obstacles"]:
        names = html.escape(", ".join(o["name"] for o in meta["obstacles"]))
        obstacles = (
            f' &nbsp; <span class="sw" style="background:#{OBSTACLE_COLOR:06x};opacity:0.6">'
            f"</span>obstacles ({names})"
        )
    return (
        f'<div id="ptpopt-legend"><h1>{html.escape(meta["title"])}</h1>'
        f'<span class="sw" style="background:{ref};opacity:0.6"></span>reference '
        f'(translucent) &nbsp; <span class="sw" style="background:{opt}"></span>optimal '
        f"(solid); lines: end-effector paths{obstacles}"
        f"<table>{''.join(rows)}</table>"
        "<small>Play / pause / time: controls panel, folder Animations.</small></div>"
    )


def _page(commands: list[bytes], meta: dict[str, Any]) -> str:
    scene = _json_for_script([base64.b64encode(c).decode("ascii") for c in commands])
    return (
        '<!DOCTYPE html>\n<html>\n<head>\n<meta charset="utf-8">\n'
        f"<title>{html.escape(meta['title'])} (loading)</title>\n"
        f'<style>{_STYLE}</style>\n</head>\n<body data-ptpopt="loading">\n'
        '<div id="meshcat-pane"></div>\n'
        f"{_legend(meta)}\n"
        '<div id="ptpopt-status">loading</div>\n'
        f'<script type="application/json" id="ptpopt-meta">{_json_for_script(meta)}</script>\n'
        f'<script type="application/json" id="ptpopt-scene">{scene}</script>\n'
        "<!-- meshcat viewer bundle (meshcat-python, MIT licence), inlined -->\n"
        f"<script>\n{_viewer_bundle()}\n</script>\n"
        f"<script>{_BOOT}</script>\n"
        "</body>\n</html>\n"
    )


def _write(text: str, path: str | os.PathLike[str]) -> Path:
    out = Path(path)
    if out.suffix.lower() not in (".html", ".htm"):
        raise InvalidInputError(
            f"the replay is an HTML file; give a path ending in .html, got {out}"
        )
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(text, encoding="utf-8")
    except OSError as err:
        raise PtpoptError(f"cannot write {out}: {err}") from None
    return out


def _check_fps(fps: float) -> float:
    if (
        isinstance(fps, bool)
        or not isinstance(fps, (int, float))
        or not (math.isfinite(fps) and 1 <= fps <= 1000)
    ):
        raise InvalidInputError(f"fps must be a number in [1, 1000] frames/s, got {fps!r}")
    return float(fps)


def replay_html(
    robot: Any,
    result: Any,
    path: str | os.PathLike[str],
    *,
    fps: float = 50,
    title: str | None = None,
    meshes: str = "auto",
    obstacles: Any = None,
) -> Path:
    """Write an offline HTML replay of the reference and the optimal motion.

    The reference motion is drawn as a translucent blue ghost, the optimal
    one solid, both moving on one timeline (looping, with the final pose
    held :data:`END_HOLD` s); their end-effector paths are tubes (blue and
    red), with markers at the start and goal. The page needs no server and
    no network (see :mod:`ptpopt.outputs.replay`). Opening it with ``#t=0.4``
    appended to the URL pauses the animation at 0.4 s; ``#controls=0``
    leaves the controls panel closed.

    Args:
        robot: The :class:`ptpopt.Robot` the result was computed for.
        result: The :class:`ptpopt.Result` of :func:`ptpopt.optimize`.
        path: Output file, ending in ``.html``; parent folders are created.
        fps: Animation key frames per second of motion time, in [1/s]
            (1 to 1000). The trajectory is sampled at ``1/fps`` s with ``T``
            included; the browser interpolates between key frames.
        title: Page title; default ``"<robot>: reference vs optimal"``.
        meshes: ``"auto"``, ``"visual"``, ``"collision"`` or ``"decimated"``
            (see :mod:`ptpopt.outputs.replay`).
        obstacles: Static obstacles to draw (translucent amber): an obstacle
            TOML file or :class:`ptpopt.collision.Obstacle` objects, in the
            base frame; ``None`` draws none. Listed in the legend and in the
            page's metadata (``obstacles``).

    Returns:
        The path written.

    Expected size: 1.0 MB for the bundled ``planar_2r`` (0.85 MB of it is
    meshcat's viewer bundle); for a UR5 of example-robot-data 2.7 MB with
    ``meshes="auto"``, 6.3 MB with ``"visual"``, 1.3 MB with
    ``"collision"``.

    Raises:
        InvalidInputError: Bad ``fps``, ``meshes`` or ``path``, or a result
            that does not belong to the robot.
        URDFError: A mesh file cannot be found or read.
        PtpoptError: The file cannot be written.
    """
    return replay_html_cases(
        [("", robot, result)], path, fps=fps, title=title, meshes=meshes, obstacles=obstacles
    )


def replay_html_cases(
    cases: Sequence[tuple[str, Any, Any]],
    path: str | os.PathLike[str],
    *,
    fps: float = 50,
    title: str | None = None,
    meshes: str = "auto",
    obstacles: Any = None,
) -> Path:
    """Write one offline HTML page replaying several cases side by side.

    The cases are laid out on a grid in the view plane, row-major, with
    ``ceil(sqrt(n))`` columns (four cases: a 2 x 2 grid, the first two on
    the top row), all on **one** shared timeline: each case plays its own
    motion from time 0 and holds its final pose until the longest one has
    finished. A legend in the page lists each case's label, grid position,
    cycle time and energies. Otherwise as :func:`replay_html`.

    Args:
        cases: ``(label, robot, result)`` triples; labels name the cases in
            the legend (e.g. ``"(a) righty, gravity"``).
        path: Output file, ending in ``.html``.
        fps: Key frames per second of motion time, in [1/s].
        title: Page title; default ``"ptpopt: reference vs optimal"``.
        meshes: Mesh mode, as in :func:`replay_html`.
        obstacles: Static obstacles drawn in every case, as in :func:`replay_html`.

    Returns:
        The path written.

    Expected size: 1.4 MB for the paper's four 2R cases.

    Raises:
        InvalidInputError: No cases, a malformed case, bad ``fps``,
            ``meshes``, ``path`` or ``obstacles``.
        URDFError: A mesh file cannot be found or read.
        PtpoptError: The file cannot be written.
    """
    fps = _check_fps(fps)
    obs = obstacle_list(obstacles)
    if meshes not in MESH_MODES:
        raise InvalidInputError(f"meshes must be one of {', '.join(MESH_MODES)}, got {meshes!r}")
    items = list(cases)
    if not items:
        raise InvalidInputError("cases is empty: give at least one (label, robot, result)")
    built = []
    for k, case in enumerate(items):
        if not isinstance(case, (tuple, list)) or len(case) != 3:
            raise InvalidInputError(
                f"case {k} must be a (label, robot, result) triple, got {case!r}"
            )
        label, robot, result = case
        check_case(label, robot, result)
        check_meshes(robot, meshes)
        built.append(Case(str(label), robot, result, case_slug(str(label), k, numbered=True)))
    if title is None:
        title = (
            f"{built[0].robot.name}: reference vs optimal"
            if len(built) == 1
            else "ptpopt: reference vs optimal"
        )
    text, _ = _render_cases(built, fps=fps, title=title, meshes=meshes, obstacles=obs)
    return _write(text, path)


def read_replay_meta(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The metadata block of a replay written by this module.

    Args:
        path: An HTML file written by :func:`replay_html` or
            :func:`replay_html_cases`.

    Returns:
        The metadata: ``title``, ``fps``, ``frames`` per case, ``meshes``
        modes used, and per case its ``label``, ``duration`` [s],
        ``energy_ref`` and ``energy_opt`` [J].

    Raises:
        PtpoptError: The file cannot be read or holds no ptpopt metadata.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise PtpoptError(f"cannot read {path}: {err}") from None
    m = re.search(r'<script type="application/json" id="ptpopt-meta">(.*?)</script>', text, re.S)
    if m is None:
        raise PtpoptError(f"{path} is not a ptpopt replay (no metadata block)")
    return json.loads(m.group(1))
