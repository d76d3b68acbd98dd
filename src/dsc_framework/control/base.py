r"""The controller interface.

A controller is called by the simulation loop once per control tick k:

1. ``torque_unchecked(q, v, q_ref, v_ref, a_ref, items)`` — the torque u [N m]
   held over the tick (zero-order hold). It must not move the controller's
   state: evaluating it twice gives the same torque and leaves the same state.
2. ``advance(q, v, q_ref, v_ref, a_ref)`` — with the same arguments, right
   after the torque: move the internal state (filters, estimates) by one
   period ``dt``. Default: nothing (a static law).
3. ``lyapunov()`` and ``signals()`` — read after ``advance``: the values of
   the tick just computed, recorded per tick.

``reset()`` is called once before a run. The built-in dsc, smc, ctc and rbf_dsc are an outer law
(a desired joint acceleration) through the model's inverse dynamics,

.. math::  \tau = \mathrm{RNEA}(q, v, a_{des}) + B v - \sum J^T \hat F
   = M a_{des} + C v + g + B v - \sum J^T \hat F

(eq. 8 solved for u, with the expected load wrenches F_hat, erratum E4
of docs/paper.md: +J^T F); such a controller writes only :meth:`Controller.outer_law`
and declares ``compiled_inverse_dynamics = True`` (inferred when it does not
override ``torque_unchecked``), so the native engine evaluates
that inverse dynamics in compiled code. A controller with its own torque law
overrides :meth:`Controller.torque_unchecked` (:meth:`Controller.torque` is its
checked wrapper; overriding only ``torque`` is refused, since the loop would not call it).

The built-in controllers also have compiled twins of their laws (the native
engine's ``controllers.hpp``): :meth:`Controller.native_law` returns the twin's
kind and the instance's gains and state (a :class:`NativeLaw`), or None — the
default, and what a built-in returns for a subclass that replaces one of the
methods its twin reproduces (its own law then runs in Python). With a twin, the
native engine runs the whole loop in compiled code and hands the final state
back through :meth:`Controller.restore_native_state`.

Gains are the keyword parameters of the subclass's ``__init__`` after
``model`` and ``dt``: their defaults there are the only copy
(:attr:`Controller.defaults` is derived from the signature), and
:meth:`Controller.describe` reports the values the controller was built with.
"""

from __future__ import annotations

import inspect
import math
from typing import Any, ClassVar, NamedTuple

import numpy as np
import pinocchio as pin

from ..errors import InputError
from ..model.robot import RobotModel, Wrenches

__all__ = ["Controller", "NativeLaw", "gain_defaults", "gain_names", "positive_gain"]

_NOT_GAINS = ("self", "model", "dt")


def positive_gain(name: str, value: Any, nv: int, *, zero: bool = False) -> np.ndarray:
    """A gain as an nv-vector (the diagonal of a diagonal matrix): a number or
    nv numbers, each finite and > 0 (>= 0 with ``zero=True``); :class:`InputError`
    otherwise (strings and booleans are refused, not converted)."""
    valid = f"a number or {nv} numbers (one per joint velocity)"
    items = value if isinstance(value, (list, tuple, np.ndarray)) else [value]
    if any(isinstance(x, (str, bytes, bool, np.bool_)) for x in np.ravel(np.asarray(items, dtype=object))):
        raise InputError(f"gain {name} must be {valid}, got {value!r}", key=name, value=value, valid=valid)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"gain {name} must be {valid}, got {value!r}", key=name, value=value, valid=valid) from None
    if arr.ndim == 0:
        arr = np.full(nv, float(arr))
    if arr.shape != (nv,):
        raise InputError(f"gain {name} must be {valid}, got {value!r}", key=name, value=value, valid=valid)
    bound = ">= 0" if zero else "> 0"
    if not np.all(np.isfinite(arr)) or np.any(arr < 0 if zero else arr <= 0):
        raise InputError(f"gain {name} must be finite and {bound}, got {value!r}", key=name, value=value, valid=bound)
    return arr


