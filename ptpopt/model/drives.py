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
:class:`DriveError` names the joint, the field and both sources; ``[defaults]``
and ``default_drive=`` come next: what the user typed beats what a file
guessed. Lowest are the URDF's ``<mechanicalReduction>`` (a ros_control
value that many URDFs leave at a placeholder 1) and its joints'
``<dynamics damping friction>`` (read as ``viscous_friction`` and
``coulomb_friction``; often a simulator's placeholder):

===============================================  ============
source                                           rank
===============================================  ============
sidecar ``[drives.<joint>]`` / ``drives=``       1 (wins)
``<ptpopt:drive>``, Drake's tags, SRDF           2 (must agree)
sidecar ``[defaults]`` / ``default_drive=``      3
``<mechanicalReduction>``, ``<dynamics>``        4
===============================================  ============

A rank-3 value that replaces a rank-4 one says so in its source.

Attribute and key names are the field names of :class:`Drive`. All values
are SI: [kg m^2], [N m/A], [V s/rad], [ohm], [H], [rad/s], [N m], [A], [V].

Where each number comes from. A sidecar may say where each number comes
from, in optional ``sources`` tables of strings (a publication, a data
sheet, a public model file, or the word ``illustrative``)::

    [sources]                  # file level, per field, for every joint
    default = "illustrative"   # any field not named here
    peak_torque = "UR max joint torque (...) / (gear_ratio * efficiency)"
    [defaults.sources]         # for the values of [defaults]
    efficiency = "illustrative"
    [drives.joint1.sources]    # one joint's own values
    gear_ratio = "data sheet XY-100, p. 3"

A value from ``[drives.<joint>]`` takes its source from
``[drives.<joint>.sources]``, then ``[sources]`` (the field, then
``default``); a value from ``[defaults]`` from ``[defaults.sources]``, then
``[sources]``. A sidecar without sources (every file written before them)
loads as before, each of its values sourced ``"user file <path>"``. Values
from the URDF are sourced ``"URDF <path>: <transmission>"`` or
``"URDF <path>: <ptpopt:drive>"``. :attr:`Drive.sources` keeps the result.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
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
        viscous_friction: ``b`` in [N m s/rad], joint side: the motor also
            supplies ``b qdot``. Default 0 (no data).
        coulomb_friction: ``c`` in [N m], joint side: the motor also supplies
            ``c sign(qdot)`` (0 at rest). Default 0 (no data).
        sigmoid_friction: ``phi1`` in [N m] of Gaz et al.'s smooth friction
            ``phi1 / (1 + exp(-phi2 (qdot + phi3))) - phi1 / (1 + exp(-phi2 phi3))``
            (RA-L 2019), joint side, added to the terms above; 0 turns it off.
        sigmoid_slope: ``phi2`` in [s/rad] of that form, >= 0.
        sigmoid_offset: ``phi3`` in [rad/s] of that form.
        sources: Where each set field's value comes from, by field name (a
            publication, data sheet, model file, ``"illustrative"``, or
            ``"user file <path>"``; see the module docstring). Not compared
            nor hashed: two drives with the same numbers are equal.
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
    viscous_friction: float = 0.0
    coulomb_friction: float = 0.0
    sigmoid_friction: float = 0.0
    sigmoid_slope: float = 0.0
    sigmoid_offset: float = 0.0
    sources: Mapping[str, str] = field(default_factory=dict, compare=False, repr=False)

    def __post_init__(self) -> None:
        """Validate the numbers; raise :class:`DriveError` if not physical."""
        _check_sources(self.sources, "sources")
        object.__setattr__(self, "sources", dict(self.sources))  # a copy the caller cannot edit
        positive = ("gear_ratio", "torque_constant")
        nonneg = (
            "rotor_inertia",
            "resistance",
            "inductance",
            "viscous_friction",
            "coulomb_friction",
            "sigmoid_friction",
            "sigmoid_slope",
        )
        optional_positive = (
            "back_emf_constant",
            "motor_speed_limit",
            "peak_torque",
            "max_current",
            "bus_voltage",
        )
        for name in positive + nonneg + optional_positive + ("efficiency", "sigmoid_offset"):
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

    @property
    def joint_peak_torque(self) -> float | None:
        """``peak_torque`` seen at the joint, ``peak_torque * kr * eta``, in [N m].

        The motor torque is ``tau / (eta kr)`` (paper eq. 10), so this is the
        joint torque at which the motor reaches ``peak_torque`` (rotor
        inertia aside); ``None`` without a ``peak_torque``.
        """
        if self.peak_torque is None:
            return None
        return self.peak_torque * self.gear_ratio * self.efficiency

    @property
    def has_friction(self) -> bool:
        """Whether any friction term is non-zero."""
        return bool(self.viscous_friction or self.coulomb_friction or self.sigmoid_friction)

    def source(self, name: str) -> str:
        """Where field ``name``'s value comes from (``""`` when not recorded)."""
        return self.sources.get(name, "")


