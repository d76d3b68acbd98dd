r"""Model identity checks for any :class:`~dsc_framework.model.RobotModel`.

``dsc-sim check-model URDF`` prints :func:`model_summary` and the report of
:func:`run_identity_checks`. Each check evaluates one identity of rigid-body
dynamics at random states (seeded, so a run is reproducible):

* ``joint_parameters``: every joint's position limits have lower <= upper
  (lower = upper = 0 is the URDF's "no limits") and its damping, friction,
  effort and velocity limits are >= 0 (the value is how many are not);
* ``inertias_physical``: every body's inertia is physically possible
  (:mod:`.inertia`): mass > 0 (or a massless frame: mass 0 and no rotational
  inertia), the rotational inertia about the centre of mass positive
  semi-definite (zero only for a point mass) and its principal moments obeying
  the triangle inequality I1 + I2 >= I3. Checked on the bodies the
  dynamics use (links merged by fixed joints); a link that breaks it alone but
  is merged into a sound body is named in the detail, not failed;
* ``mass_matrix_symmetric``: M built column by column from RNEA,
  M e_i = RNEA(q, 0, e_i) - RNEA(q, 0, 0), is symmetric;
* ``crba_equals_rnea_columns``: that M equals :meth:`RobotModel.mass_matrix` (CRBA);
* ``mass_matrix_positive_definite``: the smallest eigenvalue of M(q) is
  positive (a moving body without inertia makes it fail);
* ``rnea_equals_M_a_plus_nle``: RNEA(q, v, a) = M a + nle(q, v);
* ``coriolis_matrix_consistent``: C(q, v) v + g(q) = nle(q, v);
* ``forward_inverts_inverse``: forward dynamics of the inverse dynamics'
  torque, both under the same random wrenches, returns a;
* ``wrench_torque_equals_JT_w``: :meth:`RobotModel.wrench_torque` (RNEA with
  ``fext``) equals sum_f J_f^T w_f (frame Jacobians);
* ``mdot_minus_2c_skew``: dM/dt - 2 C is skew-symmetric, dM/dt by central
  differences along q(t) = q (+) t v;
* ``jacobian_finite_difference``: every frame's world-aligned Jacobian
  against central differences of its placement along q (+) t dv;
* ``gravity_potential_gradient``: g(q)^T dv = d/dt potential energy;
* ``kinetic_energy_equals_vMv``: kinetic energy = v^T M v / 2;
* ``integrate_difference_round_trip``: difference(q, q (+) dv) = dv
  (for nq != nv: continuous joints, free flyers);
* ``energy_conservation``: with zero net joint torque (the torque B v cancels
  the joint damping) the energy error of a Runge-Kutta integration on the
  configuration manifold converges to zero at fourth order, with a step chosen
  from the model's fastest dynamics (:mod:`.energy`).

Errors are relative to the size of the terms compared (each check's
``detail`` says to what). Where rounding grows with the model's conditioning
the tolerance says so: forward dynamics and energy scale with cond(M)
(:func:`conditioning_line` gives cond(M), |M| and |g| over the states); torque
comparisons have floors of the model's own torque scale (max |M| |v|^2 and
the weight times 1 mm). A check that raises, or meets non-finite numbers,
fails with the reason instead of propagating the exception. Nothing here
prints: :func:`format_report` returns text.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import SupportsFloat

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robot import RobotModel
from .describe import model_summary, tool_frames
from .energy import CONVERGED_RATIO, describe, energy_trial
from .inertia import inertia_faults

__all__ = [
    "CHECK_NAMES",
    "CheckResult",
    "conditioning_line",
    "format_report",
    "model_summary",
    "run_identity_checks",
    "tool_frames",
]

_TINY = np.finfo(float).tiny
_EPS = float(np.finfo(float).eps)


@dataclass(frozen=True)
class CheckResult:
    """The outcome of one identity check.

    Attributes:
        name: the check's identifier (e.g. ``"mdot_minus_2c_skew"``).
        passed: whether the identity held at every state tested.
        worst_error: the worst value found over the states (a relative error,
            unless ``detail`` says otherwise; NaN when the check could not run).
        tolerance: the bound ``worst_error`` had to respect.
        detail: what was compared, at how many states, and any failure reason.
        bound: ``"max"`` when the check needs ``worst_error <= tolerance``,
            ``"min"`` when it needs ``worst_error > tolerance`` (positive
            definiteness, where the value is the smallest eigenvalue ratio).
        seconds: how long the check took [s] (wall clock; 0 when not run).
    """

    name: str
    passed: bool
    worst_error: float
    tolerance: float
    detail: str
    bound: str = "max"
    seconds: float = 0.0


# ---------------------------------------------------------------- random states
@dataclass(frozen=True)
class _State:
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    dv: np.ndarray
    wrenches: dict[str, np.ndarray]


def _sampling_robot(robot: RobotModel) -> RobotModel:
    """The robot with empty position ranges (upper <= lower, as URDFs write for
    "no limits": lower = upper = 0) widened to [-pi, pi], so random states move
    every joint (our choice)."""
    model = pin.Model(robot.model)
    lo, hi = np.array(model.lowerPositionLimit), np.array(model.upperPositionLimit)
    for j in model.joints[1:]:
        if j.nq == j.nv:
            s = slice(j.idx_q, j.idx_q + j.nq)
            empty = ~(hi[s] > lo[s])
            lo[s] = np.where(empty, -np.pi, lo[s])
            hi[s] = np.where(empty, np.pi, hi[s])
    model.lowerPositionLimit, model.upperPositionLimit = lo, hi
    return RobotModel(model, name=robot.name, source=robot.source)


def _random_states(robot: RobotModel, n: int, seed: int) -> list[_State]:
    """n random states: q within limits (empty ranges widened, see
    :func:`_sampling_robot`), v, a, dv uniform in [-1, 1] per coordinate, and
    wrenches (3- or 6-vectors, up to 10 N / 10 N m) at up to three distinct
    random frames."""
    rng = np.random.default_rng(seed)
    names = list(dict.fromkeys(robot.frame_names))
    sampler = _sampling_robot(robot)
    states = []
    for _ in range(n):
        q = sampler.random_configuration(rng)
        v, a, dv = (rng.uniform(-1.0, 1.0, robot.nv) for _ in range(3))
        chosen = rng.choice(len(names), size=min(3, len(names)), replace=False)
        wrenches = {names[i]: rng.uniform(-10.0, 10.0, 3 if rng.random() < 0.5 else 6) for i in chosen}
        states.append(_State(q, v, a, dv, wrenches))
    return states


def _rel(err: SupportsFloat, scale: SupportsFloat) -> float:
    """err / scale, with a zero scale replaced by the smallest positive float."""
    return float(err) / max(float(scale), _TINY)


def _worst(values: list[float]) -> float:
    """The largest value, NaN if any is NaN."""
    arr = np.asarray(values, dtype=float)
    return float("nan") if arr.size == 0 or np.any(np.isnan(arr)) else float(arr.max())


def _result(name: str, errors: list[float], tol: float, detail: str) -> CheckResult:
    worst = _worst(errors)
    return CheckResult(name, bool(worst <= tol), worst, tol, detail)


# ---------------------------------------------------------------- the checks
def _mass_from_rnea(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    """M(q) column by column: M e_i = RNEA(q, 0, e_i) - RNEA(q, 0, 0)."""
    zero = np.zeros(robot.nv)
    bias = robot.inverse_dynamics(q, zero, zero)
    M = np.empty((robot.nv, robot.nv))
    for i in range(robot.nv):
        e = np.zeros(robot.nv)
        e[i] = 1.0
        M[:, i] = robot.inverse_dynamics(q, zero, e) - bias
    return M


def _check_symmetric(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    for s in states:
        M = _mass_from_rnea(robot, s.q)
        errs.append(_rel(np.abs(M - M.T).max(), np.abs(M).max()))
    return _result(
        "mass_matrix_symmetric", errs, 1e-10, f"max |M - M^T| / max |M|, M from RNEA columns, {len(states)} states"
    )


def _check_crba(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    for s in states:
        M = _mass_from_rnea(robot, s.q)
        errs.append(_rel(np.abs(robot.mass_matrix(s.q) - M).max(), np.abs(M).max()))
    return _result("crba_equals_rnea_columns", errs, 1e-10, f"max |M_crba - M_rnea| / max |M|, {len(states)} states")


def _check_positive_definite(robot: RobotModel, states: list[_State]) -> CheckResult:
    tol = 1e-12
    ratios, smallest = [], math.inf
    for s in states:
        eig = np.linalg.eigvalsh(robot.mass_matrix(s.q))
        smallest = min(smallest, float(eig[0]))
        ratios.append(float(eig[0] / max(abs(eig[-1]), _TINY)))
    worst = float(np.min(ratios))
    passed = bool(worst > tol)
    detail = (
        f"min eigenvalue of M over {len(states)} states = {smallest:.3e} [kg m^2 or kg, by joint type]; "
        f"value shown: min eigenvalue / max eigenvalue"
    )
    if not passed:
        masses = robot.link_masses()
        light = [k for k, m in masses.items() if m <= 0.0]
        detail += "; M is singular or indefinite" + (f" (massless bodies: {', '.join(light)})" if light else "")
    return CheckResult("mass_matrix_positive_definite", passed, worst, tol, detail, bound="min")


def _check_rnea(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    for s in states:
        tau = robot.inverse_dynamics(s.q, s.v, s.a) - robot.damping * s.v
        Ma = robot.mass_matrix(s.q) @ s.a
        nle = robot.nle(s.q, s.v)
        errs.append(_rel(np.linalg.norm(tau - Ma - nle), np.linalg.norm(Ma) + np.linalg.norm(nle)))
    return _result(
        "rnea_equals_M_a_plus_nle", errs, 1e-10, f"|RNEA - M a - nle| / (|M a| + |nle|), {len(states)} states"
    )


def _torque_floor(robot: RobotModel, s: _State) -> float:
    """1e-3 of the model's own torque scale at a state, max |M| |v|^2 + weight x 1 m
    [N m]: the floor of a torque comparison whose terms vanish (our choice)."""
    weight = pin.computeTotalMass(robot.model) * float(np.linalg.norm(robot.gravity))
    return 1e-3 * (float(np.abs(robot.mass_matrix(s.q)).max()) * float(s.v @ s.v) + weight)


def _check_coriolis(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    for s in states:
        Cv = robot.coriolis_matrix(s.q, s.v) @ s.v
        g = robot.gravity_torque(s.q)
        nle = robot.nle(s.q, s.v)
        scale = np.linalg.norm(Cv) + np.linalg.norm(g) + _torque_floor(robot, s)
        errs.append(_rel(np.linalg.norm(Cv + g - nle), scale))
    return _result(
        "coriolis_matrix_consistent",
        errs,
        1e-10,
        f"|C v + g - nle| / (|C v| + |g| + 1e-3 (max|M| |v|^2 + weight x 1 m)), {len(states)} states",
    )


def _cond(robot: RobotModel, q: np.ndarray) -> float:
    eig = np.linalg.eigvalsh(robot.mass_matrix(q))
    return float(eig[-1] / max(eig[0], _TINY))


def _check_forward_inverse(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    cond = max(_cond(robot, s.q) for s in states)
    for s in states:
        tau = robot.inverse_dynamics(s.q, s.v, s.a, s.wrenches)
        a = robot.forward_dynamics(s.q, s.v, tau, s.wrenches)
        errs.append(_rel(np.linalg.norm(a - s.a), np.linalg.norm(s.a)))
    # a backward-stable solve with M loses up to nv eps cond(M) (Higham); 10x margin, and a 1e-9 floor
    # for the rounding of the torques themselves (our choices)
    tol = 1e-9 + 10.0 * robot.nv * _EPS * cond
    return _result(
        "forward_inverts_inverse",
        errs,
        tol,
        f"|ABA(q, v, RNEA(q, v, a, w), w) - a| / |a| with wrenches at random frames, {len(states)} states; "
        f"tolerance 1e-9 + 10 nv eps cond(M), max cond(M) = {cond:.3g}",
    )


def _check_wrench(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    for s in states:
        tau = robot.wrench_torque(s.q, s.wrenches)
        ref = np.zeros(robot.nv)
        scale = 0.0
        for name, w in s.wrenches.items():
            J = np.reshape(robot.frame_jacobian(s.q, name), (6, robot.nv))
            w6 = np.concatenate([w, np.zeros(6 - w.size)])
            ref += J.T @ w6
            scale += float(np.linalg.norm(J) * np.linalg.norm(w6))
        errs.append(_rel(np.linalg.norm(tau - ref), scale))
    return _result(
        "wrench_torque_equals_JT_w",
        errs,
        1e-10,
        f"|wrench_torque - sum J^T w| / sum |J| |w|, {len(states)} states",
    )


def _mdot(robot: RobotModel, q: np.ndarray, v: np.ndarray, eps: float) -> np.ndarray:
    """dM/dt along q(t) = q (+) t v by central differences with step eps [s]."""
    return (robot.mass_matrix(robot.integrate(q, eps * v)) - robot.mass_matrix(robot.integrate(q, -eps * v))) / (
        2.0 * eps
    )


def _check_skew(robot: RobotModel, states: list[_State]) -> CheckResult:
    eps = 1e-6
    errs = []
    for s in states:
        Md = _mdot(robot, s.q, s.v, eps)
        C = robot.coriolis_matrix(s.q, s.v)
        N = Md - 2.0 * C
        # + max|M| |v|: the size dM/dt takes when M changes by its own size per radian (our floor)
        scale = np.abs(Md).max() + 2.0 * np.abs(C).max() + np.abs(robot.mass_matrix(s.q)).max() * np.abs(s.v).max()
        errs.append(_rel(np.abs(N + N.T).max(), scale))
    return _result(
        "mdot_minus_2c_skew",
        errs,
        1e-6,
        f"max |N + N^T| / (max |Mdot| + 2 max |C| + max |M| max |v|), N = Mdot - 2C, Mdot by central differences "
        f"(step {eps:g} s), {len(states)} states",
    )


def _check_jacobian(robot: RobotModel, states: list[_State]) -> CheckResult:
    eps = 1e-6
    names = list(dict.fromkeys(robot.frame_names))
    errs = []
    for s in states:
        qp, qm = robot.integrate(s.q, eps * s.dv), robot.integrate(s.q, -eps * s.dv)
        scale_v = np.linalg.norm(s.dv)
        for name in names:
            J = np.reshape(robot.frame_jacobian(s.q, name), (6, robot.nv))  # (6,) when nv = 1
            Pp, Pm = robot.frame_placement(qp, name), robot.frame_placement(qm, name)
            lin = (Pp.translation - Pm.translation) / (2.0 * eps)
            ang = pin.log3(Pp.rotation @ Pm.rotation.T) / (2.0 * eps)
            fd = np.concatenate([lin, ang])
            scale = (np.linalg.norm(J) + 1.0) * scale_v
            errs.append(_rel(np.linalg.norm(J @ s.dv - fd), scale))
    return _result(
        "jacobian_finite_difference",
        errs,
        1e-6,
        f"|J dv - finite difference of placement| / ((|J| + 1 m) |dv|), {len(names)} frames x {len(states)} states",
    )


def _check_gravity(robot: RobotModel, states: list[_State]) -> CheckResult:
    eps = 1e-6
    weight = pin.computeTotalMass(robot.model) * np.linalg.norm(robot.gravity)
    errs = []
    for s in states:
        g = robot.gravity_torque(s.q)
        dpe = (
            robot.potential_energy(robot.integrate(s.q, eps * s.dv))
            - robot.potential_energy(robot.integrate(s.q, -eps * s.dv))
        ) / (2.0 * eps)
        # 1e-3 m: floor of the lever arm, so a zero g(q) is compared to the weight's scale
        scale = (np.linalg.norm(g) + 1e-3 * weight) * np.linalg.norm(s.dv)
        errs.append(_rel(abs(g @ s.dv - dpe), scale))
    return _result(
        "gravity_potential_gradient",
        errs,
        1e-6,
        f"|g(q)^T dv - d/dt PE(q (+) t dv)| / ((|g| + 1e-3 m * m_total |gravity|) |dv|), {len(states)} states",
    )


def _check_kinetic(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    for s in states:
        vMv = 0.5 * s.v @ robot.mass_matrix(s.q) @ s.v
        errs.append(_rel(abs(robot.kinetic_energy(s.q, s.v) - vMv), abs(vMv)))
    return _result(
        "kinetic_energy_equals_vMv", errs, 1e-10, f"|KE - v^T M v / 2| / (v^T M v / 2), {len(states)} states"
    )


def _check_round_trip(robot: RobotModel, states: list[_State]) -> CheckResult:
    errs = []
    for s in states:
        dv = 0.5 * s.dv  # |dv_i| <= 0.5 rad: inside every joint's injectivity radius
        q1 = robot.integrate(s.q, dv)
        back = robot.integrate(q1, -dv)
        err = max(np.linalg.norm(robot.difference(s.q, q1) - dv), np.linalg.norm(robot.difference(s.q, back)))
        errs.append(_rel(err, np.linalg.norm(dv)))
    return _result(
        "integrate_difference_round_trip",
        errs,
        1e-10,
        f"|difference(q, q (+) dv) - dv| and |difference(q, q (+) dv (+) -dv)| over |dv| "
        f"(nq = {robot.nq}, nv = {robot.nv}), {len(states)} states",
    )


def _check_energy(robot: RobotModel, states: list[_State]) -> CheckResult:
    trials = [energy_trial(robot, s.q, s.v) for s in states]
    worst = float("nan") if any(math.isnan(t.ratio) for t in trials) else max(t.ratio for t in trials)
    return CheckResult("energy_conservation", bool(worst <= CONVERGED_RATIO), worst, CONVERGED_RATIO, describe(trials))


def _check_inertias(robot: RobotModel, states: list[_State]) -> CheckResult:
    faults, notes = inertia_faults(robot)
    if faults:
        detail = "impossible inertia: " + "; ".join(faults)
    else:
        n = robot.model.njoints - 1
        detail = f"mass > 0, inertia positive (semi-)definite, triangle inequality: all {n} moving bodies"
        if notes:
            detail += " (note, links merged into sound bodies by fixed joints: " + "; ".join(notes) + ")"
    return CheckResult("inertias_physical", not faults, float(len(faults)), 0.0, detail)


def conditioning_line(robot: RobotModel, n_states: int = 20, seed: int = 0) -> str:
    """One line: the largest cond(M), max |M| and |g| over the random states
    :func:`run_identity_checks` uses, which some tolerances are scaled by."""
    states = _random_states(robot, n_states, seed)
    cond = max(_cond(robot, s.q) for s in states)
    m_max = max(float(np.abs(robot.mass_matrix(s.q)).max()) for s in states)
    g_max = max(float(np.linalg.norm(robot.gravity_torque(s.q))) for s in states)
    return (
        f"conditioning over {n_states} states: cond(M) up to {cond:.3g}, max |M| {m_max:.3g} [kg m^2 or kg], "
        f"|g(q)| up to {g_max:.3g} [N m or N]; forward-dynamics and energy tolerances scale with cond(M)"
    )


def _check_joint_parameters(robot: RobotModel, states: list[_State]) -> CheckResult:
    """Position limits with lower > upper, and a negative damping, friction,
    effort or velocity limit: values the URDF parser takes as given."""
    del states
    m = robot.model
    lo, hi = np.array(m.lowerPositionLimit), np.array(m.upperPositionLimit)
    found: list[str] = []
    for name, j in zip(list(m.names)[1:], list(m.joints)[1:], strict=True):
        if j.nq == j.nv:
            sq = slice(j.idx_q, j.idx_q + j.nq)
            bad = np.isfinite(lo[sq]) & np.isfinite(hi[sq]) & (lo[sq] > hi[sq])
            if bad.any():
                k = int(np.argmax(bad))
                found.append(f"joint {name!r}: lower {lo[sq][k]:g} > upper {hi[sq][k]:g}")
        sv = slice(j.idx_v, j.idx_v + j.nv)
        for what, values in (
            ("damping", m.damping),
            ("friction", m.friction),
            ("effort limit", m.effortLimit),
            ("velocity limit", m.velocityLimit),
        ):
            x = np.array(values)[sv]
            if np.any(x < 0):
                found.append(f"joint {name!r}: {what} {float(x[np.argmax(x < 0)]):g} < 0")
    detail = "position limits lower <= upper; damping, friction, effort and velocity limits >= 0"
    if found:
        more = f" (and {len(found) - 3} more)" if len(found) > 3 else ""
        detail = "; ".join(found[:3]) + more
    return CheckResult("joint_parameters", not found, float(len(found)), 0.0, detail)


_CHECKS: tuple[tuple[str, Callable[[RobotModel, list[_State]], CheckResult], bool], ...] = (
    # (name, function, needs an invertible M)
    ("joint_parameters", _check_joint_parameters, False),
    ("inertias_physical", _check_inertias, False),
    ("mass_matrix_symmetric", _check_symmetric, False),
    ("crba_equals_rnea_columns", _check_crba, False),
    ("mass_matrix_positive_definite", _check_positive_definite, False),
    ("rnea_equals_M_a_plus_nle", _check_rnea, False),
    ("coriolis_matrix_consistent", _check_coriolis, False),
    ("forward_inverts_inverse", _check_forward_inverse, True),
    ("wrench_torque_equals_JT_w", _check_wrench, False),
    ("mdot_minus_2c_skew", _check_skew, False),
    ("jacobian_finite_difference", _check_jacobian, False),
    ("gravity_potential_gradient", _check_gravity, False),
    ("kinetic_energy_equals_vMv", _check_kinetic, False),
    ("integrate_difference_round_trip", _check_round_trip, False),
    ("energy_conservation", _check_energy, True),
)

#: Names of the checks :func:`run_identity_checks` runs, in order.
CHECK_NAMES = tuple(name for name, _, _ in _CHECKS)


def run_identity_checks(robot: RobotModel, n_states: int = 20, seed: int = 0) -> list[CheckResult]:
    """Run every identity check at ``n_states`` random states (seeded by ``seed``).

    Never raises for a bad model: a check that raises, or finds non-finite
    numbers, is returned with ``passed=False`` and the reason in ``detail``.
    The checks that need M(q)^-1 (forward dynamics, energy) are not run when M
    is not positive definite; they are reported as failed, "not run".

    Args:
        robot: the model to check; it is not modified.
        n_states: number of random states (>= 1).
        seed: seed of the random states.
    """
    if n_states < 1:
        raise InputError(f"n_states must be >= 1, got {n_states}")
    states = _random_states(robot, n_states, seed)
    results: list[CheckResult] = []
    invertible = True
    for name, check, needs_inverse in _CHECKS:
        if needs_inverse and not invertible:
            results.append(CheckResult(name, False, math.nan, math.nan, "not run: M(q) is not positive definite"))
            continue
        t0 = time.perf_counter()
        try:
            with np.errstate(all="ignore"):
                result = check(robot, states)
        except Exception as err:  # report, never crash: the model may be broken
            result = CheckResult(name, False, math.nan, math.nan, f"raised {type(err).__name__}: {err}")
        result = dataclasses.replace(result, seconds=time.perf_counter() - t0)
        if name == "mass_matrix_positive_definite":
            invertible = result.passed
        results.append(result)
    return results


def format_report(results: list[CheckResult]) -> str:
    """The results as a text table, one line per check (status, name, value,
    bound, seconds, detail), a verdict line and the slowest check."""
    width = max((len(r.name) for r in results), default=10)
    lines = []
    for r in results:
        status = "PASS" if r.passed else "FAIL"
        op = "<=" if r.bound == "max" else ">"
        value = f"{r.worst_error:10.3e} {op} {r.tolerance:<9.3g}"
        lines.append(f"{status}  {r.name:<{width}}  {value} {r.seconds:6.2f} s  {r.detail}")
    failed = sum(not r.passed for r in results)
    lines.append(f"{len(results) - failed} of {len(results)} checks passed" + (f"; {failed} FAILED" if failed else ""))
    if results:
        slow = max(results, key=lambda r: r.seconds)
        lines.append(f"slowest check: {slow.name} {slow.seconds:.2f} s")
    return "\n".join(lines)
