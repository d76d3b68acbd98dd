r"""``ComputedTorque``: PD plus model feed-forward, the textbook baseline
(our choice of a third controller; SCENARIO.md asks for one).

a_des = q_ref'' - Kd e' - Kp e, e = q - q_ref.
Defaults (our choice): Kp = 400 [1/s^2], Kd = 40 [1/s] (critically damped, 20 rad/s).
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..model import RobotModel
from .base import Controller, positive_gain

__all__ = ["ComputedTorque"]


class ComputedTorque(Controller):
    """Computed torque control.

    Args:
        model: the controller's model.
        dt: control period [s].
        kp: position gain [1/s^2].
        kd: velocity gain [1/s].
    """

    name: ClassVar[str] = "ctc"
    defaults: ClassVar[dict[str, Any]] = {"kp": 400.0, "kd": 40.0}

    def __init__(self, model: RobotModel, dt: float, kp: Any = 400.0, kd: Any = 40.0) -> None:
        super().__init__(model, dt)
        self.kp = positive_gain("kp", kp, model.nv)
        self.kd = positive_gain("kd", kd, model.nv)

    def outer_law(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray
    ) -> np.ndarray:
        return a_ref - self.kd * (v - v_ref) - self.kp * self.error(q, q_ref)
