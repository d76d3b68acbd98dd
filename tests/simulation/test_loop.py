"""The sampled-data loop and the plant: convergence, the paper's claims
measured, RK4's order, determinism, the grasp's timing and divergence."""

import dataclasses
import math

import numpy as np
import pytest

from dsc_framework import InputError, RobotModel, SimulationDiverged, urdf_path
from dsc_framework.config import DisturbanceSection, Scenario, SimulationSection, prepare, run
from dsc_framework.control import Controller
from dsc_framework.physics.disturbance import MultiSine
from dsc_framework.physics.grasp import FrictionGrasp
from dsc_framework.results import metrics as mt
from dsc_framework.simulation import Plant, RunReference, simulate, tick_times


@pytest.fixture(scope="module")
def paper():
    """The paper's scenario on the paper's own model of the load (eq. 3-7: the
    planned forces as external wrenches, "actual"): the claims below are the
    paper's. The default plant (the load a body) drops it: see the last test."""
    return prepare(Scenario(simulation=SimulationSection(plant_load="actual")))


@pytest.fixture(scope="module")
def paper_runs(paper):
    return {name: run(paper, name) for name in ("dsc", "smc", "ctc")}


def test_dsc_converges_and_V_decreases_undisturbed() -> None:
    prepared = prepare(Scenario(simulation=SimulationSection(duration=1.0), disturbance=DisturbanceSection("none", {})))
    start = dataclasses.replace(prepared, q0=prepared.q0 + np.array([0.05, -0.05, 0.05, -0.05]))
    r = run(start, "dsc")
    V = r.lyapunov
    # Eq. 21-22: V decreases while the initial error dominates the reference's motion.
    assert np.all(np.diff(V[:100]) < 0)
    assert V[100] < 1e-4 * V[0]
    e = np.abs(r.q - r.q_ref)
    assert e[0].max() == pytest.approx(0.05)
    assert e[100:].max() < 3e-3  # measured: 2.2e-3 rad (the filter's lag on the moving reference)
    assert e[-1].max() < 1e-5  # measured: 6e-6 rad once the reference rests


def test_paper_claims_measured(paper_runs) -> None:
    """Both track despite the disturbance; DSC's torque is smooth, SMC's chatters."""
    dsc, smc = paper_runs["dsc"], paper_runs["smc"]
    for r in (dsc, smc):
        assert mt.max_joint_error(r).max() < 1e-2  # measured: DSC 4.6e-3, SMC 1.0e-3 rad
        assert mt.max_tip_error(r) < 5e-3  # measured: DSC 3.4 mm, SMC 1.5 mm
    tv_dsc = mt.torque_total_variation(dsc).sum()
    tv_smc = mt.torque_total_variation(smc).sum()
    assert tv_smc > 100 * tv_dsc  # measured: 9.3e5 vs 3.7e3 N m
    # Friction use stays on the cone's edge with s = 1 (the paper), never beyond.
    assert mt.max_friction_use(dsc) == pytest.approx(1.0, abs=1e-9)
    assert mt.slip_ticks(dsc).size == 0


def test_disturbed_errors_stay_bounded(paper_runs) -> None:
    r = paper_runs["dsc"]
    e = np.abs(r.q - r.q_ref)
    # After the transient the error is set by the disturbance and the jump at 2 s.
    assert e[r.t >= 0.2].max() < 6e-3
    assert e[r.t >= 3.0].max() < 4e-3  # measured 2.9e-3 rad: the reference rests, W remains
    quiet = Scenario(simulation=SimulationSection(plant_load="actual"), disturbance=DisturbanceSection("none", {}))
    undisturbed = run(prepare(quiet), "dsc")
    e0 = np.abs(undisturbed.q - undisturbed.q_ref)
    assert e0[undisturbed.t >= 3.0].max() < 1e-2 * e[r.t >= 3.0].max()


def test_grasp_starts_at_the_first_tick_at_or_after_2s(paper_runs) -> None:
    r = paper_runs["dsc"]
    k2 = int(np.flatnonzero(r.t >= 2.0)[0])
    assert r.t[k2] == pytest.approx(2.0)
    assert np.all(r.contact_forces[:k2] == 0) and not r.grasp_active[:k2].any()
    assert r.grasp_active[k2:].all()
    # Squeeze of eq. 6-7: at least m g / (2 mu) = 14.0 N on each tip.
    assert np.all(np.abs(r.contact_forces[k2:, :, 0]) >= 9.81 / (2 * 0.35) - 1e-9)


def test_actual_load_acceleration_is_the_mean_of_the_tips(paper) -> None:
    """The 'actual' plant's forces are those of the tips' mean acceleration that they cause."""
    model = paper.model
    plant = Plant(model, paper.grasp, None, "actual")
    rng = np.random.default_rng(0)
    for _ in range(20):
        q = paper.reference.q[2500] + rng.normal(size=4) * 0.05
        v = rng.normal(size=4)
        tau = rng.normal(size=4) * 100
        a, forces = plant.acceleration(2.5, q, v, tau, True)
        tips = [model.frame_acceleration(q, v, a, f)[:3] for f in paper.grasp.frames]
        again = paper.grasp.forces(0.5 * (tips[0] + tips[1]))
        assert forces.on_tips == pytest.approx(again.on_tips, rel=1e-9, abs=1e-9)


