"""A second engine's opinion: the same URDF through MuJoCo's own URDF compiler.

``dsc-sim check-model ROBOT --against mujoco`` runs :func:`compare`: at random
states (seeded) it compares, after mapping MuJoCo's joints to Pinocchio's by
name, the mass matrix M, the bias forces C v + g, gravity g and the
world-aligned Jacobians of the tool-like leaf links (every end link,
:func:`~.describe.tool_frames`), and reports the largest relative differences.

Known differences between the engines are handled, not hidden:

* the URDF is copied without ``<visual>`` and ``<collision>`` (MuJoCo would
  need the mesh files; geometry does not enter the dynamics here), with
  ``<compiler fusestatic="false" discardvisual="true" balanceinertia="false"
  inertiafromgeom="false"/>`` so that bodies joined by fixed joints stay apart
  (their Jacobians are compared at the right body) and inertias are taken as
  written; only when MuJoCo refuses the model so (it rejects massless moving
  bodies and point masses) is it compiled again with masses bounded below at
  1e-9 kg and principal moments at 1e-12 kg m^2 (``boundmass``,
  ``boundinertia``; a change of that size in M, far below :data:`TOLERANCE`
  for any robot heavier than a gram), and the report says so. Inertias MuJoCo's
  compiler still rejects (an indefinite one, principal moments on the triangle
  bound within its rounding) stop the comparison with its message;
* MuJoCo's armature is set to 0 (Pinocchio has none); joint damping and
  friction loss are in neither M nor the bias forces;
* continuous joints: Pinocchio stores (cos, sin), MuJoCo a hinge angle without
  range, atan2(sin, cos);
* DOF order: MuJoCo's DOF addresses are mapped to Pinocchio's velocity indices.

Floating bases are not compared (MuJoCo's free joint takes world-frame linear
velocities and a (w, x, y, z) quaternion: a mapping not written here), and
neither are models whose joints MuJoCo does not create one for one (mimic
joints): both give :class:`InputError`.

MuJoCo is optional (``pip install 'dsc_framework[mujoco]'``): :func:`available`.
"""

from __future__ import annotations

import importlib.util
import os
import tempfile
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError, ModelError
from ..model.robot import RobotModel
from ..model.robots import resolve_robot
from .describe import tool_frames

__all__ = ["INSTALL_HINT", "TOLERANCE", "MujocoReport", "available", "compare", "mujoco_urdf"]

#: What to do without MuJoCo.
INSTALL_HINT = "--against mujoco needs the optional package mujoco: pip install 'dsc_framework[mujoco]'"
#: Largest relative difference accepted (our choice: both engines compute in
#: double precision; 1e-6 leaves room for MuJoCo's principal-axis
#: diagonalisation of full inertia tensors and the rounding of cond(M)).
TOLERANCE = 1e-6

_COMPILER = {
    "fusestatic": "false",
    "discardvisual": "true",
    "balanceinertia": "false",
    "inertiafromgeom": "false",
    "strippath": "false",
}
#: Only when MuJoCo refuses the model without them (massless moving bodies, point masses).
_BOUNDS = {"boundmass": "1e-9", "boundinertia": "1e-12"}


def available() -> bool:
    """Whether the ``mujoco`` package can be imported."""
    return importlib.util.find_spec("mujoco") is not None


def mujoco_urdf(text: str, bounded: bool = False) -> str:
    """The URDF text without ``<visual>``/``<collision>`` elements and with the
    ``<mujoco><compiler .../></mujoco>`` settings of the module docstring
    (with the mass and inertia bounds if ``bounded``)."""
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ModelError(f"malformed URDF XML: {err}") from err
    for link in root.iter("link"):
        for tag in ("visual", "collision"):
            for el in link.findall(tag):
                link.remove(el)
    for old in root.findall("mujoco"):
        root.remove(old)
    ET.SubElement(ET.SubElement(root, "mujoco"), "compiler", {**_COMPILER, **(_BOUNDS if bounded else {})})
    return ET.tostring(root, encoding="unicode")


