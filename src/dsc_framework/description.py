"""URDF descriptions: the shipped robots, the paper's robot generated from its
parameters (Table 1), and lookup of the URDF files shipped with the package.

yourdfpy builds and writes the XML; Pinocchio never sees anything but the
written text, so the shipped file and the generator cannot drift apart
(``tests/test_description.py`` compares them).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
import yourdfpy

from .errors import NameNotFound, URDFNotFound
from .fileio import atomic_write_text

__all__ = [
    "PaperRobotParameters",
    "paper_robot",
    "paper_robot_urdf",
    "write_paper_robot",
    "shipped_urdfs",
    "urdf_path",
    "PAPER_ROBOT",
]

#: Name of the shipped URDF of the paper's dual-arm robot.
PAPER_ROBOT = "paper_dual_arm"


@dataclass(frozen=True)
class PaperRobotParameters:
    r"""Parameters of the paper's planar 4-DOF dual-arm robot (Table 1).

    All lengths in [m], masses in [kg], inertias in [kg m^2], damping in
    [N m s/rad]. The values below are Table 1's unless marked "our choice".
    """

    link_mass: float = 1.5  #: m_i (Table 1)
    link_inertia: float = 0.18  #: I_i about the centre of mass, about z (Table 1)
    link_length: float = 1.2  #: L_i (Table 1)
    com_distance: float = 0.48  #: k_i, centre of mass from the joint (Table 1)
    damping: float = 110.0  #: b_i, viscous friction of every joint (Table 1)
    base_distance: float = 1.2  #: d2, distance between the two bases (Table 1)
    #: Our choice: visual radius of the links' cylinders.
    link_radius: float = 0.03
    #: Our choice: the links' inertia about their own long axis (x). A thin rod
    #: has almost none; a small positive value keeps the inertia tensor
    #: physically valid (triangle inequality) for engines that check it.
    axial_inertia: float = 1.0e-3
    #: Our choice: joint limits [rad] as (lower, upper) for joints q1, q2, q3, q4.
    #: They contain the paper's references on the elbow branches of SCENARIO.md
    #: (q2 > 0, q4 < 0) with margin.
    joint_limits: tuple[tuple[float, float], ...] = (
        (-math.pi, math.pi),
        (0.0, math.pi),
        (0.0, 2.0 * math.pi),
        (-math.pi, 0.0),
    )
    #: Our choice: effort limit [N m] and velocity limit [rad/s] of every joint.
    effort_limit: float = 2000.0
    velocity_limit: float = 20.0


def _rpy_xyz(xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0, 0, 0)) -> np.ndarray:
    """Homogeneous transform from URDF-style xyz and roll-pitch-yaw."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    T = np.eye(4)
    T[:3, :3] = [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]
    T[:3, 3] = xyz
    return T


