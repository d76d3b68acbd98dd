r"""Compose one multi-arm URDF from single-arm URDFs (yourdfpy).

Each arm is a URDF (a robot spec, a path or the XML text) placed at a base
pose in the world, with a name prefix on every link, joint and material so
that two copies of the same arm can live in one model:

.. code-block:: python

    text = compose_arms([
        ArmPlacement("example-robot-data:ur5", prefix="right_", xyz=(0.0, -0.45, 0.0)),
        ArmPlacement("example-robot-data:ur5", prefix="left_", xyz=(0.0, 0.45, 0.0)),
    ])
    robot = RobotModel.from_urdf(text)

The composed URDF has a root link ``world``; each arm's root link (prefixed)
hangs from it by a fixed joint ``<prefix>base_joint`` whose origin is the
arm's base placement (``xyz`` [m], ``rpy`` [rad], URDF conventions). Mesh
filenames are made absolute (``package://`` resolved through the arms'
package folders), so the composed text draws without further search paths.
Transmissions and gazebo elements (simulator plumbing) are dropped.

Pinocchio merges fixed joints into their parents, so the composed model's
dynamics are block diagonal: each arm's block equals that arm alone, and its
tool-frame Jacobians are the arm's own, rotated by the base placement
(``tests/model/test_compose.py`` checks both).
"""

from __future__ import annotations

import io
import os
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import InputError, ModelError
from .description import robot_xml, urdf_origin
from .robots import resolve_mesh, resolve_robot

if TYPE_CHECKING:  # yourdfpy (and trimesh, scipy under it) is imported where a URDF is read or built
    import yourdfpy

__all__ = ["ArmPlacement", "base_placement", "compose_arms"]


@dataclass(frozen=True)
class ArmPlacement:
    """One arm of a composed robot.

    Attributes:
        urdf: a robot spec (shipped name, ``example-robot-data:NAME``, path) or URDF text.
        prefix: prepended to every link, joint and material name (non-empty, unique per arm).
        xyz: base position [m] in the world.
        rpy: base orientation [rad] (roll, pitch, yaw about fixed x, y, z).
        package_dirs: extra folders for ``package://`` mesh URIs.
    """

    urdf: str | os.PathLike[str]
    prefix: str
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)
    package_dirs: tuple[str, ...] = field(default_factory=tuple)

    def __post_init__(self) -> None:
        if not isinstance(self.prefix, str) or not self.prefix:
            raise InputError(f"arm prefix must be a non-empty string, got {self.prefix!r}")
        for key in ("xyz", "rpy"):
            value = getattr(self, key)
            try:
                arr = np.asarray(value, dtype=float)
            except (TypeError, ValueError):
                arr = np.zeros(0)
            if arr.shape != (3,) or not np.all(np.isfinite(arr)):
                raise InputError(f"arm {self.prefix!r}: {key} must be 3 finite numbers, got {value!r}")
            object.__setattr__(self, key, tuple(float(x) for x in arr))


def _load_arm(arm: ArmPlacement, base_dir: Path | None) -> tuple[yourdfpy.Robot, Path | None, tuple[Path, ...]]:
    """The arm's yourdfpy robot, its URDF folder and its package folders."""
    import yourdfpy

    if isinstance(arm.urdf, str) and "<robot" in arm.urdf:
        source: object = io.BytesIO(arm.urdf.encode("utf-8"))
        folder, pkgs = None, tuple(Path(p) for p in arm.package_dirs)
        where = f"arm {arm.prefix!r} (<string>)"
    else:
        src = resolve_robot(os.fspath(arm.urdf), base_dir, arm.package_dirs)
        source, folder, pkgs = str(src.path), src.path.parent, src.package_dirs
        where = f"arm {arm.prefix!r} ({src.path})"
    try:
        urdf = yourdfpy.URDF.load(
            source,
            build_scene_graph=False,
            load_meshes=False,
            build_collision_scene_graph=False,
            load_collision_meshes=False,
        )
    except Exception as err:  # yourdfpy/lxml raise many kinds
        raise ModelError(f"cannot read the URDF of {where}: {err}") from err
    return urdf.robot, folder, pkgs


