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
from ..errors import ControllerFailed, DSCError, InputError, PhysicsError, SimulationDiverged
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
    on_failure: str = "raise",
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

    The loop's stages, in order (each a function of this module):

    1. :func:`_set_up` — the inputs checked, the engine chosen, the controller's
       expected load wrenches and everything the plant reads tabulated, the
       plant stepper made (:class:`_Run`);
    2. :func:`_controller_law` — the controller's call per tick: its torque, or
       its outer law through the compiled inverse dynamics; its output checked;
    3. :func:`_tick_loop` — per tick: the divergence test, the controller, its
       ``advance`` and ``lyapunov``, the saturation, the plant's period; a
       failure ends the ticks (:class:`_End`), it does not escape them;
    4. :func:`_result` — the recorded rows up to the failure (if any) as a
       :class:`SimulationResult`, its outcome in ``meta``.

    The controller contract: per tick ``torque_unchecked(q, v, q_ref, v_ref,
    a_ref, wrench_items)`` (or, for a controller whose ``compiled_inverse_dynamics``
    is true — by default one that keeps :meth:`Controller.torque_unchecked` —
    its ``outer_law`` through the compiled inverse dynamics, native engine
    only), then ``advance(q, v, q_ref, v_ref, a_ref)`` if the controller has it
    (its state update for the next tick), then ``lyapunov()`` (V of this tick,
    which a controller may compute in ``advance``). The arrays it receives are
    read-only views (a controller cannot move the plant or the reference); a
    torque or acceleration that is not ``nv`` finite numbers, or an exception
    (``SystemExit`` included) raised by its code, ends the run as a
    :class:`~dsc_framework.errors.ControllerFailed` naming the controller and the tick.

    Args:
        plant, controller: the two sides.
        reference: per-tick references (their times are the ticks).
        q0, v0: initial state.
        tool_frames: frames whose positions are recorded (default: the grasp's).
        substeps: RK4 steps per control period (>= 1).
        max_velocity: |v| (Euclidean norm) [rad/s or m/s] above which the run has diverged.
        on_failure: what a failed run does: "raise" its exception
            (:class:`SimulationDiverged`, :class:`ControllerFailed`, a
            :class:`PhysicsError` of the plant such as :class:`GraspUnbounded`),
            or "return" the result truncated before the failing tick with
            ``success = False``, the ``message``, and ``meta["failure"]``
            (``{"kind": "diverged" | "controller" | "physics", "time", "tick", "message"}``).
        meta: extra settings stored in the result.
        progress: called as ``progress(k, N)`` every few hundred ticks.
        expected_grasp: the grasp the controller assumes for its feed-forward
            (default: the plant's; differs when the load's mass or mu is mismatched).
        engine: "auto", "native" (the compiled plant step, :mod:`dsc_framework.simulation.native`)
            or "python" (:mod:`dsc_framework.simulation.python_plant`); None: ``$DSC_FRAMEWORK_ENGINE`` or
            "auto". The result's ``meta["engine"]`` says which one ran.
    """
    if on_failure not in ("raise", "return"):
        raise InputError(
            f"on_failure must be 'raise' or 'return', got {on_failure!r}",
            key="on_failure",
            value=on_failure,
            valid=["raise", "return"],
        )
    run = _set_up(plant, controller, reference, q0, v0, tool_frames, substeps, expected_grasp, engine)
    law, release = _controller_law(run, controller)
    try:
        end = _tick_loop(run, controller, law, max_velocity, progress)
    finally:
        run.stepper.close()
        release()
    if end.failure is not None and on_failure == "raise":
        raise end.failure
    return _result(run, controller, end, meta)


@dataclass
class _Run:
    """Stage 1's product: what the ticks read and write."""

    plant: Plant
    reference: RunReference
    model: Any  # the plant's RobotModel
    frames: list[str]
    t: np.ndarray  # tick times [s], (N,)
    substeps: int
    engine: str
    module: Any  # the compiled module, or None (the Python engine)
    hat_fids: tuple[int, int] | None  # the expected load wrenches' frames in the controller's model
    hat_ticks: np.ndarray  # the ticks at which they act
    hat_wrenches: np.ndarray  # and their wrenches there, (ticks, 2, 6) [N, N m]
    tables: RunTables
    stepper: PlantStepper
    records: Any  # the stepper's Records
    W: np.ndarray  # the disturbance at the ticks, (N, nv)
    V: np.ndarray  # the controller's Lyapunov function per tick, (N,)
    u: np.ndarray | None  # the applied (clipped) torque per tick, with torque limits
    signals: dict[str, np.ndarray]  # the controller's recorded signals


@dataclass(frozen=True)
class _End:
    """Stage 3's product: how many ticks were completed and why the run stopped early."""

    ticks: int
    failure: DSCError | None
    kind: str = ""
    wall: float = 0.0


def _set_up(
    plant: Plant,
    controller: Controller,
    reference: RunReference,
    q0: np.ndarray,
    v0: np.ndarray,
    tool_frames: list[str] | None,
    substeps: int,
    expected_grasp: FrictionGrasp | None,
    engine: str | None,
) -> _Run:
    """Stage 1: check the inputs, choose the engine, tabulate the controller's
    expected load wrenches and what the plant reads, make the stepper."""
    model = plant.model
    q0 = model.check_q(q0).copy()
    v0 = model.check_v(v0, "v0").copy()
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or int(substeps) < 1:
        raise InputError(f"substeps must be an integer >= 1, got {substeps!r}", key="substeps", value=substeps)
    grasp = plant.grasp
    frames = list(tool_frames) if tool_frames is not None else (list(grasp.frames) if grasp else [])
    fids = [model.frame_id(f) for f in frames]
    t_ticks = reference.t
    N = t_ticks.size
    if N < 2:
        raise InputError("a run needs at least two control ticks")
    engine_name, module = resolve_engine(engine)

    # Expected load wrenches for the controller, from the reference load
    # acceleration (docs/paper.md, C4: the controller knows it without measuring q'').
    hat_table = np.zeros((N, 2, 3))  # their forces per tick (the compiled inverse dynamics')
    hat_fids: tuple[int, int] | None = None
    hat_ticks, hat_wrenches = np.zeros(0, dtype=int), np.zeros((0, 2, 6))
    nominal = expected_grasp if expected_grasp is not None else grasp
    if nominal is not None:
        hat_fids = (controller.model.frame_id(nominal.frames[0]), controller.model.frame_id(nominal.frames[1]))
        hat_ticks = np.flatnonzero(reference.grasp)
        hat_wrenches = nominal.forces_table(reference.load_acc[hat_ticks]).on_tips6
        hat_table[hat_ticks] = hat_wrenches[:, :, :3]
    tables = _tables(plant, reference, int(substeps), fids, hat_table, hat_ticks)
    stepper: PlantStepper
    if plant.load == "contact" and grasp is not None:
        held_ticks = np.flatnonzero(reference.grasp)
        k_grasp = int(held_ticks[0]) if held_ticks.size else None
        stepper = ContactStepper(plant, k_grasp, None if k_grasp is None else reference.q[k_grasp], t_ticks, module)
    else:
        stepper = PythonStepper(plant) if module is None else NativeStepper(plant, module)
    W = np.zeros((N, model.nv))
    W[:-1], W[-1] = tables.W[:, 0], tables.W_last
    records = stepper.reset(q0, v0, tables)
    return _Run(
        plant=plant,
        reference=reference,
        model=model,
        frames=frames,
        t=t_ticks,
        substeps=int(substeps),
        engine=engine_name,
        module=module,
        hat_fids=hat_fids,
        hat_ticks=hat_ticks,
        hat_wrenches=hat_wrenches,
        tables=tables,
        stepper=stepper,
        records=records,
        W=W,
        V=np.full(N, np.nan),
        u=np.zeros((N, model.nv)) if plant.torque_limit is not None else None,
        signals={},
    )


class _BadOutput(Exception):
    """A controller returned something that is not a torque or acceleration (the message says what)."""


def _checked(x: Any, nv: int, what: str) -> np.ndarray:
    """``x`` as nv finite float64 numbers, else :class:`_BadOutput` saying what it was.
    (The common case, a float64 array of shape (nv,), costs one dot product.)"""
    if type(x) is not np.ndarray or x.dtype != np.float64 or x.shape != (nv,):
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError):
            raise _BadOutput(f"its {what} is {_short(x)}, not {nv} numbers") from None
        if arr.shape != (nv,):
            shape = "a scalar" if arr.ndim == 0 else f"shape {arr.shape}"
            raise _BadOutput(f"its {what} has {shape}, not ({nv},): {_short(x)}")
        x = arr
    if not math.isfinite(x.dot(x)) and not np.all(np.isfinite(x)):
        bad = int(np.flatnonzero(~np.isfinite(x))[0])
        raise _BadOutput(f"its {what} is not finite ({float(x[bad])!r} at index {bad}): the controller returned it")
    return x


