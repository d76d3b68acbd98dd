"""Compact mesh encoding: triangle meshes as quantized three.js buffers."""

from __future__ import annotations

import functools
import itertools
import math
from typing import Any, NamedTuple

import numpy as np

from .backend import load_meshcat


class Part(NamedTuple):
    """A meshcat geometry for (part of) a Pinocchio geometry object."""

    suffix: str  # added to the object's name
    geometry: Any
    intrinsic: np.ndarray  # 4x4, from the geometry's coordinates to the object's
    outline: np.ndarray  # see _Shape
    rgb: tuple[float, ...] | None = None  # its own colour (a mesh file's material), else the URDF's


#: Vertex normals are averaged over the faces around a vertex that meet it at
#: less than this angle [deg]; sharper edges keep one normal per side.
_CREASE_ANGLE = 35.0
_QUANT = 32767  # mesh positions are sent as int16 in [-_QUANT, _QUANT] (three.js "normalized" attributes)


@functools.cache
def _buffer_geometry_class() -> type:
    """A meshcat geometry that lowers to a prepared three.js ``BufferGeometry``
    (meshcat's own ``TriangularMeshGeometry`` only sends float32 positions and
    uint32 indices, without normals)."""
    mg = load_meshcat().geometry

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


def pack_mesh(vertices: np.ndarray, faces: np.ndarray, face_rgb: np.ndarray | None = None) -> list[Part]:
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
            Part(
                f"_{k}" if k else "",
                _buffer_geometry_class()(data),
                intrinsic,
                outline,
                None if face_rgb is None else tuple(float(c) / 255.0 for c in colour),
            )
        )
    return parts
