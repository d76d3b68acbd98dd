r"""``NeuralDynamicSurface``: the dynamic surface controller (eq. 18-23) with a
Gaussian radial basis function network that learns the model error online,
after the authors' follow-up (Pham et al., "Adaptive neural network based
dynamic surface control for uncertain dual arm robots", arXiv:1905.02914).

Written only through the public interface, as a subclass of
:class:`~dsc_framework.control.dynamic_surface.DynamicSurface` (whose surfaces
S1, S2 and filter it reuses). Where the network acts, its inputs and the
Lyapunov argument below are our derivation in this project's setting:

With the inverse dynamics on the controller's model, the plant's acceleration
is q'' = a_des + M^-1 Delta, where Delta gathers every model error (wrong
parameters, the load's force error, the disturbance W). The network learns
that acceleration error, M^-1 Delta = W*^T phi(Z) + eps, and the outer law
subtracts its estimate:

* a_des = x2d' - S1 - c2 S2 - W_hat^T phi(Z)                (N1: eq. 23 plus the network)
* phi_i(Z) = exp(-|Z - mu_i|^2 / b^2), i = 1..m             (N2: Gaussian RBF)
* Z = (S1, S2, q, v)                                        (N3)
* W_hat' = Gamma (phi S2^T - sigma W_hat)                   (N4: sigma-modification)

so S2' = -S1 - c2 S2 - W~^T phi + eps (W~ = W_hat - W*). With
V = (S1^T S1 + S2^T S2) / 2 + tr(W~^T Gamma^-1 W~) / 2 (eq. 21 plus the
weights), (N4) cancels the S2^T W~^T phi term of V' and leaves
-sigma tr(W~^T W_hat) <= -sigma |W~|^2 / 2 + sigma |W*|^2 / 2: the errors and
the weights stay bounded (uniformly ultimately bounded), the filter's
boundary-layer error handled as in the paper's proof of eq. 21-23.

The centres mu_i lie on the diagonal of the input space, evenly spaced in
[-span, span] (mu_i = xi_i (1, ..., 1)), all of width b (our choice, the usual
one of neural DSC designs). W_hat starts at 0, so with gamma = 0 the law is the
plain DSC's. (N4) is discretised by forward Euler at the control rate in
``advance`` (our choice).
"""

from __future__ import annotations

import math
from typing import Any, ClassVar

import numpy as np

from ..errors import InputError
from ..model.robot import RobotModel
from .base import NativeLaw, keeps_methods, positive_gain
from .dynamic_surface import DynamicSurface

__all__ = ["NeuralDynamicSurface"]


def _number(name: str, value: Any, *, low: float, strict: bool, what: str) -> float:
    bad = isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value)
    if bad or value < low or (strict and value == low):
        bound = f"> {low:g}" if strict else f">= {low:g}"
        raise InputError(f"{what} {name} must be a number {bound}, got {value!r}", key=name, value=value, valid=bound)
    return float(value)


