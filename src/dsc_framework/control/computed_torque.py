r"""``ComputedTorque``: PD plus model feed-forward, the textbook baseline
(our choice of a third controller; docs/paper.md, C15).

a_des = q_ref'' - Kd e' - Kp e, e = q - q_ref.
Defaults (our choice): Kp = 2500 [1/s^2], Kd = 100 [1/s]: the error dynamics of
the dynamic surface controller with c1 = c2 = 50 when its filter is removed
(x2d = q_ref' - c1 e gives e'' + (c1 + c2) e' + (1 + c1 c2) e = 0), so the
comparison shows what the filter and the missing acceleration feed-forward do.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..model.robot import RobotModel
from .base import Controller, NativeLaw, keeps_methods, positive_gain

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
    compiled_inverse_dynamics: ClassVar[bool] = True

    def __init__(self, model: RobotModel, dt: float, kp: Any = 2500.0, kd: Any = 100.0) -> None:
        super().__init__(model, dt)
        self.kp = positive_gain("kp", kp, model.nv)
        self.kd = positive_gain("kd", kd, model.nv)

    def outer_law(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray
    ) -> np.ndarray:
        return a_ref - self.kd * (v - v_ref) - self.kp * self.error(q, q_ref)

    #: The methods the compiled twin reproduces (``CtcLaw`` of the native engine's controllers.hpp).
    TWIN_METHODS: ClassVar[tuple[str, ...]] = (
        "reset", "error", "outer_law", "advance", "lyapunov", "signals", "torque_unchecked",
    )  # fmt: skip

    def native_law(self) -> NativeLaw | None:
        """The twin ``ctc`` with this instance's gains (None for a subclass that
        replaces one of :attr:`TWIN_METHODS`)."""
        if not keeps_methods(self, ComputedTorque, ComputedTorque.TWIN_METHODS):
            return None
        return NativeLaw("ctc", {"kp": self.kp, "kd": self.kd})
