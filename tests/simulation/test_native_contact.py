"""The native contact plant against the Python one: the twin tests of the contact plant.

``NativeContactPlant`` (``simulation/native/contact.hpp``) is the C++ twin of
:class:`~dsc_framework.physics.contact.ContactPlant`. Here both step the same
periods from the same states, in the situations the plant meets: the box on
its support, held, sliding off, dropped, set spinning, on a robot with
nq != nv, and a solve that fails; then whole runs through the loop on both
engines. The solver stops at a tolerance (1e-7), so the twins agree to about
that, not to round-off: a step whose iteration count differs by one moves the
impulses by up to the tolerance.
"""

from __future__ import annotations

import dataclasses
import warnings

import numpy as np
import pinocchio as pin
import pytest

from dsc_framework.config import Scenario, prepare
from dsc_framework.control import make_controller
from dsc_framework.errors import LoadEventWarning, PhysicsError
from dsc_framework.model.robot import RobotModel
from dsc_framework.physics.contact import STATES, ContactPlant
from dsc_framework.physics.impulses import unconverged_error
from dsc_framework.results import metrics as mt
from dsc_framework.simulation.loop import simulate
from dsc_framework.simulation.python_plant import Plant

PERIOD = 1e-3
KP, KD = 2000.0, 100.0  # a holding joint PD (our choice, as in tests/physics/test_contact.py)


@pytest.fixture(scope="module")
def paper():
    prep = prepare(Scenario())
    start = int(np.argmax(prep.reference.grasp))
    return prep.model, prep.grasp, prep.reference.q[start].copy(), prep.urdf_text


def continuous_paper(urdf_text: str, gravity) -> RobotModel:
    """The paper's robot with the first joint of each arm continuous (nq = nv + 2)."""
    for name in ("arm1_joint1", "arm2_joint1"):
        urdf_text = urdf_text.replace(
            f'<joint name="{name}" type="revolute">', f'<joint name="{name}" type="continuous">'
        )
    robot = RobotModel.from_urdf(urdf_text, gravity=gravity)
    assert robot.nq == robot.nv + 2
    return robot


def squeeze_torque(robot, grasp, q_hold, q, v, s: float) -> np.ndarray:
    """A joint PD about ``q_hold`` plus the torque that squeezes the box with s times the minimum."""
    n, N = grasp.normal, s * grasp.mass * 9.81 / (2.0 * grasp.mu)
    J1 = robot.frame_jacobian(q, grasp.frames[0])[:3]
    J2 = robot.frame_jacobian(q, grasp.frames[1])[:3]
    dq = pin.difference(robot.model, q, q_hold)
    return KP * dq - KD * v + J1.T @ (-N * n) + J2.T @ (N * n)


def assert_records_agree(py, nat: dict, tol: float) -> None:
    """A Python ContactRecord and the native period's numbers agree: positions
    to ``tol`` [m], velocities to 100 tol, forces to 1e-4 of the largest normal
    force (the solver's tolerance, relative to the impulses)."""
    force = 1e-4 * max(1.0, float(np.abs(py.normal).max()))
    np.testing.assert_allclose(nat["position"], py.position, atol=tol)
    np.testing.assert_allclose(nat["quaternion"], py.quaternion, atol=tol)
    np.testing.assert_allclose(nat["twist"], py.twist, atol=100 * tol)
    np.testing.assert_allclose(nat["normal"], py.normal, atol=force)
    np.testing.assert_allclose(np.reshape(nat["tangential"], (2, 3)), py.tangential, atol=force)
    np.testing.assert_allclose(nat["friction_use"], py.friction_use, atol=1e-4)
    assert tuple(STATES[i] for i in nat["states"]) == py.states
    assert nat["supported"] == py.supported
    assert nat["violation"] == pytest.approx(py.violation, abs=tol)
    assert nat["unconverged"] == py.unconverged


