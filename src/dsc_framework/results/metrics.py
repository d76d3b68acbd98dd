r"""Metrics: pure functions of a :class:`SimulationResult`.

All are taken at the control ticks (SCENARIO.md). ``after`` [s] restricts a
metric to ticks with t >= after: :func:`summary` reports each figure over the
whole run and over the steady part after the initial transient window
(our choice of window: 0.2 s, ``[metrics] transient``; with the on-reference
start the transient is the filter's and the controllers' first reaction).

* RMS and max joint error per joint [rad]
* max tip error [m] (distance of each tool frame from its reference)
* peak torque per joint [N m]
* total variation of the torque per joint, sum_k |u_k+1 - u_k| [N m] (chattering)
* control energy, sum_k |u_k|^2 dt [N^2 m^2 s]
* max friction use |F_s| / (mu F_i) over the held part of the run (> 1: slip)
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .result import SimulationResult

__all__ = [
    "joint_error",
    "rms_joint_error",
    "max_joint_error",
    "max_tip_error",
    "peak_torque",
    "torque_total_variation",
    "control_energy",
    "max_friction_use",
    "slip_ticks",
    "summary",
]


def _mask(result: SimulationResult, after: float) -> np.ndarray:
    return result.t >= after - 1e-12


def joint_error(result: SimulationResult) -> np.ndarray:
    """q - q_ref [rad], shape (N, nv): on the configuration manifold for robots
    with continuous or free joints (``SimulationResult.joint_error``)."""
    return result.joint_error


def rms_joint_error(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Root-mean-square joint error per joint [rad]."""
    e = joint_error(result)[_mask(result, after)]
    return np.sqrt(np.mean(e * e, axis=0))


def max_joint_error(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Largest |q - q_ref| per joint [rad]."""
    return np.max(np.abs(joint_error(result)[_mask(result, after)]), axis=0)


def max_tip_error(result: SimulationResult, after: float = 0.0) -> float:
    """Largest distance of any tool frame from its reference [m] (NaN without task references)."""
    err = result.tip_error[_mask(result, after)]
    return float(np.nanmax(err)) if err.size and np.any(np.isfinite(err)) else float("nan")


def peak_torque(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Largest |u| per joint [N m]."""
    return np.max(np.abs(result.tau[_mask(result, after)]), axis=0)


def torque_total_variation(result: SimulationResult, after: float = 0.0) -> np.ndarray:
    """Total variation sum_k |u_{k+1} - u_k| per joint [N m]: large when the torque chatters."""
    u = result.tau[_mask(result, after)]
    return np.sum(np.abs(np.diff(u, axis=0)), axis=0)


def control_energy(result: SimulationResult, after: float = 0.0) -> float:
    """sum_k |u_k|^2 dt [N^2 m^2 s] (the torque held over each period)."""
    u = result.tau[_mask(result, after)][:-1]
    return float(np.sum(u * u) * result.dt)


def max_friction_use(result: SimulationResult, after: float = 0.0) -> float:
    """Largest friction use of either contact while the load is held (0 if never held)."""
    m = _mask(result, after) & result.grasp_active
    return float(np.max(result.friction_use[m])) if np.any(m) else 0.0


def slip_ticks(result: SimulationResult, tol: float = 1e-9) -> np.ndarray:
    """Tick times [s] where a contact's friction use exceeds 1 + tol (the grasp would slip)."""
    m = result.grasp_active & np.any(result.friction_use > 1.0 + tol, axis=1)
    return result.t[m]


def summary(result: SimulationResult, transient: float = 0.2) -> dict[str, Any]:
    """The figures of metrics.json for one run, over the whole run and after ``transient`` [s]."""

    def figures(after: float) -> dict[str, Any]:
        return {
            "max_joint_error_rad": max_joint_error(result, after).tolist(),
            "rms_joint_error_rad": rms_joint_error(result, after).tolist(),
            "max_tip_error_m": max_tip_error(result, after),
            "peak_torque_Nm": peak_torque(result, after).tolist(),
            "torque_total_variation_Nm": torque_total_variation(result, after).tolist(),
            "control_energy": control_energy(result, after),
            "max_friction_use": max_friction_use(result, after),
        }

    out = figures(0.0)
    out["slip_ticks"] = int(slip_ticks(result).size)
    out["wall_time_s"] = float(result.meta.get("wall_time_s", float("nan")))
    # A run shorter than the window: the window shrinks to leave the last half of the run (reported).
    window = transient if transient < float(result.t[-1]) else 0.5 * float(result.t[-1])
    out["after_transient"] = {"window_s": window, **figures(window)}
    return out
