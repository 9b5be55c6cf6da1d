"""The paper's law: a zero-displacement double trapezoid on every free joint.

* :mod:`.solver`: :func:`solve` (the search's candidate, validated);
* :mod:`.search`: the batched objective, the coarse grid and the polish;
* :mod:`.active_set`: SQP in the smooth cells between the order walls;
* :mod:`.clearance`: the clearance as a constraint of the polish, where it binds.
"""

from .solver import DoubleTrapezoidOptions, nothing_to_add, solve

__all__ = ["DoubleTrapezoidOptions", "nothing_to_add", "solve"]
