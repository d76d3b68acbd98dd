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
control period, so its published numbers do not move. Above
:data:`SUBSTEPS_EXPLAINED` steps the choice says what makes it so costly and
what to do about it.

Joints too fast for the control rate (:func:`fast_joints`): within one period
of held torque a joint of effective inertia ``M_j = 1 / (M^-1)_jj`` and damping
``B_j`` approaches the velocity ``tau / B_j`` with the time constant
``M_j / B_j``. A controller that commands an acceleration a (a torque ``M_j a``
on top of ``B_j v``) then gets the velocity change ``a dt r(x)``,
``r(x) = (1 - e^-x) / x``, ``x = B_j dt / M_j``, not ``a dt``: every gain, and
the feed-forward, reaches that joint at the share r. Our choice: a joint with
``r < FAST_JOINT_RETAINED`` (0.2, ``x > 4.97``) is named before the run, with
the three ways out: the motor's reflected inertia (``[robot] armature``, the
inertia that makes ``r = 0.2``), a control rate that does, or locking it.
Measured on TIAGo's wrist roll (docs/defaults.md): up to x = 5 its error stays
at the other joints' level, at x = 10 it is twice theirs, at x = 20 five times.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..model.robot import RobotModel

__all__ = [
    "FAST_JOINT_RETAINED",
    "SUBSTEPS_EXPLAINED",
    "FastJoint",
    "FastJointWarning",
    "fast_joints",
    "retained_share",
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


#: Above this many RK4 steps per period, "auto" says why and what to do (our choice:
#: 20 steps cost about 20 times the plant's time at one step per period).
SUBSTEPS_EXPLAINED = 20
#: A joint whose held-torque velocity change is below this share of the commanded
#: one (``r(x)`` of the module docstring) is too fast for the control rate (our choice).
FAST_JOINT_RETAINED = 0.2


def retained_share(x: float) -> float:
    """``r(x) = (1 - e^-x) / x``: the share of a commanded velocity change a damped
    joint gets within one period of held torque, ``x = B dt / M`` (1 at x = 0)."""
    return 1.0 if x < 1e-12 else -math.expm1(-x) / x


def _critical_x(share: float) -> float:
    """The x with ``retained_share(x) = share`` (0 < share < 1), by bisection."""
    lo, hi = 0.0, 1.0
    while retained_share(hi) > share:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if retained_share(mid) > share else (lo, mid)
    return 0.5 * (lo + hi)


#: x = B dt / M at which a joint keeps FAST_JOINT_RETAINED of its commanded velocity change (4.97).
FAST_JOINT_X = _critical_x(FAST_JOINT_RETAINED)


class FastJointWarning(UserWarning):
    """A joint is too fast for the control rate (:func:`fast_joints`); the message names it and the ways out."""


@dataclass(frozen=True)
class FastJoint:
    """A joint too fast for the control rate.

    Attributes:
        joint: its name.
        inertia: its smallest effective inertia ``1 / (M^-1)_jj`` over the configurations [kg m^2 or kg].
        damping: its viscous damping B [N m s/rad or N s/m].
        period: the control period [s].
        prismatic: a prismatic joint (the units are kg and N s/m).
    """

    joint: str
    inertia: float
    damping: float
    period: float
    prismatic: bool = False

    @property
    def time_constant(self) -> float:
        """M / B [s]: how fast a held torque sets the joint's velocity."""
        return self.inertia / self.damping

    @property
    def retained(self) -> float:
        """The share of a commanded velocity change the joint gets in one period (``r(x)``)."""
        return retained_share(self.period / self.time_constant)

    @property
    def armature_needed(self) -> float:
        """The reflected inertia to add [kg m^2] so that the joint keeps FAST_JOINT_RETAINED."""
        return max(0.0, self.damping * self.period / FAST_JOINT_X - self.inertia)

    @property
    def rate_needed(self) -> float:
        """The control rate [Hz] at which the joint keeps FAST_JOINT_RETAINED."""
        return 1.0 / (FAST_JOINT_X * self.time_constant)  # dt / (M / B) <= FAST_JOINT_X

    def describe(self) -> str:
        """One line: what is wrong, and the three ways out."""
        return (
            f"joint {self.joint!r} is too fast for the control rate: its effective inertia {self.inertia:.3g} "
            f"{'kg' if self.prismatic else 'kg m^2'} against its damping {self.damping:.3g} "
            f"{'N s/m' if self.prismatic else 'N m s/rad'} settles in M/B = {self.time_constant * 1e6:.3g} us, "
            f"{self.period / self.time_constant:.3g} times shorter than the control period {self.period * 1e3:.3g} ms, "
            f"so the controllers' commands reach it at {100 * self.retained:.2g} % strength and it lags its "
            f"reference; give it its motor's reflected inertia ([robot] armature = {{ {self.joint} = "
            f"{_up(self.armature_needed)} }} {'kg' if self.prismatic else 'kg m^2'} or more), a control rate of at "
            f"least {_up(self.rate_needed):g} Hz, "
            f"or lock it ([robot] locked)"
        )


def _up(x: float) -> float:
    """x rounded up to two significant digits (a suggestion that is enough)."""
    if x <= 0 or not math.isfinite(x):
        return x
    e = math.floor(math.log10(x)) - 1
    return math.ceil(x / 10.0**e) * 10.0**e


def fast_joints(model: RobotModel, period: float, configurations: Iterable[np.ndarray]) -> list[FastJoint]:
    """The damped joints too fast for the control ``period`` [s] (``r < FAST_JOINT_RETAINED``,
    module docstring), each with its smallest effective inertia over ``configurations``."""
    B = np.asarray(model.damping, dtype=float)
    if not np.any(B > 0):
        return []
    diag = np.zeros(model.nv)
    for q in configurations:
        diag = np.maximum(diag, np.diag(model.minverse(np.asarray(q, dtype=float))))
    names = velocity_joint_names(model)
    pm = model.model
    out = []
    for i in range(model.nv):
        if B[i] > 0 and diag[i] > 0:
            kind = pm.joints[pm.getJointId(names[i])].shortname()
            prismatic = "Prismatic" in kind or kind.startswith("JointModelP")
            fj = FastJoint(names[i], float(1.0 / diag[i]), float(B[i]), float(period), prismatic)
            if fj.retained < FAST_JOINT_RETAINED:
                out.append(fj)
    return out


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
        line = (
            f"substeps auto: {self.substeps} (fastest plant rate {self.rate:.3g} /s at {self.joint!r}, "
            f"plant step {self.step * 1e6:.3g} us, h*rate = {self.step * self.rate:.2f} <= {STEP_BUDGET:g})"
        )
        if self.substeps > SUBSTEPS_EXPLAINED:
            line += (
                f": the run costs about {self.substeps} times the plant steps of one per period, because "
                f"{self.joint!r}'s damping against its small inertia is {self.rate * self.period:.3g} times faster "
                f"than the control period; give it its motor's reflected inertia ([robot] armature), lower its "
                f"damping, lock it ([robot] locked), or set substeps explicitly"
            )
        return line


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
