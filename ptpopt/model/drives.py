"""Drive data: DC motor plus gearbox, one per actuated joint.

A drive's fields are read from these sources:

1. the standard ROS ``<transmission>`` element of the URDF, for the gear
   ratio (``<mechanicalReduction>``);
2. the ptpopt extension element of the URDF, in the namespace
   :data:`NAMESPACE`::

       <robot name="arm" xmlns:ptpopt="urn:ptpopt:drive">
         <ptpopt:drive joint="joint1" rotor_inertia="6e-7"
                       torque_constant="1.5" resistance="1.5"
                       motor_speed_limit="418.879"/>

3. Drake's ``<drake:rotor_inertia>`` and ``<drake:gear_ratio>`` in a
   transmission's ``<actuator>``, and an SRDF's ``<rotor_params>``
   (Pinocchio's ``loadRotorParameters`` format, ``load_robot(srdf=...)``),
   see :mod:`ptpopt.model.drive_sources`;
4. a TOML sidecar file, for a URDF you cannot or do not want to edit::

       [defaults]            # optional, applied to every actuated joint
       efficiency = 0.9
       [drives.joint1]
       gear_ratio = 120
       rotor_inertia = 6e-7  # [kg m^2], motor side

Precedence, field by field: the sidecar (or a ``drives=`` mapping) is an
explicit override and wins over everything; the ptpopt element, the Drake
tags and the SRDF are of equal standing: where two of them give the same
field of a joint, the values must agree (to 1e-12 relative), else
:class:`DriveError` names the joint, the field and both sources; any of
them wins over ``<mechanicalReduction>``, a ros_control value that many
URDFs leave at a placeholder 1. ``[defaults]`` and ``default_drive=`` fill
only fields that no source gives.

Attribute and key names are the field names of :class:`Drive`. All values
are SI: [kg m^2], [N m/A], [V s/rad], [ohm], [H], [rad/s], [N m], [A], [V].
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._toml import read_toml
from ..exceptions import DriveError, UnknownJointError, URDFError
from .drive_sources import Layer, drake_drive_data, merge_layers, srdf_drive_data

NAMESPACE = "urn:ptpopt:drive"
"""XML namespace of the ``<ptpopt:drive>`` URDF extension element."""


@dataclass(frozen=True)
class Drive:
    """A DC motor with a gearbox driving one joint.

    Attributes:
        gear_ratio: Reduction ``kr`` = motor speed / joint speed, > 0.
        rotor_inertia: ``Im`` in [kg m^2], motor side, about the motor axis.
        torque_constant: ``kt`` in [N m/A].
        resistance: Armature resistance ``Ra`` in [ohm].
        efficiency: Gearbox efficiency ``eta`` in (0, 1] (paper eq. 10).
        back_emf_constant: ``kv`` in [V s/rad]; ``None`` means equal to ``kt``.
        inductance: Armature inductance ``La`` in [H]; 0 neglects it (paper).
        motor_speed_limit: Motor-side speed limit in [rad/s]; the joint-side
            limit is this divided by ``gear_ratio``. ``None``: use the URDF
            joint's ``<limit velocity>``.
        peak_torque: Optional motor-side peak torque in [N m].
        max_current: Optional armature current limit in [A].
        bus_voltage: Optional armature voltage limit in [V].
    """

    gear_ratio: float
    rotor_inertia: float
    torque_constant: float
    resistance: float
    efficiency: float = 1.0
    back_emf_constant: float | None = None
    inductance: float = 0.0
    motor_speed_limit: float | None = None
    peak_torque: float | None = None
    max_current: float | None = None
    bus_voltage: float | None = None

    def __post_init__(self) -> None:
        """Validate the numbers; raise :class:`DriveError` if not physical."""
        positive = ("gear_ratio", "torque_constant")
        nonneg = ("rotor_inertia", "resistance", "inductance")
        optional_positive = (
            "back_emf_constant",
            "motor_speed_limit",
            "peak_torque",
            "max_current",
            "bus_voltage",
        )
        for name in positive + nonneg + optional_positive + ("efficiency",):
            value = getattr(self, name)
            if value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise DriveError(f"{name} must be a number, got {value!r}")
            if not math.isfinite(value):
                raise DriveError(f"{name} must be finite, got {value!r}")
        for name in positive + optional_positive:
            value = getattr(self, name)
            if value is not None and value <= 0:
                raise DriveError(f"{name} must be > 0, got {value!r}")
        for name in nonneg:
            if getattr(self, name) < 0:
                raise DriveError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not 0 < self.efficiency <= 1:
            raise DriveError(f"efficiency must be in (0, 1], got {self.efficiency!r}")

    @property
    def kv(self) -> float:
        """Back-EMF constant in [V s/rad] (``kt`` when not given)."""
        if self.back_emf_constant is None:
            return self.torque_constant
        return self.back_emf_constant

    @property
    def reflected_inertia(self) -> float:
        """Rotor inertia seen at the joint, ``kr^2 Im``, in [kg m^2]."""
        return self.gear_ratio**2 * self.rotor_inertia


FIELDS = tuple(f.name for f in dataclasses.fields(Drive))
REQUIRED = tuple(f.name for f in dataclasses.fields(Drive) if f.default is dataclasses.MISSING)


def drive_from_mapping(joint: str, values: Mapping[str, Any], where: str = "") -> Drive:
    """Build a :class:`Drive` from a mapping of field names to numbers.

    Args:
        joint: Joint name, for error messages.
        values: Field name to value; strings are parsed as floats.
        where: Where the values came from, for error messages.

    Raises:
        DriveError: Unknown key, unparsable number, missing required field or
            non-physical value.
    """
    suffix = f" (from {where})" if where else ""
    unknown = sorted(set(values) - set(FIELDS))
    if unknown:
        raise DriveError(
            f"unknown drive field(s) {', '.join(unknown)}{suffix}; "
            f"valid fields: {', '.join(FIELDS)}",
            joint,
        )
    parsed: dict[str, float] = {}
    for key, value in values.items():
        if isinstance(value, bool):
            raise DriveError(f"{key}={value!r} is not a number{suffix}", joint)
        try:
            parsed[key] = float(value)
        except (TypeError, ValueError, OverflowError):
            raise DriveError(f"{key}={value!r} is not a number{suffix}", joint) from None
    missing = [name for name in REQUIRED if name not in parsed]
    if missing:
        raise DriveError(f"missing drive data: {', '.join(missing)}{suffix}", joint)
    try:
        return Drive(**parsed)
    except DriveError as err:
        raise DriveError(f"{err}{suffix}", joint) from None


def read_sidecar(path: str | Path) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Read a TOML drive sidecar file.

    Args:
        path: Path of the TOML file.

    Returns:
        ``(per_joint, defaults)``: the ``[drives.<joint>]`` tables and the
        ``[defaults]`` table (empty if absent).

    Raises:
        DriveError: Missing file, bad TOML, or an unexpected layout.
    """
    path = Path(path)
    data = read_toml(path, "drive file", DriveError)
    extra = sorted(set(data) - {"drives", "defaults", "meta"})
    if extra:
        raise DriveError(
            f"drive file {path}: unexpected table(s) {', '.join(extra)}; "
            "expected [defaults], [drives.<joint>] and optionally [meta]"
        )
    drives = data.get("drives", {})
    defaults = data.get("defaults", {})
    if not isinstance(drives, dict) or not all(isinstance(v, dict) for v in drives.values()):
        raise DriveError(f"drive file {path}: [drives] must hold one table per joint")
    if not isinstance(defaults, dict):
        raise DriveError(f"drive file {path}: [defaults] must be a table")
    return {str(k): dict(v) for k, v in drives.items()}, dict(defaults)


