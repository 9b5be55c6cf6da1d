"""What the CLI's figures and replay look like: labels that do not overlap, a
legend that meshcat's controls panel does not cover."""

from __future__ import annotations

import re

import pytest

from ptpopt.outputs import plots, replay

from ..conftest import require

LONG_LABELS = [
    f"case ({k}) {elbow}, gravity {g}, piecewise-linear"
    for k, elbow, g in (("a", "righty", "on"), ("b", "righty", "off"), ("c", "lefty", "on"),
                        ("d", "lefty", "off"))
]  # fmt: skip
"""The labels ``ptpopt paper --law piecewise-linear --plots`` gives the cases."""


@pytest.fixture(scope="module")
def four_cases(arm):
    import ptpopt

    res = ptpopt.optimize(arm, [-0.68, 1.91], [1.07, 1.32])
    return [(label, arm, res) for label in LONG_LABELS]


def test_case_labels_under_the_bars_do_not_overlap(four_cases, tmp_path, monkeypatch):
    require("matplotlib")
    boxes: dict[str, list] = {}
    save = plots._save

    def spy(plt, fig, path):
        if path.name == "cases_energy.png":
            fig.canvas.draw()
            renderer = fig.canvas.get_renderer()
            ax = fig.axes[0]
            boxes["ticks"] = [t.get_window_extent(renderer) for t in ax.get_xticklabels()]
            boxes["figure"] = fig.bbox
        return save(plt, fig, path)

    monkeypatch.setattr(plots, "_save", spy)
    # only the comparison is looked at here: each case's own figures (16 PNGs, 16 of
    # the 19 s this test took) are tests/outputs/test_plots.py's
    monkeypatch.setattr(plots, "write_plots", lambda *args, **kwargs: [])
    plots.write_plots_cases(four_cases, tmp_path)
    ticks = boxes["ticks"]
    assert len(ticks) == 4
    for left, right in zip(ticks, ticks[1:]):
        assert left.x1 < right.x0, (left, right)  # a gap between neighbours
    fig = boxes["figure"]
    assert all(fig.x0 <= b.x0 and b.x1 <= fig.x1 and b.y0 >= fig.y0 for b in ticks)


def test_replay_legend_ends_left_of_the_controls_panel_at_800x600(four_cases, tmp_path):
    require("meshcat")
    page = replay.replay_html_cases(four_cases, tmp_path / "r.html").read_text()
    rule = re.search(r"#ptpopt-legend \{([^}]*)\}", page).group(1)
    left = float(re.search(r"left:\s*(\d+)px", rule).group(1))
    clear = float(re.search(r"max-width:\s*calc\(100vw - (\d+)px\)", rule).group(1))
    assert "box-sizing: border-box" in rule  # max-width includes the padding
    width = 800
    legend_right = left + (width - clear)
    panel_left = width - 245  # dat.gui's default width, at right: 0 in meshcat's viewer
    assert legend_right < panel_left - 10, (legend_right, panel_left)
    assert "top:" in rule and "right:" not in rule  # it stays at the top left
