"""The package's exceptions: one root, leaves that carry their data.

Every leaf also subclasses the builtin a caller would expect (``ValueError``,
``LookupError``, ``FileNotFoundError``, ``RuntimeError``), so code may catch
either the package's class or the builtin.
"""

from __future__ import annotations

from collections.abc import Iterable


class DSCError(Exception):
    """Root of every exception raised by dsc_framework."""


class ModelError(DSCError, ValueError):
    """A robot description could not be read or is not usable."""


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
    """A frame, joint or registry name that does not exist; lists the valid ones."""

    kind = "name"

    def __init__(self, name: str, valid: Iterable[str], kind: str | None = None) -> None:
        if kind is not None:
            self.kind = kind
        self.name = name
        self.valid = list(valid)
        super().__init__(f"unknown {self.kind} {name!r}; valid {self.kind}s: {_listing(self.valid)}")

    def __str__(self) -> str:  # LookupError would add quotes around the message
        return str(self.args[0])


class FrameNotFound(NameNotFound):
    """A frame name not in the model."""

    kind = "frame"


class JointNotFound(NameNotFound):
    """A joint name not in the model."""

    kind = "joint"


class InputError(DSCError, ValueError):
    """An argument of the wrong size, type or value (NaN, negative gain ...)."""


class ConfigError(DSCError, ValueError):
    """A scenario or sweep setting is invalid; names the file and line when known."""

    def __init__(self, message: str, path: str | None = None, line: int | None = None) -> None:
        self.path = path
        self.line = line
        where = ""
        if path is not None:
            where = f"{path}"
            if line is not None:
                where += f", line {line}"
            where += ": "
        super().__init__(where + message)


class IKError(DSCError, RuntimeError):
    """Inverse kinematics found no solution (target out of reach, singular ...)."""


class SimulationDiverged(DSCError, RuntimeError):
    """The simulated state became non-finite or exploded; carries time and state."""

    def __init__(self, time: float, q: object, v: object, reason: str) -> None:
        self.time = time
        self.q = q
        self.v = v
        super().__init__(f"simulation diverged at t = {time:.6g} s ({reason}); q = {q}, v = {v}")


class ViewerError(DSCError, RuntimeError):
    """The meshcat server could not be started, or does not answer."""
