"""Meshcat playback of saved runs: a self-contained HTML page and a live viewer.

This is the only module of the package that imports meshcat (lazily, inside
functions). It draws, for every run:

* the robot's **visual** geometry, read by Pinocchio from the URDF text the
  run carries (``result.meta["robot"]["urdf"]``): boxes, cylinders, spheres,
  capsules, cones, ellipsoids and mesh files, in the URDF's material colours.
  COLLADA (.dae) files are read here, in their own materials' colours when the
  URDF gives the visual none; other formats (STL, OBJ, ...) through the
  triangles Coal loaded. Meshes are sent as compact three.js buffers (int16
  positions, int8 normals with sharp edges kept, 16-bit indices), and the HTML
  page stores each distinct buffer once, however many runs (or arms of a
  composed robot) use it;
* the actual tool-frame paths (solid lines) and their references (dashed);
* the load as a box of its real size (``meta["load"]["size"]``) at
  ``load_position``: solid while ``grasp_active``, a faint ghost otherwise;
* a meshcat animation of the motion at its true time scale, sampled at
  ``fps`` frames per second of motion time (:func:`frame_samples`);
* a camera that frames the whole scene over the whole motion
  (:meth:`Playback.bounds`, :func:`frame_box`): a 3/4 view, z up (a planar
  robot is seen from above, tilted). The live viewer's camera keeps looking
  at the world origin (meshcat's orbit controls cannot be re-aimed through
  its protocol) from where it sees the whole scene.

Two outputs share the same scene (:class:`Playback`):

* :func:`export_html` writes one HTML file with meshcat's viewer JavaScript
  inlined and the scene embedded. No meshcat server is started for it: the
  scene commands are recorded in-process (the same msgpack bytes meshcat's
  server would store) and the page is assembled from meshcat's bundled
  ``main.min.js``, so no process or port is ever left behind. The page plays
  the motion on load; ``page.html#t=1.5`` opens it paused at 1.5 s.
* :class:`LivePlayer` / :func:`play` start (or connect to) a meshcat server
  on localhost and play one or several runs in the browser; extra runs are
  drawn faded, each under its controller's name.

Remote resources: the bundled ``main.min.js`` (meshcat 0.3.2) contains two
URL-like strings, neither fetched: ``http://www.w3.org/1999/xhtml`` (four
times, the XML namespace argument of ``document.createElementNS``) and
``ws://${location.host}`` (the default address of ``Viewer.connect()``, which
the exported page never calls). The page has no ``<script src>``, ``<link
href>`` or any other reference that loads a URL.
"""

from __future__ import annotations

import base64
import contextlib
import functools
import html as html_lib
import itertools
import json
import math
import os
import re
import socket
import subprocess
import sys
import threading
import time
import warnings
import weakref
import xml.etree.ElementTree as ET
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from .errors import InputError, ModelError, ViewerError
from .fileio import atomic_write_text
from .result import SimulationResult

__all__ = [
    "DEFAULT_FPS",
    "LivePlayer",
    "Playback",
    "ViewerError",
    "check_robot_matches",
    "export_html",
    "frame_box",
    "frame_samples",
    "frame_times",
    "play",
    "stop_all",
]

#: Default animation rate [frames per second of motion time].
DEFAULT_FPS = 30.0

#: Opacity of the robots of the second and later runs in a comparison.
FADED_OPACITY = 0.35

_REFERENCE_COLOR = 0x7CFC00  # dashed reference paths (lawn green)
_PATH_COLORS = (0xD62728, 0x9467BD, 0x8C564B, 0xE377C2, 0x17BECF, 0x7F7F7F)  # actual paths, per run
_LOAD_COLOR = 0xE8B02E
_LOAD_GHOST_OPACITY = 0.2
_SCENE_ROOT = "dsc"
#: The tool paths are drawn through the samples that keep them within this
#: fraction of the scene's size of the recorded path (10 um in a 1 m scene).
_PATH_TOLERANCE = 1e-5
_CAMERA_FOV = 75.0  # meshcat's default camera: vertical field of view [deg]
_CAMERA_ASPECT = 4.0 / 3.0  # the views are framed for windows at least this wide (width / height)


def _meshcat() -> Any:
    """meshcat, imported on first use (without the DeprecationWarning its
    server module emits under pyzmq >= 17)."""
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r"zmq\.eventloop\.ioloop is deprecated", category=DeprecationWarning)
        import meshcat
        import meshcat.animation
        import meshcat.geometry
        import meshcat.path
        import meshcat.transformations
    return meshcat


