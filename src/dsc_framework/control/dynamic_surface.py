r"""``DynamicSurface``: the paper's dynamic surface controller (sec. 3.2, eq. 18-23).

Per tick, with the filter state x2d (the sampled form of docs/paper.md, C13):

* S1 = q - q_ref                                   (eq. 18)
* x_bar2 = q_ref' - c1 S1                          (eq. 13 with erratum E6 of docs/paper.md: x_1d')
* tau_f x2d' + x2d = x_bar2, x2d(0) = x_bar2(0)    (eq. 14 / sec. 3.2 filter)
* S2 = v - x2d                                     (eq. 20)
* a_des = x2d' - S1 - c2 S2                        (eq. 23: u = -K - M (S1 + c2 S2 - x2d'))
* V = (S1^T S1 + S2^T S2) / 2                      (eq. 21)

The outer law reads the filter state; :meth:`DynamicSurface.advance` (called
by the loop after the tick's torque) records V and moves it over one period: forward Euler
``x2d <- x2d + dt x2d'`` (docs/paper.md, C13, our choice) or the exact
discretisation of the first-order filter with x_bar2 held,
``x2d <- x_bar2 + (x2d - x_bar2) exp(-dt / tau_f)`` (option).
The reference acceleration is not used: the filter replaces differentiation.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from ..errors import InputError
from ..model.robot import RobotModel
from .base import Controller, NativeLaw, keeps_methods, positive_gain

__all__ = ["DynamicSurface"]


class DynamicSurface(Controller):
    """Dynamic surface control (eq. 18-23).

    Args:
        model: the controller's model.
        dt: control period [s].
        c1, c2: surface gains [1/s] (Table 1: diag(50)); a number or nv numbers.
        tau_f: filter time constant [s] (our choice: 0.005; the paper gives none); a number or nv numbers.
        discretization: "euler" (docs/paper.md, C13) or "exact".
    """

    name: ClassVar[str] = "dsc"
    compiled_inverse_dynamics: ClassVar[bool] = True

    def __init__(
        self,
        model: RobotModel,
        dt: float,
        c1: Any = 50.0,
        c2: Any = 50.0,
        tau_f: Any = 0.005,
        discretization: str = "euler",
    ) -> None:
        super().__init__(model, dt)
        self.c1 = positive_gain("c1", c1, model.nv)
        self.c2 = positive_gain("c2", c2, model.nv)
        self.tau_f = positive_gain("tau_f", tau_f, model.nv)
        if discretization not in ("euler", "exact"):
            raise InputError(
                f"unknown discretization {discretization!r}; valid: 'euler', 'exact'",
                key="discretization",
                value=discretization,
                valid=["euler", "exact"],
            )
        if discretization == "euler" and np.any(self.dt >= 2.0 * self.tau_f):
            raise InputError(
                f"forward-Euler filter is unstable for dt = {self.dt} s >= 2 tau_f = {2 * self.tau_f.min()} s; "
                "use a smaller dt, a larger tau_f or discretization = 'exact'",
                key="tau_f",
                value=tau_f,
                valid=f"> dt / 2 = {self.dt / 2} s",
            )
        self.discretization = discretization
        self._decay = np.exp(-self.dt / self.tau_f)
        self.reset()

    def reset(self) -> None:
        self.x2d: np.ndarray | None = None
        self._V = math.nan

    def surfaces(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(S1, S2, x_bar2, x2d') at this tick, from the current filter state (no state change)."""
        S1 = self.error(q, q_ref)  # eq. 18
        x_bar2 = v_ref - self.c1 * S1  # eq. 13 (erratum E6 of docs/paper.md)
        x2d = x_bar2 if self.x2d is None else self.x2d  # x2d(0) = x_bar2(0), eq. 14
        x2d_dot = (x_bar2 - x2d) / self.tau_f  # eq. 14
        S2 = v - x2d  # eq. 20
        return S1, S2, x_bar2, x2d_dot

    def outer_law(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray
    ) -> np.ndarray:
        S1, S2, _, x2d_dot = self.surfaces(q, v, q_ref, v_ref)
        return x2d_dot - S1 - self.c2 * S2  # eq. 23

    def advance(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray) -> None:
        """Record V (eq. 21) of this tick and move the filter state x2d by one period."""
        S1, S2, x_bar2, x2d_dot = self.surfaces(q, v, q_ref, v_ref)
        self._V = 0.5 * (float(S1 @ S1) + float(S2 @ S2))  # eq. 21
        x2d = x_bar2 if self.x2d is None else self.x2d
        if self.discretization == "euler":
            self.x2d = x2d + self.dt * x2d_dot
        else:
            self.x2d = x_bar2 + (x2d - x_bar2) * self._decay

    def lyapunov(self) -> float:
        """V = (S1^T S1 + S2^T S2) / 2 at the last advanced tick (eq. 21)."""
        return self._V

    #: The methods the compiled twin reproduces (``DscLaw`` of the native engine's
    #: controllers.hpp); a subclass that replaces one of them runs in Python.
    TWIN_METHODS: ClassVar[tuple[str, ...]] = (
        "reset", "error", "surfaces", "outer_law", "advance", "lyapunov", "signals", "torque_unchecked",
    )  # fmt: skip

    def native_law(self) -> NativeLaw | None:
        """The twin ``dsc`` with this instance's gains and filter state (None for a
        subclass that replaces one of :attr:`TWIN_METHODS`)."""
        if not keeps_methods(self, DynamicSurface, DynamicSurface.TWIN_METHODS):
            return None
        return NativeLaw("dsc", self._surface_parameters())

    def _surface_parameters(self) -> dict[str, Any]:
        """The twin's gains and state: c1, c2, tau_f, exp(-dt / tau_f), dt, the
        discretization, x2d (empty before the first tick)."""
        return {
            "c1": self.c1,
            "c2": self.c2,
            "tau_f": self.tau_f,
            "decay": self._decay,
            "dt": self.dt,
            "euler": self.discretization == "euler",
            "x2d": np.zeros(0) if self.x2d is None else self.x2d,
        }

    def restore_native_state(self, state: dict[str, np.ndarray]) -> None:
        """The filter state x2d and V of the twin's last tick."""
        x2d = np.asarray(state["x2d"], dtype=float)
        self.x2d = None if x2d.size == 0 else x2d
        self._V = float(state["V"][0])
