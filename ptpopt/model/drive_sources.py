"""Drive data written for other tools: Drake's URDF tags, Pinocchio's SRDF rotor parameters.

Both give a joint's rotor inertia (motor side, [kg m^2]; [kg] for a
prismatic joint) and its gear ratio (motor speed / joint speed; [rad/m] for
a prismatic joint), the same quantities as :class:`ptpopt.model.drives.Drive`'s
``rotor_inertia`` and ``gear_ratio``: both tools reflect ``gear_ratio**2 *
rotor_inertia`` to the joint.

**Drake** (``multibody/parsing/detail_urdf_parser.cc``, ``ParseTransmission``)
reads two children of a transmission's ``<actuator>``, each with a ``value``
attribute, for the joint named by the transmission's first ``<joint>``::

    <robot name="arm" xmlns:drake="http://drake.mit.edu">
      <transmission name="t1">
        <type>transmission_interface/SimpleTransmission</type>
        <joint name="joint1"/>
        <actuator name="motor1">
          <drake:rotor_inertia value="6e-7"/>
          <drake:gear_ratio value="120"/>
        </actuator>
      </transmission>

Drake matches the qualified name ``drake:...``; ptpopt accepts the elements
under the prefix ``drake`` or in the namespace :data:`DRAKE_NAMESPACE`
(which Drake's documentation asks URDFs to declare). Drake ignores a
transmission whose type is not a ``SimpleTransmission``; ptpopt refuses one
that carries Drake tags rather than drop them silently.

**Pinocchio** (``pin.loadRotorParameters(model, srdf)``,
``src/parsers/srdf/srdf.hxx``) reads the first ``<rotor_params>`` element
of an SRDF; ``mass`` is the rotor inertia, not a mass::

    <robot name="arm">
      <rotor_params>
        <joint name="joint1" mass="6e-7" gear_ratio="120"/>
      </rotor_params>
    </robot>

Pinocchio skips joints its model lacks; ptpopt reports a name the URDF
does not have (a mismatched file) and skips only locked joints.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from lxml import etree

from ..exceptions import DriveError, UnknownJointError, URDFError

DRAKE_NAMESPACE = "http://drake.mit.edu"
"""The XML namespace Drake's documentation declares for its ``drake:`` prefix."""

DRAKE_FIELDS = {"rotor_inertia": "rotor_inertia", "gear_ratio": "gear_ratio"}
"""Drake's ``<actuator>`` children read by ptpopt -> :class:`Drive` field."""

SRDF_FIELDS = {"mass": "rotor_inertia", "gear_ratio": "gear_ratio"}
"""Attributes of ``<rotor_params><joint>`` -> :class:`Drive` field (``mass`` is Im)."""

SAME_VALUE_RTOL = 1e-12
"""Two sources agree on a field when their numbers match to this relative tolerance."""

Layer = tuple[str, Mapping[str, Mapping[str, Any]]]
"""A source of drive data: ``(label for messages, joint -> field -> value)``."""


def _number(text: str | None, what: str, where: str) -> str:
    try:
        value = float(text)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise URDFError(f"{what}: {text!r} is not a number", where) from None
    if not math.isfinite(value):
        raise URDFError(f"{what}: {text!r} is not finite", where)
    return str(text)


def _is_drake(el: Any) -> bool:
    if not isinstance(el.tag, str):
        return False
    return etree.QName(el).namespace == DRAKE_NAMESPACE or el.prefix == "drake"


def _drake_tags(actuator: Any, where: str) -> dict[str, str]:
    """``{field: value}`` of the Drake tags ptpopt reads in one ``<actuator>``."""
    out: dict[str, str] = {}
    for el in actuator:
        local = etree.QName(el).localname if _is_drake(el) else None
        if local not in DRAKE_FIELDS:
            continue
        what = f"<drake:{local}> of actuator {actuator.get('name')!r}"
        if el.get("value") is None:
            raise URDFError(f"{what} has no value attribute", where)
        out[DRAKE_FIELDS[local]] = _number(el.get("value"), what, where)
    return out


def _transmission_type(tr: Any) -> str:
    node = tr.find("type")
    if node is not None:
        return (node.text or "").strip()
    return tr.get("type", "")


