r"""The model layer: a Pinocchio model and data behind one small face.

``RobotModel`` is built from a URDF (a path or the XML text). It gives the
dynamics terms of

.. math::  M(q) a + C(q, v) v + g(q) + B v = \tau + \sum_f J_f(q)^T w_f

(the paper's eq. 8 with its friction ``d = B v`` and interaction term
``J^T F``), frame placements and world-aligned Jacobians, and inverse and
forward dynamics with external wrenches at named frames.

Conventions
-----------
* Pinocchio's names and joint order: ``q`` [nq], ``v``, ``a``, ``tau`` [nv].
* A *wrench* at a frame is the world-aligned force [N] (and optionally torque
  [N m], about the frame's origin) that the environment applies **to** the
  robot at that frame's origin: a 3-vector (force only) or a 6-vector
  ``(fx, fy, fz, tx, ty, tz)``.
* Joint viscous friction ``B = diag(model.damping)`` (URDF
  ``<dynamics damping>``): Pinocchio reads it but never applies it; this layer
  adds ``B v`` once, in :meth:`inverse_dynamics` and :meth:`forward_dynamics`
  (erratum E3 of docs/paper.md: friction is counted once).
* The caller's ``pin.Model`` is copied, never mutated.
"""

from __future__ import annotations

import math
import os
import sys
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import FrameNotFound, InputError, JointNotFound, ModelError, URDFNotFound
from .frame_names import preferred_frames

__all__ = ["MAX_JOINTS", "MAX_LINKS", "RobotModel", "Wrenches"]

