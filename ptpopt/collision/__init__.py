"""Self-collision and obstacle checks along a motion (Pinocchio + coal): see :mod:`.checker`."""

from .checker import (
    DEFAULT_DT,
    DEFAULT_MIN_STEP,
    DISTANCE_TOLERANCE,
    SHAPES,
    CollisionChecker,
    Obstacle,
    TrajectoryCheck,
    distance_gradient,
    load_obstacles,
    sibling_srdf,
)

__all__ = [
    "DEFAULT_DT",
    "DEFAULT_MIN_STEP",
    "DISTANCE_TOLERANCE",
    "SHAPES",
    "CollisionChecker",
    "Obstacle",
    "TrajectoryCheck",
    "distance_gradient",
    "load_obstacles",
    "sibling_srdf",
]
