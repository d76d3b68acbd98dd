r"""Energy conservation of a model's free motion, measured with a step chosen
from the model's own fastest dynamics.

With zero net joint torque (the torque B v cancels the joint damping) a
rigid-body model conserves kinetic + potential energy exactly. RK4's energy
error then shrinks as h^4 when the step h shrinks, so halving the step must
divide it by about 16; a model whose forward dynamics do not conserve energy
(a wrong term, an inconsistent inverse) keeps an error that does not shrink
(ratio about 1). :func:`energy_trial` measures that ratio at one state.

The step is ours, not the paper's: h = 0.05 / w with w the fastest rate of the
motion, max(|v|_inf, sqrt(|a|_inf), spectral radius of d(v, a)/d(q, v)) [1/s]
(velocity, acceleration from rest over a radian, the linearised motion's
fastest mode: gravity stiffness, gyroscopic rates), capped at
10 ms; the run lasts 40 steps of h (two time constants 1 / w). When the ratio
is not yet in the asymptotic range (above 1/8, or a drift above 1e-4 of the
energy exchanged) the step is halved (three times at most).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robot import RobotModel

__all__ = ["EnergyTrial", "describe", "energy_trial", "fastest_rate", "rk4_step"]

_EPS = float(np.finfo(float).eps)
#: RK4 steps per run at the coarse step (our choice).
STEPS = 40
#: The step as a fraction of the fastest time constant 1 / w (our choice).
STEP_FRACTION = 0.05
#: Largest step [s].
MAX_STEP = 1e-2
#: Error ratio (fine / coarse step) that counts as converging: order >= 3 (RK4: 1/16).
CONVERGED_RATIO = 1.0 / 8.0
#: Relative drift above which the step is halved even when the ratio converges:
#: the error is not yet small enough to be in RK4's asymptotic range (our choice).
ASYMPTOTIC_DRIFT = 1e-4


@dataclass(frozen=True)
class EnergyTrial:
    """One state's energy measurement.

    Attributes:
        ratio: energy error at step h/2 over that at step h (about 1/16 for a
            conserving model; 0 when the finer error is at the rounding floor;
            NaN when the motion left the finite numbers).
        drift: max |E(t) - E(0)| at step h/2, relative to ``scale``.
        floor: the rounding floor ``drift`` is compared to (relative); above
            :data:`ASYMPTOTIC_DRIFT` the model is too ill-conditioned for the
            test to mean anything and ``ratio`` is NaN.
        step: the finer step h/2 [s].
        rate: the fastest rate w [1/s] the step was chosen from.
        cond: cond(M(q)) at the initial state.
    """

    ratio: float
    drift: float
    floor: float
    step: float
    rate: float
    cond: float


def _accel(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> np.ndarray:
    # tau = B v cancels the joint damping the model adds: zero net torque
    return robot.forward_dynamics(q, v, robot.damping * v)


def rk4_step(robot: RobotModel, q: np.ndarray, v: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray]:
    r"""One Runge-Kutta-Munthe-Kaas step of q' = v, v' = a(q, v) with zero net torque.

    The configuration is written q = q0 (+) xi with xi in the tangent space at
    q0; xi' = (d(q0 (+) xi)/d xi)^-1 v makes the classical RK4 coefficients
    fourth-order on the manifold too (free flyers, spherical joints).
    """

    def xi_dot(xi: np.ndarray, vs: np.ndarray) -> np.ndarray:
        Jxi = pin.dIntegrate(robot.model, q, xi, pin.ArgumentPosition.ARG1)
        return np.linalg.solve(Jxi, vs)

    k1x, k1v = v, _accel(robot, q, v)
    xi2, v2 = 0.5 * h * k1x, v + 0.5 * h * k1v
    k2x, k2v = xi_dot(xi2, v2), _accel(robot, robot.integrate(q, xi2), v2)
    xi3, v3 = 0.5 * h * k2x, v + 0.5 * h * k2v
    k3x, k3v = xi_dot(xi3, v3), _accel(robot, robot.integrate(q, xi3), v3)
    xi4, v4 = h * k3x, v + h * k3v
    k4x, k4v = xi_dot(xi4, v4), _accel(robot, robot.integrate(q, xi4), v4)
    xi = h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
    return robot.integrate(q, xi), v + h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)


def fastest_rate(robot: RobotModel, q: np.ndarray, v: np.ndarray) -> float:
    """w [1/s]: max(|v|_inf, sqrt(|a|_inf), spectral radius of the Jacobian of
    the free motion's vector field (q, v) -> (v, a(q, v))), the Jacobian by
    central differences (step 1e-6 along each tangent direction). The spectral
    radius holds gravity's stiffness and the gyroscopic rates of light bodies."""
    a = _accel(robot, q, v)
    eps, n = 1e-6, robot.nv
    A = np.zeros((2 * n, 2 * n))
    A[:n, n:] = np.eye(n)
    for i in range(n):
        e = np.zeros(n)
        e[i] = eps
        A[n:, i] = (_accel(robot, robot.integrate(q, e), v) - _accel(robot, robot.integrate(q, -e), v)) / (2.0 * eps)
        A[n:, n + i] = (_accel(robot, q, v + e) - _accel(robot, q, v - e)) / (2.0 * eps)
    radius = float(np.max(np.abs(np.linalg.eigvals(A))))
    return max(float(np.abs(v).max()), math.sqrt(float(np.abs(a).max())), radius, 1e-3)


def _drift(robot: RobotModel, q: np.ndarray, v: np.ndarray, h: float, n: int) -> tuple[np.ndarray, float, float]:
    """|E(t_k) - E(0)| for k = 1..n steps of h, and max KE + max |PE - PE(0)|
    (the energy exchanged, the scale of the error). NaN entries once the motion
    leaves the finite numbers."""
    ke0, pe0 = robot.kinetic_energy(q, v), robot.potential_energy(q)
    out = np.full(n, math.nan)
    ke_max, pe_span = ke0, 0.0
    for k in range(n):
        try:
            q, v = rk4_step(robot, q, v, h)
        except (InputError, np.linalg.LinAlgError):  # a stage left the finite numbers (or dIntegrate is singular)
            break
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(v))):
            break
        ke, pe = robot.kinetic_energy(q, v), robot.potential_energy(q)
        out[k] = abs(ke + pe - ke0 - pe0)
        ke_max, pe_span = max(ke_max, ke), max(pe_span, abs(pe - pe0))
    return out, ke_max, pe_span