#: Wrenches keyed by frame name: world-aligned force (3) or force and torque (6).
Wrenches = Mapping[str, Sequence[float] | np.ndarray]

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _read_urdf_text(urdf: str | os.PathLike[str]) -> tuple[str, str | None]:
    """Return (xml_text, path or None) for a URDF path or XML string."""
    if isinstance(urdf, str) and "<robot" in urdf:
        return urdf, None
    if isinstance(urdf, str) and not urdf.strip():
        raise ModelError(f"no URDF given (got {urdf!r}): give a URDF file path or the URDF's XML text")
    if isinstance(urdf, str) and ("\n" in urdf or "<" in urdf or len(urdf) > 4096):  # text, not a path
        raise ModelError(f"the text given as a URDF ({len(urdf)} characters) is not a URDF: it has no <robot> element")
    path = Path(urdf)
    if path.is_dir():
        raise ModelError(f"{str(path)!r} is a folder, not a URDF file")
    if not path.is_file():
        raise URDFNotFound(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ModelError(f"cannot read URDF {str(path)!r}: {err}") from err
    if not text.strip():
        raise ModelError(f"URDF file {str(path)!r} is empty")
    return text, str(path)


class _StderrCapture:
    """Capture what C++ code writes to file descriptor 2 (urdfdom's parse errors)."""

    def __enter__(self) -> _StderrCapture:
        import tempfile

        self.text = ""
        self._tmp = tempfile.TemporaryFile(mode="w+b")
        try:
            sys.stderr.flush()
            self._saved = os.dup(2)
            os.dup2(self._tmp.fileno(), 2)
        except OSError:  # no usable fd 2: capture nothing
            self._saved = -1
        return self

    def __exit__(self, *exc: object) -> None:
        if self._saved >= 0:
            os.dup2(self._saved, 2)
            os.close(self._saved)
        self._tmp.seek(0)
        self.text = self._tmp.read().decode("utf-8", "replace")
        self._tmp.close()


#: Most moving joints and links of a URDF dsc-sim loads (our choice: the
#: largest robots it is meant for have a few dozen; check-model's identity
#: checks and a run's figures grow with the square of the joints, and the
#: URDF parser with the links).
MAX_JOINTS = 128
MAX_LINKS = 2000
#: Joint types with no degree of freedom.
_FIXED = ("fixed",)

#: The numeric attributes a URDF's elements hold, by element path under a
#: link or joint, with how many numbers each takes (our list: those the
#: dynamics use; urdfdom reads an unparsable one as 0 and says so on stderr only).
#: A link's mass has its own check (finite and >= 0) in :func:`_check_structure`.
_LINK_NUMBERS = {
    "inertial/origin": {"xyz": 3, "rpy": 3},
    "inertial/inertia": {k: 1 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")},
}
_JOINT_NUMBERS = {
    "origin": {"xyz": 3, "rpy": 3},
    "axis": {"xyz": 3},
    "limit": {"lower": 1, "upper": 1, "effort": 1, "velocity": 1},
    "dynamics": {"damping": 1, "friction": 1},
}


def _check_numbers(kind: str, element: ET.Element, where: str, spec: dict[str, dict[str, int]]) -> None:
    """Each numeric attribute of ``element``'s children in ``spec`` holds that
    many finite numbers; :class:`ModelError` naming the link or joint, the
    attribute and its value otherwise (the URDF parser would read it as 0)."""
    for path, attributes in spec.items():
        for child in element.findall(path):
            for attribute, count in attributes.items():
                text = child.get(attribute)
                if text is None:
                    continue
                try:
                    values = [float(x) for x in text.split()]
                except ValueError:
                    values = []
                if len(values) != count or not all(math.isfinite(x) for x in values):
                    what = "a finite number" if count == 1 else f"{count} finite numbers"
                    tag = path.rsplit("/", 1)[-1]
                    shown = repr(text) if len(text) <= 40 else repr(text[:35]) + "..."
                    raise ModelError(
                        f"{kind} {element.get('name')!r} in {where}: <{tag} {attribute}={shown}> is not {what}; "
                        "the URDF parser would take it as 0"
                    )


def _is_numbers(value: object) -> bool:
    """A real number, or a non-empty list of them (booleans and strings are not)."""
    items = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
    return len(items) > 0 and all(
        isinstance(x, (int, float, np.integer, np.floating)) and not isinstance(x, (bool, np.bool_)) for x in items
    )


def _check_structure(root: ET.Element, where: str) -> None:
    """The structural errors Pinocchio's URDF parser reports only on stderr:
    joints naming links that do not exist, duplicate names, missing elements."""
    links = [link.get("name") for link in root.findall("link")]
    if not links:
        raise ModelError(f"URDF {where} has no <link>")
    moving = sum(j.get("type") not in _FIXED for j in root.findall("joint"))
    if moving > MAX_JOINTS or len(links) > MAX_LINKS:
        raise ModelError(
            f"URDF {where} has {moving} moving joints and {len(links)} links; dsc-sim loads at most "
            f"{MAX_JOINTS} moving joints and {MAX_LINKS} links (its checks and figures grow with the square "
            "of the joints)"
        )
    seen: set[str | None] = set()
    for name in links:
        if name is None:
            raise ModelError(f"URDF {where} has a <link> without a name")
        if name in seen:
            raise ModelError(f"URDF {where} has two links named {name!r}")
        seen.add(name)
    for link in root.findall("link"):
        _check_numbers("link", link, where, _LINK_NUMBERS)
    for joint in root.findall("joint"):
        _check_numbers("joint", joint, where, _JOINT_NUMBERS)
    for link in root.findall("link"):
        mass = link.find("inertial/mass")
        if mass is None:
            continue
        text = mass.get("value")
        try:
            value = float(text) if text is not None else math.nan
        except ValueError:
            value = math.nan
        if not value >= 0.0 or math.isinf(value):
            raise ModelError(
                f"link {link.get('name')!r} in {where} has mass value={text!r}; "
                "a mass must be a finite number >= 0 [kg]"
            )
    joint_names: set[str] = set()
    for joint in root.findall("joint"):
        jname = joint.get("name")
        if not jname:
            raise ModelError(f"URDF {where} has a <joint> without a name")
        if jname in joint_names:
            raise ModelError(f"URDF {where} has two joints named {jname!r}")
        joint_names.add(jname)
        for tag in ("parent", "child"):
            found = joint.find(tag)
            end = found.get("link") if found is not None else None
            if end is None:
                raise ModelError(f"joint {jname!r} in {where} has no <{tag} link=...>")
            if end not in seen:
                raise ModelError(
                    f"joint {jname!r} in {where} names {tag} link {end!r}, which does not exist; "
                    f"links: {', '.join(repr(n) for n in links)}"
                )


class RobotModel:
    """A robot's kinematics and dynamics, computed by Pinocchio.

    Build it with :meth:`from_urdf`; or wrap an existing ``pin.Model`` (it is
    copied). Each instance owns its ``pin.Data``: use one instance per thread.
    """

    def __init__(self, model: pin.Model, *, name: str | None = None, source: str | None = None) -> None:
        if model.nv == 0:
            raise ModelError(f"robot {model.name!r} has no moving joint (nv = 0)")
        self.model = pin.Model(model)
        self.data = self.model.createData()
        self.name = name or self.model.name
        #: Where the model came from: a URDF path, "<string>", or None.
        self.source = source
        self.damping = np.array(self.model.damping, dtype=float).copy()
        self._frame_names = [f.name for f in self.model.frames]
        # A name several frames hold (a joint and a link alike) means its link's frame.
        self._frame_ids: dict[str, int] = preferred_frames(self.model)
        self._fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            self._fext.append(pin.Force.Zero())
        # References to the vector's elements (writing to them writes into the vector),
        # the joints loaded by the last call, and each frame's (parent joint, offset).
        self._fext_refs = [self._fext[i] for i in range(self.model.njoints)]
        self._touched: list[int] = []
        self._frame_parent: dict[int, tuple[int, np.ndarray]] = {}

    # ------------------------------------------------------------ building
    @classmethod
    def from_urdf(
        cls,
        urdf: str | os.PathLike[str],
        *,
        gravity: Sequence[float] | None = None,
        root_joint: pin.JointModel | None = None,
        where: str | None = None,
    ) -> RobotModel:
        """Build from a URDF path or XML text.

        Args:
            urdf: a file path, or the URDF's XML text.
            where: what to call the URDF in error messages when ``urdf`` is
                text (e.g. the file it was read from); default: its path, or
                "<string>".
            gravity: gravity vector [m/s^2] in the world frame; Pinocchio's
                default (0, 0, -9.81) when omitted.
            root_joint: optional root joint (e.g. ``pin.JointModelFreeFlyer()``).

        Raises:
            URDFNotFound: the path does not exist.
            ModelError: malformed XML or a URDF Pinocchio rejects.
        """
        text, path = _read_urdf_text(urdf)
        where = path or where or "<string>"
        try:
            root = ET.fromstring(text)
        except ET.ParseError as err:
            raise ModelError(f"malformed URDF XML in {where}: {err}") from err
        if root.tag != "robot":
            raise ModelError(f"{where} is not a URDF: root element is <{root.tag}>, expected <robot>")
        _check_structure(root, where)
        with _StderrCapture() as captured:
            try:
                if root_joint is None:
                    model = pin.buildModelFromXML(text)
                else:
                    model = pin.buildModelFromXML(text, root_joint)
                error = None
            except Exception as err:  # Pinocchio raises ValueError/RuntimeError/...
                error = err
        if error is not None:
            # urdfdom writes its reason to the C stderr only: add the first lines of it.
            reason = " ".join(line.strip() for line in captured.text.splitlines()[:4] if line.strip())
            raise ModelError(f"Pinocchio rejected the URDF {where}: {error} {reason}".rstrip()) from error
        if gravity is not None:
            g = np.asarray(gravity, dtype=float)
            if g.shape != (3,) or not np.all(np.isfinite(g)):
                raise InputError(f"gravity must be 3 finite numbers [m/s^2], got {gravity!r}")
            model.gravity.linear = g
        return cls(model, name=root.get("name") or model.name, source=where)

    def copy(self) -> RobotModel:
        """An independent copy (its own ``pin.Data``)."""
        return RobotModel(self.model, name=self.name, source=self.source)

    @property
    def armature(self) -> np.ndarray:
        """The motors' reflected inertia per velocity coordinate [kg m^2 or kg]
        (Pinocchio's ``model.armature``; added to M's diagonal by CRBA, ABA and RNEA)."""
        return np.array(self.model.armature, dtype=float)

    def with_armature(self, armature: Mapping[str, float | Sequence[float]]) -> RobotModel:
        """A copy with the given joints' reflected motor inertia (joint name ->
        [kg m^2], or kg for a prismatic joint; one number per velocity
        coordinate of a multi-DOF joint), the others' kept. Pinocchio's CRBA,
        ABA and RNEA read it, so M, the forward and the inverse dynamics and
        both engines' plant steps include it.

        Raises:
            JointNotFound: a name that is not a joint of the model.
            InputError: a value that is not a finite number >= 0 (or the wrong count).
        """
        model = pin.Model(self.model)
        values = np.array(model.armature, dtype=float)
        for name, value in armature.items():
            sl = self.joint_velocity_slice(name)
            arr = np.atleast_1d(np.asarray(value, dtype=float)) if _is_numbers(value) else None
            if arr is None or arr.size not in (1, sl.stop - sl.start) or not np.all(np.isfinite(arr) & (arr >= 0)):
                raise InputError(
                    f"armature of joint {name!r} must be a number >= 0 [kg m^2] "
                    f"(or {sl.stop - sl.start} of them, one per velocity coordinate), got {value!r}",
                    key=name,
                    value=value,
                    valid="a number >= 0",
                )
            values[sl] = arr
        model.armature = values
        return RobotModel(model, name=self.name, source=self.source)

    # ------------------------------------------------------------ sizes and names
    @property
    def nq(self) -> int:
        """Size of a configuration vector q."""
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        """Size of a velocity, acceleration or torque vector."""
        return int(self.model.nv)

    @property
    def gravity(self) -> np.ndarray:
        """Gravity vector [m/s^2] in the world frame."""
        return np.array(self.model.gravity.linear)

    @property
    def frame_names(self) -> list[str]:
        return list(self._frame_names)

    @property
    def joint_names(self) -> list[str]:
        """Names of the moving joints (Pinocchio's order, without "universe")."""
        return list(self.model.names)[1:]

    def frame_id(self, name: str) -> int:
        """Index of a frame by name; :class:`FrameNotFound` lists the valid names.

        A name that several frames hold (a joint and a link alike) means the
        link's frame (:func:`~.frame_names.preferred_frames`)."""
        try:
            return self._frame_ids[name]
        except (KeyError, TypeError):
            raise FrameNotFound(name, list(dict.fromkeys(self._frame_names))) from None

    def joint_id(self, name: str) -> int:
        """Pinocchio joint index by name; :class:`JointNotFound` lists the valid names."""
        if name in self.model.names and name != "universe":
            return int(self.model.getJointId(name))
        raise JointNotFound(name, self.joint_names)

    def joint_velocity_slice(self, name: str) -> slice:
        """The slice of v (and tau) that belongs to a joint."""
        j = self.model.joints[self.joint_id(name)]
        return slice(j.idx_v, j.idx_v + j.nv)

    @property
    def lower_limits(self) -> np.ndarray:
        return np.array(self.model.lowerPositionLimit)

    @property
    def upper_limits(self) -> np.ndarray:
        return np.array(self.model.upperPositionLimit)

    @property
    def velocity_limits(self) -> np.ndarray:
        return np.array(self.model.velocityLimit)

    @property
    def effort_limits(self) -> np.ndarray:
        return np.array(self.model.effortLimit)

    def link_masses(self) -> dict[str, float]:
        """Mass [kg] carried by each moving joint's body (links merged by fixed joints)."""
        return {self.model.names[i]: float(self.model.inertias[i].mass) for i in range(1, self.model.njoints)}

    # ------------------------------------------------------------ validation
    def check_q(self, q: object) -> np.ndarray:
        """q as a float array of size nq, or :class:`InputError`."""
        return self._check(q, self.nq, "q", "nq")

    def check_v(self, v: object, name: str = "v") -> np.ndarray:
        """A velocity-sized vector (v, a, tau) as a float array of size nv."""
        return self._check(v, self.nv, name, "nv")

    def _check(self, x: object, n: int, name: str, size_name: str) -> np.ndarray:
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as err:
            raise InputError(f"{name} must be a vector of {n} numbers, got {x!r}") from err
        if arr.shape != (n,):
            raise InputError(f"{name} has shape {arr.shape}, expected ({n},) = {size_name} of robot {self.name!r}")
        if not np.all(np.isfinite(arr)):
            bad = [i for i in range(n) if not np.isfinite(arr[i])]
            raise InputError(f"{name} has non-finite entries at indices {bad}: {arr}")
        return arr

    # ------------------------------------------------------------ configuration space
    def neutral(self) -> np.ndarray:
        return np.array(pin.neutral(self.model))

    def integrate(self, q: np.ndarray, dv: np.ndarray) -> np.ndarray:
        """q (+) dv on the configuration manifold (works for nq != nv)."""
        return np.array(pin.integrate(self.model, self.check_q(q), self.check_v(dv, "dv")))

    def difference(self, q0: np.ndarray, q1: np.ndarray) -> np.ndarray:
        """The tangent vector dv with q0 (+) dv = q1."""
        return np.array(pin.difference(self.model, self.check_q(q0), self.check_q(q1)))

    def random_configuration(self, rng: np.random.Generator) -> np.ndarray:
        """A random configuration, uniform within finite joint limits (seeded by ``rng``).

        Unbounded or continuous joints take angles in [-pi, pi]; free-flyer
        translations in [-1, 1] m.
        """
        q = self.neutral()
        for j in self.model.joints[1:]:
            lo = np.array(self.model.lowerPositionLimit[j.idx_q : j.idx_q + j.nq])
            hi = np.array(self.model.upperPositionLimit[j.idx_q : j.idx_q + j.nq])
            dv = np.zeros(self.nv)
            if j.nq == j.nv and np.all(np.isfinite(lo)) and np.all(np.isfinite(hi)) and np.all(hi - lo < 1e6):
                q[j.idx_q : j.idx_q + j.nq] = rng.uniform(lo, hi)
                continue
            span = np.pi if j.nv <= 3 else 1.0
            dv[j.idx_v : j.idx_v + j.nv] = rng.uniform(-span, span, j.nv)
            q = np.array(pin.integrate(self.model, q, dv))
        return q

    # ------------------------------------------------------------ dynamics terms
    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """The joint-space inertia matrix M(q) [nv x nv], symmetric."""
        q = self.check_q(q)
        M = pin.crba(self.model, self.data, q)
        return np.triu(M) + np.triu(M, 1).T

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """C(q, v) [nv x nv] with C v the Coriolis and centrifugal torques and
        dM/dt - 2 C skew-symmetric (Pinocchio's Christoffel factorisation)."""
        return np.array(pin.computeCoriolisMatrix(self.model, self.data, self.check_q(q), self.check_v(v)))

    def nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Nonlinear effects C(q, v) v + g(q) [N m] (without joint friction)."""
        return np.array(pin.nonLinearEffects(self.model, self.data, self.check_q(q), self.check_v(v)))

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """g(q) [N m], the paper's G(q)."""
        return np.array(pin.computeGeneralizedGravity(self.model, self.data, self.check_q(q)))

    def friction_torque(self, v: np.ndarray) -> np.ndarray:
        """Joint viscous friction B v [N m], the paper's d = b q'."""
        return self.damping * self.check_v(v)

    def minverse(self, q: np.ndarray) -> np.ndarray:
        """M(q)^-1 [nv x nv], symmetric."""
        Minv = pin.computeMinverse(self.model, self.data, self.check_q(q))
        return np.triu(Minv) + np.triu(Minv, 1).T

    def kinetic_energy(self, q: np.ndarray, v: np.ndarray) -> float:
        """Kinetic energy v^T M v / 2 [J]."""
        return float(pin.computeKineticEnergy(self.model, self.data, self.check_q(q), self.check_v(v)))

    def potential_energy(self, q: np.ndarray) -> float:
        """Gravitational potential energy [J]."""
        return float(pin.computePotentialEnergy(self.model, self.data, self.check_q(q)))

    # ------------------------------------------------------------ frames
    def frame_placement(self, q: np.ndarray, frame: str) -> pin.SE3:
        """World placement of a frame (a copy)."""
        fid = self.frame_id(frame)
        q = self.check_q(q)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.SE3(pin.updateFramePlacement(self.model, self.data, fid))

    def frame_position(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World position [m] of a frame's origin."""
        return np.array(self.frame_placement(q, frame).translation)

    def frame_jacobian(self, q: np.ndarray, frame: str) -> np.ndarray:
        """World-aligned Jacobian [6 x nv] of a frame: (linear; angular) velocity
        of the frame's origin in world axes is ``J v``."""
        fid = self.frame_id(frame)
        q = self.check_q(q)
        return np.array(pin.computeFrameJacobian(self.model, self.data, q, fid, _LWA))

    def frame_velocity(self, q: np.ndarray, v: np.ndarray, frame: str) -> np.ndarray:
        """World-aligned (linear; angular) velocity [m/s; rad/s] of a frame's origin."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self.check_q(q), self.check_v(v))
        return np.array(pin.getFrameVelocity(self.model, self.data, fid, _LWA).vector)

    def frame_acceleration(self, q: np.ndarray, v: np.ndarray, a: np.ndarray, frame: str) -> np.ndarray:
        """World-aligned classical acceleration (linear; angular) [m/s^2; rad/s^2]
        of a frame's origin: ``J a + J' v``."""
        fid = self.frame_id(frame)
        pin.forwardKinematics(self.model, self.data, self.check_q(q), self.check_v(v), self.check_v(a, "a"))
        return np.array(pin.getFrameClassicalAcceleration(self.model, self.data, fid, _LWA).vector)

    def frame_drift(self, q: np.ndarray, v: np.ndarray, frame: str) -> np.ndarray:
        """The drift term ``J'(q, v) v`` [6]: the frame's classical acceleration at a = 0."""
        return self.frame_acceleration(q, v, np.zeros(self.nv), frame)

    # ------------------------------------------------------------ wrenches
    def _check_wrench(self, frame: str, w: object) -> np.ndarray:
        try:
            arr = np.asarray(w, dtype=float)
        except (TypeError, ValueError) as err:
            raise InputError(f"wrench at frame {frame!r} must be 3 or 6 numbers, got {w!r}") from err
        if arr.shape not in ((3,), (6,)):
            raise InputError(
                f"wrench at frame {frame!r} has shape {arr.shape}; expected (3,) (force [N]) "
                "or (6,) (force [N], torque [N m])"
            )
        if not np.all(np.isfinite(arr)):
            raise InputError(f"wrench at frame {frame!r} is not finite: {arr}")
        return arr

    def external_forces(self, q: np.ndarray, wrenches: Wrenches | None) -> pin.StdVec_Force:
        """Pinocchio's ``fext`` (one force per joint, in that joint's local frame)
        for world-aligned wrenches at named frames.

        The returned vector is owned by this model and reused between calls.
        """
        q = self.check_q(q)
        for jid in self._touched:  # only the joints a previous call loaded
            self._fext_refs[jid].setZero()
        self._touched = []
        if not wrenches:
            return self._fext
        items = self.wrench_items(wrenches)
        pin.forwardKinematics(self.model, self.data, q)
        return self._fill_fext(items)

    def _fill_fext(self, items: Sequence[tuple[int, np.ndarray]]) -> pin.StdVec_Force:
        """Add world-aligned wrenches (frame id, 3/6-vector) to ``self._fext``.

        Requires ``self.data.oMi`` for the current q (forward kinematics done).
        A force f and torque t, world-aligned at the frame origin p, act on the
        parent joint i (placement R_i, p_i) as f_i = R_i^T f and
        t_i = R_i^T (t + (p - p_i) x f).
        """
        for fid, w in items:
            if fid not in self._frame_parent:
                frame = self.model.frames[fid]
                self._frame_parent[fid] = (int(frame.parentJoint), np.array(frame.placement.translation))
            jid, p_local = self._frame_parent[fid]
            oMi = self.data.oMi[jid]
            R = oMi.rotation
            # In the joint's axes: f_i = R^T f, t_i = R^T t + p_local x f_i.
            force = R.T @ w[:3]
            x, y, z = p_local
            fx, fy, fz = force
            torque = np.array((y * fz - z * fy, z * fx - x * fz, x * fy - y * fx))  # p_local x f_i
            if w.size == 6:
                torque = torque + R.T @ w[3:]
            fi = self._fext_refs[jid]
            fi.linear = fi.linear + force
            fi.angular = fi.angular + torque
            self._touched.append(jid)
        return self._fext

    def wrench_torque(self, q: np.ndarray, wrenches: Wrenches) -> np.ndarray:
        """The joint torque [N m] the wrenches produce, ``sum_f J_f^T w_f``,
        computed by Pinocchio's RNEA from ``fext`` (not from Jacobians)."""
        q = self.check_q(q)
        zero = np.zeros(self.nv)
        fext = self.external_forces(q, wrenches)
        tau = pin.rnea(self.model, self.data, q, zero, zero, fext)
        base = pin.computeGeneralizedGravity(self.model, self.data, q)
        return np.array(base - tau)

    def inverse_dynamics(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, wrenches: Wrenches | None = None
    ) -> np.ndarray:
        """Joint torque [N m] that gives acceleration ``a`` under ``wrenches``:
        ``tau = M a + C v + g + B v - sum J^T w`` (eq. 8 solved for u, W = 0)."""
        q = self.check_q(q)
        v = self.check_v(v)
        a = self.check_v(a, "a")
        fext = self.external_forces(q, wrenches)
        tau = pin.rnea(self.model, self.data, q, v, a, fext)
        return np.array(tau) + self.damping * v

    def forward_dynamics(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, wrenches: Wrenches | None = None
    ) -> np.ndarray:
        """Joint acceleration [rad/s^2] under torque ``tau`` and ``wrenches``:
        ``a = M^-1 (tau - C v - g - B v + sum J^T w)`` (eq. 8), by Pinocchio's ABA."""
        q = self.check_q(q)
        v = self.check_v(v)
        tau = self.check_v(tau, "tau")
        fext = self.external_forces(q, wrenches)
        return np.array(pin.aba(self.model, self.data, q, v, tau - self.damping * v, fext))

    # ------------------------------------------------------------ unchecked fast paths
    def wrench_items(self, wrenches: Wrenches) -> list[tuple[int, np.ndarray]]:
        """Validate wrenches once: (frame id, 6-vector force/torque) pairs for the fast paths."""
        items = []
        for name, w in wrenches.items():
            arr = self._check_wrench(name, w)
            items.append((self.frame_id(name), arr if arr.size == 6 else np.concatenate([arr, np.zeros(3)])))
        return items

    def wrench_torque_unchecked(self, q: np.ndarray, items: Sequence[tuple[int, np.ndarray]]) -> np.ndarray:
        r"""``sum_f J_f(q)^T w_f`` [N m] from Pinocchio's world-aligned frame
        Jacobians, without input checks (items as :meth:`wrench_items`).

        The same torque as the ``fext`` route of :meth:`wrench_torque`
        (``tests/model/test_robot.py`` checks it), at a fraction of its cost: no
        ``pin.Force`` objects are touched.
        """
        pm, data = self.model, self.data
        pin.computeJointJacobians(pm, data, q)
        out = np.zeros(pm.nv)
        for fid, w in items:
            out += pin.getFrameJacobian(pm, data, fid, _LWA).T @ w
        return out

    def forward_dynamics_unchecked(
        self, q: np.ndarray, v: np.ndarray, tau: np.ndarray, items: Sequence[tuple[int, np.ndarray]] = ()
    ) -> np.ndarray:
        """:meth:`forward_dynamics` without input checks, for the simulation's
        inner loop: sizes are the caller's promise; wrenches as :meth:`wrench_items`."""
        if items:
            tau = tau + self.wrench_torque_unchecked(q, items)
        return pin.aba(self.model, self.data, q, v, tau - self.damping * v)

    def inverse_dynamics_unchecked(
        self, q: np.ndarray, v: np.ndarray, a: np.ndarray, items: Sequence[tuple[int, np.ndarray]] = ()
    ) -> np.ndarray:
        """:meth:`inverse_dynamics` without input checks (see :meth:`forward_dynamics_unchecked`)."""
        tau = pin.rnea(self.model, self.data, q, v, a) + self.damping * v
        if items:
            tau -= self.wrench_torque_unchecked(q, items)
        return tau

    def __repr__(self) -> str:
        return f"RobotModel({self.name!r}, nq={self.nq}, nv={self.nv}, source={self.source!r})"
