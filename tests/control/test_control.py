"""Controllers: the registry, gain validation, and each law against its
equation computed independently from M, C, J (not through RNEA)."""

import math

import numpy as np
import pytest

from dsc_framework import InputError, NameNotFound, RobotModel, urdf_path
from dsc_framework.control import CONTROLLERS, ComputedTorque, DynamicSurface, SlidingMode, make_controller

DT = 1e-3


@pytest.fixture(scope="module")
def robot() -> RobotModel:
    return RobotModel.from_urdf(urdf_path())


def state(rng: np.random.Generator) -> tuple[np.ndarray, ...]:
    q = np.array([0.3, 2.0, 2.5, -2.0]) + rng.normal(size=4) * 0.2
    return q, rng.normal(size=4), q + rng.normal(size=4) * 0.01, rng.normal(size=4), rng.normal(size=4)


def wrench_and_jt(robot: RobotModel, q: np.ndarray, rng: np.random.Generator) -> tuple[dict, np.ndarray]:
    w = {"arm1_tip": rng.normal(size=3) * 10, "arm2_tip": rng.normal(size=3) * 10}
    jt = sum(robot.frame_jacobian(q, f)[:3].T @ w[f] for f in w)
    return w, jt


def test_registry_lists_valid_names(robot: RobotModel) -> None:
    assert {"dsc", "smc", "ctc", "adaptive", "rbf_dsc"} <= set(CONTROLLERS)
    with pytest.raises(NameNotFound, match=r"unknown controller 'pid'; valid controllers: 'dsc', 'smc', 'ctc'"):
        make_controller("pid", robot, DT)
    with pytest.raises(LookupError):  # also a builtin LookupError
        make_controller("pid", robot, DT)


