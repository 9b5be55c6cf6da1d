"""The energy model (bus, recovery, gearbox) and the per-joint breakdown of a motion."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from ..exceptions import InvalidInputError

if TYPE_CHECKING:
    from ..model.robot import Robot

BUSES = ("per-motor", "shared")
GEARBOXES = ("paper", "physical")


@dataclass(frozen=True)
class EnergyModel:
    """How the drives' power becomes energy drawn from the supply.

    Attributes:
        bus: ``"per-motor"`` (the paper): each motor's braking power is lost
            in its own resistor, ``E = sum_j ∫ max(P_j, 0)``. ``"shared"``: the
            motors share one DC bus and exchange power in the same instant;
            only the net positive bus power is drawn, ``E = ∫ max(sum_j P_j, 0)``.
        recovery: Fraction in [0, 1] of the braking energy (of each motor, or
            of the bus) that storage returns to the supply; 0 = none (paper).
            With ``gearbox="paper"`` the braking current is also divided by
            ``eta``, which over-credits what is recovered when ``eta < 1``;
            combine recovery with ``gearbox="physical"`` for a physical figure.
        gearbox: ``"paper"``: ``tau_mot = tau / (eta kr)`` always (eq. 10).
            ``"physical"``: divide by ``eta`` when the motor drives the load
            (``tau qdot >= 0``), multiply when the load drives the motor back.
            The current then jumps where a joint's speed changes sign; those
            instants are piece edges in :func:`energy`, not in the
            optimiser's batched search (its final energies use :func:`energy`).
    """

    bus: str = "per-motor"
    recovery: float = 0.0
    gearbox: str = "paper"

    def __post_init__(self) -> None:
        """Validate the options."""
        if self.bus not in BUSES:
            raise InvalidInputError(f"bus must be one of {', '.join(BUSES)}, got {self.bus!r}")
        if self.gearbox not in GEARBOXES:
            raise InvalidInputError(
                f"gearbox must be one of {', '.join(GEARBOXES)}, got {self.gearbox!r}"
            )
        if isinstance(self.recovery, bool) or not isinstance(self.recovery, (int, float)):
            raise InvalidInputError(f"recovery must be a number in [0, 1], got {self.recovery!r}")
        if not 0.0 <= self.recovery <= 1.0:
            raise InvalidInputError(f"recovery must be in [0, 1], got {self.recovery!r}")

    @property
    def is_paper(self) -> bool:
        """True for the paper's model (per-motor resistors, eq. 10)."""
        return self.bus == "per-motor" and self.recovery == 0.0 and self.gearbox == "paper"


PAPER_MODEL = EnergyModel()
"""The paper's energy model (the default everywhere)."""


@dataclass(frozen=True)
class JointEnergy:
    """Energy drawn by one joint's motor over the motion, in [J].

    ``total = copper + electromechanical + inductive + braking``.

    Attributes:
        joint: Joint name.
        total: Energy drawn from the supply, ``∫ max(P, 0) dt`` [J].
        copper: Copper loss ``∫ Ra i^2 dt`` [J].
        electromechanical: ``∫ kv kr qdot i dt`` [J]: the mechanical work
            delivered at the joint divided by ``eta`` (when ``kv = kt``).
        inductive: Net energy stored in the inductance [J] (0 when La = 0).
        friction: The part of ``electromechanical`` spent against the joint's
            friction, ``∫ kv kr qdot i_f dt`` with ``i_f`` the friction's share
            of the current (``∫ tau_f qdot / eta dt`` when ``kv = kt``) [J];
            the extra copper loss that current causes is in ``copper``. 0
            without friction data.
        braking: Energy returned by the motor while braking and dissipated
            in its resistor, ``∫ max(-P, 0) dt`` [J].
        peak_torque: Peak motor-side torque ``max |tau / (eta kr)|`` [N m].
        peak_current: Peak armature current ``max |i|`` [A].
        peak_voltage: Peak armature voltage ``max |v_a|`` [V].
    """

    joint: str
    total: float
    copper: float
    electromechanical: float
    inductive: float
    braking: float
    peak_torque: float
    peak_current: float
    peak_voltage: float
    friction: float = 0.0


@dataclass(frozen=True)
class EnergyBreakdown:
    """Energy per joint of one motion.

    Attributes:
        joints: One :class:`JointEnergy` per joint, in the robot's order
            (each motor's own ``∫ max(P, 0)``, whatever the model).
        drawn: Energy drawn from the supply under ``model`` in [J]; for the
            paper's model the sum of the joints' totals.
        model: The :class:`EnergyModel` used.
        error_estimate: Estimated absolute error of every energy in [J]
            (adaptive :func:`~ptpopt.energy.energy`), ``None`` if not estimated.
    """

    joints: tuple[JointEnergy, ...]
    drawn: float | None = None
    model: EnergyModel = PAPER_MODEL
    error_estimate: float | None = None

    @property
    def total(self) -> float:
        """Energy drawn from the supply in [J] (see :attr:`drawn`)."""
        if self.drawn is not None:
            return float(self.drawn)
        return float(sum(j.total for j in self.joints))

    def __getitem__(self, joint: str) -> JointEnergy:
        """The breakdown of one joint, by name."""
        for j in self.joints:
            if j.joint == joint:
                return j
        raise KeyError(joint)

    def as_dict(self) -> dict[str, dict[str, float]]:
        """Plain-dict form (for JSON)."""
        return {j.joint: {k: v for k, v in j.__dict__.items() if k != "joint"} for j in self.joints}


def breakdown_from_arrays(
    robot: Robot, res: Mapping[str, Any], model: EnergyModel = PAPER_MODEL
) -> EnergyBreakdown:
    """Build an :class:`EnergyBreakdown` from per-joint arrays of one motion."""
    fields = [f for f in JointEnergy.__dataclass_fields__ if f != "joint"]
    return EnergyBreakdown(
        tuple(
            JointEnergy(name, **{f: float(res[f][k]) for f in fields})
            for k, name in enumerate(robot.joint_names)
        ),
        drawn=float(res["drawn"]),
        model=model,
    )
