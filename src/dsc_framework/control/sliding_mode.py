r"""``SlidingMode``: the paper's comparison controller (after Yagiz et al.).

The paper prints no law; docs/paper.md, C14, fixes this one (our choice):

* e = q - q_ref, s = e' + lambda e
* a_des = q_ref'' - lambda e' - k sat(s / phi)
* u = M a_des + C q' + G + b q' - J^T F_hat

with lambda = diag(10) and phi = sigma = 1e-10 (Table 1, which makes sat a
sign function) and k = 20 rad/s^2 (docs/paper.md, C14). A larger phi is a boundary
layer that removes the chattering.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from ..model.robot import RobotModel
from .base import Controller, NativeLaw, keeps_methods, positive_gain

__all__ = ["SlidingMode"]


class SlidingMode(Controller):
    """Sliding mode control with a boundary layer.

    Args:
        model: the controller's model.
        dt: control period [s].
        lam: surface slope lambda [1/s] (Table 1: 10).
        k: switching gain [rad/s^2] (docs/paper.md, C14: 20).
        phi: boundary layer width [rad/s] (Table 1's sigma = 1e-10: a sign function); a number or nv numbers.
    """

    name: ClassVar[str] = "smc"
    compiled_inverse_dynamics: ClassVar[bool] = True

    def __init__(self, model: RobotModel, dt: float, lam: Any = 10.0, k: Any = 20.0, phi: Any = 1e-10) -> None:
        super().__init__(model, dt)
        self.lam = positive_gain("lam", lam, model.nv)
        self.k = positive_gain("k", k, model.nv)
        self.phi = positive_gain("phi", phi, model.nv)

    def outer_law(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray
    ) -> np.ndarray:
        e = self.error(q, q_ref)
        ed = v - v_ref
        s = ed + self.lam * e
        return a_ref - self.lam * ed - self.k * np.clip(s / self.phi, -1.0, 1.0)

    #: The methods the compiled twin reproduces (``SmcLaw`` of the native engine's controllers.hpp).
    TWIN_METHODS: ClassVar[tuple[str, ...]] = (
        "reset", "error", "outer_law", "advance", "lyapunov", "signals", "torque_unchecked",
    )  # fmt: skip

    def native_law(self) -> NativeLaw | None:
        """The twin ``smc`` with this instance's gains (None for a subclass that
        replaces one of :attr:`TWIN_METHODS`)."""
        if not keeps_methods(self, SlidingMode, SlidingMode.TWIN_METHODS):
            return None
        return NativeLaw("smc", {"lam": self.lam, "k": self.k, "phi": self.phi})
