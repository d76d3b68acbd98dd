r"""Sampled-data simulation: the controller at its own rate with zero-order
hold, the plant integrated with RK4 between the ticks.

* :class:`RunReference` — everything the loop reads per tick, tabulated before
  the run (joint references, the load's reference acceleration, grasp flags).
* :func:`simulate` — the loop, written once for both engines: it calls the
  controller, saturates and records the torque, tests for divergence, and
  leaves the plant between two ticks to a :class:`~.stepper.PlantStepper`
  (:class:`~.python_plant.PythonStepper` or :class:`~.native.NativeStepper`;
  :class:`~.contact_stepper.ContactStepper` on either engine for the contact plant).
  The grasp begins at the first tick at or after its start time, for the
  controller and the plant alike (docs/paper.md, C6).
* :class:`Plant` (from :mod:`.python_plant`) — the plant of eq. 8.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin

from ..control import Controller
from ..errors import InputError, SimulationDiverged
from ..physics.grasp import FrictionGrasp
from ..results.result import SimulationResult
from .contact_stepper import ContactStepper
from .native import NativeInverseDynamics, NativeStepper, resolve_engine
from .numerics import velocity_joint_names
from .python_plant import PLANT_LOAD_MODES, Plant, PythonStepper
from .stepper import PlantStepper, RunTables

__all__ = ["Plant", "RunReference", "simulate", "PLANT_LOAD_MODES"]


@dataclass(frozen=True)
class RunReference:
    """Per-tick references for a run, tabulated before it.

    Attributes:
        t: tick times [s], shape (N,).
        q, v, a: joint references, shapes (N, nq), (N, nv), (N, nv).
        tips: reference positions of the tool frames [m], (N, F, 3) (NaN if joint-space).
        load: reference load centre [m], (N, 3) (NaN without a load).
        load_acc: reference load acceleration [m/s^2], (N, 3).
        grasp: whether the load is held at each tick, (N,) bool.
        tip_rotations: reference orientations of the tool frames (world), (N, F, 3, 3),
            NaN for frames whose orientation is not tracked; None: none is.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tips: np.ndarray
    load: np.ndarray
    load_acc: np.ndarray
    grasp: np.ndarray
    tip_rotations: np.ndarray | None = None