def _short(x: Any, limit: int = 60) -> str:
    """A value's repr, cut to ``limit`` characters for a one-line message."""
    return _cut(repr(x) if not isinstance(x, np.ndarray) else np.array2string(x, threshold=6, precision=4), limit)


def _cut(text: str, limit: int) -> str:
    """``text`` on one line, cut to ``limit`` characters."""
    text = " ".join(text.split())
    return text if len(text) <= limit else text[: limit - 3] + "..."


def _controller_law(run: _Run, controller: Controller) -> tuple[Callable[..., np.ndarray], Callable[[], None]]:
    """Stage 2: the controller's call of one tick, ``law(k, q, v, q_ref, v_ref,
    a_ref) -> tau`` (written into the records' torque row k), and what releases it.

    A controller that composes outer law + the shared inverse dynamics gets the
    inverse dynamics compiled (on its own model) on the native engine, if it
    says so (``compiled_inverse_dynamics``)."""
    nv = run.model.nv
    rec_tau = run.records.tau
    composes = type(controller).torque_unchecked is Controller.torque_unchecked
    if run.module is not None and getattr(controller, "compiled_inverse_dynamics", composes):
        idyn = NativeInverseDynamics(controller.model, run.hat_fids, run.module)
        idyn.bind(run.tables, run.records)
        outer, torque = controller.outer_law, idyn.torque

        def compiled(
            k: int, q: np.ndarray, v: np.ndarray, qr: np.ndarray, vr: np.ndarray, ar: np.ndarray
        ) -> np.ndarray:
            torque(k, q, v, _checked(outer(q, v, qr, vr, ar), nv, "acceleration (outer_law)"))
            return rec_tau[k]

        return compiled, idyn.close
    hat = _wrench_items(run)
    if composes:  # the same outer law through the same inverse dynamics, in Python
        outer, inverse_dynamics = controller.outer_law, controller.model.inverse_dynamics_unchecked

        def composed(
            k: int, q: np.ndarray, v: np.ndarray, qr: np.ndarray, vr: np.ndarray, ar: np.ndarray
        ) -> np.ndarray:
            a = _checked(outer(q, v, qr, vr, ar), nv, "acceleration (outer_law)")
            tau = rec_tau[k] = _checked(inverse_dynamics(q, v, a, hat[k]), nv, "torque")
            return tau

        return composed, lambda: None
    own_torque = controller.torque_unchecked

    def python(k: int, q: np.ndarray, v: np.ndarray, qr: np.ndarray, vr: np.ndarray, ar: np.ndarray) -> np.ndarray:
        tau = rec_tau[k] = _checked(own_torque(q, v, qr, vr, ar, hat[k]), nv, "torque")
        return tau

    return python, lambda: None


