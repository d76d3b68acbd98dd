"""Colours and opacities of the drawn scene, and its materials."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from .backend import load_meshcat

#: The robots of the second and later runs in a comparison are ghosts: drawn
#: whole in their run's colour (:func:`run_color`) at this opacity, and a
#: little behind what they coincide with (a depth offset, :func:`make_material`),
#: so that the first run's robot keeps its URDF colours and each ghost shows
#: where it departs from it. Runs that nearly coincide (millimetres apart) are
#: told apart with the page legend's checkboxes, which hide and show each run.
#: Our choice.
GHOST_OPACITY = 0.5
#: Opacity of the second and later runs' reference paths and load boxes.
FADED_OPACITY = 0.35

REFERENCE_COLOR = 0x7CFC00  # dashed reference paths (lawn green)
RUN_COLORS = (0xD62728, 0x9467BD, 0xE377C2, 0x17BECF, 0x8C564B, 0x7F7F7F)  # per run: actual paths, ghosts


def run_color(index: int) -> int:
    """The colour of run ``index`` (0-based): its tool paths, its ghost robot
    (``index > 0``) and its swatch in the page's legend."""
    return RUN_COLORS[index % len(RUN_COLORS)]


LOAD_COLOR = 0xE8B02E
LOAD_GHOST_OPACITY = 0.2


def hex_rgb(color: int) -> tuple[float, float, float]:
    return ((color >> 16) & 255) / 255.0, ((color >> 8) & 255) / 255.0, (color & 255) / 255.0


def make_material(rgba: Sequence[float], opacity_factor: float = 1.0, *, behind: bool = False) -> Any:
    """A Phong material of colour ``rgba`` (its alpha times ``opacity_factor``);
    ``behind``: drawn behind surfaces it coincides with (three.js polygon
    offset), for the ghosts of later runs."""
    mg = load_meshcat().geometry

    r, g, b, a = (float(x) for x in rgba)
    color = (int(round(255 * r)) << 16) + (int(round(255 * g)) << 8) + int(round(255 * b))
    opacity = max(0.0, min(1.0, a * opacity_factor))
    offset = {"polygonOffset": True, "polygonOffsetFactor": 2.0, "polygonOffsetUnits": 8.0} if behind else {}
    return mg.MeshPhongMaterial(color=color, opacity=opacity, transparent=opacity < 1.0, **offset)
