r"""The "contact" plant as a :class:`~.stepper.PlantStepper`: the load is a body.

Before the grasp starts, the load rests on its support and only the robot
moves: those control periods are stepped by the RK4 plant
(:class:`~.python_plant.PythonStepper`, the load not held), so the approach is
the same as in the other plant modes to round-off. From the first grasp tick
on, :class:`~dsc_framework.physics.contact.ContactPlant` steps robot and box
together at its own (smaller) step with the frictional contacts, and the box
is released from its support into the two contacts (our choice of scheme:
RK4 while no contact can act, velocity-level time stepping only while the box
can be touched; docs/contact.md has the accuracy and the cost).

Recorded per tick (``SimulationResult.signals``): ``load_quaternion`` (x, y, z,
w), ``load_twist`` (linear, angular; world axes), ``contact_normal`` [N],
``contact_tangential`` [N], ``contact_slip_speed`` [m/s], ``contact_state``
(an index into :data:`~dsc_framework.physics.contact.STATES`),
``contact_violation`` [m], ``solver_iterations``, ``solver_residual`` and
``load_supported``; ``load_position`` is the box's centre. Slip and drop are
results, not errors: each is told once, as a :class:`LoadEventWarning` naming
the time.
"""

from __future__ import annotations

import warnings
from dataclasses import replace

import numpy as np
import pinocchio as pin

from ..errors import LoadEventWarning
from ..physics.contact import STATES, ContactPlant, ContactRecord
from .python_plant import Plant, PythonStepper
from .stepper import OK, PlantStepper, Records, RunTables, Status

__all__ = ["ContactStepper", "DEFAULT_CONTACT_STEP", "DROP_TICKS"]

#: The contact plant's step [s] unless the scenario gives one (our choice:
#: within 1 % of the RK4 plant's tracking errors on the paper's robot).
DEFAULT_CONTACT_STEP = 1e-4
#: The load counts as dropped after this many consecutive ticks with both
#: contacts open or lost once released (our choice: 10 ms at 1 kHz).
DROP_TICKS = 10

_STATE_INDEX = {s: i for i, s in enumerate(STATES)}


class ContactStepper(PlantStepper):
    """The contact plant over a :class:`Plant` whose ``load`` is "contact".

    Args:
        plant: the plant (its model, grasp, disturbance, and ``contact``
            settings: keyword arguments of :class:`ContactPlant`).
        grasp_tick: the first tick at which the load is held (None: never).
        grasp_q: the robot's reference configuration at that tick (where the
            load's support puts it: centred between the tool frames).
        times: the tick times [s].
    """

    def __init__(self, plant: Plant, grasp_tick: int | None, grasp_q: np.ndarray | None, times: np.ndarray) -> None:
        if plant.grasp is None:
            raise ValueError("the contact plant needs a load")  # the loop only builds it with one
        self.plant = plant
        self.free = PythonStepper(plant)
        self.grasp_tick = grasp_tick
        self.times = np.asarray(times, dtype=float)
        settings = {"step": DEFAULT_CONTACT_STEP, **plant.contact}
        start = float(self.times[grasp_tick]) if grasp_tick is not None else float("inf")
        self.contact = ContactPlant(plant.model, plant.grasp, grasp_start=start, grasp_q=grasp_q, **settings)  # type: ignore[arg-type]
        self._pm, self._data = plant.model.model, plant.model.data

    def reset(self, q0: np.ndarray, v0: np.ndarray, tables: RunTables) -> Records:
        free_tables = replace(tables, held=np.zeros_like(tables.held))
        self.records = self.free.reset(q0, v0, free_tables)
        self.tables = tables
        self.contact.reset(q0, v0)
        N = tables.held.size
        c = self.contact
        self.signals_ = {
            "load_position": np.tile(c.q[c.nq_robot : c.nq_robot + 3], (N, 1)),
            "load_quaternion": np.tile(c.q[c.nq_robot + 3 : c.nq_robot + 7], (N, 1)),
            "load_twist": np.zeros((N, 6)),
            "contact_normal": np.zeros((N, 2)),
            "contact_tangential": np.zeros((N, 2)),
            "contact_slip_speed": np.zeros((N, 2)),
            "contact_state": np.full((N, 2), _STATE_INDEX["open"], dtype=np.int8),
            "contact_violation": np.zeros(N),
            "solver_iterations": np.zeros(N, dtype=np.int32),
            "solver_residual": np.zeros(N),
            "load_supported": np.ones(N, dtype=bool),
        }
        self._told_slip = self._told_drop = False
        self._free_ticks = 0
        return self.records

    def signals(self) -> dict[str, np.ndarray]:
        return self.signals_

    def advance(self, k: int, u: np.ndarray) -> Status:
        if self.grasp_tick is None or k < self.grasp_tick:
            return self.free.advance(k, u)
        rec, c = self.records, self.contact
        if k == self.grasp_tick:  # hand the robot's state over; the box is on its support
            c.reset(rec.q[k], rec.v[k])
        pin.forwardKinematics(self._pm, self._data, rec.q[k])
        for i, f in enumerate(self.tables.tool_frames):
            rec.tips[k, i] = pin.updateFramePlacement(self._pm, self._data, f).translation
        if k + 1 == self.times.size:
            return OK
        period = float(self.times[k + 1] - self.times[k])
        out = c.advance(float(self.times[k]), period, u, self.plant.disturbance)
        rec.q[k + 1], rec.v[k + 1] = c.q_robot, c.v_robot
        self._store(k + 1, out)
        return OK

    def _store(self, row: int, out: ContactRecord) -> None:
        s, rec = self.signals_, self.records
        s["load_position"][row] = out.position
        s["load_quaternion"][row] = out.quaternion
        s["load_twist"][row] = out.twist
        s["contact_normal"][row] = out.normal
        s["contact_tangential"][row] = out.tangential_norm
        s["contact_slip_speed"][row] = out.slip_speed
        s["contact_state"][row] = [_STATE_INDEX[x] for x in out.states]
        s["contact_violation"][row] = out.violation
        s["solver_iterations"][row] = out.iterations
        s["solver_residual"][row] = out.residual
        s["load_supported"][row] = out.supported
        # The forces the load applies to the tips (the loop's convention): the
        # opposite of the contacts' forces on the box. Contact 1 pushes the box
        # along -e1 (into its +e1 face), contact 2 along +e1.
        e1 = pin.Quaternion(out.quaternion[3], *out.quaternion[:3]).matrix()[:, 0]
        for i, sign in ((0, 1.0), (1, -1.0)):
            on_box = -sign * out.normal[i] * e1 + out.tangential[i]
            rec.contact_forces[row, i] = -on_box
        rec.friction_use[row] = out.friction_use
        t = out.time
        if not self._told_slip and "slip" in out.states and not out.supported:
            self._told_slip = True
            warnings.warn(LoadEventWarning(f"the load slips at t = {t:.3f} s", t, "slip"), stacklevel=2)
        free = all(x in ("open", "lost") for x in out.states) and not out.supported
        self._free_ticks = self._free_ticks + 1 if free else 0
        if not self._told_drop and self._free_ticks >= DROP_TICKS:
            self._told_drop = True
            t_drop = float(self.times[row - DROP_TICKS + 1])
            warnings.warn(LoadEventWarning(f"the load is dropped at t = {t_drop:.3f} s", t_drop, "drop"), stacklevel=2)
