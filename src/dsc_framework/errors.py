"""The package's exceptions: one root, leaves that carry their data.

Every leaf also subclasses the builtin a caller would expect (``ValueError``,
``LookupError``, ``FileNotFoundError``, ``RuntimeError``), so code may catch
either the package's class or the builtin.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any


class DSCError(Exception):
    """Root of every exception raised by dsc_framework."""


class ModelError(DSCError, ValueError):
    """A robot description could not be read or is not usable."""


class ExampleRobotDataMissing(ModelError, ImportError):
    """A spec names an example-robot-data robot but the package is not installed
    (``spec``; the message says how to install it or where to point)."""

    def __init__(self, spec: str, requirement: str = "example-robot-data", env: str = "") -> None:
        self.spec = spec
        where = f"; or set {env} to a folder that holds its robots/ folder" if env else ""
        super().__init__(
            f"robot {spec!r} needs the optional package example-robot-data, which is not installed: "
            f"pip install 'dsc_framework[robots]' (or pip install {requirement}){where}"
        )


class MissingDependency(DSCError, ImportError):
    """An optional package that a feature needs is not installed (``package``;
    the message names the feature and the pip command)."""

    def __init__(self, package: str, feature: str, extra: str | None = None) -> None:
        self.package = package
        self.feature = feature
        also = f" (or pip install 'dsc_framework[{extra}]')" if extra else ""
        super().__init__(
            f"{feature} needs the optional package {package}, which is not installed: pip install {package}{also}"
        )


def import_pandas(feature: str) -> Any:
    """The pandas module, or :class:`MissingDependency` naming ``feature`` and ``pip install pandas``."""
    try:
        import pandas
    except ImportError:
        raise MissingDependency("pandas", feature, extra="pandas") from None
    return pandas


class URDFNotFound(ModelError, FileNotFoundError):
    """A URDF path does not exist."""

    def __init__(self, path: str, hint: str | None = None) -> None:
        self.path = path
        super().__init__(f"URDF file not found: {path!r}" + (f" ({hint})" if hint else ""))


def _listing(names: Iterable[str], limit: int = 40) -> str:
    names = list(names)
    shown = ", ".join(repr(n) for n in names[:limit])
    if len(names) > limit:
        shown += f", ... ({len(names) - limit} more)"
    return shown


class NameNotFound(DSCError, LookupError):
    """A frame, joint or registry name that does not exist; lists the valid ones
    (the first ``limit``) and, when given, a ``hint`` of what else is valid."""

    kind = "name"

    def __init__(
        self, name: str, valid: Iterable[str], kind: str | None = None, *, limit: int = 40, hint: str | None = None
    ) -> None:
        if kind is not None:
            self.kind = kind
        self.name = name
        self.valid = list(valid)
        more = f"; {hint}" if hint else ""
        super().__init__(f"unknown {self.kind} {name!r}; valid {self.kind}s: {_listing(self.valid, limit)}{more}")

    def __str__(self) -> str:  # LookupError would add quotes around the message
        return str(self.args[0])


class FrameNotFound(NameNotFound):
    """A frame name not in the model."""

    kind = "frame"


class JointNotFound(NameNotFound):
    """A joint name not in the model."""

    kind = "joint"


class InputError(DSCError, ValueError):
    """An argument of the wrong size, type or value (NaN, negative gain ...).

    Carries its data so that no caller reads the message's text: ``key`` (the
    argument or setting, e.g. ``"substeps"`` or ``"load.mu"``), ``value`` (what
    was given), ``valid`` (a description of what would be valid, or the valid
    names). All are optional; ``str()`` is the one-line message.
    """

    def __init__(self, message: str, *, key: str | None = None, value: object = None, valid: object = None) -> None:
        self.message = message
        self.key = key
        self.value = value
        self.valid = valid
        super().__init__(message)


class SettingError(InputError):
    """A bad setting inside a nested settings dictionary; ``keypath`` locates it
    (e.g. ``("reference", "frames", "tcp", "segments", 0, "center")``) and the
    message is prefixed with its dotted form."""

    def __init__(
        self, keypath: tuple[str | int, ...], message: str, *, value: object = None, valid: object = None
    ) -> None:
        self.keypath = tuple(keypath)
        dotted = dotted_key(self.keypath)
        super().__init__(
            f"{dotted}: {message}" if self.keypath else message, key=dotted or None, value=value, valid=valid
        )
        self.message = message


def dotted_key(keypath: tuple[str | int, ...]) -> str:
    """``("a", "b", 0, "c")`` as ``"a.b[0].c"``."""
    out = ""
    for k in keypath:
        out += f"[{k}]" if isinstance(k, int) else (f".{k}" if out else str(k))
    return out


class ConfigError(DSCError, ValueError):
    """A scenario or sweep setting is invalid; names the file and line when known.

    Data: ``message`` (without the location), ``path``, ``line``, and ``key``
    (the dotted setting, e.g. ``"load.mu"``), ``value``, ``valid`` when known.
    """

    def __init__(
        self,
        message: str,
        path: str | None = None,
        line: int | None = None,
        *,
        key: str | None = None,
        value: object = None,
        valid: object = None,
    ) -> None:
        self.message = message
        self.path = path
        self.line = line
        self.key = key
        self.value = value
        self.valid = valid
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f", line {line}"
            where += ": "
        super().__init__(where + message)


class IKError(DSCError, RuntimeError):
    """Inverse kinematics found no solution (target out of reach, singular ...).

    Carries its data so that no caller reads the message's text (each None when
    not known): ``frame`` (the tool frame that failed), ``target`` (its target
    position [m]; the targets of all frames solved together when no single frame
    is to blame), ``residual`` (the error left: [m], [rad] or [m/s]), ``reason``
    (why, in words: the message without its time or prefix) and ``time`` (the
    reference time [s] of a tabulation that failed). ``IKError("message")`` works.
    """

    def __init__(
        self,
        message: str,
        *,
        frame: str | None = None,
        target: object = None,
        residual: float | None = None,
        reason: str | None = None,
        time: float | None = None,
    ) -> None:
        self.message = message
        self.frame = frame
        self.target = target
        self.residual = residual
        self.reason = reason if reason is not None else message
        self.time = time
        super().__init__(message)

    def with_detail(self, detail: str) -> IKError:
        """The same failure with ``detail`` (e.g. how singular the path was) added to its message and reason."""
        return IKError(
            f"{self.message}; {detail}",
            frame=self.frame,
            target=self.target,
            residual=self.residual,
            reason=f"{self.reason}; {detail}",
            time=self.time,
        )

    def at_time(self, time: float) -> IKError:
        """The same failure met at reference time ``time`` [s] of a tabulation."""
        return IKError(
            f"inverse kinematics failed at t = {time:.6g} s: {self.reason}",
            frame=self.frame,
            target=self.target,
            residual=self.residual,
            reason=self.reason,
            time=time,
        )


class PhysicsError(DSCError, RuntimeError):
    """A physics failure in the middle of a run (not bad input): carries the
    simulated ``time`` [s] at which it happened (None when not in a run)."""

    def __init__(self, message: str, time: float | None = None) -> None:
        self.message = message
        self.time = time
        super().__init__(message)


class SimulationDiverged(PhysicsError):
    """The simulated state became non-finite or exploded. Carries the ``time``,
    the state ``q``, ``v``, the ``reason``, and when known the ``controller``'s
    name, the ``joint`` with the largest |velocity| and the RK4 ``substeps`` per
    control period; the message names them and what to try (not the raw arrays)."""

    def __init__(
        self,
        time: float,
        q: object,
        v: object,
        reason: str,
        *,
        controller: str | None = None,
        joint: str | None = None,
        joint_velocity: float | None = None,
        substeps: int | None = None,
    ) -> None:
        self.q = q
        self.v = v
        self.reason = reason
        self.controller = controller
        self.joint = joint
        self.substeps = substeps
        who = f" under controller {controller!r}" if controller else ""
        where = ""
        if joint is not None:
            speed = f" ({joint_velocity:.3g} rad/s or m/s)" if joint_velocity is not None else ""
            where = f"; fastest joint {joint!r}{speed}"
        steps = f" with {substeps} RK4 step{'s' if substeps != 1 else ''} per control period" if substeps else ""
        super().__init__(
            f"simulation diverged at t = {time:.6g} s{who} ({reason}){where}{steps}; try smaller gains or a "
            "higher control rate (gains too fast for the control period), a smaller disturbance, or more "
            "substeps for a stiff plant (dsc-sim check-model shows its fastest joints)",
            time,
        )


class ControllerFailed(DSCError, RuntimeError):
    """A controller's code failed in the middle of a run: it raised, or returned
    a torque or acceleration of the wrong type, shape or a non-finite value.
    Carries the ``controller``'s name, the ``time`` [s] and ``tick`` it happened
    at, and the ``reason`` (what it raised or returned, shortened)."""

    def __init__(self, controller: str, time: float, tick: int, reason: str) -> None:
        self.controller = controller
        self.time = time
        self.tick = tick
        self.reason = reason
        super().__init__(f"controller {controller!r} failed at t = {time:.6g} s (tick {tick}): {reason}")


class GraspUnbounded(PhysicsError):
    """The "actual" load relation has no bounded squeeze force: its loop gain
    reached 1 (``loop_gain``), with the grasp's ``mu`` and ``safety``."""

    def __init__(self, loop_gain: float, mu: float, safety: float, time: float | None = None) -> None:
        self.loop_gain = loop_gain
        self.mu = mu
        self.safety = safety
        super().__init__(
            "the grasp relation has no bounded squeeze force: the squeeze moves the tips' mean "
            f"acceleration sideways faster than friction can follow (loop gain {loop_gain:.3g} "
            f">= 1 with mu = {mu}, safety = {safety}); use a smaller safety factor, a larger mu, "
            "or the plant load mode 'reference'",
            time,
        )


