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

Both engines run it: the Python engine steps :class:`ContactPlant`, the
native engine its compiled twin (``NativeContactPlant`` of
:mod:`dsc_framework.simulation.native`, the same formulas on Pinocchio's C++
constraint API; ``tests/simulation/test_native_contact.py`` compares them),
and the approach's RK4 periods run on the same engine.

Recorded per tick (``SimulationResult.signals``): ``load_quaternion`` (x, y, z,
w), ``load_twist`` (linear, angular; world axes), ``contact_normal`` [N],
``contact_tangential`` [N], ``contact_slip_speed`` [m/s], ``contact_state``
(an index into :data:`~dsc_framework.physics.contact.STATES`),
``contact_violation`` [m], ``solver_iterations``, ``solver_residual``,
``load_supported`` (the support still under the box), ``support_force``
(its force on the box [N]) and ``contact_steps`` (the plant steps of the
period that ends at the tick: fewer than the period's steps where stick steps
were taken; 0 before the grasp); ``load_position`` is the box's centre. Slip and drop are
results, not errors: each is told once, as a :class:`LoadEventWarning` naming
the time, when the run ends, by the rules the metrics use
(:func:`~dsc_framework.physics.contact_state.slips`,
:func:`~dsc_framework.physics.contact_state.drop_tick`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, replace
from types import ModuleType
from typing import Any

import numpy as np
import pinocchio as pin

from ..errors import LoadEventWarning
from ..physics.contact import STATES, ContactPlant, ContactRecord
from ..physics.contact_state import DROP_TICKS, drop_tick, slips
from ..physics.impulses import unconverged_error
from .native import NativeStepper
from .numerics import fastest_rate
from .python_plant import Plant, PythonStepper
from .stepper import OK, PlantStepper, Records, RunTables, Status

__all__ = [
    "ContactRun",
    "ContactStepper",
    "DEFAULT_CONTACT_STEP",
    "STICK_STEP_LIMIT",
    "DROP_TICKS",
    "EULER_BUDGET",
    "SIGNALS",
    "auto_contact_step",
    "auto_stick_step",
]

#: The contact plant's longest step [s] unless the scenario gives one (our
#: choice, measured in docs/contact.md: on the paper's scenario the joint errors
#: while the load is carried are within 0.5 % of a 25 us step's, at half the
#: cost of 0.1 ms).
DEFAULT_CONTACT_STEP = 2e-4
#: The longest stick step [s] (the step while both contacts stick) that
#: ``stick_step = "auto"`` chooses (our choice). The stick step is opt-in:
#: by default the stick step is the contact step (no longer steps), because on
#: the paper's held run the auto stick step (1 ms) lets the tips creep 9 um
#: on the box while it is lifted, against 0.35 um at 0.2 ms (docs/contact.md).
STICK_STEP_LIMIT = 1e-3
#: The step also keeps h * lambda_max <= EULER_BUDGET, lambda_max the plant's
#: fastest damping rate (:func:`~.numerics.fastest_rate`): the velocity-level step
#: is explicit in the joint damping (our choice: 2 % off the exact decay per step).
EULER_BUDGET = 0.2
#: The plant's signals: their widths per tick and their types in the result.
SIGNALS: dict[str, tuple[int, Any]] = {
    "load_position": (3, float),
    "load_quaternion": (4, float),
    "load_twist": (6, float),
    "contact_normal": (2, float),
    "contact_tangential": (2, float),
    "contact_slip_speed": (2, float),
    "contact_state": (2, np.int8),
    "contact_violation": (1, float),
    "solver_iterations": (1, np.int32),
    "solver_residual": (1, float),
    "load_supported": (1, bool),
    "support_force": (1, float),
    "contact_steps": (1, np.int32),
}

_STATE_INDEX = {s: i for i, s in enumerate(STATES)}


def auto_contact_step(period: float, rate: float = 0.0) -> float:
    """The largest step [s] that divides ``period`` [s], of at most
    :data:`DEFAULT_CONTACT_STEP` and, for a plant whose fastest damping rate is
    ``rate`` [1/s], of at most ``EULER_BUDGET / rate``."""
    limit = DEFAULT_CONTACT_STEP if rate <= 0 else min(DEFAULT_CONTACT_STEP, EULER_BUDGET / rate)
    return period / math.ceil(period / limit - 1e-9)


def auto_stick_step(period: float, step: float, rate: float = 0.0) -> float:
    """The longest stick step [s]: the largest whole multiple of ``step`` that
    divides ``period`` [s], of at most :data:`STICK_STEP_LIMIT` and, for a
    held system whose fastest damping rate is ``rate`` [1/s]
    (:meth:`ContactPlant.held_rate`), of at most ``EULER_BUDGET / rate``; at least ``step``."""
    n = max(1, round(period / step))
    limit = STICK_STEP_LIMIT if rate <= 0 else min(STICK_STEP_LIMIT, EULER_BUDGET / rate)
    best = 1
    for r in range(1, n + 1):
        if n % r == 0 and r * step <= limit * (1 + 1e-9):
            best = r
    return best * step


@dataclass(frozen=True)
class ContactRun:
    """What the native contact plant reads and writes during a run (bound once).

    Attributes:
        times: the tick times [s], (N,).
        first_tick: the grasp tick, from which the contact plant steps.
        steps: plant steps per control period.
        W: the disturbance at each step's start from ``first_tick`` on, (N-1-first_tick, steps, nv).
        q, v, tips, contact_forces, friction_use: the run's :class:`Records` arrays.
        tool_frames: the recorded frames' ids in the contact plant's model.
        signals: the :data:`SIGNALS` as float64 arrays (N, width).
    """

    times: np.ndarray
    first_tick: int
    steps: int
    W: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tips: np.ndarray
    contact_forces: np.ndarray
    friction_use: np.ndarray
    tool_frames: list[int]
    signals: dict[str, np.ndarray]


class ContactStepper(PlantStepper):
    """The contact plant over a :class:`Plant` whose ``load`` is "contact".

    Args:
        plant: the plant (its model, grasp, disturbance, and ``contact``
            settings: keyword arguments of :class:`ContactPlant`; without a
            ``step`` it is :func:`auto_contact_step`'s and a ``stick_step`` is
            rounded down to a whole number of it, at least one; a ``stick_step``
            of "auto" is :func:`auto_stick_step`'s; without one, or None: the step).
        grasp_tick: the first tick at which the load is held (None: never).
        grasp_q: the robot's reference configuration at that tick (where the
            load's support puts it: centred between the tool frames).
        times: the tick times [s].
        module: the compiled module (the native engine), or None (the Python engine).
    """

    def __init__(
        self,
        plant: Plant,
        grasp_tick: int | None,
        grasp_q: np.ndarray | None,
        times: np.ndarray,
        module: ModuleType | None = None,
    ) -> None:
        if plant.grasp is None:
            raise ValueError("the contact plant needs a load")  # the loop only builds it with one
        self.plant = plant
        self.free: PlantStepper = PythonStepper(plant) if module is None else NativeStepper(plant, module)
        self.grasp_tick = grasp_tick
        self.times = np.asarray(times, dtype=float)
        settings = dict(plant.contact)
        if "step" not in settings and self.times.size > 1:
            rate = fastest_rate(plant.model, [plant.model.neutral() if grasp_q is None else grasp_q])[0]
            settings["step"] = auto_contact_step(float(self.times[1] - self.times[0]), rate)
            if settings.get("stick_step") not in (None, "auto"):  # a whole number of the chosen steps, at least one
                h = float(settings["step"])  # type: ignore[arg-type]
                wanted = float(settings["stick_step"])  # type: ignore[arg-type]
                settings["stick_step"] = max(1, math.floor(wanted / h + 1e-9)) * h
        start = float(self.times[grasp_tick]) if grasp_tick is not None else float("inf")
        auto_stick = settings.get("stick_step") == "auto"
        if auto_stick:
            settings["stick_step"] = None
        self.contact = ContactPlant(plant.model, plant.grasp, grasp_start=start, grasp_q=grasp_q, **settings)  # type: ignore[arg-type]
        if auto_stick and self.times.size > 1:  # the stick step from the held system's damping
            period = float(self.times[1] - self.times[0])
            self.contact.set_stick_step(auto_stick_step(period, self.contact.step, self.contact.held_rate()))
        self.steps = 0
        if grasp_tick is not None and grasp_tick + 1 < self.times.size:
            periods = np.diff(self.times[grasp_tick:])
            counts = {self.contact.steps_per_period(float(p)) for p in periods}
            if len(counts) != 1:  # the loop's ticks are uniform; a caller's may not be
                raise ValueError(f"the control periods from the grasp on hold {sorted(counts)} plant steps")
            self.steps = counts.pop()
        self.native = (
            None if module is None else module.NativeContactPlant(self.contact.model, self.contact.parameters())
        )
        self._bound = False
        self._pm, self._data = plant.model.model, plant.model.data

    def reset(self, q0: np.ndarray, v0: np.ndarray, tables: RunTables) -> Records:
        self.close()
        free_tables = replace(tables, held=np.zeros_like(tables.held))
        self.records = self.free.reset(q0, v0, free_tables)
        self.tables = tables
        c = self.contact
        c.reset(q0, v0)
        N = tables.held.size
        self.stage = {name: np.zeros((N, width)) for name, (width, _) in SIGNALS.items()}
        self.stage["load_position"][:] = c.q[c.nq_robot : c.nq_robot + 3]
        self.stage["load_quaternion"][:] = c.q[c.nq_robot + 3 : c.nq_robot + 7]
        self.stage["contact_state"][:] = _STATE_INDEX["open"]
        self.stage["load_supported"][:] = 1.0
        self.stage["support_force"][:] = c.resting_force()  # the box at rest on its support until the grasp
        self.W = self._disturbance_table()
        self._told = False
        if self.native is not None and self.grasp_tick is not None:
            rec = self.records
            run = ContactRun(
                times=self.times,
                first_tick=self.grasp_tick,
                steps=max(self.steps, 1),
                W=self.W,
                q=rec.q,
                v=rec.v,
                tips=rec.tips,
                contact_forces=rec.contact_forces,
                friction_use=rec.friction_use,
                tool_frames=[c.frame_index(int(f)) for f in tables.tool_frames],
                signals=self.stage,
            )
            self.native.bind(run)
            self._bound = True
        return self.records

    def _disturbance_table(self) -> np.ndarray:
        """W at each plant step's start of the periods from the grasp tick on."""
        nv = self.contact.nv_robot
        if self.grasp_tick is None or self.steps == 0:
            return np.zeros((0, 1, nv))
        starts = self.times[self.grasp_tick : -1]
        t = starts[:, None] + np.arange(self.steps)[None, :] * self.contact.step
        W = self.plant.disturbance.sample(t.ravel())
        return np.ascontiguousarray(W.reshape(starts.size, self.steps, nv), dtype=float)

    def signals(self) -> dict[str, np.ndarray]:
        out = {}
        for name, (width, kind) in SIGNALS.items():
            x = self.stage[name] if width > 1 else self.stage[name][:, 0]
            out[name] = x.astype(kind) if kind is not float else x
        return out

    def advance(self, k: int, u: np.ndarray) -> Status:
        if self.grasp_tick is None or k < self.grasp_tick:
            return self.free.advance(k, u)
        rec, c = self.records, self.contact
        if k == self.grasp_tick:  # hand the robot's state over; the box is on its support
            c.reset(rec.q[k], rec.v[k])
            if self.native is not None:
                self.native.reset(c.q, c.v)
        if self.native is not None:
            if self.native.advance(k, u):
                n = self.native
                raise unconverged_error(n.fail_streak, n.fail_residual, n.fail_time)
            return OK
        pin.forwardKinematics(self._pm, self._data, rec.q[k])
        for i, f in enumerate(self.tables.tool_frames):
            rec.tips[k, i] = pin.updateFramePlacement(self._pm, self._data, f).translation
        if k + 1 == self.times.size:
            return OK
        out = c.advance(float(self.times[k]), float(self.times[k + 1] - self.times[k]), u, self.W[k - self.grasp_tick])
        rec.q[k + 1], rec.v[k + 1] = c.q_robot, c.v_robot
        self._store(k + 1, out)
        return OK

    def close(self) -> None:
        self.free.close()
        if self._bound:
            self.native.unbind()  # type: ignore[union-attr]
            self._bound = False
        if hasattr(self, "stage") and not self._told:
            self._told = True
            self._tell_events()

    def _store(self, row: int, out: ContactRecord) -> None:
        s, rec = self.stage, self.records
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
        s["support_force"][row] = out.support_force
        s["contact_steps"][row] = out.steps
        # The forces the load applies to the tips (the loop's convention): the
        # opposite of the contacts' forces on the box. Contact 1 pushes the box
        # along -e1 (into its +e1 face), contact 2 along +e1.
        e1 = pin.Quaternion(out.quaternion[3], *out.quaternion[:3]).matrix()[:, 0]
        for i, sign in ((0, 1.0), (1, -1.0)):
            on_box = -sign * out.normal[i] * e1 + out.tangential[i]
            rec.contact_forces[row, i] = -on_box
        rec.friction_use[row] = out.friction_use

    def _tell_events(self) -> None:
        """Warn once of the load's first slip and of its drop (the recorded rows;
        the rules of :mod:`~dsc_framework.physics.contact_state`, as the metrics)."""
        s = self.stage
        states, supported = s["contact_state"], s["load_supported"][:, 0] != 0.0
        tips = self._grasp_tips()
        found = [] if tips is None else slips(states, supported, tips, s["load_position"], s["load_quaternion"])
        if found:
            first = found[0]
            t = float(self.times[first.first])
            ticks = sum(x.last - x.first + 1 for x in found)
            warnings.warn(
                LoadEventWarning(
                    f"the load slips at t = {t:.3f} s ({len(found)} slip(s), {ticks} ticks)",
                    t,
                    "slip",
                ),
                stacklevel=3,
            )
        k = drop_tick(states, supported)
        if k is not None:
            t_drop = float(self.times[k])
            warnings.warn(LoadEventWarning(f"the load is dropped at t = {t_drop:.3f} s", t_drop, "drop"), stacklevel=3)

    def _grasp_tips(self) -> np.ndarray | None:
        """The grasp's two tool frames' recorded positions (N, 2, 3), or None when
        the run does not record both."""
        recorded = [int(f) for f in self.tables.tool_frames]
        names = self.contact.frames
        try:
            cols = [recorded.index(self._pm.getFrameId(name)) for name in names]
        except ValueError:
            return None
        return self.records.tips[:, cols]
