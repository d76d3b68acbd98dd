"""Disturbances: the multi-sine of docs/paper.md, C16, bounds, per-joint sizes, sizes relative to
the effort limits, options checked by name and type, bad input."""

import math

import numpy as np
import pytest

from dsc_framework import InputError, NameNotFound, RobotModel, urdf_path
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
    assert np.abs(W[:, 0]).max() <= 5 and np.abs(W[:, 1]).max() <= 6  # the bounds of docs/paper.md, C16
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
    with pytest.raises(InputError, match="width must be > 0"):
        Pulse(4, 1.0, width=0)
    with pytest.raises(InputError, match=r"^disturbance t0 must be a number, got 'soon'$"):
        make_disturbance("step", 4, t0="soon")
    with pytest.raises(InputError, match=r"^disturbance amplitude must be a number, got None$"):
        make_disturbance("pulse", 4, amplitude=None)


def test_unknown_options_are_listed_with_the_valid_ones() -> None:
    with pytest.raises(InputError) as info:
        make_disturbance("pulse", 4, height=3)
    assert str(info.value) == (
        "bad options for disturbance 'pulse': unknown option 'height'; valid options: "
        "['amplitude', 't0', 'width', 'relative_to']"
    )
    assert (info.value.key, info.value.value) == ("height", 3)
    with pytest.raises(
        InputError, match=r"^bad options for disturbance 'none': unknown option 'scale'; valid options: \[\]$"
    ):
        make_disturbance("none", 4, scale=1.0)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "7"])
def test_noise_seed_is_an_integer_from_zero(seed) -> None:
    with pytest.raises(InputError, match=rf"^disturbance seed must be an integer >= 0, got {seed!r}$") as info:
        make_disturbance("noise", 2, seed=seed)
    assert info.value.key == "seed"


@pytest.mark.parametrize(
    ("kind", "option"), [("multisine", "scale"), ("step", "amplitude"), ("pulse", "amplitude"), ("noise", "rms")]
)
def test_sizes_take_a_number_or_one_per_joint(kind: str, option: str) -> None:
    t = np.linspace(0, 2, 201)
    sizes = [1.0, 0.0, 2.0, 0.5]
    per_joint = make_disturbance(kind, 4, **{option: sizes}).sample(t)
    unit = make_disturbance(kind, 4, **{option: 1.0}).sample(t)
    assert per_joint == pytest.approx(unit * np.array(sizes), abs=1e-12)
    with pytest.raises(InputError) as info:
        make_disturbance(kind, 4, **{option: [1.0, 2.0]})
    assert str(info.value) == (
        f"disturbance {option} takes a number or 4 numbers{'' if kind == 'multisine' else ' [N m]'} "
        "(one per joint velocity), got 2 numbers: [1.0, 2.0]"
    )
    with pytest.raises(InputError, match=rf"^disturbance {option}\[1\] must be a number, got 'x'$"):
        make_disturbance(kind, 4, **{option: [1.0, "x", 1.0, 1.0]})


def test_noise_bandwidth_per_joint() -> None:
    n = BandLimitedNoise(2, rms=[2.0, 0.5], bandwidth=[1.0, 6.0], seed=3)
    W = n.sample(np.linspace(0, 200, 40001))
    assert np.sqrt(np.mean(W**2, axis=0)) == pytest.approx([2.0, 0.5], rel=0.25)
    freqs = np.fft.rfftfreq(W.shape[0], d=200 / 40000)
    for i, cut in enumerate((1.0, 6.0)):
        spectrum = np.abs(np.fft.rfft(W[:, i]))
        assert spectrum[freqs > cut + 0.5].max() < 0.05 * spectrum.max()
    assert spectrum[(freqs > 1.5) & (freqs <= 6.0)].max() > 0.2 * spectrum.max()  # joint 2 reaches past joint 1's cut
    assert n.describe() == {"kind": "noise", "rms": [2.0, 0.5], "bandwidth": [1.0, 6.0], "seed": 3}


def test_sizes_relative_to_the_effort_limits() -> None:
    robot = RobotModel.from_urdf(urdf_path())  # every joint: 2000 N m
    t = np.linspace(0, 2, 101)
    rel = make_disturbance("multisine", robot, scale=[1e-3, 2e-3, 0.0, 1e-3], relative_to="effort_limit")
    assert rel.sample(t) == pytest.approx(MultiSine(4, [2.0, 4.0, 0.0, 2.0]).sample(t), abs=1e-12)
    step = make_disturbance("step", robot, amplitude=0.01, relative_to="effort_limit")
    assert step(1.0) == pytest.approx(np.full(4, 20.0))
    same = make_disturbance("step", robot, amplitude=0.01, relative_to="none")
    assert same(1.0) == pytest.approx(np.full(4, 0.01))
    with pytest.raises(InputError, match=r"^disturbance scale must be >= 0, got -0\.1$"):
        make_disturbance("multisine", robot, scale=-0.1, relative_to="effort_limit")
    with pytest.raises(InputError, match=r"relative_to must be one of \['none', 'effort_limit'\], got 'torque'$"):
        make_disturbance("step", robot, relative_to="torque")
    with pytest.raises(InputError, match="pass the RobotModel, not nv"):
        make_disturbance("step", 4, relative_to="effort_limit")


def test_relative_size_needs_effort_limits() -> None:
    urdf = """<robot name="free"><link name="base"/>
    <joint name="spin" type="continuous"><parent link="base"/><child link="l1"/><axis xyz="0 0 1"/></joint>
    <link name="l1"><inertial><mass value="1"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>
    <joint name="bend" type="revolute"><parent link="l1"/><child link="l2"/><origin xyz="1 0 0"/><axis xyz="0 0 1"/>
      <limit lower="-3" upper="3" effort="10" velocity="5"/></joint>
    <link name="l2"><inertial><mass value="1"/>
      <inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link></robot>"""
    robot = RobotModel.from_urdf(urdf)
    with pytest.raises(InputError) as info:
        make_disturbance("noise", robot, rms=0.1, relative_to="effort_limit")
    assert str(info.value) == (
        "disturbance relative_to = 'effort_limit': the URDF gives no effort limit (> 0) for joints ['spin']"
    )
    assert make_disturbance("noise", robot, rms=0.1).nv == 2  # absolute sizes need no limits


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


def test_noise_components_are_bounded_and_sampled_in_blocks(monkeypatch: pytest.MonkeyPatch) -> None:
    from dsc_framework.physics import disturbance as dist

    with pytest.raises(InputError, match=r"n_components must be an integer >= 1 and <= 4096, got 1000000000: each"):
        BandLimitedNoise(4, n_components=1_000_000_000)
    noise = BandLimitedNoise(3, n_components=50, seed=2)
    t = np.linspace(0.0, 2.0, 3001)
    whole = noise.sample(t)
    monkeypatch.setattr(dist, "_SAMPLE_CHUNK", 500)  # blocks of 10 times: the same numbers
    np.testing.assert_array_equal(noise.sample(t), whole)
    np.testing.assert_allclose(whole[1234], noise(t[1234]), rtol=1e-12)
