r"""Defaults derived from the model: what a scenario leaves out, filled in from
the robot it runs, in one place (ARCHITECTURE idea 4). docs/defaults.md states
every rule with the measurement that chose it.

:func:`derive` looks at the controlled model along the run's reference (the
configurations the run passes through, sampled) and returns
:class:`DerivedDefaults`: the disturbance's size per joint, every gain of every
built-in controller the scenario runs and does not set, and the joints too fast
for the control rate; :func:`complete` writes them into the scenario, so that a
prepared scenario states every value it runs with (``dsc-sim run
--write-scenario`` saves it; the paper's scenario states its own, so nothing is
derived for it and its numbers never move).

The rules (all ours):

* **Disturbance** (a size option the ``[disturbance]`` table leaves out): per
  joint, sized by the acceleration it causes, not by its torque. With ``T_ij =
  max_q |M(q)^-1|_ij P_j`` (``P_j`` the kind's peak over the run at size 1), the
  sizes ``s`` keep the bound ``sum_j T_ij s_j`` of ``|M^-1 W|_i`` at or below
  :data:`DISTURBANCE_ACCELERATION` (10 rad/s^2) on every joint and every sampled
  configuration: start from the diagonal ``s_j = A / T_jj`` and scale each
  joint's size by the tightest bound it feeds, until no size can grow. Where the
  URDF gives an effort limit, ``s_j P_j`` stays below
  :data:`DISTURBANCE_EFFORT_FRACTION` (10 %) of it. Sizes are rounded down to
  three significant digits.
* **dsc**: ``c1 = c2 = min(50, 0.05 / dt)`` [1/s] (Table 1's 50 at 1 kHz; at
  most 5 % of the control rate), ``tau_f = max(0.005, 2.5 dt)`` [s] (forward
  Euler needs dt < 2 tau_f). **ctc**: ``kp = c1 c2``, ``kd = c1 + c2`` (the
  DSC's error dynamics without its filter). **rbf_dsc**: the DSC's surface gains
  and the network's own (``gamma`` 500, ``sigma`` 0.01, 9 nodes, span 2, width 4).
* **smc**: ``lam = 10`` [1/s] (Table 1), ``k_j = max(50, 2 D_j)`` [rad/s^2]
  with ``D_j`` the bound of the scenario's disturbance's acceleration at joint j
  (so the switching rejects it twice over), and the boundary layer ``phi_j = 2
  k_j dt`` [rad/s]: the sampled layer's loop gain ``k dt / phi`` is 0.5, so the
  switching neither chatters nor flips sign from tick to tick.
* **Lost tracking** (``[metrics] lost_tip_error`` left out): a tool frame has
  lost its track once its error grows :data:`LOST_TIP_REACH` (10 %) of its
  chain's reach beyond its first-tick error (the reach: the sum of the distances
  between the chain's joints and to the frame,
  :func:`~dsc_framework.references.chain_reach`); the longest chain's sets the
  bound. A joint's bound, 0.2 rad, is not derived: at a lever of half the reach
  it is the same distance.
* **adaptive**: ``lam = 20`` [1/s], ``kd_j = 20 M_j`` [N m s/rad] with ``M_j =
  1 / max_q (M^-1)_jj`` the joint's smallest effective inertia (the torque gain
  follows the inertia: ``kd dt / M`` stays 0.02 on every joint), ``gamma = 0.01``.

A controller given by "module:Class" keeps its own defaults. A joint too fast
for the control rate (:func:`~dsc_framework.simulation.numerics.fast_joints`)
is reported, not changed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..control import CONTROLLERS
from ..model.robot import RobotModel
from ..physics.disturbance import DISTURBANCES, make_disturbance
from ..references import chain_reach
from ..results.metrics import LOST_JOINT_ERROR, LOST_TIP_ERROR
from ..simulation.numerics import FastJoint, fast_joints, velocity_joint_names
from .sections import ControllersSection, DisturbanceSection, Scenario

__all__ = [
    "ADAPTIVE_GAMMA",
    "ADAPTIVE_KD_RATE",
    "DISTURBANCE_ACCELERATION",
    "DISTURBANCE_EFFORT_FRACTION",
    "DerivedDefaults",
    "LOST_TIP_REACH",
    "SMC_K_FLOOR",
    "SMC_K_MARGIN",
    "SMC_LAYER",
    "acceleration_bound",
    "complete",
    "derive",
    "derived_gains",
    "disturbance_sizes",
]

#: The bound on the derived disturbance's joint accelerations |M^-1 W| [rad/s^2] (our
#: choice: the DSC and the CTC hold it to about A / (c1 c2) = 4 mrad, the SMC's k rejects it 5 times over).
DISTURBANCE_ACCELERATION = 10.0
#: The derived disturbance's largest torque, as a share of a joint's URDF effort limit (our choice).
DISTURBANCE_EFFORT_FRACTION = 0.1
#: A tool frame's lost-tracking bound, as a share of its chain's reach (our choice: 10 %; the
#: paper's arm, 2.4 m: 0.24 m; a UR3, 0.5 m: 5 cm).
LOST_TIP_REACH = 0.1
#: The SMC's smallest switching gain [rad/s^2] (our choice: it also covers the model's and load's errors).
SMC_K_FLOOR = 50.0
#: The SMC's switching gain over the disturbance's acceleration bound (our choice).
SMC_K_MARGIN = 2.0
#: The SMC's boundary layer in ticks of the switching gain: phi = SMC_LAYER k dt (our choice).
SMC_LAYER = 2.0
#: The adaptive controller's K_D over each joint's effective inertia [1/s] (our choice).
ADAPTIVE_KD_RATE = 20.0
#: The adaptive controller's adaptation gain (our choice; 5 drives light links' estimates away).
ADAPTIVE_GAMMA = 0.01
#: The DSC's surface gain [1/s] at or below 5 % of the control rate (Table 1's 50 at 1 kHz).
DSC_GAIN = 50.0
DSC_GAIN_PER_RATE = 0.05
#: The DSC's filter time constant [s] (ours: 0.005), at least 2.5 control periods.
DSC_TAU_F = 0.005
DSC_TAU_F_PERIODS = 2.5


@dataclass(frozen=True)
class DerivedDefaults:
    """What :func:`derive` filled in.

    Attributes:
        disturbance: the disturbance options derived (its size option), empty when the scenario gave it.
        gains: controller name -> the gains derived (only those its table leaves out).
        metrics: the ``[metrics]`` settings derived (``lost_tip_error``), empty when given.
        acceleration_bound: per joint velocity, the bound of the scenario's disturbance's
            |M^-1 W| [rad/s^2] over the sampled configurations (derived or given disturbance).
        fast_joints: the joints too fast for the control rate.
        effective_inertia: per joint velocity, 1 / max (M^-1)_jj [kg m^2 or kg].
        joint_names: the joint owning each velocity coordinate.
    """

    disturbance: dict[str, Any] = field(default_factory=dict)
    gains: dict[str, dict[str, Any]] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    acceleration_bound: np.ndarray = field(default_factory=lambda: np.zeros(0))
    fast_joints: tuple[FastJoint, ...] = ()
    effective_inertia: np.ndarray = field(default_factory=lambda: np.zeros(0))
    joint_names: tuple[str, ...] = ()

    @property
    def empty(self) -> bool:
        """Nothing was derived."""
        return not self.disturbance and not self.gains and not self.metrics

    def lines(self, kind: str = "") -> list[str]:
        """The choices, one short line each (printed once per run)."""
        out = []
        if self.disturbance:
            (key, value), *_ = self.disturbance.items()
            bound = float(np.max(self.acceleration_bound)) if self.acceleration_bound.size else 0.0
            out.append(
                f"disturbance {kind} {key} per joint {_short(value)}: |M^-1 W| <= {bound:.3g} rad/s^2 "
                f"(at most {DISTURBANCE_ACCELERATION:g} rad/s^2 and {100 * DISTURBANCE_EFFORT_FRACTION:g} % "
                "of an effort limit, along the reference)"
            )
        for name, gains in self.gains.items():
            out.append(f"{name}: " + ", ".join(f"{k} = {_short(v)}" for k, v in gains.items()))
        if "lost_tip_error" in self.metrics:
            out.append(
                f"lost track: a tool frame {self.metrics['lost_tip_error']:.3g} m further off than at the start "
                f"({100 * LOST_TIP_REACH:g} % of its chain's reach), a joint {LOST_JOINT_ERROR:g} rad"
            )
        return out


def _short(value: Any) -> str:
    """A gain or size as short text (3 significant digits)."""
    if isinstance(value, (list, tuple, np.ndarray)):
        return "[" + ", ".join(f"{float(x):.3g}" for x in value) + "]"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def _round_down(x: np.ndarray, digits: int = 3) -> np.ndarray:
    """Each value rounded down to ``digits`` significant digits (0 stays 0)."""
    out = np.zeros_like(x)
    for i, v in enumerate(x):
        if v > 0 and math.isfinite(v):
            e = math.floor(math.log10(v)) - (digits - 1)
            out[i] = math.floor(v / 10.0**e * (1 + 1e-12)) * 10.0**e
            out[i] = float(f"{out[i]:.{digits}g}")  # no binary tail in the written file
    return out


def _inverse_mass_bounds(model: RobotModel, configurations: Sequence[np.ndarray]) -> np.ndarray:
    """max over the configurations of |M(q)^-1|, entry by entry (nv x nv)."""
    out = np.zeros((model.nv, model.nv))
    for q in configurations:
        out = np.maximum(out, np.abs(model.minverse(np.asarray(q, dtype=float))))
    return out


def _unit_peaks(kind: str, nv: int, options: dict[str, Any], size: str, t: np.ndarray) -> np.ndarray:
    """Per joint, the largest |W_j(t)| over the ticks ``t`` of the kind at size 1."""
    unit = make_disturbance(kind, nv, **{**options, size: 1.0})
    peaks = np.zeros(nv)
    for start in range(0, t.size, 20000):  # bounded memory on long runs
        peaks = np.maximum(peaks, np.max(np.abs(unit.sample(t[start : start + 20000])), axis=0))
    return peaks


def disturbance_sizes(inverse_mass: np.ndarray, peaks: np.ndarray, effort: np.ndarray | None = None) -> np.ndarray:
    r"""The per-joint sizes of the module docstring's rule.

    Args:
        inverse_mass: max |M^-1| entry by entry over the configurations (nv x nv).
        peaks: the disturbance's per-joint peak at size 1 (nv).
        effort: the URDF's effort limits (nv; <= 0 or non-finite: none).

    Returns:
        sizes s (nv) with ``inverse_mass @ (s * peaks) <= DISTURBANCE_ACCELERATION``
        on every joint (and ``s * peaks <= DISTURBANCE_EFFORT_FRACTION * effort``).
    """
    A = DISTURBANCE_ACCELERATION
    T = inverse_mass * peaks[None, :]
    diag = np.diag(T)
    s = np.where(diag > 0, A / np.where(diag > 0, diag, 1.0), 0.0)
    for _ in range(200):
        load = T @ s
        contrib = T * s[None, :]
        ratio = np.where(load > 0, A / np.where(load > 0, load, 1.0), np.inf)
        # each joint's size scales by the tightest bound among the joints it feeds (>= 1e-9 of A)
        feeds = contrib >= 1e-9 * A
        f = np.array([np.min(ratio[feeds[:, j]]) if feeds[:, j].any() else 1.0 for j in range(s.size)])
        s = s * f
        if np.max(np.abs(f - 1.0)) < 1e-12:
            break
    if effort is not None:
        ok = np.isfinite(effort) & (effort > 0) & (peaks > 0)
        cap = np.where(
            ok, DISTURBANCE_EFFORT_FRACTION * np.where(ok, effort, 0.0) / np.where(peaks > 0, peaks, 1.0), np.inf
        )
        s = np.minimum(s, cap)
    return _round_down(s)


def acceleration_bound(inverse_mass: np.ndarray, peak_torque: np.ndarray) -> np.ndarray:
    """The bound ``sum_j |M^-1|_ij |W_j|`` [rad/s^2] per joint of a disturbance whose
    per-joint peak torques are ``peak_torque`` [N m]."""
    return inverse_mass @ np.abs(peak_torque)


def _as_gain(values: np.ndarray) -> float | list[float]:
    """A per-joint gain as plain data: one number when all are equal."""
    vals = [float(x) for x in values]
    return vals[0] if all(v == vals[0] for v in vals) else vals


def _sig(x: float, digits: int = 3) -> float:
    """x to ``digits`` significant digits (readable gains in a written scenario)."""
    return float(f"{x:.{digits}g}")


def derived_gains(
    spec: str, given: dict[str, Any], dt: float, effective_inertia: np.ndarray, bound: np.ndarray
) -> dict[str, Any]:
    """Every gain of the built-in controller ``spec`` by the module docstring's
    rules (the given ones used where a rule needs them, e.g. the SMC's ``phi``
    from a given ``k``), or {} for another controller."""
    rate_gain = min(DSC_GAIN, DSC_GAIN_PER_RATE / dt)
    surface = {
        "c1": rate_gain,
        "c2": rate_gain,
        "tau_f": max(DSC_TAU_F, DSC_TAU_F_PERIODS * dt),
        "discretization": "euler",
    }
    if spec == "dsc":
        return surface
    if spec == "ctc":
        return {"kp": rate_gain * rate_gain, "kd": 2.0 * rate_gain}
    if spec == "smc":
        k = np.array([_sig(max(SMC_K_FLOOR, SMC_K_MARGIN * b)) for b in bound])
        if "k" in given:
            k = np.broadcast_to(np.asarray(given["k"], dtype=float), k.shape)
        phi = np.array([_sig(SMC_LAYER * x * dt) for x in k])
        return {"lam": 10.0, "k": _as_gain(k), "phi": _as_gain(phi)}
    if spec == "adaptive":
        kd = np.array([_sig(ADAPTIVE_KD_RATE * m) for m in effective_inertia])
        return {"lam": 20.0, "kd": _as_gain(kd), "gamma": ADAPTIVE_GAMMA}
    if spec == "rbf_dsc":
        own = {k: v for k, v in CONTROLLERS["rbf_dsc"].defaults.items() if k not in surface}
        return {**own, **surface}
    return {}


def derive(scn: Scenario, model: RobotModel, configurations: Sequence[np.ndarray], t: np.ndarray) -> DerivedDefaults:
    """The defaults ``scn`` leaves out, for the controlled ``model`` along the
    reference ``configurations`` (sampled) with the run's ticks ``t`` [s]."""
    dt = 1.0 / scn.simulation.control_rate
    configurations = list(configurations) or [model.neutral()]
    inv = _inverse_mass_bounds(model, configurations)
    m_eff = 1.0 / np.maximum(np.diag(inv), 1e-300)
    d = scn.disturbance
    size = getattr(DISTURBANCES[d.kind], "size_option", None)
    derived_dist: dict[str, Any] = {}
    options = dict(d.options)
    if size is not None and size not in options and "relative_to" not in options:
        peaks = _unit_peaks(d.kind, model.nv, options, size, t)
        sizes = disturbance_sizes(inv, peaks, model.effort_limits)
        derived_dist = {size: _as_gain(sizes)}
        options.update(derived_dist)
    dist = make_disturbance(d.kind, model, **options)
    peak_torque = np.zeros(model.nv)
    for start in range(0, t.size, 20000):
        peak_torque = np.maximum(peak_torque, np.max(np.abs(dist.sample(t[start : start + 20000])), axis=0))
    bound = acceleration_bound(inv, peak_torque)
    gains: dict[str, dict[str, Any]] = {}
    for name in scn.controllers.run:
        spec, given = scn.controllers.spec(name)
        if spec not in CONTROLLERS or ":" in spec:
            continue
        every = derived_gains(spec, given, dt, m_eff, bound)
        missing = {k: v for k, v in every.items() if k not in given}
        if missing:
            gains[name] = missing
    metrics: dict[str, float] = {}
    if scn.metrics.lost_tip_error is None:
        reach = max((chain_reach(model, f)[2] for f in scn.robot.tool_frames), default=0.0)
        metrics["lost_tip_error"] = _sig(LOST_TIP_REACH * reach) if reach > 0 else LOST_TIP_ERROR
    return DerivedDefaults(
        disturbance=derived_dist,
        gains=gains,
        metrics=metrics,
        acceleration_bound=bound,
        fast_joints=tuple(fast_joints(model, dt, configurations)),
        effective_inertia=m_eff,
        joint_names=tuple(velocity_joint_names(model)),
    )


def complete(scn: Scenario, derived: DerivedDefaults) -> Scenario:
    """``scn`` with the derived values written in (the same object when nothing was derived)."""
    if derived.empty:
        return scn
    changes: dict[str, Any] = {}
    if derived.disturbance:
        d = scn.disturbance
        changes["disturbance"] = DisturbanceSection(d.kind, {**d.options, **derived.disturbance})
    if derived.gains:
        settings = {k: dict(v) for k, v in scn.controllers.settings.items()}
        for name, gains in derived.gains.items():
            settings[name] = {**settings.get(name, {}), **gains}
        changes["controllers"] = ControllersSection(run=scn.controllers.run, settings=settings)
    if derived.metrics:
        changes["metrics"] = derived.metrics
    return scn.with_options(**changes)