FIELDS = tuple(f.name for f in dataclasses.fields(Drive) if f.name != "sources")
"""The numeric fields of :class:`Drive` (the keys of a drive table)."""
REQUIRED = tuple(
    f.name
    for f in dataclasses.fields(Drive)
    if f.default is dataclasses.MISSING and f.name in FIELDS
)
UNITS = {
    "gear_ratio": "1 (motor speed / joint speed)",
    "rotor_inertia": "kg m^2, motor side",
    "torque_constant": "N m/A",
    "resistance": "ohm",
    "efficiency": "1",
    "back_emf_constant": "V s/rad",
    "inductance": "H",
    "motor_speed_limit": "rad/s, motor side",
    "peak_torque": "N m, motor side",
    "max_current": "A",
    "bus_voltage": "V",
    "viscous_friction": "N m s/rad, joint side",
    "coulomb_friction": "N m, joint side",
    "sigmoid_friction": "N m, joint side",
    "sigmoid_slope": "s/rad",
    "sigmoid_offset": "rad/s",
}
"""The unit of each field of :class:`Drive`."""
ILLUSTRATIVE = "illustrative"
"""The source of a number that is not from a publication, data sheet or model file."""
DEFAULT_SOURCE = "ptpopt default (Drive field default, not given)"
"""The source of a field left at its default (``efficiency`` 1, ``inductance`` 0)."""
FRICTION_FIELDS = (
    "viscous_friction",
    "coulomb_friction",
    "sigmoid_friction",
    "sigmoid_slope",
    "sigmoid_offset",
)
"""The friction fields of :class:`Drive` (all default to 0: no friction data)."""
SOURCE_DEFAULT_KEY = "default"
"""Key of a ``[sources]`` table for every field it does not name."""


def _check_sources(sources: Any, where: str, default_key: bool = False) -> None:
    """Raise :class:`DriveError` unless ``sources`` maps field names to non-empty strings."""
    if not isinstance(sources, Mapping):
        raise DriveError(f"{where} must be a table of strings, got {sources!r}")
    valid = (*FIELDS, SOURCE_DEFAULT_KEY) if default_key else FIELDS
    for key, value in sources.items():
        if key not in valid:
            raise DriveError(
                f"{where}: {key!r} is not a drive field; valid keys: {', '.join(valid)}"
            )
        if not isinstance(value, str) or not value.strip():
            raise DriveError(f"{where}: the source of {key} must be a non-empty string")


def drive_rows(drive: Drive) -> list[tuple[str, float, str, str]]:
    """``(field, value, unit, source)`` of each set field of ``drive``, in field order."""
    rows = []
    for name in FIELDS:
        value = getattr(drive, name)
        if name.startswith("sigmoid_") and not drive.sigmoid_friction:
            continue  # the smooth form is off: its three numbers say nothing
        if value is not None:
            rows.append((name, float(value), UNITS[name], drive.source(name)))
    return rows


