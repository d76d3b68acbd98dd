"""Colours and opacities of the drawn scene, and its materials."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .backend import load_meshcat

#: Opacity of the robots of the second and later runs in a comparison.
FADED_OPACITY = 0.35

REFERENCE_COLOR = 0x7CFC00  # dashed reference paths (lawn green)
PATH_COLORS = (0xD62728, 0x9467BD, 0x8C564B, 0xE377C2, 0x17BECF, 0x7F7F7F)  # actual paths, per run
LOAD_COLOR = 0xE8B02E
LOAD_GHOST_OPACITY = 0.2


def hex_rgb(color: int) -> tuple[float, float, float]:
    return ((color >> 16) & 255) / 255.0, ((color >> 8) & 255) / 255.0, (color & 255) / 255.0


def make_material(rgba: Sequence[float], opacity_factor: float = 1.0) -> Any:
    mg = load_meshcat().geometry

    r, g, b, a = (float(x) for x in rgba)
    color = (int(round(255 * r)) << 16) + (int(round(255 * g)) << 8) + int(round(255 * b))
    opacity = max(0.0, min(1.0, a * opacity_factor))
    return mg.MeshPhongMaterial(color=color, opacity=opacity, transparent=opacity < 1.0)
