r"""The optimality certificate: the least energy any smooth motion could use.

:func:`energy_bound` solves, by direct transcription, the optimal-control
problem that the planner (:func:`ptpopt.optimize`) only samples through its
two-parameter added laws:

.. math::

    \min_{q(\cdot)} \sum_j \int_0^T \max(P_j(t), 0)\,dt, \qquad
    P_j = (R_a i_j + k_v k_r \dot q_j)\, i_j, \quad
    i_j = \frac{\tau_j}{\eta k_r k_t}, \quad
    \tau = \mathrm{RNEA}(q, \dot q, \ddot q)

subject to the same cycle time ``T``, start and goal, ``qdot(0) = qdot(T) =
0`` (end accelerations are free), the speed limits ``|qdot_j| <= v_lim,j``,
the position limits, and the motor limits where a drive defines them
(``peak_torque`` on ``|tau / (eta kr)|``, ``max_current`` on ``|i|``,
``bus_voltage`` on ``|Ra i + kv kr qdot|``), and the planner's collision
clearance at the mesh nodes where the motion would otherwise come closer
(``collision=``; a relaxation of keeping it at every instant).

Transcription. The cycle is cut into ``nodes`` intervals, with the reference
breakpoints ``Ta`` and ``T - Ta`` on the mesh. Each joint's acceleration is
constant on each interval (the control), so ``q`` is a C1 piecewise-quadratic
spline, the same class of motion as the planner's trapezoid sums, and the
speed limits hold exactly when they hold at the mesh nodes. The energy is
integrated with ``quad`` Gauss-Legendre points per interval; at each point the
joint torques are NLP variables tied to ``robot.inverse_dynamics`` (batched
Pinocchio RNEA, rotors included) by equality constraints whose Jacobian is
built from batched Pinocchio calls (exact differences in ``qdot`` and
``qddot``, where the torque is quadratic and linear; central differences in
``q``). ``max(P, 0)`` is replaced by a slack ``s >= P, s >= 0`` whose
integral is minimised. The NLP is solved by IPOPT through CasADi
(``pip install ptpopt[bound]``, i.e. ``casadi``) with the exact Hessian of
the Lagrangian (CasADi differentiates the polynomial parts; the RNEA's
second derivatives come from batched Pinocchio differences, exact in
``qdot`` and ``qddot``, forward in ``q``, see
:meth:`ptpopt.transcription.dynamics.Dynamics.hessian`), starting from the
reference motion; each finer mesh starts from the coarser solution.
``hessian="limited-memory"`` keeps IPOPT's L-BFGS approximation, which on
6-joint arms stalls at the "acceptable" level.

Variants. ``"a"``: the bottleneck joint(s) keep their reference trapezoid
exactly and only the other joints move freely (the paper's setting, the
planner's search space is a subset of it). ``"b"``: every joint is free.

What the number means. It is the energy of the best motion found: a feasible
motion (limits hold at the mesh nodes, so the speed limits hold exactly) whose
energy is recomputed independently on a uniform grid of :data:`CHECK_SAMPLES`
samples with ``robot.inverse_dynamics``, ``max(P, 0)`` and the trapezoid
rule; the difference from the NLP objective is reported as
:attr:`Bound.tolerance`. The NLP is not convex, so IPOPT returns a local
optimum (its local optima near the bound lie within 0.12 % of each other on
the paper's case d, from different starts and barrier settings); it is a
lower bound on what the planner can reach in the sense that
no motion of the planner's family beat it in the tests
(``tests/bound/test_bound.py``), not a mathematical certificate.

Mesh convergence (measured with ``examples/04_bound.py``, paper's 2R arm,
meshes of 60 and 120 intervals, 2 quadrature points each). Going from 60 to
120 intervals lowers the bound by 0.003 % (case a) to 0.27 % (case c) in
variant ``"a"`` and by up to 1.9 % (case b) in variant ``"b"``; the bound
decreases monotonically as the mesh is refined (a finer mesh is a larger
class of motions), so the 120-interval value overestimates the continuous
infimum by roughly the last change. The quadrature tolerance (NLP objective
against the fine-grid check) is below 1e-3 relative on all four cases.
Times: 0.3-1 s per mesh on the 2R arm (2 cores). On the README's UR5 move
the exact Hessian converges (``Solve_Succeeded``) on both meshes in 36 and 37
iterations, 5.6 s in all; the limited-memory Hessian hit its iteration limit
on 60 intervals and stopped "acceptable" on 120, 38.9 s in all, at the same
energy to 2e-6 relative.

Layout: :mod:`.certificate` (:func:`energy_bound`, :class:`Bound`),
:mod:`.check` (the independent fine-grid energy check, the mesh); the
transcription itself is :mod:`ptpopt.transcription`.
"""

from ..exceptions import SolverUnavailableError
from .certificate import (
    DEFAULT_NODES,
    HESSIANS,
    MESH_INTERVALS,
    VARIANTS,
    Bound,
    MeshLevel,
    energy_bound,
)
from .check import CHECK_SAMPLES, fine_grid_energy, mesh_nodes

__all__ = [
    "CHECK_SAMPLES",
    "DEFAULT_NODES",
    "HESSIANS",
    "MESH_INTERVALS",
    "VARIANTS",
    "Bound",
    "MeshLevel",
    "SolverUnavailableError",
    "energy_bound",
    "fine_grid_energy",
    "mesh_nodes",
]
