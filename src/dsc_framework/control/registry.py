"""The open controller registry: built-in names, installed packages' entry
points, and controllers given as ``"module:Class"``, as a class or as an instance.

A package registers a controller with an entry point in the group
``dsc_framework.controllers``, e.g. in its ``pyproject.toml``::

    [project.entry-points."dsc_framework.controllers"]
    mpc = "my_package.mpc:ModelPredictive"

(the entry's name is the registry name; a built-in name wins over an entry point).

Sweeps run in worker processes, which rebuild each controller from its spec:
a ``"module:Class"`` spec works there when the module is a file in the
scenario's folder or on ``sys.path``; a class defined in the ``__main__`` of a
script (or inside a function) has no importable name, and
:func:`controller_spec` refuses it with one line saying so.
"""

from __future__ import annotations

import importlib
import importlib.machinery
import importlib.metadata
import os
import sys
import traceback
import warnings
from collections.abc import Iterator, Mapping
from numbers import Real
from typing import Any

import numpy as np

from ..errors import InputError, NameNotFound
from ..model.robot import RobotModel
from ..names import NAME_PATTERN, is_valid_name, shown
from .adaptive import SlotineLi
from .base import Controller, gain_names
from .computed_torque import ComputedTorque
from .dynamic_surface import DynamicSurface
from .rbf_dsc import NeuralDynamicSurface
from .sliding_mode import SlidingMode

__all__ = ["BUILTIN", "CONTROLLERS", "ENTRY_POINT_GROUP", "controller_spec", "make_controller", "resolve_controller"]

#: The entry-point group packages register controllers in.
ENTRY_POINT_GROUP = "dsc_framework.controllers"

#: The controllers shipped with the package, by registry name.
BUILTIN: dict[str, type[Controller]] = {
    cls.name: cls for cls in (DynamicSurface, SlidingMode, ComputedTorque, SlotineLi, NeuralDynamicSurface)
}

_MAIN_HINT = (
    "a class defined in the script being run (__main__) or inside a function has no importable name, "
    "so sweep worker processes cannot rebuild it; move it into a module file (e.g. my_controller.py "
    "next to the scenario) and give 'my_controller:MyController'"
)


class _Registry(Mapping[str, type[Controller]]):
    """Registry names -> classes: the built-ins, then the entry points (loaded on first use)."""

    def __init__(self) -> None:
        self._entry_points: dict[str, Any] | None = None
        self._loaded: dict[str, type[Controller]] = {}

    def _entries(self) -> dict[str, Any]:
        if self._entry_points is None:
            found = importlib.metadata.entry_points(group=ENTRY_POINT_GROUP)
            entries = {}
            for ep in found:
                if ep.name in BUILTIN:
                    continue
                if not is_valid_name(ep.name):  # it would become a file name in the output folder
                    warnings.warn(
                        f"entry point {shown(ep.name)} ({shown(ep.value)}) of group {ENTRY_POINT_GROUP!r} is left "
                        f"out of the controller registry: a controller's name must match {NAME_PATTERN}",
                        stacklevel=2,
                    )
                    continue
                entries[ep.name] = ep
            self._entry_points = entries
        return self._entry_points

    def __getitem__(self, name: str) -> type[Controller]:
        if name in BUILTIN:
            return BUILTIN[name]
        if name not in self._loaded:
            entry = self._entries()[name]  # KeyError: not registered
            self._loaded[name] = _checked_class(_load_class(entry.value, None), entry.value)
        return self._loaded[name]

    def __iter__(self) -> Iterator[str]:
        yield from BUILTIN
        yield from (n for n in self._entries() if n not in BUILTIN)

    def __len__(self) -> int:
        return len(BUILTIN) + len(self._entries())

    def __contains__(self, name: object) -> bool:
        return name in BUILTIN or name in self._entries()

    def refresh(self) -> None:
        """Read the installed entry points again (after installing a package)."""
        self._entry_points = None
        self._loaded.clear()


#: Controllers by registry name (built-ins and entry points).
CONTROLLERS = _Registry()


def _where(exc: BaseException) -> str:
    """file:line of an exception: a syntax error's own location, else the
    deepest frame outside the import machinery."""
    if isinstance(exc, SyntaxError) and exc.filename:
        return f"{exc.filename}:{exc.lineno}"
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if not f.filename.startswith("<frozen")]
    return f"{frames[-1].filename}:{frames[-1].lineno}" if frames else "?"


