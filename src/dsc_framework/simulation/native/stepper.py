"""The native engine's :class:`~dsc_framework.simulation.stepper.PlantStepper`:
the compiled plant step (``plant.cpp``) behind the same interface as the
Python engine's, and the compiled inverse dynamics of the controllers that
declare they use it."""

from __future__ import annotations

from types import ModuleType
from typing import Any

import numpy as np

from ...errors import PhysicsError
from ..python_plant import Plant
from ..stepper import OK, CompiledPhase, PlantParameters, PlantStepper, Records, RunTables, Status, StepCode

__all__ = ["NativeStepper", "NativeInverseDynamics"]


class NativeStepper(PlantStepper):
    """A :class:`Plant` (its model, damping, grasp and load mode) stepped by the
    compiled module; the disturbance arrives tabulated in the :class:`RunTables`.

    Args:
        plant: the plant to step.
        module: the compiled module (:func:`dsc_framework.simulation.native.load`).
    """

    def __init__(self, plant: Plant, module: ModuleType) -> None:
        self._native = module.NativePlant(plant.model.model, plant.parameters)
        self._grasp = plant.grasp
        self._bound = False

    def reset(self, q0: np.ndarray, v0: np.ndarray, tables: RunTables) -> Records:
        self.close()
        self.records = Records.start(q0, v0, tables)
        self.tables = tables
        self._native.bind(tables, self.records)
        self._bound = True
        return self.records

    def advance(self, k: int, u: np.ndarray) -> Status:
        code = self._native.advance(k, u)
        if code == 0:
            return OK
        return Status(StepCode(code), float(self._native.loop_gain))

    def compiled_phases(self) -> list[CompiledPhase]:
        return [CompiledPhase(0, self._native, None, self._failure)]

    def _failure(self, code: int, time: float) -> PhysicsError:
        """The grasp's error of a period that returned ``code`` (as :meth:`advance`'s status)."""
        return Status(StepCode(code), float(self._native.loop_gain)).error(self._grasp, time)

    def close(self) -> None:
        if self._bound:
            self._native.unbind()
            self._bound = False


class NativeInverseDynamics:
    """The controllers' shared inverse dynamics compiled, on the controller's model:
    ``torque(k, q, v, a_des)`` writes ``records.tau[k]`` (RNEA + B v - sum J^T F_hat,
    eq. 8 solved for u with the tick's expected load forces of ``tables``)."""

    def __init__(self, controller_model: Any, grasp_frames: tuple[int, int] | None, module: ModuleType) -> None:
        params = PlantParameters(
            damping=np.ascontiguousarray(controller_model.damping, dtype=float),
            grasp_frames=grasp_frames,
            grasp=None,
            actual_load=False,
        )
        self._native = module.NativeInverseDynamics(controller_model.model, params)
        self.torque = self._native.torque

    def bind(self, tables: RunTables, records: Records) -> None:
        self._native.bind(tables, records)

    def close(self) -> None:
        self._native.unbind()
