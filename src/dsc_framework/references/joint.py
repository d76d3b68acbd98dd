r"""Joint-space references: sinusoids or splines through waypoints, one
coordinate per joint velocity (:class:`JointSpaceReference`), and the parser
of a scenario's ``[reference]`` table of kind "joint"."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import InputError, SettingError
from .settings import KeyPath, check_keys, read_number, read_vector

__all__ = ["JointSpaceReference", "joint_space_reference"]


@dataclass(frozen=True)
class JointSpaceReference:
    r"""A joint-space reference theta(t) [rad or m], one coordinate per joint
    velocity (every controlled joint must have one degree of freedom: revolute,
    continuous or prismatic); the configuration is q = neutral (+) theta, so a
    continuous joint's theta is its angle.

    * ``form = "sine"``: theta = center + amplitude sin(2 pi frequency t + phase)
      (each a number or one per joint; center defaults to the start configuration);
    * ``form = "waypoints"``: a cubic spline through ``positions`` at ``times``
      [s], at rest at both ends; the start configuration is prepended at t = 0
      when the first time is > 0; it holds the last waypoint afterwards.
    """

    form: str
    center: np.ndarray | None = None
    amplitude: np.ndarray | float = 0.0
    frequency: np.ndarray | float = 0.0
    phase: np.ndarray | float = 0.0
    times: np.ndarray | None = None
    positions: np.ndarray | None = None

    def sample(self, t: np.ndarray, theta0: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """theta, theta', theta'' (N, n) at times ``t``; ``theta0`` is the start
        configuration's coordinates."""
        t = np.atleast_1d(np.asarray(t, dtype=float))[:, None]
        theta0 = np.asarray(theta0, dtype=float).reshape(-1)
        if self.form == "sine":
            n = theta0.size
            c = _sized("center", self.center, n) if self.center is not None else theta0
            om = 2.0 * math.pi * _sized("frequency", self.frequency, n)
            arg = om * t + _sized("phase", self.phase, n)
            A = _sized("amplitude", self.amplitude, n)
            th = c + A * np.sin(arg)
            return th, A * om * np.cos(arg), -A * om * om * np.sin(arg)
        from scipy.interpolate import CubicSpline

        assert self.times is not None and self.positions is not None
        times, pos = self.times, self.positions
        if times[0] > 0:
            times, pos = np.concatenate([[0.0], times]), np.vstack([theta0, pos])
        tt = t[:, 0]
        if times.size < 2:
            z = np.zeros((tt.size, pos.shape[1]))
            return np.tile(pos[0], (tt.size, 1)), z, z.copy()
        cs = CubicSpline(times, pos, axis=0, bc_type="clamped")
        x = np.clip(tt, times[0], times[-1])
        inside = ((tt >= times[0]) & (tt <= times[-1]))[:, None]
        return cs(x), np.where(inside, cs(x, 1), 0.0), np.where(inside, cs(x, 2), 0.0)


def _sized(name: str, value: np.ndarray | float, n: int) -> np.ndarray:
    """A sinusoid's setting (a number, or one per joint coordinate) as ``n`` numbers."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise InputError(
            f"joint reference {name} has {arr.size} entries; the robot has {n} joint coordinates",
            key=name,
            value=value,
            valid=f"a number or {n} numbers",
        )
    return arr


def _per_joint(d: Mapping[str, Any], key: str, n: int | None, where: KeyPath, default: float) -> Any:
    value = d.get(key, default)
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return read_number(d, key, where, default)
    if isinstance(value, list):
        if n is None:
            return read_vector(value, len(value), (*where, key))
        if len(value) != n:
            raise SettingError(
                (*where, key),
                f"has {len(value)} entries; the robot has {n} controlled joints",
                value=value,
                valid=f"a number or {n} numbers",
            )
        return read_vector(value, n, (*where, key))
    raise SettingError((*where, key), f"must be a number or a list of numbers (one per joint), got {value!r}")


def joint_space_reference(
    settings: Mapping[str, Any], n: int | None = None, where: KeyPath = ("reference",)
) -> JointSpaceReference:
    """A :class:`JointSpaceReference` from a ``[reference]`` table (kind "joint");
    ``n`` (the number of joint coordinates) checks the sizes when known."""
    keys = ("kind", "center", "amplitude", "frequency", "phase", "times", "positions")
    check_keys(settings, keys, where, "a joint reference")
    wave = [k for k in ("center", "amplitude", "frequency", "phase") if k in settings]
    points = [k for k in ("times", "positions") if k in settings]
    if wave and points:
        raise SettingError(
            (*where, points[0]), f"give either sinusoids ({', '.join(wave)}) or waypoints (times, positions), not both"
        )
    if points:
        times, pos = settings.get("times"), settings.get("positions")
        if not isinstance(times, list) or not times:
            raise SettingError((*where, "times"), f"must be a list of times [s], got {times!r}")
        tv = read_vector(times, len(times), (*where, "times"), "times [s]")
        if tv[0] < 0 or np.any(np.diff(tv) <= 0):
            raise SettingError((*where, "times"), f"must start at >= 0 and increase, got {times!r}")
        if not isinstance(pos, list) or len(pos) != len(times):
            raise SettingError(
                (*where, "positions"), f"must be a list of {len(times)} joint vectors (one per time), got {pos!r}"
            )
        width = n if n is not None else (len(pos[0]) if isinstance(pos[0], list) else 0)
        rows = []
        for i, row in enumerate(pos):
            if isinstance(row, list) and len(row) != width:
                need = f"the robot has {n} controlled joints" if n is not None else f"positions[0] has {width}"
                raise SettingError((*where, "positions", i), f"has {len(row)} entries; {need}")
            rows.append(read_vector(row, width, (*where, "positions", i), "joint positions [rad or m]"))
        return JointSpaceReference("waypoints", times=tv, positions=np.array(rows))
    center = settings.get("center")
    return JointSpaceReference(
        "sine",
        center=None if center is None else _per_joint(settings, "center", n, where, 0.0) * np.ones(n or 1),
        amplitude=_per_joint(settings, "amplitude", n, where, 0.0),
        frequency=_per_joint(settings, "frequency", n, where, 0.0),
        phase=_per_joint(settings, "phase", n, where, 0.0),
    )