# ====================================================================== frames
def frame_times(duration: float, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Animation frame times [s] from 0 to ``duration``: ``k / fps`` for
    ``k = 0 .. floor(duration * fps)``, so ``floor(duration * fps) + 1`` frames.

    A duration that is a whole number of frame periods up to floating-point
    rounding keeps its last frame (``1999 * 0.001 * 1000`` is
    ``1998.9999999999998``, still 2000 frames at 1000 fps).
    """
    fps = _check_fps(fps)
    duration = float(duration)
    if not math.isfinite(duration) or duration < 0.0:
        raise InputError(f"duration must be a finite number >= 0 [s], got {duration!r}")
    count = int(math.floor(duration * fps + 1e-6)) + 1
    return np.arange(count, dtype=float) / fps


def frame_samples(t: Sequence[float] | np.ndarray, fps: float = DEFAULT_FPS) -> tuple[np.ndarray, np.ndarray]:
    """Decimate a run sampled at times ``t`` to ``fps`` frames per second.

    Returns ``(times, indices)``: the frame times [s] relative to ``t[0]``
    (:func:`frame_times` of the run's duration ``t[-1] - t[0]``) and, for each
    frame, the index of the sample nearest to it.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise InputError(f"t must be a non-empty 1-D array of times [s], got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError("t has non-finite entries")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise InputError("t must be strictly increasing")
    times = frame_times(t[-1] - t[0], fps)
    rel = t - t[0]
    right = np.clip(np.searchsorted(rel, times), 1, max(t.size - 1, 1))
    left = right - 1
    if t.size == 1:
        return times, np.zeros(times.size, dtype=int)
    nearer_left = np.abs(times - rel[left]) <= np.abs(rel[right] - times)
    return times, np.where(nearer_left, left, right).astype(int)


def _check_fps(fps: float) -> float:
    try:
        value = float(fps)
    except (TypeError, ValueError) as err:
        raise InputError(f"fps must be a positive number, got {fps!r}") from err
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"fps must be a positive number, got {fps!r}")
    return value


def _check_speed(speed: float) -> float:
    try:
        value = float(speed)
    except (TypeError, ValueError) as err:
        raise InputError(f"speed must be a positive number, got {speed!r}") from err
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"speed must be a positive number, got {speed!r}")
    return value


# ====================================================================== inputs
RunLike = SimulationResult | str | os.PathLike
PathsLike = str | os.PathLike | Sequence[str | os.PathLike] | None


def _as_results(results: RunLike | Iterable[RunLike]) -> list[SimulationResult]:
    """One or several runs given as results or run-file paths."""
    if isinstance(results, (SimulationResult, str, os.PathLike)):
        items: list[Any] = [results]
    else:
        try:
            items = list(results)
        except TypeError:
            raise InputError(
                f"expected a SimulationResult, a run file or a list of them, got {type(results).__name__}"
            ) from None
    if not items:
        raise InputError("no run to show: the list of results is empty")
    out = []
    for item in items:
        if isinstance(item, SimulationResult):
            out.append(item)
        elif isinstance(item, (str, os.PathLike)):
            out.append(SimulationResult.load(item))  # InputError when missing or corrupt
        else:
            raise InputError(f"expected a SimulationResult or a run file path, got {type(item).__name__}")
    return out


def _robot_meta(result: SimulationResult) -> dict[str, Any]:
    robot = result.meta.get("robot")
    if not isinstance(robot, dict) or not isinstance(robot.get("urdf"), str) or "<robot" not in robot["urdf"]:
        raise InputError(
            "the run has no robot description: meta['robot']['urdf'] must hold the URDF text "
            f"(controller {result.controller!r})"
        )
    return robot


def _urdf_text(urdf: str | os.PathLike[str]) -> tuple[str, Path | None]:
    if isinstance(urdf, str) and "<robot" in urdf:
        return urdf, None
    path = Path(urdf)
    if not path.is_file():
        raise InputError(f"URDF file not found: {str(path)!r}")
    try:
        return path.read_text(encoding="utf-8"), path
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read URDF {str(path)!r}: {err}") from err


def _build_model(text: str, where: str) -> tuple[pin.Model, str]:
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ModelError(f"malformed URDF XML in {where}: {err}") from err
    if root.tag != "robot":
        raise ModelError(f"{where} is not a URDF: root element is <{root.tag}>, expected <robot>")
    try:
        model = pin.buildModelFromXML(text)
    except Exception as err:  # Pinocchio raises ValueError/RuntimeError/...
        raise ModelError(f"Pinocchio rejected the URDF {where}: {err}") from err
    return model, root.get("name") or model.name


def check_robot_matches(result: SimulationResult, urdf: str | os.PathLike[str]) -> None:
    """:class:`InputError` unless the robot of ``urdf`` (a path or XML text)
    has the run's joint names and ``nq``; the message names both robots."""
    robot = _robot_meta(result)
    text, path = _urdf_text(urdf)
    model, name = _build_model(text, str(path) if path else "<string>")
    _compare_robot(result, robot, model, name, str(path) if path else "<string>")


def _compare_robot(result: SimulationResult, robot: dict[str, Any], model: pin.Model, name: str, where: str) -> None:
    run_joints = [str(j) for j in robot.get("joint_names") or []]
    nq = robot.get("nq")
    if nq is None:
        nq = result.q.shape[1] if np.ndim(result.q) == 2 else -1
    try:
        run_nq = int(nq)
    except (TypeError, ValueError):
        raise InputError(f"meta['robot']['nq'] must be an integer, got {nq!r}") from None
    joints = list(model.names)[1:]
    # a run that does not list its joints is compared by nq alone
    if (run_joints and run_joints != joints) or run_nq != model.nq:
        raise InputError(
            f"the run's robot {robot.get('name', '?')!r} (joints {run_joints}, nq = {run_nq}) does not match "
            f"the URDF {name!r} from {where} (joints {joints}, nq = {model.nq})"
        )


def _package_dirs(package_dirs: PathsLike, extra: Path | None = None) -> list[str]:
    if package_dirs is None:
        dirs: list[str] = []
    elif isinstance(package_dirs, (str, os.PathLike)):
        dirs = [os.fspath(package_dirs)]
    else:
        dirs = [os.fspath(p) for p in package_dirs]
    for d in dirs:
        if not Path(d).is_dir():
            raise InputError(f"package/mesh directory not found: {d!r}")
    if extra is not None:
        dirs.append(str(extra))
    return dirs


# ====================================================================== geometry
@dataclass
class _Shape:
    """One meshcat object of a robot: geometry, colour, static transform in its joint's frame."""

    name: str
    geometry: Any  # a meshcat.geometry.Geometry
    rgba: tuple[float, ...]  # r, g, b, a in [0, 1]
    placement: np.ndarray  # 4x4, in the parent joint's frame, scale included
    outline: np.ndarray  # (k, 3) points, in the geometry's own coordinates, whose convex hull holds it


class _Part(NamedTuple):
    """A meshcat geometry for (part of) a Pinocchio geometry object."""

    suffix: str  # added to the object's name
    geometry: Any
    intrinsic: np.ndarray  # 4x4, from the geometry's coordinates to the object's
    outline: np.ndarray  # see _Shape
    rgb: tuple[float, ...] | None = None  # its own colour (a mesh file's material), else the URDF's


@dataclass
class _RobotScene:
    name: str
    model: pin.Model
    data: pin.Data
    shapes_by_joint: dict[int, list[_Shape]]


def _sanitize(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.\-]", "_", name) or "_"


_CYLINDER_Y_TO_Z = np.array(  # meshcat / three.js cylinders run along y; URDF's along z
    [[1.0, 0.0, 0.0, 0.0], [0.0, 0.0, -1.0, 0.0], [0.0, 1.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]]
)

#: Vertex normals are averaged over the faces around a vertex that meet it at
#: less than this angle [deg]; sharper edges keep one normal per side.
_CREASE_ANGLE = 35.0
_QUANT = 32767  # mesh positions are sent as int16 in [-_QUANT, _QUANT] (three.js "normalized" attributes)


def _box_corners(lo: Sequence[float] | np.ndarray, hi: Sequence[float] | np.ndarray) -> np.ndarray:
    """The 8 corners (8, 3) of the axis-aligned box ``lo .. hi``."""
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    pick = np.array([[(k >> i) & 1 for i in range(3)] for k in range(8)], dtype=bool)
    return np.where(pick, hi, lo)


@functools.cache
def _buffer_geometry_class() -> type:
    """A meshcat geometry that lowers to a prepared three.js ``BufferGeometry``
    (meshcat's own ``TriangularMeshGeometry`` only sends float32 positions and
    uint32 indices, without normals)."""
    mg = _meshcat().geometry

    class BufferGeometry(mg.Geometry):  # type: ignore[misc, name-defined]
        def __init__(self, data: dict[str, Any]) -> None:
            super().__init__()
            self.data = data

        def lower(self, object_data: Any) -> dict[str, Any]:
            return {"uuid": self.uuid, "type": "BufferGeometry", "data": self.data}

    return BufferGeometry


def _typed_array(array: np.ndarray, normalized: bool = False) -> dict[str, Any]:
    """A three.js typed-array attribute, its bytes as a msgpack extension that
    meshcat's viewer decodes into the typed array (type codes as in its msgpack codec)."""
    import umsgpack

    codes = {np.dtype(np.int8): ("Int8Array", 0x11), np.dtype(np.int16): ("Int16Array", 0x13),
             np.dtype(np.uint16): ("Uint16Array", 0x14), np.dtype(np.uint32): ("Uint32Array", 0x16)}  # fmt: skip
    name, code = codes[array.dtype]
    item = array.shape[1] if array.ndim == 2 else 1
    return {
        "itemSize": item,
        "type": name,
        "array": umsgpack.Ext(code, np.ascontiguousarray(array).tobytes()),
        "normalized": normalized,
    }


def _crease_normals(points: np.ndarray, faces: np.ndarray, crease_deg: float = _CREASE_ANGLE) -> np.ndarray:
    """A unit normal (3 M, 3) for each corner of the triangles ``faces`` (M, 3)
    of ``points``: the area-weighted mean of the normals of the triangles around
    the corner's vertex that differ from its own triangle's by less than
    ``crease_deg`` (smooth surfaces stay smooth, sharp edges stay sharp)."""
    cross = np.cross(points[faces[:, 1]] - points[faces[:, 0]], points[faces[:, 2]] - points[faces[:, 0]])
    unit = cross / np.linalg.norm(cross, axis=1, keepdims=True)
    corner_vertex = faces.reshape(-1)
    corner_face = np.repeat(np.arange(len(faces)), 3)
    # corners grouped by vertex; every corner is paired with each corner of its group
    order = np.argsort(corner_vertex, kind="stable")
    counts = np.bincount(corner_vertex, minlength=len(points))
    starts = np.cumsum(counts) - counts
    group = counts[corner_vertex[order]]  # partners of each sorted corner
    pair_end = np.cumsum(group)  # the pairs of sorted corner s are pair_end[s] - group[s] .. pair_end[s]
    pair_start = pair_end - group
    total = np.zeros((len(order), 3))
    cos_crease = math.cos(math.radians(crease_deg))
    chunk = 4_000_000  # pairs per step: bounded memory even around high-degree vertices
    first = 0
    while first < len(order):
        last = max(first + 1, int(np.searchsorted(pair_end, pair_start[first] + chunk, side="right")))
        mine = np.repeat(np.arange(first, last), group[first:last])  # the sorted corner of each pair
        rank = np.arange(len(mine)) - np.repeat(pair_start[first:last] - pair_start[first], group[first:last])
        partner = starts[corner_vertex[order[mine]]] + rank
        f_mine, f_partner = corner_face[order[mine]], corner_face[order[partner]]
        near = np.einsum("ij,ij->i", unit[f_mine], unit[f_partner]) >= cos_crease
        for k in range(3):
            total[:, k] += np.bincount(mine[near], weights=cross[f_partner[near], k], minlength=len(order))
        first = last
    normals = np.empty_like(total)
    normals[order] = total / np.linalg.norm(total, axis=1, keepdims=True)
    return normals


def _packed(columns: np.ndarray, bits: int) -> np.ndarray:
    """The rows of non-negative integers below ``2**bits`` as one int64 each."""
    out = np.zeros(len(columns), dtype=np.int64)
    for column in np.asarray(columns, dtype=np.int64).T:
        out = out << bits | column
    return out


def _pack_mesh(vertices: np.ndarray, faces: np.ndarray, face_rgb: np.ndarray | None = None) -> list[_Part]:
    """A triangle mesh as compact meshcat geometries: one part per colour of
    ``face_rgb`` (M, 3) in [0, 1] (the part's ``rgb``), or one part in the
    material's colour without it; [] when no triangle has an area.

    Positions are quantized to int16 over the mesh's bounding cube (steps of
    1/65534 of its size) and normals to int8, both as three.js normalized
    attributes; vertices are shared between triangles except across sharp edges
    (:func:`_crease_normals`); indices are uint16 when they fit. A part's
    ``intrinsic`` maps the quantized coordinates back to the mesh's; its
    ``outline`` holds its vertices extreme along the axes and the diagonals.
    """
    v = np.asarray(vertices, dtype=float).reshape(-1, 3)
    f = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    rgb = np.zeros((len(f), 3)) if face_rgb is None else np.round(np.clip(face_rgb, 0.0, 1.0) * 255.0)
    finite = np.all(np.isfinite(v[f]), axis=(1, 2)) if f.size else np.zeros(0, dtype=bool)
    f, rgb = f[finite], rgb[finite]
    if not f.size:
        return []
    lo, hi = v[f].reshape(-1, 3).min(axis=0), v[f].reshape(-1, 3).max(axis=0)
    center, half = (lo + hi) / 2.0, max(float(np.max(hi - lo)) / 2.0, 1e-12)
    q = np.round(np.clip((v - center) / half, -1.0, 1.0) * _QUANT).astype(np.int64)  # (unused vertices clipped)
    # vertices on the same grid point become one; triangles that collapse go
    _, first, inverse = np.unique(_packed(q + _QUANT, 16), return_index=True, return_inverse=True)
    q, f = q[first].astype(np.int16), inverse.reshape(-1)[f]
    points = q.astype(float)
    area = np.linalg.norm(np.cross(points[f[:, 1]] - points[f[:, 0]], points[f[:, 2]] - points[f[:, 0]]), axis=1)
    f, rgb = f[area > 0.0], rgb[area > 0.0]
    if not f.size:
        return []
    normals = np.round(_crease_normals(points, f) * 127.0).astype(np.int64).reshape(-1, 3, 3)
    intrinsic = np.diag([half, half, half, 1.0])
    intrinsic[:3, 3] = center
    directions = np.array([d for d in itertools.product((-1, 0, 1), repeat=3) if any(d)], dtype=float)
    _, first_face, colour_of = np.unique(_packed(rgb.astype(np.int64), 8), return_index=True, return_inverse=True)
    parts = []
    for k, colour in enumerate(rgb[first_face]):
        mine = colour_of.reshape(-1) == k
        corners, corner_normals = f[mine].reshape(-1), normals[mine].reshape(-1, 3)
        # one vertex per distinct (position, normal)
        key = corners << 24 | _packed(corner_normals + 128, 8)
        _, first, corner_vertex = np.unique(key, return_index=True, return_inverse=True)
        index = corner_vertex.reshape(-1, 3).astype(np.uint16 if len(first) <= 65536 else np.uint32)
        data = {
            "attributes": {
                "position": _typed_array(q[corners[first]], normalized=True),
                "normal": _typed_array(corner_normals[first].astype(np.int8), normalized=True),
            },
            "index": _typed_array(index),
        }
        used = points[corners[first]]
        outline = q[corners[first]][np.unique(np.argmax(used @ directions.T, axis=0))] / _QUANT
        parts.append(
            _Part(
                f"_{k}" if k else "",
                _buffer_geometry_class()(data),
                intrinsic,
                outline,
                None if face_rgb is None else tuple(float(c) / 255.0 for c in colour),
            )
        )
    return parts


def _read_collada(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The triangles of a COLLADA (.dae) file: ``(vertices, faces, face_rgb)``,
    ``face_rgb`` the diffuse colour of each triangle's material (NaN where it
    has none), or None when the file cannot be read this way.

    Read here rather than through Coal, whose loader mixes up the triangles of
    some files (e.g. the UR5's, whose meshes have several materials). As Coal
    and meshcat's own loader do, ``<unit>`` and ``<up_axis>`` are ignored; the
    node transforms (matrix, translate, rotate, scale) are applied.
    """
    try:
        return _collada_triangles(ET.parse(path).getroot())
    except (OSError, ET.ParseError, ValueError):  # unreadable, not XML, or numbers that are not
        return None


def _collada_triangles(root: ET.Element) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    by_id = {e.get("id"): e for e in root.iter() if e.get("id")}

    def ref(element: ET.Element | None, attribute: str) -> ET.Element | None:
        return None if element is None else by_id.get((element.get(attribute) or "").lstrip("#"))

    def numbers(element: ET.Element | None, dtype: type = float) -> np.ndarray:
        return np.array((element.text or "").split() if element is not None else [], dtype=dtype)

    def colour(material: ET.Element | None) -> np.ndarray:
        effect = ref(None if material is None else material.find(f"{ns}instance_effect"), "url")
        rgba = numbers(None if effect is None else effect.find(f".//{ns}diffuse/{ns}color"))
        return rgba[:3] if rgba.size >= 3 else np.full(3, np.nan)

    def transform(node: ET.Element) -> np.ndarray:
        m = np.eye(4)
        for e in node:
            t = e.tag[len(ns) :]
            if t not in ("matrix", "translate", "rotate", "scale"):
                continue
            x, step = numbers(e), np.eye(4)
            if t == "matrix" and x.size == 16:  # written row by row
                step = x.reshape(4, 4)
            elif t == "translate" and x.size == 3:
                step[:3, 3] = x
            elif t == "rotate" and x.size == 4 and np.linalg.norm(x[:3]) > 0:
                step[:3, :3] = pin.AngleAxis(math.radians(x[3]), x[:3] / np.linalg.norm(x[:3])).matrix()
            elif t == "scale" and x.size == 3:
                step = np.diag([*x, 1.0])
            m = m @ step
        return m

    vertices: list[np.ndarray] = []
    faces: list[np.ndarray] = []
    colours: list[np.ndarray] = []
    count = 0

    def add_geometry(geometry: ET.Element | None, pose: np.ndarray, materials: dict[str | None, np.ndarray]) -> None:
        nonlocal count
        mesh = None if geometry is None else geometry.find(f"{ns}mesh")
        source = ref(None if mesh is None else mesh.find(f"{ns}vertices/{ns}input[@semantic='POSITION']"), "source")
        positions = numbers(None if source is None else source.find(f"{ns}float_array"))
        if mesh is None or positions.size < 3:
            return
        positions = positions[: positions.size // 3 * 3].reshape(-1, 3) @ pose[:3, :3].T + pose[:3, 3]
        for prim in mesh:
            kind = prim.tag[len(ns) :]
            if kind not in ("triangles", "polylist", "polygons"):
                continue  # lines, strips and fans are not drawn
            inputs = prim.findall(f"{ns}input")
            stride = max([int(i.get("offset", 0)) for i in inputs] or [0]) + 1
            at = [int(i.get("offset", 0)) for i in inputs if i.get("semantic") == "VERTEX"]
            lists = [numbers(p, int) for p in prim.findall(f"{ns}p")]
            if not at or not lists:
                continue
            corners = [x[: x.size // stride * stride].reshape(-1, stride)[:, at[0]] for x in lists]
            if kind == "triangles":
                sides = np.full(sum(c.size for c in corners) // 3, 3)
            elif kind == "polylist":
                sides = numbers(prim.find(f"{ns}vcount"), int)
            else:
                sides = np.array([c.size for c in corners])
            flat = np.concatenate(corners)
            if sides.sum() != flat.size or np.any(sides < 3) or np.any(flat >= len(positions)) or np.any(flat < 0):
                continue  # malformed: skip the primitive
            # each polygon as a fan of triangles around its first corner
            start = np.repeat(np.cumsum(sides) - sides, sides - 2)
            k = np.arange(start.size) - np.repeat(np.cumsum(sides - 2) - (sides - 2), sides - 2) + 1
            triangles = flat[np.column_stack([start, start + k, start + k + 1])]
            faces.append(triangles + count)
            symbol = prim.get("material")  # bound to a material by the instance, else its id
            rgb = materials[symbol] if symbol in materials else colour(by_id.get(symbol or ""))
            colours.append(np.tile(rgb, (len(triangles), 1)))
        vertices.append(positions)
        count += len(positions)

    def visit(node: ET.Element, pose: np.ndarray, depth: int = 0) -> None:
        if depth > 64:  # a cycle of instance_node references
            return
        pose = pose @ transform(node)
        for inst in node.findall(f"{ns}instance_geometry"):
            bound = inst.iterfind(f".//{ns}instance_material")
            add_geometry(ref(inst, "url"), pose, {m.get("symbol"): colour(ref(m, "target")) for m in bound})
        for child in node.findall(f"{ns}node"):
            visit(child, pose, depth + 1)
        for inst in node.findall(f"{ns}instance_node"):
            target = ref(inst, "url")
            if target is not None:
                visit(target, pose, depth + 1)

    scene = ref(root.find(f"{ns}scene/{ns}instance_visual_scene"), "url")
    if scene is None:
        scene = root.find(f"{ns}library_visual_scenes/{ns}visual_scene")
    if scene is not None:
        for node in scene.findall(f"{ns}node"):
            visit(node, np.eye(4))
    if not faces:
        return None
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(colours)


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


def _shapes_of(obj: pin.GeometryObject, meshes: dict[Any, list[_Part]]) -> list[_Part]:
    """The meshcat parts of a Pinocchio geometry object, or [] when its
    geometry type is not supported (a warning is issued). ``meshes`` caches
    the packed mesh of each (mesh file, scale, colouring) already seen.

    A mesh's triangles come from the file for COLLADA (with its materials'
    colours unless the URDF gives the visual a material), else from Coal."""
    mg = _meshcat().geometry

    geom = obj.geometry
    kind = type(geom).__name__
    eye = np.eye(4)
    mesh_path = str(getattr(obj, "meshPath", "") or "")
    if kind == "Box":
        half = np.asarray(geom.halfSide, dtype=float)
        return [_Part("", mg.Box([float(x) for x in 2.0 * half]), eye, _box_corners(-half, half))]
    if kind == "Sphere":
        r = float(geom.radius)
        return [_Part("", mg.Sphere(r), eye, _box_corners([-r] * 3, [r] * 3))]
    if kind == "Ellipsoid":
        radii = np.asarray(geom.radii, dtype=float)
        return [_Part("", mg.Ellipsoid([float(x) for x in radii]), eye, _box_corners(-radii, radii))]
    if kind in ("Cylinder", "Cone", "Capsule"):
        r, h = float(geom.radius), float(geom.halfLength)
        along_y = _box_corners([-r, -h, -r], [r, h, r])  # meshcat's cylinders run along y
        if kind == "Cone":
            return [_Part("", mg.Cylinder(2.0 * h, radiusTop=0.0, radiusBottom=r), _CYLINDER_Y_TO_Z, along_y)]
        parts = [_Part("", mg.Cylinder(2.0 * h, r), _CYLINDER_Y_TO_Z, along_y)]
        if kind == "Capsule":
            top, bottom = np.eye(4), np.eye(4)
            top[2, 3], bottom[2, 3] = h, -h
            ball = _box_corners([-r] * 3, [r] * 3)
            parts += [_Part("_cap0", mg.Sphere(r), top, ball), _Part("_cap1", mg.Sphere(r), bottom, ball)]
        return parts
    scale = np.asarray(obj.meshScale, dtype=float)
    fill = None if obj.overrideMaterial else tuple(float(c) for c in np.asarray(obj.meshColor)[:3])
    key = (mesh_path, tuple(scale), fill) if mesh_path else id(geom)
    if key not in meshes:
        collada = _read_collada(mesh_path) if Path(mesh_path).suffix.lower() == ".dae" else None
        triangles = _mesh_triangles(geom) if collada is None else None
        if collada is not None:
            vertices, faces, rgb = collada
            colours = None
            if fill is not None and not np.all(np.isnan(rgb)):  # materials without a colour: the URDF's
                colours = np.where(np.isnan(rgb), np.asarray(fill), rgb)
            meshes[key] = _pack_mesh(vertices, faces, colours)
        elif triangles is not None:
            # Coal's triangles are already scaled by meshScale: undo it (the placement applies it)
            vertices, faces = triangles
            meshes[key] = _pack_mesh(vertices / np.where(scale == 0.0, 1.0, scale), faces)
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


def _robot_scene(
    result: SimulationResult,
    urdf: str | os.PathLike[str] | None,
    package_dirs: PathsLike,
    built: dict[tuple[str, tuple[str, ...]], _RobotScene],
) -> _RobotScene:
    """The robot of a run; ``built`` caches the scenes of the URDFs already
    loaded, so runs of the same robot share one model and one set of shapes."""
    robot = _robot_meta(result)
    if urdf is not None:
        text, path = _urdf_text(urdf)
        where = str(path) if path else "<string>"
    else:
        text, path, where = robot["urdf"], None, f"run meta of robot {robot.get('name', '?')!r}"
    dirs = _package_dirs(package_dirs, path.parent if path is not None else None)
    scene = built.get((text, tuple(dirs)))
    if scene is None:
        model, name = _build_model(text, where)
        _compare_robot(result, robot, model, name, where)
        scene = _RobotScene(name, model, model.createData(), _visual_shapes(model, text, dirs, name))
        built[text, tuple(dirs)] = scene
    else:
        _compare_robot(result, robot, scene.model, scene.name, where)
    q = np.asarray(result.q)
    if q.ndim != 2 or q.shape[1] != scene.model.nq:
        raise InputError(f"the run's q has shape {q.shape}; robot {scene.name!r} needs (N, {scene.model.nq})")
    return scene


def _visual_shapes(model: pin.Model, text: str, dirs: list[str], name: str) -> dict[int, list[_Shape]]:
    try:
        gmodel = pin.buildGeomFromUrdfString(model, text, pin.GeometryType.VISUAL, package_dirs=dirs)
    except Exception as err:
        raise ModelError(
            f"cannot load the visual geometry of robot {name!r}: {err} "
            f"(searched package_dirs {dirs}; pass package_dirs= the folder that holds the meshes)"
        ) from err
    shapes: dict[int, list[_Shape]] = {}
    used: set[str] = set()
    meshes: dict[Any, list[_Part]] = {}
    for obj in gmodel.geometryObjects:
        scale = np.diag([*np.asarray(obj.meshScale, dtype=float), 1.0])
        r, g, b, a = (float(c) for c in np.asarray(obj.meshColor, dtype=float))
        for part in _shapes_of(obj, meshes):
            base = _sanitize(obj.name + part.suffix)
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


def _material(rgba: Sequence[float], opacity_factor: float = 1.0) -> Any:
    mg = _meshcat().geometry

    r, g, b, a = (float(x) for x in rgba)
    color = (int(round(255 * r)) << 16) + (int(round(255 * g)) << 8) + int(round(255 * b))
    opacity = max(0.0, min(1.0, a * opacity_factor))
    return mg.MeshPhongMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)


# ====================================================================== scene
@dataclass
class _Run:
    label: str
    result: SimulationResult
    robot: _RobotScene
    times: np.ndarray  # frame times relative to the run start [s]
    indices: np.ndarray  # sample index of each frame
    joint_poses: dict[int, np.ndarray] = field(default_factory=dict)  # joint -> (F, 4, 4)


def _unique_labels(results: Sequence[SimulationResult]) -> list[str]:
    labels: list[str] = []
    for i, r in enumerate(results):
        base = _sanitize(r.controller) if r.controller not in ("", "?") else f"run{i + 1}"
        label, k = base, 1
        while label in labels:
            k += 1
            label = f"{base}_{k}"
        labels.append(label)
    return labels


def _fill_nan_rows(points: np.ndarray) -> np.ndarray | None:
    """Rows with NaN replaced by the nearest finite row (None if none is finite)."""
    ok = np.all(np.isfinite(points), axis=1)
    if not np.any(ok):
        return None
    idx = np.where(ok, np.arange(len(points)), -1)
    idx = np.maximum.accumulate(idx)
    first = int(np.argmax(ok))
    idx[idx < 0] = first
    return points[idx]


def _segments(points: np.ndarray, dash: float | None, tolerance: float = 0.0) -> np.ndarray | None:
    """Line-segment vertex pairs, shape (3, 2 M), along the finite stretches of a
    path: every consecutive pair (solid line) of the points that keep it within
    ``tolerance`` [m] (:func:`_simplify`) or, with ``dash`` [m], dashes of that
    length with gaps of the same length. None when nothing is drawable."""
    ok = np.all(np.isfinite(points), axis=1)
    pairs: list[np.ndarray] = []
    start = None
    for i in range(len(points) + 1):
        if i < len(points) and ok[i]:
            if start is None:
                start = i
            continue
        if start is not None and i - start >= 2:
            pairs.extend(_stretch_segments(points[start:i], dash, tolerance))
        start = None
    if not pairs:
        return None
    return np.concatenate(pairs, axis=0).T.astype(np.float32)


def _stretch_segments(p: np.ndarray, dash: float | None, tolerance: float = 0.0) -> list[np.ndarray]:
    step = np.linalg.norm(np.diff(p, axis=0), axis=1)
    keep = np.concatenate([[True], step > 1e-9])
    p = p[keep]
    if len(p) < 2:
        return []
    if dash is None:
        p = _simplify(p, tolerance)
        return [np.repeat(p, 2, axis=0)[1:-1]]
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    n = int(s[-1] // dash)
    if n < 1:
        return [p[[0, -1]]]
    knots = np.arange(0, 2 * (n // 2) + 2) * dash
    knots = knots[knots <= s[-1]]
    pts = np.column_stack([np.interp(knots, s, p[:, k]) for k in range(3)])
    m = (len(pts) // 2) * 2
    return [pts[:m]] if m else []


def _simplify(p: np.ndarray, tolerance: float) -> np.ndarray:
    """The points of the polyline ``p`` (N, 3) that keep it within ``tolerance``
    of the original (Ramer-Douglas-Peucker): always the ends, then, between two
    kept points, the one farthest from their chord while it is farther than
    ``tolerance``."""
    keep = np.zeros(len(p), dtype=bool)
    keep[[0, -1]] = True
    spans = [(0, len(p) - 1)]
    while tolerance > 0.0 and spans:
        i, j = spans.pop()
        if j - i < 2:
            continue
        chord, rel = p[j] - p[i], p[i + 1 : j] - p[i]
        along = np.clip(rel @ chord / max(float(chord @ chord), 1e-300), 0.0, 1.0)
        off = np.linalg.norm(rel - along[:, None] * chord, axis=1)
        k = int(np.argmax(off))
        if off[k] > tolerance:
            keep[i + 1 + k] = True
            spans += [(i, i + 1 + k), (i + 1 + k, j)]
    return p[keep] if tolerance > 0.0 else p


class Playback:
    """The meshcat scene of one or several runs: robots, tip paths, load and
    the animation of their motion.

    Args:
        results: a :class:`~dsc_framework.result.SimulationResult`, a run file
            path, or a sequence of them (several runs are drawn on top of each
            other, the second and later robots faded, each under its
            controller's name).
        fps: animation frames per second of motion time.
        urdf: draw this URDF (path or XML text) instead of the one stored in
            the run; :class:`InputError` if its joints or nq differ from the run's.
        package_dirs: folder(s) where ``package://`` and relative mesh paths
            are looked up (the URDF's folder is added when ``urdf`` is a path).

    Raises:
        InputError: missing or corrupt run file, a run without robot
            description, a robot mismatch, non-finite joint positions, bad fps.
        ModelError: the URDF cannot be parsed or its meshes cannot be found.
    """

    def __init__(
        self,
        results: RunLike | Iterable[RunLike],
        *,
        fps: float = DEFAULT_FPS,
        urdf: str | os.PathLike[str] | None = None,
        package_dirs: PathsLike = None,
    ) -> None:
        self.fps = _check_fps(fps)
        runs = _as_results(results)
        self.runs: list[_Run] = []
        built: dict[tuple[str, tuple[str, ...]], _RobotScene] = {}
        for label, result in zip(_unique_labels(runs), runs, strict=True):
            t = np.asarray(result.t, dtype=float)
            if np.asarray(result.q).shape[:1] != t.shape:
                raise InputError(f"run {label!r}: q has {np.asarray(result.q).shape[0]} rows but t has {t.size}")
            robot = _robot_scene(result, urdf, package_dirs, built)
            _load_size(result)  # InputError for a bad load size
            times, indices = frame_samples(t, self.fps)
            run = _Run(label, result, robot, times, indices)
            self._compute_poses(run)
            self.runs.append(run)

    # ------------------------------------------------------------ facts
    @property
    def duration(self) -> float:
        """Longest run's duration [s] (``t[-1] - t[0]``)."""
        return max(float(r.result.t[-1] - r.result.t[0]) for r in self.runs)

    @property
    def frame_count(self) -> int:
        """Frames of the longest run: ``floor(duration * fps) + 1``."""
        return max(int(r.times.size) for r in self.runs)

    @property
    def labels(self) -> list[str]:
        return [r.label for r in self.runs]

    # ------------------------------------------------------------ kinematics
    @staticmethod
    def _compute_poses(run: _Run) -> None:
        model, data = run.robot.model, run.robot.data
        q = np.asarray(run.result.q, dtype=float)[run.indices]
        bad = ~np.all(np.isfinite(q), axis=1)
        if np.any(bad):
            k = int(np.argmax(bad))
            t_bad = float(run.result.t[run.indices[k]])
            raise InputError(f"run {run.label!r}: q is not finite at t = {t_bad:.6g} s; cannot draw the robot")
        moving = [j for j in run.robot.shapes_by_joint if j != 0]
        poses = {j: np.empty((len(q), 4, 4)) for j in moving}
        for k, qk in enumerate(q):
            pin.forwardKinematics(model, data, qk)
            for j in moving:
                poses[j][k] = data.oMi[j].homogeneous
        run.joint_poses = poses

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """The scene's bounding box ``(lo, hi)`` [m] over the whole animation:
        every robot shape at every frame (its outline: box corners, or a mesh's
        extreme vertices), the tool paths and references, and the load box."""
        pts: list[np.ndarray] = []
        for run in self.runs:
            for j, shapes in run.robot.shapes_by_joint.items():
                poses = run.joint_poses[j] if j != 0 else np.eye(4)[None]
                for s in shapes:
                    outline = np.c_[s.outline, np.ones(len(s.outline))] @ (poses @ s.placement).transpose(0, 2, 1)
                    pts.append(outline[..., :3].reshape(-1, 3))
            for arr in (run.result.tip_positions, run.result.tip_references):
                a = np.asarray(arr, dtype=float).reshape(-1, 3)
                pts.append(a[np.all(np.isfinite(a), axis=1)])
            load, size = self._load_series(run), _load_size(run.result)
            if load is not None and size is not None:
                half = np.asarray(size) / 2.0
                pts += [load[0] - half, load[0] + half]
        allp = np.concatenate([p for p in pts if p.size] or [np.zeros((1, 3))], axis=0)
        return allp.min(axis=0), allp.max(axis=0)

    # ------------------------------------------------------------ animation
    def animation(self, speed: float = 1.0, *, root: Sequence[str] = ("meshcat", _SCENE_ROOT)) -> Any:
        """The meshcat ``Animation`` of all runs: frame ``k`` of a run is at
        ``k / fps`` seconds of motion time, played back at ``speed`` times
        real time (the clips' rate is ``fps * speed``). ``root`` is the scene
        path the runs are drawn under (a ``Visualizer``'s ``vis["dsc"]``)."""
        meshcat = _meshcat()
        ma, MPath = meshcat.animation, meshcat.path.Path

        rate = self.fps * _check_speed(speed)
        anim = ma.Animation(default_framerate=rate)
        for run in self.runs:
            frames = list(range(run.times.size))
            run_root = (*root, run.label)
            for j, poses in run.joint_poses.items():
                pos = [[float(x) for x in p[:3, 3]] for p in poses]
                quat = [[float(x) for x in pin.Quaternion(p[:3, :3]).coeffs()] for p in poses]  # x, y, z, w
                anim.clips[MPath((*run_root, "robot", _joint_node(run.robot.model, j)))] = ma.AnimationClip(
                    tracks={
                        "position": ma.AnimationTrack("position", "vector3", frames, pos),
                        "quaternion": ma.AnimationTrack("quaternion", "quaternion", frames, quat),
                    },
                    fps=rate,
                )
            load = self._load_series(run)
            if load is not None:
                positions, held = load
                anim.clips[MPath((*run_root, "load"))] = ma.AnimationClip(
                    tracks={
                        "position": ma.AnimationTrack(
                            "position", "vector3", frames, [[float(x) for x in p] for p in positions]
                        )
                    },
                    fps=rate,
                )
                for node, visible in (("held", held), ("free", ~held)):
                    anim.clips[MPath((*run_root, "load", node))] = ma.AnimationClip(
                        tracks={"visible": ma.AnimationTrack("visible", "boolean", frames, [bool(v) for v in visible])},
                        fps=rate,
                    )
        return anim

    @staticmethod
    def _load_series(run: _Run) -> tuple[np.ndarray, np.ndarray] | None:
        size = _load_size(run.result)
        if size is None:
            return None
        pos = np.asarray(run.result.load_position, dtype=float)
        if pos.ndim != 2 or pos.shape[1] != 3:
            return None
        filled = _fill_nan_rows(pos[run.indices])
        if filled is None:
            return None
        exists = np.all(np.isfinite(pos[run.indices]), axis=1)
        grasp = np.asarray(run.result.grasp_active, dtype=bool).reshape(-1)
        held = grasp[run.indices] & exists if grasp.size == pos.shape[0] else exists
        return filled, held

    # ------------------------------------------------------------ drawing
    def draw(self, vis: Any, *, speed: float = 1.0, loop: bool = False, play: bool = True) -> None:
        """Send the scene and its animation to a meshcat ``Visualizer``."""
        mg, mtf = _meshcat().geometry, _meshcat().transformations

        vis[_SCENE_ROOT].delete()
        lo, hi = self.bounds()
        self._set_camera(vis)
        for i, run in enumerate(self.runs):
            node = vis[_SCENE_ROOT][run.label]
            fade = 1.0 if i == 0 else FADED_OPACITY
            model = run.robot.model
            for j, shapes in run.robot.shapes_by_joint.items():
                jnode = node["robot"][_joint_node(model, j)]
                if j != 0:
                    jnode.set_transform(run.joint_poses[j][0])
                for s in shapes:
                    snode = jnode[s.name]
                    snode.set_object(s.geometry, _material(s.rgba, fade))
                    snode.set_transform(s.placement)
            tips = np.asarray(run.result.tip_positions, dtype=float)
            refs = np.asarray(run.result.tip_references, dtype=float)
            color = _PATH_COLORS[i % len(_PATH_COLORS)]
            dash = max(0.01, 0.015 * float(np.max(hi - lo)))
            path_tolerance = _PATH_TOLERANCE * float(np.max(hi - lo))
            for k, frame in enumerate(_tool_frames(run.result, tips)):
                fnode = node["paths"][_sanitize(frame)]
                actual = _segments(tips[:, k, :], None, path_tolerance) if tips.ndim == 3 else None
                if actual is not None:
                    fnode["actual"].set_object(
                        mg.LineSegments(mg.PointsGeometry(actual), mg.LineBasicMaterial(color=color))
                    )
                ref = _segments(refs[:, k, :], dash) if refs.ndim == 3 and refs.shape[1] > k else None
                if ref is not None:
                    fnode["reference"].set_object(
                        mg.LineSegments(
                            mg.PointsGeometry(ref),
                            mg.LineBasicMaterial(color=_REFERENCE_COLOR, opacity=0.9 * fade, transparent=fade < 1),
                        )
                    )
            load = self._load_series(run)
            size = _load_size(run.result)
            if load is not None and size is not None:
                lnode = node["load"]
                lnode.set_transform(mtf.translation_matrix(load[0][0]))
                box = mg.Box(size)
                lnode["held"]["box"].set_object(box, _material((*_rgb(_LOAD_COLOR), 1.0), fade))
                lnode["free"]["box"].set_object(box, _material((*_rgb(_LOAD_COLOR), _LOAD_GHOST_OPACITY), fade))
                lnode["held"].set_property("visible", bool(load[1][0]))
                lnode["free"].set_property("visible", not bool(load[1][0]))
        repetitions = float("inf") if loop else 1
        vis.set_animation(self.animation(speed, root=vis[_SCENE_ROOT].path.entries), play=play, repetitions=repetitions)

    def camera(self, *, target: Sequence[float] | None = None) -> dict[str, list[float]]:
        """A view that frames the whole scene (:meth:`bounds`, see
        :func:`frame_box`): ``target`` (by default the centre of the bounding
        box) and camera ``position``, in world coordinates [m]. A 3-D scene is
        seen from the front right, above (a 3/4 view, z up); a planar (xy) scene
        from above, tilted towards -y."""
        lo, hi = self.bounds()
        extent = hi - lo
        if extent[2] < 0.25 * max(extent[0], extent[1]):
            direction = np.array([0.0, -0.75, 1.0])
        else:
            direction = np.array([1.0, -1.4, 0.8])
        pad = np.maximum(0.0, 0.1 - extent) / 2.0  # a tiny scene is seen as if it were 10 cm wide
        aim, position = frame_box(lo - pad, hi + pad, direction, target=target)
        return {"target": [float(x) for x in aim], "position": [float(x) for x in position]}

    def _set_camera(self, vis: Any) -> None:
        # meshcat's orbit controls always look at the world origin (moving
        # "/Cameras/default" moves the camera but not the point it looks at),
        # so the live view frames the scene as seen looking at the origin; the
        # HTML page sets its own target and position, in JavaScript (see _page).
        position = self.camera(target=(0.0, 0.0, 0.0))["position"]
        vis["/Cameras/default/rotated/<object>"].set_property("position", _three(position))

    # ------------------------------------------------------------ HTML
    def commands(self, *, speed: float = 1.0, loop: bool = False) -> list[bytes]:
        """The scene as meshcat commands (msgpack bytes), in order."""
        return self._record(speed=speed, loop=loop).commands

    def _record(self, *, speed: float = 1.0, loop: bool = False) -> _RecordingWindow:
        meshcat = _meshcat()

        window = _RecordingWindow()
        self.draw(meshcat.Visualizer(window=window), speed=speed, loop=loop)
        return window

    def html(self, *, loop: bool = False, title: str | None = None) -> str:
        """A self-contained HTML page that plays the runs (see :func:`export_html`)."""
        window = self._record(loop=loop)
        return _page(self, window.commands, window.payloads, title=title)


def frame_box(
    lo: Sequence[float] | np.ndarray,
    hi: Sequence[float] | np.ndarray,
    direction: Sequence[float] | np.ndarray,
    *,
    target: Sequence[float] | np.ndarray | None = None,
    fov: float = _CAMERA_FOV,
    aspect: float = _CAMERA_ASPECT,
    margin: float = 1.05,
) -> tuple[np.ndarray, np.ndarray]:
    """A camera ``(target, position)`` that sees the whole box ``lo .. hi``.

    The camera looks along ``-direction`` (z up), is as close as it can be with
    the box's 8 corners inside a view of vertical field of view ``fov`` [deg]
    and width / height ``aspect``, shrunk by ``margin`` (>= 1) - the picture
    of the box is centred - and looks at the point of its axis level with the
    box centre. With ``target`` given, it looks at that point instead (from
    just far enough to see the box).
    """
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    back = np.asarray(direction, dtype=float)
    back = back / np.linalg.norm(back)
    forward = -back
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right = right / np.linalg.norm(right) if np.linalg.norm(right) > 1e-9 else np.array([1.0, 0.0, 0.0])
    up = np.cross(right, forward)
    corners = _box_corners(lo, hi)
    tan_v = math.tan(math.radians(fov) / 2.0) / margin
    tan_h = tan_v * aspect
    near = 0.05 * max(float(np.max(hi - lo)), 1e-3)  # the closest a corner may come to the camera
    if target is not None:
        aim = np.asarray(target, dtype=float)
        rel = corners - aim
        x, y, depth = rel @ right, rel @ up, rel @ forward  # depth beyond the target
        # a corner is in view when |x| <= (distance + depth) tan_h, and |y| likewise
        need = np.maximum(np.abs(x) / tan_h, np.abs(y) / tan_v) - depth
        return aim, aim + max(float(np.max(need)), float(np.max(near - depth))) * back
    # camera coordinates c = (c_x, c_y, c_z) along (right, up, forward): a
    # corner is in view when |x - c_x| <= tan_h (z - c_z), and likewise for y
    x, y, z = corners @ right, corners @ up, corners @ forward

    def apex(a: np.ndarray, tan: float) -> float:  # the farthest forward c_z that fits one axis
        return float(np.min(a + tan * z) + np.min(tan * z - a)) / (2.0 * tan)

    c_z = min(apex(x, tan_h), apex(y, tan_v), float(np.min(z)) - near)

    def centred(a: np.ndarray, tan: float) -> float:  # the c_x (c_y) that centres the picture, by bisection
        low, high = tan * c_z - float(np.min(tan * z - a)), float(np.min(a + tan * z)) - tan * c_z
        for _ in range(60):
            mid = (low + high) / 2.0
            picture = (a - mid) / (z - c_z)
            low, high = (mid, high) if picture.max() + picture.min() > 0.0 else (low, mid)
        return (low + high) / 2.0

    position = centred(x, tan_h) * right + centred(y, tan_v) * up + c_z * forward
    centre = (lo + hi) / 2.0
    return position + float((centre - position) @ forward) * forward, position


def _three(p: Sequence[float]) -> list[float]:
    """World (z up) coordinates as the viewer's camera coordinates (three.js, y up)."""
    return [float(p[0]), float(p[2]), float(-p[1])]


def _rgb(color: int) -> tuple[float, float, float]:
    return ((color >> 16) & 255) / 255.0, ((color >> 8) & 255) / 255.0, (color & 255) / 255.0


def _joint_node(model: pin.Model, j: int) -> str:
    return _sanitize(model.names[j]) if j else "universe"


def _tool_frames(result: SimulationResult, tips: np.ndarray) -> list[str]:
    frames = result.tool_frames
    n = tips.shape[1] if tips.ndim == 3 else 0
    return [frames[k] if k < len(frames) else f"tool{k}" for k in range(n)]


def _load_size(result: SimulationResult) -> list[float] | None:
    load = result.meta.get("load")
    if not isinstance(load, dict) or load.get("size") is None:
        return None
    try:
        size = [float(x) for x in load["size"]]
    except (TypeError, ValueError) as err:
        raise InputError(f"meta['load']['size'] must be 3 lengths [m], got {load['size']!r}") from err
    if len(size) != 3 or not all(math.isfinite(x) and x > 0 for x in size):
        raise InputError(f"meta['load']['size'] must be 3 positive lengths [m], got {load['size']!r}")
    return size


class _RecordingWindow:
    """Stands in for meshcat's ``ViewerWindow``: keeps the packed commands
    (the bytes a meshcat server would store) instead of sending them."""

    def __init__(self) -> None:
        self.commands: list[bytes] = []
        self.payloads: list[list[bytes]] = []  # the large binary leaves of each command, in packing order

    def send(self, command: Any) -> None:
        import umsgpack

        data = command.lower()
        self.commands.append(umsgpack.packb(data))
        self.payloads.append(_large_payloads(data))


#: Binary payloads (typed arrays, file bytes) of at least this many bytes that
#: occur in several commands - the meshes of several runs of one robot, or of
#: the two arms of a composed one - are stored once in the page.
_SHARED_MIN = 1024


def _large_payloads(obj: Any) -> list[bytes]:
    import umsgpack

    if isinstance(obj, dict):
        return [p for value in obj.values() for p in _large_payloads(value)]
    if isinstance(obj, (list, tuple)):
        return [p for value in obj for p in _large_payloads(value)]
    if isinstance(obj, umsgpack.Ext):
        obj = obj.data
    return [bytes(obj)] if isinstance(obj, (bytes, bytearray)) and len(obj) >= _SHARED_MIN else []


def _share_payloads(commands: list[bytes], payloads: list[list[bytes]]) -> tuple[list[bytes], list[list[bytes | int]]]:
    """``(shared, parts)``: every payload that occurs more than once goes once
    into ``shared``, and each command becomes a list of byte strings and
    indices into ``shared`` that concatenate back to exactly its bytes."""
    count = Counter(p for found in payloads for p in found)
    index: dict[bytes, int] = {}
    out: list[list[bytes | int]] = []
    for command, found in zip(commands, payloads, strict=True):
        parts: list[bytes | int] = []
        start = 0
        for p in found:
            at = command.find(p, start) if count[p] > 1 else -1
            if at >= 0:  # the bytes there are p's, wherever p's leaf was packed
                parts += [command[start:at], index.setdefault(p, len(index))]
                start = at + len(p)
        parts.append(command[start:])
        out.append(parts)
    return list(index), out


def _viewer_js() -> str:
    meshcat = _meshcat()

    path = Path(meshcat.__file__).parent / "viewer" / "dist" / "main.min.js"
    try:
        js = path.read_text(encoding="utf-8")
    except OSError as err:  # pragma: no cover - broken meshcat installation
        raise ViewerError(f"meshcat's viewer script is missing: {path} ({err})") from err
    return js.replace("</script", "<\\/script")


_PAGE = """<!DOCTYPE html>
<html>
<head>
<meta charset="utf-8">
<meta name="generator" content="dsc_framework.visualization">
<title>{title}</title>
<style>
body {{ margin: 0; overflow: hidden; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#dsc-info {{ position: absolute; left: 8px; top: 6px; font: 13px sans-serif; color: #fff;
  text-shadow: 0 0 3px #000; pointer-events: none; }}
</style>
</head>
<body>
<div id="meshcat-pane"></div>
<div id="dsc-info">{info}</div>
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  // meshcat commands (msgpack, base64): each is a list of pieces, strings of
  // its own bytes and numbers that stand for a piece of "shared" (the meshes
  // several robots have in common, stored once)
  var shared = [
{shared}
  ];
  var commands = [
{commands}
  ];
  function bytes(b64) {{
    var s = atob(b64), a = new Uint8Array(s.length);
    for (var i = 0; i < s.length; i++) a[i] = s.charCodeAt(i);
    return a;
  }}
  shared = shared.map(bytes);
  function command(pieces) {{
    var chunks = pieces.map(function (p) {{ return typeof p === "number" ? shared[p] : bytes(p); }});
    if (chunks.length === 1) return chunks[0];
    var size = 0, at = 0;
    chunks.forEach(function (c) {{ size += c.length; }});
    var out = new Uint8Array(size);
    chunks.forEach(function (c) {{ out.set(c, at); at += c.length; }});
    return out;
  }}
  for (var i = 0; i < commands.length; i++) viewer.handle_command_bytearray(command(commands[i]));
  var facts = {facts};
  var cam = facts.camera;
  viewer.camera.position.set(cam.position[0], cam.position[1], cam.position[2]);
  viewer.controls.target.set(cam.target[0], cam.target[1], cam.target[2]);
  viewer.controls.update();
  viewer.set_dirty();
  function seek(t) {{ viewer.animator.pause(); viewer.animator.seek(t); }}
  window.dscPlayback = {{ facts: facts, seek: seek, play: function () {{ viewer.animator.play(); }} }};
  var m = /(?:^#|&)t=([0-9.eE+-]+)/.exec(window.location.hash);
  if (m) seek(parseFloat(m[1]));
}})();
</script>
</body>
</html>
"""


def _page(playback: Playback, commands: list[bytes], payloads: list[list[bytes]], *, title: str | None) -> str:
    names = ", ".join(playback.labels)
    robot = playback.runs[0].robot.name
    title = title or f"{names} - {robot} playback"
    legend = " ".join(
        f'<span style="color:#{_PATH_COLORS[i % len(_PATH_COLORS)]:06x}">&#9632;</span> {html_lib.escape(label)}'
        + (" (faded)" if i else "")
        for i, label in enumerate(playback.labels)
    )
    info = (
        f"{legend} &middot; {html_lib.escape(robot)} &middot; {playback.duration:.3g} s &middot; "
        f'tool paths: actual solid, <span style="color:#{_REFERENCE_COLOR:06x}">reference dashed</span>'
    )
    facts = {
        "runs": playback.labels,
        "duration": playback.duration,
        "fps": playback.fps,
        "frames": playback.frame_count,
        "camera": {k: _three(v) for k, v in playback.camera().items()},  # three.js axes (y up)
    }
    shared, pieces = _share_payloads(commands, payloads)

    def b64(data: bytes) -> str:
        return f'"{base64.b64encode(data).decode("ascii")}"'

    return _PAGE.format(
        title=html_lib.escape(title),
        info=info,
        viewer_js=_viewer_js(),
        shared=",\n".join(f"    {b64(p)}" for p in shared),
        commands=",\n".join(f"    [{', '.join(str(p) if isinstance(p, int) else b64(p) for p in c)}]" for c in pieces),
        facts=json.dumps(facts),
    )


# ====================================================================== export
def export_html(
    result: RunLike | Iterable[RunLike],
    path: str | os.PathLike[str],
    *,
    fps: float = DEFAULT_FPS,
    package_dirs: PathsLike = None,
    urdf: str | os.PathLike[str] | None = None,
    loop: bool = False,
    title: str | None = None,
) -> Path:
    """Write a self-contained HTML playback of a run (or several) to ``path``.

    The file inlines meshcat's viewer and the scene; it opens offline from
    disk (no server) and plays the motion at its true time scale, ``fps``
    frames per second of motion time (``loop`` repeats it). ``page.html#t=T``
    opens it paused at ``T`` seconds. Written atomically (temporary file in
    the same folder, then ``os.replace``).

    Args:
        result: a result, a run file path, or a sequence of them.
        path: the HTML file to write (folders are created).
        fps, package_dirs, urdf: see :class:`Playback`.

    Returns:
        The path written.

    Raises:
        InputError, ModelError: see :class:`Playback`.
    """
    text = Playback(result, fps=fps, urdf=urdf, package_dirs=package_dirs).html(loop=loop, title=title)
    return atomic_write_text(path, text)


# ====================================================================== live viewer
def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


#: Runs meshcat's server in the child. On Linux it first asks the kernel to
#: SIGTERM it when its parent dies (PR_SET_PDEATHSIG, set after exec so no
#: preexec_fn is needed), and quits if the parent is already gone.
_SERVER_BOOT = """
import os, sys
parent = int(sys.argv[1])
if sys.platform.startswith("linux"):
    try:
        import ctypes, signal
        ctypes.CDLL(None).prctl(1, int(signal.SIGTERM))
    except Exception:
        pass
if os.getppid() != parent:
    sys.exit(0)
sys.argv = ["meshcat-server", "--zmq-url", sys.argv[2]]
import runpy
runpy.run_module("meshcat.servers.zmqserver", run_name="__main__")
"""


def _stop_process(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
    for stream in (proc.stdout, proc.stderr):
        if stream is not None:
            with contextlib.suppress(Exception):
                stream.close()


def _start_server(timeout: float) -> tuple[subprocess.Popen[bytes], str, str]:
    """Start ``meshcat.servers.zmqserver`` on 127.0.0.1: (process, zmq_url, web_url)."""
    zmq_url = f"tcp://127.0.0.1:{_free_port()}"
    args = [sys.executable, "-u", "-c", _SERVER_BOOT, str(os.getpid()), zmq_url]
    proc = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    lines: list[str] = []
    done = threading.Event()

    def reader() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:  # keeps draining after start-up so the pipe never fills
            if not done.is_set():
                lines.append(raw.decode("utf-8", "replace").strip())
                if any(x.startswith("web_url=") for x in lines):
                    done.set()
        done.set()

    threading.Thread(target=reader, name="meshcat-server-stdout", daemon=True).start()
    try:
        if not done.wait(timeout) or proc.poll() is not None:
            raise ViewerError(
                f"the meshcat server did not start within {timeout:g} s (exit code {proc.poll()}; output {lines!r})"
            )
        urls = dict(x.split("=", 1) for x in lines if "=" in x)
        if "zmq_url" not in urls or "web_url" not in urls:
            raise ViewerError(f"unexpected meshcat server output {lines!r}")
    except BaseException:
        _stop_process(proc)
        raise
    return proc, urls["zmq_url"], urls["web_url"]


class _ZmqWindow:
    """A meshcat window over ZeroMQ with timeouts (meshcat's own blocks forever
    when the server is gone) and no printing."""

    def __init__(self, zmq_url: str, timeout: float) -> None:
        import zmq

        self._zmq = zmq
        self._context: Any = zmq.Context.instance()
        self.zmq_url = zmq_url
        self._timeout_ms = int(timeout * 1000)
        self._socket = self._connect()

    def _connect(self) -> Any:
        s = self._context.socket(self._zmq.REQ)
        s.setsockopt(self._zmq.LINGER, 0)
        s.setsockopt(self._zmq.RCVTIMEO, self._timeout_ms)
        s.setsockopt(self._zmq.SNDTIMEO, self._timeout_ms)
        s.connect(self.zmq_url)
        return s

    def request(self, frames: list[bytes]) -> bytes:
        if self._socket is None:
            raise ViewerError("the viewer connection is closed")
        try:
            self._socket.send_multipart(frames)
            return bytes(self._socket.recv())
        except self._zmq.ZMQError as err:  # zmq.Again on timeout
            self._socket.close()
            self._socket = self._connect()
            raise ViewerError(f"no answer from the meshcat server at {self.zmq_url} ({err})") from err

    def send(self, command: Any) -> None:
        import umsgpack

        data = command.lower()
        reply = self.request([data["type"].encode(), data["path"].encode(), umsgpack.packb(data)])
        if reply != b"ok":
            raise ViewerError(f"the meshcat server refused {data['type']}: {reply[:200]!r}")

    def web_url(self) -> str:
        url = self.request([b"url"]).decode("utf-8")
        # as meshcat's own window does: reconnect after asking for the URL
        self._socket.close()
        self._socket = self._connect()
        return url

    def close(self) -> None:
        if self._socket is not None:
            self._socket.close()
            self._socket = None


class LivePlayer:
    """A live meshcat viewer on localhost for one or several runs.

    With ``zmq_url=None`` it starts its own meshcat server (a subprocess,
    stopped by :meth:`close`, at interpreter exit, and - on Linux - when this
    process dies); otherwise it connects to the running server at ``zmq_url``
    (e.g. ``"tcp://127.0.0.1:6000"``) and leaves it running. Nothing is
    printed; the browser address is :attr:`url`.

    Example::

        with LivePlayer() as player:
            player.show(["results/dsc.npz", "results/smc.npz"])
            print(player.url)
            player.play(loop=True, speed=0.5)
            player.wait()              # serve until Ctrl-C
    """

    def __init__(self, zmq_url: str | None = None, *, open_browser: bool = False, timeout: float = 20.0) -> None:
        meshcat = _meshcat()

        self._proc: subprocess.Popen[bytes] | None = None
        self._window: _ZmqWindow | None = None
        self._finalizer: weakref.finalize | None = None
        self._playback: Playback | None = None
        if zmq_url is None:
            self._proc, zmq_url, web_url = _start_server(timeout)
            self._finalizer = weakref.finalize(self, _stop_process, self._proc)
        try:
            self._window = _ZmqWindow(zmq_url, timeout)
            self.url: str = web_url if self._proc is not None else self._window.web_url()
            self.zmq_url: str = zmq_url
            self.vis = meshcat.Visualizer(window=self._window)
        except BaseException:
            self.close()
            raise
        if open_browser:
            import webbrowser

            webbrowser.open(self.url, new=2)

    @property
    def server_process(self) -> subprocess.Popen[bytes] | None:
        """The server subprocess this player started (None when connected to another)."""
        return self._proc

    @property
    def closed(self) -> bool:
        return self._window is None

    def show(
        self,
        results: RunLike | Iterable[RunLike],
        *,
        fps: float = DEFAULT_FPS,
        urdf: str | os.PathLike[str] | None = None,
        package_dirs: PathsLike = None,
    ) -> Playback:
        """Draw the runs (replacing what was shown), at their first frame."""
        self._check_open()
        playback = Playback(results, fps=fps, urdf=urdf, package_dirs=package_dirs)
        playback.draw(self.vis, play=False)
        self._playback = playback
        return playback

    def play(self, loop: bool = False, speed: float = 1.0) -> float:
        """Play the shown runs from the start in every connected browser (and
        in browsers that connect later) at ``speed`` times real time; returns
        at once with the playing time [s] (``inf`` with ``loop``)."""
        self._check_open()
        if self._playback is None:
            raise InputError("nothing to play: call show(results) first")
        speed = _check_speed(speed)
        repetitions = float("inf") if loop else 1
        animation = self._playback.animation(speed, root=self.vis[_SCENE_ROOT].path.entries)
        self.vis.set_animation(animation, play=True, repetitions=repetitions)
        return float("inf") if loop else self._playback.duration / speed

    def wait(self, timeout: float | None = None) -> None:
        """Keep serving until Ctrl-C (or ``timeout`` seconds): a browser that
        connects meanwhile plays the runs from the start. Returns on Ctrl-C."""
        end = math.inf if timeout is None else time.monotonic() + max(0.0, float(timeout))
        with contextlib.suppress(KeyboardInterrupt):
            while time.monotonic() < end and self._proc_alive():
                time.sleep(min(0.2, max(0.0, end - time.monotonic())))

    def _proc_alive(self) -> bool:
        return self._window is not None and (self._proc is None or self._proc.poll() is None)

    def close(self) -> None:
        """Disconnect and stop the server this player started (idempotent)."""
        if self._window is not None:
            self._window.close()
            self._window = None
        if self._finalizer is not None:
            self._finalizer()  # stops the server once
            self._finalizer = None
        _LIVE.discard(self)

    def _check_open(self) -> None:
        if self._window is None:
            raise ViewerError("the live player is closed")

    def __enter__(self) -> LivePlayer:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self.closed else self.url
        return f"LivePlayer({state})"


_LIVE: set[LivePlayer] = set()


def play(
    results: RunLike | Iterable[RunLike],
    *,
    zmq_url: str | None = None,
    loop: bool = False,
    speed: float = 1.0,
    open_browser: bool = False,
    fps: float = DEFAULT_FPS,
    urdf: str | os.PathLike[str] | None = None,
    package_dirs: PathsLike = None,
) -> str:
    """Show and play runs (results or run files) in a live meshcat viewer and
    return its web URL at once (nothing is printed).

    The viewer keeps serving after the call - until :func:`stop_all` or the
    interpreter exits - so a browser opened later still plays the runs from
    the start. For a blocking CLI use :class:`LivePlayer` and its ``wait``.
    """
    player = LivePlayer(zmq_url)
    try:
        player.show(results, fps=fps, urdf=urdf, package_dirs=package_dirs)
        player.play(loop=loop, speed=speed)
    except BaseException:
        player.close()
        raise
    _LIVE.add(player)
    if open_browser:
        import webbrowser

        webbrowser.open(player.url, new=2)
    return player.url


def stop_all() -> None:
    """Close every viewer :func:`play` left running (and their servers)."""
    for player in list(_LIVE):
        player.close()
