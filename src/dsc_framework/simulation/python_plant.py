r"""The Python engine: the plant of eq. 8 and its RK4 step, in Python on Pinocchio.

* :class:`Plant` — its own :class:`RobotModel` (it may differ from the
  controller's: model mismatch), an optional :class:`FrictionGrasp` and a
  disturbance. Its acceleration is eq. 8:
  ``M q'' + C q' + G + B q' = u + J^T F - W``.
  Load acceleration "actual" (default, docs/paper.md, C5): the mean of the two tips'
  actual accelerations, solved exactly at every evaluation; "reference": the
  reference load acceleration of the current tick (our simple model);
  "contact": the load is a rigid body held by frictional contacts
  (:mod:`dsc_framework.physics.contact`, stepped by :mod:`.contact_stepper`).
* :class:`PythonStepper` — the :class:`~.stepper.PlantStepper` of this engine:
  classical RK4 with the torque held over the control period.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..errors import GraspSingular, GraspUnbounded, InputError
from ..model.robot import RobotModel
from ..physics.disturbance import Disturbance, NoDisturbance
from ..physics.grasp import ContactForces, FrictionGrasp
from .stepper import OK, PlantParameters, PlantStepper, Records, RunTables, Status

__all__ = ["Plant", "PythonStepper", "PLANT_LOAD_MODES"]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

#: Valid values of the plant's load mode.
PLANT_LOAD_MODES = ("actual", "reference", "contact")


class Plant:
    """The simulated robot: eq. 8 with the grasp forces and the disturbance.

    Args:
        model: the plant's model (a perturbed copy for robustness studies).
        grasp: the load held between two tool frames, or None.
        disturbance: W(t) [N m] subtracted from the torque (eq. 8), or None.
        load: "actual", "reference" or "contact" (see the module docstring).
        contact: the contact plant's settings (``load = "contact"`` only):
            keyword arguments of :class:`~dsc_framework.physics.contact.ContactPlant`
            (``step``, ``baumgarte``, ``solver``, ``patch_radius`` ...).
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
        contact: dict[str, object] | None = None,
    ) -> None:
        if load not in PLANT_LOAD_MODES:
            raise InputError(
                f"unknown plant load mode {load!r}; valid modes: {list(PLANT_LOAD_MODES)}",
                key="plant_load",
                value=load,
                valid=list(PLANT_LOAD_MODES),
            )
        self.contact = dict(contact or {})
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
        self._reference = load == "reference"
        fids = tuple(self.model.frame_id(f) for f in grasp.frames) if grasp else None
        self.grasp_frames: tuple[int, int] | None = fids  # type: ignore[assignment]
        self._J = np.zeros((6, model.nv))  # stacked linear Jacobians of the two tips (reused)
        self._lower = np.tril_indices(model.nv, -1)
        self._branch = 1.0  # sign(f_n) found last: tried first by solve_coupled

    @property
    def parameters(self) -> PlantParameters:
        """The plant's constants for the native engine."""
        return PlantParameters(
            damping=np.ascontiguousarray(self.model.damping, dtype=float),
            grasp_frames=self.grasp_frames,
            grasp=self.grasp.law if self.grasp is not None else None,
            actual_load=self.load == "actual",
        )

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
        if held and self.load == "reference":
            assert self.grasp is not None
            ref = self.grasp.forces(np.asarray(a_load_ref, float))
            return self.acceleration_unchecked(q, v, tau_net, True, ref.on_tips6)[0], ref
        return self.acceleration_unchecked(q, v, tau_net, held)

    def acceleration_unchecked(
        self, q: np.ndarray, v: np.ndarray, tau_net: np.ndarray, held: bool, ref_tips6: np.ndarray | None = None
    ) -> tuple[np.ndarray, ContactForces | None]:
        """:meth:`acceleration` without input checks (the simulation's inner loop):
        ``tau_net`` is the applied torque less the disturbance; ``ref_tips6`` the
        grasp forces on the tips of the "reference" mode (constant over a tick),
        (2, 6). The forces are returned in the "actual" mode only."""
        model = self.model
        if not held:
            return model.forward_dynamics_unchecked(q, v, tau_net), None
        if self._reference:
            assert self.grasp_frames is not None and ref_tips6 is not None
            f1, f2 = self.grasp_frames
            return model.forward_dynamics_unchecked(q, v, tau_net, ((f1, ref_tips6[0]), (f2, ref_tips6[1]))), None
        return self._actual(q, v, tau_net)

    def _actual(self, q: np.ndarray, v: np.ndarray, tau_net: np.ndarray) -> tuple[np.ndarray, ContactForces]:
        r"""Eq. 8 with the load acceleration = the mean of the tips' actual
        accelerations (rigid grasp; docs/paper.md, C5), solved in closed form.

        Without the grasp the robot accelerates by ``a0`` (ABA) and the load by
        ``a_load0`` (mean of the tips' classical accelerations at a0). The
        grasp forces t_i act through the tips' world-aligned Jacobians J_i:
        ``a = a0 + M^{-1} (J_1^T t_1 + J_2^T t_2)``, so the load acceleration is
        ``a_load0 + G_1 t_1 + G_2 t_2`` with ``G_i = (J_1 + J_2)/2 M^{-1} J_i^T``;
        :meth:`FrictionGrasp.solve_coupled` solves that for the forces.
        """
        pm, data = self.model.model, self.model.data
        assert self.grasp is not None and self.grasp_frames is not None
        f1, f2 = self.grasp_frames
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
        _, forces = self.grasp.solve_coupled(0.5 * acc, G[:, :3], G[:, 3:], self._branch)
        self._branch = 1.0 if forces.normal[1] >= forces.normal[0] else -1.0
        return a0 + Y @ forces.on_tips.reshape(6), forces


