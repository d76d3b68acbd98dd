r"""Baseline (b): the paper's arms in MuJoCo, the DSC controller in Python.

The robot of Table 1 as MJCF: two planar 2-link arms, hinge joints about z
(gravity along -z has no effect in the plane), link mass 1.5 kg, inertia
0.18 kg m^2 about the centre of mass 0.48 m from the joint, joint damping
110 N m s/rad, integrator RK4 with a 1 ms time step (one step per control tick).
At every tick the DSC law (eq. 18-23, :class:`plain.DSCLaw`) runs in Python on
MuJoCo's own mass matrix (``mj_fullM``) and bias forces (``qfrc_bias`` = C q' + G);
the viscous friction b q' is added by hand (MuJoCo applies it as a passive force):

    u = -K - M (S1 + c2 S2 - x2d'),  K = J^T F_hat - qfrc_bias - b q'   (eq. 23)

The grasp forces of eq. 6-7 (:func:`plain.tip_forces`) are applied to the tip
bodies through ``xfrc_applied`` (massless tip bodies, so the force acts at the
tip point), computed from the **reference** load acceleration: MuJoCo is compared
with the project's plant load mode "reference". The disturbance W(t) is
subtracted from the torque in ``qfrc_applied`` by a control callback that MuJoCo
calls at every RK4 stage with the stage's time, like the project's plant.

The references (q_ref, q_ref', the load's reference acceleration, the grasp
flags) are the project's tabulated ones, from :func:`dsc_framework.config.prepare`:
both sides then simulate the same thing and only the loop is raced.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
from plain import DSCLaw, PaperConstants, multisine, tip_forces

try:
    import mujoco
except ImportError:  # pragma: no cover - depends on the environment
    mujoco = None

__all__ = ["available", "paper_mjcf", "MujocoResult", "MujocoPaperSimulation"]


def available() -> bool:
    """Whether the ``mujoco`` package is importable."""
    return mujoco is not None


def paper_mjcf(
    link_mass: float = 1.5,
    link_inertia: float = 0.18,
    link_length: float = 1.2,
    com_distance: float = 0.48,
    damping: float = 110.0,
    base_x: float = 0.6,
    axial_inertia: float = 1.0e-3,
    timestep: float = 1.0e-3,
) -> str:
    """MJCF text of the paper's robot (Table 1; SI units). Body and joint names
    follow the project's URDF (``arm1_joint1`` ... ``arm2_tip``); no geoms, so no contacts."""

    def arm(i: int, x: float) -> str:
        inertial = (
            f'<inertial pos="{com_distance} 0 0" mass="{link_mass}" '
            f'diaginertia="{axial_inertia} {link_inertia} {link_inertia}"/>'
        )
        return f"""
    <body name="arm{i}_link1" pos="{x} 0 0">
      <joint name="arm{i}_joint1" type="hinge" axis="0 0 1" damping="{damping}"/>
      {inertial}
      <body name="arm{i}_link2" pos="{link_length} 0 0">
        <joint name="arm{i}_joint2" type="hinge" axis="0 0 1" damping="{damping}"/>
        {inertial}
        <body name="arm{i}_tip" pos="{link_length} 0 0">
          <inertial pos="0 0 0" mass="0" diaginertia="0 0 0"/>
        </body>
      </body>
    </body>"""

    return f"""<mujoco model="paper_dual_arm">
  <option timestep="{timestep}" integrator="RK4" gravity="0 0 -9.81"/>
  <worldbody>{arm(1, base_x)}{arm(2, -base_x)}
  </worldbody>
</mujoco>
"""


@dataclass(frozen=True)
class MujocoResult:
    """A MuJoCo run: tick times t [s] (N,), q and q_ref [rad] (N, 4), torques
    tau [N m] (N, 4, before the disturbance) and the loop's wall time [s]."""

    t: np.ndarray
    q: np.ndarray
    q_ref: np.ndarray
    tau: np.ndarray
    wall: float

    @property
    def max_joint_error(self) -> float:
        """max over ticks and joints of |q - q_ref| [rad]."""
        return float(np.max(np.abs(self.q - self.q_ref)))