def simulate(
    plant: Plant,
    controller: Controller,
    reference: RunReference,
    q0: np.ndarray,
    v0: np.ndarray,
    *,
    tool_frames: list[str] | None = None,
    substeps: int = 1,
    max_velocity: float = 1.0e4,
    on_divergence: str = "raise",
    meta: dict[str, Any] | None = None,
    progress: Callable[[int, int], None] | None = None,
    expected_grasp: FrictionGrasp | None = None,
    engine: str | None = None,
) -> SimulationResult:
    """Run the sampled-data loop over the ticks of ``reference``.

    At each tick k the controller reads the measured q, v and the references
    and commands a torque, held over [t_k, t_k+1) (zero-order hold); the plant
    is integrated by ``substeps`` classical RK4 steps in that interval (on the
    configuration manifold for nq != nv). The disturbance is evaluated at each
    stage's time; the grasp flag and reference load acceleration are the tick's.

    The controller contract: per tick ``torque_unchecked(q, v, q_ref, v_ref,
    a_ref, wrench_items)`` (or, for a controller whose ``compiled_inverse_dynamics``
    is true — by default one that keeps :meth:`Controller.torque_unchecked` —
    its ``outer_law`` through the compiled inverse dynamics, native engine
    only), then ``advance(q, v, q_ref, v_ref, a_ref)`` if the controller has it
    (its state update for the next tick), then ``lyapunov()`` (V of this tick,
    which a controller may compute in ``advance``).

    Args:
        plant, controller: the two sides.
        reference: per-tick references (their times are the ticks).
        q0, v0: initial state.
        tool_frames: frames whose positions are recorded (default: the grasp's).
        substeps: RK4 steps per control period (>= 1).
        max_velocity: |v| (Euclidean norm) [rad/s or m/s] above which the run has diverged.
        on_divergence: "raise" (:class:`SimulationDiverged`) or "return" (a
            truncated result with ``success = False`` and the ``message``, also
            in ``meta``). A grasp failure mid-run always raises
            (:class:`GraspUnbounded`, :class:`GraspSingular`, with the time of the tick).
        meta: extra settings stored in the result.
        progress: called as ``progress(k, N)`` every few hundred ticks.
        expected_grasp: the grasp the controller assumes for its feed-forward
            (default: the plant's; differs when the load's mass or mu is mismatched).
        engine: "auto", "native" (the compiled plant step, :mod:`dsc_framework.simulation.native`)
            or "python" (:mod:`dsc_framework.simulation.python_plant`); None: ``$DSC_FRAMEWORK_ENGINE`` or
            "auto". The result's ``meta["engine"]`` says which one ran.
    """
    model = plant.model
    q0 = model.check_q(q0).copy()
    v0 = model.check_v(v0, "v0").copy()
    if int(substeps) < 1:
        raise InputError(f"substeps must be an integer >= 1, got {substeps!r}")
    if on_divergence not in ("raise", "return"):
        raise InputError(f"on_divergence must be 'raise' or 'return', got {on_divergence!r}")
    grasp = plant.grasp
    frames = list(tool_frames) if tool_frames is not None else (list(grasp.frames) if grasp else [])
    fids = [model.frame_id(f) for f in frames]
    t_ticks = reference.t
    N = t_ticks.size
    if N < 2:
        raise InputError("a run needs at least two control ticks")
    nq, nv, F = model.nq, model.nv, len(frames)
    engine_name, module = resolve_engine(engine)

    # Expected load wrenches for the controller, from the reference load
    # acceleration (docs/paper.md, C4: the controller knows it without measuring q'').
    hat: list[Any] = [()] * N
    hat_table = np.zeros((N, 2, 3))  # the same forces as one array (the compiled inverse dynamics')
    hat_fids: tuple[int, int] | None = None
    nominal = expected_grasp if expected_grasp is not None else grasp
    if nominal is not None:
        c0, c1 = (controller.model.frame_id(f) for f in nominal.frames)
        hat_fids = (c0, c1)
        held_ticks = np.flatnonzero(reference.grasp)
        table = nominal.forces_table(reference.load_acc[held_ticks]).on_tips6
        hat_table[held_ticks] = table[:, :, :3]
        for i, kk in enumerate(held_ticks.tolist()):
            hat[kk] = ((c0, table[i, 0]), (c1, table[i, 1]))
    tables = _tables(plant, reference, substeps, fids, hat_table, hat)
    stepper: PlantStepper
    if plant.load == "contact" and grasp is not None:
        held_ticks = np.flatnonzero(reference.grasp)
        k_grasp = int(held_ticks[0]) if held_ticks.size else None
        stepper = ContactStepper(plant, k_grasp, None if k_grasp is None else reference.q[k_grasp], t_ticks, module)
    else:
        stepper = PythonStepper(plant) if module is None else NativeStepper(plant, module)

    rec_w = np.zeros((N, nv))
    rec_w[:-1], rec_w[-1] = tables.W[:, 0], tables.W_last
    rec_V = np.full(N, np.nan)
    rec_u = np.zeros((N, nv)) if plant.torque_limit is not None else None  # the applied (clipped) torque
    ref_q, ref_v, ref_a = reference.q, reference.v, reference.a
    limit = plant.torque_limit
    max_v2 = max_velocity * max_velocity
    message = ""
    k_done: int = N
    controller.reset()
    rec = stepper.reset(q0, v0, tables)
    rec_q, rec_v, rec_tau = rec.q, rec.v, rec.tau
    # A controller that composes outer law + the shared inverse dynamics gets
    # the inverse dynamics compiled too (on its own model), if it says so.
    idyn = None
    composes = type(controller).torque_unchecked is Controller.torque_unchecked
    if module is not None and getattr(controller, "compiled_inverse_dynamics", composes):
        idyn = NativeInverseDynamics(controller.model, hat_fids, module)
        idyn.bind(tables, rec)
    torque, lyapunov, advance = controller.torque_unchecked, controller.lyapunov, stepper.advance
    advance_controller = getattr(controller, "advance", None)
    signals = getattr(controller, "signals", None)
    rec_signals: dict[str, np.ndarray] = {}
    wall0 = _time.perf_counter()
    try:
        for k in range(N):
            q, v = rec_q[k], rec_v[k]
            # Divergence (of the step that led here): a non-finite state or |v| (Euclidean)
            # above the limit; q . q < inf fails for inf and NaN alike.
            if k and not (v.dot(v) < max_v2 and q.dot(q) < math.inf):
                finite = math.isfinite(float(v.dot(v))) and math.isfinite(float(q.dot(q)))
                reason = f"|v| > {max_velocity:g}" if finite else "non-finite state"
                fast = int(np.nanargmax(np.abs(np.nan_to_num(v, nan=np.inf)))) if v.size else 0
                error = SimulationDiverged(
                    float(t_ticks[k]),
                    q.copy(),
                    v.copy(),
                    reason,
                    controller=controller.name,
                    joint=velocity_joint_names(model)[fast] if v.size else None,
                    joint_velocity=float(v[fast]) if v.size else None,
                )
                if on_divergence == "raise":
                    raise error
                message, k_done = str(error), k
                break
            if idyn is not None:
                idyn.torque(k, q, v, np.asarray(controller.outer_law(q, v, ref_q[k], ref_v[k], ref_a[k]), dtype=float))
                tau = rec_tau[k]
            else:
                tau = torque(q, v, ref_q[k], ref_v[k], ref_a[k], hat[k])
                rec_tau[k] = tau
            if advance_controller is not None:
                advance_controller(q, v, ref_q[k], ref_v[k], ref_a[k])
            rec_V[k] = lyapunov()
            if signals is not None:
                signals = _record_signals(signals, rec_signals, k, N)
            if limit is None:
                u = np.asarray(tau, dtype=float)
            else:
                u = rec_u[k] = np.clip(tau, -limit, limit)  # type: ignore[index]
            status = advance(k, u)
            if status.code:
                raise status.error(grasp, float(t_ticks[k]))
            if progress is not None and k % 200 == 0:
                progress(k, N)
    finally:
        stepper.close()
        if idyn is not None:
            idyn.close()
    wall = _time.perf_counter() - wall0
    rec_tips = rec.tips
    rec_load = np.full((N, 3), np.nan)
    plant_signals = stepper.signals()
    if "load_position" in plant_signals:  # the load is a body: its centre
        rec_load = plant_signals["load_position"]
    elif grasp is not None:  # the load's centre: the tips' mean while held (two tool frames), else the reference
        held_k = tables.held != 0.0
        rec_load[:] = reference.load
        if F == 2:
            rec_load[held_k] = rec_tips[held_k].mean(axis=1)
    if progress is not None:
        progress(k_done, N)

    sl = slice(0, k_done)
    info = dict(meta or {})
    info.update(
        {
            "controller": controller.name,
            "gains": controller.describe(),
            "tool_frames": frames,
            "substeps": int(substeps),
            "plant_load": plant.load,
            "engine": engine_name,
            "success": not message,
            "message": message,
            "wall_time_s": wall,
            "robot": {
                "name": model.name,
                "joint_names": model.joint_names,
                "nq": nq,
                "nv": nv,
                **(info.get("robot") or {}),
            },
        }
    )
    if grasp is not None:
        info.setdefault("load", {"size": list(grasp.size), "mass": grasp.mass, "mu": grasp.mu, "safety": grasp.safety})
    q_error = None
    if nq != nv:  # continuous or free joints: the error lives in the tangent space
        pm = model.model
        q_error = np.array([pin.difference(pm, reference.q[k], rec_q[k]) for k in range(k_done)])
    return SimulationResult(
        t=np.array(t_ticks[sl]),
        q=rec_q[sl],
        v=rec_v[sl],
        q_ref=np.array(reference.q[sl]),
        v_ref=np.array(reference.v[sl]),
        a_ref=np.array(reference.a[sl]),
        tau=rec_tau[sl],
        disturbance=rec_w[sl],
        tip_positions=rec_tips[sl],
        tip_references=np.array(reference.tips[sl]),
        load_position=rec_load[sl],
        load_reference=np.array(reference.load[sl]),
        contact_forces=rec.contact_forces[sl],
        friction_use=rec.friction_use[sl],
        grasp_active=np.array(reference.grasp[sl], dtype=bool),
        lyapunov=rec_V[sl],
        meta=info,
        q_error=q_error,
        success=not message,
        message=message,
        signals={
            **{n: s[sl] for n, s in plant_signals.items() if n != "load_position"},
            **{n: s[sl] for n, s in rec_signals.items()},
            **({"tau_applied": rec_u[sl]} if rec_u is not None else {}),
            **_orientation_errors(model, reference, frames, rec_q[sl]),
        },
    )


