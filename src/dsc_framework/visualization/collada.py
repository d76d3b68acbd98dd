"""A reader of COLLADA (.dae) mesh files: their triangles and materials' colours."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ..errors import InputError

#: Most node instances of one COLLADA scene (our choice: a robot link's mesh
#: has a handful; nested ``<instance_node>`` elements multiply, 2^depth).
MAX_INSTANCES = 10_000
#: Most vertices of one COLLADA scene, all instances counted (our choice:
#: the shipped robots' largest mesh has about 30000).
MAX_VERTICES = 5_000_000
#: Deepest node nesting followed (a cycle of references stops here).
MAX_DEPTH = 64


def read_collada(path: str) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The triangles of a COLLADA (.dae) file: ``(vertices, faces, face_rgb)``,
    ``face_rgb`` the diffuse colour of each triangle's material (NaN where it
    has none), or None when the file cannot be read this way.

    Read here rather than through Coal, whose loader mixes up the triangles of
    some files (e.g. the UR5's, whose meshes have several materials). As Coal
    and meshcat's own loader do, ``<unit>`` and ``<up_axis>`` are ignored; the
    node transforms (matrix, translate, rotate, scale) are applied.
    """
    try:
        return _collada_triangles(ET.parse(path).getroot(), path)
    except InputError:  # too large to draw: refused, not read another way
        raise
    except (OSError, ET.ParseError, ValueError, RecursionError):  # unreadable, not XML, or numbers that are not
        return None


def check_collada(path: str) -> None:
    """:class:`InputError` if the COLLADA file's scene instances more than
    :data:`MAX_INSTANCES` nodes, counted from its XML without building them
    (Pinocchio's mesh loader, like a naive reader, would build each one: a
    few kB of nested ``<instance_node>`` elements can hold 2^40). A file that
    cannot be read is left to the loaders."""
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError, RecursionError):
        return
    ns = root.tag[: root.tag.index("}") + 1] if root.tag.startswith("{") else ""
    by_id = {e.get("id"): e for e in root.iter() if e.get("id")}
    for scene in root.iter(f"{ns}visual_scene"):
        instances = _instances(scene, ns, by_id)
        if instances > MAX_INSTANCES:
            raise _too_large(path, "node instances", instances, MAX_INSTANCES)


def _too_large(path: str, what: str, count: int, limit: int) -> InputError:
    return InputError(
        f"mesh {path!r}: its scene has {count:.3g} {what}, above the {limit} a playback draws "
        "(nested <instance_node> elements multiply); simplify the mesh",
        key="mesh",
        value=path,
        valid=f"at most {limit} {what}",
    )


def _instances(scene: ET.Element, ns: str, by_id: dict[str | None, ET.Element]) -> int:
    """How many nodes visiting ``scene`` instances (each ``<node>`` and each
    ``<instance_node>`` target, recursively), counted without visiting them."""
    memo: dict[int, int] = {}

    def count(node: ET.Element, depth: int) -> int:
        if depth > MAX_DEPTH:
            return 0
        key = id(node)
        if key in memo:
            return memo[key]
        memo[key] = 0  # a cycle counts nothing more (the visit stops at MAX_DEPTH)
        total = 1 + sum(count(child, depth + 1) for child in node.findall(f"{ns}node"))
        for inst in node.findall(f"{ns}instance_node"):
            target = by_id.get((inst.get("url") or "").lstrip("#"))
            if target is not None:
                total += count(target, depth + 1)
        memo[key] = total
        return total

    return sum(count(node, 0) for node in scene.findall(f"{ns}node"))


def _collada_triangles(root: ET.Element, path: str = "<mesh>") -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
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
        if count + positions.size // 3 > MAX_VERTICES:
            raise _too_large(path, "vertices", count + positions.size // 3, MAX_VERTICES)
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
        if depth > MAX_DEPTH:  # a cycle of instance_node references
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
        instances = _instances(scene, ns, by_id)
        if instances > MAX_INSTANCES:
            raise _too_large(path, "node instances", instances, MAX_INSTANCES)
        for node in scene.findall(f"{ns}node"):
            visit(node, np.eye(4))
    if not faces:
        return None
    return np.concatenate(vertices), np.concatenate(faces), np.concatenate(colours)