class MujocoPaperSimulation:
    """The paper scenario in MuJoCo (see the module docstring).

    Args:
        reference: the project's :class:`~dsc_framework.simulation.RunReference`
            (``prepare(scenario).reference``); its ticks must be 1 ms apart.
        constants: the paper's numbers (gains, load).
    """

    def __init__(self, reference: object, constants: PaperConstants | None = None) -> None:
        if mujoco is None:
            raise ImportError("the MuJoCo baseline needs the 'mujoco' package: pip install mujoco")
        self.reference = reference
        self.k = constants or PaperConstants()
        t = np.asarray(reference.t)  # type: ignore[attr-defined]
        self.dt = float(t[1] - t[0])
        self.m = mujoco.MjModel.from_xml_string(paper_mjcf(timestep=self.dt))
        self.d = mujoco.MjData(self.m)
        self.tips = [mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_BODY, f"arm{i}_tip") for i in (1, 2)]
        self.b = np.array(self.m.dof_damping)
        self._u = np.zeros(self.m.nv)

    def _apply(self, m: object, d: object) -> None:
        """MuJoCo's control callback, at every stage: qfrc_applied = u - W(t) (eq. 8)."""
        d.qfrc_applied[:] = self._u - multisine(d.time)  # type: ignore[attr-defined]

    def run(self) -> MujocoResult:
        """Simulate the reference's span from its first tick (state on the reference)."""
        ref, k, m, d = self.reference, self.k, self.m, self.d
        T = np.asarray(ref.t)  # type: ignore[attr-defined]
        Qr, Vr = np.asarray(ref.q), np.asarray(ref.v)  # type: ignore[attr-defined]
        A_load, grasp = np.asarray(ref.load_acc), np.asarray(ref.grasp)  # type: ignore[attr-defined]
        N, nv = T.size, m.nv
        mujoco.mj_resetData(m, d)
        d.qpos[:], d.qvel[:], d.time = Qr[0], Vr[0], float(T[0])
        law = DSCLaw(k.c1, k.c2, k.tau_f, self.dt)
        M = np.zeros((nv, nv))
        jac = [np.zeros((3, nv)), np.zeros((3, nv))]
        Q, TAU = np.zeros((N, nv)), np.zeros((N, nv))
        mujoco.set_mjcb_control(self._apply)
        try:
            wall0 = time.perf_counter()
            for i in range(N):
                mujoco.mj_forward(m, d)  # M, bias forces and tip placements at this state
                q, v = d.qpos.copy(), d.qvel.copy()
                mujoco.mj_fullM(m, d, M)
                d.xfrc_applied[:] = 0.0
                JTF = 0.0
                if grasp[i]:
                    forces = tip_forces(A_load[i, :2], k)  # eq. 6-7, reference load acceleration
                    for j, body in enumerate(self.tips):
                        mujoco.mj_jacBody(m, d, jac[j], None, body)
                        d.xfrc_applied[body, :2] = forces[j]  # the plant feels the same forces
                    JTF = jac[0][:2].T @ forces[0] + jac[1][:2].T @ forces[1]
                K = JTF - d.qfrc_bias - self.b * v  # eq. 17's K with MuJoCo's C q' + G
                u = -K - M @ law.step(q, v, Qr[i], Vr[i])  # eq. 23
                Q[i], TAU[i] = q, u
                if i + 1 == N:
                    break
                self._u = u
                mujoco.mj_step(m, d)  # RK4, u held; W(t) at each stage by the callback
            wall = time.perf_counter() - wall0
        finally:
            mujoco.set_mjcb_control(None)
        return MujocoResult(t=T.copy(), q=Q, q_ref=Qr.copy(), tau=TAU, wall=wall)