def twin_periods(native_module, plant: ContactPlant, robot, torque, periods: int, W=None, tol=1e-9, t0=0.0):
    """Step ``plant`` and its native twin ``periods`` periods with ``torque(q, v)``
    (the Python plant's state); compare after each. Returns the Python records."""
    native = native_module.NativeContactPlant(plant.model, plant.parameters())
    native.reset(plant.q, plant.v)
    n = plant.steps_per_period(PERIOD)
    records = []
    for k in range(periods):
        t = t0 + k * PERIOD
        u = torque(plant.q_robot, plant.v_robot)
        table = np.zeros((n, robot.nv)) if W is None else np.array([W(t + j * plant.step) for j in range(n)])
        py = plant.advance(t, PERIOD, u, table)
        nat = native.period(t, n, u, table)
        assert_records_agree(py, nat, tol)
        np.testing.assert_allclose(native.q, plant.q, atol=tol)
        np.testing.assert_allclose(native.v, plant.v, atol=100 * tol)
        records.append(py)
        if py.states == ("lost", "lost") and not py.supported:
            break
    return records


def test_held_box_twin(native_module, paper):
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=1e-4, grasp_start=0.0, grasp_q=q_hold)
    plant.reset(q_hold, np.zeros(robot.nv))
    recs = twin_periods(native_module, plant, robot, lambda q, v: squeeze_torque(robot, grasp, q_hold, q, v, 2.0), 150)
    assert recs[-1].states == ("stick", "stick") and not recs[-1].supported


def test_sliding_box_twin(native_module, paper):
    """Half the squeeze, the box let go at the start: it slides down the faces
    (both contacts on the cone's edge) until it leaves them."""
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, release_window=0.0)
    plant.reset(q_hold, np.zeros(robot.nv))
    torque = lambda q, v: squeeze_torque(robot, grasp, q_hold, q, v, 0.5)  # noqa: E731
    recs = twin_periods(native_module, plant, robot, torque, 400, tol=1e-7)
    assert ("slip", "slip") in [r.states for r in recs]
    assert recs[-1].states == ("lost", "lost")  # it fell out within the 0.4 s


def test_support_and_disturbance_twin(native_module, paper):
    """Before the grasp start the box rests on its support while the arms move under a disturbance."""
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=2e-4, grasp_start=0.05, grasp_q=q_hold, release_window=0.02)
    plant.reset(q_hold + 0.01, np.array([0.2, -0.1, 0.3, 0.1]))
    W = lambda t: np.array([np.sin(30 * t), 2.0, -np.cos(20 * t), 0.5])  # noqa: E731
    recs = twin_periods(native_module, plant, robot, lambda q, v: np.zeros(robot.nv), 100, W=W, tol=1e-8)
    assert recs[0].supported and not recs[-1].supported  # released at the end of the window
    assert recs[-1].position[2] < recs[0].position[2] - 1e-4  # nobody squeezes it: it falls


def test_spinning_box_and_continuous_joints_twin(native_module, paper):
    """A box set spinning on release, held by a robot whose first joints are continuous (nq != nv)."""
    robot, grasp, q_hold, urdf_text = paper
    robot_c = continuous_paper(urdf_text, robot.gravity)
    qc = np.concatenate(
        [[np.cos(q_hold[0]), np.sin(q_hold[0])], q_hold[1:2], [np.cos(q_hold[2]), np.sin(q_hold[2])], q_hold[3:]]
    )
    assert robot_c.nq == robot.nq + 2
    np.testing.assert_allclose(
        robot_c.frame_position(qc, grasp.frames[0]), robot.frame_position(q_hold, grasp.frames[0]), atol=1e-12
    )
    plant = ContactPlant(robot_c, grasp, step=5e-4, grasp_start=0.0, grasp_q=qc, patch_points=4)
    plant.reset(qc, np.zeros(robot_c.nv), load_twist=[0.0, 0.0, 0.0, *(0.5 * grasp.normal)])
    recs = twin_periods(native_module, plant, robot_c, lambda q, v: squeeze_torque(robot_c, grasp, qc, q, v, 2.0), 150)
    assert "stick" in recs[-1].states