def drive_from_mapping(
    joint: str,
    values: Mapping[str, Any],
    where: str = "",
    sources: Mapping[str, str] | None = None,
) -> Drive:
    """Build a :class:`Drive` from a mapping of field names to numbers.

    Args:
        joint: Joint name, for error messages.
        values: Field name to value; strings are parsed as floats.
        where: Where the values came from, for error messages.
        sources: Where each value comes from, by field name (kept in
            :attr:`Drive.sources`); fields it does not name get ``where``.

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
    given = dict(sources or {})
    src = {k: given.get(k) or (where or "not recorded") for k in parsed}
    for f in dataclasses.fields(Drive):  # numbers nobody gave: the field's default
        if f.name in FIELDS and f.name not in parsed and f.default is not None:
            src[f.name] = DEFAULT_SOURCE
    try:
        return Drive(**parsed, sources=src)
    except DriveError as err:
        raise DriveError(f"{err}{suffix}", joint) from None


@dataclass(frozen=True)
class Sidecar:
    """A TOML drive sidecar file, read (see the module docstring).

    Attributes:
        path: The file.
        drives: The ``[drives.<joint>]`` tables (without their ``sources``).
        defaults: The ``[defaults]`` table (without its ``sources``).
        sources: Per joint of ``drives``, the source of each of its values.
        default_sources: The source of each value of ``defaults``.
    """

    path: Path
    drives: dict[str, dict[str, Any]]
    defaults: dict[str, Any]
    sources: dict[str, dict[str, str]]
    default_sources: dict[str, str]


def _pop_sources(table: dict[str, Any], where: str) -> dict[str, str]:
    """Remove and check the ``sources`` sub-table of ``table``."""
    src = table.pop("sources", {})
    _check_sources(src, where)
    return dict(src)


def _resolve_sources(
    values: Mapping[str, Any], own: Mapping[str, str], file_level: Mapping[str, str], user: str
) -> dict[str, str]:
    """The source of each of ``values``: its own table's, the file's field, default, ``user``."""
    fallback = file_level.get(SOURCE_DEFAULT_KEY, user)
    return {k: own.get(k) or file_level.get(k) or fallback for k in values}


def load_sidecar(path: str | Path) -> Sidecar:
    """Read a TOML drive sidecar file with the sources of its numbers.

    Args:
        path: Path of the TOML file.

    Returns:
        The :class:`Sidecar`; a value without a source in the file is
        sourced ``"user file <path>"``.

    Raises:
        DriveError: Missing file, bad TOML, an unexpected layout, or a
            ``sources`` table with a key that is not a drive field or a
            value that is not a non-empty string.
    """
    path = Path(path)
    data = read_toml(path, "drive file", DriveError)
    extra = sorted(set(data) - {"drives", "defaults", "meta", "sources"})
    if extra:
        raise DriveError(
            f"drive file {path}: unexpected table(s) {', '.join(extra)}; "
            "expected [defaults], [drives.<joint>] and optionally [meta] and [sources]"
        )
    drives = data.get("drives", {})
    defaults = data.get("defaults", {})
    if not isinstance(drives, dict) or not all(isinstance(v, dict) for v in drives.values()):
        raise DriveError(f"drive file {path}: [drives] must hold one table per joint")
    if not isinstance(defaults, dict):
        raise DriveError(f"drive file {path}: [defaults] must be a table")
    file_level = data.get("sources", {})
    _check_sources(file_level, f"drive file {path}: [sources]", default_key=True)
    user = f"user file {path}"
    defaults = dict(defaults)
    own = _pop_sources(defaults, f"drive file {path}: [defaults.sources]")
    default_sources = _resolve_sources(defaults, own, file_level, user)
    per_joint: dict[str, dict[str, Any]] = {}
    sources: dict[str, dict[str, str]] = {}
    for jname, table in drives.items():
        values = dict(table)
        own = _pop_sources(values, f"drive file {path}: [drives.{jname}.sources]")
        per_joint[str(jname)] = values
        sources[str(jname)] = _resolve_sources(values, own, file_level, user)
    return Sidecar(path, per_joint, defaults, sources, default_sources)


def read_sidecar(path: str | Path) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Read a TOML drive sidecar file (its numbers; :func:`load_sidecar` adds their sources).

    Args:
        path: Path of the TOML file.

    Returns:
        ``(per_joint, defaults)``: the ``[drives.<joint>]`` tables and the
        ``[defaults]`` table (empty if absent), without ``sources`` tables.

    Raises:
        DriveError: Missing file, bad TOML, or an unexpected layout.
    """
    side = load_sidecar(path)
    return side.drives, side.defaults


