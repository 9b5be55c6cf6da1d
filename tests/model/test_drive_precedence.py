"""Every pair of drive-data sources, for one field: which wins, and the source it records.

The rule (``ptpopt.model.drives``): 1 the sidecar's ``[drives.<joint>]``;
2 ``<ptpopt:drive>``, Drake's tags and an SRDF, peers that must agree;
3 ``default_drive=`` over the sidecar's ``[defaults]``; 4 the URDF's
``<mechanicalReduction>`` (and ``<dynamics>``). What the user typed beats
what a file guessed.
"""

from __future__ import annotations

import itertools
import re

import pytest

import ptpopt
from ptpopt.exceptions import DriveError
from ptpopt.model.library import robots_dir

RANK = {"sidecar": 1, "ptpopt": 2, "drake": 2, "default_drive": 3, "defaults": 3, "reduction": 4}
VALUE = {"sidecar": 11.0, "ptpopt": 22.0, "drake": 33.0, "defaults": 44.0, "default_drive": 55.0,
         "reduction": 66.0}  # fmt: skip
SOURCE = {  # a piece of the source text each winner records
    "sidecar": "user file",
    "ptpopt": "<ptpopt:drive>",
    "drake": "Drake",
    "defaults": "user file",
    "default_drive": "default_drive",
    "reduction": "mechanicalReduction",
}


def _robot(tmp_path, given: tuple[str, ...]):
    """The bundled 2R arm with joint 1's gear ratio given by exactly the sources ``given``."""
    text = (robots_dir() / "planar_2r.urdf").read_text()
    old = '<actuator name="motor1"><mechanicalReduction>120</mechanicalReduction></actuator>'
    assert old in text
    inner = ""
    if "reduction" in given:
        inner += f"<mechanicalReduction>{VALUE['reduction']:g}</mechanicalReduction>"
    if "drake" in given:
        inner += (
            f'<drake:rotor_inertia value="6e-7"/><drake:gear_ratio value="{VALUE["drake"]:g}"/>'
        )
    text = text.replace(old, f'<actuator name="motor1">{inner}</actuator>')
    ns = 'xmlns:ptpopt="urn:ptpopt:drive"'
    text = text.replace(ns, f'{ns} xmlns:drake="http://drake.mit.edu"')
    if "ptpopt" in given:
        attr = f' gear_ratio="{VALUE["ptpopt"]:g}"'
        text, n = re.subn(r'(<ptpopt:drive joint="joint1")', rf"\1{attr}", text)
        assert n == 1
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    side = ""
    if "defaults" in given:
        side += f"[defaults]\ngear_ratio = {VALUE['defaults']}\n"
    if "sidecar" in given:
        side += f"[drives.joint1]\ngear_ratio = {VALUE['sidecar']}\n"
    drives = None
    if side:
        drives = tmp_path / "drives.toml"
        drives.write_text(side)
    default = {"gear_ratio": VALUE["default_drive"]} if "default_drive" in given else None
    return ptpopt.load_robot(urdf, drives=drives, default_drive=default)


@pytest.mark.parametrize("pair", list(itertools.combinations(RANK, 2)), ids="-".join)
def test_every_pair_of_sources(tmp_path, pair):
    a, b = pair
    if RANK[a] == RANK[b] == 2:  # peers that disagree: an error naming both
        with pytest.raises(DriveError, match="gear_ratio") as err:
            _robot(tmp_path, pair)
        assert "ptpopt:drive" in str(err.value) and "Drake" in str(err.value)
        return
    # of two rank-3 sources the call's default_drive wins over the file's [defaults]
    winner = "default_drive" if RANK[a] == RANK[b] == 3 else min(pair, key=RANK.__getitem__)
    d = _robot(tmp_path, pair).drives["joint1"]
    assert d.gear_ratio == VALUE[winner], (pair, d.gear_ratio, d.source("gear_ratio"))
    assert SOURCE[winner] in d.source("gear_ratio"), d.source("gear_ratio")
    if RANK[winner] == 3 and "reduction" in pair:  # it says what it replaced
        assert "over URDF <transmission> mechanicalReduction = 66" in d.source("gear_ratio")


@pytest.mark.parametrize("one", list(RANK))
def test_each_source_alone(tmp_path, one):
    d = _robot(tmp_path, (one,)).drives["joint1"]
    assert d.gear_ratio == VALUE[one] and SOURCE[one] in d.source("gear_ratio")
