r"""Model mismatch: perturbed copies of a robot's URDF, and perturbed loads.

A robustness study runs the controller on the nominal model while the plant
uses a perturbed copy (a scenario's ``[plant]`` section, ``dsc_framework.config.run(..., plant=...)``).
This module makes those copies.

* :class:`Perturbation` — explicit factors by link or joint name:

  - ``link_mass_factor[link]`` multiplies the link's mass m [kg];
  - ``link_com_factor[link]`` multiplies the centre-of-mass position c [m] in
    the link frame (the offset from the link's origin; its orientation is kept);
  - ``link_inertia_factor[link]`` multiplies the rotational inertia tensor
    about the centre of mass I_c [kg m^2];
  - ``joint_damping_factor[joint]`` multiplies the joint's viscous friction b
    [N m s/rad] (URDF ``<dynamics damping>``; a joint without one keeps b = 0).

  The key ``"*"`` sets the factor of every link (every moving joint for
  ``damping``); a named entry overrides it. With ``inertia_follows_mass``
  (default; our choice) a mass factor also scales I_c, as a change of density
  at the same shape would (the radius of gyration is kept), so
  ``I_c' = f_mass f_inertia I_c``. A positive scalar factor keeps the tensor
  physically valid: it stays symmetric positive definite and its principal
  moments keep the triangle inequality (checked all the same).
* :class:`RandomPerturbation` — seeded random factors, uniform in
  ``[1 - x, 1 + x]`` for each link (joint) independently, e.g. ``mass=0.2`` is
  "each link mass +-20 %" (our choice of distribution: uniform).
* :func:`perturb_urdf`, :func:`perturbed_model` — the perturbed URDF text, and
  the :class:`RobotModel` of it. :func:`perturbed_model` does not write and
  parse the text again (a sweep makes one per run): it changes a copy of the
  nominal model's Pinocchio inertias and damping by each perturbed link's
  difference (our choice; the same dynamics as the model of
  :func:`perturb_urdf`'s text to round-off, ``tests/physics/test_perturb.py``).
* :func:`perturb_load` — a :class:`FrictionGrasp` with its mass and friction
  coefficient scaled.

lxml reads the description (names, masses, inertias, damping), as yourdfpy
would read it (``tests/physics/test_perturb.py`` compares the two). The new
values are written into a copy of the original XML tree, attribute by
attribute, so that everything not perturbed stays byte-identical: yourdfpy's
own writer re-derives every ``rpy`` from a rotation matrix, which can change
the last bit of a joint origin (our choice, for exactness). In particular a
factor of 1 (0 % perturbation) reproduces the nominal dynamics exactly.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from lxml import etree

from ..errors import InputError, ModelError, NameNotFound, URDFNotFound
from ..model.robot import RobotModel
from .grasp import FrictionGrasp

__all__ = [
    "Perturbation",
    "RandomPerturbation",
    "QUANTITIES",
    "FACTOR_FIELDS",
    "combine",
    "inertial_links",
    "moving_joints",
    "perturb_urdf",
    "perturbed_model",
    "perturb_load",
]

#: The perturbed quantities: link quantities and joint quantities.
LINK_QUANTITIES = ("mass", "com", "inertia")
JOINT_QUANTITIES = ("damping",)
QUANTITIES = LINK_QUANTITIES + JOINT_QUANTITIES
#: Each quantity's field of :class:`Perturbation` (the scenario's ``[plant]`` key).
FACTOR_FIELDS = {
    "mass": "link_mass_factor",
    "com": "link_com_factor",
    "inertia": "link_inertia_factor",
    "damping": "joint_damping_factor",
}

#: Relative tolerance of the inertia validity check (triangle inequality).
_INERTIA_RTOL = 1e-9


# ---------------------------------------------------------------------- reading a URDF
def _urdf_text(urdf: str | os.PathLike[str]) -> str:
    """The XML text of a URDF given as text or as a path."""
    if isinstance(urdf, str) and "<robot" in urdf:
        return urdf
    path = Path(urdf)
    if not path.is_file():
        raise URDFNotFound(str(path))
    return path.read_text(encoding="utf-8")


@dataclass(frozen=True)
class _Description:
    """What this module needs of a URDF, read once (:func:`_describe`)."""

    links: tuple[str, ...]  # links with a mass (document order)
    joints: tuple[str, ...]  # moving joints (document order)
    mass: dict[str, float]
    com: dict[str, np.ndarray]  # [m], in the link frame
    inertia: dict[str, np.ndarray]  # [kg m^2], about the centre of mass, inertial frame
    rotation: dict[str, np.ndarray]  # the inertial frame's orientation in the link frame
    damping: dict[str, float]  # [N m s/rad]


def _numbers(el: Any, attr: str, default: str, count: int, where: str) -> list[float]:
    """``count`` numbers of attribute ``attr`` of element ``el`` (``default`` when absent)."""
    text = el.get(attr, default)
    try:
        values = [float(x) for x in text.split()]
    except ValueError:
        values = []
    if len(values) != count:
        raise ModelError(f"{where}: <{el.tag} {attr}={text!r}> is not {count} number(s)")
    return values


def _rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF's rpy (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)), entry by entry."""
    si, sj, sk = math.sin(roll), math.sin(pitch), math.sin(yaw)
    ci, cj, ck = math.cos(roll), math.cos(pitch), math.cos(yaw)
    cc, cs, sc, ss = ci * ck, ci * sk, si * ck, si * sk
    return np.array(
        [
            [cj * ck, sj * sc - cs, sj * cc + ss],
            [cj * sk, sj * ss + cc, sj * cs - sc],
            [-sj, cj * si, cj * ci],
        ]
    )