def paper_robot(params: PaperRobotParameters | None = None) -> yourdfpy.Robot:
    """The paper's dual-arm robot (Fig. 1, Table 1) as a yourdfpy ``Robot``.

    Arm 1 (the right arm) has its base at (+d2/2, 0), joints ``arm1_joint1``
    (q1) and ``arm1_joint2`` (q2, relative); arm 2 (the left arm) has its base
    at (-d2/2, 0), joints ``arm2_joint1`` (q3) and ``arm2_joint2`` (q4). Joint
    axes are z, so gravity (-z) gives G(q) = 0. The tool frames ``arm1_tip`` and
    ``arm2_tip`` sit at the link ends (L from the elbow).
    """
    p = params or PaperRobotParameters()
    L, k, r = p.link_length, p.com_distance, p.link_radius
    materials = [
        yourdfpy.Material(name="arm1_color", color=yourdfpy.Color(rgba=np.array([0.85, 0.33, 0.10, 1.0]))),
        yourdfpy.Material(name="arm2_color", color=yourdfpy.Color(rgba=np.array([0.00, 0.45, 0.74, 1.0]))),
        yourdfpy.Material(name="base_color", color=yourdfpy.Color(rgba=np.array([0.3, 0.3, 0.3, 1.0]))),
        yourdfpy.Material(name="tip_color", color=yourdfpy.Color(rgba=np.array([0.1, 0.1, 0.1, 1.0]))),
    ]
    base_visuals = []
    links: list[yourdfpy.Link] = []
    joints: list[yourdfpy.Joint] = []
    inertia = np.diag([p.axial_inertia, p.link_inertia, p.link_inertia])
    for arm, x_base in ((1, p.base_distance / 2.0), (2, -p.base_distance / 2.0)):
        color = yourdfpy.Material(name=f"arm{arm}_color")
        base_visuals.append(
            yourdfpy.Visual(
                name=f"arm{arm}_base",
                origin=_rpy_xyz((x_base, 0.0, -2.0 * r)),
                geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=np.array([0.2, 0.2, 0.04]))),
                material=yourdfpy.Material(name="base_color"),
            )
        )
        for i in (1, 2):
            link_name = f"arm{arm}_link{i}"
            parent = "world" if i == 1 else f"arm{arm}_link1"
            origin = _rpy_xyz((x_base, 0.0, 0.0)) if i == 1 else _rpy_xyz((L, 0.0, 0.0))
            lower, upper = p.joint_limits[2 * (arm - 1) + (i - 1)]
            joints.append(
                yourdfpy.Joint(
                    name=f"arm{arm}_joint{i}",
                    type="revolute",
                    parent=parent,
                    child=link_name,
                    origin=origin,
                    axis=np.array([0.0, 0.0, 1.0]),
                    dynamics=yourdfpy.Dynamics(damping=p.damping, friction=0.0),
                    limit=yourdfpy.Limit(
                        effort=p.effort_limit, velocity=p.velocity_limit, lower=lower, upper=upper
                    ),
                )
            )
            links.append(
                yourdfpy.Link(
                    name=link_name,
                    inertial=yourdfpy.Inertial(
                        origin=_rpy_xyz((k, 0.0, 0.0)), mass=p.link_mass, inertia=inertia
                    ),
                    visuals=[
                        yourdfpy.Visual(
                            name=f"{link_name}_rod",
                            origin=_rpy_xyz((L / 2.0, 0.0, 0.0), (0.0, math.pi / 2.0, 0.0)),
                            geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=r, length=L)),
                            material=color,
                        ),
                        yourdfpy.Visual(
                            name=f"{link_name}_joint",
                            origin=_rpy_xyz((0.0, 0.0, 0.0)),
                            geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=1.6 * r, length=4.0 * r)),
                            material=yourdfpy.Material(name="base_color"),
                        ),
                    ],
                )
            )
        joints.append(
            yourdfpy.Joint(
                name=f"arm{arm}_tip_joint",
                type="fixed",
                parent=f"arm{arm}_link2",
                child=f"arm{arm}_tip",
                origin=_rpy_xyz((L, 0.0, 0.0)),
            )
        )
        links.append(
            yourdfpy.Link(
                name=f"arm{arm}_tip",
                visuals=[
                    yourdfpy.Visual(
                        name=f"arm{arm}_tip_ball",
                        origin=_rpy_xyz((0.0, 0.0, 0.0)),
                        geometry=yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=1.5 * r)),
                        material=yourdfpy.Material(name="tip_color"),
                    )
                ],
            )
        )
    world = yourdfpy.Link(name="world", visuals=base_visuals)
    return yourdfpy.Robot(name=PAPER_ROBOT, links=[world, *links], joints=joints, materials=materials)


def paper_robot_urdf(params: PaperRobotParameters | None = None) -> str:
    """The paper robot's URDF text, as written by yourdfpy."""
    from lxml import etree  # yourdfpy's own XML backend

    urdf = yourdfpy.URDF(robot=paper_robot(params), build_scene_graph=False, load_meshes=False)
    # yourdfpy's write_xml_string drops its keyword arguments (it passes them
    # positionally to lxml), so pretty-print the element tree here.
    text: bytes = etree.tostring(urdf.write_xml(), xml_declaration=True, encoding="utf-8", pretty_print=True)
    return text.decode("utf-8")


def write_paper_robot(path: str | os.PathLike[str], params: PaperRobotParameters | None = None) -> Path:
    """Generate the paper robot's URDF from ``params`` and write it to ``path``."""
    return atomic_write_text(path, paper_robot_urdf(params))


def _urdf_dir() -> Path:
    """Folder of the shipped URDFs: inside the installed package, or the
    repository's top-level ``urdf/`` for a source checkout."""
    packaged = resources.files("dsc_framework") / "urdf"
    if packaged.is_dir():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parents[2] / "urdf"
    if checkout.is_dir():
        return checkout
    raise URDFNotFound(str(packaged))  # pragma: no cover - broken installation


def shipped_urdfs() -> dict[str, Path]:
    """Name -> path of every URDF shipped with the package."""
    return {p.stem: p for p in sorted(_urdf_dir().glob("*.urdf"))}


def urdf_path(name: str = PAPER_ROBOT) -> Path:
    """Path of a shipped URDF by name (``"paper_dual_arm"`` ...)."""
    found = shipped_urdfs()
    if name not in found:
        raise NameNotFound(name, found)
    return found[name]
