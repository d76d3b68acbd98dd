"""The adaptive controllers: the regressors against Pinocchio's dynamics, the
Slotine-Li law in closed loop (exact model, heavier load, wrong link masses,
nq != nv), the RBF network DSC against the plain DSC, and both against their
own gamma = 0 under the study's mismatch (docs/adaptive_study.md)."""

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework import InputError, RobotModel, urdf_path
from dsc_framework.config import PlantSection, Scenario, prepare, run
from dsc_framework.control import make_controller
from dsc_framework.control.adaptive import SlotineLi, inertial_parameters
from dsc_framework.control.rbf_dsc import NeuralDynamicSurface
from dsc_framework.model.robots import ExampleRobotDataMissing, resolve_robot
from dsc_framework.physics.disturbance import make_disturbance
from dsc_framework.physics.perturb import perturb_load
from dsc_framework.results.metrics import rms_joint_error
from dsc_framework.simulation import Plant, RunReference, simulate, tick_times
from dsc_framework.sweep import load_sweep, simulate_run

DT = 1e-3


def _robot(name: str, request: pytest.FixtureRequest) -> RobotModel:
    if name == "paper":
        return RobotModel.from_urdf(urdf_path())
    if name == "spatial_arm":  # conftest: a continuous first joint, nq = 4, nv = 3
        return request.getfixturevalue("spatial_arm")
    try:
        return RobotModel.from_urdf(resolve_robot(f"example-robot-data:{name}").text())
    except ExampleRobotDataMissing:
        pytest.skip("example-robot-data is not installed")


ROBOTS = ["paper", "panda", "spatial_arm", "double_pendulum_continuous"]


@pytest.mark.parametrize("name", ROBOTS)
def test_regressor_times_true_parameters_is_the_dynamics(name: str, request: pytest.FixtureRequest) -> None:
    robot = _robot(name, request)
    pm, data = robot.model, robot.model.createData()
    theta = inertial_parameters(robot)
    assert theta.shape == (10 * (pm.njoints - 1),)
    ctrl = SlotineLi(robot, DT)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = robot.random_configuration(rng)
        v, v_r, a = rng.normal(size=(3, robot.nv))
        # The joint torque regressor: Y_rnea(q, v, a) theta = RNEA(q, v, a).
        Y = pin.computeJointTorqueRegressor(pm, data, q, v, a)
        assert Y @ theta == pytest.approx(pin.rnea(pm, data, q, v, a), rel=1e-10, abs=1e-10)
        # The polarized Slotine-Li regressor: M a_r + C(q, v) v_r + g with Pinocchio's C.
        M = pin.crba(pm, data, q).copy()
        M = np.triu(M) + np.triu(M, 1).T
        C = pin.computeCoriolisMatrix(pm, data, q, v).copy()
        g = pin.computeGeneralizedGravity(pm, data, q).copy()
        expected = M @ a + C @ v_r + g
        assert ctrl.regressor(q, v, v_r, a) @ theta == pytest.approx(expected, rel=1e-10, abs=1e-10)
        # The Coriolis part is not negligible here (the check above is not only M a + g).
        assert not np.allclose(ctrl.regressor(q, v, v_r, a) @ theta, M @ a + g)


def _paper(**changes):
    scn = Scenario().with_options(**changes)
    return scn, prepare(scn)


def _run(p, scn, ctrl, plant_grasp=None, engine=None):
    plant = Plant(p.model, plant_grasp or p.grasp, make_disturbance(scn.disturbance.kind, p.model.nv))
    return simulate(
        plant,
        ctrl,
        p.reference,
        p.q0,
        p.v0,
        tool_frames=list(scn.robot.tool_frames),
        expected_grasp=p.grasp,
        engine=engine,
    )


def _rms(r, window=None):
    e = r.q - r.q_ref
    if window is not None:
        e = e[r.t > r.t[-1] - window]
    return float(np.sqrt(np.mean(e**2)))


@pytest.fixture(scope="module")
def quiet_paper():
    return _paper(disturbance={"kind": "none", "options": {}})


def test_exact_adaptive_tracks_as_well_as_computed_torque(quiet_paper) -> None:
    scn, p = quiet_paper
    adaptive = _run(p, scn, make_controller("adaptive", p.model, DT))
    ctc = _run(p, scn, make_controller("ctc", p.model, DT))
    # Measured: adaptive 8.9e-5 rad, ctc 1.1e-4 rad (the load's actual vs expected force remains).
    assert _rms(adaptive) <= 1.2 * _rms(ctc)
    assert np.all(np.isfinite(adaptive.tau)) and adaptive.meta["controller"] == "adaptive"