def energy_trial(robot: RobotModel, q: np.ndarray, v: np.ndarray, retries: int = 3) -> EnergyTrial:
    """The energy error ratio at one state (see the module docstring).

    The rounding floor is ours: 100 eps (cond(M) + (KE(0) + |PE(0)|) / scale),
    the error of solving with M and of summing the energy's absolute size,
    relative to the energy exchanged. A floor above :data:`ASYMPTOTIC_DRIFT`
    (cond(M) above about 4e9) leaves nothing to measure: the ratio is NaN.
    """
    M = robot.mass_matrix(q)
    eig = np.linalg.eigvalsh(M)
    cond = float(eig[-1] / eig[0])
    rate = fastest_rate(robot, q, v)
    h = min(STEP_FRACTION / rate, MAX_STEP)
    duration = STEPS * h
    energy0 = robot.kinetic_energy(q, v) + abs(robot.potential_energy(q))
    trial = EnergyTrial(math.nan, math.nan, math.nan, h / 2, rate, cond)
    for _ in range(retries + 1):
        n = max(1, round(duration / h))
        coarse, ke1, pe1 = _drift(robot, q, v, h, n)
        fine, ke2, pe2 = _drift(robot, q, v, h / 2, 2 * n)
        fine = fine[1::2]
        scale = max(ke1 + pe1, ke2 + pe2)
        e1, e2 = float(np.max(coarse)) / scale, float(np.max(fine)) / scale
        floor = 100.0 * _EPS * (cond + energy0 / scale)
        if not (math.isfinite(e1) and math.isfinite(e2)) or not floor <= ASYMPTOTIC_DRIFT:
            ratio = math.nan
        else:
            ratio = 0.0 if e2 <= floor else e2 / max(e1, floor)
        trial = EnergyTrial(ratio, e2, floor, h / 2, rate, cond)
        if not floor <= ASYMPTOTIC_DRIFT:
            break  # a smaller step cannot lower the floor
        if ratio <= CONVERGED_RATIO and e2 <= ASYMPTOTIC_DRIFT:
            break
        h /= 2.0
    return trial


def describe(trials: list[EnergyTrial]) -> str:
    """What the trials measured, in one line: the ratio's meaning, the steps,
    the largest drift and floor, and why any trial measured nothing."""
    finite = [t for t in trials if math.isfinite(t.drift)] or trials
    text = (
        f"RK4 energy error at step h/2 over that at step h, zero net torque (1/16: fourth-order convergence to "
        f"exact conservation; 0: already at the rounding floor; about 1: energy not conserved); h/2 from "
        f"{min(t.step for t in trials):.3g} to {max(t.step for t in trials):.3g} s (0.05 / the fastest rate, "
        f"{STEPS} steps of h), largest drift {max(t.drift for t in finite):.2e} of the energy exchanged, rounding "
        f"floor up to {max(t.floor for t in finite):.2e} (100 eps (cond(M) + |E| / exchanged), max cond(M) = "
        f"{max(t.cond for t in trials):.3g}), {len(trials)} states"
    )
    unresolved = [t for t in trials if not t.floor <= ASYMPTOTIC_DRIFT]
    diverged = [t for t in trials if not math.isfinite(t.ratio) and t.floor <= ASYMPTOTIC_DRIFT]
    if unresolved:
        text += (
            f"; at {len(unresolved)} states M is too ill-conditioned (cond(M) up to "
            f"{max(t.cond for t in unresolved):.3g}) for rounding to stay below {ASYMPTOTIC_DRIFT:g} of the energy"
        )
    if diverged:
        text += (
            f"; the free motion left the finite numbers at {len(diverged)} states even at step / 8 "
            f"(cond(M) there up to {max(t.cond for t in diverged):.3g})"
        )
    if unresolved or diverged:
        text += ": M is nearly singular, look for bodies without rotational inertia"
    return text