def gain_defaults(cls: type) -> dict[str, Any]:
    """A controller class's gain keywords and their defaults (``inspect.Parameter.empty``
    when required): its ``__init__`` parameters after ``model`` and ``dt``. A
    ``**kwargs`` parameter stands for the parent class's gains (passed on to its ``__init__``)."""
    out: dict[str, Any] = {}
    forwards = False
    for p in inspect.signature(cls.__init__).parameters.values():  # type: ignore[misc]
        if p.kind is p.VAR_KEYWORD:
            forwards = True
        elif p.name not in _NOT_GAINS and p.kind is not p.VAR_POSITIONAL:
            out[p.name] = p.default
    if forwards:
        owner = next(c for c in cls.__mro__ if "__init__" in c.__dict__)
        parent = next(c for c in owner.__mro__[1:] if "__init__" in c.__dict__)
        if issubclass(parent, Controller) and parent is not Controller:
            out.update({k: v for k, v in gain_defaults(parent).items() if k not in out})
    return out


def gain_names(cls: type) -> list[str]:
    """The gain keywords of a controller class (see :func:`gain_defaults`)."""
    return list(gain_defaults(cls))


def _plain(value: Any) -> Any:
    """A gain as plain data for metrics.json (arrays as lists)."""
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, (list, tuple)):
        return [_plain(x) for x in value]
    return value


class NativeLaw(NamedTuple):
    """A controller's compiled twin, as :meth:`Controller.native_law` describes it.

    Attributes:
        kind: which twin ("dsc", "smc", "ctc", "rbf_dsc", "adaptive": the classes of
            the native engine's ``controllers.hpp``).
        parameters: the instance's gains and its state after ``reset()``, by the
            twin's names: numbers and float64 arrays (read once per run).
        signals: the names and per-tick shapes of what :meth:`Controller.signals`
            returns, in its order (the twin writes them in that order).
    """

    kind: str
    parameters: dict[str, Any]
    signals: dict[str, tuple[int, ...]] = {}


def keeps_methods(controller: Controller, owner: type, names: tuple[str, ...]) -> bool:
    """Whether ``controller`` runs ``owner``'s own code for every method in ``names``:
    its class inherits them from ``owner`` unchanged and the instance does not
    replace them (a twin of ``owner``'s law is then the controller's law)."""
    cls = type(controller)
    if not isinstance(controller, owner):
        return False
    return all(getattr(cls, n) is getattr(owner, n) for n in names) and not any(n in vars(controller) for n in names)