class NeuralDynamicSurface(DynamicSurface):
    """Dynamic surface control with an RBF network (N1-N4 of the module docstring).

    Args:
        model, dt: as :class:`DynamicSurface`.
        gamma: adaptation gain Gamma (>= 0), a number or nv numbers (one per
            joint's output weights); 0: the plain DSC. Our choice: 500. Measured
            on the paper's scenario: bounded up to 2e4, diverges at 3e4 (docs/controllers.md).
        sigma: sigma-modification [1/s] (>= 0), a number or nv numbers. Our choice: 0.01
            (0.1 leaks what the network learns: docs/adaptive_study.md).
        nodes: number of RBF nodes m (integer >= 1). Our choice: 9.
        span: centres evenly spaced in [-span, span] on every input (>= 0). Our choice: 2.
        width: the Gaussians' width b (> 0). Our choice: 4.
        surface: the :class:`DynamicSurface` gains (c1, c2, tau_f, discretization).
    """

    name: ClassVar[str] = "rbf_dsc"
    compiled_inverse_dynamics: ClassVar[bool] = True

    def __init__(
        self,
        model: RobotModel,
        dt: float,
        gamma: Any = 500.0,
        sigma: Any = 0.01,
        nodes: int = 9,
        span: float = 2.0,
        width: float = 4.0,
        **surface: Any,
    ) -> None:
        super().__init__(model, dt, **surface)
        self.gamma = positive_gain("gamma", gamma, model.nv, zero=True)
        self.sigma = positive_gain("sigma", sigma, model.nv, zero=True)
        if isinstance(nodes, bool) or not isinstance(nodes, int) or nodes < 1:
            raise InputError(f"nodes must be an integer >= 1, got {nodes!r}", key="nodes", value=nodes, valid=">= 1")
        self.span = _number("span", span, low=0.0, strict=False, what="centre")
        self.width = _number("width", width, low=0.0, strict=True, what="RBF")
        dim = 3 * model.nv + model.nq  # Z = (S1, S2, q, v), (N3)
        levels = np.linspace(-self.span, self.span, nodes) if nodes > 1 else np.zeros(1)
        self.centres = np.repeat(levels[:, None], dim, axis=1)  # (m, dim), mu_i = xi_i (1, ..., 1)
        self._inv_b2 = 1.0 / (self.width * self.width)
        self.weights = np.zeros((nodes, model.nv))

    def reset(self) -> None:
        super().reset()
        if hasattr(self, "weights"):
            self.weights = np.zeros_like(self.weights)

    def basis(self, S1: np.ndarray, S2: np.ndarray, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """phi(Z) of (N2)-(N3), shape (m,)."""
        d = np.concatenate((S1, S2, q, v))[None, :] - self.centres
        return np.exp(-np.einsum("ij,ij->i", d, d) * self._inv_b2)

    def outer_law(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray
    ) -> np.ndarray:
        a_des = super().outer_law(q, v, q_ref, v_ref, a_ref)  # eq. 23
        if not self.weights.any():
            return a_des
        S1, S2, _, _ = self.surfaces(q, v, q_ref, v_ref)
        return a_des - self.weights.T @ self.basis(S1, S2, q, v)  # (N1)

    def advance(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray) -> None:
        """(N4) over one period with this tick's S2, then the DSC filter (eq. 14)."""
        if self.gamma.any():
            S1, S2, _, _ = self.surfaces(q, v, q_ref, v_ref)
            phi = self.basis(S1, S2, q, v)
            self.weights = self.weights + self.dt * self.gamma * (np.outer(phi, S2) - self.sigma * self.weights)
        super().advance(q, v, q_ref, v_ref, a_ref)

    def signals(self) -> dict[str, np.ndarray]:
        """``weights`` W_hat after the last advanced tick, shape (nodes, nv)."""
        return {"weights": self.weights.copy()}

    #: The methods the compiled twin reproduces (``RbfDscLaw`` of the native engine's controllers.hpp).
    TWIN_METHODS: ClassVar[tuple[str, ...]] = (*DynamicSurface.TWIN_METHODS, "basis")

    def native_law(self) -> NativeLaw | None:
        """The twin ``rbf_dsc`` with this instance's gains, centres, weights and
        filter state (None for a subclass that replaces one of :attr:`TWIN_METHODS`)."""
        if not keeps_methods(self, NeuralDynamicSurface, NeuralDynamicSurface.TWIN_METHODS):
            return None
        parameters = {
            **self._surface_parameters(),
            "gamma": self.gamma,
            "sigma": self.sigma,
            "centres": self.centres,
            "inv_b2": self._inv_b2,
            "weights": self.weights,
        }
        return NativeLaw("rbf_dsc", parameters, {"weights": self.weights.shape})

    def restore_native_state(self, state: dict[str, np.ndarray]) -> None:
        """The filter state, V and the weights of the twin's last tick."""
        super().restore_native_state(state)
        self.weights = np.asarray(state["weights"], dtype=float).reshape(self.weights.shape)
