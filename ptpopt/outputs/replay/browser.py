"""Screenshots of a replay page with a headless, network-less Chromium."""

from __future__ import annotations

import os
from pathlib import Path

from ...exceptions import PtpoptError

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable", "chrome")
"""Browser executables tried by :func:`find_browser`, in order."""

BROWSER_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--enable-unsafe-swiftshader",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--proxy-server=127.0.0.1:9",
)
"""Flags of the headless, network-less browser run by :func:`screenshot`."""


def find_browser() -> str | None:
    """Path of a Chromium-family browser on ``PATH``, or ``None``."""
    import shutil

    for name in BROWSERS:
        found = shutil.which(name)
        if found:
            return found
    return None


def screenshot(
    html_path: str | os.PathLike[str],
    png_path: str | os.PathLike[str],
    *,
    time: float | None = None,
    size: tuple[int, int] = (1280, 720),
    controls: bool = True,
    budget: float = 3.0,
    browser: str | None = None,
) -> Path:
    """Screenshot a replay page with headless Chromium, without network.

    Args:
        html_path: A page written by :func:`replay_html` or
            :func:`replay_html_cases`.
        png_path: Output PNG file.
        time: Motion time in [s] to pause the animation at; ``None`` lets
            it play for ``budget`` seconds of virtual time.
        size: Window ``(width, height)`` in [px].
        controls: Show meshcat's controls panel.
        budget: Virtual time in [s] the page runs before the shot.
        browser: Browser executable; default :func:`find_browser`.

    Returns:
        ``png_path``.

    Raises:
        PtpoptError: No browser, or the browser failed to write the PNG.
    """
    import subprocess
    import tempfile

    exe = browser or find_browser()
    if exe is None:
        raise PtpoptError(
            f"no Chromium browser found (tried {', '.join(BROWSERS)}); "
            "install one, e.g. apt-get install -y chromium"
        )
    out = Path(png_path).resolve()
    out.parent.mkdir(parents=True, exist_ok=True)
    frag = [] if time is None else [f"t={float(time):g}"]
    if not controls:
        frag.append("controls=0")
    url = Path(html_path).resolve().as_uri() + ("#" + "&".join(frag) if frag else "")
    with tempfile.TemporaryDirectory() as profile:
        cmd = [
            exe,
            *BROWSER_FLAGS,
            f"--user-data-dir={profile}",
            f"--window-size={int(size[0])},{int(size[1])}",
            f"--virtual-time-budget={int(budget * 1000)}",
            f"--screenshot={out}",
            url,
        ]
        try:
            run = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        except (OSError, subprocess.TimeoutExpired) as err:
            raise PtpoptError(f"browser failed: {err}") from None
    if not out.is_file():
        raise PtpoptError(f"the browser wrote no screenshot: {run.stderr[-500:]}")
    return out
