r"""The plant-stepper interface between the sampled-data loop and its engines.

:func:`dsc_framework.simulation.simulate` owns the controller call, the saturation, the
recording of q, v, torque and disturbance, and the divergence test. A
:class:`PlantStepper` owns the plant between two ticks: :meth:`~PlantStepper.reset`
takes the initial state and the run's :class:`RunTables`, and
:meth:`~PlantStepper.advance` integrates one control period with the held
torque, writing the next state and the tick's tool-frame positions, contact
forces and friction use into its :class:`Records`. Two implementations share
this interface: :class:`~dsc_framework.simulation.python_plant.PythonStepper`
(the reference) and :class:`~the native loop of dsc_framework.simulation.loop`
(the compiled plant step). Grasp failures come back as a :class:`Status`
(a :class:`StepCode` with its data), turned into exceptions by the loop.
(Our design.)
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, NamedTuple

import numpy as np

from ..errors import GraspSingular, GraspUnbounded, PhysicsError
from ..physics.grasp import FrictionGrasp, GraspLaw

__all__ = ["StepCode", "Status", "OK", "RunTables", "Records", "PlantParameters", "PlantStepper", "CompiledPhase"]


class StepCode(IntEnum):
    """What became of one control period (the native module's ``STATUS_*`` have these values)."""

    OK = 0
    GRASP_UNBOUNDED = 1
    GRASP_SINGULAR = 2


class Status(NamedTuple):
    """The outcome of :meth:`PlantStepper.advance`: a code and its data."""

    code: StepCode
    loop_gain: float = math.nan  # the "actual" relation's loop gain (GRASP_UNBOUNDED)

    def error(self, grasp: FrictionGrasp | None, time: float) -> PhysicsError:
        """The exception of a failed period that began at ``time`` [s]."""
        if self.code == StepCode.GRASP_UNBOUNDED and grasp is not None:
            return GraspUnbounded(self.loop_gain, grasp.mu, grasp.safety, time)
        return GraspSingular(time)

    @classmethod
    def of(cls, exc: GraspUnbounded | GraspSingular) -> Status:
        """The status of a grasp exception raised inside a step."""
        if isinstance(exc, GraspUnbounded):
            return cls(StepCode.GRASP_UNBOUNDED, exc.loop_gain)
        return cls(StepCode.GRASP_SINGULAR)


#: The status of a period that went well.
OK = Status(StepCode.OK)


@dataclass(frozen=True)
class PlantParameters:
    """The plant's constants as the native engine reads them (by name, once).

    Attributes:
        damping: joint damping B [N m s/rad], (nv,).
        grasp_frames: frame ids of the two contacts, or None without a load.
        grasp: the force law's constants, or None without a load.
        actual_load: the load-acceleration mode is "actual" (else "reference").
    """

    damping: np.ndarray
    grasp_frames: tuple[int, int] | None
    grasp: GraspLaw | None
    actual_load: bool


@dataclass(frozen=True)
class RunTables:
    """Everything a stepper reads during a run, tabulated before it (N ticks).

    Attributes:
        W: the disturbance at each RK4 stage's time, (N-1, 2 substeps + 1, nv).
        W_last: the disturbance at the last tick, (nv,).
        H: the RK4 step of each control period [s], (N-1,).
        held: 1.0 at the ticks where the plant holds the load, (N,).
        ref_forces: the plant's grasp forces per tick in the "reference" mode
            (zeros elsewhere), (N, 2, 3); ``ref_use`` their friction use, (N, 2).
        tool_frames: frame ids whose positions are recorded.
        substeps: RK4 steps per control period.
        hat_forces: the controller's expected load forces per tick, (N, 2, 3);
            ``hat_held`` 1.0 where they act, (N,).
    """

    W: np.ndarray
    W_last: np.ndarray
    H: np.ndarray
    held: np.ndarray
    ref_forces: np.ndarray
    ref_use: np.ndarray
    tool_frames: list[int]
    substeps: int
    hat_forces: np.ndarray
    hat_held: np.ndarray


@dataclass(frozen=True)
class Records:
    """The per-tick arrays of a run: state and torque, and what the stepper records.

    Attributes:
        q, v: state at each tick, (N, nq), (N, nv) (row k+1 written by ``advance(k, u)``).
        tau: commanded torque (the loop's), (N, nv).
        tips: tool-frame positions [m], (N, F, 3).
        contact_forces: forces the load applies to the tips [N], (N, 2, 3).
        friction_use: per contact, (N, 2).
    """

    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tips: np.ndarray
    contact_forces: np.ndarray
    friction_use: np.ndarray

    @classmethod
    def start(cls, q0: np.ndarray, v0: np.ndarray, tables: RunTables) -> Records:
        """Arrays for a run from (q0, v0), the "reference" mode's forces filled in
        (they do not depend on the state)."""
        N, nv = tables.held.size, v0.size
        rec = cls(
            q=np.zeros((N, q0.size)),
            v=np.zeros((N, nv)),
            tau=np.zeros((N, nv)),
            tips=np.full((N, len(tables.tool_frames), 3), np.nan),
            contact_forces=tables.ref_forces.copy(),
            friction_use=tables.ref_use.copy(),
        )
        rec.q[0], rec.v[0] = q0, v0
        return rec


@dataclass(frozen=True)
class CompiledPhase:
    """Ticks from ``first_tick`` on that the compiled loop runs on one native plant
    (until the next phase's first tick).

    Attributes:
        first_tick: the phase's first tick.
        plant: the bound native plant object (the module's ``NativePlant`` or
            ``NativeContactPlant``), stepped through its ``tick``.
        start: called once before the phase's first tick (a hand-over of the
            state), or None.
        failure: the exception of a period that failed with a status code
            (code, the time the period began [s]).
    """

    first_tick: int
    plant: Any
    start: Callable[[], None] | None
    failure: Callable[[int, float], PhysicsError]


class PlantStepper(ABC):
    """One engine's plant, advanced one control period at a time."""

    records: Records

    @abstractmethod
    def reset(self, q0: np.ndarray, v0: np.ndarray, tables: RunTables) -> Records:
        """Start a run at (q0, v0); returns (and keeps as ``records``) its :class:`Records`."""

    @abstractmethod
    def advance(self, k: int, u: np.ndarray) -> Status:
        """Record tick k's tool frames and contact forces and integrate to tick
        k+1 with the held torque ``u`` (only the records at the last tick)."""

    def compiled_phases(self) -> list[CompiledPhase] | None:
        """The native plants the compiled loop may step instead of :meth:`advance`
        (bound by :meth:`reset`), in tick order; None: this stepper has none (the
        Python engine)."""
        return None

    def signals(self) -> dict[str, np.ndarray]:
        """Further per-tick series this plant records (name -> (N, ...) array;
        the contact plant's load pose and contact states); none by default."""
        return {}

    def close(self) -> None:  # noqa: B027 - nothing to release for most engines
        """Release what :meth:`reset` acquired (called when the run ends)."""