def _import(module: str, search_dir: str | os.PathLike[str] | None, spec: str) -> Any:
    """The module of a "module:Class" spec: from ``search_dir`` first, then ``sys.path``."""
    top = module.split(".")[0]
    folder = os.path.abspath(search_dir) if search_dir is not None else None
    local = folder is not None and importlib.machinery.PathFinder.find_spec(top, [folder]) is not None
    if local:
        assert folder is not None
        _warn_if_also_elsewhere(top, folder, spec)
        loaded = sys.modules.get(top)
        origin = getattr(loaded, "__file__", None) if loaded is not None else None
        if loaded is not None and not (origin and os.path.abspath(origin).startswith(folder + os.sep)):
            raise InputError(
                f"controller {spec!r}: module {top!r} in {folder} is shadowed by the module of that name "
                f"already imported from {origin or 'a built-in'}; rename the file",
                key="controller",
                value=spec,
            )
        sys.path.insert(0, folder)
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name is not None and (
            exc.name == module or module.startswith(exc.name + ".")
        ):  # the spec's module itself is missing
            places = ([folder] if folder is not None else []) + ["sys.path"]
            raise InputError(
                f"cannot resolve controller {spec!r}: no module {module!r} in {' or '.join(places)}; "
                f"registry names: {list(CONTROLLERS)}",
                key="controller",
                value=spec,
                valid=list(CONTROLLERS),
            ) from None
        raise _import_failed(spec, exc) from None
    except Exception as exc:  # the user's module raised while importing: report it in one line
        raise _import_failed(spec, exc) from None
    finally:
        if local and folder is not None:
            sys.path.remove(folder)


_WARNED: set[tuple[str, str]] = set()  # (module, folder) pairs already reported in this process


def _warn_if_also_elsewhere(top: str, folder: str, spec: str) -> None:
    """One warning when the module found in the scenario's ``folder`` also
    exists elsewhere on ``sys.path`` (an installed module of that name is
    shadowed by the file beside the scenario, which is the one imported)."""
    if (top, folder) in _WARNED or top in sys.modules:
        return
    others = [p for p in sys.path if os.path.abspath(p or os.curdir) != folder]
    elsewhere = importlib.machinery.PathFinder.find_spec(top, others)
    if elsewhere is None and top not in sys.builtin_module_names:
        return
    _WARNED.add((top, folder))
    origin = elsewhere.origin if elsewhere is not None and elsewhere.origin else "a built-in module"
    warnings.warn(
        f"controller {spec!r}: module {top!r} is imported from the scenario's folder {folder}, "
        f"not from {origin}, which has the same name",
        stacklevel=3,
    )


def _import_failed(spec: str, exc: BaseException) -> InputError:
    msg = exc.msg if isinstance(exc, SyntaxError) else str(exc)
    return InputError(
        f"controller {spec!r}: importing its module failed: {type(exc).__name__}: {msg} ({_where(exc)})",
        key="controller",
        value=spec,
    )


def _load_class(spec: str, search_dir: str | os.PathLike[str] | None) -> Any:
    module_name, _, attr = spec.partition(":")
    if not module_name or not attr:
        raise InputError(f"controller spec {spec!r} must be 'module:Class'", key="controller", value=spec)
    if module_name == "__main__":
        raise InputError(f"controller {spec!r}: {_MAIN_HINT}", key="controller", value=spec)
    module = _import(module_name, search_dir, spec)
    obj: Any = module
    for part in attr.split("."):
        if not hasattr(obj, part):
            found = sorted(n for n, c in vars(module).items() if isinstance(c, type) and issubclass(c, Controller))
            raise InputError(
                f"cannot resolve controller {spec!r}: module {module_name!r} "
                f"({getattr(module, '__file__', '?')}) has no attribute {attr!r}; its Controller classes: {found}",
                key="controller",
                value=spec,
                valid=found,
            )
        obj = getattr(obj, part)
    return obj


def _checked_class(obj: Any, spec: str) -> type[Controller]:
    if not (isinstance(obj, type) and issubclass(obj, Controller)):
        raise InputError(
            f"controller {spec!r} is not a Controller subclass (got {type(obj).__name__} {obj!r})",
            key="controller",
            value=spec,
        )
    return obj