class Controller:
    """A model-based joint-space tracking controller (see the module docstring
    for the order of the calls in a tick).

    Args:
        model: the controller's own model (nominal; the plant may differ).
        dt: control period [s].
    """

    #: Short name in results (default: the class name).
    name: ClassVar[str] = ""
    #: The controller is outer law + the shared inverse dynamics (the native
    #: engine may then compile that part). Inferred per class when not declared:
    #: True unless the class overrides ``torque_unchecked``.
    compiled_inverse_dynamics: ClassVar[bool] = False
    #: Default gains, derived from ``__init__``'s signature (read-only view).
    defaults: ClassVar[dict[str, Any]] = {}
    #: The gains this instance was built with (set in ``__new__``, read by describe()).
    _gains: dict[str, Any]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if "name" not in cls.__dict__:
            cls.name = cls.__name__
        if "torque" in cls.__dict__ and "torque_unchecked" not in cls.__dict__:
            raise TypeError(
                f"{cls.__name__} overrides torque(); override torque_unchecked(q, v, q_ref, v_ref, a_ref, items), "
                "the method the simulation calls (torque is its checked wrapper)"
            )
        if "compiled_inverse_dynamics" not in cls.__dict__:
            cls.compiled_inverse_dynamics = cls.torque_unchecked is Controller.torque_unchecked
        cls.defaults = {k: v for k, v in gain_defaults(cls).items() if v is not inspect.Parameter.empty}

    def __new__(cls, *args: Any, **kwargs: Any) -> Controller:
        self = super().__new__(cls)
        # The constructor's arguments, kept for describe() (one source: the signature).
        try:
            bound = inspect.signature(cls.__init__).bind(self, *args, **kwargs)
            bound.apply_defaults()
        except TypeError:  # wrong arguments: __init__ raises the error
            self._gains = {}
            return self
        self._gains = dict(cls.defaults)  # a parent's gains behind **kwargs included
        for p in bound.signature.parameters.values():
            if p.name in _NOT_GAINS or p.kind is p.VAR_POSITIONAL:
                continue
            value = bound.arguments.get(p.name)
            if p.kind is p.VAR_KEYWORD:
                self._gains.update(value or {})
            else:
                self._gains[p.name] = value
        return self

    def __init__(self, model: RobotModel, dt: float) -> None:
        if not isinstance(model, RobotModel):
            raise InputError(f"model must be a RobotModel, got {type(model).__name__}", key="model", value=model)
        if isinstance(dt, bool) or not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0):
            raise InputError(f"control period dt must be a finite number > 0 [s], got {dt!r}", key="dt", value=dt)
        self.model = model
        self.dt = float(dt)
        self._same_space = model.nq == model.nv

    # ------------------------------------------------------------ helpers
    def error(self, q: np.ndarray, q_ref: np.ndarray) -> np.ndarray:
        """Position error e = q - q_ref [rad] (on the manifold for nq != nv), shape (nv,)."""
        if self._same_space:
            return q - q_ref
        return np.array(pin.difference(self.model.model, q_ref, q))

    # ------------------------------------------------------------ the interface
    def reset(self) -> None:
        """Forget internal state; the next tick starts a run (called once before a run)."""

    def outer_law(
        self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray
    ) -> np.ndarray:
        """Desired joint acceleration a_des [rad/s^2], shape (nv,), at this tick.

        Shapes: q, q_ref (nq,); v, v_ref, a_ref (nv,). Must not move the
        controller's state (that is :meth:`advance`'s job).
        """
        raise NotImplementedError(
            f"{type(self).__name__} must define outer_law(q, v, q_ref, v_ref, a_ref) or torque_unchecked(...)"
        )

    def advance(self, q: np.ndarray, v: np.ndarray, q_ref: np.ndarray, v_ref: np.ndarray, a_ref: np.ndarray) -> None:
        """Move the internal state by one period ``dt``; called once per tick,
        right after the torque, with the same arguments. Default: nothing."""

    def torque(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
        wrenches: Wrenches | None = None,
    ) -> np.ndarray:
        """Joint torque u [N m], shape (nv,), with input checks; ``wrenches``
        are the expected load wrenches {frame: force (3) or force+torque (6)}
        [N, N m] in the world frame."""
        m = self.model
        q, v = m.check_q(q), m.check_v(v)
        q_ref, v_ref, a_ref = m.check_q(q_ref), m.check_v(v_ref, "v_ref"), m.check_v(a_ref, "a_ref")
        items = m.wrench_items(wrenches) if wrenches else ()
        return self.torque_unchecked(q, v, q_ref, v_ref, a_ref, items)

    def torque_unchecked(
        self,
        q: np.ndarray,
        v: np.ndarray,
        q_ref: np.ndarray,
        v_ref: np.ndarray,
        a_ref: np.ndarray,
        items: Any = (),
    ) -> np.ndarray:
        """:meth:`torque` without input checks (the simulation loop calls this);
        ``items`` the expected wrenches as ``RobotModel.wrench_items``:
        (frame id, 6-vector) pairs. Default: the outer law through the inverse dynamics."""
        a_des = self.outer_law(q, v, q_ref, v_ref, a_ref)
        return self.model.inverse_dynamics_unchecked(q, v, a_des, items)

    def lyapunov(self) -> float:
        """The controller's Lyapunov function at the last advanced tick (NaN if it has none)."""
        return math.nan

    def signals(self) -> dict[str, np.ndarray]:
        """Extra signals of the last advanced tick, recorded per tick: name ->
        array of a fixed shape over the run. Default: none."""
        return {}

    def native_law(self) -> NativeLaw | None:
        """The compiled twin of this controller's law (read after ``reset()``,
        once per run), or None: the law runs in Python (the default)."""
        return None

    def restore_native_state(self, state: dict[str, np.ndarray]) -> None:  # noqa: B027 - no state by default
        """Take the state the compiled twin ended a run with (the names of its
        ``state()``), as if the ticks had run in Python. Default: nothing."""

    def describe(self) -> dict[str, Any]:
        """Name, period and the gains the controller was built with, as plain data (for metrics.json)."""
        return {"name": self.name, "dt": self.dt, **{k: _plain(v) for k, v in self._gains.items()}}
