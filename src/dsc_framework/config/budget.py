"""A run's memory and time, estimated before it starts (our choice of bounds).

The arrays a run allocates grow with its ticks N = duration x control_rate + 1:
per tick, the tabulated reference (t, q, v, a, tips, load, load acceleration,
grasp flag), the recording (q, v, torque, disturbance, tips, load, contact
forces, friction use, Lyapunov value) and the contact force tables, that is
``2 nq + 5 nv + 6 F + 32`` floats of 8 bytes for nq, nv and F tool frames; plus
the disturbance table at every RK4 stage, ``N x (2 substeps + 1) x nv``
floats, and with the contact plant the disturbance at each of its steps,
``N x steps per period x nv`` floats. :func:`check_budget` refuses a run whose estimate exceeds
:data:`MEMORY_FRACTION` of the machine's RAM, with the largest duration and
control rate that fit, and warns (:class:`LongRunWarning`) when the estimated
time of one controller's run exceeds :data:`LONG_RUN_S`.
"""

from __future__ import annotations

import math
import os
import warnings

from ..model.robot import RobotModel
from ..simulation.contact_stepper import DEFAULT_CONTACT_STEP
from .build import scenario_error
from .sections import Scenario

__all__ = [
    "LONG_RUN_S",
    "MEMORY_FRACTION",
    "CONTACT_STEP_COST_S",
    "STEP_COST_S",
    "LongRunWarning",
    "check_budget",
    "contact_steps_per_period",
    "estimate_bytes",
    "machine_memory",
]

#: Largest share of the machine's RAM a run's arrays may take (our choice).
MEMORY_FRACTION = 0.25
#: Estimated run time above which a run warns [s] (our choice: 3 minutes).
LONG_RUN_S = 180.0
#: Wall time of one contact-plant step with two point contacts [s]: 170-225 us
#: from Python, 36-55 us per step of a whole run on the native engine
#: (docs/contact.md); the lower figure, so the estimate is a lower bound.
CONTACT_STEP_COST_S = 4.0e-5
#: Wall time of one RK4 substep (with its share of the tick) [s]: the paper
#: robot's DSC run on the native engine took 36-48 us per substep (2 s at
#: 1 kHz, substeps 1 and 4; the Python engine 93-134 us) on the project's
#: 2-core machine. A bigger robot or the Python engine costs more, so the
#: warning's estimate is a lower bound.
STEP_COST_S = 4.0e-5


class LongRunWarning(UserWarning):
    """A run's estimated wall time exceeds :data:`LONG_RUN_S`."""


def machine_memory() -> int:
    """Physical memory of this machine [bytes] (``os.sysconf``)."""
    return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))


def _per_tick(nq: int, nv: int, frames: int, substeps: int, contact_steps: int = 0) -> int:
    return 8 * (2 * nq + 5 * nv + 6 * frames + 32 + (2 * substeps + 1) * nv + contact_steps * nv)


def estimate_bytes(ticks: int, nq: int, nv: int, frames: int, substeps: int, contact_steps: int = 0) -> int:
    """Estimated bytes of a run's arrays (the module docstring's count)."""
    return ticks * _per_tick(nq, nv, frames, substeps, contact_steps)


def contact_steps_per_period(scn: Scenario) -> int:
    """The contact plant's steps per control period (0 unless the plant load is
    "contact"; with the automatic step, its largest count: the step is at most
    :data:`~dsc_framework.simulation.contact_stepper.DEFAULT_CONTACT_STEP`)."""
    sim = scn.simulation
    if sim.plant_load != "contact":
        return 0
    period = 1.0 / sim.control_rate
    step = DEFAULT_CONTACT_STEP if sim.contact_step is None else float(sim.contact_step)
    return max(1, math.ceil(period / step - 1e-9))


def check_budget(
    scn: Scenario, model: RobotModel, frames: int, memory: int | None = None, substeps: int | None = None
) -> float:
    """Refuse (:class:`ConfigError`) a run whose arrays would exceed
    :data:`MEMORY_FRACTION` of ``memory`` (default: this machine's RAM); warn
    when it would take longer than :data:`LONG_RUN_S`. Returns the estimated
    run time of one controller [s]."""
    sim = scn.simulation
    if substeps is None:  # "auto" is resolved after the reference: 1 until then
        substeps = 1 if sim.substeps == "auto" else int(sim.substeps)
    contact = contact_steps_per_period(scn)
    ticks = int(round(sim.duration * sim.control_rate)) + 1
    per_tick = _per_tick(model.nq, model.nv, frames, substeps, contact)
    limit = MEMORY_FRACTION * (machine_memory() if memory is None else memory)
    need = ticks * per_tick
    if need > limit:
        fit = int(limit // per_tick) - 1
        advice = []
        if fit >= 1:
            advice.append(
                f"at {sim.control_rate:g} Hz the longest duration that fits is {fit / sim.control_rate:.4g} s, "
                f"for {sim.duration:g} s the highest control rate is {fit / sim.duration:.4g} Hz"
            )
        if substeps > 1:  # the largest substeps whose disturbance table fits
            fixed = _per_tick(model.nq, model.nv, frames, 0, contact) - 8 * model.nv
            most = int((limit / ticks - fixed - 8 * model.nv) // (16 * model.nv))
            if most >= 1:
                advice.append(f"at most {most} substeps")
        if contact > 1:  # the smallest number of contact steps per period that fits
            fixed = _per_tick(model.nq, model.nv, frames, substeps, 0)
            most = int((limit / ticks - fixed) // (8 * model.nv))
            if most >= 1:
                advice.append(f"a contact_step of at least {1.0 / (sim.control_rate * most):.3g} s")
        what = f" ({contact} contact steps per period)" if contact > 1 else ""
        raise scenario_error(
            scn,
            ("simulation", "contact_step")
            if contact > 1 and sim.contact_step is not None
            else ("simulation", "duration"),
            f"the run needs about {need / 1e9:.3g} GB of arrays ({ticks} ticks x {per_tick} bytes{what}); the limit "
            f"is {100 * MEMORY_FRACTION:g} % of this machine's RAM ({limit / 1e9:.3g} GB): "
            + ("; or ".join(advice) if advice else "even one control period does not fit"),
            value={"duration": sim.duration, "control_rate": sim.control_rate},
            valid=f"at most {max(fit, 0)} control periods",
        )
    seconds = (ticks - 1) * (substeps * STEP_COST_S + contact * CONTACT_STEP_COST_S)
    if seconds > LONG_RUN_S:
        plant = f"{substeps} substeps x {STEP_COST_S:g} s" + (
            f" + {contact} contact steps x {CONTACT_STEP_COST_S:g} s" if contact else ""
        )
        warnings.warn(
            f"the run will take about {seconds / 60:.3g} min per controller ({ticks - 1} ticks x ({plant})); "
            "shorten the duration or lower the control rate or substeps"
            + (", or use a larger contact_step" if contact else ""),
            LongRunWarning,
            stacklevel=3,
        )
    return seconds