@pytest.mark.parametrize(
    "name, gains, match",
    [
        ("dsc", {"c1": -50}, "gain c1 must be finite and > 0"),
        ("dsc", {"c2": [50, 50, 50]}, "gain c2 must be a number or 4 numbers"),
        ("dsc", {"tau_f": 0.0}, "gain tau_f must be finite and > 0"),
        ("dsc", {"tau_f": -0.005}, "gain tau_f must be finite and > 0"),
        ("dsc", {"tau_f": [0.005, 0.005]}, "gain tau_f must be a number or 4 numbers"),
        ("dsc", {"tau_f": 4e-4}, "forward-Euler filter is unstable"),
        ("dsc", {"discretization": "rk4"}, "unknown discretization 'rk4'"),
        ("smc", {"k": float("nan")}, "gain k must be finite and > 0"),
        ("smc", {"phi": 0}, "gain phi must be finite and > 0"),
        ("smc", {"phi": [1, 2, 3]}, "gain phi must be a number or 4 numbers"),
        ("ctc", {"kp": 0}, "gain kp must be finite and > 0"),
        ("ctc", {"gain": 3}, r"unknown gain\(s\) \['gain'\] for controller 'ctc'; valid gains: \['kp', 'kd'\]"),
    ],
)
def test_bad_gains_are_refused(robot: RobotModel, name: str, gains: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        make_controller(name, robot, DT, **gains)


def test_bad_period(robot: RobotModel) -> None:
    with pytest.raises(InputError, match="control period dt must be"):
        DynamicSurface(robot, 0.0)


def test_dsc_torque_is_eq_23(robot: RobotModel) -> None:
    rng = np.random.default_rng(0)
    ctrl = DynamicSurface(robot, DT, c1=50, c2=[40, 45, 50, 55], tau_f=0.005)
    x2d = None
    for _ in range(5):  # several ticks: the filter state carries over
        q, v, q_ref, v_ref, a_ref = state(rng)
        w, jt = wrench_and_jt(robot, q, rng)
        u = ctrl.torque(q, v, q_ref, v_ref, a_ref, w)
        ctrl.advance(q, v, q_ref, v_ref, a_ref)  # the loop's order: torque, advance, lyapunov
        S1 = q - q_ref  # eq. 18
        x_bar2 = v_ref - 50 * S1  # eq. 13 (erratum E6 of docs/paper.md)
        if x2d is None:
            x2d = x_bar2  # x2d(0) = x_bar2(0)
        x2d_dot = (x_bar2 - x2d) / 0.005
        S2 = v - x2d  # eq. 20
        M = robot.mass_matrix(q)
        # eq. 17 (erratum E4 of docs/paper.md: +J^T F)
        K = jt - robot.coriolis_matrix(q, v) @ v - robot.gravity_torque(q) - 110 * v
        expected = -K - M @ (S1 + np.array([40, 45, 50, 55]) * S2 - x2d_dot)  # eq. 23
        assert u == pytest.approx(expected, rel=1e-10, abs=1e-9)
        assert ctrl.lyapunov() == pytest.approx(0.5 * (S1 @ S1 + S2 @ S2))  # eq. 21
        x2d = x2d + DT * x2d_dot  # forward Euler (docs/paper.md, C13)


def test_dsc_exact_filter_discretisation(robot: RobotModel) -> None:
    ctrl = DynamicSurface(robot, DT, tau_f=0.005, discretization="exact")
    q = np.array([0.3, 2.0, 2.5, -2.0])
    ctrl.advance(q, np.zeros(4), q, np.zeros(4), np.zeros(4))
    # A step of x_bar2 (v_ref jumps to 1): x2d follows 1 - exp(-k dt / tau_f).
    for k in range(1, 6):
        ctrl.advance(q, np.zeros(4), q, np.ones(4), np.zeros(4))
        assert ctrl.x2d == pytest.approx(np.full(4, 1 - math.exp(-k * DT / 0.005)))


def test_smc_is_the_stated_law(robot: RobotModel) -> None:
    rng = np.random.default_rng(1)
    ctrl = SlidingMode(robot, DT)
    q, v, q_ref, v_ref, a_ref = state(rng)
    w, jt = wrench_and_jt(robot, q, rng)
    e, ed = q - q_ref, v - v_ref
    s = ed + 10 * e
    a = a_ref - 10 * ed - 20 * np.sign(s)  # phi = 1e-10: a sign function
    M = robot.mass_matrix(q)
    expected = M @ a + robot.coriolis_matrix(q, v) @ v + 110 * v - jt
    assert ctrl.torque(q, v, q_ref, v_ref, a_ref, w) == pytest.approx(expected, rel=1e-10, abs=1e-9)
    # Inside a wide boundary layer the switching term is linear in s.
    wide = SlidingMode(robot, DT, phi=1e3)
    assert wide.outer_law(q, v, q_ref, v_ref, a_ref) == pytest.approx(a_ref - 10 * ed - 20 * s / 1e3)


def test_ctc_is_pd_plus_feedforward(robot: RobotModel) -> None:
    rng = np.random.default_rng(2)
    ctrl = ComputedTorque(robot, DT, kp=100, kd=20)
    q, v, q_ref, v_ref, a_ref = state(rng)
    a = ctrl.outer_law(q, v, q_ref, v_ref, a_ref)
    assert a == pytest.approx(a_ref - 20 * (v - v_ref) - 100 * (q - q_ref))
    assert math.isnan(ctrl.lyapunov()) and ctrl.signals() == {}


def test_describe_reports_the_constructor_arguments(robot: RobotModel) -> None:
    d = make_controller("dsc", robot, DT, c1=30, c2=np.array([1.0, 2, 3, 4])).describe()
    assert d == {
        "name": "dsc",
        "dt": DT,
        "c1": 30,
        "c2": [1.0, 2.0, 3.0, 4.0],
        "tau_f": 0.005,
        "discretization": "euler",
    }
    # A user class that stores no attribute named after its gains is described too.

    class Scaled(ComputedTorque):
        def __init__(self, model, dt, scale=2.0):
            super().__init__(model, dt, kp=100 * scale, kd=20 * scale)

    assert Scaled(robot, DT, scale=3.0).describe() == {"name": "Scaled", "dt": DT, "scale": 3.0}


def test_defaults_are_the_signature(robot: RobotModel) -> None:
    assert DynamicSurface.defaults == {"c1": 50.0, "c2": 50.0, "tau_f": 0.005, "discretization": "euler"}
    assert SlidingMode.defaults == {"lam": 10.0, "k": 20.0, "phi": 1e-10}
    assert ComputedTorque.defaults == {"kp": 2500.0, "kd": 100.0}


def test_outer_law_does_not_move_the_state(robot: RobotModel) -> None:
    rng = np.random.default_rng(3)
    ctrl = DynamicSurface(robot, DT)
    x = state(rng)
    ctrl.advance(*x)  # a filter state away from its initial value
    x = state(rng)
    before = ctrl.x2d.copy()
    first, second = ctrl.outer_law(*x), ctrl.outer_law(*x)
    assert np.array_equal(first, second) and np.array_equal(ctrl.x2d, before)
    assert np.array_equal(ctrl.torque(*x), ctrl.torque(*x)) and np.array_equal(ctrl.x2d, before)
    ctrl.advance(*x)
    assert not np.array_equal(ctrl.x2d, before)
    # reset() forgets it: the first tick's x2d is x_bar2 again.
    ctrl.reset()
    S1 = x[0] - x[2]
    ctrl.advance(*x)
    x_bar2 = x[3] - 50 * S1
    assert ctrl.x2d == pytest.approx(x_bar2 + DT * (x_bar2 - x_bar2) / 0.005)


def test_capability_is_declared_or_inferred(robot: RobotModel) -> None:
    assert DynamicSurface.compiled_inverse_dynamics and SlidingMode.compiled_inverse_dynamics
    assert ComputedTorque.compiled_inverse_dynamics

    class OuterOnly(ComputedTorque):
        def outer_law(self, q, v, q_ref, v_ref, a_ref):
            return np.zeros(self.model.nv)

    class OwnTorque(ComputedTorque):
        def torque_unchecked(self, q, v, q_ref, v_ref, a_ref, items=()):
            return np.zeros(self.model.nv)

    assert OuterOnly.compiled_inverse_dynamics and not OwnTorque.compiled_inverse_dynamics
    assert OuterOnly.name == "OuterOnly"  # a subclass gets its class name unless it sets one


def test_per_joint_phi(robot: RobotModel) -> None:
    rng = np.random.default_rng(4)
    q, v, q_ref, v_ref, a_ref = state(rng)
    phi = np.array([1e3, 2e3, 3e3, 4e3])
    s = (v - v_ref) + 10 * (q - q_ref)
    a = SlidingMode(robot, DT, phi=phi).outer_law(q, v, q_ref, v_ref, a_ref)
    assert a == pytest.approx(a_ref - 10 * (v - v_ref) - 20 * s / phi)
