"""Disturbances: SCENARIO.md's multi-sine, bounds, options, bad input."""

import math

import numpy as np
import pytest

from dsc_framework import InputError, NameNotFound
from dsc_framework.physics.disturbance import BandLimitedNoise, MultiSine, Pulse, Step, make_disturbance


def test_multisine_is_scenario_md() -> None:
    t = 1.234
    w1 = 2 * math.cos(5 * t) - math.sin(8.1 * t) - math.sin(2.5 * t) * math.cos(3.5 * t) - math.sin(10.5 * t + 3)
    w2 = (
        math.cos(8 * t) ** 2
        + math.sin(4.5 * t - 2)
        + 3 * math.sin(7 * t) * math.cos(2 * t) * math.sin(t)
        - math.cos(6.5 * t)
    )
    assert MultiSine(4, 2.0)(t) == pytest.approx([2 * w1, 2 * w2, 2 * w1, 2 * w2])
    W = MultiSine(4).sample(np.linspace(0, 20, 20001))
    assert np.abs(W[:, 0]).max() <= 5 and np.abs(W[:, 1]).max() <= 6  # SCENARIO.md's bounds
    assert np.abs(W[:, 0]).max() > 3.5


def test_step_pulse_noise() -> None:
    s = Step(3, [1.0, 2.0, 3.0], t0=0.5)
    assert s(0.4) == pytest.approx([0, 0, 0]) and s(0.5) == pytest.approx([1, 2, 3])
    p = Pulse(2, 4.0, t0=1.0, width=0.1)
    assert p(0.99) == pytest.approx([0, 0]) and p(1.05) == pytest.approx([4, 4]) and p(1.1) == pytest.approx([0, 0])
    n = BandLimitedNoise(2, rms=2.0, bandwidth=3.0, seed=7)
    W = n.sample(np.linspace(0, 200, 40001))
    assert np.sqrt(np.mean(W**2, axis=0)) == pytest.approx([2.0, 2.0], rel=0.25)
    assert np.array_equal(W, BandLimitedNoise(2, rms=2.0, bandwidth=3.0, seed=7).sample(np.linspace(0, 200, 40001)))
    spectrum = np.abs(np.fft.rfft(W[:, 0]))
    freqs = np.fft.rfftfreq(W.shape[0], d=200 / 40000)
    assert spectrum[freqs > 3.5].max() < 0.05 * spectrum.max()


def test_bad_disturbances() -> None:
    with pytest.raises(NameNotFound, match="unknown disturbance 'wind'; valid disturbances: 'none', 'multisine'"):
        make_disturbance("wind", 4)
    with pytest.raises(InputError, match="scale must be >= 0"):
        MultiSine(4, -1)
    with pytest.raises(InputError, match="amplitude must be a number or 4 finite numbers"):
        Step(4, [1.0, 2.0])
    with pytest.raises(InputError, match="bad options for disturbance 'pulse'"):
        make_disturbance("pulse", 4, height=3)
    with pytest.raises(InputError, match="width must be > 0"):
        Pulse(4, 1.0, width=0)


@pytest.mark.parametrize(
    "dist",
    [
        MultiSine(4, 1.5),
        Step(3, [1.0, 2.0, 3.0], t0=0.5),
        Pulse(2, 4.0, t0=1.0, width=0.1),
        BandLimitedNoise(3, rms=2.0, bandwidth=3.0, seed=7),
    ],
)
def test_vectorised_sample_equals_pointwise(dist) -> None:
    t = np.linspace(0, 3, 301)
    assert dist.sample(t) == pytest.approx(np.array([dist(x) for x in t]), abs=1e-12)
