"""Camera framing: a view that sees a whole box, and three.js camera coordinates."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from .geometry import box_corners

_CAMERA_FOV = 75.0  # meshcat's default camera: vertical field of view [deg]
_CAMERA_ASPECT = 4.0 / 3.0  # the views are framed for windows at least this wide (width / height)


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
    corners = box_corners(lo, hi)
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


def to_three(p: Sequence[float]) -> list[float]:
    """World (z up) coordinates as the viewer's camera coordinates (three.js, y up)."""
    return [float(p[0]), float(p[2]), float(-p[1])]