def test_reference_plant_mode(paper) -> None:
    scn = paper.scenario.with_options(simulation={"plant_load": "reference", "duration": 2.5})
    r = run(prepare(scn), "dsc")
    assert r.meta["plant_load"] == "reference"
    k = int(np.flatnonzero(r.t >= 2.2)[0])
    expected = paper.grasp.forces(paper.reference.load_acc[k]).on_tips
    assert r.contact_forces[k] == pytest.approx(expected)


def test_runs_are_deterministic(paper) -> None:
    scn = paper.scenario.with_options(simulation={"duration": 0.3})
    p = prepare(scn)
    a, b = run(p, "smc"), run(p, "smc")
    for name in ("q", "v", "tau", "contact_forces", "lyapunov"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True)


class HeldTorque(Controller):
    """A test controller: a fixed torque (so only the integrator's error remains)."""

    name = "held"

    def __init__(self, model: RobotModel, dt: float, tau: np.ndarray) -> None:
        super().__init__(model, dt)
        self.tau = tau

    def outer_law(self, q, v, q_ref, v_ref, a_ref):  # pragma: no cover - torque is overridden
        raise AssertionError

    def torque_unchecked(self, q, v, q_ref, v_ref, a_ref, items=()):
        return self.tau


def _resting_reference(t: np.ndarray, nv: int) -> RunReference:
    """A joint reference at rest at q = 0, with no tool frames and no load."""
    n = t.size
    zero = np.zeros((n, nv))
    return RunReference(
        t,
        zero,
        zero,
        zero,
        np.full((n, 2, 3), np.nan),
        np.full((n, 3), np.nan),
        np.zeros((n, 3)),
        np.zeros(n, dtype=bool),
    )


def _open_loop(robot: RobotModel, substeps: int) -> np.ndarray:
    ref = _resting_reference(tick_times(0.5, 100.0), 4)
    plant = Plant(robot, None, MultiSine(4, 1.0))
    ctrl = HeldTorque(robot, 0.01, np.array([3.0, -1.0, 2.0, 0.5]))
    r = simulate(plant, ctrl, ref, np.array([0.3, 1.0, 2.5, -1.0]), np.array([1.0, -2.0, 0.5, 1.0]), substeps=substeps)
    return np.concatenate([r.q[-1], r.v[-1]])


def test_rk4_shows_fourth_order() -> None:
    robot = RobotModel.from_urdf(urdf_path())
    # Steps of 1.25, 0.625, 0.3125 ms against 0.039 ms (the damping's fastest rate is ~900 1/s).
    exact = _open_loop(robot, 256)
    errs = [np.abs(_open_loop(robot, s) - exact).max() for s in (8, 16, 32)]
    orders = [math.log2(errs[i] / errs[i + 1]) for i in range(2)]
    assert all(3.6 < p < 4.4 for p in orders), (errs, orders)


def test_divergence_stops_with_time_and_state(paper) -> None:
    robot = paper.model
    t = tick_times(0.2, 1000.0)
    n = t.size
    ref = _resting_reference(t, 4)
    ctrl = HeldTorque(robot, 1e-3, np.array([1e9, 0, 0, 0]))
    with pytest.raises(SimulationDiverged, match=r"diverged at t = 0\.00\d+ s under controller .*fastest joint .*try"):
        simulate(Plant(robot), ctrl, ref, np.zeros(4), np.zeros(4), max_velocity=100.0)
    r = simulate(Plant(robot), ctrl, ref, np.zeros(4), np.zeros(4), max_velocity=100.0, on_failure="return")
    assert r.success is False and r.message.startswith("simulation diverged at t = ")
    assert r.meta["success"] is False and r.meta["message"] == r.message
    assert r.t.size < n


def test_tick_times_and_bad_settings(paper) -> None:
    assert tick_times(4.0, 1000.0).size == 4001
    with pytest.raises(InputError, match="does not divide the duration"):
        tick_times(1.0005, 1000.0)
    with pytest.raises(InputError, match="unknown plant load mode 'guess'"):
        Plant(paper.model, paper.grasp, None, "guess")
    ctrl = HeldTorque(paper.model, 1e-3, np.zeros(4))
    with pytest.raises(InputError, match="substeps"):
        simulate(Plant(paper.model), ctrl, paper.reference, paper.q0, paper.v0, substeps=0)
    with pytest.raises(InputError, match=r"q has shape \(3,\)"):
        simulate(Plant(paper.model), ctrl, paper.reference, paper.q0[:3], paper.v0)