def _wrench_items(run: _Run) -> list[Any]:
    """The expected load wrenches per tick as the Python inverse dynamics takes
    them: ``((frame id, 6-vector), (frame id, 6-vector))`` while held, else ``()``."""
    items: list[Any] = [()] * run.t.size
    if run.hat_fids is not None:
        c0, c1 = run.hat_fids
        for kk, w in zip(run.hat_ticks.tolist(), run.hat_wrenches, strict=True):
            items[kk] = ((c0, w[0]), (c1, w[1]))
    return items


def _read_only(x: np.ndarray) -> np.ndarray:
    """A read-only view of ``x`` (its rows are read-only views too)."""
    view = x.view()
    view.flags.writeable = False
    return view


def _tick_loop(
    run: _Run,
    controller: Controller,
    law: Callable[..., np.ndarray],
    max_velocity: float,
    progress: Callable[[int, int], None] | None,
) -> _End:
    """Stage 3: the ticks. Returns how many were completed and the failure that
    stopped them (None: all of them): a divergence of the state, a controller's
    failure (an exception or a bad output), or the plant's (a grasp without a
    bounded solution, a contact solve that does not converge)."""
    rec = run.records
    rec_q, rec_v = _read_only(rec.q), _read_only(rec.v)
    ref_q, ref_v, ref_a = (_read_only(np.asarray(x)) for x in (run.reference.q, run.reference.v, run.reference.a))
    rec_V, rec_u, limit = run.V, run.u, run.plant.torque_limit
    t_ticks, N = run.t, run.t.size
    max_v2 = max_velocity * max_velocity
    lyapunov, step = controller.lyapunov, run.stepper.advance
    advance_controller = getattr(controller, "advance", None)
    signals = getattr(controller, "signals", None)
    controller.reset()
    wall0 = _time.perf_counter()
    k = 0
    for k in range(N):
        q, v = rec_q[k], rec_v[k]
        # Divergence (of the step that led here): a non-finite state or |v| (Euclidean)
        # above the limit; q . q < inf fails for inf and NaN alike.
        if k and not (v.dot(v) < max_v2 and q.dot(q) < math.inf):
            return _End(k, _diverged(run, controller, k, max_velocity), "diverged", _time.perf_counter() - wall0)
        qr, vr, ar = ref_q[k], ref_v[k], ref_a[k]
        try:
            tau = law(k, q, v, qr, vr, ar)
            if advance_controller is not None:
                advance_controller(q, v, qr, vr, ar)
            rec_V[k] = lyapunov()
            if signals is not None:
                signals = _record_signals(signals, run.signals, k, N)
        except _BadOutput as exc:
            failed = ControllerFailed(controller.name, float(t_ticks[k]), k, str(exc))
            return _End(k, failed, "controller", _time.perf_counter() - wall0)
        except (Exception, SystemExit) as exc:  # the controller's own code raised
            what = f"it raised {type(exc).__name__}: {_cut(str(exc), 120) or '(no message)'}"
            failed = ControllerFailed(controller.name, float(t_ticks[k]), k, what)
            failed.__cause__ = exc
            return _End(k, failed, "controller", _time.perf_counter() - wall0)
        if limit is None:
            u = tau
        else:
            u = rec_u[k] = np.clip(tau, -limit, limit)  # type: ignore[index]
        try:
            status = step(k, u)
        except PhysicsError as exc:  # the contact solve did not converge
            return _End(k, exc, "physics", _time.perf_counter() - wall0)
        if status.code:
            return _End(k, status.error(run.plant.grasp, float(t_ticks[k])), "physics", _time.perf_counter() - wall0)
        if progress is not None and k % 200 == 0:
            progress(k, N)
    return _End(N, None, "", _time.perf_counter() - wall0)