def _orientation_errors(model: Any, reference: RunReference, frames: list[str], q: np.ndarray) -> dict[str, np.ndarray]:
    """``orientation_error`` [rad], (N, F): the angle between each tool frame's
    orientation and its reference (NaN for frames without one), from the
    recorded configurations after the run; empty when no frame's is tracked."""
    R_ref = reference.tip_rotations
    if R_ref is None or not frames:
        return {}
    tracked = [i for i in range(len(frames)) if np.all(np.isfinite(R_ref[0, i]))]
    if not tracked:
        return {}
    pm, data = model.model, model.data
    fids = [model.frame_id(frames[i]) for i in tracked]
    err = np.full((q.shape[0], len(frames)), np.nan)
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(pm, data, q[k])
        for i, f in zip(tracked, fids, strict=True):
            err[k, i] = np.linalg.norm(pin.log3(R_ref[k, i].T @ data.oMf[f].rotation))
    return {"orientation_error": err}


def _record_signals(
    signals: Callable[[], dict[str, Any]], table: dict[str, np.ndarray], k: int, N: int
) -> Callable[[], dict[str, Any]] | None:
    """Store the controller's ``signals()`` of tick k in ``table`` (arrays of N
    rows, made at tick 0 from the first values' shapes). Returns the method to
    call next tick, or None when the controller records none (the loop then
    stops asking)."""
    values = signals()
    if k == 0:
        if not values:
            return None
        for name, x in values.items():
            x = np.asarray(x, dtype=float)
            table[name] = np.full((N, *x.shape), np.nan)
    for name, x in values.items():
        table[name][k] = x
    return signals


