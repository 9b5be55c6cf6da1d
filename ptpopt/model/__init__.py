"""The robot model: URDF, drives and rotors, Pinocchio dynamics, bundled arms, planar IK."""

from .drives import Drive
from .library import ArmSpec, arm_spec, bundled_arm_names, bundled_robots, robots_dir
from .loader import load_robot
from .robot import Robot

__all__ = [
    "ArmSpec",
    "Drive",
    "Robot",
    "arm_spec",
    "bundled_arm_names",
    "bundled_robots",
    "load_robot",
    "robots_dir",
]
