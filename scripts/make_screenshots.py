"""Make the README images ``docs/replay.png`` and ``docs/plots.png``.

``docs/replay.png`` is a headless-Chromium screenshot of ``docs/replay.html``
(written first by ``scripts/04_replay.py`` if missing) paused at mid-motion;
``docs/plots.png`` is the overview figure of :func:`ptpopt.plots.write_plots`
for the same case. Both are made by ptpopt's own code and palette-compressed
to stay under 300 kB.

Needs a Chromium browser (Debian: ``apt-get install -y chromium``).

Run: ``python scripts/make_screenshots.py``
"""

from __future__ import annotations

import subprocess
import sys
import tempfile
from pathlib import Path

from PIL import Image

from ptpopt.optimize import optimize
from ptpopt.paper import TABLE4, case_robot_and_move
from ptpopt.plots import write_plots
from ptpopt.visualization import screenshot

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
MAX_BYTES = 300_000


def _compress(src: Path, dst: Path, width: int) -> None:
    img = Image.open(src).convert("RGB")
    if img.width > width:
        img = img.resize((width, round(img.height * width / img.width)), Image.LANCZOS)
    img.quantize(colors=256, method=Image.Quantize.MEDIANCUT).save(dst, optimize=True)
    size = dst.stat().st_size
    print(f"wrote {dst} ({img.width} x {img.height}, {size / 1e3:.0f} kB)")
    if size > MAX_BYTES:
        raise SystemExit(f"{dst} is {size} bytes, more than {MAX_BYTES}")


def main() -> None:
    """Write docs/replay.png and docs/plots.png."""
    html = DOCS / "replay.html"
    if not html.is_file():
        subprocess.run([sys.executable, str(ROOT / "scripts" / "04_replay.py")], check=True)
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


if __name__ == "__main__":
    main()
