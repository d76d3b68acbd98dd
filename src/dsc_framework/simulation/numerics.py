r"""The plant step chosen from the model: how many RK4 steps per control period.

Within one control period the torque is held (zero-order hold), so the
controller's gains do not act on the integrator: what makes the plant stiff is
the joint damping ``B = diag(damping)`` of the URDF acting through the inverse
inertia. Linearised, ``v' = -M(q)^{-1} B v + ...``; the eigenvalues of
``M^{-1} B`` are real and >= 0 (it is similar to ``M^{-1/2} B M^{-1/2}``), and
the largest, ``lambda_max`` [1/s], is the plant's fastest rate. Light links
with a large damping make it large: a wrist of 1e-3 kg m^2 with damping
10 N m s/rad has ``lambda = 1e4`` /s, so one RK4 step of 1 ms (h lambda = 10)
is unstable (RK4's real-axis stability limit is h lambda = 2.785).

Our choice: steps with ``h lambda_max <= STEP_BUDGET`` (= 1.0: 2.8 times inside
the stability limit; RK4's amplification there is 0.375 against the exact
e^-1 = 0.368), evaluated on the configurations the run passes through (the
reference, sampled). A robot without damping (the paper's) keeps one step per
control period, so its published numbers do not move.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.robot import RobotModel

__all__ = [
    "STEP_BUDGET",
    "MAX_AUTO_SUBSTEPS",
    "SubstepChoice",
    "SubstepsChosen",
    "fastest_rate",
    "choose_substeps",
    "velocity_joint_names",
]

#: The largest h * lambda_max of a chosen step (our choice, see the module docstring).
STEP_BUDGET = 1.0
#: Above this many steps per period a run is refused (it would be very slow):
#: lower the damping, raise the control rate or give ``substeps`` explicitly.
MAX_AUTO_SUBSTEPS = 1000


class SubstepsChosen(UserWarning):
    """``substeps = "auto"`` chose more than one RK4 step per control period (the message says why)."""


@dataclass(frozen=True)
class SubstepChoice:
    """The chosen plant step.

    Attributes:
        substeps: RK4 steps per control period (>= 1).
        rate: the plant's fastest rate lambda_max [1/s] (0 without damping).
        period: the control period [s].
        joint: the joint that moves most in the fastest mode (None when rate = 0).
    """

    substeps: int
    rate: float
    period: float
    joint: str | None

    @property
    def step(self) -> float:
        """The plant step [s]."""
        return self.period / self.substeps

    def describe(self) -> str:
        """One line for the user: what was chosen and why."""
        if self.rate == 0.0:
            return f"substeps auto: 1 (no joint damping; plant step {self.step * 1e3:.3g} ms)"
        return (
            f"substeps auto: {self.substeps} (fastest plant rate {self.rate:.3g} /s at {self.joint!r}, "
            f"plant step {self.step * 1e6:.3g} us, h*rate = {self.step * self.rate:.2f} <= {STEP_BUDGET:g})"
        )


def fastest_rate(model: RobotModel, configurations: Iterable[np.ndarray]) -> tuple[float, str | None]:
    """The largest eigenvalue of ``M(q)^{-1} B`` [1/s] over ``configurations``,
    and the joint with the largest share of that mode (None without damping)."""
    B = np.asarray(model.damping, dtype=float)
    if not np.any(B > 0):
        return 0.0, None
    best, joint = 0.0, None
    sqrt_b = np.sqrt(np.clip(B, 0.0, None))
    names = velocity_joint_names(model)
    for q in configurations:
        Minv = model.minverse(np.asarray(q, dtype=float))
        # M^-1 B is similar to the symmetric B^1/2 M^-1 B^1/2: real eigenvalues >= 0.
        S = sqrt_b[:, None] * Minv * sqrt_b[None, :]
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        if w[-1] > best:
            best = float(w[-1])
            joint = names[int(np.argmax(np.abs(V[:, -1])))]
    return best, joint


def choose_substeps(
    model: RobotModel,
    period: float,
    configurations: Iterable[np.ndarray],
    *,
    max_substeps: int = MAX_AUTO_SUBSTEPS,
) -> SubstepChoice:
    """The fewest RK4 steps per control ``period`` [s] with ``h lambda_max <=
    STEP_BUDGET`` on ``configurations``; :class:`InputError` (naming the steps
    needed) when that is more than ``max_substeps``."""
    if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0):
        raise InputError(f"the control period must be a number > 0 [s], got {period!r}", key="period", value=period)
    rate, joint = fastest_rate(model, configurations)
    n = max(1, math.ceil(rate * period / STEP_BUDGET - 1e-12))
    if n > max_substeps:
        raise InputError(
            f"the plant needs {n} RK4 steps per control period (fastest rate {rate:.3g} /s from the joint "
            f"damping at {joint!r}; limit {max_substeps} for substeps = 'auto'): raise the control rate, "
            f"lower that joint's damping, or set substeps = {n} explicitly",
            key="substeps",
            value="auto",
            valid=f"an integer >= {n}",
        )
    return SubstepChoice(n, rate, float(period), joint)


def velocity_joint_names(model: RobotModel) -> list[str]:
    """The joint owning each velocity coordinate."""
    names = [""] * model.nv
    pm = model.model
    for j in range(1, pm.njoints):
        for i in range(pm.idx_vs[j], pm.idx_vs[j] + pm.nvs[j]):
            names[i] = pm.names[j]
    return names
