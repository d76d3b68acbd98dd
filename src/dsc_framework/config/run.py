"""Running one controller on a prepared scenario (:func:`run`), with the
plant the scenario's ``[plant]`` section (or a sweep run) perturbs."""

from __future__ import annotations

import warnings
from dataclasses import asdict
from typing import Any

import numpy as np

from ..control import Controller
from ..errors import RunFailedWarning, SettingError, TrackingLostWarning
from ..model.robot import RobotModel
from ..physics.grasp import FrictionGrasp
from ..physics.perturb import perturb_load, perturbed_model
from ..results.metrics import tracking_lost
from ..results.result import SimulationResult
from ..simulation.loop import Plant, simulate
from .build import build_controller, build_controller_class, build_disturbance, check_plant, scenario_error
from .prepare import Prepared, resolve_substeps
from .sections import PlantSection, plain
from .tomlpos import config_error

__all__ = ["plant_of", "run"]


def plant_of(prepared: Prepared, plant: PlantSection) -> tuple[RobotModel | None, FrictionGrasp | None]:
    """The plant's perturbed robot and load for ``plant`` (None where nominal).

    The perturbation applies to the prepared URDF (locked joints fixed); the
    controller keeps the nominal model and load."""
    scn = prepared.scenario
    pert = plant.perturbation()
    model = None
    if not pert.is_identity():
        try:
            check_plant(plant, prepared.urdf_text)
        except SettingError as e:
            raise config_error(scn.source, e) from None
        model = perturbed_model(prepared.urdf_text, pert, gravity=prepared.model.gravity.tolist())
        if np.any(prepared.model.armature):  # the URDF text has no armature: the nominal one carries over
            names = prepared.model.joint_names
            model = model.with_armature(
                {n: prepared.model.armature[prepared.model.joint_velocity_slice(n)].tolist() for n in names}
            )
    grasp = None
    if plant.load_mass_factor != 1.0 or plant.load_mu_factor != 1.0:
        if prepared.grasp is None:
            key = "load_mass_factor" if plant.load_mass_factor != 1.0 else "load_mu_factor"
            raise scenario_error(scn, ("plant", key), f"plant: {key} needs a load, and the scenario carries none")
        grasp = perturb_load(prepared.grasp, mass_factor=plant.load_mass_factor, mu_factor=plant.load_mu_factor)
    return model, grasp


def run(
    prepared: Prepared,
    controller: str | Controller | type[Controller],
    *,
    plant: PlantSection | None = None,
    on_failure: str = "return",
    progress: Any = None,
    engine: str | None = None,
) -> SimulationResult:
    """Simulate one controller on a prepared scenario.

    ``controller``: a name of the scenario's ``[controllers]`` (or a registry
    name), a :class:`Controller` built for ``prepared.model``, or a Controller
    subclass (built for ``prepared.model`` with the gains of the scenario's
    table of that class, else its defaults). ``plant``:
    the plant's model mismatch (default: the scenario's ``[plant]``); the
    controller always uses the nominal model and load. ``engine``: as
    :func:`dsc_framework.simulation.simulate` ("auto", "native", "python").

    A run that fails (it diverged, the controller raised or returned a bad
    torque, the plant's solve failed) is a result: with ``on_failure =
    "return"`` (the default) it comes back truncated, ``success = False``, its
    ``message`` and ``meta["failure"]``, and one :class:`RunFailedWarning` says
    so; ``"raise"`` raises the failure instead. A run that loses its track
    (:func:`~dsc_framework.results.metrics.tracking_lost` with the scenario's
    ``[metrics]`` bounds, kept in ``meta["tracking_bounds"]``) warns once
    (:class:`TrackingLostWarning`).
    """
    scn = prepared.scenario
    model = prepared.model
    if isinstance(controller, str):
        ctrl = build_controller(scn, controller, model.copy())  # its own model: it cannot change the plant's
    elif isinstance(controller, Controller):
        ctrl = controller
    elif isinstance(controller, type) and issubclass(controller, Controller):
        ctrl = build_controller_class(scn, controller, model.copy())
    else:
        raise SettingError(
            ("controllers",),
            f"must be a controller name, a Controller subclass or instance, got {controller!r}",
            value=controller,
        )
    disturbance = build_disturbance(scn, model)
    plant_model, plant_grasp = plant_of(prepared, scn.plant if plant is None else plant)
    sim = scn.simulation
    sim_plant = Plant(
        plant_model or model,
        plant_grasp or prepared.grasp,
        disturbance,
        sim.plant_load,
        torque_limit=prepared.torque_limit,
        contact=(
            {
                **({} if sim.contact_step is None else {"step": sim.contact_step}),
                **({} if sim.contact_stick_step is None else {"stick_step": sim.contact_stick_step}),
                **scn.contact.plant_settings(),
            }
            if sim.plant_load == "contact"
            else None
        ),
    )
    substeps = prepared.substeps
    if plant_model is not None and sim.substeps == "auto":  # a perturbed plant may be stiffer
        substeps = max(substeps, resolve_substeps(scn, plant_model, prepared.reference))
    robot_meta: dict[str, Any] = {"urdf": prepared.urdf_text}
    if np.any(model.armature):
        robot_meta["armature"] = model.armature.tolist()
    if prepared.locked:
        robot_meta["locked"] = {k: v.tolist() for k, v in prepared.locked.items()}
    meta: dict[str, Any] = {
        "scenario": scn.to_dict(),
        "disturbance": disturbance.describe(),
        "robot": robot_meta,
        "tracking_bounds": scn.metrics.tracking_bounds(),
    }
    # The run's name: the [controllers] run entry ("smc_tuned"), where meta["controller"] is its class's ("smc").
    meta["run"] = controller if isinstance(controller, str) else ctrl.name
    if plant is not None:
        meta["plant"] = plain(asdict(plant))
    if prepared.torque_limit is not None:
        meta["torque_limit_Nm"] = prepared.torque_limit.tolist()
    result = simulate(
        sim_plant,
        ctrl,
        prepared.reference,
        prepared.q0,
        prepared.v0,
        tool_frames=list(scn.robot.tool_frames),
        substeps=substeps,
        on_failure=on_failure,
        meta=meta,
        progress=progress,
        expected_grasp=prepared.grasp,
        engine=engine,
    )
    _tell_outcome(result)
    return result


def _tell_outcome(result: SimulationResult) -> None:
    """One warning when a run failed or lost its track."""
    if not result.success:
        warnings.warn(RunFailedWarning(result.message), stacklevel=3)
        return
    lost = tracking_lost(result, **_bound_arguments(result))
    if lost:
        where = f"joint {lost['joint']!r}" if "joint" in lost else f"tool frame {lost['frame']!r}"
        unit, scale = ("rad", 1.0) if "joint" in lost else ("mm", 1e3)
        warnings.warn(
            TrackingLostWarning(
                f"lost the track at t = {lost['time']:.3f} s: {where} is {scale * lost['error']:.4g} {unit} off its "
                f"reference (bound {scale * lost['bound']:.4g} {unit}; [metrics] lost_joint_error, lost_tip_error)",
                lost,
            ),
            stacklevel=3,
        )


def _bound_arguments(result: SimulationResult) -> dict[str, float]:
    b = result.meta["tracking_bounds"]
    return {"joint_bound": b["joint_error_rad"], "tip_bound": b["tip_error_m"]}