def _fields(drive: Drive) -> dict[str, Any]:
    """The numeric fields of ``drive`` that are set, as a mapping."""
    return {k: getattr(drive, k) for k in FIELDS if getattr(drive, k) is not None}


def _transmission_data(
    root: Any, raw: dict[str, dict[str, Any]], origin: dict[str, dict[str, str]], where: str
) -> None:
    """``gear_ratio`` from each ``<transmission>`` (removed from ``root``)."""
    for tr in root.findall("transmission"):
        for tj in tr.findall("joint"):
            jname = tj.get("name")
            reds = tr.findall(".//mechanicalReduction")
            if jname in raw and reds:
                try:
                    # the sign only gives the motor's direction (e.g. TIAGo's arm_6)
                    raw[jname]["gear_ratio"] = abs(float(reds[0].text))
                except (TypeError, ValueError):
                    raise URDFError(
                        f"transmission of joint {jname!r}: mechanicalReduction "
                        f"{reds[0].text!r} is not a number",
                        where,
                    ) from None
                origin[jname]["gear_ratio"] = f"URDF {where}: <transmission> mechanicalReduction"
        root.remove(tr)


DYNAMICS_FIELDS = {"damping": "viscous_friction", "friction": "coulomb_friction"}
"""A URDF joint's ``<dynamics>`` attribute -> :class:`Drive` field (both joint side).

URDF's ``damping`` is a viscous coefficient [N m s/rad] and ``friction`` a
static (Coulomb) friction [N m]; Pinocchio parses them into ``model.damping``
and ``model.friction`` but its RNEA does not use them."""


def _dynamics_data(
    root: Any, raw: dict[str, dict[str, Any]], origin: dict[str, dict[str, str]], where: str
) -> None:
    """``viscous_friction`` and ``coulomb_friction`` from each actuated joint's ``<dynamics>``."""
    for joint in root.findall("joint"):
        jname = joint.get("name")
        dyn = joint.find("dynamics")
        if jname not in raw or dyn is None:
            continue
        for attr, name in DYNAMICS_FIELDS.items():
            text = dyn.get(attr)
            if text is None:
                continue
            try:
                value = float(text)
            except ValueError:
                raise URDFError(
                    f"joint {jname!r}: <dynamics {attr}={text!r}> is not a number", where
                ) from None
            raw[jname][name] = value
            origin[jname][name] = f"URDF {where}: <dynamics {attr}>"


def urdf_drive_data(
    root: Any, actuated: list[str], lock: Mapping[str, float], where: str
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, str]], list[Layer]]:
    """Drive fields per actuated joint from the URDF, which loses them.

    Reads each joint's ``<dynamics damping friction>`` (as
    :data:`DYNAMICS_FIELDS`), ``<transmission>`` (``mechanicalReduction``
    as ``gear_ratio``, and Drake's tags), then ``<ptpopt:drive>`` elements;
    removes the
    transmissions and every element of the ptpopt namespace from ``root``
    (Pinocchio does not know them).

    Returns:
        ``(guesses, origin, layers)``: the ``<mechanicalReduction>`` gear
        ratios and ``<dynamics>`` frictions (the lowest-ranked source: many
        URDFs leave them at placeholders), their sources per joint and
        field, and the layers of equal standing (the ptpopt elements, the
        Drake tags), each a ``(label, joint -> fields)`` pair.

    Raises:
        URDFError: A reduction that is not a number, a drive without joint,
            bad Drake tags (:func:`ptpopt.model.drive_sources.drake_drive_data`).
        UnknownJointError: A drive for a joint that is not actuated.
    """
    joint_names = [j.get("name") for j in root.findall("joint")]
    drake = drake_drive_data(root, joint_names, actuated, where)
    ros: dict[str, dict[str, Any]] = {n: {} for n in actuated}
    origin: dict[str, dict[str, str]] = {n: {} for n in actuated}
    _dynamics_data(root, ros, origin, where)
    _transmission_data(root, ros, origin, where)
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
    return ros, origin, layers


