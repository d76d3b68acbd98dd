r"""``ContactPlant``: the load as a rigid body held by two frictional contacts.

The robot of a :class:`~dsc_framework.model.robot.RobotModel` and a
free-floating box (the load) form one Pinocchio model (``pin.appendModel``).
Each tool frame of a :class:`~dsc_framework.physics.grasp.FrictionGrasp`
touches its face of the box through a small patch of point contacts with
Coulomb friction (the friction cone of eq. 4-5, here a law of the contact
rather than a bound on a planned squeeze); Pinocchio's constraint solver finds
the contact impulses each step. The robot part obeys the paper's eq. 8,

.. math::  M q'' + C(q, q') q' + G + B q' = u + J^T F - W,

with ``J^T F`` now the contacts' forces instead of eq. 6-7's planned ones.

Model (our choices, not the paper's; docs/contact.md has the measurements):

* The box: ``Inertia.FromBox(m, x, y, z)`` (uniform density). Its body axes are
  ``e1`` = the grasp normal (from contact 2 to contact 1), ``e3`` = the part of
  ``-gravity`` across ``e1`` ("up"; any unit vector across ``e1`` when gravity
  is along it), ``e2 = e3 x e1``; ``grasp.size`` is its extent along
  ``(e1, e2, e3)``. Contact 1 touches the ``+e1`` face, contact 2 the ``-e1``
  face (the normal points from contact 2 to contact 1, as in ``FrictionGrasp``).
* Its pose at rest: centred between the two tool frames in the grasp
  configuration (the robot's configuration at the grasp start).
* The support: until the tips take the box, it rests on a support that carries
  its weight and nothing else: a fixed plane under its bottom face at the rest
  pose (normal: the rest pose's ``e3``, up) touching the box at the bottom
  face's four corners through unilateral point contacts with practically no
  friction (:data:`~.contact_state.SUPPORT_MU`), in the same constraint
  problem as the tips' contacts. It only pushes up: it holds the box neither
  against a tip's push along its surface nor against a turn (a corner may
  lift). From the grasp start on it lets go, for good, at the end of the first
  step at which the tips hold the box (both contacts closed, with
  ``mu (N_1 + N_2)`` at least the weight across the normal: their cones can
  carry it), or the box is off the support (the support carried no force in
  the step: the box was lifted; or the box's centre has left the footprint of
  its bottom face at rest: the path took it sideways off), or at the latest
  ``release_window`` seconds after the grasp start (0: at the grasp start).
* A contact is a soft finger: a point contact at the tip, anchored on the
  face, plus a patch of ``patch_points`` points on a circle of radius
  ``patch_radius`` around it in the face plane (one point when the radius is
  0). Each patch point has its own friction cone and moves against the box
  like the centre plus the relative spin about the face normal times its
  offset, so the patch carries torsional friction (without it a held box rolls
  freely about the line through the two contacts) but no moment about the
  face's own axes: the tip may roll on the face. The anchor, the box-side
  point, stays fixed on the face while the contact sticks and is put back at
  the tip's projection once it slides, opens or is lost. The contact is *lost*
  while the tip's projection lies outside its face (the box's size); it is
  then left out of the solve.
* Friction: static = kinetic = ``mu`` (Coulomb), the exact nonlinear
  complementarity problem solved by Pinocchio's ADMM or PGS solver
  (:mod:`~dsc_framework.physics.impulses`).
* Time stepping: velocity level (semi-implicit Euler), the torque held over the
  control period, ``W(t)`` and ``B v`` (applied here: Pinocchio applies
  ``model.damping`` nowhere) at each step's start. Drift: a gap ``phi > 0``
  enters the free constraint velocity as ``phi / h`` (a contact closes only
  when the tip would reach the face within the step); a penetration and a
  sticking tip's offset from its anchor as ``baumgarte * error / h``, at most
  ``correction_speed`` (a tip that arrives inside its face is pushed out
  gently, not kicked off the box).
* While both contacts stick and the support has let go, a step may be
  ``stick_step`` long (a whole number of steps; our choice: the robot and box
  then move as one body, so a longer step costs little accuracy, measured in
  docs/contact.md). A step is a stick step when the last step left both
  contacts in ``stick`` and a stick step fits the period from there on the
  period's grid of stick steps; otherwise it is a step of ``step``. A stick
  step that ends with a contact not in ``stick`` (sliding, open or lost) is
  undone and retaken as a step of ``step`` from the state before it, so every
  change of contact state (a contact closing, opening, sliding, the support
  letting go) is stepped at ``step``.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.frame_names import append_model
from ..model.robot import RobotModel
from .contact_state import (
    CONE_EDGE,
    STATES,
    STICK_SPEED,
    SUPPORT_MU,
    ContactParameters,
    ContactRecord,
    load_axes,
    support_points,
)
from .grasp import FrictionGrasp
from .impulses import SOLVERS, ImpulseSolver, SolveStats, positive_setting

__all__ = ["ContactParameters", "ContactPlant", "ContactRecord", "SOLVERS", "STATES", "load_axes"]


def _multiple(total: float, step: float) -> tuple[int, bool]:
    """The whole number n nearest ``total / step``, and whether ``total`` is n
    steps (n >= 1, to 1e-9 relative)."""
    n = round(total / step)
    return n, n >= 1 and abs(n * step - total) <= 1e-9 * total


class ContactPlant:
    """The robot and its load as one multibody system with frictional contacts.

    Args:
        robot: the robot (copied).
        grasp: the load's mass, size and friction, and the two tool frames.
        step: the plant's time step h [s] (it must divide every control period).
        grasp_start: the time [s] from which the support may let the box go
            (``inf``: never; the robot then moves alone beside a box at rest on its support).
        grasp_q: the robot configuration at the grasp start (puts the box);
            None: the configuration given to :meth:`reset`.
        mass, size, mu: override the grasp's load mass [kg], size [m] and friction coefficient.
        baumgarte: the fraction of a penetration and of a sticking tip's drift from its
            anchor removed per step, in (0, 1].
        solver: "admm" (default) or "pgs", Pinocchio's ADMM or projected Gauss-Seidel.
        tolerance: the solver's absolute and relative tolerance (> 0).
        max_iterations: the solver's iteration limit per step (>= 1).
        max_unconverged: consecutive unconverged steps after which
            :meth:`advance` raises :class:`PhysicsError` (>= 1).
        patch_radius: the contact patch's radius [m] (0: a single point contact).
        patch_points: the number of points on the patch's circle (>= 3 with a radius).
        correction_speed: the fastest a penetration or a sticking tip's drift is
            corrected [m/s] (> 0; our choice 0.01: a tip that arrives 0.3 mm
            inside its face is pushed out over 30 ms, not kicked out at 0.6 m/s in
            one 0.1 ms step, which throws the arms off the box).
        release_window: the latest time [s] after the grasp start at which the
            support lets the box go when the tips have not taken it before
            (>= 0; 0: at the grasp start).
        stick_step: the step [s] while both contacts stick and the support has let
            go, a whole multiple of ``step`` (None: ``step``, no longer steps).
    """

    def __init__(
        self,
        robot: RobotModel,
        grasp: FrictionGrasp,
        *,
        step: float,
        grasp_start: float,
        grasp_q: np.ndarray | None = None,
        mass: float | None = None,
        size: tuple[float, float, float] | None = None,
        mu: float | None = None,
        baumgarte: float = 0.2,
        solver: str = "admm",
        tolerance: float = 1e-7,
        max_iterations: int = 1000,
        max_unconverged: int = 20,
        patch_radius: float = 0.003,
        patch_points: int = 3,
        release_window: float = 0.05,
        correction_speed: float = 0.01,
        stick_step: float | None = None,
    ) -> None:
        self.step = positive_setting("step", step, "a time step > 0 [s]")
        self.set_stick_step(stick_step)
        self.grasp_start = float(grasp_start)
        if math.isnan(self.grasp_start) or self.grasp_start == -math.inf:
            raise InputError(
                f"contact plant grasp_start must be a time [s] (inf: never), got {grasp_start!r}",
                key="grasp_start",
                value=grasp_start,
                valid="a time [s] or inf",
            )
        self.mass = positive_setting("mass", grasp.mass if mass is None else mass, "a mass > 0 [kg]")
        self.mu = positive_setting("mu", grasp.mu if mu is None else mu, "a friction coefficient > 0")
        raw = grasp.size if size is None else size
        try:
            sizes = tuple(float(x) for x in raw)
        except (TypeError, ValueError):
            sizes = ()
        if len(sizes) != 3 or not all(math.isfinite(x) and x > 0 for x in sizes):
            raise InputError(
                f"contact plant size must be 3 lengths > 0 [m], got {raw!r}",
                key="size",
                value=raw,
                valid="3 lengths > 0 [m]",
            )
        self.size = sizes
        self.baumgarte = positive_setting("baumgarte", baumgarte, "a fraction in (0, 1]")
        self.correction_speed = positive_setting("correction_speed", correction_speed, "a speed > 0 [m/s]")
        if self.baumgarte > 1:
            raise InputError(
                f"contact plant baumgarte must be a fraction in (0, 1], got {baumgarte!r}",
                key="baumgarte",
                value=baumgarte,
                valid="a fraction in (0, 1]",
            )
        self.solver = solver
        self.impulses = ImpulseSolver(solver, tolerance, max_iterations, max_unconverged)
        self.patch_radius = positive_setting("patch_radius", patch_radius, "a radius >= 0 [m]", allow_zero=True)
        points = 1 if self.patch_radius == 0 else patch_points
        if not isinstance(points, int) or points < (1 if self.patch_radius == 0 else 3):
            raise InputError(
                f"contact plant patch_points must be an integer >= 3 for a patch, got {patch_points!r}",
                key="patch_points",
                value=patch_points,
                valid="an integer >= 3",
            )
        self.release_window = positive_setting("release_window", release_window, "a time >= 0 [s]", allow_zero=True)
        self.robot = robot.copy()
        self.frames = tuple(grasp.frames)
        self.axes = load_axes(grasp.normal, self.robot.gravity)
        self._grasp_q = None if grasp_q is None else self.robot.check_q(grasp_q)
        self._build_model()
        self._build_contacts(points)
        self._build_support()
        self.reset(self.robot.neutral() if self._grasp_q is None else self._grasp_q, np.zeros(self.nv_robot))

    def set_stick_step(self, stick_step: float | None) -> None:
        """Set the step [s] while both contacts stick (None: ``step``); an
        :class:`InputError` unless it is a whole multiple of the step. (Before
        :meth:`parameters` is read: the native twin takes it from there.)"""
        #: The steps of ``step`` in a stick step (1: none longer).
        self.stick_steps = self._stick_steps(stick_step)
        #: The stick step [s].
        self.stick_step = self.stick_steps * self.step

    def _stick_steps(self, stick_step: float | None) -> int:
        if stick_step is None:
            return 1
        value = positive_setting("stick_step", stick_step, "a time step > 0 [s]")
        n, whole = _multiple(value, self.step)
        if not whole:
            raise InputError(
                f"contact plant stick_step {stick_step!r} s is not a whole multiple of the step {self.step!r} s",
                key="stick_step",
                value=stick_step,
                valid=f"a whole multiple of the step {self.step!r} s (e.g. {max(n, 1) * self.step!r} s)",
            )
        return int(n)

    # ------------------------------------------------------------ building
    def _build_model(self) -> None:
        box = pin.Model()
        # The box's names: "load" and "load_joint", or with a suffix when the robot has a frame of that name.
        taken = {f.name for f in self.robot.model.frames}
        k, suffix = 1, ""
        while f"load{suffix}" in taken or f"load{suffix}_joint" in taken:
            k, suffix = k + 1, f"_{k + 1}"
        joint = box.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), f"load{suffix}_joint")
        box.appendBodyToJoint(joint, pin.Inertia.FromBox(self.mass, *self.size), pin.SE3.Identity())
        box.addBodyFrame(f"load{suffix}", joint, pin.SE3.Identity(), 0)
        # A robot whose frames share names (a joint and a link alike) appends as any other.
        self.model = append_model(
            self.robot.model, box, 0, pin.SE3.Identity(), what=f"the contact plant of robot {self.robot.name!r}"
        )
        self.data = self.model.createData()
        self.nq_robot, self.nv_robot = self.robot.nq, self.robot.nv
        self.box_joint = self.model.getJointId(f"load{suffix}_joint")
        self.tip_frames = [self.frame_index(self.robot.frame_id(f)) for f in self.frames]
        self.tip_joints = [self.model.frames[f].parentJoint for f in self.tip_frames]
        self.damping = np.zeros(self.model.nv)
        self.damping[: self.nv_robot] = self.robot.damping
        self._lower = np.tril_indices(self.model.nv, -1)

    def frame_index(self, robot_frame: int) -> int:
        """The index in :attr:`model` (robot and box) of the robot's frame
        ``robot_frame`` (its index in the robot's model): the frame of the same
        name and type, so a joint and a link of one name stay apart."""
        f = self.robot.model.frames[robot_frame]
        return int(self.model.getFrameId(f.name, f.type))

    def _build_contacts(self, points: int) -> None:
        # Face frames in the box's body frame: z = the face's outward normal (the cone's axis).
        e1, e2, e3 = np.eye(3)
        self.face_rotations = [np.column_stack([e2, e3, e1]), np.column_stack([e3, e2, -e1])]
        angles = 2.0 * np.pi * np.arange(points) / points
        #: The patch's points in the face frame's (x, y) plane [m], shape (points, 2).
        self.offsets = self.patch_radius * np.column_stack([np.cos(angles), np.sin(angles)])
        #: Per contact: the point contact at the patch's centre (body 1 the box at
        #: its face, body 2 the tip's joint), its data and its point contact by reference.
        self._centres = []
        for i in range(2):
            pc = pin.PointContactConstraintModel(
                self.model,
                self.box_joint,
                pin.SE3(self.face_rotations[i], np.zeros(3)),
                self.tip_joints[i],
                pin.SE3.Identity(),
            )
            pc.setFriction(self.mu)
            cm = pin.ConstraintModel(pc)
            self._centres.append((cm, cm.createData(), cm.extract()))
        #: Each contact's patch points for the solver: one friction cone each (its centre's).
        self._cones = [([cm] * points, [cd] * points) for cm, cd, _ in self._centres]

    def _build_support(self) -> None:
        """The support's point contacts: body 1 the world at the plane (z up),
        body 2 the box at a corner of its bottom face (placed at each step)."""
        #: The support's points on the box, body frame (4, 3).
        self.support_corners = support_points(self.size)
        self._support = []
        for corner in self.support_corners:
            pc = pin.PointContactConstraintModel(
                self.model, 0, pin.SE3.Identity(), self.box_joint, pin.SE3(np.eye(3), corner)
            )
            pc.setFriction(SUPPORT_MU)
            cm = pin.ConstraintModel(pc)
            self._support.append((cm, cm.createData(), cm.extract()))
        g = np.asarray(self.robot.gravity, dtype=float)
        n = self.axes[:, 0]
        #: The weight [N] the tips' friction must carry: its part across the grasp normal.
        self.carried_weight = float(self.mass * np.linalg.norm(g - (g @ n) * n))

    # ------------------------------------------------------------ state
    def reset(self, q0: np.ndarray, v0: np.ndarray, load_twist: np.ndarray | None = None) -> None:
        """Put the robot at (q0, v0) and the box at rest at its support pose.

        ``load_twist`` (world-aligned linear [m/s] and angular [rad/s]
        velocity, 6 numbers) is given to the box when the support releases it
        (for studies; default: at rest).
        """
        q0 = self.robot.check_q(q0)
        v0 = self.robot.check_v(v0, "v0")
        qg = q0 if self._grasp_q is None else self._grasp_q
        tips = [self.robot.frame_position(qg, f) for f in self.frames]
        quat = pin.Quaternion(self.axes).coeffs()  # (x, y, z, w)
        self._support_pose = np.concatenate([0.5 * (tips[0] + tips[1]), quat])
        self.q = np.concatenate([q0, self._support_pose])
        self.v = np.concatenate([v0, np.zeros(6)])
        self.initial_twist = None
        if load_twist is not None:
            tw = np.asarray(load_twist, dtype=float).reshape(-1)
            if tw.shape != (6,) or not np.all(np.isfinite(tw)):
                raise InputError(
                    f"load_twist must be 6 finite numbers, got {load_twist!r}",
                    key="load_twist",
                    value=load_twist,
                    valid="6 finite numbers (linear [m/s], angular [rad/s])",
                )
            self.initial_twist = tw
        self.supported = True
        self._sticking = False  # both contacts stuck after the last step, the support gone
        self._place_support()
        self._anchors: list[np.ndarray | None] = [None, None]
        self.impulses.reset()

    def _place_support(self) -> None:
        """Put the support under the box's pose in ``q``: the plane through its
        bottom face, the footprint its bottom face's rectangle."""
        nq = self.nq_robot
        self._rest_p = self.q[nq : nq + 3].copy()
        self._rest_R = self._box_rotation()
        self._plane = self._rest_p - 0.5 * self.size[2] * self._rest_R[:, 2]
        for _, _, pc in self._support:
            pc.joint1_placement.rotation[:] = self._rest_R

    @property
    def q_robot(self) -> np.ndarray:
        """The robot's configuration [nq] (a copy)."""
        return self.q[: self.nq_robot].copy()

    @property
    def v_robot(self) -> np.ndarray:
        """The robot's velocity [nv] (a copy)."""
        return self.v[: self.nv_robot].copy()

    def _box_rotation(self) -> np.ndarray:
        x, y, z, w = self.q[self.nq_robot + 3 : self.nq_robot + 7]
        return pin.Quaternion(w, x, y, z).matrix()

    def load_twist(self) -> np.ndarray:
        """The box's linear and angular velocity, world axes (6). (The free
        flyer's velocity is in the box's own frame: rotated here.)"""
        R = self._box_rotation()
        return np.concatenate([R @ self.v[self.nv_robot : self.nv_robot + 3], R @ self.v[self.nv_robot + 3 :]])

    def _release(self) -> None:
        self.supported = False
        if self.initial_twist is not None:
            R = self._box_rotation()
            self.v[self.nv_robot :] = np.concatenate([R.T @ self.initial_twist[:3], R.T @ self.initial_twist[3:]])

    def energy(self) -> float:
        """The whole system's kinetic plus potential energy [J] (robot and box)."""
        return float(pin.computeKineticEnergy(self.model, self.data, self.q, self.v)) + float(
            pin.computePotentialEnergy(self.model, self.data, self.q)
        )

    # ------------------------------------------------------------ stepping
    def steps_per_period(self, period: float) -> int:
        """The plant's steps in a control period of ``period`` s; an
        :class:`InputError` unless the step divides it."""
        period = positive_setting("period", period, "a control period > 0 [s]")
        n, whole = _multiple(period, self.step)
        if not whole:
            raise InputError(
                f"the plant step {self.step!r} s does not divide the control period {period!r} s",
                key="step",
                value=self.step,
                valid=f"a step h with period / h a whole number (e.g. {period / max(n, 1)!r} s)",
            )
        return n

    def parameters(self) -> ContactParameters:
        """The plant's constants as the native engine reads them (its twin of this class)."""
        return ContactParameters(
            nq_robot=self.nq_robot,
            nv_robot=self.nv_robot,
            box_joint=int(self.box_joint),
            tip_joints=tuple(int(j) for j in self.tip_joints),
            tip_frames=tuple(int(f) for f in self.tip_frames),
            face_rotations=np.ascontiguousarray(np.stack(self.face_rotations), dtype=float),
            offsets=np.ascontiguousarray(self.offsets, dtype=float),
            support_points=np.ascontiguousarray(self.support_corners, dtype=float),
            support_mu=SUPPORT_MU,
            carried_weight=self.carried_weight,
            size=np.array(self.size, dtype=float),
            mu=self.mu,
            baumgarte=self.baumgarte,
            correction_speed=self.correction_speed,
            step=self.step,
            stick_steps=self.stick_steps,
            damping=np.ascontiguousarray(self.damping, dtype=float),
            solvers=tuple(SOLVERS.index(name) for name in self.impulses.order),
            tolerance=self.impulses.tolerance,
            max_iterations=self.impulses.max_iterations,
            max_unconverged=self.impulses.max_unconverged,
            grasp_start=self.grasp_start,
            release_window=self.release_window,
            initial_twist=None if self.initial_twist is None else np.array(self.initial_twist, dtype=float),
            stick_speed=STICK_SPEED,
            cone_edge=CONE_EDGE,
        )

    def advance(self, t0: float, period: float, u: np.ndarray, disturbance: object | None = None) -> ContactRecord:
        """Integrate one control period from ``t0`` with the torque ``u`` held.

        ``disturbance`` is a callable ``W(t)`` [N m] (nv of the robot), or W at
        each step's start as an array (steps, nv), subtracted from the torque
        (eq. 8); None: no disturbance. Returns the record at ``t0 + period``.
        Raises :class:`PhysicsError` when the contact solve fails to converge
        for ``max_unconverged`` steps in a row.

        The period's steps are steps of ``step``, or, while both contacts stick
        (after the support let go), stick steps of ``stick_steps`` of them
        where one fits on the period's grid of stick steps (the disturbance
        then taken at the stick step's start).
        """
        n = self.steps_per_period(period)
        u = self.robot.check_v(u, "u")
        table = None
        if disturbance is not None and not callable(disturbance):
            table = np.asarray(disturbance, dtype=float)
            if table.shape != (n, self.nv_robot):
                raise InputError(
                    f"the disturbance table must have shape ({n}, {self.nv_robot}), got {table.shape}",
                    key="disturbance",
                    value=table.shape,
                    valid=f"({n}, {self.nv_robot}): W at each of the period's steps",
                )
        stats = SolveStats()
        r, k = self.stick_steps, 0
        while k < n:
            m = r if r > 1 and self._sticking and k % r == 0 and k + r <= n else 1
            t = t0 + k * self.step
            if table is not None:
                w = table[k]
            else:
                w = np.zeros(self.nv_robot) if disturbance is None else self.robot.check_v(disturbance(t), "W(t)")  # type: ignore[operator]
            if m > 1:
                saved = self._save(stats)
                raw = self._substep(t, u - w, stats, m * self.step)
                stats.steps += 1
                if not self._sticking:  # a contact slid, opened or was lost: retake it at the step
                    self._restore(saved, stats)
                    stats.retaken += 1
                    m = 1
            if m == 1:
                raw = self._substep(t, u - w, stats, self.step)
                stats.steps += 1
            k += m
        out = self._outputs(*raw)  # the period's last step
        return ContactRecord(
            time=t0 + period,
            supported=self.supported,
            iterations=stats.iterations,
            residual=stats.residual,
            unconverged=stats.unconverged,
            steps=stats.steps,
            retaken=stats.retaken,
            **out,
        )

    def _save(self, stats: SolveStats) -> tuple:
        """What a stick step changes: the state, the anchors, the warm start,
        the count of failed solves in a row and the period's statistics."""
        return (
            self.q.copy(),
            self.v.copy(),
            list(self._anchors),  # each anchor is replaced, never changed in place
            self.impulses.state(),
            (stats.iterations, stats.residual, stats.unconverged),
        )

    def _restore(self, saved: tuple, stats: SolveStats) -> None:
        """Undo a stick step (:meth:`_save`'s state back; the solver's proximal
        parameter stays as the step's solve left it: it only speeds the next solve)."""
        q, v, anchors, impulses, (stats.iterations, stats.residual, stats.unconverged) = saved
        self.q, self.v = q.copy(), v.copy()
        self._anchors = list(anchors)
        self.impulses.set_state(impulses)
        self._sticking = True  # it held before the step

    def _contact_error(self, i: int, R_box: np.ndarray, p_box: np.ndarray) -> np.ndarray | None:
        """Place contact i's centre point and compute its constraint (the box at
        ``p_box``, rotated by ``R_box``); return the tip's position relative to
        its anchor on the face, face axes (z: the gap) [m], or None when lost."""
        d = self.data
        p = d.oMf[self.tip_frames[i]].translation
        pb = R_box.T @ (p - p_box)
        sign = 1.0 if i == 0 else -1.0
        # Lost: the tip's projection is off the face, or the tip is deeper in the
        # box than its half width (it is not at this face: a box that tumbled
        # away and turned; our choice of test).
        if abs(pb[1]) > 0.5 * self.size[1] or abs(pb[2]) > 0.5 * self.size[2] or sign * pb[0] < 0:
            self._anchors[i] = None
            return None
        anchor = self._anchors[i]
        if anchor is None:  # a new anchor: the tip's projection onto the face
            anchor = self._anchors[i] = pb[1:].copy()
        box_point = np.array([sign * 0.5 * self.size[0], *anchor])
        oMj = d.oMi[self.tip_joints[i]]
        Rj = oMj.rotation
        cm, cd, pc = self._centres[i]
        # In place: the placements' translation and rotation are references into the constraint.
        pc.joint1_placement.translation[:] = box_point
        second = pc.joint2_placement
        second.translation[:] = Rj.T @ (p - oMj.translation)
        second.rotation[:] = Rj.T @ R_box @ self.face_rotations[i]
        cm.calc(self.model, d, cd)
        return self.face_rotations[i].T @ (pb - box_point)

    def _patch_jacobian(self, active: list[int], R_box: np.ndarray) -> np.ndarray:
        """The constraint Jacobian of the active contacts' patch points, 3 rows
        (face x, y, normal) per point. A point at ``o`` in the face plane moves
        against the box like the centre plus the relative spin about the normal
        times ``o`` (a soft finger, our choice): the patch carries the torsional
        friction, and a rotation of the tip about an axis in the face plane
        (rolling on the face) leaves the points' normal velocities alone."""
        m, d = self.model, self.data
        Jc = pin.getConstraintsJacobian(
            m, d, [self._centres[i][0] for i in active], [self._centres[i][1] for i in active]
        )
        w_box = pin.getJointJacobian(m, d, self.box_joint, pin.ReferenceFrame.WORLD)[3:]
        o = self.offsets
        rows = []
        for j, i in enumerate(active):
            n = R_box @ self.face_rotations[i][:, 2]
            w_tip = pin.getJointJacobian(m, d, self.tip_joints[i], pin.ReferenceFrame.WORLD)[3:]
            spin = n @ (w_tip - w_box)  # the tip's spin about the face normal, relative to the box
            block = np.repeat(Jc[None, 3 * j : 3 * j + 3], len(o), axis=0)
            block[:, 0] -= o[:, 1, None] * spin  # (spin n) x o = spin (-o_y, o_x, 0)
            block[:, 1] += o[:, 0, None] * spin
            rows.append(block.reshape(-1, m.nv))
        return np.vstack(rows)

    def _support_errors(self, R_box: np.ndarray, p_box: np.ndarray) -> np.ndarray:
        """Place the support's point contacts under the box's corners and compute
        them (the box at ``p_box``, rotated by ``R_box``); each corner's position
        against its point on the plane, plane axes (z: the gap) [m], shape (4, 3)."""
        m, d = self.model, self.data
        up = self._rest_R[:, 2]
        errors = np.zeros((len(self._support), 3))
        for j, (cm, cd, pc) in enumerate(self._support):
            p = p_box + R_box @ self.support_corners[j]
            gap = float(up @ (p - self._plane))
            pc.joint1_placement.translation[:] = p - gap * up  # the corner's foot on the plane
            pc.joint2_placement.rotation[:] = R_box.T @ self._rest_R
            cm.calc(m, d, cd)
            errors[j, 2] = gap
        return errors

    def held_rate(self) -> float:
        """The fastest damping rate [1/s] of the robot and the box moving as one
        body, at the current configuration: the largest eigenvalue of
        ``(N^T M N)^-1 N^T B N``, ``N`` the null space of the contacts' Jacobian
        (the patch points' rows of the contacts that touch their faces, anchored
        at the tips' projections). The rate a stick step must keep within the
        damping's budget: held, the arms carry the box, so it is slower than the
        free robot's (250 /s for the paper's robot's, 152 /s held)."""
        m, d = self.model, self.data
        B = np.asarray(self.damping, dtype=float)
        if not np.any(B > 0):
            return 0.0
        anchors = list(self._anchors)
        self._anchors = [None, None]
        try:
            pin.computeJointJacobians(m, d, self.q)
            pin.updateFramePlacements(m, d)
            oMb = d.oMi[self.box_joint]
            R_box, p_box = oMb.rotation.copy(), oMb.translation.copy()
            active = [i for i in range(2) if self._contact_error(i, R_box, p_box) is not None]
            M = np.array(pin.crba(m, d, self.q))
            M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
            if active:
                J = self._patch_jacobian(active, R_box)
                _, s, vt = np.linalg.svd(J)
                rank = int(np.sum(s > 1e-9 * s[0])) if s.size and s[0] > 0 else 0
                N = vt[rank:].T
            else:
                N = np.eye(m.nv)
        finally:
            self._anchors = anchors
        if N.shape[1] == 0:
            return 0.0
        L = np.linalg.cholesky(N.T @ M @ N)
        X = np.linalg.solve(L, N.T @ (B[:, None] * N))
        S = np.linalg.solve(L, X.T)  # L^-1 (N^T B N) L^-T: symmetric, the same eigenvalues
        return float(max(0.0, np.linalg.eigvalsh(0.5 * (S + S.T))[-1]))

    def resting_force(self) -> float:
        """The support's force on the box at rest [N]: the weight along the support's normal."""
        return float(max(0.0, -self.mass * (np.asarray(self.robot.gravity, dtype=float) @ self._rest_R[:, 2])))

    def _off_support(self, p_box: np.ndarray) -> bool:
        """Whether the box's centre has left the support's footprint (its bottom face at rest)."""
        d = p_box - self._rest_p
        return bool(
            abs(d @ self._rest_R[:, 0]) > 0.5 * self.size[0] or abs(d @ self._rest_R[:, 1]) > 0.5 * self.size[1]
        )

    def _drift(self, err: np.ndarray, h: float) -> np.ndarray:
        """The drift terms of the free constraint velocity, rows (x, y, normal):
        a gap phi > 0 closes within the step at the latest; a penetration and
        the tangential error from the anchor lose the fraction baumgarte per
        step, at most correction_speed."""
        vmax = self.correction_speed
        corr = np.clip(self.baumgarte * err / h, -vmax, vmax)
        corr[:, 2] = np.where(err[:, 2] > 0, err[:, 2] / h, corr[:, 2])
        return corr

    def _substep(self, t: float, tau_robot: np.ndarray, stats: SolveStats, h: float) -> tuple:
        m, d, nvr = self.model, self.data, self.nv_robot
        q, v = self.q, self.v
        pin.computeJointJacobians(m, d, q)
        pin.updateFramePlacements(m, d)
        Minv = np.array(pin.computeMinverse(m, d, q))
        Minv[self._lower] = Minv.T[self._lower]  # Pinocchio fills the upper triangle
        tau = np.zeros(m.nv)
        tau[:nvr] = tau_robot
        tau -= self.damping * v  # B v, applied here (eq. 8)
        v_free = v + h * (Minv @ (tau - pin.nle(m, d, q, v)))
        oMb = d.oMi[self.box_joint]
        R_box, p_box = oMb.rotation.copy(), oMb.translation.copy()
        errors = [self._contact_error(i, R_box, p_box) for i in range(2)]
        lost = [e is None for e in errors]
        gaps = [0.0 if e is None else float(e[2]) for e in errors]
        active = [i for i in range(2) if not lost[i]]
        normal, tangential, slip, sliding = np.zeros(2), np.zeros((2, 3)), np.zeros(2), [False, False]
        support_force = 0.0
        v_next = v_free
        if active or self.supported:
            npts = len(self.offsets)
            # Rows: the active contacts' patch points, then (while it holds the box) the support's points.
            blocks, models, datas, drift = [], [], [], []
            if active:
                blocks.append(self._patch_jacobian(active, R_box))
                models += [cm for i in active for cm in self._cones[i][0]]
                datas += [cd for i in active for cd in self._cones[i][1]]
                drift.append(self._drift(np.repeat(np.array([errors[i] for i in active]), npts, axis=0), h))
            if self.supported:
                drift.append(self._drift(self._support_errors(R_box, p_box), h))
                blocks.append(
                    pin.getConstraintsJacobian(m, d, [c[0] for c in self._support], [c[1] for c in self._support])
                )
                models += [c[0] for c in self._support]
                datas += [c[1] for c in self._support]
            J = np.vstack(blocks)
            MJt = Minv @ J.T
            g = J @ v_free + np.concatenate(drift).reshape(-1)
            lam = self.impulses.solve(t, J @ MJt, g, models, datas, (*active, self.supported), stats)
            v_next = v_free + MJt @ lam
            sigma = (J @ v_next).reshape(-1, 3)
            lam3 = lam.reshape(-1, 3)
            for j, i in enumerate(active):
                block = slice(j * npts, (j + 1) * npts)
                # The impulse acts on the tip (body 2); the box gets its opposite.
                normal[i] = lam3[block, 2].sum() / h
                ft_face = -lam3[block, :2].sum(axis=0) / h
                tangential[i] = R_box @ self.face_rotations[i][:, :2] @ ft_face
                speed = np.linalg.norm(sigma[block, :2], axis=1)
                slip[i] = float(speed.max())
                # Sliding: a point that moves and whose friction is on its cone's edge.
                edge = np.linalg.norm(lam3[block, :2], axis=1) >= CONE_EDGE * self.mu * lam3[block, 2]
                sliding[i] = bool(np.any((speed > STICK_SPEED) & edge & (lam3[block, 2] > 0)))
            if self.supported:  # the support's impulses act on the box (body 2)
                support_force = float(lam3[len(active) * npts :, 2].sum() / h)
        for i in range(2):  # a contact that does not stick lets go of its anchor (re-placed next step)
            if sliding[i] or normal[i] <= 1e-6:
                self._anchors[i] = None
        self.v = v_next
        self.q = pin.integrate(m, q, h * v_next)
        if self.supported and t >= self.grasp_start - 1e-12:
            held = bool((normal > 1e-6).all()) and self.mu * float(normal.sum()) >= self.carried_weight
            off = support_force <= 1e-6 or self._off_support(p_box)
            if held or off or t + h >= self.grasp_start + self.release_window - 1e-12:
                self._release()
        # Both contacts in stick, the support gone: the next step may be a stick step.
        self._sticking = not self.supported and all(
            not lost[i] and not sliding[i] and normal[i] > 1e-6 for i in range(2)
        )
        return normal, tangential, slip, sliding, gaps, lost, support_force

    def _outputs(self, normal, tangential, slip, sliding, gaps, lost, support_force) -> dict:
        tn = np.linalg.norm(tangential, axis=1)
        use = np.where(normal > 0, tn / (self.mu * np.maximum(normal, 1e-300)), 0.0)
        states = []
        for i in range(2):
            if lost[i]:
                states.append("lost")
            elif normal[i] <= 1e-6:
                states.append("open")
            else:
                states.append("slip" if sliding[i] else "stick")
        depth = max([-gaps[i] for i in range(2) if not lost[i]] + [0.0])
        nq = self.nq_robot
        return dict(
            position=self.q[nq : nq + 3].copy(),
            quaternion=self.q[nq + 3 : nq + 7].copy(),
            twist=self.load_twist(),
            normal=normal,
            tangential=tangential,
            tangential_norm=tn,
            friction_use=use,
            slip_speed=slip,
            states=tuple(states),
            violation=float(depth),
            support_force=float(support_force),
        )
