"""Task-space paths: exact derivatives, continuity, geometry, orientation
references, the TOML key locator, and errors that carry their key path."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework.config.tomlpos import locate
from dsc_framework.errors import SettingError
from dsc_framework.references.paths import PROFILES, exp_profile, parse_orientation, parse_path, profile

H = 1e-6


def _fd(f, t):  # central differences of f(t) -> (p, pd, pdd)
    p1, pd1, _ = f(t + H)
    p0, pd0, _ = f(t - H)
    return (p1 - p0) / (2 * H), (pd1 - pd0) / (2 * H)


@pytest.mark.parametrize("kind", PROFILES)
def test_profiles_run_from_0_to_1_with_exact_derivatives(kind: str) -> None:
    tau = np.linspace(0.01, 1.49, 60)
    s, sd, sdd = profile(kind, tau, None if kind == "exp" else 1.5, 10.0)
    d1, d2 = _fd(lambda x: profile(kind, x, None if kind == "exp" else 1.5, 10.0), tau)
    assert sd == pytest.approx(d1, abs=1e-6)
    assert sdd == pytest.approx(d2, abs=1e-4)
    assert profile(kind, np.array([0.0]), None if kind == "exp" else 1.5)[0][0] == 0.0
    end = profile(kind, np.array([50.0]), None if kind == "exp" else 1.5)
    assert end[0][0] == pytest.approx(1.0) and end[1][0] == pytest.approx(0.0)


SEGMENTS = [
    {"kind": "line", "end": [0.3, 0.1, -0.2], "duration": 1.0},
    {
        "kind": "circle",
        "t0": 1.2,
        "center": [0.1, 0.1, -0.2],
        "axis": [0, 0, 1],
        "angle": 4.0,
        "duration": 1.0,
        "profile": "min-jerk",
    },
    {"kind": "spline", "t0": 2.4, "times": [0.5, 1.0], "points": [[0.0, 0.4, 0.0], [0.2, 0.2, 0.1]]},
    {"kind": "line", "t0": 3.6, "end": [0.0, 0.0, 0.0], "profile": "exp", "rate": 8.0},
    {"kind": "point", "t0": 4.5},
]


def test_a_piecewise_path_is_continuous_with_exact_derivatives() -> None:
    path = parse_path(SEGMENTS, ("segments",), np.zeros(3))
    start = np.array([0.1, -0.2, 0.05])
    assert path.jumps(start) == []
    t = np.linspace(0.0, 5.0, 5001)
    p, pd, pdd = path.sample(t, start)
    assert p[0] == pytest.approx(start)
    assert np.max(np.linalg.norm(np.diff(p, axis=0), axis=1)) < 2e-3  # no jumps
    inner = np.linspace(0.02, 4.98, 400)
    inner = inner[np.min(np.abs(inner[:, None] - [1.0, 1.2, 2.2, 2.4, 3.4, 3.6, 4.5]), axis=1) > 1e-3]
    d1, d2 = _fd(lambda x: path.sample(x, start), inner)
    pi, pdi, pddi = path.sample(inner, start)
    assert pdi == pytest.approx(d1, abs=1e-5)
    assert pddi == pytest.approx(d2, abs=1e-3)


def test_circle_geometry() -> None:
    path = parse_path(
        [{"kind": "circle", "center": [1.0, 0.0, 0.5], "axis": [1, 0, 0], "angle": math.pi, "duration": 2.0}],
        ("s",),
        np.zeros(3),
    )
    start = np.array([1.0, 0.3, 0.5])
    t = np.linspace(0, 2.0, 201)
    p, pd, _ = path.sample(t, start)
    assert np.linalg.norm(p - [1.0, 0.0, 0.5], axis=1) == pytest.approx(np.full(201, 0.3))
    assert p[:, 0] == pytest.approx(np.ones(201))
    assert p[-1] == pytest.approx([1.0, -0.3, 0.5], abs=1e-9)  # half a turn about +x: y -> z -> -y
    assert p[50, 2] > 0.5
    assert np.linalg.norm(pd[10]) == pytest.approx(0.3 * math.pi / 2.0)  # linear profile: constant speed


def test_origin_offsets_shift_every_coordinate() -> None:
    off = np.array([1.0, 2.0, 3.0])
    a = parse_path(SEGMENTS[:3], ("s",), np.zeros(3))
    b = parse_path(SEGMENTS[:3], ("s",), off)
    t = np.linspace(0, 3.5, 50)
    start = np.array([0.1, -0.2, 0.05])
    assert b.sample(t, start + off)[0] == pytest.approx(a.sample(t, start)[0] + off)


def test_rotating_orientation_has_its_angular_velocity() -> None:
    o = parse_orientation({"axis": [0, 1, 1], "rate": 0.8, "t0": 0.5}, ("o",))
    R0 = pin.rpy.rpyToMatrix(0.1, 0.2, 0.3)
    t = np.array([0.2, 1.0, 1.7])
    R, w, wd = o.sample(t, R0)
    assert R[0] == pytest.approx(R0)
    for k in (1, 2):
        Rp, _, _ = o.sample(t[k : k + 1] + H, R0)
        wfd = pin.log3(Rp[0] @ R[k].T) / H
        assert w[k] == pytest.approx(wfd, abs=1e-6)
        assert w[k] == pytest.approx(0.8 * np.array([0, 1, 1]) / math.sqrt(2))
    assert parse_orientation("hold", ()).sample(t, R0)[0][2] == pytest.approx(R0)
    assert parse_orientation([0.0, 0.0, math.pi / 2], ()).sample(t, R0)[0][0] == pytest.approx(
        pin.rpy.rpyToMatrix(0, 0, math.pi / 2)
    )


@pytest.mark.parametrize(
    "segments, keypath, match",
    [
        ([{"kind": "helix"}], ("s", 0, "kind"), "unknown segment kind 'helix'; valid kinds"),
        ([{"kind": "line", "end": [0, 1]}], ("s", 0, "end"), r"must be 3 finite numbers \[m\], got \[0, 1\]"),
        ([{"kind": "line", "end": [0, 0, 1], "duration": -1}], ("s", 0, "duration"), "must be > 0"),
        ([{"kind": "line", "end": [0, 0, 1], "profile": "exp", "duration": 1}], ("s", 0, "duration"), "no duration"),
        ([{"kind": "line", "end": [0, 0, 1], "speed": 2}], ("s", 0, "speed"), "unknown key 'speed'"),
        ([{"kind": "circle", "angle": 1, "duration": 1}], ("s", 0, "center"), "is required"),
        ([{"kind": "spline", "points": [[0, 0, 0]], "times": [0, 1]}], ("s", 0, "times"), "list of 1 times"),
        ([{"kind": "point"}, {"kind": "point", "t0": 0.0}], ("s", 1, "t0"), "must start in time order"),
    ],
)
def test_bad_segments_name_their_key(segments: list, keypath: tuple, match: str) -> None:
    with pytest.raises(SettingError, match=match) as info:
        parse_path(segments, ("s",), np.zeros(3))
    assert info.value.keypath == keypath


TOML = """# comment
[robot]
urdf = "x"          # a comment [with brackets]
[[robot.arms]]
prefix = "a_"
[[robot.arms]]
prefix = "b_"
xyz = [0, 1, 2]
[reference.frames.tcp]
segments = [
  { kind = "line", end = [0, 0, 1], duration = 2.0 },
  { kind = "circle", center = [0.5, 0, 0.3], note = "a, {b}",
    angle = 6.28 },
]
[[reference.load.segments]]
kind = "line"
[[reference.load.segments]]
center = [1, 2]
"""


@pytest.mark.parametrize(
    "keypath, line",
    [
        (("robot", "urdf"), 3),
        (("robot", "arms", 1, "xyz"), 8),
        (("robot", "arms", 0), 4),
        (("reference", "frames", "tcp", "segments", 0, "duration"), 11),
        (("reference", "frames", "tcp", "segments", 1, "center"), 12),
        (("reference", "frames", "tcp", "segments", 1, "angle"), 13),
        (("reference", "load", "segments", 1, "center"), 18),
        (("reference", "load", "segments", 0, "missing"), 15),
        (("nowhere",), None),
    ],
)
def test_toml_locator(keypath: tuple, line: int | None) -> None:
    assert locate(TOML, keypath) == line


def test_exp_profile_is_the_papers_decay_rising() -> None:
    tau = np.linspace(0.0, 1.5, 31)
    s, sd, sdd = profile("exp", tau, rate=7.0)
    e, ed, edd = exp_profile(tau, 7.0)
    assert np.array_equal(s, 1.0 - e) and np.array_equal(sd, -ed) and np.array_equal(sdd, -edd)
    assert e == pytest.approx(np.exp(-7.0 * tau**2))