@dataclass(frozen=True)
class MujocoReport:
    """The largest relative differences between Pinocchio and MuJoCo.

    Attributes:
        robot: the robot's name.
        rows: (quantity, largest relative difference, what it is relative to).
        frames: the links whose Jacobians were compared.
        n_states: states compared.
        tolerance: the bound every difference must respect.
    """

    robot: str
    rows: list[tuple[str, float, str]]
    frames: list[str]
    n_states: int
    tolerance: float = TOLERANCE
    notes: list[str] = field(default_factory=list)

    @property
    def passed(self) -> bool:
        return all(bool(d <= self.tolerance) for _, d, _ in self.rows)

    def text(self) -> str:
        lines = [f"robot {self.robot!r} against MuJoCo's URDF compiler, {self.n_states} random states"]
        lines += [f"  note: {n}" for n in self.notes]
        width = max(len(q) for q, _, _ in self.rows)
        for q, d, rel in self.rows:
            status = "PASS" if d <= self.tolerance else "FAIL"
            lines.append(f"{status}  {q:<{width}}  {d:10.3e} <= {self.tolerance:g}  ({rel})")
        verdict = "Pinocchio and MuJoCo agree" if self.passed else "PINOCCHIO AND MUJOCO DISAGREE"
        lines.append(f"{verdict} (largest relative difference {max(d for _, d, _ in self.rows):.3e})")
        return "\n".join(lines)


def _load_mujoco(text: str, bounded: bool, warnings: list[str]):  # type: ignore[no-untyped-def]
    import mujoco

    fd, path = tempfile.mkstemp(suffix=".urdf", prefix="dsc_mujoco_")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(mujoco_urdf(text, bounded))
        # MuJoCo's compiler warnings (ignored <mimic>, equal limits) go to the report, not to
        # stdout and a MUJOCO_LOG.TXT in the current folder
        previous = mujoco.get_mju_user_warning()
        mujoco.set_mju_user_warning(lambda text: warnings.append(" ".join(str(text).split())))
        try:
            model = mujoco.MjModel.from_xml_path(path)
        except ValueError as err:
            raise ModelError(f"MuJoCo rejected the URDF: {str(err).splitlines()[0]}") from err
        finally:
            mujoco.set_mju_user_warning(previous)
    finally:
        os.unlink(path)
    model.dof_armature[:] = 0.0
    return model


def _full_mass_matrix(mj, data, out: np.ndarray) -> None:  # type: ignore[no-untyped-def]
    """MuJoCo's dense M into ``out``: ``mj_fullM(m, d, dst)`` since MuJoCo 3.3, ``(m, dst, d.qM)`` before."""
    import mujoco

    if hasattr(data, "qM"):
        mujoco.mj_fullM(mj, out, data.qM)
    else:
        mujoco.mj_fullM(mj, data, out)


def _joint_map(robot: RobotModel, mj) -> list[tuple[int, int, int, int, int]]:  # type: ignore[no-untyped-def]
    """Per Pinocchio joint: (idx_q, nq, idx_v, MuJoCo qpos address, MuJoCo DOF address)."""
    import mujoco

    pm = robot.model
    out = []
    for jid in range(1, pm.njoints):
        j, name = pm.joints[jid], pm.names[jid]
        if j.nv != 1:
            raise InputError(
                f"joint {name!r} has {j.nv} DOF: --against mujoco compares fixed-base models of 1-DOF joints only",
                key="robot",
                value=robot.name,
                valid="a fixed-base robot of revolute, continuous and prismatic joints",
            )
        mid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)
        if mid < 0:
            raise InputError(f"MuJoCo has no joint {name!r}", key="joint", value=name)
        out.append((j.idx_q, j.nq, j.idx_v, int(mj.jnt_qposadr[mid]), int(mj.jnt_dofadr[mid])))
    if mj.nv != robot.nv:
        raise InputError(
            f"MuJoCo's model has nv = {mj.nv}, Pinocchio's {robot.nv} (mimic or floating joints?)",
            key="robot",
            value=robot.name,
            valid="the same joints in both engines",
        )
    return out