@lru_cache(maxsize=16)
def _describe(text: str) -> _Description:
    """The links' inertials and the moving joints' damping of a URDF text, read
    with lxml (our choice: the reading yourdfpy makes, with its defaults - an
    absent mass value is 0, an absent diagonal moment 1 - without importing it
    and trimesh in every process that perturbs a plant)."""
    try:
        root = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError as err:
        raise ModelError(f"the URDF is not well-formed XML: {err}") from err
    links: list[str] = []
    mass: dict[str, float] = {}
    com: dict[str, np.ndarray] = {}
    inertia: dict[str, np.ndarray] = {}
    rotation: dict[str, np.ndarray] = {}
    for link in root.findall("link"):
        name = str(link.get("name"))
        inertial = link.find("inertial")
        mass_el = None if inertial is None else inertial.find("mass")
        if inertial is None or mass_el is None:
            continue
        where = f"link {name!r}"
        links.append(name)
        (mass[name],) = _numbers(mass_el, "value", "0", 1, where)
        origin = inertial.find("origin")
        xyz = [0.0] * 3 if origin is None else _numbers(origin, "xyz", "0 0 0", 3, where)
        rpy = (0.0, 0.0, 0.0) if origin is None else _numbers(origin, "rpy", "0 0 0", 3, where)
        com[name] = np.array(xyz, dtype=float)
        rotation[name] = np.eye(3) if origin is None else _rpy_matrix(*rpy)
        el = inertial.find("inertia")
        if el is None:
            inertia[name] = np.zeros((3, 3))
        else:
            m = {k: _numbers(el, k, d, 1, where)[0] for k, d in _MOMENTS.items()}
            inertia[name] = np.array(
                [
                    [m["ixx"], m["ixy"], m["ixz"]],
                    [m["ixy"], m["iyy"], m["iyz"]],
                    [m["ixz"], m["iyz"], m["izz"]],
                ]
            )
    joints: list[str] = []
    damping: dict[str, float] = {}
    for joint in root.findall("joint"):
        if joint.get("type") == "fixed":
            continue
        name = str(joint.get("name"))
        joints.append(name)
        dyn = joint.find("dynamics")
        has = dyn is not None and dyn.get("damping") is not None
        damping[name] = _numbers(dyn, "damping", "0", 1, f"joint {name!r}")[0] if has else 0.0
    return _Description(tuple(links), tuple(joints), mass, com, inertia, rotation, damping)


