"""Running one controller on a prepared scenario (:func:`run`), with the
plant the scenario's ``[plant]`` section (or a sweep run) perturbs."""

from __future__ import annotations

from dataclasses import asdict
from typing import Any

import numpy as np

from ..control import Controller
from ..errors import SettingError
from ..model.robot import RobotModel
from ..physics.grasp import FrictionGrasp
from ..physics.perturb import perturb_load, perturbed_model
from ..results.result import SimulationResult
from ..simulation.loop import Plant, simulate
from .build import build_controller, build_disturbance, check_plant, scenario_error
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
    controller: str | Controller,
    *,
    plant: PlantSection | None = None,
    on_divergence: str = "raise",
    progress: Any = None,
    engine: str | None = None,
) -> SimulationResult:
    """Simulate one controller on a prepared scenario.

    ``controller``: a name of the scenario's ``[controllers]`` (or a registry
    name), or a :class:`Controller` built for ``prepared.model``. ``plant``:
    the plant's model mismatch (default: the scenario's ``[plant]``); the
    controller always uses the nominal model and load. ``engine``: as
    :func:`dsc_framework.simulation.simulate` ("auto", "native", "python").
    """
    scn = prepared.scenario
    model = prepared.model
    if isinstance(controller, str):
        ctrl = build_controller(scn, controller, model)
    elif isinstance(controller, Controller):
        ctrl = controller
    else:
        raise SettingError(
            ("controllers",), f"must be a controller name or a Controller, got {controller!r}", value=controller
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
            {**({} if sim.contact_step is None else {"step": sim.contact_step}), **scn.contact.plant_settings()}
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
    meta: dict[str, Any] = {"scenario": scn.to_dict(), "disturbance": disturbance.describe(), "robot": robot_meta}
    if plant is not None:
        meta["plant"] = plain(asdict(plant))
    if prepared.torque_limit is not None:
        meta["torque_limit_Nm"] = prepared.torque_limit.tolist()
    return simulate(
        sim_plant,
        ctrl,
        prepared.reference,
        prepared.q0,
        prepared.v0,
        tool_frames=list(scn.robot.tool_frames),
        substeps=substeps,
        on_divergence=on_divergence,
        meta=meta,
        progress=progress,
        expected_grasp=prepared.grasp,
        engine=engine,
    )
