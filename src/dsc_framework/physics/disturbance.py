r"""Disturbance torques W(t) [N m], subtracted from the joint torques (eq. 8).

Each disturbance is a deterministic function of time, so the plant evaluates
it at every integrator stage (docs/paper.md, C16: W acts on the continuous plant).

* :class:`MultiSine` — the bounded multi-sine of Fig. 3 (docs/paper.md, C16; our choice:
  the paper prints no formula), with an amplitude scale.
* :class:`Step`, :class:`Pulse` — constant torques from a time on / in a window.
* :class:`BandLimitedNoise` — seeded sum of random sinusoids below a cut-off,
  scaled to a given RMS (our choice of a smooth, reproducible "noise").
* :class:`NoDisturbance`.

Sizes per joint: every size option (multisine ``scale``, step and pulse
``amplitude``, noise ``rms``) and the noise's ``bandwidth`` take a number (the
same for every joint) or one number per joint velocity (nv numbers), so that a
size that matters at the shoulder need not spin the wrist. With
:func:`make_disturbance`'s ``relative_to = "effort_limit"`` (our choice) the
size is a fraction of each joint's URDF effort limit.
"""

from __future__ import annotations

import hashlib
import inspect
import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import InputError, NameNotFound
from ..model.robot import RobotModel

__all__ = [
    "Disturbance",
    "NoDisturbance",
    "MultiSine",
    "Step",
    "Pulse",
    "BandLimitedNoise",
    "DISTURBANCES",
    "RELATIVE_TO",
    "make_disturbance",
]

#: Values of :func:`make_disturbance`'s ``relative_to``.
RELATIVE_TO = ("none", "effort_limit")


def _number(name: str, value: Any, *, positive: bool = False, nonneg: bool = False) -> float:
    """``value`` as a finite float (> 0 if ``positive``, >= 0 if ``nonneg``), or a one-line error."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"disturbance {name} must be a number, got {value!r}", key=name, value=value, valid="a number")
    x = float(value)
    if not math.isfinite(x) or (positive and x <= 0) or (nonneg and x < 0):
        need = "> 0" if positive else (">= 0" if nonneg else "finite")
        raise InputError(f"disturbance {name} must be {need}, got {value!r}", key=name, value=value, valid=need)
    return x


def _per_joint(
    name: str, value: Any, nv: int, unit: str, *, positive: bool = False, nonneg: bool = False
) -> np.ndarray:
    """A number (the same for every joint) or one number per joint velocity, as nv floats."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value.item()
    if isinstance(value, (list, tuple, np.ndarray)):
        items = list(value)
        if len(items) != nv or (isinstance(value, np.ndarray) and value.ndim != 1):
            raise InputError(
                f"disturbance {name} takes a number or {nv} numbers{f' [{unit}]' if unit else ''} "
                "(one per joint velocity), "
                f"got {len(items)} numbers: {value!r}",
                key=name,
                value=value,
                valid=f"a number or {nv} numbers",
            )
        return np.array([_number(f"{name}[{i}]", x, positive=positive, nonneg=nonneg) for i, x in enumerate(items)])
    return np.full(nv, _number(name, value, positive=positive, nonneg=nonneg))


def _plain(values: np.ndarray) -> float | list[float]:
    """Per-joint values as plain data: one number when they are all equal."""
    return float(values[0]) if np.all(values == values[0]) else values.tolist()


