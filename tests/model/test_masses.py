"""URDFs without mass: refused, unless the massless links are accepted.

The failing case: MoveIt's ``panda.urdf`` (and ``fanuc.urdf``, the ABB
IRB2400 of moveit_resources) carry meshes but no ``<inertial>``; ptpopt
used to report energies from the rotor inertia alone, with exit 0. The
stand-in is the bundled ``planar_2r`` with ``<inertial>`` elements removed.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import ptpopt
from ptpopt.exceptions import URDFError

from ..cli_run import one_error_line
from ..cli_run import ptpopt as run_cli

ROBOTS = Path(__file__).resolve().parents[2] / "robots"


def without_inertial(links: tuple[str, ...]) -> str:
    """The bundled 2R arm's URDF with the ``<inertial>`` of ``links`` removed."""
    text = (ROBOTS / "planar_2r.urdf").read_text()
    for name in links:
        text, n = re.subn(
            rf'(<link name="{name}">\s*)<inertial>.*?</inertial>', r"\1", text, flags=re.DOTALL
        )
        assert n == 1, name
    return text


def write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "arm.urdf"
    path.write_text(text)
    return path


def test_link_with_geometry_but_no_inertial_is_refused_by_name(tmp_path):
    path = write(tmp_path, without_inertial(("link2",)))
    with pytest.raises(URDFError, match=r"no <inertial>: link2;.*allow_massless") as err:
        ptpopt.load_robot(path)
    assert "link1" not in str(err.value)


def test_allow_massless_loads_it_without_that_link_s_mass(tmp_path):
    path = write(tmp_path, without_inertial(("link2",)))
    robot = ptpopt.load_robot(path, allow_massless=True)
    full = ptpopt.load_robot("planar_2r")
    q = [0.3, 0.4]
    # link2's 10 kg at 0.1 m are gone: the shoulder's gravity torque drops
    assert abs(robot.gravity_torque(q)[1]) < 1e-9 < abs(full.gravity_torque(q)[1])
    assert robot.load_options["allow_massless"] is True


def test_no_mass_at_all_is_refused_even_when_massless_links_are_allowed(tmp_path):
    path = write(tmp_path, without_inertial(("link1", "link2")))
    for allow in (False, True):
        with pytest.raises(URDFError, match="have no mass at all"):
            ptpopt.load_robot(path, allow_massless=allow)


def test_frames_without_geometry_and_a_fixed_base_without_inertial_are_fine():
    # planar_2r's base_link has a visual but no <inertial> (it does not move),
    # its tool link has neither; the UR arms' ee_link has mass 0: all load.
    for name in ("planar_2r", "ur5"):
        ptpopt.load_robot(name)


def test_cli_refuses_in_one_line_and_accepts_with_allow_massless(tmp_path):
    path = write(tmp_path, without_inertial(("link2",)))
    line = one_error_line(run_cli("info", str(path)))
    assert "link2" in line and "--allow-massless" in line
    ok = run_cli("info", str(path), "--allow-massless")
    assert ok.returncode == 0, ok.stderr