def _root_link(robot: yourdfpy.Robot, prefix: str) -> str:
    children = {j.child for j in robot.joints}
    roots = [link.name for link in robot.links if link.name not in children]
    if len(roots) != 1:
        raise ModelError(f"arm {prefix!r} ({robot.name!r}) must have exactly one root link, found {roots}")
    return roots[0]


def _prefixed(robot: yourdfpy.Robot, prefix: str, folder: Path | None, pkgs: Sequence[Path]) -> yourdfpy.Robot:
    """A copy of ``robot`` with every name prefixed and every mesh filename absolute."""
    import yourdfpy

    def geom(g: yourdfpy.Geometry | None) -> yourdfpy.Geometry | None:
        if g is None or g.mesh is None:
            return g
        return replace(g, mesh=replace(g.mesh, filename=resolve_mesh(g.mesh.filename, folder, pkgs)))

    def material(m: yourdfpy.Material | None) -> yourdfpy.Material | None:
        if m is None:
            return None
        return replace(m, name=prefix + m.name if m.name else m.name)

    links = []
    for link in robot.links:
        visuals = [replace(v, geometry=geom(v.geometry), material=material(v.material)) for v in link.visuals]
        collisions = [replace(c, geometry=geom(c.geometry)) for c in link.collisions]
        links.append(replace(link, name=prefix + link.name, visuals=visuals, collisions=collisions))
    joints = []
    for j in robot.joints:
        mimic = replace(j.mimic, joint=prefix + j.mimic.joint) if j.mimic is not None else None
        joints.append(replace(j, name=prefix + j.name, parent=prefix + j.parent, child=prefix + j.child, mimic=mimic))
    materials = [material(m) for m in robot.materials]
    return yourdfpy.Robot(name=robot.name, links=links, joints=joints, materials=materials)


def compose_arms(
    arms: Sequence[ArmPlacement], name: str = "dual_arm", base_dir: str | os.PathLike[str] | None = None
) -> str:
    """One URDF text holding every arm of ``arms`` at its base placement.

    Args:
        arms: the arms (two for a dual arm; one or more work).
        name: the composed robot's name.
        base_dir: folder that relative URDF paths are taken from.

    Raises:
        InputError: no arms, or two arms with the same prefix.
        ModelError: an arm's URDF cannot be read, has no single root link, or
            the prefixed names collide.
    """
    import yourdfpy

    if not arms:
        raise InputError("compose_arms needs at least one arm")
    prefixes = [a.prefix for a in arms]
    if len(set(prefixes)) != len(prefixes):
        raise InputError(f"every arm needs its own prefix, got {prefixes}")
    base = Path(base_dir) if base_dir is not None else None
    links: list[yourdfpy.Link] = [yourdfpy.Link(name="world")]
    joints: list[yourdfpy.Joint] = []
    materials: list[yourdfpy.Material] = []
    for arm in arms:
        robot, folder, pkgs = _load_arm(arm, base)
        root = _root_link(robot, arm.prefix)
        pre = _prefixed(robot, arm.prefix, folder, pkgs)
        links += pre.links
        joints.append(
            yourdfpy.Joint(
                name=f"{arm.prefix}base_joint",
                type="fixed",
                parent="world",
                child=arm.prefix + root,
                origin=urdf_origin(arm.xyz, arm.rpy),
            )
        )
        joints += pre.joints
        materials += [m for m in pre.materials if m is not None]
    for kind, names in (
        ("link", [lk.name for lk in links]),
        ("joint", [j.name for j in joints]),
        ("material", [m.name for m in materials]),
    ):
        seen: set[str] = set()
        for n in names:
            if n in seen:
                raise ModelError(f"composed robot {name!r} has two {kind}s named {n!r}: choose other prefixes")
            seen.add(n)
    return robot_xml(yourdfpy.Robot(name=name, links=links, joints=joints, materials=materials))


def base_placement(xyz: Sequence[float], rpy: Sequence[float]) -> np.ndarray:
    """The 4x4 homogeneous transform of a base placement (URDF xyz, rpy)."""
    return urdf_origin(tuple(float(x) for x in xyz), tuple(float(a) for a in rpy))  # type: ignore[arg-type]