def test_grasp_frames_must_exist(paper) -> None:
    from dsc_framework import FrameNotFound

    bad = FrictionGrasp(("arm1_tip", "nope"), mass=1, mu=0.35)
    with pytest.raises(FrameNotFound, match="unknown frame 'nope'.*'arm1_tip'"):
        Plant(paper.model, bad)


def test_joint_error_on_the_manifold_for_continuous_joints(spatial_arm: RobotModel) -> None:
    """nq != nv: the recorded error is pin.difference(q_ref, q), of size nv, not q - q_ref."""
    import pinocchio as pin

    from dsc_framework.control import make_controller

    robot = spatial_arm
    assert robot.nq != robot.nv
    t = tick_times(0.2, 500.0)
    n = t.size
    rng = np.random.default_rng(0)
    q_target = robot.random_configuration(rng)
    ref = RunReference(
        t,
        np.tile(q_target, (n, 1)),
        np.zeros((n, robot.nv)),
        np.zeros((n, robot.nv)),
        np.full((n, 0, 3), np.nan),
        np.full((n, 3), np.nan),
        np.zeros((n, 3)),
        np.zeros(n, dtype=bool),
    )
    q0 = robot.integrate(q_target, np.full(robot.nv, 0.2))
    r = simulate(Plant(robot), make_controller("ctc", robot, 1 / 500.0), ref, q0, np.zeros(robot.nv), tool_frames=[])
    assert r.joint_error.shape == (n, robot.nv)
    assert r.joint_error[0] == pytest.approx(np.full(robot.nv, 0.2))
    for k in (0, 50, n - 1):
        assert r.joint_error[k] == pytest.approx(np.array(pin.difference(robot.model, q_target, r.q[k])))
    assert np.abs(r.joint_error[-1]).max() < 0.05 * 0.2  # CTC converges (measured ~1e-3 of the start)
    assert mt.max_joint_error(r).shape == (robot.nv,)


def test_applied_torque_and_orientation_errors_recorded(paper) -> None:
    """With limits the applied torque is recorded beside the commanded one; with
    an orientation reference the tool frames' orientation errors are."""
    import dataclasses

    import pinocchio as pin

    robot = paper.model
    ref = _resting_reference(tick_times(0.2, 1000.0), 4)
    q0 = np.array([0.3, 1.0, 2.5, -1.0])
    R0 = robot.frame_placement(q0, "arm1_tip").rotation
    R_ref = np.full((ref.t.size, 2, 3, 3), np.nan)
    R_ref[:, 0] = R0 @ pin.exp3(np.array([0.0, 0.0, 0.1]))  # 0.1 rad about z away from the start
    ref = dataclasses.replace(ref, tip_rotations=R_ref)
    limit = np.full(4, 1.0)
    plant = Plant(robot, None, None, torque_limit=limit)
    ctrl = HeldTorque(robot, 0.001, np.array([3.0, -0.5, 2.0, 0.5]))
    r = simulate(plant, ctrl, ref, q0, np.zeros(4), tool_frames=["arm1_tip", "arm2_tip"])
    assert np.allclose(r.signals["tau_applied"], np.clip(r.tau, -limit, limit))
    err = r.signals["orientation_error"]
    assert err[0, 0] == pytest.approx(0.1, abs=1e-12) and np.all(np.isnan(err[:, 1]))
    assert not np.allclose(err[:, 0], 0.1)  # the frame turns under the torque


def test_the_default_plant_drops_the_papers_load() -> None:
    """The default plant makes the load a body: with the paper's squeeze (on the
    friction cone's edge) it slips and drops under the disturbance, while
    "reference" carries it. When: two independent simulations of this
    experiment (point contacts; Pinocchio's ADMM at 50 us steps, MuJoCo's soft
    contacts at 0.1 and 0.05 ms), the box let go at the grasp start, drop it at
    3.37-3.40 s; the bound allows 0.2 s either side of that (the drop is
    round-off sensitive: the box slides on the cone's edge for 1.4 s). And the
    support changes it by little: the same run with the box let go at the grasp
    start (``release_window = 0``, as they do) drops it within 20 ms (measured:
    3.407 and 3.401 s)."""
    scn = Scenario()
    assert scn.simulation.plant_load == "contact"
    with pytest.warns(Warning):
        r = run(prepare(scn), "dsc")
    assert r.meta["plant_load"] == "contact"
    dropped = mt.load_dropped(r)
    assert dropped is not None and 3.37 - 0.2 < dropped < 3.40 + 0.2
    with pytest.warns(Warning):
        at_once = run(prepare(scn.with_options(contact={"release_window": 0.0})), "dsc")
    assert mt.load_dropped(at_once) == pytest.approx(dropped, abs=0.02)
    ref = run(prepare(scn.with_options(simulation={"plant_load": "reference"})), "dsc")
    assert mt.max_tip_error(ref) < 5e-3 and mt.max_friction_use(ref) == pytest.approx(1.0, abs=1e-9)