#: The inertia tensor's attributes and the values taken when one is absent.
_MOMENTS = {"ixx": "1", "ixy": "0", "ixz": "0", "iyy": "1", "iyz": "0", "izz": "1"}


def inertial_links(urdf: str | os.PathLike[str]) -> list[str]:
    """Names of the links that carry a mass (the valid keys of mass, com, inertia)."""
    return list(_describe(_urdf_text(urdf)).links)


def moving_joints(urdf: str | os.PathLike[str]) -> list[str]:
    """Names of the non-fixed joints (the valid keys of damping)."""
    return list(_describe(_urdf_text(urdf)).joints)


# ---------------------------------------------------------------------- explicit factors
def _factor(quantity: str, name: str, value: Any) -> float:
    valid = "a finite number > 0"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise InputError(
            f"{quantity} factor of {name!r} must be a number, got {value!r}", key=name, value=value, valid=valid
        )
    x = float(value)
    if not math.isfinite(x) or x <= 0:
        raise InputError(
            f"{quantity} factor of {name!r} must be finite and > 0, got {value!r}", key=name, value=value, valid=valid
        )
    return x


@dataclass(frozen=True)
class Perturbation:
    """Explicit perturbation factors by link and joint name (dimensionless, > 0).

    Args:
        link_mass_factor: link name -> factor on its mass (``"*"``: every link).
        link_com_factor: link name -> factor on its centre-of-mass position in the link frame.
        link_inertia_factor: link name -> factor on its inertia tensor about the centre of mass.
        joint_damping_factor: joint name -> factor on its viscous friction (``"*"``: every moving joint).
        inertia_follows_mass: a mass factor also scales the inertia tensor (our
            choice, default True: the link's density changes, its shape does not).

    Names are checked against a URDF when the perturbation is applied
    (:class:`NameNotFound` lists the valid ones); factors here.
    """

    link_mass_factor: Mapping[str, float] = field(default_factory=dict)
    link_com_factor: Mapping[str, float] = field(default_factory=dict)
    link_inertia_factor: Mapping[str, float] = field(default_factory=dict)
    joint_damping_factor: Mapping[str, float] = field(default_factory=dict)
    inertia_follows_mass: bool = True

    @classmethod
    def of(cls, tables: Mapping[str, Mapping[str, float]], inertia_follows_mass: bool = True) -> Perturbation:
        """From tables keyed by quantity (:data:`QUANTITIES`)."""
        return cls(**{FACTOR_FIELDS[q]: t for q, t in tables.items()}, inertia_follows_mass=inertia_follows_mass)

    def factors(self, quantity: str) -> dict[str, float]:
        """The factor table of a quantity (:data:`QUANTITIES`)."""
        return dict(getattr(self, FACTOR_FIELDS[quantity]))

    def __post_init__(self) -> None:
        for quantity in QUANTITIES:
            table = getattr(self, FACTOR_FIELDS[quantity])
            if not isinstance(table, Mapping):
                raise InputError(f"{quantity} factors must be a mapping name -> factor, got {table!r}")
            checked = {}
            for name, value in table.items():
                if not isinstance(name, str):
                    raise InputError(f"{quantity} factors are keyed by name, got key {name!r}")
                checked[name] = _factor(quantity, name, value)
            object.__setattr__(self, FACTOR_FIELDS[quantity], checked)
        if not isinstance(self.inertia_follows_mass, bool):
            raise InputError(f"inertia_follows_mass must be true or false, got {self.inertia_follows_mass!r}")

    def is_identity(self) -> bool:
        """True when every factor is 1 (the nominal model)."""
        return all(f == 1.0 for q in QUANTITIES for f in self.factors(q).values())

    def resolve(self, urdf: str | os.PathLike[str]) -> Perturbation:
        """The same perturbation with ``"*"`` expanded to every name of ``urdf``
        and the names checked; factors of 1 are left out."""
        d = _describe(_urdf_text(urdf))
        out: dict[str, dict[str, float]] = {}
        for quantity in QUANTITIES:
            valid = d.joints if quantity in JOINT_QUANTITIES else d.links
            kind = "joint" if quantity in JOINT_QUANTITIES else "link"
            table = self.factors(quantity)
            for name in table:
                if name != "*" and name not in valid:
                    raise NameNotFound(name, ["*", *valid], kind=kind)
            star = table.get("*", 1.0)
            resolved = {n: table.get(n, star) for n in valid}
            out[quantity] = {n: f for n, f in resolved.items() if f != 1.0}
        return Perturbation.of(out, self.inertia_follows_mass)

    def to_dict(self) -> dict[str, Any]:
        """Plain data (for results files)."""
        d: dict[str, Any] = {FACTOR_FIELDS[q]: self.factors(q) for q in QUANTITIES}
        d["inertia_follows_mass"] = self.inertia_follows_mass
        return d


