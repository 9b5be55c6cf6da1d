"""The paper's law: a zero-displacement double trapezoid on every free joint.

* :mod:`.solver`: :func:`solve`, the reference's check, the validation;
* :mod:`.search`: the batched objective, the coarse grid and the polish;
* :mod:`.active_set`: SQP in the smooth cells between the order walls;
* :mod:`.clearance`: the clearance as a constraint of the polish, where it binds.
"""

from .solver import DoubleTrapezoidOptions, check_reference, solve

__all__ = ["DoubleTrapezoidOptions", "check_reference", "solve"]
