r"""Sampled-data simulation: the controller at its own rate with zero-order
hold, the plant integrated with RK4 between the ticks.

* :class:`Plant` — its own :class:`RobotModel` (it may differ from the
  controller's: model mismatch), an optional :class:`FrictionGrasp` and a
  disturbance. Its acceleration is eq. 8:
  ``M q'' + C q' + G + B q' = u + J^T F - W``.
  Load acceleration "actual" (default, SCENARIO.md): the mean of the two tips'
  actual accelerations, solved exactly at every evaluation; "reference": the
  reference load acceleration of the current tick (our simple model).
* :class:`RunReference` — everything the loop reads per tick, tabulated before
  the run (joint references, the load's reference acceleration, grasp flags).
* :func:`simulate` — the loop. The grasp begins at the first tick at or after
  its start time, for the controller and the plant alike (SCENARIO.md).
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
from ..model.robot import RobotModel
from ..physics.disturbance import Disturbance, NoDisturbance
from ..physics.grasp import SINGULAR, ContactForces, FrictionGrasp
from ..results.result import SimulationResult
from .native import plant_step, resolve_engine

__all__ = ["Plant", "RunReference", "simulate", "PLANT_LOAD_MODES"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: Valid values of the plant's load-acceleration mode.
PLANT_LOAD_MODES = ("actual", "reference")


class Plant:
    """The simulated robot: eq. 8 with the grasp forces and the disturbance.

    Args:
        model: the plant's model (a perturbed copy for robustness studies).
        grasp: the load held between two tool frames, or None.
        disturbance: W(t) [N m] subtracted from the torque (eq. 8), or None.
        load: "actual" or "reference" (see the module docstring).
        torque_limit: optional actuator saturation [N m] (nv entries, > 0; e.g.
            ``model.effort_limits`` from the URDF): the commanded torque is clipped
            to +-limit before the disturbance acts (our choice of where it acts).
    """

    def __init__(
        self,
        model: RobotModel,
        grasp: FrictionGrasp | None = None,
        disturbance: Disturbance | None = None,
        load: str = "actual",
        torque_limit: np.ndarray | None = None,
    ) -> None:
        if load not in PLANT_LOAD_MODES:
            raise InputError(f"unknown plant load mode {load!r}; valid modes: {list(PLANT_LOAD_MODES)}")
        self.torque_limit = None
        if torque_limit is not None:
            lim = np.asarray(torque_limit, dtype=float)
            if lim.shape != (model.nv,) or not np.all(lim > 0) or np.any(np.isnan(lim)):
                raise InputError(f"torque_limit must be {model.nv} numbers > 0 [N m], got {torque_limit!r}")
            self.torque_limit = lim
        self.model = model.copy()
        self.grasp = grasp
        self.disturbance = disturbance or NoDisturbance(model.nv)
        if self.disturbance.nv != model.nv:
            raise InputError(f"disturbance has {self.disturbance.nv} entries, the plant has nv = {model.nv}")
        self.load = load
        self._fids = [self.model.frame_id(f) for f in grasp.frames] if grasp else []
        self._J = np.zeros((6, model.nv))  # stacked linear Jacobians of the two tips (reused)
        self._lower = np.tril_indices(model.nv, -1)
        self._branch = 1.0  # sign(f_n) found last: tried first by solve_coupled

    def reset(self) -> None:
        """Forget the branch hint of the grasp solve (done at the start of every run)."""
        self._branch = 1.0

    def acceleration(
        self,
        t: float,
        q: np.ndarray,
        v: np.ndarray,
        tau: np.ndarray,
        grasp_active: bool = False,
        a_load_ref: np.ndarray | None = None,
    ) -> tuple[np.ndarray, ContactForces | None]:
        """Joint acceleration [rad/s^2] and the contact forces (None when the load is not held)."""
        q = self.model.check_q(q)
        v = self.model.check_v(v)
        tau = self.model.check_v(tau, "tau")
        if self.load == "reference" and grasp_active and self.grasp is not None and a_load_ref is None:
            raise InputError("plant load mode 'reference' needs the reference load acceleration")
        if self.torque_limit is not None:
            tau = np.clip(tau, -self.torque_limit, self.torque_limit)
        tau_net = tau - self.disturbance(t)  # eq. 8: u - W
        held = self.grasp is not None and grasp_active
        ref_forces = None
        if self.grasp is not None and held and self.load == "reference":
            ref_forces = self.grasp._forces(np.asarray(a_load_ref, float))
        return self._accel(q, v, tau_net, held, ref_forces)

    def _accel(
        self, q: np.ndarray, v: np.ndarray, tau_net: np.ndarray, held: bool, ref_forces: ContactForces | None
    ) -> tuple[np.ndarray, ContactForces | None]:
        """:meth:`acceleration` without input checks (the simulation's inner loop):
        ``tau_net`` is the applied torque less the disturbance; ``ref_forces``
        the grasp forces of the "reference" mode (constant over a tick)."""
        model = self.model
        if not held:
            return model.forward_dynamics_unchecked(q, v, tau_net), None
        if ref_forces is not None:
            items = ((self._fids[0], ref_forces.on_tips6[0]), (self._fids[1], ref_forces.on_tips6[1]))
            return model.forward_dynamics_unchecked(q, v, tau_net, items), ref_forces
        return self._actual(q, v, tau_net)

    def _actual(self, q: np.ndarray, v: np.ndarray, tau_net: np.ndarray) -> tuple[np.ndarray, ContactForces]:
        r"""Eq. 8 with the load acceleration = the mean of the tips' actual
        accelerations (rigid grasp; SCENARIO.md), solved in closed form.

        Without the grasp the robot accelerates by ``a0`` (ABA) and the load by
        ``a_load0`` (mean of the tips' classical accelerations at a0). The
        grasp forces t_i act through the tips' world-aligned Jacobians J_i:
        ``a = a0 + M^{-1} (J_1^T t_1 + J_2^T t_2)``, so the load acceleration is
        ``a_load0 + G_1 t_1 + G_2 t_2`` with ``G_i = (J_1 + J_2)/2 M^{-1} J_i^T``;
        :meth:`FrictionGrasp.solve_coupled` solves that for the forces.
        """
        pm, data = self.model.model, self.model.data
        f1, f2 = self._fids
        a0 = pin.aba(pm, data, q, v, tau_net - self.model.damping * v)
        pin.forwardKinematics(pm, data, q, v, a0)
        acc = (
            pin.getFrameClassicalAcceleration(pm, data, f1, _LWA).linear
            + pin.getFrameClassicalAcceleration(pm, data, f2, _LWA).linear
        )
        pin.computeJointJacobians(pm, data, q)
        J = self._J
        J[:3] = pin.getFrameJacobian(pm, data, f1, _LWA)[:3]
        J[3:] = pin.getFrameJacobian(pm, data, f2, _LWA)[:3]
        Minv = pin.computeMinverse(pm, data, q)
        Minv[self._lower] = Minv.T[self._lower]  # Pinocchio fills the upper triangle
        Y = Minv @ J.T  # M^-1 [J1^T J2^T], nv x 6
        G = 0.5 * ((J[:3] + J[3:]) @ Y)
        assert self.grasp is not None
        _, forces = self.grasp.solve_coupled(0.5 * acc, G[:, :3], G[:, 3:], self._branch)
        self._branch = 1.0 if forces.normal[1] >= forces.normal[0] else -1.0
        return a0 + Y @ forces.on_tips.reshape(6), forces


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
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tips: np.ndarray
    load: np.ndarray
    load_acc: np.ndarray
    grasp: np.ndarray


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

    Args:
        plant, controller: the two sides.
        reference: per-tick references (their times are the ticks).
        q0, v0: initial state.
        tool_frames: frames whose positions are recorded (default: the grasp's).
        substeps: RK4 steps per control period (>= 1).
        max_velocity: |v| (Euclidean norm) [rad/s or m/s] above which the run has diverged.
        on_divergence: "raise" (:class:`SimulationDiverged`) or "return" (a
            truncated result with ``meta["success"] = False`` and the message).
        meta: extra settings stored in the result.
        progress: called as ``progress(k, N)`` every few hundred ticks.
        expected_grasp: the grasp the controller assumes for its feed-forward
            (default: the plant's; differs when the load's mass or mu is mismatched).
        engine: "auto", "native" (the compiled plant step, :mod:`dsc_framework.simulation.native`)
            or "python" (this module's loop); None: ``$DSC_FRAMEWORK_ENGINE`` or
            "auto". The result's ``meta["engine"]`` says which one ran.
    """
    model = plant.model
    q = model.check_q(q0).copy()
    v = model.check_v(v0, "v0").copy()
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
    pm, data = model.model, model.data

    # Expected load wrenches for the controller, from the reference load
    # acceleration (SCENARIO.md: the controller knows it without measuring q'').
    hat: list[Any] = [()] * N
    hat_table = np.zeros((N, 2, 3))  # the same forces as one array (the native engine's)
    hat_fids = (-1, -1)
    nominal = expected_grasp if expected_grasp is not None else grasp
    if nominal is not None:
        c0, c1 = (controller.model.frame_id(f) for f in nominal.frames)
        hat_fids = (c0, c1)
        held_ticks = np.flatnonzero(reference.grasp)
        table = nominal.forces_table(reference.load_acc[held_ticks]).on_tips6
        hat_table[held_ticks] = table[:, :, :3]
        for i, kk in enumerate(held_ticks.tolist()):
            hat[kk] = ((c0, table[i, 0]), (c1, table[i, 1]))

    rec_q = np.zeros((N, nq))
    rec_v = np.zeros((N, nv))
    rec_tau = np.zeros((N, nv))
    rec_w = np.zeros((N, nv))
    rec_tips = np.full((N, F, 3), np.nan)
    rec_load = np.full((N, 3), np.nan)
    rec_fc = np.zeros((N, 2, 3))
    rec_use = np.zeros((N, 2))
    rec_V = np.full(N, np.nan)

    # Everything the loop reads, tabulated before it: the disturbance at every
    # integrator stage's time (stages fall on half steps), and in the
    # "reference" load mode the plant's grasp forces of each tick.
    ticks = np.asarray(t_ticks, dtype=float)
    H = np.diff(ticks) / substeps  # RK4 step of each control period [s]
    half_steps = np.arange(2 * substeps + 1) * 0.5
    stage_t = ticks[:-1, None] + H[:, None] * half_steps[None, :]
    W = plant.disturbance.sample(np.append(stage_t.ravel(), ticks[-1]))
    W_last = W[-1]
    W = W[:-1].reshape(N - 1, 2 * substeps + 1, nv)
    held_k = np.asarray(reference.grasp, dtype=bool) & (grasp is not None)
    engine_name, native = resolve_engine(engine)
    plant_forces: list[ContactForces | None] = [None] * N
    ref_table: tuple[np.ndarray, ContactForces] | None = None  # (held ticks, their forces)
    if grasp is not None and plant.load == "reference":
        ticks_held = np.flatnonzero(held_k)
        ref_table = (ticks_held, grasp.forces_table(reference.load_acc[ticks_held]))
        if native is None:  # the Python loop reads one ContactForces per tick
            for i, kk in enumerate(ticks_held.tolist()):
                plant_forces[kk] = ContactForces(*(x[i] for x in ref_table[1]))
    limit = plant.torque_limit
    controller.reset()
    plant.reset()
    ref_q, ref_v, ref_a = reference.q, reference.v, reference.a
    same_space = nq == nv
    max_v2 = max_velocity * max_velocity
    message = ""
    k_done: int = N
    wall0 = _time.perf_counter()

    def integrate(qx: np.ndarray, dv: np.ndarray) -> np.ndarray:
        return qx + dv if same_space else np.array(pin.integrate(pm, qx, dv))

    advance = getattr(controller, "advance", None)
    if native is None:
        accel = plant._accel
        for k in range(N):
            held = bool(held_k[k])
            rf = plant_forces[k]
            rec_q[k], rec_v[k] = q, v
            pin.forwardKinematics(pm, data, q)
            for i, f in enumerate(fids):
                rec_tips[k, i] = pin.updateFramePlacement(pm, data, f).translation
            tau = controller.torque_unchecked(q, v, ref_q[k], ref_v[k], ref_a[k], hat[k])
            rec_tau[k] = tau
            if advance is not None:  # the controller's state moves once per tick, after the torque
                advance(q, v, ref_q[k], ref_v[k], ref_a[k])
            rec_V[k] = controller.lyapunov()
            u = tau if limit is None else np.clip(tau, -limit, limit)
            if k + 1 == N:  # the last tick: record the forces, no step
                rec_w[k] = W_last
                _, forces = accel(q, v, u - W_last, held, rf)
                if forces is not None:
                    rec_fc[k], rec_use[k] = forces.on_tips, forces.friction_use
                break
            Wk = W[k]
            rec_w[k] = Wk[0]
            h = float(H[k])
            # RK4 over [t_k, t_k+1) with the torque held (zero-order hold).
            for s in range(substeps):
                j = 2 * s
                a1, forces = accel(q, v, u - Wk[j], held, rf)
                if s == 0 and forces is not None:
                    rec_fc[k], rec_use[k] = forces.on_tips, forces.friction_use
                q2, v2 = integrate(q, 0.5 * h * v), v + 0.5 * h * a1
                a2, _ = accel(q2, v2, u - Wk[j + 1], held, rf)
                q3, v3 = integrate(q, 0.5 * h * v2), v + 0.5 * h * a2
                a3, _ = accel(q3, v3, u - Wk[j + 1], held, rf)
                q4, v4 = integrate(q, h * v3), v + h * a3
                a4, _ = accel(q4, v4, u - Wk[j + 2], held, rf)
                q = integrate(q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
                v = v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
            # Divergence: a non-finite state or |v| (Euclidean) above the limit.
            vv = float(v @ v)
            if not (vv < max_v2 and math.isfinite(float(q @ q))):
                t_next = float(ticks[k + 1])
                finite = math.isfinite(vv) and math.isfinite(float(q @ q))
                reason = f"|v| > {max_velocity:g}" if finite else "non-finite state"
                if on_divergence == "raise":
                    raise SimulationDiverged(t_next, q, v, reason)
                message = str(SimulationDiverged(t_next, q, v, reason))
                k_done = k + 1
                break
            if progress is not None and k % 200 == 0:
                progress(k, N)
    else:
        rec_q[0], rec_v[0] = q, v
        rec_w[:-1], rec_w[-1] = W[:, 0], W_last
        tables = (W, W_last, H, held_k, ref_table, hat, (hat_table, hat_fids))
        records = (rec_q, rec_v, rec_tau, rec_V, rec_tips, rec_fc, rec_use)
        k_done, message = _native_loop(
            native, plant, controller, reference, tables, records, fids, substeps, max_velocity, on_divergence, progress
        )
    wall = _time.perf_counter() - wall0
    if grasp is not None:  # the load's centre: the tips' mean while held (two tool frames), else the reference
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
    if not same_space:  # continuous or free joints: the error lives in the tangent space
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
        contact_forces=rec_fc[sl],
        friction_use=rec_use[sl],
        grasp_active=np.array(reference.grasp[sl], dtype=bool),
        lyapunov=rec_V[sl],
        meta=info,
        q_error=q_error,
    )


def _native_loop(
    module: Any,
    plant: Plant,
    controller: Controller,
    reference: RunReference,
    tables: tuple[Any, ...],
    records: tuple[np.ndarray, ...],
    fids: list[int],
    substeps: int,
    max_velocity: float,
    on_divergence: str,
    progress: Callable[[int, int], None] | None,
) -> tuple[int, str]:
    """The loop of :func:`simulate` with the plant stepped by the compiled
    module: one call per tick records the tool frames and the contact forces
    and integrates to the next tick in place (rows k+1 of the records).
    Returns (ticks done, divergence message or "")."""
    W, W_last, H, held_k, ref_table, hat, (hat_table, hat_fids) = tables
    rec_q, rec_v, rec_tau, rec_V, rec_tips, rec_fc, rec_use = records
    N = rec_q.shape[0]
    ref_forces = np.zeros((0,))
    if ref_table is not None:  # "reference" load: state-independent forces, recorded up front
        ticks_held, tab = ref_table
        ref_forces = np.zeros((N, 2, 3))
        ref_forces[ticks_held] = rec_fc[ticks_held] = tab.on_tips
        rec_use[ticks_held] = tab.friction_use
    native = plant_step(plant, module)
    native.bind(
        rec_q,
        rec_v,
        np.ascontiguousarray(W),
        np.ascontiguousarray(W_last, dtype=float),
        np.ascontiguousarray(H, dtype=float),
        held_k.astype(float),
        ref_forces,
        rec_tips,
        list(fids),
        rec_fc,
        rec_use,
        int(substeps),
        float(max_velocity) ** 2,
    )
    ref_q, ref_v, ref_a = reference.q, reference.v, reference.a
    limit = plant.torque_limit
    torque, lyapunov, tick = controller.torque_unchecked, controller.lyapunov, native.tick
    advance = getattr(controller, "advance", None)
    # A controller that composes outer law + the shared inverse dynamics (every
    # registered one) gets the inverse dynamics compiled too, on its own model.
    idyn = None
    if getattr(controller, "compiled_inverse_dynamics", False):
        cm = controller.model
        idyn = module.NativeInverseDynamics(cm.model, np.ascontiguousarray(cm.damping, dtype=float), *hat_fids)
        held_hat = np.array([1.0 if h else 0.0 for h in hat])
        idyn.bind(hat_table, held_hat, rec_tau)
        outer, id_torque = controller.outer_law, idyn.torque
    try:
        for k in range(N):
            q, v = rec_q[k], rec_v[k]
            if idyn is not None:
                id_torque(k, q, v, np.asarray(outer(q, v, ref_q[k], ref_v[k], ref_a[k]), dtype=float))
                tau = rec_tau[k]
            else:
                tau = torque(q, v, ref_q[k], ref_v[k], ref_a[k], hat[k])
                rec_tau[k] = tau
            if advance is not None:  # the controller's state moves once per tick, after the torque
                advance(q, v, ref_q[k], ref_v[k], ref_a[k])
            rec_V[k] = lyapunov()
            u = np.asarray(tau if limit is None else np.clip(tau, -limit, limit), dtype=float)
            status = tick(k, u)
            if status:
                t_next = float(reference.t[k + 1])
                qn, vn = rec_q[k + 1].copy(), rec_v[k + 1].copy()
                reason = f"|v| > {max_velocity:g}" if status == 1 else "non-finite state"
                if on_divergence == "raise":
                    raise SimulationDiverged(t_next, qn, vn, reason)
                return k + 1, str(SimulationDiverged(t_next, qn, vn, reason))
            if progress is not None and k % 200 == 0:
                progress(k, N)
    except RuntimeError as exc:
        text = str(exc)
        if text.startswith("dsc-grasp-unbounded") and plant.grasp is not None:
            raise plant.grasp.unbounded_error(float(text.split()[1])) from None
        if text.startswith("dsc-grasp-singular"):
            raise InputError(SINGULAR) from None
        raise
    finally:
        native.unbind()
        if idyn is not None:
            idyn.unbind()
    return N, ""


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