class PythonStepper(PlantStepper):
    """The Python engine's :class:`~.stepper.PlantStepper` over a :class:`Plant`."""

    def __init__(self, plant: Plant) -> None:
        self.plant = plant
        model = plant.model
        self._pm, self._data = model.model, model.data
        self._same_space = model.nq == model.nv

    def reset(self, q0: np.ndarray, v0: np.ndarray, tables: RunTables) -> Records:
        self.plant.reset()
        self.tables = tables
        self.records = Records.start(q0, v0, tables)
        ref6 = np.zeros((tables.held.size, 2, 6))
        ref6[:, :, :3] = tables.ref_forces
        self._ref6 = ref6 if not self.plant.load == "actual" else None
        self._held = (tables.held != 0.0).tolist()
        self._H = tables.H.tolist()
        self._last = tables.held.size - 1
        return self.records

    def _integrate(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        return q + dv if self._same_space else np.array(pin.integrate(self._pm, q, dv))

    def rk4_step(
        self, q: np.ndarray, v: np.ndarray, u: np.ndarray, W: np.ndarray, h: float, held: bool, ref6: np.ndarray | None
    ) -> tuple[np.ndarray, np.ndarray, ContactForces | None]:
        """One classical RK4 step of size ``h`` [s] from (q, v) with the torque
        ``u`` held and the disturbance ``W`` (3, nv) at the step's start, middle
        and end (on the configuration manifold for nq != nv). Returns the new
        state and the contact forces of the first stage ("actual" mode)."""
        accel, integrate = self.plant.acceleration_unchecked, self._integrate
        a1, forces = accel(q, v, u - W[0], held, ref6)
        q2, v2 = integrate(q, 0.5 * h * v), v + 0.5 * h * a1
        a2, _ = accel(q2, v2, u - W[1], held, ref6)
        q3, v3 = integrate(q, 0.5 * h * v2), v + 0.5 * h * a2
        a3, _ = accel(q3, v3, u - W[1], held, ref6)
        q4, v4 = integrate(q, h * v3), v + h * a3
        a4, _ = accel(q4, v4, u - W[2], held, ref6)
        q_next = integrate(q, (h / 6.0) * (v + 2.0 * v2 + 2.0 * v3 + v4))
        return q_next, v + (h / 6.0) * (a1 + 2.0 * a2 + 2.0 * a3 + a4), forces

    def advance(self, k: int, u: np.ndarray) -> Status:
        rec, tables, pm, data = self.records, self.tables, self._pm, self._data
        q, v = rec.q[k], rec.v[k]
        pin.forwardKinematics(pm, data, q)
        for i, f in enumerate(tables.tool_frames):
            rec.tips[k, i] = pin.updateFramePlacement(pm, data, f).translation
        held = self._held[k]
        ref6 = self._ref6[k] if (held and self._ref6 is not None) else None
        try:
            if k == self._last:  # the last tick: the forces only, no step
                _, forces = self.plant.acceleration_unchecked(q, v, u - tables.W_last, held, ref6)
            else:
                Wk, h = tables.W[k], self._H[k]
                forces = None
                for s in range(tables.substeps):
                    q, v, first = self.rk4_step(q, v, u, Wk[2 * s : 2 * s + 3], h, held, ref6)
                    forces = first if s == 0 else forces
                rec.q[k + 1], rec.v[k + 1] = q, v
        except (GraspUnbounded, GraspSingular) as exc:
            return Status.of(exc)
        if forces is not None:
            rec.contact_forces[k], rec.friction_use[k] = forces.on_tips, forces.friction_use
        return OK
