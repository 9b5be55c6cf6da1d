"""Shared fixtures: the paper's arm, its cases, and random serial chains."""

from __future__ import annotations

import numpy as np
import pytest

import ptpopt
from ptpopt.paper import GOAL_XY, START_XY

# The paper's Table 1, written out independently of robots/planar_2r.urdf.
L1, L2 = 0.300, 0.200  # [m]
LC1, LC2 = 0.150, 0.100  # [m]
M1, M2 = 10.0, 10.0  # [kg]
IZZ1, IZZ2 = 0.1, 0.1  # [kg m^2]
IM = 6e-7  # [kg m^2]
KR = 120.0
KT = KV = 1.5
RA = 1.5
VLIM = 4000 * 2 * np.pi / 60 / KR  # [rad/s] joint side
G = 9.81


@pytest.fixture(scope="session")
def arm() -> ptpopt.Robot:
    """The paper's arm in the vertical plane (gravity on)."""
    return ptpopt.load_robot("planar_2r", gravity=True)


@pytest.fixture(scope="session")
def arm_flat() -> ptpopt.Robot:
    """The paper's arm in the horizontal plane (gravity off)."""
    return ptpopt.load_robot("planar_2r", gravity=False)


def paper_move(robot: ptpopt.Robot, elbow: str) -> tuple[np.ndarray, np.ndarray]:
    """Start and goal of the paper's task (Table 2) for an elbow choice."""
    return ptpopt.planar_ik(robot, START_XY, elbow), ptpopt.planar_ik(robot, GOAL_XY, elbow)


@pytest.fixture(scope="session", params=["a", "b", "c", "d"])
def paper_case(request, arm, arm_flat):
    """(label, robot, q_start, q_goal) of the paper's four cases."""
    label = request.param
    robot = arm if label in "ac" else arm_flat
    elbow = "righty" if label in "ab" else "lefty"
    q0, q1 = paper_move(robot, elbow)
    return label, robot, q0, q1


def chain_urdf(n: int, seed: int, *, drives: bool = True) -> str:
    """URDF text of a random serial chain with ``n`` revolute joints.

    Axes are random unit vectors, links have random offsets, masses and
    positive-definite inertias, and every joint has drive data.
    """
    rng = np.random.default_rng(seed)
    parts = ['<robot name="chain" xmlns:ptpopt="urn:ptpopt:drive">', '<link name="l0"/>']
    for k in range(1, n + 1):
        m = rng.uniform(0.5, 5.0)
        c = rng.uniform(-0.1, 0.1, 3)
        A = rng.normal(size=(3, 3))
        I = A @ A.T * 0.01 + np.eye(3) * 0.005
        parts.append(
            f'<link name="l{k}"><inertial><origin xyz="{c[0]} {c[1]} {c[2]}"/>'
            f'<mass value="{m}"/><inertia ixx="{I[0, 0]}" iyy="{I[1, 1]}" izz="{I[2, 2]}" '
            f'ixy="{I[0, 1]}" ixz="{I[0, 2]}" iyz="{I[1, 2]}"/></inertial></link>'
        )
        axis = rng.normal(size=3)
        axis /= np.linalg.norm(axis)
        off = rng.uniform(-0.3, 0.3, 3)
        rpy = rng.uniform(-1, 1, 3)
        parts.append(
            f'<joint name="j{k}" type="revolute"><parent link="l{k - 1}"/><child link="l{k}"/>'
            f'<origin xyz="{off[0]} {off[1]} {off[2]}" rpy="{rpy[0]} {rpy[1]} {rpy[2]}"/>'
            f'<axis xyz="{axis[0]} {axis[1]} {axis[2]}"/>'
            f'<limit lower="-3.1" upper="3.1" effort="1000" velocity="100"/></joint>'
        )
        if drives:
            kr = rng.uniform(50, 160)
            im, kt = rng.uniform(1e-6, 1e-4), rng.uniform(0.05, 1.5)
            ra, eta, vmax = rng.uniform(0.2, 2), rng.uniform(0.7, 1.0), rng.uniform(200, 500)
            parts.append(
                f'<ptpopt:drive joint="j{k}" gear_ratio="{kr}" rotor_inertia="{im}" '
                f'torque_constant="{kt}" resistance="{ra}" '
                f'efficiency="{eta}" motor_speed_limit="{vmax}"/>'
            )
    parts.append("</robot>")
    return "\n".join(parts)


@pytest.fixture(scope="session")
def chain_factory(tmp_path_factory):
    """``make(n, seed, **load_kwargs) -> Robot`` for random serial chains."""
    cache: dict = {}
    folder = tmp_path_factory.mktemp("chains")

    def make(n: int, seed: int, **kwargs) -> ptpopt.Robot:
        key = (n, seed, tuple(sorted(kwargs.items())))
        if key not in cache:
            path = folder / f"chain_{n}_{seed}.urdf"
            path.write_text(chain_urdf(n, seed))
            cache[key] = ptpopt.load_robot(path, **kwargs)
        return cache[key]

    return make