def test_unconverged_solves_fail_alike(native_module, paper):
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(
        robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold, max_iterations=1, max_unconverged=3
    )
    plant.reset(q_hold, np.zeros(robot.nv))
    native = native_module.NativeContactPlant(plant.model, plant.parameters())
    native.reset(plant.q, plant.v)
    u = squeeze_torque(robot, grasp, q_hold, q_hold, np.zeros(robot.nv), 2.0)
    outcomes = []
    for k in range(5):
        nat = native.period(k * PERIOD, 1, u, np.zeros((1, robot.nv)))
        try:
            py = plant.advance(k * PERIOD, PERIOD, u)
        except PhysicsError as err:
            assert nat is None
            assert str(unconverged_error(native.fail_streak, native.fail_residual, native.fail_time)) == str(err)
            outcomes.append("error")
            break
        assert nat is not None and nat["unconverged"] == py.unconverged == 1
        outcomes.append("unconverged")
    assert outcomes == ["unconverged", "unconverged", "error"]


def test_bad_parameters_are_refused(native_module, paper):
    robot, grasp, q_hold, _ = paper
    plant = ContactPlant(robot, grasp, step=PERIOD, grasp_start=0.0, grasp_q=q_hold)
    params = plant.parameters()
    with pytest.raises(Exception, match="joint index out of range"):  # the robot alone: no box joint
        native_module.NativeContactPlant(robot.model, params)
    with pytest.raises(Exception, match="robot plus a free-flying box"):
        native_module.NativeContactPlant(plant.model, dataclasses.replace(params, nq_robot=robot.nq - 1))
    with pytest.raises(Exception, match="offsets"):
        native_module.NativeContactPlant(plant.model, dataclasses.replace(params, offsets=np.zeros(3)))


def loop_run(engine: str, safety: float, duration: float):
    scn = Scenario().with_options(simulation={"duration": duration})
    p = prepare(scn)
    from dsc_framework.config.build import build_disturbance

    grasp = dataclasses.replace(p.grasp, safety=safety)
    plant = Plant(p.model, grasp, build_disturbance(scn, p.model), "contact")
    ctrl = make_controller("dsc", p.model, 1.0 / scn.simulation.control_rate)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        r = simulate(
            plant,
            ctrl,
            p.reference,
            p.q0,
            p.v0,
            tool_frames=list(scn.robot.tool_frames),
            expected_grasp=grasp,
            engine=engine,
        )
    return r, [w.message for w in caught if isinstance(w.message, LoadEventWarning)]


@pytest.mark.parametrize(("safety", "duration"), [(1.5, 2.3), (0.8, 2.3)])
def test_whole_runs_agree_between_engines(native_module, safety, duration):
    """The paper's scenario with its disturbance on both engines: held (1.5) and slipping (0.8)."""
    (a, ev_a), (b, ev_b) = loop_run("python", safety, duration), loop_run("native", safety, duration)
    assert a.meta["engine"] == "python" and b.meta["engine"] == "native"
    assert np.abs(a.q - b.q).max() < 1e-5
    assert np.abs(a.load_position - b.load_position).max() < 1e-4  # measured: 1e-5 m while it slides at 0.8
    np.testing.assert_allclose(b.tip_positions, a.tip_positions, atol=1e-5)
    assert (
        np.abs(a.signals["contact_normal"] - b.signals["contact_normal"]).max()
        < 0.05 * np.abs(a.signals["contact_normal"]).max()
    )
    same_state = (a.signals["contact_state"] == b.signals["contact_state"]).all(axis=1).mean()
    assert same_state > 0.99
    assert (a.signals["load_supported"] == b.signals["load_supported"]).all()
    assert mt.max_load_slip(b) == pytest.approx(mt.max_load_slip(a), rel=0.05, abs=1e-6)
    if mt.load_dropped(a) is None:
        assert mt.load_dropped(b) is None
    else:  # the tick the box leaves the tips (measured: 1 ms apart at 0.8)
        assert mt.load_dropped(b) == pytest.approx(mt.load_dropped(a), abs=2e-3)
    assert [e.event for e in ev_a] == [e.event for e in ev_b]
    assert [e.time for e in ev_a] == pytest.approx([e.time for e in ev_b], abs=2e-3)
    for key in ("contact_state", "solver_iterations", "load_supported"):
        assert a.signals[key].dtype == b.signals[key].dtype
