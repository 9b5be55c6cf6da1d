"""Make the README images ``docs/replay.png``, ``docs/plots.png`` and ``docs/replay_obstacle.png``.

``docs/replay.png`` is a headless-Chromium screenshot of ``out/replay.html``
(written first by ``examples/02_replay.py`` if missing) paused at mid-motion;
``docs/plots.png`` is the overview figure of :func:`ptpopt.outputs.plots.write_plots`
for the same case; ``docs/replay_obstacle.png`` is the replay of a UR5 move
among the obstacles of ``robots/obstacles_example.toml`` (table, wall, ball,
post), drawn translucent. All are made by ptpopt's own code and
palette-compressed to stay under 300 kB.

Needs a Chromium browser (Debian: ``apt-get install -y chromium``).

Run: ``python dev/make_screenshots.py``
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

from ptpopt import load_robot
from ptpopt.model.library import arm_spec
from ptpopt.optimize import optimize
from ptpopt.outputs.plots import write_plots
from ptpopt.outputs.replay import replay_html, screenshot
from ptpopt.paper import TABLE4, case_robot_and_move

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
MAX_BYTES = 300_000
OBSTACLES = ROOT / "robots" / "obstacles_example.toml"
OBSTACLE_GOAL = (-1.2, -1.0, 1.0, -1.6, -1.57, 0.0)  # [rad], from the UR5's home, over the ball


def _compress(src: Path, dst: Path, width: int, method: int = Image.Quantize.MEDIANCUT) -> None:
    img = Image.open(src).convert("RGB")
    if img.width > width:
        img = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
    img.quantize(colors=256, method=method).save(dst, optimize=True)
    size = dst.stat().st_size
    print(f"wrote {dst} ({img.width} x {img.height}, {size / 1e3:.0f} kB)")
    if size > MAX_BYTES:
        raise SystemExit(f"{dst} is {size} bytes, more than {MAX_BYTES}")


def main() -> None:
    """Write docs/replay.png, docs/plots.png and docs/replay_obstacle.png."""
    html = ROOT / "out" / "replay.html"
    if not html.is_file():
        subprocess.run([sys.executable, str(ROOT / "examples" / "02_replay.py")], check=True)
    robot, q_start, q_goal = case_robot_and_move(TABLE4[0])
    result = optimize(robot, q_start, q_goal)
    with tempfile.TemporaryDirectory() as tmp:
        shot = screenshot(
            html,
            Path(tmp) / "replay.png",
            time=0.5 * result.duration,
            size=(1280, 720),
            controls=True,
        )
        _compress(shot, DOCS / "replay.png", 1000)
        paths = write_plots(robot, result, tmp, title="Paper case (a)")
        overview = next(p for p in paths if p.name == "overview.png")
        _compress(overview, DOCS / "plots.png", 1000)
        _obstacle_shot(Path(tmp))


def _obstacle_shot(tmp: Path) -> None:
    """docs/replay_obstacle.png: a UR5 move among translucent obstacles."""
    spec = arm_spec("ur5")
    assert spec is not None
    robot = load_robot("ur5")
    result = optimize(robot, spec.home, OBSTACLE_GOAL, obstacles=OBSTACLES)
    print(result.summary())
    if not result.success:
        raise SystemExit(f"the obstacle move failed: {result.message}")
    html = replay_html(
        robot, result, tmp / "replay_obstacle.html", obstacles=OBSTACLES,
        title="UR5 among obstacles: reference vs optimal",
    )  # fmt: skip
    shot = screenshot(html, tmp / "replay_obstacle.png", time=0.5 * result.duration,
                      size=(1280, 720), controls=False)  # fmt: skip
    # octree keeps the small red path and swatch that median cut merges into the amber
    _compress(shot, DOCS / "replay_obstacle.png", 1000, Image.Quantize.FASTOCTREE)


if __name__ == "__main__":
    main()
