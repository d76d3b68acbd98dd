r"""Disturbance torques W(t) [N m], subtracted from the joint torques (eq. 8).

Each disturbance is a deterministic function of time, so the plant evaluates
it at every integrator stage (SCENARIO.md: W acts on the continuous plant).

* :class:`MultiSine` — SCENARIO.md's bounded multi-sine of Fig. 3 (our choice:
  the paper prints no formula), with an amplitude scale.
* :class:`Step`, :class:`Pulse` — constant torques from a time on / in a window.
* :class:`BandLimitedNoise` — seeded sum of random sinusoids below a cut-off,
  scaled to a given RMS (our choice of a smooth, reproducible "noise").
* :class:`NoDisturbance`.
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ..errors import InputError, NameNotFound

__all__ = [
    "Disturbance",
    "NoDisturbance",
    "MultiSine",
    "Step",
    "Pulse",
    "BandLimitedNoise",
    "DISTURBANCES",
    "make_disturbance",
]


def _finite(name: str, value: Any, positive: bool = False, nonneg: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"disturbance {name} must be a number, got {value!r}") from None
    if not math.isfinite(x) or (positive and x <= 0) or (nonneg and x < 0):
        need = "> 0" if positive else (">= 0" if nonneg else "finite")
        raise InputError(f"disturbance {name} must be {need}, got {value!r}")
    return x


class Disturbance(ABC):
    """W(t): a torque [N m] of size nv for every time t [s]."""

    def __init__(self, nv: int) -> None:
        if int(nv) < 1:
            raise InputError(f"disturbance needs nv >= 1, got {nv!r}")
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
    r"""SCENARIO.md's disturbance (Fig. 3; our choice, the paper prints none):

    w1(t) = 2 cos 5t - sin 8.1t - sin 2.5t cos 3.5t - sin(10.5t + 3)
    w2(t) = cos^2 8t + sin(4.5t - 2) + 3 sin 7t cos 2t sin t - cos 6.5t
    W = scale (w1, w2, w1, w2, ...) (repeated over the joints).
    """

    def __init__(self, nv: int, scale: float = 1.0) -> None:
        super().__init__(nv)
        self.scale = _finite("scale", scale, nonneg=True)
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
        out[self._even] = self.scale * w1
        out[self._odd] = self.scale * w2
        return out

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        s, c = np.sin, np.cos
        w1 = 2 * c(5 * t) - s(8.1 * t) - s(2.5 * t) * c(3.5 * t) - s(10.5 * t + 3)
        w2 = c(8 * t) ** 2 + s(4.5 * t - 2) + 3 * s(7 * t) * c(2 * t) * s(t) - c(6.5 * t)
        out = np.empty((t.size, self.nv))
        out[:, self._even] = self.scale * w1[:, None]
        out[:, self._odd] = self.scale * w2[:, None]
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": "multisine", "scale": self.scale}


def _amplitude(nv: int, amplitude: float | Sequence[float]) -> np.ndarray:
    try:
        amp = np.asarray(amplitude, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"disturbance amplitude must be numbers [N m], got {amplitude!r}") from None
    if amp.ndim == 0:
        amp = np.full(nv, float(amp))
    if amp.shape != (nv,) or not np.all(np.isfinite(amp)):
        raise InputError(f"disturbance amplitude must be a number or {nv} finite numbers [N m], got {amplitude!r}")
    return amp


class Step(Disturbance):
    """W = amplitude for t >= t0, else 0."""

    def __init__(self, nv: int, amplitude: float | Sequence[float] = 1.0, t0: float = 0.0) -> None:
        super().__init__(nv)
        self.amplitude = _amplitude(self.nv, amplitude)
        self.t0 = _finite("t0", t0)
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

    def __init__(self, nv: int, amplitude: float | Sequence[float] = 1.0, t0: float = 0.0, width: float = 0.1) -> None:
        super().__init__(nv)
        self.amplitude = _amplitude(self.nv, amplitude)
        self.t0 = _finite("t0", t0)
        self.width = _finite("width", width, positive=True)
        self._zero = np.zeros(self.nv)

    def __call__(self, t: float) -> np.ndarray:
        return self.amplitude if self.t0 <= t < self.t0 + self.width else self._zero

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        on = (self.t0 <= t) & (t < self.t0 + self.width)
        return on[:, None] * self.amplitude[None, :]

    def describe(self) -> dict[str, Any]:
        return {"kind": "pulse", "amplitude": self.amplitude.tolist(), "t0": self.t0, "width": self.width}


class BandLimitedNoise(Disturbance):
    r"""Seeded band-limited noise: per joint, a sum of ``n_components`` sinusoids
    with frequencies uniform in (0, bandwidth] [Hz] and random phases, scaled so
    that each joint's RMS is ``rms`` [N m] (our choice of construction)."""

    def __init__(
        self, nv: int, rms: float = 1.0, bandwidth: float = 5.0, seed: int = 0, n_components: int = 32
    ) -> None:
        super().__init__(nv)
        self.rms = _finite("rms", rms, nonneg=True)
        self.bandwidth = _finite("bandwidth", bandwidth, positive=True)
        if int(n_components) < 1:
            raise InputError(f"disturbance n_components must be >= 1, got {n_components!r}")
        self.seed = int(seed)
        rng = np.random.default_rng(self.seed)
        self._omega = 2 * math.pi * rng.uniform(0.0, self.bandwidth, (self.nv, int(n_components)))
        self._phase = rng.uniform(0.0, 2 * math.pi, (self.nv, int(n_components)))
        # Each unit sinusoid has RMS 1/sqrt(2); n of them with random phases sum to RMS sqrt(n/2).
        self._gain = self.rms / math.sqrt(int(n_components) / 2.0)

    def __call__(self, t: float) -> np.ndarray:
        return self._gain * np.sin(self._omega * t + self._phase).sum(axis=1)

    def sample(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float).reshape(-1)
        out = np.empty((t.size, self.nv))
        for i in range(self.nv):  # one joint at a time keeps memory at (n_components x len(t))
            out[:, i] = self._gain * np.sin(np.outer(t, self._omega[i]) + self._phase[i]).sum(axis=1)
        return out

    def describe(self) -> dict[str, Any]:
        return {"kind": "noise", "rms": self.rms, "bandwidth": self.bandwidth, "seed": self.seed}


#: Disturbances by name: the scenario's ``disturbance.kind``.
DISTURBANCES: dict[str, Callable[..., Disturbance]] = {
    "none": NoDisturbance,
    "multisine": MultiSine,
    "step": Step,
    "pulse": Pulse,
    "noise": BandLimitedNoise,
}


def make_disturbance(kind: str, nv: int, **options: Any) -> Disturbance:
    """A disturbance by name (see :data:`DISTURBANCES`) with its options."""
    if kind not in DISTURBANCES:
        raise NameNotFound(kind, DISTURBANCES, kind="disturbance")
    try:
        return DISTURBANCES[kind](nv, **options)
    except TypeError as err:
        raise InputError(f"bad options for disturbance {kind!r}: {err}") from None