def combine(urdf: str | os.PathLike[str], *perturbations: Perturbation) -> Perturbation:
    """The product of several perturbations of one URDF (factors multiply, name
    by name, after ``"*"`` is expanded). They must agree on ``inertia_follows_mass``."""
    if not perturbations:
        return Perturbation()
    follows = {p.inertia_follows_mass for p in perturbations}
    if len(follows) > 1:
        raise InputError("perturbations to combine disagree on inertia_follows_mass")
    out: dict[str, dict[str, float]] = {q: {} for q in QUANTITIES}
    for p in perturbations:
        r = p.resolve(urdf)
        for quantity in QUANTITIES:
            for name, f in r.factors(quantity).items():
                out[quantity][name] = out[quantity].get(name, 1.0) * f
    return Perturbation.of(out, follows.pop()).resolve(urdf)


# ---------------------------------------------------------------------- random factors
def _spread(quantity: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"random {quantity} spread must be a number, got {value!r}")
    x = float(value)
    if not (math.isfinite(x) and 0.0 <= x < 1.0):
        raise InputError(
            f"random {quantity} spread must be in [0, 1) (factors uniform in [1 - x, 1 + x] stay > 0), got {value!r}"
        )
    return x


@dataclass(frozen=True)
class RandomPerturbation:
    """Seeded random factors: each link's (joint's) factor uniform in
    ``[1 - x, 1 + x]``, drawn independently (our choice of distribution).

    Args:
        mass, com, inertia: relative spreads x in [0, 1) of the link quantities
            (e.g. ``mass=0.2``: each link mass +-20 %).
        damping: relative spread of every moving joint's damping.
        inertia_follows_mass: as in :class:`Perturbation`.
    """

    mass: float = 0.0
    com: float = 0.0
    inertia: float = 0.0
    damping: float = 0.0
    inertia_follows_mass: bool = True

    def __post_init__(self) -> None:
        for quantity in QUANTITIES:
            object.__setattr__(self, quantity, _spread(quantity, getattr(self, quantity)))

    def sample(self, urdf: str | os.PathLike[str], seed: int | Sequence[int]) -> Perturbation:
        """Draw the factors for ``urdf`` with ``numpy.random.default_rng(seed)``.

        The draws go quantity by quantity (mass, com, inertia, damping), each
        over the names in the URDF's order; a quantity with spread 0 draws
        nothing. The same seed gives the same factors.
        """
        d = _describe(_urdf_text(urdf))
        rng = np.random.default_rng(seed)
        out: dict[str, dict[str, float]] = {}
        for quantity in QUANTITIES:
            x = getattr(self, quantity)
            names = d.joints if quantity in JOINT_QUANTITIES else d.links
            if x == 0.0 or not names:
                out[quantity] = {}
                continue
            draws = rng.uniform(1.0 - x, 1.0 + x, len(names))
            out[quantity] = {n: float(f) for n, f in zip(names, draws, strict=True)}
        return Perturbation.of(out, self.inertia_follows_mass)

    def to_dict(self) -> dict[str, Any]:
        d: dict[str, Any] = {q: getattr(self, q) for q in QUANTITIES}
        d["inertia_follows_mass"] = self.inertia_follows_mass
        return d


