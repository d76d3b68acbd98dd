"""Animation frames: the frame times of a motion and the samples nearest to them."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from ..errors import InputError

#: Default animation rate [frames per second of motion time].
DEFAULT_FPS = 30.0
#: Highest animation rate [frames per second] (our choice: a screen shows at
#: most a few hundred, and frames are samples of the run, 1 kHz for the paper's).
MAX_FPS = 1000.0
#: Most animation frames of one playback (our choice: each stores every run's
#: q, a few hundred bytes in the page; 100000 frames are 55 min at 30 fps).
MAX_FRAMES = 100_000


def frame_times(duration: float, fps: float = DEFAULT_FPS) -> np.ndarray:
    """Animation frame times [s] from 0 to ``duration``: ``k / fps`` for
    ``k = 0 .. floor(duration * fps)``, so ``floor(duration * fps) + 1`` frames.

    A duration that is a whole number of frame periods up to floating-point
    rounding keeps its last frame (``1999 * 0.001 * 1000`` is
    ``1998.9999999999998``, still 2000 frames at 1000 fps).
    """
    fps = check_fps(fps)
    duration = float(duration)
    if not math.isfinite(duration) or duration < 0.0:
        raise InputError(f"duration must be a finite number >= 0 [s], got {duration!r}")
    count = math.floor(duration * fps + 1e-6) + 1
    if count > MAX_FRAMES:
        raise InputError(
            f"the animation of a {duration:g} s motion at {fps:g} fps has {count} frames; the limit is {MAX_FRAMES} "
            f"(fps <= {MAX_FRAMES / max(duration, 1e-300):.4g} for this motion)",
            key="fps",
            value=fps,
            valid=f"at most {MAX_FRAMES} frames",
        )
    return np.arange(count, dtype=float) / fps


def frame_samples(t: Sequence[float] | np.ndarray, fps: float = DEFAULT_FPS) -> tuple[np.ndarray, np.ndarray]:
    """Decimate a run sampled at times ``t`` to ``fps`` frames per second.

    Returns ``(times, indices)``: the frame times [s] relative to ``t[0]``
    (:func:`frame_times` of the run's duration ``t[-1] - t[0]``) and, for each
    frame, the index of the sample nearest to it.
    """
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise InputError(f"t must be a non-empty 1-D array of times [s], got shape {t.shape}")
    if not np.all(np.isfinite(t)):
        raise InputError("t has non-finite entries")
    if t.size > 1 and np.any(np.diff(t) <= 0.0):
        raise InputError("t must be strictly increasing")
    times = frame_times(t[-1] - t[0], fps)
    rel = t - t[0]
    right = np.clip(np.searchsorted(rel, times), 1, max(t.size - 1, 1))
    left = right - 1
    if t.size == 1:
        return times, np.zeros(times.size, dtype=int)
    nearer_left = np.abs(times - rel[left]) <= np.abs(rel[right] - times)
    return times, np.where(nearer_left, left, right).astype(int)


def _positive(name: str, x: float) -> float:
    """``x`` as a finite float > 0, or :class:`InputError` naming it."""
    try:
        value = float(x)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be a positive number, got {x!r}") from err
    if not math.isfinite(value) or value <= 0.0:
        raise InputError(f"{name} must be a positive number, got {x!r}")
    return value


def check_fps(fps: float) -> float:
    """``fps`` as a number > 0 and <= :data:`MAX_FPS`."""
    value = _positive("fps", fps)
    if value > MAX_FPS:
        raise InputError(f"fps must be a number > 0 and <= {MAX_FPS:g}, got {fps!r}", key="fps", value=fps)
    return value


def check_speed(speed: float) -> float:
    return _positive("speed", speed)