def _diverged(run: _Run, controller: Controller, k: int, max_velocity: float) -> SimulationDiverged:
    """The divergence found at tick k: why, and the fastest joint."""
    q, v = run.records.q[k], run.records.v[k]
    finite = math.isfinite(float(v.dot(v))) and math.isfinite(float(q.dot(q)))
    reason = f"|v| > {max_velocity:g}" if finite else "non-finite state"
    fast = int(np.nanargmax(np.abs(np.nan_to_num(v, nan=np.inf)))) if v.size else 0
    return SimulationDiverged(
        float(run.t[k]),
        q.copy(),
        v.copy(),
        reason,
        controller=controller.name,
        joint=velocity_joint_names(run.model)[fast] if v.size else None,
        joint_velocity=float(v[fast]) if v.size else None,
        substeps=run.substeps,
    )


def _result(run: _Run, controller: Controller, end: _End, meta: dict[str, Any] | None) -> SimulationResult:
    """Stage 4: the recorded rows before the failing tick (all of them without a
    failure; at least the first) as a :class:`SimulationResult`."""
    model, rec, frames, reference, N = run.model, run.records, run.frames, run.reference, run.t.size
    k_done = N if end.failure is None else max(end.ticks, 1)
    message = "" if end.failure is None else str(end.failure)
    grasp = run.plant.grasp
    rec_tips = rec.tips
    rec_load = np.full((N, 3), np.nan)
    plant_signals = run.stepper.signals()
    if "load_position" in plant_signals:  # the load is a body: its centre
        rec_load = plant_signals["load_position"]
    elif grasp is not None:  # the load's centre: the tips' mean while held (two tool frames), else the reference
        held_k = run.tables.held != 0.0
        rec_load[:] = reference.load
        if len(frames) == 2:
            rec_load[held_k] = rec_tips[held_k].mean(axis=1)
    sl = slice(0, k_done)
    failure = None
    if end.failure is not None:
        when = getattr(end.failure, "time", None)
        failure = {
            "kind": end.kind,
            "time": float(run.t[end.ticks]) if when is None else float(when),
            "tick": int(end.ticks),
            "message": message,
        }
    info = dict(meta or {})
    info.update(
        {
            "controller": controller.name,
            "gains": controller.describe(),
            "tool_frames": frames,
            "substeps": run.substeps,
            "plant_load": run.plant.load,
            "engine": run.engine,
            "success": end.failure is None,
            "message": message,
            "failure": failure,
            "wall_time_s": end.wall,
            "robot": {
                "name": model.name,
                "joint_names": model.joint_names,
                "nq": model.nq,
                "nv": model.nv,
                **(info.get("robot") or {}),
            },
        }
    )
    if grasp is not None:
        info.setdefault("load", {"size": list(grasp.size), "mass": grasp.mass, "mu": grasp.mu, "safety": grasp.safety})
    q_error = None
    if model.nq != model.nv:  # continuous or free joints: the error lives in the tangent space
        pm = model.model
        q_error = np.array([pin.difference(pm, reference.q[k], rec.q[k]) for k in range(k_done)])
    return SimulationResult(
        t=np.array(run.t[sl]),
        q=rec.q[sl],
        v=rec.v[sl],
        q_ref=np.array(reference.q[sl]),
        v_ref=np.array(reference.v[sl]),
        a_ref=np.array(reference.a[sl]),
        tau=rec.tau[sl],
        disturbance=run.W[sl],
        tip_positions=rec_tips[sl],
        tip_references=np.array(reference.tips[sl]),
        load_position=rec_load[sl],
        load_reference=np.array(reference.load[sl]),
        contact_forces=rec.contact_forces[sl],
        friction_use=rec.friction_use[sl],
        grasp_active=np.array(reference.grasp[sl], dtype=bool),
        lyapunov=run.V[sl],
        meta=info,
        q_error=q_error,
        success=end.failure is None,
        message=message,
        signals={
            **{n: s[sl] for n, s in plant_signals.items() if n != "load_position"},
            **{n: s[sl] for n, s in run.signals.items()},
            **({"tau_applied": run.u[sl]} if run.u is not None else {}),
            **_orientation_errors(model, reference, frames, rec.q[sl]),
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
    plant: Plant, reference: RunReference, substeps: int, fids: list[int], hat_table: np.ndarray, hat_ticks: np.ndarray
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
        hat_held=np.isin(np.arange(N), hat_ticks).astype(float),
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