class GraspSingular(PhysicsError):
    """The grasp relation is singular: the arms cannot move the load."""

    def __init__(self, time: float | None = None) -> None:
        super().__init__("the grasp relation is singular (the arms cannot move the load)", time)


class NativeUnavailable(DSCError, RuntimeError):
    """The compiled plant step cannot be built or loaded here (the message says why)."""


class SweepError(DSCError, RuntimeError):
    """A sweep cannot go on (a worker died, the results file is not this sweep's ...)."""


class ViewerError(DSCError, RuntimeError):
    """The meshcat server could not be started, or does not answer."""


class LoadEventWarning(UserWarning):
    """What became of the load in a contact-plant run: it slipped or was dropped
    (results, not errors). Carries the ``time`` [s] and the ``event`` ("slip", "drop")."""

    def __init__(self, message: str, time: float, event: str) -> None:
        self.time = time
        self.event = event
        super().__init__(message)


class GraspWarning(UserWarning):
    """A grasp that is allowed but will not hold as planned (a safety factor below 1)."""


class TorqueLimitWarning(UserWarning):
    """The torque limits cannot hold the robot along its reference, or a run saturated."""


class RunFailedWarning(UserWarning):
    """A run stopped early (it diverged, its controller failed, or the plant's
    solve did): a result, kept with the others; the message says why."""


class TrackingLostWarning(UserWarning):
    """A run lost its track (:func:`dsc_framework.results.metrics.tracking_lost`):
    carries ``where`` (the time, tick, joint or frame, error and bound)."""

    def __init__(self, message: str, where: dict[str, object]) -> None:
        self.where = where
        super().__init__(message)
