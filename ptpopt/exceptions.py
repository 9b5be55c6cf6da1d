"""Exceptions raised by ptpopt.

Every error that ptpopt raises on bad input derives from :class:`PtpoptError`.
Failures inside Pinocchio, lxml or yourdfpy are re-raised as ptpopt errors so
that callers never need to know which library sat underneath (qpsolvers'
"no abstraction leakage" rule). Optimiser non-convergence is *returned* in
:class:`ptpopt.Result`, never raised.
"""

from __future__ import annotations

from collections.abc import Sequence


class PtpoptError(Exception):
    """Base class of every exception raised by ptpopt."""


class URDFError(PtpoptError):
    """The robot description cannot be used (missing file, bad XML, non-serial).

    Attributes:
        path: The file or name that was being loaded, if any.
    """

    def __init__(self, message: str, path: str | None = None) -> None:
        self.path = path
        super().__init__(f"{path}: {message}" if path else message)


class UnknownJointError(PtpoptError):
    """A joint name that the robot does not have.

    Attributes:
        joint: The name that was asked for.
        available: The names the robot does have.
        where: The file or element that named it, if any (prefixes the message).
    """

    def __init__(self, joint: str, available: Sequence[str], where: str = "") -> None:
        self.joint = joint
        self.available = tuple(available)
        self.where = where
        prefix = f"{where}: " if where else ""
        super().__init__(
            f"{prefix}unknown joint {joint!r}; the robot has: {', '.join(self.available)}"
        )


class DriveError(PtpoptError):
    """Drive (motor and gearbox) data is missing or not physical.

    Attributes:
        joint: The joint whose drive is at fault, if known.
    """

    def __init__(self, message: str, joint: str | None = None) -> None:
        self.joint = joint
        super().__init__(f"joint {joint!r}: {message}" if joint else message)


class InvalidInputError(PtpoptError, ValueError):
    """An argument has the wrong shape, is not finite, or is out of range."""


class JointLimitViolation(InvalidInputError):
    """A joint position lies outside the joint's limits.

    Attributes:
        joint: Joint name.
        value: The offending value in [rad] (or [m] for prismatic joints).
        lower: Lower limit.
        upper: Upper limit.
    """

    def __init__(
        self, joint: str, value: float, lower: float, upper: float, what: str = ""
    ) -> None:
        self.joint = joint
        self.value = float(value)
        self.lower = float(lower)
        self.upper = float(upper)
        prefix = f"{what}: " if what else ""
        super().__init__(
            f"{prefix}joint {joint!r} violates its position limits "
            f"{lower:.6g} <= {value:.6g} <= {upper:.6g}"
        )


class InfeasibleMotion(PtpoptError):
    """The requested motion cannot be executed (e.g. an unreachable point)."""


class SolverUnavailableError(PtpoptError, ImportError):
    """The optional NLP solver dependency (CasADi with IPOPT) is missing.

    Raised by :func:`ptpopt.bound.energy_bound`; also an ``ImportError``.
    """

    def __init__(self, detail: str = "") -> None:
        """Build the message; ``detail`` is the underlying import error."""
        msg = (
            "energy_bound needs CasADi with IPOPT: pip install 'ptpopt[bound]' "
            "(or pip install casadi)"
        )
        super().__init__(f"{msg}; {detail}" if detail else msg)


class MissingDependencyError(PtpoptError, ImportError):
    """An optional third-party package that a feature needs is not installed.

    Attributes:
        feature: What needs it (e.g. ``"writing a rosbag2"``).
        package: The package's name on PyPI.
        extra: The ptpopt extra that installs it (``pip install "ptpopt[extra]"``).
    """

    def __init__(self, feature: str, package: str, extra: str) -> None:
        """Build the message: what needs which package, and the install command."""
        self.feature, self.package, self.extra = feature, package, extra
        super().__init__(f'{feature} needs {package}: pip install "ptpopt[{extra}]"')


class JerkLimitWarning(UserWarning):
    """A joint limits file sets jerk limits, which ptpopt's laws do not honour.

    ptpopt's accelerations are piecewise constant (unbounded jerk); each
    :class:`~ptpopt.optimize.result.Result` reports its largest acceleration
    step instead (:meth:`~ptpopt.optimize.result.Result.peak_accel_step`).
    """
