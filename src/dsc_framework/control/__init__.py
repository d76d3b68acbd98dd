"""Controllers: the interface (:class:`Controller`, see ``base``), the open
registry (:func:`make_controller`, see ``registry``) and the built-in laws."""

from __future__ import annotations

from .base import Controller, gain_names, positive_gain
from .computed_torque import ComputedTorque
from .dynamic_surface import DynamicSurface
from .registry import BUILTIN, CONTROLLERS, ENTRY_POINT_GROUP, controller_spec, make_controller, resolve_controller
from .sliding_mode import SlidingMode

__all__ = [
    "BUILTIN",
    "CONTROLLERS",
    "ENTRY_POINT_GROUP",
    "ComputedTorque",
    "Controller",
    "DynamicSurface",
    "SlidingMode",
    "controller_spec",
    "gain_names",
    "make_controller",
    "positive_gain",
    "resolve_controller",
]
