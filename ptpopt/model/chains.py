"""Random serial chains with drive data, for property tests and benchmarks."""

from __future__ import annotations

import numpy as np


def random_chain_urdf(n: int, seed: int, *, drives: bool = True) -> str:
    """URDF text of a random serial chain with ``n`` revolute joints.

    Axes are random unit vectors, links have random offsets, masses and
    positive-definite inertias, and every joint has (random, plausible) drive
    data in the ``<ptpopt:drive>`` extension. For tests and benchmarks: load
    it with ``load_robot(path)`` after writing it to a file.

    Args:
        n: Number of revolute joints.
        seed: Seed of the random generator (the same seed, the same arm).
        drives: Include drive data.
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
            # effort="0": no torque limit ("not given"; a number is enforced)
            f'<limit lower="-3.1" upper="3.1" effort="0" velocity="100"/></joint>'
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