def test_load_mass_is_learned(quiet_paper) -> None:
    scn, p = quiet_paper
    heavy = perturb_load(p.grasp, mass_factor=1.5)  # the plant's load: 1.5 kg; the controller expects 1 kg
    fixed, learning = SlotineLi(p.model, DT, gamma=0.0), SlotineLi(p.model, DT, gamma=5.0)
    r_fixed, r_learning = _run(p, scn, fixed, heavy), _run(p, scn, learning, heavy)
    assert fixed.load_scale == 1.0 and np.array_equal(fixed.theta_hat, fixed.theta0)
    assert learning.load_scale == pytest.approx(1.5, abs=1e-6)
    # After the motion the fixed model keeps an error (the squeeze of a 1.5 kg
    # load pushes the arms); the learned load mass removes it.
    assert _rms(r_fixed, 0.5) > 1e-3
    assert _rms(r_learning, 0.5) < 1e-8
    assert learning.signals()["load_scale"].shape == () and learning.signals()["theta_hat"].shape == (40,)


def _sine_reference(robot: RobotModel, duration: float) -> RunReference:
    """Every joint on 0.5 sin(2 t) about the neutral configuration (tangent
    coordinates: exact for 1-DOF joints, continuous ones included)."""
    t = tick_times(duration, 1.0 / DT)
    n, nv = t.size, robot.nv
    ang = 0.5 * np.sin(2 * t)[:, None] * np.ones(nv)
    q = np.array([robot.integrate(robot.neutral(), x) for x in ang])
    v = np.cos(2 * t)[:, None] * np.ones(nv)
    a = -2 * np.sin(2 * t)[:, None] * np.ones(nv)
    nan3 = np.full((n, 3), np.nan)
    return RunReference(t, q, v, a, np.full((n, 0, 3), np.nan), nan3, np.zeros((n, 3)), np.zeros(n, dtype=bool))


def _heavier(robot: RobotModel, factor: float) -> RobotModel:
    plant = robot.copy()
    pm = plant.model
    for i in range(1, pm.njoints):
        I0 = pm.inertias[i]
        pm.inertias[i] = pin.Inertia(I0.mass * factor, I0.lever, I0.inertia * factor)
    plant.data = pm.createData()
    return plant


@pytest.mark.parametrize("engine", ["python", "auto"])
def test_wrong_link_masses_on_a_continuous_joint_robot(spatial_arm: RobotModel, engine: str) -> None:
    robot = spatial_arm
    assert robot.nq != robot.nv
    ref = _sine_reference(robot, 3.0)
    plant = Plant(_heavier(robot, 1.5))
    errors = {}
    for gamma in (0.0, 5.0):
        ctrl = SlotineLi(robot, DT, lam=10.0, kd=1.0, gamma=gamma)  # kd for its light links
        r = simulate(plant, ctrl, ref, ref.q[0], ref.v[0], tool_frames=[], engine=engine)
        assert r.q_error is not None  # tangent-space errors for nq != nv
        errors[gamma] = float(np.sqrt(np.mean(r.q_error[r.t > 2.0] ** 2)))
    # Measured: 0.14 rad with the nominal masses, 1.5e-4 rad learning them.
    assert errors[5.0] < 0.1 * errors[0.0]


def test_adaptive_gains_are_checked(paper_robot: RobotModel) -> None:
    with pytest.raises(InputError, match="gamma must be a number >= 0, got -1"):
        SlotineLi(paper_robot, DT, gamma=-1)
    with pytest.raises(InputError, match="gain kd must be a number or 4 numbers"):
        SlotineLi(paper_robot, DT, kd=[1, 2])
    assert SlotineLi(paper_robot, DT, lam=[1, 2, 3, 4]).lam.tolist() == [1, 2, 3, 4]


def test_adaptive_torque_does_not_move_the_estimates(paper_robot: RobotModel) -> None:
    ctrl = SlotineLi(paper_robot, DT)
    rng = np.random.default_rng(5)
    q = np.array([0.3, 2.0, 2.5, -2.0])
    x = (q, rng.normal(size=4), q + 0.01, rng.normal(size=4), rng.normal(size=4))
    first, second = ctrl.torque(*x), ctrl.torque(*x)
    assert np.array_equal(first, second) and np.array_equal(ctrl.theta_hat, ctrl.theta0)
    shapes = {k: s.shape for k, s in ctrl.signals().items()}
    ctrl.advance(*x)
    assert {k: s.shape for k, s in ctrl.signals().items()} == shapes == {"theta_hat": (40,), "load_scale": ()}
    assert not np.array_equal(ctrl.theta_hat, ctrl.theta0)
    ctrl.reset()
    assert np.array_equal(ctrl.theta_hat, ctrl.theta0)


@pytest.mark.parametrize("engine", ["python", "auto"])
def test_rbf_dsc_with_gamma_zero_is_dsc(engine: str) -> None:
    scn, p = _paper(simulation={"duration": 1.0})
    dsc = _run(p, scn, make_controller("dsc", p.model, DT), engine=engine)
    rbf = _run(p, scn, make_controller("rbf_dsc", p.model, DT, gamma=0.0), engine=engine)
    assert np.allclose(rbf.tau, dsc.tau, rtol=1e-12, atol=1e-12)
    assert np.allclose(rbf.q, dsc.q, rtol=1e-12, atol=1e-12)
    assert np.allclose(rbf.lyapunov, dsc.lyapunov, rtol=1e-12, atol=1e-12)
    learning = make_controller("rbf_dsc", p.model, DT)
    r = _run(p, scn, learning, engine=engine)
    assert np.abs(learning.signals()["weights"]).max() > 0 and not np.allclose(r.tau, dsc.tau)


