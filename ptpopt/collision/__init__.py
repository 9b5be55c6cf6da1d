r"""Self-collision and obstacle checks along a motion (Pinocchio + coal).

A :class:`CollisionChecker` is built once from a loaded :class:`~ptpopt.Robot`
and then answers, for many configurations at a time, how far the arm is from
touching itself or a static obstacle:

.. code-block:: python

    checker = CollisionChecker(robot, obstacles="robots/obstacles_example.toml")
    checker.min_distance(q_samples)          # [m], shape (n_samples,)
    checker.first_collision(q_samples)       # (index, (link, link)) or None
    checker.check_trajectory(result.optimal, dt=0.005)

**Geometry.** The ``<collision>`` elements of the robot's URDF (the XML that
:func:`~ptpopt.load_robot` built, so locked joints are already fixed and the
generated rotor links, which have no geometry, are ignored); glTF meshes,
which are y-up, are turned z-up as Drake does (:mod:`ptpopt.model.meshes`). A link with no
``<collision>`` element but with ``<visual>`` elements is checked with its
visual geometry instead (``visual_fallback=True``, the default); this is how
the bundled ``planar_2r`` arm, which has only visual boxes and cylinders, is
supported. Meshes are replaced by their convex hulls (``convex=True``, the
default): distances are then *signed* (negative: penetration depth) and
conservative (a hull contains its mesh, so the true clearance is never
smaller than reported), and about 200 times faster to compute than
mesh-to-mesh distances.

**Self-collision pairs.** Every pair of geometries on different bodies,
except

* pairs on the same or on adjacent bodies (parent and child of one joint,
  which always touch at the joint),
* pairs that the SRDF's ``<disable_collisions>`` elements list, when an
  SRDF with such elements is given or known for a bundled arm,
* when no SRDF pair is available: pairs already in contact at an *allowed*
  configuration (the bundled arm's home pose by default), treated as
  modelling artefacts of overlapping meshes near the joints (MoveIt's
  "default collision" rule).

**Obstacles** are static boxes, spheres and cylinders in the base frame,
read from a small TOML file (:func:`load_obstacles`)::

    [[obstacle]]
    name = "table"
    type = "box"
    size = [1.2, 0.8, 0.04]       # full edge lengths [m]
    position = [0.5, 0.0, -0.03]  # centre [m]
    rpy = [0.0, 0.0, 0.0]         # optional [rad]

    [[obstacle]]
    type = "sphere"
    radius = 0.1
    position = [0.4, 0.3, 0.5]

Every obstacle is checked against every robot geometry except those fixed
to the base (which cannot move relative to it).

**Trajectories are checked between samples too, by a bound.** At
construction the checker computes, for every checked pair, how fast the
distance between its two geometries can change per unit joint speed: each
joint between the pair's bodies (those upstream of one body and not of the
other) moves every point of a geometry at most ``|q'| * reach``, where the
*reach* is the geometry's largest distance from that joint's axis origin,
bounded from the model's joint placements and the geometry's bounding
sphere (triangle inequality along the chain; prismatic joints add their
travel). :meth:`CollisionChecker.check_trajectory` samples coarsely
(``dt``, 20 ms by default), bounds each joint's speed on each sample
interval exactly (the laws' velocities are piecewise linear: the largest
``|q'|`` is at an end of the interval or at a breakpoint inside it) and
so bounds how fast each pair's distance ``d`` can change, ``|d'| <= L``.
A sample at ``t_i`` with distance ``d_i`` then keeps the pair clear of the
margin on ``|t - t_i| < (d_i - margin - tol) / L``; the intervals these
balls do not cover are sampled again where they are uncovered, until they
are covered or a sample comes closer than the margin. The guarantee of a
``collision_free`` result: **no contact, and a clearance of at least the
margin, at every instant of the motion** (not only at the samples), for
the geometry checked (convex hulls contain their meshes, so this holds for
the meshes too), up to coal's distance tolerance ``tol`` (1e-6 m), which
the bound subtracts. A gap that the bound cannot certify with samples
``min_step`` apart (0.1 ms by default: a clearance within about
``L * min_step / 2``, a fraction of a millimetre, of the margin) is
reported as not collision-free: the check errs on the safe side.

Configurations given as samples (:meth:`CollisionChecker.min_distance`,
:meth:`CollisionChecker.first_collision`) are checked at those samples only.

Layout: :mod:`.checker` (:class:`CollisionChecker`, the distance queries),
:mod:`.trajectory` (the bound between samples and
:meth:`CollisionChecker.check_trajectory`), :mod:`.geometry` (the robot's
collision geometry), :mod:`.pairs` (which pairs are checked, SRDF),
:mod:`.obstacles` (static obstacles, their TOML file) and :mod:`.clearance`
(the clearance a motion keeps, the checker :func:`ptpopt.optimize` asks for,
the distance's gradient).
"""

from .checker import CollisionChecker
from .clearance import DEFAULT_CLEARANCE, clearance_issue, collision_checker, distance_gradient
from .obstacles import SHAPES, Obstacle, load_obstacles
from .pairs import sibling_srdf
from .trajectory import DEFAULT_DT, DEFAULT_MIN_STEP, DISTANCE_TOLERANCE, TrajectoryCheck

__all__ = [
    "DEFAULT_CLEARANCE",
    "DEFAULT_DT",
    "DEFAULT_MIN_STEP",
    "DISTANCE_TOLERANCE",
    "SHAPES",
    "CollisionChecker",
    "Obstacle",
    "TrajectoryCheck",
    "clearance_issue",
    "collision_checker",
    "distance_gradient",
    "load_obstacles",
    "sibling_srdf",
]