def resolve_controller(spec: Any, *, search_dir: str | os.PathLike[str] | None = None) -> type[Controller]:
    """The controller class of a spec: a registry name, ``"module:Class"`` or a Controller subclass."""
    if isinstance(spec, type):
        return _checked_class(spec, getattr(spec, "__qualname__", repr(spec)))
    if not isinstance(spec, str):
        raise InputError(
            f"controller spec must be a name, 'module:Class', a Controller subclass or instance, got {spec!r}",
            key="controller",
            value=spec,
        )
    if ":" in spec:
        return _checked_class(_load_class(spec, search_dir), spec)
    if spec not in CONTROLLERS:
        raise NameNotFound(spec, list(CONTROLLERS), kind="controller")
    return CONTROLLERS[spec]


def controller_spec(cls: type[Controller]) -> str:
    """The ``"module:Class"`` spec that rebuilds ``cls`` in another process;
    :class:`InputError` for a class without an importable name (``__main__``, a function's local class)."""
    spec = f"{cls.__module__}:{cls.__qualname__}"
    if cls.__module__ == "__main__" or "<locals>" in cls.__qualname__:
        raise InputError(f"controller {spec!r}: {_MAIN_HINT}", key="controller", value=spec)
    return spec


def _is_number(x: Any) -> bool:
    return isinstance(x, Real) and not isinstance(x, bool)


def _check_gain_types(cls: type[Controller], gains: dict[str, Any]) -> None:
    """A gain whose default is a number takes a number or one per joint velocity, never a string."""
    for key, value in gains.items():
        default = cls.defaults.get(key)
        numeric_default = _is_number(default) or (
            isinstance(default, (list, tuple, np.ndarray)) and all(_is_number(x) for x in np.ravel(default))
        )
        if not numeric_default:
            continue
        values = np.ravel(np.asarray(value, dtype=object)) if isinstance(value, (list, tuple, np.ndarray)) else [value]
        if not all(_is_number(x) for x in values):
            raise InputError(
                f"gain {key} of controller {cls.name!r} must be a number or a list of numbers, got {value!r}",
                key=key,
                value=value,
                valid="a number or a list of numbers",
            )


def make_controller(
    spec: Any,
    model: RobotModel,
    dt: float,
    *,
    search_dir: str | os.PathLike[str] | None = None,
    **gains: Any,
) -> Controller:
    """A controller from a spec, with its gains.

    Args:
        spec: a registry name (``"dsc"``, ``"smc"``, ``"ctc"``, ``"adaptive"``,
            ``"rbf_dsc"`` or an entry point's name), ``"module:Class"``, a
            :class:`Controller` subclass, or an instance (returned as is after a
            check that it fits ``model`` and ``dt``; no gains then).
        model: the controller's model.
        dt: control period [s].
        search_dir: folder searched first for the module of ``"module:Class"``
            (a scenario file's folder); then ``sys.path``.
        gains: the class's gain keywords (its ``__init__`` parameters after ``model``, ``dt``).

    Raises:
        NameNotFound: an unknown registry name (the message lists the names).
        InputError: an unresolvable or failing module, a class that is not a
            Controller, an unknown gain, a gain of the wrong type or value.
    """
    if isinstance(spec, Controller):
        if gains:
            raise InputError(
                f"controller instance {spec.name!r} takes no gains here, got {sorted(gains)}; "
                "set them when building it",
                key="gains",
                value=gains,
            )
        if (spec.model.nq, spec.model.nv) != (model.nq, model.nv):
            raise InputError(
                f"controller instance {spec.name!r} was built for nq = {spec.model.nq}, nv = {spec.model.nv}; "
                f"the robot has nq = {model.nq}, nv = {model.nv}",
                key="controller",
                value=spec,
            )
        if abs(spec.dt - float(dt)) > 1e-12 * float(dt):
            raise InputError(
                f"controller instance {spec.name!r} has dt = {spec.dt} s; the run's control period is {dt} s",
                key="dt",
                value=spec.dt,
                valid=dt,
            )
        return spec
    cls = resolve_controller(spec, search_dir=search_dir)
    valid = gain_names(cls)
    unknown = sorted(set(gains) - set(valid))
    if unknown:
        raise InputError(
            f"unknown gain(s) {unknown} for controller {cls.name!r}; valid gains: {valid}",
            key=unknown[0],
            value=gains[unknown[0]],
            valid=valid,
        )
    _check_gain_types(cls, gains)
    return cls(model, dt, **gains)
