"""Controllers: a registry by short name, each an outer law on the shared
model-based inverse dynamics (see ``base.Controller``)."""

from __future__ import annotations

import inspect
from typing import Any

from ..errors import InputError, NameNotFound
from ..model.robot import RobotModel
from .base import Controller, positive_gain
from .computed_torque import ComputedTorque
from .dynamic_surface import DynamicSurface
from .sliding_mode import SlidingMode

__all__ = [
    "CONTROLLERS",
    "Controller",
    "ComputedTorque",
    "DynamicSurface",
    "SlidingMode",
    "make_controller",
    "positive_gain",
]

#: Controllers by registry name.
CONTROLLERS: dict[str, type[Controller]] = {
    DynamicSurface.name: DynamicSurface,
    SlidingMode.name: SlidingMode,
    ComputedTorque.name: ComputedTorque,
}


def make_controller(name: str, model: RobotModel, dt: float, **gains: Any) -> Controller:
    """A controller by registry name ("dsc", "smc", "ctc") with its gains.

    Raises:
        NameNotFound: unknown name (the message lists the valid ones).
        InputError: an unknown gain keyword or an invalid gain value.
    """
    if name not in CONTROLLERS:
        raise NameNotFound(name, CONTROLLERS, kind="controller")
    cls = CONTROLLERS[name]
    valid = [p for p in inspect.signature(cls.__init__).parameters if p not in ("self", "model", "dt")]
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise InputError(f"unknown gain(s) {unknown} for controller {name!r}; valid gains: {valid}")
    return cls(model, dt, **gains)