def _fields(drive: Drive) -> dict[str, Any]:
    """The fields of ``drive`` that are set, as a mapping."""
    names = drive.__dataclass_fields__
    return {k: getattr(drive, k) for k in names if getattr(drive, k) is not None}


def urdf_drive_data(
    root: Any, actuated: list[str], lock: Mapping[str, float], where: str
) -> tuple[dict[str, dict[str, Any]], list[Layer]]:
    """Drive fields per actuated joint from the URDF, which loses them.

    Reads ``<transmission>`` (``mechanicalReduction`` as ``gear_ratio``, and
    Drake's tags), then ``<ptpopt:drive>`` elements; removes the
    transmissions and every element of the ptpopt namespace from ``root``
    (Pinocchio does not know them).

    Returns:
        ``(reductions, layers)``: the ``<mechanicalReduction>`` gear ratios
        (the lowest-ranked source) and the layers of equal standing (the
        ptpopt elements, the Drake tags).

    Raises:
        URDFError: A reduction that is not a number, a drive without joint,
            bad Drake tags (:func:`ptpopt.model.drive_sources.drake_drive_data`).
        UnknownJointError: A drive for a joint that is not actuated.
    """
    joint_names = [j.get("name") for j in root.findall("joint")]
    drake = drake_drive_data(root, joint_names, actuated, where)
    ros: dict[str, dict[str, Any]] = {n: {} for n in actuated}
    for tr in root.findall("transmission"):
        for tj in tr.findall("joint"):
            jname = tj.get("name")
            reds = tr.findall(".//mechanicalReduction")
            if jname in ros and reds:
                try:
                    # the sign only gives the motor's direction (e.g. TIAGo's arm_6)
                    ros[jname]["gear_ratio"] = abs(float(reds[0].text))
                except (TypeError, ValueError):
                    raise URDFError(
                        f"transmission of joint {jname!r}: mechanicalReduction "
                        f"{reds[0].text!r} is not a number",
                        where,
                    ) from None
        root.remove(tr)
    ext: dict[str, dict[str, Any]] = {}
    for el in root.findall(f"{{{NAMESPACE}}}drive"):
        jname = el.get("joint")
        if jname is None:
            raise URDFError("a <ptpopt:drive> element has no joint attribute", where)
        if jname not in ros:
            if jname in lock:
                continue
            raise UnknownJointError(jname, actuated)
        ext.setdefault(jname, {}).update({k: v for k, v in el.attrib.items() if k != "joint"})
    for el in root:
        if isinstance(el.tag, str) and el.tag.startswith(f"{{{NAMESPACE}}}"):
            root.remove(el)
    layers: list[Layer] = [(f"<ptpopt:drive> in {where}", ext), (f"Drake's tags in {where}", drake)]
    return ros, layers


