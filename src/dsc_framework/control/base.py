r"""The controller base: an outer law picks a desired joint acceleration, the
model's inverse dynamics turns it into torque.

.. math::  \tau = \mathrm{RNEA}(q, v, a_{des}, \hat F) + B v
   = M a_{des} + C v + g + B v - \sum J^T \hat F

(eq. 8 solved for u, with the expected load wrenches F_hat, SCENARIO.md
erratum 4: +J^T F). A subclass writes one method, :meth:`Controller.outer_law`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robot import RobotModel, Wrenches

__all__ = ["Controller", "positive_gain"]


def positive_gain(name: str, value: Any, nv: int) -> np.ndarray:
    """A gain as an nv-vector (the diagonal of a diagonal matrix), each entry
    finite and > 0; :class:`InputError` otherwise."""
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"gain {name} must be a number or {nv} numbers, got {value!r}") from None
    if arr.ndim == 0:
        arr = np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise InputError(f"gain {name} must be a number or {nv} numbers (one per joint velocity), got {value!r}")
    if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
        raise InputError(f"gain {name} must be finite and > 0, got {value!r}")
    return arr


class Controller(ABC):
    """A model-based joint-space tracking controller.

    Args:
        model: the controller's own model (nominal; the plant may differ).
        dt: control period [s] (the controller is called once per tick).

    Call :meth:`reset` before a run, then :meth:`torque` once per tick.
    """

    #: Short registry name ("dsc", "smc", "ctc").
    name: ClassVar[str] = ""
    #: Default gains of the subclass; keys are its gain keywords.
    defaults: ClassVar[dict[str, Any]] = {}

    def __init__(self, model: RobotModel, dt: float) -> None:
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"control period dt must be a finite number > 0 [s], got {dt!r}")
        self.model = model
        self.dt = float(dt)
        self._same_space = model.nq == model.nv

    # ------------------------------------------------------------ helpers
    def error(self, q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
        """Position error e = q - q_ref [rad] (on the manifold for nq != nv)."""
        if self._same_space:
            return q - q_ref
        return np.array(pin.difference(self.model.model, q_ref, q))

    # ------------------------------------------------------------ the interface
    def reset(self) -> None:  # noqa: B027 - a no-op for stateless controllers, by design
        """Forget internal state; the next tick starts a run."""

    @abstractmethod
    def outer_law(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray
    ) -> np.ndarray:
        """Desired joint acceleration a_des [rad/s^2] at this tick.

        Called once per control tick; a controller with internal state (the
        dynamic surface's filter) advances it by ``dt`` here.
        """

    def torque(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
        wrenches: Wrenches | None = None,
    ) -> np.ndarray:
        """Joint torque u [N m] for this tick: the outer law's acceleration
        through the model's inverse dynamics with the expected load wrenches."""
        m = self.model
        q, v = m.check_q(q), m.check_v(v)
        q_ref, v_ref, a_ref = m.check_q(q_ref), m.check_v(v_ref, "v_ref"), m.check_v(a_ref, "a_ref")
        items = m.wrench_items(wrenches) if wrenches else ()
        return self.torque_unchecked(q, v, q_ref, v_ref, a_ref, items)

    def torque_unchecked(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
        items: Any = (),
    ) -> np.ndarray:
        """:meth:`torque` without input checks (the simulation loop); wrenches
        as ``RobotModel.wrench_items``."""
        a_des = self.outer_law(q, v, q_ref, v_ref, a_ref)
        return self.model.inverse_dynamics_unchecked(q, v, a_des, items)

    def lyapunov(self) -> float:
        """The controller's Lyapunov function at the last tick (NaN if it has none)."""
        return math.nan

    def describe(self) -> dict[str, Any]:
        """Name and gains as plain data (for metrics.json)."""
        out: dict[str, Any] = {"name": self.name, "dt": self.dt}
        for key in self.defaults:
            value = getattr(self, key)
            out[key] = value.tolist() if isinstance(value, np.ndarray) else value
        return out