# ---------------------------------------------------------------------- writing the copy
def _check_inertia(link: str, inertia: np.ndarray) -> None:
    """A physically valid rotational inertia: positive semi-definite (a point
    mass has none), principal moments obeying the triangle inequality."""
    sym = 0.5 * (inertia + inertia.T)
    moments = np.linalg.eigvalsh(sym)
    scale = max(float(np.max(np.abs(moments))), 1e-300)
    if moments[0] < -_INERTIA_RTOL * scale:
        raise ModelError(
            f"link {link!r}: the perturbed inertia tensor is not positive semi-definite (moments {moments})"
        )
    a, b, c = moments
    if a + b < c * (1.0 - _INERTIA_RTOL) - _INERTIA_RTOL * scale:
        raise ModelError(
            f"link {link!r}: the perturbed inertia tensor breaks the triangle inequality (moments {moments})"
        )


def _num(x: float) -> str:
    """A float as URDF text, exactly (Python's shortest round-trip repr)."""
    return repr(float(x))


def perturb_urdf(urdf: str | os.PathLike[str], perturbation: Perturbation) -> str:
    """The URDF text of ``urdf`` (XML text or a path) with ``perturbation`` applied.

    Raises:
        NameNotFound: a link or joint name not in the URDF (lists the valid ones).
        InputError: a factor that is not finite and > 0.
        ModelError: the URDF cannot be read, or a perturbed inertia would not be
            physically valid (only possible when the nominal one is not).
    """
    text = _urdf_text(urdf)
    d = _describe(text)
    p = perturbation.resolve(text)
    try:
        root = etree.fromstring(text.encode("utf-8"))
    except etree.XMLSyntaxError as err:  # pragma: no cover - _describe read it already
        raise ModelError(f"malformed URDF XML: {err}") from err
    links = {el.get("name"): el for el in reversed(root.findall("link"))}  # the first of a name wins
    joints = {el.get("name"): el for el in reversed(root.findall("joint"))}
    for name in d.links:
        f_m, f_c, f_i = (p.factors(q).get(name, 1.0) for q in LINK_QUANTITIES)
        if p.inertia_follows_mass:
            f_i *= f_m
        if f_m == 1.0 and f_c == 1.0 and f_i == 1.0:
            continue
        inertial = links[name].find("inertial")
        assert inertial is not None  # _describe found it
        if f_m != 1.0:
            mass_el = inertial.find("mass")
            assert mass_el is not None
            mass_el.set("value", _num(d.mass[name] * f_m))
        if f_c != 1.0:
            origin = inertial.find("origin")
            if origin is not None:  # without one the centre of mass is the link origin: it stays there
                origin.set("xyz", " ".join(_num(c * f_c) for c in d.com[name]))
        if f_i != 1.0:
            inertia = d.inertia[name] * f_i
            _check_inertia(name, inertia)
            el = inertial.find("inertia")
            if el is None:  # no tensor (zero): it stays zero
                continue
            for key, (i, j) in {
                "ixx": (0, 0),
                "ixy": (0, 1),
                "ixz": (0, 2),
                "iyy": (1, 1),
                "iyz": (1, 2),
                "izz": (2, 2),
            }.items():
                el.set(key, _num(inertia[i, j]))
    for name, f_b in p.factors("damping").items():
        dyn = joints[name].find("dynamics")
        if dyn is None:  # damping 0 stays 0
            continue
        dyn.set("damping", _num(d.damping[name] * f_b))
    out: bytes = etree.tostring(root, xml_declaration=True, encoding="utf-8")
    return out.decode("utf-8")


