r"""Robots and references for the scaling benchmark, generated here (URDF text).

* :func:`planar_dual_arm_urdf` — a planar dual arm with ``links`` links per arm,
  Table 1 style: joint axes z (gravity -z has no effect), link mass 1.5 kg,
  centre of mass at 0.4 L (Table 1's k/L = 0.48/1.2), inertia m L^2/12 about it,
  damping 110 N m s/rad, bases at x = +-0.6 m, tool frames ``arm1_tip``/``arm2_tip``.
  Three 0.8 m links per arm give the 6-DOF model.
* :func:`spatial_dual_arm_urdf` — two spatial 7-DOF arms (14 DOF): revolute
  joints alternating about z and y, links along their local z, rod inertias,
  gravity acting (G(q) != 0), damping 1 N m s/rad (our choice: the wrist's
  inertia about its own axis is 1.25e-3 kg m^2, so b / I = 800 1/s stays inside
  explicit RK4's stability region at 1 ms; 5 N m s/rad would not).
* :func:`sinusoidal_reference` — a joint-space reference q = q_c + A sin(w t + phi_j)
  with exact derivatives, as a :class:`~dsc_framework.simulation.RunReference`
  without load (tips and load NaN, grasp all False).
"""

from __future__ import annotations

import math

import numpy as np

from dsc_framework.simulation import RunReference

__all__ = ["planar_dual_arm_urdf", "spatial_dual_arm_urdf", "sinusoidal_reference", "planar_center", "spatial_center"]


def _inertial(mass: float, com: tuple[float, float, float], ixx: float, iyy: float, izz: float) -> str:
    x, y, z = com
    return (
        f'<inertial><origin xyz="{x:g} {y:g} {z:g}"/><mass value="{mass:g}"/>'
        f'<inertia ixx="{ixx:g}" ixy="0" ixz="0" iyy="{iyy:g}" iyz="0" izz="{izz:g}"/></inertial>'
    )


def _joint(name: str, parent: str, child: str, xyz: tuple[float, float, float], axis: str, damping: float) -> str:
    x, y, z = xyz
    return (
        f'<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="{x:g} {y:g} {z:g}"/><axis xyz="{axis}"/>'
        f'<limit lower="-6.3" upper="6.3" effort="2000" velocity="20"/><dynamics damping="{damping:g}"/></joint>'
    )


def _tip(arm: int, parent: str, xyz: tuple[float, float, float]) -> str:
    x, y, z = xyz
    return (
        f'<link name="arm{arm}_tip"/><joint name="arm{arm}_tip_joint" type="fixed"><parent link="{parent}"/>'
        f'<child link="arm{arm}_tip"/><origin xyz="{x:g} {y:g} {z:g}"/></joint>'
    )


def planar_dual_arm_urdf(
    links: int = 3,
    length: float = 0.8,
    mass: float = 1.5,
    damping: float = 110.0,
    base_x: float = 0.6,
    axial_inertia: float = 1.0e-3,
) -> str:
    """URDF text of a planar dual arm, ``links`` links of ``length`` [m] per arm
    (Table 1 style, see the module docstring); nv = 2 links."""
    com = 0.4 * length  # Table 1: k / L = 0.48 / 1.2
    inertia = mass * length * length / 12.0  # Table 1: I = m L^2 / 12
    parts = ['<?xml version="1.0"?>', f'<robot name="planar_dual_arm_{2 * links}dof">', '<link name="world"/>']
    for arm, x in ((1, base_x), (2, -base_x)):
        parent = "world"
        for i in range(1, links + 1):
            child = f"arm{arm}_link{i}"
            parts.append(f'<link name="{child}">{_inertial(mass, (com, 0, 0), axial_inertia, inertia, inertia)}</link>')
            xyz = (x, 0.0, 0.0) if i == 1 else (length, 0.0, 0.0)
            parts.append(_joint(f"arm{arm}_joint{i}", parent, child, xyz, "0 0 1", damping))
            parent = child
        parts.append(_tip(arm, parent, (length, 0.0, 0.0)))
    parts.append("</robot>")
    return "\n".join(parts)


def spatial_dual_arm_urdf(
    dof: int = 7,
    lengths: tuple[float, ...] = (0.3, 0.35, 0.3, 0.3, 0.2, 0.15, 0.1),
    masses: tuple[float, ...] = (4.0, 3.5, 3.0, 2.5, 2.0, 1.5, 1.0),
    radius: float = 0.05,
    damping: float = 1.0,
    base_x: float = 0.6,
) -> str:
    """URDF text of two spatial ``dof``-DOF arms (14 DOF for 7): joint i of each
    arm turns about z (i odd) or y (i even); link i is a rod of ``lengths[i]`` [m]
    and ``masses[i]`` [kg] along its local z (inertia m L^2/12 + m r^2/4 across,
    m r^2/2 along, about the rod's centre); damping [N m s/rad] on every joint."""
    if len(lengths) < dof or len(masses) < dof:
        raise ValueError(f"need {dof} link lengths and masses")
    parts = ['<?xml version="1.0"?>', f'<robot name="spatial_dual_arm_{2 * dof}dof">', '<link name="world"/>']
    for arm, x in ((1, base_x), (2, -base_x)):
        parent, offset = "world", (x, 0.0, 0.0)
        for i in range(dof):
            L, m = lengths[i], masses[i]
            across = m * L * L / 12.0 + m * radius * radius / 4.0
            child = f"arm{arm}_link{i + 1}"
            parts.append(
                f'<link name="{child}">{_inertial(m, (0, 0, L / 2), across, across, m * radius**2 / 2)}</link>'
            )
            parts.append(
                _joint(f"arm{arm}_joint{i + 1}", parent, child, offset, "0 0 1" if i % 2 == 0 else "0 1 0", damping)
            )
            parent, offset = child, (0.0, 0.0, L)
        parts.append(_tip(arm, parent, offset))
    parts.append("</robot>")
    return "\n".join(parts)


def planar_center(links: int) -> np.ndarray:
    """A non-singular mid configuration [rad] of the planar dual arm: both arms
    bent upwards, mirror images (elbow up on arm 1, down on arm 2)."""
    arm = np.array([0.6] + [0.7] * (links - 1))
    return np.concatenate([arm, np.concatenate([[math.pi - 0.6], -arm[1:]])])


def spatial_center(dof: int) -> np.ndarray:
    """A bent, non-singular configuration [rad] of the spatial dual arm."""
    arm = np.array([0.3 if i % 2 == 0 else 0.5 for i in range(dof)])
    return np.concatenate([arm, -arm])


def sinusoidal_reference(
    center: np.ndarray, duration: float, rate: float = 1000.0, amplitude: float = 0.2, frequency: float = 0.5
) -> RunReference:
    r"""Joint reference q_j(t) = center_j + A sin(w t + 0.7 j), w = 2 pi f, at the ticks
    0, 1/rate, ..., duration [s]; v and a exact. A [rad], f [Hz]; no load."""
    n = round(duration * rate)
    t = np.arange(n + 1) / float(rate)
    w = 2.0 * math.pi * frequency
    phase = w * t[:, None] + 0.7 * np.arange(center.size)[None, :]
    N = t.size
    return RunReference(
        t=t,
        q=center[None, :] + amplitude * np.sin(phase),
        v=amplitude * w * np.cos(phase),
        a=-amplitude * w * w * np.sin(phase),
        tips=np.full((N, 2, 3), np.nan),
        load=np.full((N, 3), np.nan),
        load_acc=np.full((N, 3), np.nan),
        grasp=np.zeros(N, dtype=bool),
    )
