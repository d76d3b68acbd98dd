"""URDF descriptions: the shipped robots, the paper's robot generated from its
parameters (Table 1), planar dual arms with any number of links per arm (the
paper's robot is the two-link case), and lookup of the URDF files shipped with
the package.

yourdfpy builds and writes the XML; Pinocchio never sees anything but the
written text, so the shipped file and the generator cannot drift apart
(``tests/model/test_description.py`` compares them).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, NameNotFound, URDFNotFound
from ..fileio import atomic_write_text

if TYPE_CHECKING:  # yourdfpy (and trimesh, scipy under it) is imported where a URDF is read or built
    import yourdfpy

__all__ = [
    "PaperRobotParameters",
    "paper_robot",
    "paper_robot_urdf",
    "write_paper_robot",
    "shipped_urdfs",
    "urdf_path",
    "PAPER_ROBOT",
    "PLANAR_3LINK_ROBOT",
    "PlanarDualArmParameters",
    "planar_dual_arm",
    "planar_dual_arm_urdf",
    "write_planar_dual_arm",
    "robot_xml",
    "urdf_origin",
]

#: Name of the shipped URDF of the paper's dual-arm robot.
PAPER_ROBOT = "paper_dual_arm"
#: Name of the shipped URDF of the 6-DOF planar dual arm (three links per arm).
PLANAR_3LINK_ROBOT = "planar_dual_arm_3link"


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
    #: They contain the paper's references on the elbow branches of docs/paper.md, C3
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


def urdf_origin(xyz: tuple[float, float, float], rpy: tuple[float, float, float] = (0, 0, 0)) -> np.ndarray:
    """The 4x4 homogeneous transform of a URDF ``<origin xyz rpy>`` (roll-pitch-yaw
    about fixed x, y, z axes, R = Rz(yaw) Ry(pitch) Rx(roll)); used for the joints
    this package writes (here and in :mod:`.compose`)."""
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


@dataclass(frozen=True)
class PlanarDualArmParameters:
    r"""Parameters of a planar dual arm with ``links_per_arm`` equal links per arm
    (the paper's robot is the case ``links_per_arm = 2``, :class:`PaperRobotParameters`).

    Every link is a uniform rod of the same mass, length and inertia; every
    joint axis is z, so gravity (-z) gives G(q) = 0. Lengths in [m], masses in
    [kg], inertias in [kg m^2], damping in [N m s/rad], limits in [rad],
    [N m] and [rad/s].

    Attributes:
        links_per_arm: links (and revolute joints) of each arm, >= 1.
        name: the robot's name (the URDF's ``<robot name>``).
        joint_limits: (lower, upper) per joint, arm 1's joints first; None
            gives (-pi, pi) for every joint except arm 2's first joint,
            (0, 2 pi) (arm 2 starts pointing along -x, q = pi).
        The other fields are those of :class:`PaperRobotParameters`.
    """

    links_per_arm: int = 3
    name: str = "planar_dual_arm_3link"
    link_mass: float = 1.0
    link_inertia: float = 1.0 * 0.8**2 / 12.0
    link_length: float = 0.8
    com_distance: float = 0.4
    damping: float = 110.0
    base_distance: float = 1.2
    link_radius: float = 0.03
    axial_inertia: float = 1.0e-3
    joint_limits: tuple[tuple[float, float], ...] | None = None
    effort_limit: float = 2000.0
    velocity_limit: float = 20.0

    def __post_init__(self) -> None:
        n = self.links_per_arm
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise InputError(f"links_per_arm must be an integer >= 1, got {n!r}")
        for key in (
            "link_mass",
            "link_inertia",
            "link_length",
            "link_radius",
            "axial_inertia",
            "effort_limit",
            "velocity_limit",
        ):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise InputError(f"{key} must be a finite number > 0, got {value!r}")
        for key in ("com_distance", "damping", "base_distance"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise InputError(f"{key} must be a finite number >= 0, got {value!r}")
        if self.joint_limits is not None and len(self.joint_limits) != 2 * n:
            raise InputError(
                f"joint_limits needs {2 * n} (lower, upper) pairs (2 arms x {n} joints), got {len(self.joint_limits)}"
            )

    def limits(self) -> tuple[tuple[float, float], ...]:
        """The joint limits in use (see ``joint_limits``)."""
        if self.joint_limits is not None:
            return tuple((float(lo), float(hi)) for lo, hi in self.joint_limits)
        n = self.links_per_arm
        out = [(-math.pi, math.pi)] * (2 * n)
        out[n] = (0.0, 2.0 * math.pi)
        return tuple(out)


def planar_dual_arm(params: PlanarDualArmParameters | None = None) -> yourdfpy.Robot:
    """A planar dual arm (Fig. 1 of the paper, generalised to n links per arm)
    as a yourdfpy ``Robot``.

    Arm 1 (the right arm) has its base at (+d2/2, 0) and joints
    ``arm1_joint1`` ... ``arm1_joint<n>`` (each relative to the previous
    link); arm 2 (the left arm) has its base at (-d2/2, 0) and joints
    ``arm2_joint1`` ... Joint axes are z, so gravity (-z) gives G(q) = 0.
    The tool frames ``arm1_tip`` and ``arm2_tip`` sit at the last links' ends.
    """
    import yourdfpy

    p = params or PlanarDualArmParameters()
    n = p.links_per_arm
    limits = p.limits()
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
                origin=urdf_origin((x_base, 0.0, -2.0 * r)),
                geometry=yourdfpy.Geometry(box=yourdfpy.Box(size=np.array([0.2, 0.2, 0.04]))),
                material=yourdfpy.Material(name="base_color"),
            )
        )
        for i in range(1, n + 1):
            link_name = f"arm{arm}_link{i}"
            parent = "world" if i == 1 else f"arm{arm}_link{i - 1}"
            origin = urdf_origin((x_base, 0.0, 0.0)) if i == 1 else urdf_origin((L, 0.0, 0.0))
            lower, upper = limits[n * (arm - 1) + (i - 1)]
            joints.append(
                yourdfpy.Joint(
                    name=f"arm{arm}_joint{i}",
                    type="revolute",
                    parent=parent,
                    child=link_name,
                    origin=origin,
                    axis=np.array([0.0, 0.0, 1.0]),
                    dynamics=yourdfpy.Dynamics(damping=p.damping, friction=0.0),
                    limit=yourdfpy.Limit(effort=p.effort_limit, velocity=p.velocity_limit, lower=lower, upper=upper),
                )
            )
            links.append(
                yourdfpy.Link(
                    name=link_name,
                    inertial=yourdfpy.Inertial(origin=urdf_origin((k, 0.0, 0.0)), mass=p.link_mass, inertia=inertia),
                    visuals=[
                        yourdfpy.Visual(
                            name=f"{link_name}_rod",
                            origin=urdf_origin((L / 2.0, 0.0, 0.0), (0.0, math.pi / 2.0, 0.0)),
                            geometry=yourdfpy.Geometry(cylinder=yourdfpy.Cylinder(radius=r, length=L)),
                            material=color,
                        ),
                        yourdfpy.Visual(
                            name=f"{link_name}_joint",
                            origin=urdf_origin((0.0, 0.0, 0.0)),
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
                parent=f"arm{arm}_link{n}",
                child=f"arm{arm}_tip",
                origin=urdf_origin((L, 0.0, 0.0)),
            )
        )
        links.append(
            yourdfpy.Link(
                name=f"arm{arm}_tip",
                visuals=[
                    yourdfpy.Visual(
                        name=f"arm{arm}_tip_ball",
                        origin=urdf_origin((0.0, 0.0, 0.0)),
                        geometry=yourdfpy.Geometry(sphere=yourdfpy.Sphere(radius=1.5 * r)),
                        material=yourdfpy.Material(name="tip_color"),
                    )
                ],
            )
        )
    world = yourdfpy.Link(name="world", visuals=base_visuals)
    return yourdfpy.Robot(name=p.name, links=[world, *links], joints=joints, materials=materials)


def _paper_as_planar(params: PaperRobotParameters | None) -> PlanarDualArmParameters:
    p = params or PaperRobotParameters()
    return PlanarDualArmParameters(links_per_arm=2, name=PAPER_ROBOT, **asdict(p))


def paper_robot(params: PaperRobotParameters | None = None) -> yourdfpy.Robot:
    """The paper's dual-arm robot (Fig. 1, Table 1) as a yourdfpy ``Robot``:
    :func:`planar_dual_arm` with two links per arm.

    Arm 1 (the right arm) has its base at (+d2/2, 0), joints ``arm1_joint1``
    (q1) and ``arm1_joint2`` (q2, relative); arm 2 (the left arm) has its base
    at (-d2/2, 0), joints ``arm2_joint1`` (q3) and ``arm2_joint2`` (q4). Joint
    axes are z, so gravity (-z) gives G(q) = 0. The tool frames ``arm1_tip`` and
    ``arm2_tip`` sit at the link ends (L from the elbow).
    """
    return planar_dual_arm(_paper_as_planar(params))


def robot_xml(robot: yourdfpy.Robot) -> str:
    """A yourdfpy ``Robot`` as URDF text (pretty-printed, with the XML declaration)."""
    import yourdfpy
    from lxml import etree  # yourdfpy's own XML backend

    urdf = yourdfpy.URDF(robot=robot, build_scene_graph=False, load_meshes=False)
    # yourdfpy's write_xml_string drops its keyword arguments (it passes them
    # positionally to lxml), so pretty-print the element tree here.
    text: bytes = etree.tostring(urdf.write_xml(), xml_declaration=True, encoding="utf-8", pretty_print=True)
    return text.decode("utf-8")


def planar_dual_arm_urdf(params: PlanarDualArmParameters | None = None) -> str:
    """A planar dual arm's URDF text, as written by yourdfpy."""
    return robot_xml(planar_dual_arm(params))


def write_planar_dual_arm(path: str | os.PathLike[str], params: PlanarDualArmParameters | None = None) -> Path:
    """Generate a planar dual arm's URDF from ``params`` and write it to ``path``."""
    return atomic_write_text(path, planar_dual_arm_urdf(params))


def paper_robot_urdf(params: PaperRobotParameters | None = None) -> str:
    """The paper robot's URDF text, as written by yourdfpy."""
    return robot_xml(paper_robot(params))


def write_paper_robot(path: str | os.PathLike[str], params: PaperRobotParameters | None = None) -> Path:
    """Generate the paper robot's URDF from ``params`` and write it to ``path``."""
    return atomic_write_text(path, paper_robot_urdf(params))


def _urdf_dir() -> Path:
    """Folder of the shipped URDFs: inside the installed package, or the
    repository's top-level ``urdf/`` for a source checkout."""
    packaged = resources.files("dsc_framework") / "urdf"
    if packaged.is_dir():
        return Path(str(packaged))
    checkout = Path(__file__).resolve().parents[3] / "urdf"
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