def drake_drive_data(
    root: Any, joint_names: Sequence[str], actuated: Sequence[str], where: str
) -> dict[str, dict[str, str]]:
    """Rotor inertia and gear ratio from Drake's tags in the URDF's transmissions.

    Args:
        root: The URDF's root element (not modified).
        joint_names: Every joint of the URDF.
        actuated: The robot's joints; Drake tags of other joints (locked,
            fixed) are ignored, as Drake skips fixed joints.
        where: The URDF's path, for messages.

    Raises:
        URDFError: A tag without a number ``value``, tags in a transmission
            that is not a ``SimpleTransmission`` or that names no joint, or
            two transmissions with tags for one joint.
        UnknownJointError: Tags for a joint the URDF does not have.
    """
    out: dict[str, dict[str, str]] = {}
    for tr in root.findall("transmission"):
        tags: dict[str, str] = {}
        for actuator in tr.findall("actuator")[:1]:  # Drake reads the first one
            tags = _drake_tags(actuator, where)
        if not tags:
            continue
        name = tr.get("name")
        kind = _transmission_type(tr)
        if "SimpleTransmission" not in kind:
            raise URDFError(
                f"transmission {name!r} has Drake tags but type {kind!r}: Drake reads them "
                "only in a transmission_interface/SimpleTransmission",
                where,
            )
        joint = tr.find("joint")
        jname = joint.get("name") if joint is not None else None
        if jname is None:
            raise URDFError(f"transmission {name!r} has Drake tags but no <joint name=...>", where)
        if jname not in joint_names:
            raise UnknownJointError(jname, actuated, f"{where}: transmission {name!r}")
        if jname not in actuated:
            continue
        if jname in out:
            raise URDFError(f"joint {jname!r} has Drake tags in two transmissions", where)
        out[jname] = tags
    return out


def srdf_drive_data(
    path: str | Path, joint_names: Sequence[str], actuated: Sequence[str]
) -> dict[str, dict[str, str]]:
    """Rotor inertia and gear ratio from an SRDF's ``<rotor_params>`` (Pinocchio's format).

    Args:
        path: The SRDF file.
        joint_names: Every joint of the URDF.
        actuated: The robot's joints; entries of other joints (locked) are
            ignored.

    Raises:
        URDFError: The file is missing or not XML, has no ``<rotor_params>``
            or more than one (Pinocchio reads only the first), or a
            ``<joint>`` lacks ``name``, ``mass`` or ``gear_ratio`` (Pinocchio
            requires all three), names a joint twice or has a bad number.
        UnknownJointError: An entry for a joint the URDF does not have.
    """
    where = str(path)
    if not Path(path).is_file():
        raise URDFError("SRDF file not found", where)
    try:
        root = etree.parse(where, etree.XMLParser(remove_comments=True)).getroot()
    except OSError as err:
        raise URDFError(f"cannot read SRDF: {err}", where) from None
    except etree.XMLSyntaxError as err:
        raise URDFError(f"malformed SRDF: {err}", where) from None
    blocks = root.findall("rotor_params") if root.tag == "robot" else []
    if len(blocks) != 1:
        found = "no <rotor_params> element" if not blocks else "more than one <rotor_params>"
        raise URDFError(
            f"{found} in the SRDF (Pinocchio's loadRotorParameters reads exactly one: "
            '<robot><rotor_params><joint name="..." mass="ROTOR_INERTIA" gear_ratio="..."/>)',
            where,
        )
    out: dict[str, dict[str, str]] = {}
    for el in blocks[0].findall("joint"):
        jname = el.get("name")
        missing = [a for a in ("name", *SRDF_FIELDS) if el.get(a) is None]
        if missing:
            raise URDFError(
                f"<rotor_params><joint name={jname!r}> lacks {', '.join(missing)}", where
            )
        if jname not in joint_names:
            raise UnknownJointError(jname, actuated, f"{where}: <rotor_params>")
        if jname in out:
            raise URDFError(f"<rotor_params> names joint {jname!r} twice", where)
        values = {
            field: _number(el.get(attr), f"<rotor_params> joint {jname!r} {attr}", where)
            for attr, field in SRDF_FIELDS.items()
        }
        if jname in actuated:
            out[jname] = values
    return out


def _same(a: Any, b: Any) -> bool:
    try:
        return math.isclose(float(a), float(b), rel_tol=SAME_VALUE_RTOL, abs_tol=0.0)
    except (TypeError, ValueError):
        return str(a) == str(b)


def merge_layers(
    actuated: Sequence[str], layers: Sequence[Layer]
) -> tuple[dict[str, dict[str, Any]], dict[str, list[str]], dict[str, dict[str, str]]]:
    """Merge sources of equal standing field by field; they must agree where they overlap.

    Returns:
        ``(values, labels, origin)``: joint -> field -> value, joint -> the
        labels of the sources that gave that joint something, and joint ->
        field -> the label of the first source that gave it.

    Raises:
        DriveError: Two sources give one field of one joint different values
            (beyond :data:`SAME_VALUE_RTOL`); the message names the joint, the
            field, both values and both sources.
    """
    values: dict[str, dict[str, Any]] = {j: {} for j in actuated}
    origin: dict[str, dict[str, str]] = {j: {} for j in actuated}
    labels: dict[str, list[str]] = {j: [] for j in actuated}
    for label, data in layers:
        for jname, fields in data.items():
            for key, value in fields.items():
                if key in values[jname] and not _same(values[jname][key], value):
                    raise DriveError(
                        f"{key} is given twice with different values: "
                        f"{values[jname][key]} by {origin[jname][key]} and {value} by {label}; "
                        "give it once, or override it with drives=<sidecar.toml>",
                        jname,
                    )
                values[jname].setdefault(key, value)
                origin[jname].setdefault(key, label)
            if fields and label not in labels[jname]:
                labels[jname].append(label)
    return values, labels, origin
