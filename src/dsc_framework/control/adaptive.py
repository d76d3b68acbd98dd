r"""``SlotineLi``: Slotine and Li's adaptive (passivity-based) controller, with
every body's inertial parameters and the load's mass estimated online.

Written only through the public :class:`~dsc_framework.control.Controller`
interface (it overrides the torque law; its state moves in ``advance``).

Law (J.-J. E. Slotine and W. Li, "On the adaptive control of robot
manipulators", IJRR 6(3), 1987; eq. numbers below are this module's):

* e = q - q_ref (on the manifold: ``pin.difference``), e' = v - v_ref
* v_r = v_ref - Lambda e,  a_r = a_ref - Lambda e',  s = e' + Lambda e = v - v_r   (A1)
* M(q) a_r + C(q, v) v_r + g(q) = Y(q, v, v_r, a_r) theta                          (A2)
* u = Y theta_hat + p_hat y_F + B v - K_D s,  y_F = -sum J^T F_hat                 (A3)
* theta_hat' = -gamma Y^T s,  p_hat' = -gamma y_F^T s                              (A4)

theta: the 10 inertial parameters of every body (Pinocchio's
``Inertia.toDynamicParameters``: m, m c, the rotational inertia at the joint),
initially the controller model's. The expected load wrenches F_hat the loop
gives the torque are proportional to the load mass (eq. 3-7: every force is
m (a - g) times a factor), so p (initially 1) is the load mass over the mass
they were computed with, one more regressor column y_F. The joint damping B is
known (the model's) and compensated exactly (our choice). With gamma = 0 the
estimates stay fixed: a passivity-based controller on the nominal model.

Regressor (A2) by polarization (derivation ours): Pinocchio's joint torque
regressor gives ``Y_rnea(q, x, a) theta = M a + C(q, x) x + g`` for one
velocity x. C(q, x) x = Gamma(x, x) with Gamma symmetric bilinear (Pinocchio's
C is the Christoffel one, so C(q, v) w = C(q, w) v), hence

  Gamma(v, v_r) = [Gamma(v + v_r, v + v_r) - Gamma(v - v_r, v - v_r)] / 4,

and with the acceleration and gravity terms (linear in a, constant in x)

  Y = [Y_rnea(q, v + v_r, 2 a_r) - Y_rnea(q, v - v_r, -2 a_r)] / 4 + Y_rnea(q, 0, 0).

Update (A4) discretised at the control rate by forward Euler in ``advance``
(our choice): theta_hat <- theta_hat - dt gamma Y^T s.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robot import RobotModel
from .base import Controller, NativeLaw, keeps_methods, positive_gain

__all__ = ["SlotineLi", "inertial_parameters"]


def inertial_parameters(model: RobotModel) -> np.ndarray:
    """The 10 inertial parameters of every body (joint order), shape (10 (njoints - 1),):
    the true parameters of Pinocchio's joint torque regressor."""
    pm = model.model
    return np.concatenate([pm.inertias[i].toDynamicParameters() for i in range(1, pm.njoints)])