def test_rbf_dsc_outer_law_does_not_move_the_state(paper_robot: RobotModel) -> None:
    ctrl = NeuralDynamicSurface(paper_robot, DT, c1=30)
    assert ctrl.c1.tolist() == [30.0] * 4  # the surface gains reach DynamicSurface
    rng = np.random.default_rng(6)
    q = np.array([0.3, 2.0, 2.5, -2.0])
    for _ in range(3):
        x = (q + rng.normal(size=4) * 0.01, rng.normal(size=4), q, rng.normal(size=4), rng.normal(size=4))
        w, x2d = ctrl.weights.copy(), None if ctrl.x2d is None else ctrl.x2d.copy()
        a1, a2 = ctrl.outer_law(*x), ctrl.outer_law(*x)
        assert np.array_equal(a1, a2) and np.array_equal(ctrl.weights, w)
        assert (x2d is None and ctrl.x2d is None) or np.array_equal(ctrl.x2d, x2d)
        ctrl.advance(*x)
    assert ctrl.weights.shape == (9, 4) and np.abs(ctrl.weights).max() > 0
    d = ctrl.describe()
    assert d["c1"] == 30 and d["c2"] == 50.0 and d["gamma"] == 500.0 and d["nodes"] == 9


@pytest.mark.parametrize(
    "gains, match",
    [
        ({"gamma": -1.0}, "gain gamma must be finite and >= 0"),
        ({"sigma": -0.1}, "gain sigma must be finite and >= 0"),
        ({"nodes": 0}, "nodes must be an integer >= 1"),
        ({"width": 0.0}, "RBF width must be a number > 0"),
        ({"span": -1.0}, "centre span must be a number >= 0"),
        ({"c1": 0}, "gain c1 must be finite and > 0"),
    ],
)
def test_rbf_dsc_settings_are_checked(paper_robot: RobotModel, gains: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        make_controller("rbf_dsc", paper_robot, DT, **gains)


#: The study's mismatch (examples/adaptive_mismatch.toml): links 1.3 times heavier, the load 1.5 times.
MISMATCH = PlantSection(link_mass_factor=1.3, load_mass_factor=1.5)


@pytest.mark.parametrize(
    "name, gains",
    [
        ("adaptive", {}),  # measured ratio 0.042
        # measured ratio 0.47 with the default sigma-modification 0.01; 0.88 with 0.1, which
        # leaks what the network learns (docs/adaptive_study.md)
        ("rbf_dsc", {}),
    ],
)
def test_adaptation_reduces_the_error_under_mismatch(quiet_paper, name: str, gains: dict) -> None:
    _, p = quiet_paper
    rms = {}
    for gamma in (0.0, None):
        settings = gains if gamma is None else {**gains, "gamma": gamma}
        result = run(p, make_controller(name, p.model, DT, **settings), plant=MISMATCH)
        rms[gamma] = float(rms_joint_error(result, after=1.0).max())
    assert rms[0.0] > 1e-3  # the mismatch matters: measured 4.6 mrad (adaptive), 2.3 mrad (rbf_dsc)
    assert rms[None] <= 0.8 * rms[0.0], rms


def test_the_study_sweep_file() -> None:
    sweep = load_sweep(Path(__file__).resolve().parents[2] / "examples" / "adaptive_mismatch.toml")
    assert len(sweep.runs) == 12
    assert sorted({(r.controller, r.gains.get("sigma")) for r in sweep.runs}) == [
        ("adaptive", None), ("ctc", None), ("dsc", None), ("rbf_dsc", 0.01), ("rbf_dsc", 0.1), ("smc", None),
    ]  # fmt: skip
    assert sorted(r.disturbance_scale for r in sweep.runs) == [0.0] * 6 + [1.0] * 6
    for r in sweep.runs:  # every link with a mass x1.3, the load x1.5, nothing else perturbed
        assert r.perturbation.link_mass_factor == {f"arm{a}_link{k}": 1.3 for a in (1, 2) for k in (1, 2)}
        assert not (r.perturbation.link_com_factor or r.perturbation.link_inertia_factor)
        assert (r.load_mass_factor, r.load_mu_factor) == (1.5, 1.0)
    # A run's whole result (simulate_run): Slotine-Li learns the plant's load, 1.5 times the nominal.
    spec = next(r for r in sweep.runs if r.controller == "adaptive" and r.disturbance_scale == 0.0)
    result, scn = simulate_run(sweep.base, spec)
    assert scn.disturbance.options == {"scale": 0.0} and result.meta["controller"] == "adaptive"
    assert result.signals["load_scale"].shape == result.t.shape
    assert result.signals["load_scale"][-1] == pytest.approx(1.5, abs=1e-4)  # measured: 1.5 to 4e-9