class Disturbance(ABC):
    """W(t): a torque [N m] of size nv for every time t [s]."""

    #: The option that sizes the disturbance (scaled by ``relative_to``), None if none does.
    size_option: str | None = None

    def __init__(self, nv: int) -> None:
        if isinstance(nv, bool) or not isinstance(nv, (int, np.integer)) or nv < 1:
            raise InputError(f"disturbance needs nv >= 1 (an integer), got {nv!r}", key="nv", value=nv, valid=">= 1")
        self.nv = int(nv)

    @abstractmethod
    def __call__(self, t: float) -> np.ndarray:
        """W(t) [N m], shape (nv,)."""

    def sample(self, t: np.ndarray) -> np.ndarray:
        """W at many times, shape (len(t), nv) (subclasses vectorise it)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        return np.array([self(float(x)) for x in t]).reshape(t.size, self.nv)

    def describe(self) -> dict[str, Any]:
        """Settings as plain data (for metrics.json)."""
        return {"kind": type(self).__name__}


class NoDisturbance(Disturbance):
    """W = 0."""

    def __init__(self, nv: int) -> None:
        super().__init__(nv)
        self._zero = np.zeros(self.nv)

    def __call__(self, t: float) -> np.ndarray:
        return self._zero

    def sample(self, t: np.ndarray) -> np.ndarray:
        return np.zeros((np.asarray(t).size, self.nv))


class MultiSine(Disturbance):
    r"""The disturbance of Fig. 3 (docs/paper.md, C16; our choice, the paper prints none):

    w1(t) = 2 cos 5t - sin 8.1t - sin 2.5t cos 3.5t - sin(10.5t + 3)
    w2(t) = cos^2 8t + sin(4.5t - 2) + 3 sin 7t cos 2t sin t - cos 6.5t
    W_j = scale_j (w1, w2, w1, w2, ...)_j (repeated over the joints; ``scale`` a
    number or one per joint velocity).
    """

    size_option = "scale"

    def __init__(self, nv: int, scale: float | Sequence[float] = 1.0) -> None:
        super().__init__(nv)
        self.scale = _per_joint("scale", scale, self.nv, "", nonneg=True)
        self._even = np.arange(0, self.nv, 2)
        self._odd = np.arange(1, self.nv, 2)

    @staticmethod
    def components(t: float) -> tuple[float, float]:
        """(w1, w2) at time t, unscaled [N m]."""
        s, c = math.sin, math.cos
        w1 = 2 * c(5 * t) - s(8.1 * t) - s(2.5 * t) * c(3.5 * t) - s(10.5 * t + 3)
        w2 = c(8 * t) ** 2 + s(4.5 * t - 2) + 3 * s(7 * t) * c(2 * t) * s(t) - c(6.5 * t)
        return w1, w2

    def __call__(self, t: float) -> np.ndarray:
        w1, w2 = self.components(t)
        out = np.empty(self.nv)
        out[self._even] = self.scale[self._even] * w1
        out[self._odd] = self.scale[self._odd] * w2
        return out

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        w1, w2 = _multisine_components(t)
        out = np.empty((t.size, self.nv))
        out[:, self._even] = self.scale[self._even] * w1[:, None]
        out[:, self._odd] = self.scale[self._odd] * w2[:, None]
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": "multisine", "scale": _plain(self.scale)}


#: The unscaled (w1, w2) of the last few time grids sampled (a sweep samples the
#: same grid once per run, with another scale; our choice of a small cache).
_COMPONENTS: dict[tuple[int, bytes], tuple[np.ndarray, np.ndarray]] = {}


def _multisine_components(t: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """MultiSine's (w1, w2) at the times ``t`` [s] (read-only arrays, kept for a next call on the same times)."""
    key = (t.size, hashlib.blake2b(t.tobytes(), digest_size=16).digest())
    found = _COMPONENTS.get(key)
    if found is not None:
        return found
    s, c = np.sin, np.cos
    w1 = 2 * c(5 * t) - s(8.1 * t) - s(2.5 * t) * c(3.5 * t) - s(10.5 * t + 3)
    w2 = c(8 * t) ** 2 + s(4.5 * t - 2) + 3 * s(7 * t) * c(2 * t) * s(t) - c(6.5 * t)
    w1.flags.writeable = w2.flags.writeable = False
    if len(_COMPONENTS) >= 4:
        _COMPONENTS.pop(next(iter(_COMPONENTS)))
    _COMPONENTS[key] = (w1, w2)
    return w1, w2