class SlotineLi(Controller):
    """Slotine-Li adaptive control (A1-A4 of the module docstring).

    Args:
        model: the controller's model (its inertial parameters: the initial estimates).
        dt: control period [s].
        lam: Lambda [1/s], a number or nv numbers (our choice: 20).
        kd: K_D [N m s/rad], a number or nv numbers (our choice: 100).
        gamma: adaptation gain, a number >= 0 (one gain for every parameter,
            so not per joint; 0: no adaptation). Our choice: 5. Measured on the
            paper's scenario: bounded up to 45, diverges at 50; the peak torque
            grows from 25 on (docs/controllers.md).
    """

    name: ClassVar[str] = "adaptive"
    compiled_inverse_dynamics: ClassVar[bool] = False

    def __init__(self, model: RobotModel, dt: float, lam: Any = 20.0, kd: Any = 100.0, gamma: Any = 5.0) -> None:
        super().__init__(model, dt)
        self.lam = positive_gain("lam", lam, model.nv)
        self.kd = positive_gain("kd", kd, model.nv)
        if isinstance(gamma, bool) or not isinstance(gamma, (int, float)) or not math.isfinite(gamma) or gamma < 0:
            raise InputError(
                f"adaptation gain gamma must be a number >= 0, got {gamma!r}", key="gamma", value=gamma, valid=">= 0"
            )
        self.gamma = float(gamma)
        self.theta0 = inertial_parameters(model)
        self._zero = np.zeros(model.nv)
        self.reset()

    def reset(self) -> None:
        self.theta_hat = self.theta0.copy()
        self.load_scale = 1.0
        self._items: Any = ()
        self._V = math.nan

    def regressor(self, q: np.ndarray, v: np.ndarray, v_r: np.ndarray, a_r: np.ndarray) -> np.ndarray:
        """Y(q, v, v_r, a_r) of (A2), shape (nv, 10 (njoints - 1)), by polarization."""
        pm, data = self.model.model, self.model.data
        plus = pin.computeJointTorqueRegressor(pm, data, q, v + v_r, 2.0 * a_r).copy()
        minus = pin.computeJointTorqueRegressor(pm, data, q, v - v_r, -2.0 * a_r).copy()
        still = pin.computeJointTorqueRegressor(pm, data, q, self._zero, self._zero)
        return 0.25 * (plus - minus) + still

    def _terms(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray, items: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(Y, y_F, s) of this tick (A1-A3)."""
        e = self.error(q, q_ref)
        ed = v - v_ref
        v_r = v_ref - self.lam * e  # (A1)
        a_r = a_ref - self.lam * ed
        s = ed + self.lam * e
        y_f = -self.model.wrench_torque_unchecked(q, items) if items else self._zero
        return self.regressor(q, v, v_r, a_r), y_f, s

    def torque_unchecked(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
        items: Any = (),
    ) -> np.ndarray:
        """u of (A3) [N m]; keeps the tick's expected wrenches for :meth:`advance`."""
        self._items = items
        Y, y_f, s = self._terms(q, v, q_ref, v_ref, a_ref, items)
        return Y @ self.theta_hat + self.load_scale * y_f + self.model.damping * v - self.kd * s  # (A3)

    def advance(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray) -> None:
        """The update (A4) over one period, with the expected wrenches of this tick's torque."""
        Y, y_f, s = self._terms(q, v, q_ref, v_ref, a_ref, self._items)
        M = pin.crba(self.model.model, self.model.data, q)
        self._V = 0.5 * float(s @ np.triu(M) @ s + s @ np.triu(M, 1) @ s)  # s^T M s / 2 (M's upper triangle)
        if self.gamma:
            step = self.dt * self.gamma
            self.theta_hat = self.theta_hat - step * (Y.T @ s)  # (A4)
            self.load_scale -= step * float(y_f @ s)

    def lyapunov(self) -> float:
        """s^T M(q) s / 2 at the last advanced tick: the tracking part of
        Slotine-Li's Lyapunov function (the parameter part needs the true parameters)."""
        return self._V

    def signals(self) -> dict[str, np.ndarray]:
        """The estimates after the last advanced tick: ``theta_hat`` (10 (njoints - 1),)
        and ``load_scale`` () (load mass over the nominal one)."""
        return {"theta_hat": self.theta_hat.copy(), "load_scale": np.array(self.load_scale)}

    #: The methods the compiled twin reproduces (``AdaptiveLaw`` of the native engine's controllers.hpp).
    TWIN_METHODS: ClassVar[tuple[str, ...]] = (
        "reset", "error", "regressor", "_terms", "torque_unchecked", "advance", "lyapunov", "signals",
    )  # fmt: skip

    def native_law(self) -> NativeLaw | None:
        """The twin ``adaptive`` with this instance's gains and estimates (None for
        a subclass that replaces one of :attr:`TWIN_METHODS`)."""
        if not keeps_methods(self, SlotineLi, SlotineLi.TWIN_METHODS):
            return None
        parameters = {
            "lam": self.lam,
            "kd": self.kd,
            "gamma": self.gamma,
            "dt": self.dt,
            "theta_hat": self.theta_hat,
            "load_scale": self.load_scale,
        }
        return NativeLaw("adaptive", parameters, {"theta_hat": self.theta_hat.shape, "load_scale": ()})

    def restore_native_state(self, state: dict[str, np.ndarray]) -> None:
        """The estimates and V of the twin's last tick."""
        self.theta_hat = np.asarray(state["theta_hat"], dtype=float)
        self.load_scale = float(state["load_scale"][0])
        self._V = float(state["V"][0])