def layer_source(label: str) -> str:
    """The :attr:`Drive.sources` text of a value from layer ``label`` ("X in PATH")."""
    what, _, path = label.partition(" in ")
    kind = "SRDF" if what == "<rotor_params>" else "URDF"
    return f"{kind} {path}: {what}"


def _external_drive_data(
    raw: dict[str, dict[str, Any]],
    origin: dict[str, dict[str, str]],
    drives: Any,
    lock: Mapping[str, float],
    actuated: list[str],
) -> tuple[dict[str, Any], dict[str, str], str | None]:
    """Merge a sidecar or mapping over ``raw``; ``(defaults, their sources, where)``."""
    if isinstance(drives, (str, os.PathLike)):
        side = load_sidecar(drives)
        for jname, values in side.drives.items():
            if jname not in raw:
                if jname in lock:
                    continue
                raise UnknownJointError(jname, actuated)
            raw[jname].update(values)
            origin[jname].update(side.sources[jname])
        return side.defaults, side.default_sources, os.fspath(drives)
    if drives is not None:
        for jname, value in drives.items():
            if jname not in raw:
                raise UnknownJointError(jname, actuated)
            if isinstance(value, Drive):
                raw[jname] = _fields(value)
                origin[jname] = {k: value.source(k) or "drives mapping" for k in raw[jname]}
            else:  # a "sources" entry (a Drive's fields, round-tripped) gives sources
                value = dict(value)
                given = _pop_sources(value, f"drives[{jname!r}]['sources']")
                raw[jname].update(value)
                origin[jname].update(dict.fromkeys(value, "drives mapping"))
                origin[jname].update(given)
        return {}, {}, "the drives mapping"
    return {}, {}, None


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

    Each drive keeps where its numbers come from in :attr:`Drive.sources`.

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
    guess, guess_origin, layers = urdf_drive_data(root, actuated, lock, where)
    if srdf is not None:
        layers.append(
            (f"<rotor_params> in {os.fspath(srdf)}", srdf_drive_data(srdf, joint_names, actuated))
        )
    merged, labels, field_labels = merge_layers(actuated, layers)
    raw: dict[str, dict[str, Any]] = {}
    origin: dict[str, dict[str, str]] = {}
    for jname in actuated:
        if guess[jname]:
            labels[jname].insert(0, f"<transmission>/<dynamics> in {where}")
        raw[jname] = dict(merged[jname])
        origin[jname] = {k: layer_source(v) for k, v in field_labels[jname].items()}
    defaults, default_origin, override = _external_drive_data(raw, origin, drives, lock, actuated)
    if default_drive is not None:
        if isinstance(default_drive, Drive):
            fallback = {k: default_drive.source(k) or "default_drive" for k in FIELDS}
            default_drive = _fields(default_drive)
        else:
            fallback = dict.fromkeys(default_drive, "default_drive")
        defaults = {**defaults, **default_drive}
        default_origin = {**default_origin, **{k: fallback[k] for k in default_drive}}
    drive_objs: dict[str, Drive] = {}
    for jname in actuated:
        values = raw[jname]
        if not values and not guess[jname] and not defaults:
            raise DriveError(
                "no drive data (add a <ptpopt:drive> element or a <transmission>, "
                "pass drives=<sidecar.toml>, or opt into default_drive=...)",
                jname,
            )
        label = ", ".join(labels[jname] + ([override] if override else [])) or where
        # what the user typed ([defaults], default_drive) beats what the URDF guessed
        g_src, g_val = guess_origin[jname], guess[jname]
        over = {
            k: f"{src} (over URDF {g_src[k].partition(': ')[2]} = {g_val[k]:g})"
            for k, src in default_origin.items()
            if k in g_val and k not in values
        }
        sources = {**guess_origin[jname], **default_origin, **over, **origin[jname]}
        numbers = {**guess[jname], **defaults, **values}
        drive_objs[jname] = drive_from_mapping(jname, numbers, label, sources)
    return drive_objs