def _external_drive_data(
    raw: dict[str, dict[str, Any]],
    drives: Any,
    lock: Mapping[str, float],
    actuated: list[str],
) -> tuple[dict[str, Any], str | None]:
    """Merge a sidecar or mapping over ``raw``; returns ``(defaults, source)``."""
    defaults: dict[str, Any] = {}
    source = None
    if isinstance(drives, (str, os.PathLike)):
        per_joint, defaults = read_sidecar(drives)
        source = f"{os.fspath(drives)}"
        for jname, values in per_joint.items():
            if jname not in raw:
                if jname in lock:
                    continue
                raise UnknownJointError(jname, actuated)
            raw[jname].update(values)
    elif drives is not None:
        source = "the drives mapping"
        for jname, value in drives.items():
            if jname not in raw:
                raise UnknownJointError(jname, actuated)
            if isinstance(value, Drive):
                raw[jname] = _fields(value)
            else:
                raw[jname].update(value)
    return defaults, source


def collect_drives(
    root: Any,
    actuated: list[str],
    lock: Mapping[str, float],
    drives: Any,
    default_drive: Any,
    where: str,
    srdf: str | os.PathLike[str] | None = None,
) -> dict[str, Drive]:
    """The :class:`Drive` of every actuated joint, by the precedence of the module doc.

    Args:
        root: The URDF tree (drive elements are removed from it).
        actuated: The actuated joints.
        lock: Locked joints (their drive data is ignored).
        drives: A sidecar path, a mapping joint -> :class:`Drive` or fields,
            or ``None``.
        default_drive: Fallback fields (or a :class:`Drive`) for joints with
            none, or ``None``.
        where: The URDF's path, for messages.
        srdf: An SRDF whose ``<rotor_params>`` give rotor inertias and gear
            ratios, or ``None``.

    Raises:
        DriveError: A joint with no drive data, non-physical data, or two
            sources of equal standing that disagree.
        UnknownJointError: Drive data for a joint that is not actuated.
        URDFError: A bad SRDF or bad Drake tags.
    """
    joint_names = [j.get("name") for j in root.findall("joint")]
    raw, layers = urdf_drive_data(root, actuated, lock, where)
    if srdf is not None:
        layers.append(
            (f"<rotor_params> in {os.fspath(srdf)}", srdf_drive_data(srdf, joint_names, actuated))
        )
    merged, labels = merge_layers(actuated, layers)
    for jname in actuated:
        if raw[jname]:
            labels[jname].insert(0, f"<mechanicalReduction> in {where}")
        raw[jname].update(merged[jname])
    defaults, override = _external_drive_data(raw, drives, lock, actuated)
    if isinstance(default_drive, Drive):
        default_drive = _fields(default_drive)
    if default_drive is not None:
        defaults = {**defaults, **default_drive}
    drive_objs: dict[str, Drive] = {}
    for jname in actuated:
        values = raw[jname]
        if not values and not defaults:
            raise DriveError(
                "no drive data (add a <ptpopt:drive> element or a <transmission>, "
                "pass drives=<sidecar.toml>, or opt into default_drive=...)",
                jname,
            )
        source = ", ".join(labels[jname] + ([override] if override else [])) or where
        drive_objs[jname] = drive_from_mapping(jname, {**defaults, **values}, source)
    return drive_objs
