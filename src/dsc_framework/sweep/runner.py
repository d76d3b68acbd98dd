"""One run, in a worker: :func:`execute_run` turns a run's settings into
its status and metric columns (the base scenario prepared once per process,
or received prepared from the sweep's process);
:func:`simulate_run` gives the run's whole :class:`SimulationResult` (for
studies that need more than the metric columns)."""

from __future__ import annotations

import pickle
import time
from dataclasses import replace

from ..config import DisturbanceSection, Prepared, Scenario, prepare, run
from ..errors import DSCError
from ..results.metrics import summary_record as metrics_summary
from ..results.result import SimulationResult
from .results import clean_field
from .runs import RunSpec, canonical_json

__all__ = ["execute_run", "execute_runs", "simulate_run"]

_PREPARED: dict[str, Prepared] = {}


def _prepared(base: Scenario, shipped: bytes | None = None) -> Prepared:
    """The base scenario prepared once per worker process (references tabulated):
    ``shipped`` (the sweep process's, pickled) when it is this base's, else prepared here."""
    key = canonical_json(base.to_dict())
    if key not in _PREPARED:
        _PREPARED.clear()
        received = pickle.loads(shipped) if shipped is not None else None  # noqa: S301 - our own parent's
        if isinstance(received, Prepared) and canonical_json(received.scenario.to_dict()) == key:
            _PREPARED[key] = received
        else:
            _PREPARED[key] = prepare(base)
    return _PREPARED[key]


def simulate_run(base: Scenario, spec: RunSpec, shipped: bytes | None = None) -> tuple[SimulationResult, Scenario]:
    """The result of one sweep run and the run's scenario (the base with the
    run's controller, gains and disturbance; its plant is ``spec.plant()``).
    A divergence is returned (``meta["success"]`` False), not raised.
    ``shipped``: the base prepared, pickled (:func:`execute_runs`)."""
    prepared = _prepared(base, shipped)
    ctrl = spec.controller
    spec_class, _ = prepared.scenario.controllers.spec(ctrl)
    scn = prepared.scenario.with_options(
        controllers={"run": (ctrl,), "settings": {ctrl: {"class": spec_class, **spec.gains}}},
        disturbance=DisturbanceSection.from_dict(spec.disturbance),
    )
    result = run(replace(prepared, scenario=scn), ctrl, plant=spec.plant(), on_failure="return")
    return result, scn


def execute_run(base: Scenario, spec: RunSpec, shipped: bytes | None = None) -> dict[str, str]:
    """Run one sweep run and return its status and metric columns (as text).

    Never raises for a run's own failure: a divergence or :class:`DSCError` is
    status "failed" with the message, any other exception status "error".
    """
    t0 = time.perf_counter()
    row = {"status": "ok", "message": ""}
    try:
        result, scn = simulate_run(base, spec, shipped)
        if not result.meta.get("success", True):
            row.update(
                status="failed",
                message=clean_field(result.meta.get("message", "diverged")),
                diverged_at_s=repr(float(result.t[-1])),
            )
        else:
            m = metrics_summary(result, scn.metrics.transient)
            steady = m["after_transient"]
            row.update(
                {
                    "max_joint_error_rad": repr(max(m["max_joint_error_rad"])),
                    "rms_joint_error_rad": repr(max(m["rms_joint_error_rad"])),
                    "max_tip_error_m": repr(m["max_tip_error_m"]),
                    "peak_torque_Nm": repr(max(m["peak_torque_Nm"])),
                    "torque_tv_Nm": repr(float(sum(m["torque_total_variation_Nm"]))),
                    "control_energy": repr(m["control_energy"]),
                    "max_friction_use": repr(m["max_friction_use"]),
                    "slip_ticks": str(m["slip_ticks"]),
                    "steady_max_tip_error_m": repr(steady["max_tip_error_m"]),
                    "steady_rms_joint_error_rad": repr(max(steady["rms_joint_error_rad"])),
                    "steady_torque_tv_Nm": repr(float(sum(steady["torque_total_variation_Nm"]))),
                }
            )
    except DSCError as e:
        row.update(status="failed", message=clean_field(f"{type(e).__name__}: {e}"))
    except Exception as e:  # a bug, not the run's physics: recorded, the sweep goes on
        row.update(status="error", message=clean_field(f"{type(e).__name__}: {e}"))
    row["wall_time_s"] = repr(time.perf_counter() - t0)
    return row


def execute_runs(base: Scenario, specs: list[RunSpec], shipped: bytes | None = None) -> list[dict[str, str]]:
    """:func:`execute_run` for several runs in one call (a worker's batch: one
    round trip to the worker for them all), their rows in the same order.
    ``shipped``: the base scenario prepared by the sweep's process, pickled
    (``pickle.dumps(sweep.prepared)``), used by a worker that has not prepared
    it yet instead of preparing it again (our choice: a worker's first batch
    then costs its runs alone)."""
    return [execute_run(base, spec, shipped) for spec in specs]