class Step(Disturbance):
    """W = amplitude for t >= t0, else 0."""

    size_option = "amplitude"

    def __init__(self, nv: int, amplitude: float | Sequence[float] = 1.0, t0: float = 0.0) -> None:
        super().__init__(nv)
        self.amplitude = _per_joint("amplitude", amplitude, self.nv, "N m")
        self.t0 = _number("t0", t0)
        self._zero = np.zeros(self.nv)

    def __call__(self, t: float) -> np.ndarray:
        return self.amplitude if t >= self.t0 else self._zero

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        return (t >= self.t0)[:, None] * self.amplitude[None, :]

    def describe(self) -> dict[str, Any]:
        return {"kind": "step", "amplitude": self.amplitude.tolist(), "t0": self.t0}


class Pulse(Disturbance):
    """W = amplitude for t0 <= t < t0 + width, else 0."""

    size_option = "amplitude"

    def __init__(self, nv: int, amplitude: float | Sequence[float] = 1.0, t0: float = 0.0, width: float = 0.1) -> None:
        super().__init__(nv)
        self.amplitude = _per_joint("amplitude", amplitude, self.nv, "N m")
        self.t0 = _number("t0", t0)
        self.width = _number("width", width, positive=True)
        self._zero = np.zeros(self.nv)

    def __call__(self, t: float) -> np.ndarray:
        return self.amplitude if self.t0 <= t < self.t0 + self.width else self._zero

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        on = (self.t0 <= t) & (t < self.t0 + self.width)
        return on[:, None] * self.amplitude[None, :]

    def describe(self) -> dict[str, Any]:
        return {"kind": "pulse", "amplitude": self.amplitude.tolist(), "t0": self.t0, "width": self.width}


#: Most sinusoids per joint of the band-limited noise (our choice: its
#: spectrum is smooth from a few dozen on; the default is 32).
MAX_NOISE_COMPONENTS = 4096
_SAMPLE_CHUNK = 1 << 20  # floats of one block of :meth:`BandLimitedNoise.sample` (8 MB)