def perturbed_model(
    urdf: str | os.PathLike[str], perturbation: Perturbation, *, gravity: Sequence[float] | None = None
) -> RobotModel:
    """The :class:`RobotModel` of the perturbed URDF (see :func:`perturb_urdf`),
    ``gravity`` [m/s^2] as in :meth:`RobotModel.from_urdf`.

    Made without writing the URDF: the nominal model of ``urdf`` (built once
    and kept) is copied and, for each perturbed link, its joint's body inertia
    gets the difference between the link's perturbed and nominal inertias
    (Pinocchio sums a joint's links as 10 dynamic parameters, which are linear
    in the mass, its first moment and the rotational inertia; a link merged
    through fixed joints is found by its body frame); each perturbed joint's
    damping is the nominal times its factor. Same checks and errors as
    :func:`perturb_urdf`.
    """
    text = _urdf_text(urdf)
    d = _describe(text)
    p = perturbation.resolve(text)
    nominal = _nominal_model(text, None if gravity is None else tuple(float(g) for g in gravity))
    pm = pin.Model(nominal.model)
    for name in d.links:
        f_m, f_c, f_i = (p.factors(q).get(name, 1.0) for q in LINK_QUANTITIES)
        if p.inertia_follows_mass:
            f_i *= f_m
        if f_m == 1.0 and f_c == 1.0 and f_i == 1.0:
            continue
        if f_i != 1.0:
            _check_inertia(name, d.inertia[name] * f_i)
        fid = pm.getFrameId(name, pin.FrameType.BODY)
        if fid >= pm.nframes:  # pragma: no cover - every link with a mass has a body frame
            raise ModelError(f"link {name!r} has no body frame in the model")
        frame = pm.frames[fid]
        if frame.parentJoint == 0:  # on the fixed base: it moves nothing
            continue
        R = d.rotation[name]
        old = pin.Inertia(d.mass[name], d.com[name], R @ d.inertia[name] @ R.T)
        new = pin.Inertia(d.mass[name] * f_m, d.com[name] * f_c, R @ (d.inertia[name] * f_i) @ R.T)
        j = frame.parentJoint
        params = (
            pm.inertias[j].toDynamicParameters()
            + frame.placement.act(new).toDynamicParameters()
            - frame.placement.act(old).toDynamicParameters()
        )
        pm.inertias[j] = pin.Inertia.FromDynamicParameters(params)
    for name, f_b in p.factors("damping").items():
        joint = pm.joints[pm.getJointId(name)]
        pm.damping[joint.idx_v : joint.idx_v + joint.nv] = d.damping[name] * f_b
    return RobotModel(pm, name=nominal.name, source=nominal.source)


@lru_cache(maxsize=8)
def _nominal_model(text: str, gravity: tuple[float, ...] | None) -> RobotModel:
    """The model of a URDF text, built once (never handed out: callers copy it)."""
    return RobotModel.from_urdf(text, gravity=gravity)


def perturb_load(grasp: FrictionGrasp, mass_factor: float = 1.0, mu_factor: float = 1.0) -> FrictionGrasp:
    """A copy of ``grasp`` with its load mass [kg] and friction coefficient
    multiplied by the factors ``mass_factor`` and ``mu_factor`` (finite, > 0).

    The squeeze stays planned with the nominal mu (``FrictionGrasp.squeeze_mu``):
    the arms squeeze for the friction they expect, the contact has the true
    one, so a smaller true mu shows as friction use above 1 (slip). The load's
    true mass sets the forces it needs (our choice)."""
    f_m = _factor("load mass", "load", mass_factor)
    f_mu = _factor("load mu", "load", mu_factor)
    planned = grasp.squeeze_mu if grasp.squeeze_mu is not None else grasp.mu
    return replace(grasp, mass=grasp.mass * f_m, mu=grasp.mu * f_mu, squeeze_mu=planned)
