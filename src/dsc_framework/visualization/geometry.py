"""The visual geometry of a robot: its URDF visuals as meshcat shapes per joint."""

from __future__ import annotations

import os
import re
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import InputError, ModelError
from ..results.result import SimulationResult
from .backend import load_meshcat
from .collada import check_collada, read_collada
from .inputs import PathsLike, build_model, compare_robot, resolve_package_dirs, robot_meta, urdf_text
from .meshes import Part, pack_mesh


@dataclass
class _Shape:
    """One meshcat object of a robot: geometry, colour, static transform in its joint's frame."""

    name: str
    geometry: Any  # a meshcat.geometry.Geometry
    rgba: tuple[float, ...]  # r, g, b, a in [0, 1]
    placement: np.ndarray  # 4x4, in the parent joint's frame, scale included
    outline: np.ndarray  # (k, 3) points, in the geometry's own coordinates, whose convex hull holds it


@dataclass
class RobotScene:
    name: str
    model: pin.Model
    data: pin.Data
    shapes_by_joint: dict[int, list[_Shape]]


def sanitize(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name) or "_"


_CYLINDER_Y_TO_Z = np.array(  # meshcat / three.js cylinders run along y; URDF's along z
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)


def box_corners(lo: Sequence[float] | np.ndarray, hi: Sequence[float] | np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box ``lo .. hi``."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    pick = np.array([[(k >> i) & 1 for i in range(3)] for k in range(8)], dtype=bool)
    return np.where(pick, hi, lo)


def _mesh_triangles(geom: Any) -> tuple[np.ndarray, np.ndarray] | None:
    """(vertices, faces) of a geometry Coal loaded as triangles, else None."""
    if not (hasattr(geom, "vertices") and hasattr(geom, "tri_indices")):
        return None
    vertices = np.asarray(geom.vertices(), dtype=float).reshape(-1, 3)
    try:
        triangles = list(geom.tri_indices())  # some Coal versions return all of them ...
    except TypeError:  # ... others (Boost.Python.ArgumentError) take an index
        triangles = [geom.tri_indices(i) for i in range(int(geom.num_tris))]
    faces = np.array([(t[0], t[1], t[2]) for t in triangles], dtype=np.int64).reshape(-1, 3)
    return vertices, faces


def _shapes_of(obj: pin.GeometryObject, meshes: dict[Any, list[Part]]) -> list[Part]:
    """The meshcat parts of a Pinocchio geometry object, or [] when its
    geometry type is not supported (a warning is issued). ``meshes`` caches
    the packed mesh of each (mesh file, scale, colouring) already seen.

    A mesh's triangles come from the file for COLLADA (with its materials'
    colours unless the URDF gives the visual a material), else from Coal."""
    mg = load_meshcat().geometry

    geom = obj.geometry
    kind = type(geom).__name__
    eye = np.eye(4)
    mesh_path = str(getattr(obj, "meshPath", "") or "")
    if kind == "Box":
        half = np.asarray(geom.halfSide, dtype=float)
        return [Part("", mg.Box([float(x) for x in 2.0 * half]), eye, box_corners(-half, half))]
    if kind == "Sphere":
        r = float(geom.radius)
        return [Part("", mg.Sphere(r), eye, box_corners([-r] * 3, [r] * 3))]
    if kind == "Ellipsoid":
        radii = np.asarray(geom.radii, dtype=float)
        return [Part("", mg.Ellipsoid([float(x) for x in radii]), eye, box_corners(-radii, radii))]
    if kind in ("Cylinder", "Cone", "Capsule"):
        r, h = float(geom.radius), float(geom.halfLength)
        along_y = box_corners([-r, -h, -r], [r, h, r])  # meshcat's cylinders run along y
        if kind == "Cone":
            return [Part("", mg.Cylinder(2.0 * h, radiusTop=0.0, radiusBottom=r), _CYLINDER_Y_TO_Z, along_y)]
        parts = [Part("", mg.Cylinder(2.0 * h, r), _CYLINDER_Y_TO_Z, along_y)]
        if kind == "Capsule":
            top, bottom = np.eye(4), np.eye(4)
            top[2, 3], bottom[2, 3] = h, -h
            ball = box_corners([-r] * 3, [r] * 3)
            parts += [Part("_cap0", mg.Sphere(r), top, ball), Part("_cap1", mg.Sphere(r), bottom, ball)]
        return parts
    scale = np.asarray(obj.meshScale, dtype=float)
    fill = None if obj.overrideMaterial else tuple(float(c) for c in np.asarray(obj.meshColor)[:3])
    key = (mesh_path, tuple(scale), fill) if mesh_path else id(geom)
    if key not in meshes:
        collada = read_collada(mesh_path) if Path(mesh_path).suffix.lower() == ".dae" else None
        triangles = _mesh_triangles(geom) if collada is None else None
        if collada is not None:
            vertices, faces, rgb = collada
            colours = None
            if fill is not None and not np.all(np.isnan(rgb)):  # materials without a colour: the URDF's
                colours = np.where(np.isnan(rgb), np.asarray(fill), rgb)
            meshes[key] = pack_mesh(vertices, faces, colours)
        elif triangles is not None:
            # Coal's triangles are already scaled by meshScale: undo it (the placement applies it)
            vertices, faces = triangles
            meshes[key] = pack_mesh(vertices / np.where(scale == 0.0, 1.0, scale), faces)
        else:
            meshes[key] = []
    if meshes[key]:
        return meshes[key]
    warnings.warn(
        f"geometry {obj.name!r} ({kind}, {mesh_path or 'no mesh file'}) cannot be drawn; skipped",
        UserWarning,
        stacklevel=3,
    )
    return []


def robot_scene(
    result: SimulationResult,
    urdf: str | os.PathLike[str] | None,
    package_dirs: PathsLike,
    built: dict[tuple[str, tuple[str, ...]], RobotScene],
) -> RobotScene:
    """The robot of a run; ``built`` caches the scenes of the URDFs already
    loaded, so runs of the same robot share one model and one set of shapes."""
    robot = robot_meta(result)
    if urdf is not None:
        text, path = urdf_text(urdf)
        where = str(path) if path else "<string>"
    else:
        text, path, where = robot["urdf"], None, f"run meta of robot {robot.get('name', '?')!r}"
    dirs = resolve_package_dirs(package_dirs, path.parent if path is not None else None)
    scene = built.get((text, tuple(dirs)))
    if scene is None:
        model, name = build_model(text, where)
        compare_robot(result, robot, model, name, where)
        scene = RobotScene(name, model, model.createData(), _visual_shapes(model, text, dirs, name))
        built[text, tuple(dirs)] = scene
    else:
        compare_robot(result, robot, scene.model, scene.name, where)
    q = np.asarray(result.q)
    if q.ndim != 2 or q.shape[1] != scene.model.nq:
        raise InputError(f"the run's q has shape {q.shape}; robot {scene.name!r} needs (N, {scene.model.nq})")
    return scene


def check_visuals(text: str, where: str) -> None:
    """Load a URDF's visual geometry as a playback page does (its mesh files
    read, COLLADA scenes bounded), so that a mesh that cannot be drawn fails
    before a run rather than after its files are written. Warnings as
    :func:`robot_scene`'s; :class:`ModelError` or :class:`InputError` otherwise."""
    model, name = build_model(text, where)
    _visual_shapes(model, text, [], name)


def _check_meshes(text: str, dirs: list[str]) -> None:
    """Check each COLLADA mesh file the URDF's visuals name (a path, or a
    ``package://`` name under one of ``dirs``) before Pinocchio's loader
    builds it (:func:`~.collada.check_collada`)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError:
        return  # the model's loader reports it
    for mesh in root.iter("mesh"):
        filename = mesh.get("filename") or ""
        if not filename.lower().endswith(".dae"):
            continue
        if filename.startswith("file://"):
            candidates = [filename[len("file://") :]]
        elif filename.startswith("package://"):
            rest = filename[len("package://") :]
            candidates = [os.path.join(d, r) for d in dirs for r in (rest, rest.partition("/")[2]) if r]
        else:
            candidates = [filename]
        found = next((c for c in candidates if os.path.isabs(c) and os.path.isfile(c)), None)
        if found is not None:
            check_collada(found)


def _visual_shapes(model: pin.Model, text: str, dirs: list[str], name: str) -> dict[int, list[_Shape]]:
    _check_meshes(text, dirs)
    try:
        gmodel = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, package_dirs=dirs)
    except Exception as err:
        raise ModelError(
            f"cannot load the visual geometry of robot {name!r}: {err} "
            f"(searched package_dirs {dirs}; pass package_dirs= the folder that holds the meshes)"
        ) from err
    shapes: dict[int, list[_Shape]] = {}
    used: set[str] = set()
    meshes: dict[Any, list[Part]] = {}
    for obj in gmodel.geometryObjects:
        scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
        r, g, b, a = (float(c) for c in np.asarray(obj.meshColor, dtype=float))
        for part in _shapes_of(obj, meshes):
            base = sanitize(obj.name + part.suffix)
            node, k = base, 1
            while node in used:
                k += 1
                node = f"{base}_{k}"
            used.add(node)
            placement = obj.placement.homogeneous @ scale @ part.intrinsic
            rgba = (r, g, b, a) if part.rgb is None else (*part.rgb, a)
            shape = _Shape(node, part.geometry, rgba, placement, part.outline)
            shapes.setdefault(int(obj.parentJoint), []).append(shape)
    return shapes