def _tables(
    plant: Plant, reference: RunReference, substeps: int, fids: list[int], hat_table: np.ndarray, hat: list[Any]
) -> RunTables:
    """Everything the stepper reads, tabulated before the run: the disturbance
    at every integrator stage's time (stages fall on half steps), and in the
    "reference" load mode the plant's grasp forces of each tick."""
    ticks = np.asarray(reference.t, dtype=float)
    N, nv = ticks.size, plant.model.nv
    H = np.diff(ticks) / substeps  # RK4 step of each control period [s]
    half_steps = np.arange(2 * substeps + 1) * 0.5
    stage_t = ticks[:-1, None] + H[:, None] * half_steps[None, :]
    W = plant.disturbance.sample(np.append(stage_t.ravel(), ticks[-1]))
    grasp = plant.grasp
    held_k = np.asarray(reference.grasp, dtype=bool) & (grasp is not None)
    ref_forces, ref_use = np.zeros((N, 2, 3)), np.zeros((N, 2))
    if grasp is not None and plant.load == "reference":
        ticks_held = np.flatnonzero(held_k)
        tab = grasp.forces_table(reference.load_acc[ticks_held])
        ref_forces[ticks_held], ref_use[ticks_held] = tab.on_tips, tab.friction_use
    return RunTables(
        W=np.ascontiguousarray(W[:-1].reshape(N - 1, 2 * substeps + 1, nv)),
        W_last=np.ascontiguousarray(W[-1], dtype=float),
        H=np.ascontiguousarray(H, dtype=float),
        held=held_k.astype(float),
        ref_forces=ref_forces,
        ref_use=ref_use,
        tool_frames=list(fids),
        substeps=int(substeps),
        hat_forces=hat_table,
        hat_held=np.array([1.0 if h else 0.0 for h in hat]),
    )


def tick_times(duration: float, control_rate: float) -> np.ndarray:
    """Tick times 0, T, ..., duration for a control rate [Hz]; :class:`InputError`
    unless the period divides the duration (to 1e-9 relative)."""
    for name, value in (("duration", duration), ("control rate", control_rate)):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise InputError(f"{name} must be a finite number > 0, got {value!r}")
    steps = duration * control_rate
    n = round(steps)
    if n < 1 or abs(steps - n) > 1e-9 * max(1.0, steps):
        raise InputError(
            f"the control period 1/{control_rate:g} s does not divide the duration {duration:g} s "
            f"({steps:.6g} periods); choose a duration that is a multiple of the period"
        )
    return np.arange(n + 1) / float(control_rate)