class BandLimitedNoise(Disturbance):
    r"""Seeded band-limited noise: per joint, a sum of ``n_components`` sinusoids
    with frequencies uniform in (0, bandwidth] [Hz] and random phases, scaled so
    that each joint's RMS is ``rms`` [N m] (our choice of construction). ``rms``
    and ``bandwidth``: a number or one per joint velocity; ``seed``: an integer >= 0."""

    size_option = "rms"

    def __init__(
        self,
        nv: int,
        rms: float | Sequence[float] = 1.0,
        bandwidth: float | Sequence[float] = 5.0,
        seed: int = 0,
        n_components: int = 32,
    ) -> None:
        super().__init__(nv)
        self.rms = _per_joint("rms", rms, self.nv, "N m", nonneg=True)
        self.bandwidth = _per_joint("bandwidth", bandwidth, self.nv, "Hz", positive=True)
        self.seed = _integer("seed", seed, 0)
        n = _integer("n_components", n_components, 1)
        if n > MAX_NOISE_COMPONENTS:
            raise InputError(
                f"disturbance n_components must be an integer >= 1 and <= {MAX_NOISE_COMPONENTS}, got {n}: each "
                f"evaluation sums nv x n_components = {self.nv * n:.3g} sines (about {self.nv * n * 1e-8:.3g} s at "
                "10 ns a sine), at every RK4 stage of every tick",
                key="n_components",
                value=n,
                valid=f"an integer >= 1 and <= {MAX_NOISE_COMPONENTS}",
            )
        rng = np.random.default_rng(self.seed)
        self._omega = 2 * math.pi * rng.uniform(0.0, self.bandwidth[:, None], (self.nv, n))
        self._phase = rng.uniform(0.0, 2 * math.pi, (self.nv, n))
        # Each unit sinusoid has RMS 1/sqrt(2); n of them with random phases sum to RMS sqrt(n/2).
        self._gain = self.rms / math.sqrt(n / 2.0)

    def __call__(self, t: float) -> np.ndarray:
        return self._gain * np.sin(self._omega * t + self._phase).sum(axis=1)

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.empty((t.size, self.nv))
        chunk = max(1, _SAMPLE_CHUNK // self._omega.shape[1])  # memory of (chunk x n_components) at a time
        for i in range(self.nv):
            for k in range(0, t.size, chunk):
                tk = t[k : k + chunk]
                out[k : k + chunk, i] = self._gain[i] * np.sin(np.outer(tk, self._omega[i]) + self._phase[i]).sum(
                    axis=1
                )
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": "noise", "rms": _plain(self.rms), "bandwidth": _plain(self.bandwidth), "seed": self.seed}


def _integer(name: str, value: Any, low: int) -> int:
    """``value`` as an integer >= ``low``, or a one-line error."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(
            f"disturbance {name} must be an integer >= {low}, got {value!r}",
            key=name,
            value=value,
            valid=f"an integer >= {low}",
        )
    return int(value)


#: Disturbances by name: the scenario's ``disturbance.kind``.
DISTURBANCES: dict[str, Callable[..., Disturbance]] = {
    "none": NoDisturbance,
    "multisine": MultiSine,
    "step": Step,
    "pulse": Pulse,
    "noise": BandLimitedNoise,
}


def make_disturbance(kind: str, model: RobotModel | int, **options: Any) -> Disturbance:
    """A disturbance by name (see :data:`DISTURBANCES`) with its options.

    ``model``: the robot, or only its number of joint velocities nv.
    ``options``: the kind's constructor options (checked by name: an unknown one
    is refused with the valid ones), and for kinds with a size option
    (``size_option``: multisine ``scale``, step and pulse ``amplitude``, noise
    ``rms``) ``relative_to``: ``"none"`` (default, the size in N m, or a plain
    factor for multisine) or ``"effort_limit"`` (our choice: the size is a
    fraction of each joint's URDF effort limit, ``model.effort_limits``; needs
    the model, and an effort limit > 0 for every joint).
    """
    if kind not in DISTURBANCES:
        raise NameNotFound(kind, DISTURBANCES, kind="disturbance")
    cls = DISTURBANCES[kind]
    params = inspect.signature(cls).parameters
    size = getattr(cls, "size_option", None)
    valid = [p for p in params if p != "nv"] + (["relative_to"] if size else [])
    unknown = [k for k in options if k not in valid]
    if unknown:
        raise InputError(
            f"bad options for disturbance {kind!r}: unknown option {unknown[0]!r}; valid options: {valid}",
            key=unknown[0],
            value=options[unknown[0]],
            valid=valid,
        )
    relative = options.pop("relative_to", "none")
    if relative not in RELATIVE_TO:
        raise InputError(
            f"disturbance relative_to must be one of {list(RELATIVE_TO)}, got {relative!r}",
            key="relative_to",
            value=relative,
            valid=list(RELATIVE_TO),
        )
    nv = model.nv if isinstance(model, RobotModel) else model
    dist = cls(nv, **options)  # checks every option as given
    if relative == "none":
        return dist
    assert size is not None
    fraction = options.get(size, params[size].default)
    options[size] = _per_joint(size, fraction, dist.nv, "") * _effort_limits(model)
    return cls(nv, **options)


def _effort_limits(model: RobotModel | int) -> np.ndarray:
    """Every joint's effort limit [N m] (> 0), for ``relative_to = "effort_limit"``."""
    if not isinstance(model, RobotModel):
        raise InputError(
            "disturbance relative_to = 'effort_limit' needs the robot's effort limits: pass the RobotModel, not nv",
            key="relative_to",
            value="effort_limit",
        )
    eff = model.effort_limits
    ok = np.isfinite(eff) & (eff > 0)
    bad = [n for n in model.joint_names if not np.all(ok[model.joint_velocity_slice(n)])]
    if bad:
        raise InputError(
            f"disturbance relative_to = 'effort_limit': the URDF gives no effort limit (> 0) for joints {bad}",
            key="relative_to",
            value="effort_limit",
            valid="a URDF with <limit effort> > 0 on every joint",
        )
    return eff