def compare(
    spec: str, *, n_states: int = 20, seed: int = 0, free_flyer: bool = False, gravity: tuple[float, ...] | None = None
) -> MujocoReport:
    """Compare Pinocchio's and MuJoCo's M, C v + g, g and end-link Jacobians.

    Args:
        spec: a robot spec (URDF path, shipped name, ``example-robot-data:NAME``).
        n_states: random states (q within limits, v uniform in [-1, 1]).
        seed: seed of the states.
        free_flyer: refused (:class:`InputError`): floating bases are not compared.
        gravity: gravity [m/s^2] for both engines (default (0, 0, -9.81)).
    """
    import mujoco

    if free_flyer:
        raise InputError("--against mujoco compares fixed-base models only", key="free_flyer", value=True)
    if n_states < 1:
        raise InputError(f"n_states must be >= 1, got {n_states}", key="n_states", value=n_states, valid=">= 1")
    text = resolve_robot(spec).text()
    robot = RobotModel.from_urdf(text, gravity=gravity)
    compiler_warnings: list[str] = []
    try:
        mj, bounded = _load_mujoco(text, False, compiler_warnings), False
    except ModelError:
        compiler_warnings.clear()
        mj, bounded = _load_mujoco(text, True, compiler_warnings), True  # raises MuJoCo's message if still refused
    mj.opt.gravity[:] = robot.gravity
    data = mujoco.MjData(mj)
    jmap = _joint_map(robot, mj)
    perm = np.empty(robot.nv, dtype=int)
    for _, _, iv, _, dof in jmap:
        perm[iv] = dof
    frames = []
    for name in tool_frames(robot):
        bid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid >= 0:
            frames.append((name, bid))
    rng = np.random.default_rng(seed)
    worst = {"M": 0.0, "bias": 0.0, "gravity": 0.0, "jacobian": 0.0}
    weight = float(np.sum(mj.body_mass)) * float(np.linalg.norm(robot.gravity))
    for _ in range(n_states):
        q = robot.random_configuration(rng)
        v = rng.uniform(-1.0, 1.0, robot.nv)
        for iq, nq, iv, qadr, dof in jmap:
            data.qpos[qadr] = np.arctan2(q[iq + 1], q[iq]) if nq == 2 else q[iq]
            data.qvel[dof] = v[iv]
        mujoco.mj_forward(mj, data)
        M_mj = np.zeros((mj.nv, mj.nv))
        _full_mass_matrix(mj, data, M_mj)
        M_mj = M_mj[np.ix_(perm, perm)]
        bias_mj = np.array(data.qfrc_bias)[perm]
        M = robot.mass_matrix(q)
        m_scale = float(np.abs(M).max())
        worst["M"] = max(worst["M"], float(np.abs(M - M_mj).max()) / m_scale)
        # torque floor: 1e-3 of max|M| |v|^2 + weight x 1 m, as in the identity checks (our choice)
        floor = 1e-3 * (m_scale * float(v @ v) + weight)
        b = robot.nle(q, v)
        worst["bias"] = max(worst["bias"], float(np.linalg.norm(b - bias_mj)) / (float(np.linalg.norm(b)) + floor))
        for name, bid in frames:
            jacp, jacr = np.zeros((3, mj.nv)), np.zeros((3, mj.nv))
            mujoco.mj_jacBody(mj, data, jacp, jacr, bid)
            J_mj = np.vstack([jacp, jacr])[:, perm]
            J = np.reshape(robot.frame_jacobian(q, name), (6, robot.nv))
            worst["jacobian"] = max(worst["jacobian"], float(np.abs(J - J_mj).max()) / max(float(np.abs(J).max()), 1.0))
        data.qvel[:] = 0.0
        mujoco.mj_forward(mj, data)
        g, g_mj = robot.gravity_torque(q), np.array(data.qfrc_bias)[perm]
        worst["gravity"] = max(worst["gravity"], float(np.linalg.norm(g - g_mj)) / (float(np.linalg.norm(g)) + floor))
    rows = [
        ("mass matrix M", worst["M"], "max |M_pin - M_mj| / max |M_pin|"),
        ("bias forces C v + g", worst["bias"], "|b_pin - b_mj| / (|b_pin| + 1e-3 (max|M| |v|^2 + weight x 1 m))"),
        ("gravity g", worst["gravity"], "|g_pin - g_mj| / (|g_pin| + the same floor)"),
    ]
    notes = [
        f"armature set to 0; continuous joints mapped (cos, sin) -> angle; {len(jmap)} joints matched by name",
    ]
    notes += [f"MuJoCo's compiler: {w}" for w in dict.fromkeys(compiler_warnings)]
    if bounded:
        notes.append(
            "MuJoCo refused massless bodies or point masses: compiled with masses >= 1e-9 kg, moments >= 1e-12 kg m^2"
        )
    if frames:
        rows.append(("end-link Jacobians", worst["jacobian"], "max |J_pin - J_mj| / max(max |J_pin|, 1 m)"))
        notes.append("Jacobians of " + ", ".join(n for n, _ in frames))
    else:
        notes.append("no tool-like leaf link is a MuJoCo body: Jacobians not compared")
    return MujocoReport(robot.name, rows, [n for n, _ in frames], n_states, notes=notes)
